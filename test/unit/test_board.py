"""harness_learning.board.layout: the board's types and loader, outside the simulator."""

import copy
import subprocess
import sys

import pytest
import yaml

from harness_learning.board.layout import (
    Board,
    BoardConfigError,
    board_from_dict,
    default_board_yaml,
)


@pytest.fixture(scope="module")
def raw() -> dict:
    with open(default_board_yaml()) as fh:
        return yaml.safe_load(fh)


def test_the_package_board_loads_with_its_cables_and_clips(raw: dict) -> None:
    board = board_from_dict(raw)
    assert isinstance(board, Board)
    assert set(board.cables) == set(raw["cables"])
    assert set(board.clips) == set(raw["clips"])
    for clip in board.clips.values():
        assert all(r in board.cables for r in clip.routing)


def test_board_and_scene_do_not_import_the_simulator() -> None:
    code = ("import sys, harness_learning.board.layout, harness_learning.board.scene; "
            "sys.exit(any(m.startswith(('harness_learning.sim', 'mujoco', 'rospy')) "
            "for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("edit, needle", [
    (lambda r: r["cables"]["spc"].__setitem__("length", "long"), "cables.spc.length = 'long'"),
    (lambda r: r["cables"]["spc"].__setitem__("diameter", -0.01), "cables.spc.diameter = -0.01"),
    (lambda r: r["clips"]["clip1"].__setitem__("routing", ["nope"]), "unknown cable name 'nope'"),
    (lambda r: r["clips"]["clip1"].__setitem__("position", [5.0, 5.0]), "clips.clip1.position"),
    (lambda r: r["board"].pop("cell"), "board.cell: missing"),
    (lambda r: r["cables"]["tpc"].__setitem__("rgb", "x" * 1000), "cables.tpc.rgb"),
])
def test_bad_board_entries_name_field_and_value(raw: dict, edit, needle: str) -> None:
    bad = copy.deepcopy(raw)
    edit(bad)
    with pytest.raises(BoardConfigError) as err:
        board_from_dict(bad)
    assert needle in str(err.value)
    assert len(str(err.value)) < 400
