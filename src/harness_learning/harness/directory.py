"""The harness directory: what a harness run has done, and what a resume skips.

Layout of the harness directory ``DIR``::

    harness.yaml         the plan (its cables and task names), written when the harness starts
    harness_state.json   {"version", "finished": {task: {"reasons", "trials", "time",
                         "best_path"}}, "final": "pending"|"running"|"done"}; replaced
                         atomically ("best_path": whether <task>/best_path.yaml existed when
                         the sub-path finished; none does when no trial succeeded)
    <task>/              the run directory of each sub-path (harness_learning.learning.memory)
    final/final.jsonl    one line per cable of the final run (fsync'ed)

Which sub-path is next, what a resume skips and the learned paths come from these files only
(:func:`next_step`). A resume refuses, before anything moves, a finished sub-path whose
best_path.yaml is missing although it had one (:meth:`HarnessDir.learned_sources`): every later
start state and the final run are built from it. Positions [m] in the tasks' frame
(panda_link0).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import yaml

from harness_learning.common.quoting import quote_repr
from harness_learning.harness.plan import CablePlan, HarnessError, HarnessPlan, SubPath
from harness_learning.learning.memory import RunMemory, atomic_write, write_fsynced
from harness_learning.tasks import path as hl_path

STATE_VERSION = 1
STATE_FILE = "harness_state.json"
PLAN_FILE = "harness.yaml"
BEST_FILE = "best_path.yaml"  # a sub-path's learned path in its run directory (memory.py's)
FINAL_DIR = "final"
FINAL_FILE = "final.jsonl"


@dataclass
class HarnessState:
    """What harness_state.json holds: the finished sub-paths and the final run's phase."""

    finished: dict[str, dict[str, Any]]
    final: str = "pending"  # "pending" | "running" | "done"

    def to_dict(self) -> dict[str, Any]:
        return {"version": STATE_VERSION, "finished": self.finished, "final": self.final}


@dataclass(frozen=True)
class Step:
    """What the harness does next: "learn" `sub_path` (resume: its run directory holds
    progress to continue), "final" (the final run, from cable `cable_index`), or "done"."""

    kind: str
    sub_path: SubPath | None = None
    resume: bool = False
    cable_index: int = 0


