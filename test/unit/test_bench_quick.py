"""Every benchmark runs: `python bench/<name>.py --quick` exits 0 and prints a table.

One test per file of bench/*.py (a new benchmark is covered without editing this file), each
run as a subprocess from an empty working directory with the package's environment. --quick is
the benchmark's own code path on a small sample (seconds; offline_bench, whose workers each
build a world, about a minute of CPU), so a benchmark that no longer matches the code it
measures fails here, not in `make bench`.

A table, as the benchmarks print them (find_tables), is one of
  * markdown: a header line of at least two cells (``| a | b |``), right below it a rule with
    as many cells, each of dashes (``|---|---|``, colons allowed), then at least one line with
    as many cells;
  * aligned: a header line of at least two fields apart by white space (``task   learner``),
    right below it a rule of dashes and spaces only (``--------``), then at least one
    non-blank line that is not a rule.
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
RULE = re.compile(r"^[\s-]*-{3,}[\s-]*$")  # an aligned table's rule
RULE_CELL = re.compile(r"^:?-{3,}:?$")  # a cell of a markdown table's rule


def _cells(line: str) -> list[str] | None:
    """The cells of a markdown table line, None if it is not one."""
    s = line.strip()
    if len(s) < 2 or not (s.startswith("|") and s.endswith("|")):
        return None
    return [c.strip() for c in s[1:-1].split("|")]


def _is_rule(line: str) -> bool:
    cells = _cells(line)
    return bool(RULE.match(line)) or (cells is not None
                                      and all(RULE_CELL.match(c) for c in cells))


def _rows(lines: list[str], width: int) -> list[str]:
    """The table rows at the top of `lines`: markdown lines of `width` cells (width 0: any
    non-blank line), up to a blank line, a rule or a line that does not fit."""
    rows = []
    for line in lines:
        if not line.strip() or _is_rule(line):
            break
        if width and len(_cells(line) or []) != width:
            break
        rows.append(line)
    return rows


def find_tables(text: str) -> list[tuple[str, list[str]]]:
    """(header, rows) of every table in `text` (the module docstring's definition)."""
    lines = text.splitlines()
    found = []
    for i in range(len(lines) - 2):
        header, rule = lines[i], lines[i + 1]
        if not header.strip() or _is_rule(header):
            continue
        cells, rule_cells = _cells(header), _cells(rule)
        if cells is not None:  # markdown
            if len(cells) < 2 or rule_cells is None or len(rule_cells) != len(cells) \
                    or not all(RULE_CELL.match(c) for c in rule_cells):
                continue
            rows = _rows(lines[i + 2:], len(cells))
        else:  # aligned
            if len(header.split()) < 2 or not RULE.match(rule):
                continue
            rows = _rows(lines[i + 2:], 0)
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
    assert find_tables("part time\n|---|---|\n| plan | 1.5 |") == []  # not markdown above
    assert find_tables("| a | b |\n|---|\n| 1 | 2 |") == []  # the rule's cells do not match
    assert find_tables("| a | b |\n--------\n| 1 | 2 |") == []


def _results_state() -> dict[str, int]:
    """Every file under bench/results/ and its modification time [ns]."""
    return {str(p.relative_to(RESULTS)): p.stat().st_mtime_ns
            for p in sorted(RESULTS.rglob("*")) if p.is_file()} if RESULTS.exists() else {}


def test_every_benchmark_file_is_found() -> None:
    names = {p.name for p in BENCHMARKS}
    assert {"core_bench.py", "learner_bench.py", "plan_bench.py", "sim_spread.py"} <= names
    assert names == {p.name for p in (ROOT / "bench").iterdir() if p.suffix == ".py"}
    missing = [p.name for p in BENCHMARKS if '"--quick"' not in p.read_text()]
    assert missing == [], f"benchmarks without a --quick option: {missing}"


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
