"""The supervisor's typed parameters and the launch's exit status (no ROS master)."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness_learning.learning.learners import load_learner_config
from harness_learning.ros.launcher import exit_status, node_name, parse_args
from harness_learning.ros.supervisor_params import SupervisorParams

REQUIRED = {"task_file": "t.yaml", "run_dir": "/tmp/x", "learner_config": "l.yaml",
            "camera_config": "c.yaml"}


@pytest.mark.parametrize(("name", "value", "message"), [
    ("sim", "yes", "~sim must be bool, got 'yes'"),
    ("budget", 2.5, "~budget must be int, got 2.5"),
    ("budget", True, "~budget must be int, got True"),
    ("lift", "0.05", "~lift must be float, got '0.05'"),
    ("retry_on", ("a", 1), "~retry_on must be a list of strings"),
    ("budget", -1, "~budget must be an integer >= 0, got -1"),
    ("server_wait", -1.0, r"~server_wait must be in \[0.0, 3600.0\], got -1.0"),
    ("heartbeat_timeout", 0.1, r"~heartbeat_timeout must be in \[0.5, 600.0\]"),
    ("task_file", "", "~task_file must be set"),
    ("learner", "foo",
     "~learner must be one of ga, cmaes, bo, profile, random or empty .*, got 'foo'"),
    ("learner", 3, "~learner must be str, got 3"),
])
def test_a_bad_parameter_is_named_with_its_value(name, value, message):
    with pytest.raises(ValueError, match=message):
        SupervisorParams(**{**REQUIRED, name: value})


def test_a_long_value_is_quoted_short():
    with pytest.raises(ValueError) as error:
        SupervisorParams(**REQUIRED, record="x" * 100_000)
    assert len(str(error.value)) < 300


def test_defaults_and_ints_for_floats():
    params = SupervisorParams(**REQUIRED, server_wait=30, lift=0)
    assert not params.record and params.heartbeat_timeout == 5.0 and params.server_wait == 30
    assert "/camera_node/mask" in params.bag_topics


def test_the_learner_overrides_replace_the_config_only_where_set():
    """learn.launch's learner:=, population:=, elite:=, seed:= as the supervisor loads the
    learner config with them (Supervisor._learner_config)."""
    config = "config/learner.yaml"
    default = load_learner_config(config)
    params = SupervisorParams(**REQUIRED)
    assert load_learner_config(config, **params.learner_overrides()) == default
    bo = SupervisorParams(**REQUIRED, learner="bo", population=4, elite=2, seed=3)
    loaded = load_learner_config(config, **bo.learner_overrides())
    assert (loaded.kind, loaded.population, loaded.elite, loaded.seed) == ("bo", 4, 2, 3)
    assert loaded.batch == default.batch


def test_node_names_of_roslaunch_processes():
    assert node_name("/sim_node-2") == "sim_node"
    assert node_name("supervisor-13") == "supervisor"
    assert node_name("learning_server") == "learning_server"


def test_the_launch_fails_when_a_required_node_other_than_a_finished_supervisor_ends():
    required = {"sim_node", "supervisor"}
    assert exit_status([("supervisor", 0)], required) == (0, "")
    assert exit_status([], required) == (0, "")  # interrupted (Ctrl-C)
    # A respawned learning_server's deaths do not count; the supervisor then finishes.
    assert exit_status([("learning_server", -9), ("supervisor", 0)], required) == (0, "")
    status, why = exit_status([("sim_node", -9), ("supervisor", 0)], required)
    assert status == 1 and "sim_node" in why and "signal 9" in why
    status, why = exit_status([("supervisor", 1)], required)
    assert status == 1 and "supervisor" in why and "exit status 1" in why


def test_launch_arguments_are_name_value_pairs():
    assert parse_args(["task:=spc1", "budget:=3"]) == (["task:=spc1", "budget:=3"], None)
    assert parse_args(["-p", "11411", "task:=spc1"]) == (["task:=spc1"], 11411)
    with pytest.raises(SystemExit, match="name:=value"):
        parse_args(["--screen"])
    with pytest.raises(SystemExit, match="port number"):
        parse_args(["task:=spc1", "-p"])


@pytest.mark.parametrize(("launch", "node"), [("learn.launch", "supervisor"),
                                              ("harness.launch", "harness_supervisor")])
@pytest.mark.parametrize(("user", "expected"), [(None, "1"), ("3", "3")])
def test_the_learner_node_runs_one_blas_thread_unless_the_user_chose(monkeypatch, launch, node,
                                                                    user, expected):
    """OpenBLAS threads on a shared 2-core machine made a 100x100 solve 180x slower (a bo model
    fit took up to 3.7 s at 120 trials instead of 0.15 s: bench/supervisor_bench.py)."""
    import roslaunch.config

    if user is None:
        monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", user)
    root = Path(__file__).resolve().parents[2]
    config = roslaunch.config.load_config_default([str(root / "launch" / launch)], None,
                                                  verbose=False)
    env = {n.name: dict(n.env_args) for n in config.nodes}
    assert env[node].get("OPENBLAS_NUM_THREADS") == expected