class HarnessDir:
    """Reads and writes a harness directory (see the module docstring). One writer at a time."""

    def __init__(self, root: str | os.PathLike[str], plan: HarnessPlan) -> None:
        self.root, self.plan = FsPath(root), plan
        self.state_file = self.root / STATE_FILE
        self.final_file = self.root / FINAL_DIR / FINAL_FILE

    def run_dir(self, name: str) -> FsPath:
        return self.root / name

    def best_file(self, name: str) -> FsPath:
        """`name`'s learned path: best_path.yaml of its run directory."""
        return self.run_dir(name) / BEST_FILE

    def begin(self, resume: bool) -> HarnessState:
        """Start (a new harness: the directory holds no harness nor any sub-path's trials)
        or resume (the directory's plan must be this one, every finished sub-path's learned
        path present: :meth:`learned_sources`); returns the state."""
        if self.state_file.exists():
            if not resume:
                raise HarnessError(f"harness directory {self.root} already holds "
                                   f"{STATE_FILE}: resume it (resume:=true) or choose another")
            saved = yaml.safe_load((self.root / PLAN_FILE).read_text())
            if saved != self.plan.to_dict():
                wanted = quote_repr(self.plan.to_dict())
                raise HarnessError(f"{self.root / PLAN_FILE} routes {quote_repr(saved)}, not "
                                   f"the plan of {self.plan.source} {wanted}")
            state = self.read_state()
            self.learned_sources(state)
            return state
        busy = [n for n in self.plan.names if RunMemory(self.run_dir(n)).has_progress()]
        if busy and not resume:
            raise HarnessError(f"{self.run_dir(busy[0])} already holds trials: resume the "
                               "harness (resume:=true) or choose another directory")
        self.root.mkdir(parents=True, exist_ok=True)
        atomic_write(self.root / PLAN_FILE, yaml.safe_dump(self.plan.to_dict()).encode())
        state = HarnessState({})
        self.write_state(state)
        return state

    def read_state(self) -> HarnessState:
        try:
            doc = json.loads(self.state_file.read_text())
        except (OSError, ValueError) as error:
            raise HarnessError(f"{self.state_file}: unreadable: {error}") from error
        if not isinstance(doc, Mapping) or doc.get("version") != STATE_VERSION:
            raise HarnessError(f"{self.state_file}: version = "
                               f"{quote_repr(getattr(doc, 'get', lambda _: doc)('version'))}, "
                               f"expected {STATE_VERSION}")
        unknown = sorted(set(doc.get("finished", {})) - set(self.plan.names))
        if unknown:
            raise HarnessError(f"{self.state_file}: finished sub-path {unknown[0]!r} is not in "
                               f"the plan {self.plan.names}")
        return HarnessState(dict(doc.get("finished", {})), str(doc.get("final", "pending")))

    def write_state(self, state: HarnessState) -> None:
        atomic_write(self.state_file, json.dumps(state.to_dict(), allow_nan=False).encode())

    def next_step(self, state: HarnessState) -> Step:
        """The first sub-path not finished (resume when its run directory holds progress),
        then the final run from its first cable without a line in final.jsonl."""
        for s in self.plan.sub_paths:
            if s.name not in state.finished:
                return Step("learn", s, RunMemory(self.run_dir(s.name)).has_progress())
        if state.final == "done":
            return Step("done")
        return Step("final", cable_index=len(self.final_records()))

    def finish_sub_path(self, state: HarnessState, name: str, reasons: Mapping[str, Any]
                        ) -> HarnessState:
        """Record that `name` stopped learning (not by shutdown); returns the new state."""
        if "shutdown" in reasons:
            raise ValueError(f"sub-path {name!r} was shut down, not finished")
        trials = RunMemory(self.run_dir(name)).read_trials(repair=False)
        spent = trials[-1].wall_time - trials[0].wall_time if trials else 0.0
        finished = {**state.finished, name: {"reasons": _jsonable(reasons),
                                             "trials": len(trials), "time": spent,
                                             "best_path": self.best_file(name).is_file()}}
        new = HarnessState(finished, state.final)
        self.write_state(new)
        return new

    def learned_sources(self, state: HarnessState) -> dict[str, str]:
        """{finished sub-path: where its learned path comes from}: its best_path.yaml, or,
        when it finished without one (no successful trial), its task file's initial path.

        HarnessError naming the file when a finished sub-path's best_path.yaml is missing
        although it had one: harness_state.json says so ("best_path"), or, in a state written
        before that was recorded, its trials.jsonl holds a successful trial.
        """
        sources: dict[str, str] = {}
        for sub in self.plan.sub_paths:
            entry = state.finished.get(sub.name)
            if entry is None:
                continue
            best = self.best_file(sub.name)
            if best.is_file():
                sources[sub.name] = str(best)
                continue
            had_best = entry.get("best_path") if isinstance(entry, Mapping) else None
            if had_best is None:
                had_best = self._had_success(sub.name)
            if had_best:
                raise HarnessError(
                    f"{best}: missing, but {self.state_file} has sub-path {sub.name!r} finished "
                    f"with a learned path there (every later sub-path's start and the final run "
                    f"are built from it): restore the file, or remove {sub.name!r} from "
                    f"'finished' in {self.state_file} to learn it again")
            sources[sub.name] = f"{sub.file} (its initial path: no successful trial)"
        return sources

    def _had_success(self, name: str) -> bool:
        """Whether `name`'s trials.jsonl holds a trial that succeeded and inserted."""
        memory = RunMemory(self.run_dir(name))
        try:
            trials = memory.read_trials(repair=False)
        except (OSError, ValueError) as error:
            raise HarnessError(f"{memory.trials_file}: unreadable: {error}") from error
        return any(t.result.ok for t in trials)

    def learned_path(self, name: str) -> hl_path.Path:
        """The best path of `name`'s run directory (best_path.yaml), else its initial path
        (not yet learned, or learned without a successful trial; a finished sub-path's missing
        file is refused by :meth:`begin`)."""
        best = self.best_file(name)
        sub = next(s for s in self.plan.sub_paths if s.name == name)
        if not best.is_file():
            return sub.task.initial_path
        return hl_path.load_task(best).initial_path

    def cable_path(self, cable: CablePlan) -> hl_path.Path:
        """The cable's learned sub-paths joined (path.concatenate): one ExecutePath goal; a
        ValueError naming the sub-path when their orientations differ (see plan.join_sub_paths
        for such a cable)."""
        return hl_path.concatenate([self.learned_path(s.name) for s in cable.sub_paths],
                                   name=cable.cable)

    # --- the final run -----------------------------------------------------------------

    def final_records(self) -> list[dict[str, Any]]:
        """The final run's finished cables, in order (a line cut short by a crash dropped)."""
        if not self.final_file.exists():
            return []
        records = []
        for k, line in enumerate(self.final_file.read_bytes().split(b"\n")):
            if not line:
                continue
            try:
                records.append(json.loads(line))
            except ValueError:
                break  # a crash's half line: the cable is run again
            if records[-1].get("cable") != self.plan.cables[k].cable:
                raise HarnessError(f"{self.final_file}: line {k + 1} is cable "
                                   f"{records[-1].get('cable')!r}, expected "
                                   f"{self.plan.cables[k].cable!r}")
        return records

    def append_final(self, cable: CablePlan, path: hl_path.Path, success: bool,
                     forces: Sequence[float], duration: float, insertions: Mapping[str, bool],
                     message: str = "") -> dict[str, Any]:
        """One cable of the final run, fsync'ed: its concatenated path, the measured forces
        [N] (N_r resampled), duration [s], the camera's check of every insertion so far
        ({"<cable>/<clip>": inserted})."""
        records = self.final_records()
        self._truncate_to(records)
        line = {"cable": cable.cable, "index": len(records), "tasks": [s.name for s in
                                                                       cable.sub_paths],
                "path": path.positions.tolist(), "success": bool(success),
                "forces": [float(f) for f in forces], "duration": float(duration),
                "insertions": {k: bool(v) for k, v in insertions.items()},
                "message": message, "wall_time": time.time()}
        self.final_file.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.final_file, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        write_fsynced(fd, (json.dumps(line, allow_nan=False) + "\n").encode())
        return line

    def _truncate_to(self, records: list[dict[str, Any]]) -> None:
        """Cut a crash's half line so the next append starts a line of its own."""
        if not self.final_file.exists():
            return
        good = b"".join(json.dumps(r, allow_nan=False).encode() + b"\n" for r in records)
        if self.final_file.read_bytes() != good:
            atomic_write(self.final_file, good)


def harness_eta(plan: HarnessPlan, state: HarnessState, current: str, done: int, budget: int,
                seconds_per_trial: float) -> float:
    """[s] left for the whole harness: the current sub-path's trials left and a full budget
    for each sub-path not yet started, at `seconds_per_trial` (the final run not counted)."""
    left = max(0, budget - done)
    later = [n for n in plan.names if n not in state.finished and n != current]
    return (left + budget * len(later)) * max(0.0, seconds_per_trial)


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))
