"""Path model and task files: reconstruction, round trips, validation, concatenation."""

from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml

from harness_learning.tasks import path as hp

TASK = {
    "name": "spc1", "cable": "spc", "clip": "clip1", "frame": "panda_link0",
    "orientation": [1.0, 0.0, 0.0, 0.0], "speed": 0.05, "n_points": 10,
    "start": [0.45, 0.20, 0.03], "end": [0.55, -0.05, 0.02], "default_bound": 0.03,
    "reconstructed_mutable": True,
    "waypoints": [
        {"index": 4, "position": [0.5, 0.15, 0.08], "mutable": True, "bound": 0.04},
        {"index": 8, "position": [0.54, -0.02, 0.05], "mutable": False},
    ],
    "picture_position": [0.35, 0.35, 0.35], "initial_state": None,
}


def task_with(**changes):
    d = yaml.safe_load(yaml.safe_dump(TASK))
    d.update(changes)
    return d


def write(tmp_path: FsPath, d) -> FsPath:
    f = tmp_path / f"{d.get('name', 'task')}.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


def test_non_imposed_points_are_equidistant_on_the_segments_between_imposed_ones():
    path = hp.task_from_dict(TASK).initial_path
    pos = path.positions
    assert pos.shape == (10, 3)
    np.testing.assert_allclose(pos[0], TASK["start"])
    np.testing.assert_allclose(pos[4], [0.5, 0.15, 0.08])
    np.testing.assert_allclose(pos[8], [0.54, -0.02, 0.05])
    np.testing.assert_allclose(pos[9], TASK["end"])
    # start..4: 4 equal steps; 4..8: 4 equal steps; 8..9 adjacent.
    np.testing.assert_allclose(pos[2], (pos[0] + pos[4]) / 2)
    np.testing.assert_allclose(pos[1], pos[0] + (pos[4] - pos[0]) / 4)
    np.testing.assert_allclose(pos[7], pos[4] + 3 * (pos[8] - pos[4]) / 4)
    steps = np.linalg.norm(np.diff(pos[0:5], axis=0), axis=1)
    np.testing.assert_allclose(steps, steps[0])


def test_mutability_and_bounds_follow_the_task():
    path = hp.task_from_dict(TASK).initial_path
    assert path.mutable_indices == (1, 2, 3, 4, 5, 6, 7)
    assert [wp.bound for wp in path.waypoints] == [0, .03, .03, .03, .04, .03, .03, .03, 0, 0]
    assert [wp.imposed for wp in path.waypoints] == [True, False, False, False, True,
                                                     False, False, False, True, True]
    fixed = hp.task_from_dict(task_with(reconstructed_mutable=False)).initial_path
    assert fixed.mutable_indices == (4,)


def test_task_yaml_round_trip(tmp_path):
    task = hp.load_task(write(tmp_path, TASK))
    out = tmp_path / "again.yaml"
    hp.save_task(task, out)
    assert hp.load_task(out) == task
    assert hp.load_task(out).initial_path == task.initial_path


def test_learned_path_saved_as_task_reloads_the_same_positions(tmp_path):
    task = hp.task_from_dict(TASK)
    moved = task.initial_path.moved(2, [0.48, 0.17, 0.06])
    hp.save_task(task.with_path(moved), tmp_path / "best.yaml")
    again = hp.load_task(tmp_path / "best.yaml").initial_path
    np.testing.assert_array_equal(again.positions, moved.positions)
    assert again.mutable_indices == moved.mutable_indices


