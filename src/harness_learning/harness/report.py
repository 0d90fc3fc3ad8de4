"""The harness report of a harness directory (harness_learning.harness.directory).

Writes ``DIR/report.md``: the thesis' Table 6.1 with two rows per sub-path (I: its initial path,
R: its learned path; learning time, trials, force peak [N], mean [N], variance [N²] and score,
means over the path's successful runs), the reduction of |score|, links to each sub-path's
fig. 6.5 panels (report.write_report in ``DIR/<task>/``), the final run's force profile per
cable (``DIR/final_forces.png``) and its insertion result. :func:`main` is
``rosrun harness_learning report DIR``: the harness report when DIR holds a harness, else
report.main's (one run directory).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml

from harness_learning.harness.directory import FINAL_DIR, FINAL_FILE, PLAN_FILE, STATE_FILE
from harness_learning.learning import report
from harness_learning.learning.memory import RunMemory


def is_harness(directory: str | FsPath) -> bool:
    """True when `directory` holds a harness (its plan and state files)."""
    d = FsPath(directory)
    return (d / STATE_FILE).is_file() and (d / PLAN_FILE).is_file()


def _row(label: str, runs: report.PathRuns, time_text: str) -> str:
    ok = runs.successful
    if not ok:
        return f"| {label} | {time_text} | 0/{len(runs.records)} | — | — | — | failed |"
    peak, mean, var = np.mean([report.force_stats(r.result.forces) for r in ok], axis=0)
    return (f"| {label} | {time_text} | {len(ok)}/{len(runs.records)} | {peak:.3f} | "
            f"{mean:.3f} | {var:.3f} | {runs.mean_ok_score:.4g} |")


def table_6_1(root: FsPath, names: list[str]) -> tuple[str, list[str]]:
    """The twelve-row table and one line per sub-path with its |score| reduction."""
    rows = ["| sub-path | learning time | runs (ok/all) | force peak [N] | mean [N] | "
            "variance [N²] | score |", "|---|---|---|---|---|---|---|"]
    notes = []
    for name in names:
        memory = RunMemory(root / name)
        trials = memory.read_trials(repair=False)
        if not trials:
            rows += [f"| {name} I | — | — | — | — | — | not learned |",
                     f"| {name} R | — | — | — | — | — | not learned |"]
            continue
        s = report.summarise_run(memory)
        rows.append(_row(f"{name} I", s.initial, "—"))
        rows.append(_row(f"{name} R", s.best, f"{report._hms(s.learning_time)} "
                                              f"({len(trials)} trials)"))
        if s.initial.successful and s.best.successful:
            cut = (1.0 - s.best.mean_ok_score / s.initial.mean_ok_score) * 100.0
            notes.append(f"- {name}: |score| lowered by {cut:.1f} % in {len(trials)} trials "
                         f"([fig 6.5]({name}/fig_6_5.png))")
        else:
            notes.append(f"- {name}: no successful initial or learned path to compare")
    return "\n".join(rows), notes


def final_section(root: FsPath) -> list[str]:
    """The final run's lines: per cable its success and every insertion checked, the figure."""
    file = root / FINAL_DIR / FINAL_FILE
    if not file.is_file():
        return ["The final run has not run yet."]
    import json

    records = [json.loads(x) for x in file.read_text().splitlines() if x.strip()]
    lines = ["| cable | executed | duration [s] | force peak [N] | insertions confirmed |",
             "|---|---|---|---|---|"]
    for r in records:
        forces = np.asarray(r["forces"], dtype=float)
        peak = f"{forces.max():.3f}" if forces.size else "—"
        ok = [k for k, v in r["insertions"].items() if v]
        missing = [k for k, v in r["insertions"].items() if not v]
        text = ", ".join(ok) + (f"; NOT: {', '.join(missing)}" if missing else "")
        lines.append(f"| {r['cable']} | {'yes' if r['success'] else 'no: ' + r['message'][:80]}"
                     f" | {r['duration']:.2f} | {peak} | {text} |")
    if records:
        fig, axes = plt.subplots(1, len(records), figsize=(5 * len(records), 3.6), dpi=110,
                                 squeeze=False)
        for ax, r in zip(axes[0], records, strict=True):
            forces = np.asarray(r["forces"], dtype=float)
            ax.plot(np.linspace(0.0, 100.0, forces.size), forces, color=report.FINAL_COLOUR)
            ax.set_title(f"final run: {r['cable']} ({' + '.join(r['tasks'])})")
            ax.set_xlabel("path progress [%]")
            ax.set_ylabel("contact force [N]")
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(root / "final_forces.png")
        plt.close(fig)
        lines += ["", "![final run forces](final_forces.png)"]
    return lines


def write_harness_report(root: str | FsPath) -> FsPath:
    """Each sub-path's fig. 6.5 panels and DIR/report.md (see the module docstring)."""
    root = FsPath(root)
    plan = yaml.safe_load((root / PLAN_FILE).read_text())
    names = [n for c in plan["cables"] for n in c["sub_paths"]]
    for name in names:
        if not report.missing_trials(root / name):
            report.write_report(root / name)
    table, notes = table_6_1(root, names)
    text = "\n".join([f"# Harness report: {root}", "",
                      "Table 6.1: I the initial path, R the learned path of each sub-path "
                      "(means over each path's successful runs).", "", table, "", *notes, "",
                      "## Final run", "", *final_section(root), ""])
    (root / "report.md").write_text(text)
    return root / "report.md"


def main(argv: Sequence[str] | None = None) -> int:
    """``report DIR [--out OUT]``: the harness report of a harness directory, else the report
    of one run directory (harness_learning.learning.report.main)."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) == 1 and is_harness(args[0]):
        print(write_harness_report(args[0]))
        return 0
    return report.main(args)
