"""Reports of a learning run (thesis fig. 6.5 and Table 6.1) from its run directory.

``python -m harness_learning.learning.report RUN_DIR`` (or ``rosrun harness_learning report
RUN_DIR``) writes into RUN_DIR (or ``--out``):

* ``scores.png`` (fig. 6.5a): improvement (6.1) [%] of every successful trial against the
  initial path, green strokes where it rose, red where it fell, the filtered curve in blue;
* ``forces.png`` (fig. 6.5b): contact force [N] along the path, initial red, explored grey,
  final (best path, mean of its runs) green;
* ``paths.png`` (fig. 6.5c): the paths in mm, top view x–y of the path frame;
* ``fig_6_5.png``: the three panels side by side;
* ``report.md``: a Table 6.1-style table (learning time, force peak, mean, variance, score of
  the initial and the learned path) and the run's counts.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from harness_learning.learning import scoring
from harness_learning.learning.memory import SIMULATION_FAULT, RunMemory, TrialRecord
from harness_learning.tasks.path import Path

INITIAL_COLOUR, EXPLORED_COLOUR, FINAL_COLOUR = "#d62728", "#9a9a9a", "#2ca02c"
UP_COLOUR, DOWN_COLOUR, FILTER_COLOUR = "#2ca02c", "#d62728", "#1f77b4"


@dataclass
class PathRuns:
    """All runs of one path: the trial records in run order."""

    path: Path
    records: list[TrialRecord]

    @property
    def ok(self) -> bool:
        return all(r.result.ok for r in self.records)

    @property
    def successful(self) -> list[TrialRecord]:
        return [r for r in self.records if r.result.ok]

    @property
    def mean_score(self) -> float:
        """Mean score over all runs (failed runs count −10⁶, as in the GA)."""
        return float(np.mean([r.result.score for r in self.records]))

    @property
    def mean_ok_score(self) -> float:
        """Mean score over the successful runs (FAILURE_SCORE if there is none)."""
        ok = self.successful
        return float(np.mean([r.result.score for r in ok])) if ok else scoring.FAILURE_SCORE

    def mean_forces(self) -> np.ndarray:
        """(N_r,) mean force curve [N] of the successful runs."""
        return np.mean([r.result.forces for r in self.successful], axis=0)


@dataclass
class RunSummary:
    """What the report shows, computed from the trials alone."""

    trials: list[TrialRecord]
    initial: PathRuns
    best: PathRuns
    learning_time: float  # [s] from the first trial's start to the last trial's end
    evaluated: bool = False  # initial and best are the evaluation runs after learning

    @property
    def simulation_faults(self) -> tuple[int, int]:
        """(trials that a simulation fault ended, trials re-run after one): the cell's
        ``failure`` and ``simulation_faults`` fields; never a force limit or an insertion."""
        ended = sum(1 for t in self.trials if t.extra.get("failure") == SIMULATION_FAULT)
        rerun = sum(1 for t in self.trials if t.extra.get("simulation_faults"))
        return ended, rerun

    @property
    def successes(self) -> list[TrialRecord]:
        return [t for t in self.trials if t.result.ok]


def summarise(trials: Sequence[TrialRecord],
              evaluations: Sequence[TrialRecord] = ()) -> RunSummary:
    """Group the trials by path; the initial path is the first trial's, the best the
    all-successful path of highest mean score (the GA's rule). With evaluation runs
    (evaluation.jsonl, :meth:`LearningLoop.evaluate`) the initial and the result are those
    runs: the initial path's and the learned path's re-runs after learning."""
    if not trials:
        raise ValueError("the run directory has no finished trial to report")
    groups: dict[str, PathRuns] = {}
    for t in trials:
        key = json.dumps(t.result.path.positions.tolist())
        groups.setdefault(key, PathRuns(t.result.path, [])).records.append(t)
    initial = groups[json.dumps(trials[0].result.path.positions.tolist())]
    candidates = [g for g in groups.values() if g.ok]
    best = max(candidates, key=lambda g: g.mean_score) if candidates else initial
    first = trials[0]
    start = first.wall_time - _trial_time(first)
    for role in ("initial", "result"):
        runs = [e for e in evaluations if e.extra.get("role") == role]
        if role == "initial" and runs:
            initial = PathRuns(runs[0].result.path, runs)
        elif runs:
            best = PathRuns(runs[0].result.path, runs)
    return RunSummary(list(trials), initial, best, trials[-1].wall_time - start,
                      evaluated=bool(evaluations))


def summarise_run(memory: RunMemory) -> RunSummary:
    """:func:`summarise` of a run directory's trials and evaluation runs (read only)."""
    return summarise(memory.read_trials(repair=False), memory.read_evaluations(repair=False))


def _trial_time(t: TrialRecord) -> float:
    return float(t.result.timing.get("trial", t.result.duration))


def filtered(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average with the window shrunk at both ends (same length)."""
    if values.size == 0:
        return values
    window = max(1, min(window, values.size))
    kernel = np.ones(window)
    num = np.convolve(values, kernel, mode="same")
    den = np.convolve(np.ones(values.size), kernel, mode="same")
    return num / den


def stage_improvements(trials: Sequence[TrialRecord]) -> list[tuple[TrialRecord, float]]:
    """Improvement (6.1) [%] of every successful trial, stage by stage (a stage = a
    generation): against S_PS, the score that the previous stage's winning path obtains in
    this stage (its re-execution; its last score if it was not re-run), offset by I_PS, that
    path's improvement in the previous stage. The first stage's reference is the initial
    path's score (I_PS = 0). The winner of a stage is its all-successful path of best mean
    score over all its runs so far (the GA's elite rule)."""
    runs: dict[str, list[float]] = {}
    out: list[tuple[TrialRecord, float]] = []
    winner: str | None = None  # key of the previous stage's winning path
    i_ps = 0.0
    s_ref: float | None = None  # S_PS of the previous winner's latest run
    generations = sorted({t.generation for t in trials})
    for g in generations:
        stage = [t for t in trials if t.generation == g]
        keys = [json.dumps(t.result.path.positions.tolist()) for t in stage]
        for t, k in zip(stage, keys, strict=True):
            runs.setdefault(k, []).append(t.result.score)
            if winner is None and t.result.ok and s_ref is None:
                s_ref = t.result.score  # first stage: the initial path's (first) run
            if k == winner and t.result.ok:
                s_ref = t.result.score
        if s_ref is None:
            continue
        imps = {}
        for t, k in zip(stage, keys, strict=True):
            if t.result.ok:
                imps[k] = float(scoring.stage_improvement([t.result.score], s_ref, i_ps)[0])
                out.append((t, imps[k]))
        ok_keys = [k for k in dict.fromkeys(keys)
                   if k in imps and all(v > scoring.FAILURE_SCORE for v in runs[k])]
        if ok_keys:
            winner = max(ok_keys, key=lambda k: float(np.mean(runs[k])))
            i_ps = imps[winner]
            s_ref = runs[winner][-1]
    return out


def plot_scores(ax: plt.Axes, s: RunSummary) -> None:
    """Fig. 6.5a: stage improvement (6.1) [%] of each successful trial."""
    pairs = stage_improvements(s.trials)
    if not pairs:
        ax.text(0.5, 0.5, "no successful trial", ha="center", transform=ax.transAxes)
        return
    imp = np.array([v for _, v in pairs])
    ok = s.successes
    x = np.arange(1, imp.size + 1)
    for k in range(1, imp.size):
        colour = UP_COLOUR if imp[k] >= imp[k - 1] else DOWN_COLOUR
        ax.plot(x[k - 1: k + 1], imp[k - 1: k + 1], color=colour, lw=1.0)
    ax.plot(x, imp, ".", color="0.3", ms=3)
    ax.plot(x, filtered(imp, max(3, imp.size // 12)), color=FILTER_COLOUR, lw=2.2,
            label="filtered improvement")
    ax.axhline(0.0, color="0.5", lw=0.8, ls=":")
    failed = len(s.trials) - len(ok)
    ax.set_title(f"a) improvement, {len(ok)} successful trials ({failed} failed)")
    ax.set_xlabel("successful trial")
    ax.set_ylabel("improvement I (eq. 6.1) [%]")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)


def plot_forces(ax: plt.Axes, s: RunSummary) -> None:
    """Fig. 6.5b: contact force [N] against the path progress [%]."""
    for t in s.successes:
        f = t.result.forces
        ax.plot(np.linspace(0, 100, f.size), f, color=EXPLORED_COLOUR, lw=0.5, alpha=0.35)
    for runs, colour, label in ((s.initial, INITIAL_COLOUR, "initial"),
                                (s.best, FINAL_COLOUR, "final")):
        if runs.successful:
            f = runs.mean_forces()
            ax.plot(np.linspace(0, 100, f.size), f, color=colour, lw=1.8,
                    label=f"{label} (mean of {len(runs.successful)} runs)")
    ax.plot([], [], color=EXPLORED_COLOUR, label="explored")
    ax.set_title("b) contact force along the path")
    ax.set_xlabel("path progress [%]")
    ax.set_ylabel("contact force |F| [N]")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)


def plot_paths(ax: plt.Axes, s: RunSummary) -> None:
    """Fig. 6.5c: the paths [mm], top view (x, y of the path frame)."""
    seen: set[str] = set()
    for t in s.trials:
        key = json.dumps(t.result.path.positions.tolist())
        if key not in seen:
            seen.add(key)
            p = t.result.path.positions * 1000.0
            ax.plot(p[:, 0], p[:, 1], color=EXPLORED_COLOUR, lw=0.6, alpha=0.5)
    for runs, colour, label in ((s.initial, INITIAL_COLOUR, "initial"),
                                (s.best, FINAL_COLOUR, "final")):
        path = runs.path
        p = path.positions * 1000.0
        ax.plot(p[:, 0], p[:, 1], "-", color=colour, lw=1.8, label=label)
        mut = list(path.mutable_indices)
        fixed = [i for i in range(len(path)) if i not in mut]
        ax.plot(p[mut, 0], p[mut, 1], "o", color=colour, ms=4)
        ax.plot(p[fixed, 0], p[fixed, 1], "s", color=colour, ms=5, mfc="white")
    p0 = s.initial.path.positions * 1000.0
    ax.annotate("start", p0[0, :2], textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.annotate("end", p0[-1, :2], textcoords="offset points", xytext=(6, -10), fontsize=8)
    ax.plot([], [], color=EXPLORED_COLOUR, label="explored")
    ax.plot([], [], "s", color="0.3", mfc="white", label="fixed point")
    ax.plot([], [], "o", color="0.3", label="mutable point")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"c) paths, top view ({s.initial.path.frame})")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def force_stats(forces: np.ndarray) -> tuple[float, float, float]:
    """(peak [N], mean [N], population variance [N²]) of a force curve."""
    return float(forces.max()), float(forces.mean()), float(forces.var())


def table(s: RunSummary) -> str:
    """Table 6.1-style markdown rows for the initial and the learned path."""
    """Means over the path's successful runs; "runs" counts successful/all runs."""
    rows = ["| path | runs | learning time | force peak [N] | mean [N] | variance [N²] | score |",
            "|---|---|---|---|---|---|---|"]
    for label, runs, time_text in (("initial", s.initial, "—"),
                                   ("result", s.best, _hms(s.learning_time))):
        ok = runs.successful
        if ok:
            stats = np.mean([force_stats(r.result.forces) for r in ok], axis=0)
            cells = [f"{v:.3f}" for v in stats] + [f"{runs.mean_ok_score:.4g}"]
        else:
            cells = ["—", "—", "—", "failed"]
        rows.append(f"| {label} | {len(ok)}/{len(runs.records)} | {time_text} | "
                    + " | ".join(cells) + " |")
    return "\n".join(rows)


def _hms(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def write_report(run_dir: str | FsPath, out_dir: str | FsPath | None = None) -> list[FsPath]:
    """Write the PNG panels and report.md; returns the files written."""
    memory = RunMemory(run_dir)
    s = summarise_run(memory)
    out = FsPath(out_dir) if out_dir is not None else memory.run_dir
    out.mkdir(parents=True, exist_ok=True)
    written: list[FsPath] = []
    panels = (("scores.png", plot_scores), ("forces.png", plot_forces),
              ("paths.png", plot_paths))
    for name, plot in panels:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
        plot(ax, s)
        fig.tight_layout()
        fig.savefig(out / name)
        plt.close(fig)
        written.append(out / name)
    fig, axes = plt.subplots(1, 3, figsize=(18, 5.2), dpi=110)
    for ax, (_, plot) in zip(axes, panels, strict=True):
        plot(ax, s)
    name = s.initial.path.name or memory.run_dir.name
    fig.suptitle(f"Learning {name}: {len(s.trials)} trials", fontsize=13)
    fig.tight_layout()
    fig.savefig(out / "fig_6_5.png")
    plt.close(fig)
    written.append(out / "fig_6_5.png")
    kind = s.trials[0].score_kind
    gens = s.trials[-1].generation + 1
    s_init, s_best = s.initial.mean_ok_score, s.best.mean_ok_score
    reduction = ((1.0 - s_best / s_init) * 100.0 if s.initial.successful and s.best.successful
                 else float("nan"))
    text = "\n".join([
        f"# Learning report: {name}", "",
        f"Run directory: `{memory.run_dir}`  ", f"Score function: `{kind}`  ",
        f"Trials: {len(s.trials)} ({len(s.successes)} successful, "
        f"{len(s.trials) - len(s.successes)} failed) in {gens} generations  ",
        "Simulation faults: {} trials ended by one, {} re-run after one  ".format(
            *s.simulation_faults),
        f"|score| lowered by {reduction:.1f} % (initial {s_init:.4g}, result {s_best:.4g}, "
        f"means over successful runs"
        + (" of the evaluation after learning)" if s.evaluated else " during learning)"), "",
        table(s), "",
        "![fig 6.5](fig_6_5.png)", "",
    ])
    (out / "report.md").write_text(text)
    written.append(out / "report.md")
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="report", description="Write the fig. 6.5 panels (PNG) and a Table 6.1-style "
        "markdown table of a learning run directory.")
    parser.add_argument("run_dir", help="run directory holding trials.jsonl")
    parser.add_argument("--out", default=None, help="output directory (default: RUN_DIR)")
    args = parser.parse_args(argv)
    problem = missing_trials(FsPath(args.run_dir))
    if problem:
        print(f"report: {problem}", file=sys.stderr)
        return 1
    try:
        files = write_report(args.run_dir, args.out)
    except (ValueError, OSError) as error:
        print(f"report: {args.run_dir}: {error}", file=sys.stderr)
        return 1
    for f in files:
        print(f)
    return 0


def missing_trials(run_dir: FsPath) -> str:
    """Why `run_dir` holds no trials to report ('' when it has trials.jsonl with content)."""
    trials = RunMemory(run_dir).trials_file
    if not run_dir.is_dir():
        return f"{run_dir}: no such run directory"
    if not trials.is_file():
        return (f"{run_dir} has no trials: no {trials.name} in it (a learning run writes "
                "one line per trial there; is this the run directory?)")
    if trials.stat().st_size == 0:
        return f"{run_dir} has no trials yet: {trials} is empty"
    return ""


if __name__ == "__main__":
    raise SystemExit(main())