@pytest.mark.parametrize(("changes", "message"), [
    ({"colour": "red"}, "unknown key 'colour'"),
    ({"n_points": 2}, "n_points must be an integer >= 3"),
    ({"n_points": 7}, "waypoints[1].index 8 out of range 1..5 (n_points 7)"),
    ({"speed": float("nan")}, "speed must be a finite number, got nan"),
    ({"speed": -0.1}, "speed must be > 0 m/s, got -0.1"),
    ({"start": [0.4, float("inf"), 0.0]}, "start[1] must be a finite number, got inf"),
    ({"end": [0.4, 0.1]}, "end must be a list of 3 numbers"),
    ({"orientation": [1.0, 1.0, 0.0, 0.0]}, "unit quaternion"),
    ({"default_bound": -0.01}, "default_bound must be >= 0 m"),
    ({"waypoints": [{"index": 0, "position": [0.4, 0.2, 0.03], "mutable": True}]},
     "index 0 is the start, which is fixed"),
    ({"waypoints": [{"index": 9, "position": [0.4, 0.2, 0.03], "mutable": True}]},
     "index 9 is the end, which is fixed"),
    ({"waypoints": [{"index": 3, "position": [0.4, 0.2, 0.03], "mutable": True, "size": 1}]},
     "waypoints[0]: unknown key 'size'"),
    ({"waypoints": [{"index": 3, "position": [0.4, 0.2, 0.03]}]},
     "waypoints[0]: missing key 'mutable'"),
    ({"waypoints": [{"index": 3, "position": [0.4, 0.2, 0.03], "mutable": "yes"}]},
     "waypoints[0].mutable must be true or false, got 'yes'"),
    ({"waypoints": [{"index": 3, "position": [0, 0, 0], "mutable": True},
                    {"index": 3, "position": [0, 0, 1], "mutable": True}]},
     "waypoints[1].index 3 repeats waypoints[0].index"),
])
def test_invalid_task_files_name_the_key_and_value(tmp_path, changes, message):
    with pytest.raises(ValueError) as err:
        hp.load_task(write(tmp_path, task_with(**changes)))
    assert message in str(err.value)
    assert "spc1.yaml" in str(err.value)


def test_missing_key_is_named():
    d = task_with()
    del d["clip"]
    with pytest.raises(ValueError, match="missing key 'clip'"):
        hp.task_from_dict(d)


def test_start_and_end_of_a_path_cannot_be_mutable():
    wps = (hp.Waypoint((0, 0, 0), mutable=True, bound=0.01), hp.Waypoint((1, 0, 0)))
    with pytest.raises(ValueError, match="the start of path .* must be fixed"):
        hp.Path(wps)
    with pytest.raises(ValueError, match="the end of path .* must be fixed"):
        hp.Path(wps[::-1])


def test_moved_refuses_fixed_points_and_positions_outside_the_box():
    path = hp.task_from_dict(TASK).initial_path
    with pytest.raises(ValueError, match="waypoint 8 of path 'spc1' is fixed"):
        path.moved(8, path.waypoints[8].position)
    centre = np.asarray(path.waypoints[4].centre)
    with pytest.raises(ValueError, match="outside its box"):
        path.moved(4, centre + np.array([0.041, 0, 0]))
    inside = path.moved(4, centre + np.array([0.04, -0.04, 0.0]))
    assert inside.waypoints[4].centre == path.waypoints[4].centre
    assert path.positions[4].tolist() == list(centre)  # the original is unchanged


def test_dict_round_trip_is_exact():
    path = hp.task_from_dict(TASK).initial_path.moved(3, [0.4871234567, 0.16, 0.07])
    assert hp.Path.from_dict(yaml.safe_load(yaml.safe_dump(path.to_dict()))) == path


def test_concatenate_joins_sub_paths_at_the_shared_point():
    first = hp.task_from_dict(TASK).initial_path
    second = hp.task_from_dict(task_with(
        name="spc2", start=TASK["end"], end=[0.6, -0.2, 0.02], n_points=6, waypoints=[],
        speed=0.03)).initial_path
    whole = hp.concatenate([first, second])
    assert len(whole) == 10 + 6 - 1
    assert whole.name == "spc1+spc2"
    assert whole.speed == 0.03
    np.testing.assert_array_equal(whole.positions[:10], first.positions)
    np.testing.assert_array_equal(whole.positions[9:], second.positions)


def test_concatenate_refuses_a_gap():
    first = hp.task_from_dict(TASK).initial_path
    second = hp.task_from_dict(task_with(name="spc2", start=[0.56, -0.05, 0.02],
                                         waypoints=[])).initial_path
    with pytest.raises(ValueError, match=r"sub-path 1 \('spc2'\) starts 0.010000 m away"):
        hp.concatenate([first, second])
