"""The project speaks of itself: no numbered round of work or issue number as the reason for
code, and no long module without the reason for its length at its top."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: A reference to bookkeeping no reader can look up: "issue 13", "session 7", "round 2",
#: "stop 23", "(#14)".
BOOKKEEPING = re.compile(r"\b(issues?|sessions?|rounds?|stops?)\s+#?\d+\b(?![.,]\d)|\(#\d+\)", re.I)
TEXT_SUFFIXES = {".py", ".md", ".launch", ".test", ".yaml", ".sh", ".cmake", ".txt", ".cpp",
                 ".hpp", ".xml", ".toml", ".rviz", ""}
SKIPPED = ("bench/results/",)  # stored measurements, written by the benchmarks
LONG_MODULE = 420  # lines; ~400 is the project's size for one module


def tracked_text_files() -> list[Path]:
    names = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    return [ROOT / n for n in names if Path(n).suffix in TEXT_SUFFIXES
            and not n.startswith(SKIPPED) and (ROOT / n).is_file()]


def bookkeeping_references(text: str) -> list[str]:
    return [m.group(0) for m in BOOKKEEPING.finditer(text)]


def test_no_file_names_an_issue_or_a_round_of_work() -> None:
    found = []
    for path in tracked_text_files():
        if path.name == Path(__file__).name:  # its examples of what it refuses
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            found += [f"{path.relative_to(ROOT)}:{number}: {ref}"
                      for ref in bookkeeping_references(line)]
    assert found == []


def test_the_check_sees_what_it_must() -> None:
    assert bookkeeping_references("the harness (issue 13) and session 7's run, (#14)") == [
        "issue 13", "session 7", "(#14)"]
    assert bookkeeping_references("a ROS session, 13 issues, round trip, stop 0.5 s") == []


def test_a_long_module_says_why_at_its_top() -> None:
    long = []
    for path in tracked_text_files():
        if path.suffix != ".py":
            continue
        text = path.read_text(encoding="utf-8")
        if text.count("\n") <= LONG_MODULE:
            continue
        doc = ast.get_docstring(ast.parse(text)) or ""
        if "over 400 lines" not in doc.lower():
            long.append(f"{path.relative_to(ROOT)} ({text.count(chr(10))} lines)")
    assert long == []
