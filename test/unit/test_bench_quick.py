"""Every benchmark runs: `python bench/<name>.py --quick` exits 0 and prints a table.

One test per file of bench/*.py (a new benchmark is covered without editing this file), each
run as a subprocess from an empty working directory with the package's environment. --quick is
the benchmark's own code path on a small sample (seconds; the simulation's at most ~30 s of CPU),
so a benchmark that no longer matches the code it measures fails here, not in `make bench`.

A table, as the benchmarks print them (find_tables):
  * a header line: at least two columns, either markdown cells (``| a | b |``) or fields
    apart by white space (``task   initial   learner``);
  * right below it a rule: only ``-``, ``|``, ``:``, ``+`` and spaces, with at least three
    ``-`` (``|---|---|`` or ``--------``);
  * right below that at least one row: a non-blank line that is not a rule; below a markdown
    header a row is a markdown line with as many cells as the header.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = sorted((ROOT / "bench").glob("*.py"))
RESULTS = ROOT / "bench" / "results"  # stored measurements: a quick run never touches them
TIMEOUT = 600.0  # [s] wall per benchmark: ~20x its quick CPU time, for a loaded machine
RULE = re.compile(r"^[\s|:+-]*-{3,}[\s|:+-]*$")


def _cells(line: str) -> list[str] | None:
    """The cells of a markdown table line, None if it is not one."""
    s = line.strip()
    if len(s) < 2 or not (s.startswith("|") and s.endswith("|")):
        return None
    return [c.strip() for c in s[1:-1].split("|")]


def _columns(line: str) -> int:
    """How many columns a header line has: markdown cells, else white-space separated fields."""
    cells = _cells(line)
    return len(cells) if cells is not None else len(line.split())


def find_tables(text: str) -> list[tuple[str, list[str]]]:
    """(header, rows) of every table in `text` (the module docstring's definition)."""
    lines = text.splitlines()
    found = []
    for i in range(len(lines) - 2):
        header, rule = lines[i], lines[i + 1]
        if not header.strip() or RULE.match(header) or not RULE.match(rule):
            continue
        if _columns(header) < 2:
            continue
        width = len(_cells(header) or [])
        rows = []
        for line in lines[i + 2:]:
            if not line.strip() or RULE.match(line):
                break
            if width and len(_cells(line) or []) != width:
                break
            rows.append(line)
        if rows:
            found.append((header, rows))
    return found


def test_a_table_is_a_header_a_rule_and_rows() -> None:
    markdown = "intro\n| set | ms |\n|---|---|\n| joint | 0.1 |\n| board | 0.2 |\nnote"
    assert find_tables(markdown) == [("| set | ms |", ["| joint | 0.1 |", "| board | 0.2 |"])]
    aligned = "task   learner  seeds\n----------------------\nspc1   ga           3\n\nend"
    assert find_tables(aligned) == [("task   learner  seeds", ["spc1   ga           3"])]


def test_log_lines_headers_without_rows_and_ragged_rows_are_no_table() -> None:
    assert find_tables("trial 1/2 score -354.8\nprogress 1/2 (50 %)\nwrote x.json") == []
    assert find_tables("| a | b |\n|---|---|\n\nlater text") == []  # no row
    assert find_tables("| a | b |\n|---|---|\n| only one cell |") == []  # cells do not match
    assert find_tables("single\n------\nrow") == []  # one column
    assert find_tables("----\n----\n| a |") == []  # a rule is no header


def _results_state() -> dict[str, int]:
    """Every file under bench/results/ and its modification time [ns]."""
    return {str(p.relative_to(RESULTS)): p.stat().st_mtime_ns
            for p in sorted(RESULTS.rglob("*")) if p.is_file()} if RESULTS.exists() else {}


def test_every_benchmark_file_is_found() -> None:
    names = {p.name for p in BENCHMARKS}
    assert {"core_bench.py", "learner_bench.py", "plan_bench.py", "sim_spread.py"} <= names


@pytest.mark.parametrize("bench", BENCHMARKS, ids=[p.stem for p in BENCHMARKS])
def test_quick_mode_exits_zero_and_prints_a_table(bench: Path, tmp_path: Path) -> None:
    before = _results_state()
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, str(bench), "--quick"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=TIMEOUT,
                          env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")},
                          check=False)
    wall = time.perf_counter() - t0
    tail = f"stdout:\n{done.stdout[-3000:]}\nstderr:\n{done.stderr[-3000:]}"
    assert done.returncode == 0, f"{bench.name} --quick exited {done.returncode} after " \
                                 f"{wall:.0f} s\n{tail}"
    assert find_tables(done.stdout), f"{bench.name} --quick printed no table\n{tail}"
    assert sorted(p.name for p in tmp_path.iterdir()) == [], \
        f"{bench.name} --quick left files in its working directory"
    assert _results_state() == before, f"{bench.name} --quick changed bench/results/"
