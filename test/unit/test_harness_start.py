"""The robot's start states of the harness (harness_learning.harness.start), without ROS: which
moves reach each sub-path's start from what the supervisor left, and what needs the operator."""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path as FsPath

import pytest

from harness_learning.harness import plan as harness_plan
from harness_learning.harness import start as hs

ROOT = FsPath(__file__).resolve().parents[2]
PLAN = harness_plan.load_plan(ROOT / "config" / "harness.yaml")
NAMES = ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]


def test_a_new_harness_learns_the_first_sub_path_from_the_harness_start_without_moves():
    assert hs.learning_start_moves(PLAN, "spc1", hs.HARNESS_START) == hs.StartMoves()
    assert not hs.learning_start_moves(PLAN, "spc1", hs.HARNESS_START).moves


def test_after_a_learning_the_next_start_is_its_learned_path_a_new_cable_re_grasped():
    moves = {b: hs.learning_start_moves(PLAN, b, hs.at_start(a))
             for a, b in pairwise(NAMES)}
    # sub-path 2: sub-path 1's learned path, the fingers never let go
    for name in ("spc2", "tpc2", "epc2"):
        assert moves[name] == hs.StartMoves(execute=(NAMES[NAMES.index(name) - 1],)), name
    # a cable's first sub-path: the previous cable's sub-path 2, then release and grasp
    assert moves["tpc1"] == hs.StartMoves(execute=("spc2",), regrasp=True)
    assert moves["epc1"] == hs.StartMoves(execute=("tpc2",), regrasp=True)
    assert all(m.moves and not m.confirm for m in moves.values())


def test_already_there_needs_nothing():
    assert hs.learning_start_moves(PLAN, "tpc2", hs.at_start("tpc2")) == hs.StartMoves()


def test_a_resume_or_any_other_board_waits_for_the_operator():
    for name in NAMES:
        assert hs.learning_start_moves(PLAN, name, None) == hs.StartMoves(confirm=True), name
    # not the sub-path just before: the board cannot be taken there by one learned path
    assert hs.learning_start_moves(PLAN, "tpc2", hs.at_start("spc2")).confirm
    assert hs.learning_start_moves(PLAN, "spc2", hs.HARNESS_START).confirm


def test_the_final_run_starts_from_the_harness_start_else_the_operator_confirms():
    assert hs.final_start_moves(PLAN, 0, hs.HARNESS_START) == hs.StartMoves()
    # after the learning every cable is routed: the board is not the harness start
    assert hs.final_start_moves(PLAN, 0, hs.at_start("epc2")).confirm
    assert hs.final_start_moves(PLAN, 0, None).confirm
    assert hs.final_start_moves(PLAN, 1, hs.HARNESS_START).confirm
    with pytest.raises(ValueError, match=r"cable index 3 outside 0\.\.2"):
        hs.final_start_moves(PLAN, 3, None)


def test_an_unknown_sub_path_is_refused_naming_it():
    with pytest.raises(KeyError, match="'xpc1' is not a sub-path"):
        hs.learning_start_moves(PLAN, "xpc1", None)


def test_the_operator_is_told_each_cable_and_where_the_fingers_hold(tmp_path):
    tpc2 = PLAN.sub_paths[3]
    best = {s.name: str(tmp_path / s.name / "best_path.yaml") for s in PLAN.sub_paths}
    lines = hs.describe_learning_start(PLAN, "tpc2", best)
    assert len(lines) == 3
    assert lines[0].startswith("cable spc: routed through clip1 and clip2")
    assert str(tmp_path / "spc1" / "best_path.yaml") in lines[0]
    assert str(tmp_path / "spc2" / "best_path.yaml") in lines[0]
    x, y, z = tpc2.task.start
    assert lines[1].startswith("cable tpc: in clip1 as tpc1's learned path leaves it")
    assert f"tpc2's start ({x:.3f}, {y:.3f}, {z:.3f}) m in panda_link0" in lines[1]
    assert lines[2] == "cable epc: not routed, where it lies at the harness start"
    no_best = "config/tasks/spc2.yaml (its initial path: no successful trial)"
    named = hs.describe_learning_start(PLAN, "tpc2", {**best, "spc2": no_best})
    assert no_best in named[0] and str(tmp_path / "spc2" / "best_path.yaml") not in named[0]
    assert str(tmp_path / "spc1" / "best_path.yaml") in named[0]
    first = hs.describe_learning_start(PLAN, "spc1", {})
    assert first[0].startswith("cable spc: not routed; the fingers closed on it at spc1's")
    assert [line.split(":")[0] for line in first] == ["cable spc", "cable tpc", "cable epc"]
    assert all("not routed" in line for line in first)


def test_the_final_run_resumed_at_a_cable_names_the_routed_ones():
    lines = hs.describe_final_start(PLAN, 1)
    assert lines[0] == "cable spc: routed through clip1 and clip2 by the final run"
    assert lines[1].startswith("cable tpc: not routed; the fingers closed on it at tpc1's start")
    assert lines[2].startswith("cable epc: not routed")
    assert all("not routed" in line for line in hs.describe_final_start(PLAN, 0))
