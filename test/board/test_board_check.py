"""board_check on the thesis' board in the simulation: the six generated sub-paths inserted (the
world's truth and the top camera agree), each from the state the earlier ones leave, earlier
insertions kept, and the final run routing all three cables.

Not in the unit suite (test/unit): the run takes 67 s CPU (148 s wall at load 8 on the 2-core
box), more than a unit test may cost. `make board-check` runs it.
"""

from __future__ import annotations

import json
import subprocess

import pytest

from harness_learning.board.layout import default_board_yaml

BOARD = default_board_yaml()


def test_board_check_inserts_chains_and_routes_the_thesis_board(tmp_path) -> None:
    out = subprocess.run(["rosrun", "harness_learning", "board_check", str(BOARD), "--json",
                          str(tmp_path / "check.json")], capture_output=True, text=True,
                         timeout=600, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stdout + out.stderr
    check = json.loads((tmp_path / "check.json").read_text())
    rows = check["sub_paths"]
    assert [r["task"] for r in rows] == ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]
    for r in rows:
        assert r["inserted"] and r["camera_inserted"] and r["earlier_kept"], r
        assert 0.0 < r["peak"] < 60.0 and r["score"] == pytest.approx(
            -r["peak"] * r["mean"] * r["variance"], rel=1e-6)
    assert check["final_run"] == {c: {"clip1": True, "clip2": True}
                                  for c in ("spc", "tpc", "epc")}
    assert check["passed"] and check["not_run"] == []
