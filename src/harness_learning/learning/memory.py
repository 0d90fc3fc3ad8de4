"""The learning session's memory: a run directory per task (thesis fig. 5.5).

Layout of ``RUN_DIR``::

    task.yaml          the task being learned (task-file format)
    trials.jsonl       one JSON line per finished trial, appended, flushed and fsync'ed
    checkpoint.json    {"version", "trials", "learner", "extra", "saved"}; replaced atomically
    best_path.yaml     the best path so far, in the task-file format
    evaluation.jsonl   after learning: the initial and the learned path re-run (trial lines
                       with ``role`` "initial" / "result"; never told to the learner)

A trial line holds ``trial`` (0-based index), ``generation``, ``score_kind``, ``wall_time``
[s since the epoch] and the fields of :class:`~harness_learning.learning.learners.base.TrialResult`
(path, success, insertion, forces [N], score, waypoint_samples, duration [s], message, timing),
then the cell's extra fields of that trial (e.g. ``bias`` {"force": [N] ×3, "torque": [N m]
×3} of the sensor tare, ``bag`` the trial's rosbag relative to RUN_DIR, ``server_lost`` the
times the trial was stopped unscored and run again because the action server was lost,
``simulation_faults`` the runs of it that a diverging simulation ended, ``failure``
"simulation fault" when all of them did).

Resuming reads the checkpoint and every trial; the trials that finished after the checkpoint
(index >= checkpoint["trials"]) are told to the restored learner, so no finished trial is lost
or run twice. A last line cut short by a crash is dropped (and cut from the file).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path as FsPath
from typing import Any

from harness_learning.learning import scoring
from harness_learning.learning.learners.base import Learner, TrialResult
from harness_learning.tasks.path import Path, Task, load_task, save_task

CHECKPOINT_VERSION = 1
#: The ``failure`` of a trial line whose every run the simulated physics ruined (the cell's
#: field; a real trial's failures are the result's message): not the path's force or insertion.
SIMULATION_FAULT = "simulation fault"
# A trial line's own fields; any other field is one of the cell's extras.
LINE_FIELDS = frozenset({"trial", "generation", "score_kind", "wall_time",
                         *(f.name for f in fields(TrialResult))})


@dataclass
class TrialRecord:
    """One line of trials.jsonl."""

    trial: int
    generation: int
    score_kind: str
    wall_time: float  # [s] since the epoch, when the line was written
    result: TrialResult
    extra: dict[str, Any] = field(default_factory=dict)  # the cell's extra fields


@dataclass(frozen=True)
class FaultCount:
    """The simulation faults of some trials (the cell's ``simulation_faults`` and ``failure``
    extras): ``runs`` of them that a diverging simulation ended (a re-run included), ``trials``
    touched by one, ``ended`` trials whose every run faulted (failed trials of their own)."""

    runs: int = 0
    trials: int = 0
    ended: int = 0

    def __add__(self, other: FaultCount) -> FaultCount:
        return FaultCount(self.runs + other.runs, self.trials + other.trials,
                          self.ended + other.ended)

    def __str__(self) -> str:
        return f"{self.runs} runs in {self.trials} trials ({self.ended} trials ended by one)"


def fault_count(extras: Iterable[Mapping[str, Any]]) -> FaultCount:
    """The simulation faults of the trials whose cell extras are `extras` (a TrialRecord's
    ``extra``, a TrialOutcome's)."""
    runs = trials = ended = 0
    for extra in extras:
        n = int(extra.get("simulation_faults", 0))
        runs, trials = runs + n, trials + (n > 0)
        ended += extra.get("failure") == SIMULATION_FAULT
    return FaultCount(runs, trials, ended)


@dataclass
class Resume:
    """What a run directory holds: the learner state of the last checkpoint (None if there is
    none), how many trials it had seen, and every finished trial."""

    learner_state: dict[str, Any] | None
    checkpoint_trials: int
    trials: list[TrialRecord]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def pending(self) -> list[TrialResult]:
        """Results that finished after the checkpoint: tell them to the restored learner."""
        return [r.result for r in self.trials[self.checkpoint_trials:]]


class RunMemory:
    """Reads and writes one run directory. Not safe for two writers at once."""

    def __init__(self, run_dir: str | os.PathLike[str]) -> None:
        self.run_dir = FsPath(run_dir)
        self.trials_file = self.run_dir / "trials.jsonl"
        self.checkpoint_file = self.run_dir / "checkpoint.json"
        self.task_file = self.run_dir / "task.yaml"
        self.best_file = self.run_dir / "best_path.yaml"
        self.evaluation_file = self.run_dir / "evaluation.jsonl"
        self._n_trials: int | None = None

    # --- starting ------------------------------------------------------------------------

    def has_progress(self) -> bool:
        """True when the directory holds a checkpoint or at least one trial."""
        return self.checkpoint_file.exists() or (
            self.trials_file.exists() and self.trials_file.stat().st_size > 0)

    def start(self, task: Task, overwrite: bool = False) -> None:
        """Start from zero: create the directory and write task.yaml. Refuses a directory
        that holds progress unless ``overwrite`` (which deletes the run files first)."""
        if self.has_progress():
            if not overwrite:
                raise FileExistsError(f"run directory {self.run_dir} already holds trials or a "
                                      f"checkpoint: resume it or choose another directory")
            for f in (self.trials_file, self.checkpoint_file, self.best_file,
                      self.evaluation_file):
                f.unlink(missing_ok=True)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        save_task(task, self.task_file)
        self.trials_file.touch()
        fsync_path(self.run_dir)
        self._n_trials = 0

    def task(self) -> Task:
        """The task saved by :meth:`start`."""
        return load_task(self.task_file)

    # --- writing -------------------------------------------------------------------------

    @property
    def n_trials(self) -> int:
        """Number of finished trials in trials.jsonl."""
        if self._n_trials is None:
            self._n_trials = len(self.read_trials())
        return self._n_trials

    def append_trial(self, result: TrialResult, generation: int, score_kind: str,
                     extra: Mapping[str, Any] | None = None) -> int:
        """Append one finished trial; returns its index. ``extra``: JSON fields added to the
        line (names other than a trial line's own). The line is flushed and fsync'ed before
        this returns, so it survives a crash of the process or the machine."""
        index = self.n_trials
        _append_line(self.trials_file, index, generation, score_kind, result, extra)
        self._n_trials = index + 1
        return index

    def append_evaluation(self, result: TrialResult, role: str, score_kind: str,
                          extra: Mapping[str, Any] | None = None) -> int:
        """Append one evaluation run (role "initial" or "result") to evaluation.jsonl, as
        durable as a trial; returns its index in that file."""
        if role not in EVALUATION_ROLES:
            raise ValueError(f"evaluation role {role!r}: expected one of {EVALUATION_ROLES}")
        index = len(self.read_evaluations())
        _append_line(self.evaluation_file, index, -1, score_kind, result,
                     {**(extra or {}), "role": role})
        return index

    def save_checkpoint(self, learner_state: Mapping[str, Any],
                        extra: Mapping[str, Any] | None = None) -> None:
        """Replace checkpoint.json atomically (temp file, fsync, os.replace, fsync of the
        directory) with the learner state and the number of trials it has been told."""
        doc = {"version": CHECKPOINT_VERSION, "trials": self.n_trials,
               "learner": dict(learner_state), "extra": dict(extra or {}),
               "saved": time.time()}
        atomic_write(self.checkpoint_file, json.dumps(doc, allow_nan=False).encode())

    def save_best(self, task: Task, path: Path, mean_score: float | None = None) -> None:
        """Write the best path as a task file (best_path.yaml), atomically."""
        tmp = self.best_file.with_name(self.best_file.name + ".tmp")
        save_task(task.with_path(path), tmp)
        text = tmp.read_text()
        if mean_score is not None:
            text = f"# best path of {task.name}: mean score {mean_score:.6g}\n" + text
        tmp.unlink()
        atomic_write(self.best_file, text.encode())

    # --- reading -------------------------------------------------------------------------

    def read_trials(self, repair: bool = True) -> list[TrialRecord]:
        """Every finished trial. A last line cut short by a crash (no newline, not valid
        JSON) is ignored and, with ``repair``, cut from the file so appends stay valid.
        Any other bad line raises ValueError naming the line."""
        records = _read_lines(self.trials_file, repair)
        self._n_trials = len(records)
        return records

    def read_evaluations(self, repair: bool = True) -> list[TrialRecord]:
        """Every finished evaluation run (evaluation.jsonl, read as :meth:`read_trials`);
        ``extra["role"]`` is "initial" or "result"."""
        return _read_lines(self.evaluation_file, repair)

    def load(self) -> Resume:
        """Checkpoint and trials of the directory (see :class:`Resume`)."""
        trials = self.read_trials()
        if not self.checkpoint_file.exists():
            return Resume(None, 0, trials)
        doc = json.loads(self.checkpoint_file.read_text())
        if doc.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"{self.checkpoint_file}: version {doc.get('version')!r}, "
                             f"expected {CHECKPOINT_VERSION}")
        n = int(doc["trials"])
        if n > len(trials):
            raise ValueError(f"{self.checkpoint_file}: checkpoint has seen {n} trials but "
                             f"{self.trials_file} holds only {len(trials)}")
        return Resume(doc["learner"], n, trials, dict(doc.get("extra", {})))

    def resume(self, fresh: Callable[[], Learner],
               from_state: Callable[[Mapping[str, Any]], Learner]) -> Learner:
        """Learner continuing this run: ``from_state(checkpoint)`` (or ``fresh()`` when there
        is no checkpoint yet), told the trials finished after the checkpoint."""
        r = self.load()
        learner = fresh() if r.learner_state is None else from_state(r.learner_state)
        if learner.trials != r.checkpoint_trials:
            raise ValueError(f"{self.checkpoint_file}: learner state has seen "
                             f"{learner.trials} trials, the checkpoint says "
                             f"{r.checkpoint_trials}")
        if r.pending:
            learner.tell(r.pending)
        return learner

