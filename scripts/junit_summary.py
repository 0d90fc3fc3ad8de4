"""Aggregate JUnit XML files into one line of counts, or record one check as JUnit XML.

Usage:
  junit_summary.py RESULTS_DIR                       -> prints "N passed, N failed, N skipped"
  junit_summary.py --record FILE NAME pass|fail SECS -> writes a one-case JUnit file
"""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def count(results_dir: Path) -> tuple[int, int, int]:
    """Count passed, failed (failures + errors) and skipped test cases in every XML file."""
    passed = failed = skipped = 0
    for xml_file in sorted(results_dir.rglob("*.xml")):
        try:
            root = ET.parse(xml_file).getroot()
        except ET.ParseError:
            print(f"unreadable test result: {xml_file}")
            failed += 1
            continue
        for case in root.iter("testcase"):
            if case.find("failure") is not None or case.find("error") is not None:
                failed += 1
            elif case.find("skipped") is not None:
                skipped += 1
            else:
                passed += 1
    return passed, failed, skipped


def record(path: Path, name: str, outcome: str, seconds: str) -> None:
    suite = ET.Element("testsuite", name=name, tests="1")
    case = ET.SubElement(suite, "testcase", classname="checks", name=name, time=seconds)
    if outcome != "pass":
        ET.SubElement(case, "failure", message=f"{name} failed")
    ET.ElementTree(suite).write(path)


def main(argv: list[str]) -> int:
    if argv[:1] == ["--record"]:
        record(Path(argv[1]), argv[2], argv[3], argv[4])
        return 0
    passed, failed, skipped = count(Path(argv[0]))
    print(f"{passed} passed, {failed} failed, {skipped} skipped")
    return 1 if failed or passed == 0 else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