EVALUATION_ROLES = ("initial", "result")


def _append_line(file: FsPath, index: int, generation: int, score_kind: str,
                 result: TrialResult, extra: Mapping[str, Any] | None) -> None:
    line = {"trial": index, "generation": int(generation),
            "score_kind": scoring.check_kind(score_kind), "wall_time": time.time(),
            **result.to_dict()}
    clash = sorted(LINE_FIELDS & set(extra or {}))
    if clash:
        raise ValueError(f"extra trial field {clash[0]!r} is a field of the trial line")
    line.update(extra or {})
    data = (json.dumps(line, allow_nan=False) + "\n").encode()
    write_fsynced(os.open(file, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644), data)


def _read_lines(file: FsPath, repair: bool) -> list[TrialRecord]:
    """The trial lines of `file` (see RunMemory.read_trials)."""
    if not file.exists():
        return []
    raw = file.read_bytes()
    lines = raw.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    records = [_parse(file, line, k + 1) for k, line in enumerate(lines)]
    if tail:
        try:
            records.append(_parse(file, tail, len(lines) + 1))
            if repair:
                with file.open("ab") as f:
                    f.write(b"\n")
                    f.flush()
                    os.fsync(f.fileno())
        except ValueError:
            if repair:
                with file.open("r+b") as f:
                    f.truncate(len(raw) - len(tail))
                    f.flush()
                    os.fsync(f.fileno())
    for k, r in enumerate(records):
        if r.trial != k:
            raise ValueError(f"{file}: line {k + 1} has trial {r.trial}, expected {k}")
    return records


def _parse(file: FsPath, line: bytes, lineno: int) -> TrialRecord:
    try:
        d = json.loads(line)
        result = TrialResult.from_dict(d)
        if result.ok and result.forces.size:
            result.penalties = scoring.penalties(result.forces, d["score_kind"])
        return TrialRecord(int(d["trial"]), int(d["generation"]), str(d["score_kind"]),
                           float(d["wall_time"]), result,
                           {k: v for k, v in d.items() if k not in LINE_FIELDS})
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{file}: line {lineno} is not a trial: {e}") from e


def write_fsynced(fd: int, data: bytes) -> None:
    """Writes all of data to the open file descriptor, fsyncs and closes it."""
    try:
        written = 0
        while written < len(data):
            written += os.write(fd, data[written:])
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(target: FsPath, data: bytes) -> None:
    """Replaces target with data atomically (a fsynced temporary file renamed over it, then
    the directory fsynced): a crash leaves the old or the new content, never a mix."""
    tmp = target.with_name(target.name + ".tmp")
    write_fsynced(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), data)
    os.replace(tmp, target)
    fsync_path(target.parent)


def fsync_path(directory: FsPath) -> None:
    """Fsyncs a file, or a directory so that a file created or renamed in it survives a crash."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
