"""Which failed moves the supervisor's cells make again (cells.retry_fault): a trial's
ExecutePath and take_static's picture move (the supervisor's first move, commit 9c8c43a) are
made again after a stream fault that is no fault of the move (SupervisorParams.retry_on), at
most max_retries times; any other failure stands at once (take_static then ends the
supervisor: 'could not reach the picture pose for the static frame', exit status 1).

The failure messages are the real ones: made by execution.fresh_start_state and
execution.ForceRecorder (the learning server's own rules), prefixed as arm_client.move_to
reports a MoveTo failure, and the server's stream-gap texts (ArmChannel._gap_failure).
"""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning import core
from harness_learning.execution.force_recording import ForceRecorder
from harness_learning.execution.planning import fresh_start_state
from harness_learning.execution.validation import GoalError
from harness_learning.ros.cells import retry_fault
from harness_learning.ros.supervisor_params import SupervisorParams

PARAMS = SupervisorParams(task_file="spc1.yaml", run_dir="/tmp/run", learner_config="ga.yaml",
                          camera_config="camera.yaml")  # the defaults: max_retries 2


def _goal_error(stamp: float | None) -> str:
    """The server's start-state refusal (a 'joint states stale' or 'no /joint_states')."""
    with pytest.raises(GoalError) as caught:
        fresh_start_state(stamp, 10.0, 10.5, 0.2)
    return str(caught.value)


STALE = "move_to: " + _goal_error(9.7)
NONE_YET = "move_to: " + _goal_error(None)
SENSOR_GAP = ("move_to: sensor timeout: no wrench on /ft_sensor/wrench for 0.412 s > "
              "sensor_timeout 0.2 s")
JOINT_GAP = ("joint states stale: no /joint_states for 0.305 s > joint_state_timeout 0.2 s")


def _force_limit() -> str:
    recorder = ForceRecorder(d_sc=0.09, force_limit=60.0, core=core)
    message = recorder.add(np.array([0.0, 0.0, 500.0, 0.0, 0.0, 0.0]), stamp=12.0)
    assert message is not None
    return "move_to: " + message


def test_the_default_retry_on_names_the_three_stream_faults() -> None:
    assert PARAMS.max_retries == 2
    assert PARAMS.retry_on == ("sensor timeout", "joint states stale", "no /joint_states")


@pytest.mark.parametrize(("failure", "fault"), [
    (STALE, "joint states stale"), (NONE_YET, "no /joint_states"),
    (SENSOR_GAP, "sensor timeout"), (JOINT_GAP, "joint states stale")])
def test_a_stream_fault_is_made_again_while_retries_are_left(failure: str, fault: str) -> None:
    for attempt in range(PARAMS.max_retries):
        assert retry_fault(failure, PARAMS.retry_on, attempt, PARAMS.max_retries) == fault


@pytest.mark.parametrize("failure", [STALE, NONE_YET, SENSOR_GAP, JOINT_GAP])
def test_the_last_attempt_stands_whatever_its_failure(failure: str) -> None:
    assert retry_fault(failure, PARAMS.retry_on, PARAMS.max_retries, PARAMS.max_retries) is None
    assert retry_fault(failure, PARAMS.retry_on, 0, 0) is None  # max_retries 0: never again


def test_the_moves_own_failures_and_successes_stand_at_once() -> None:
    force = _force_limit()
    assert "force limit exceeded" in force
    for failure in (force, "move_to: timeout", "timeout",
                    "move_to: no IK solution for the pose 'picture'", "", None):
        assert retry_fault(failure, PARAMS.retry_on, 0, PARAMS.max_retries) is None, failure


def test_retry_on_is_the_only_list_matched() -> None:
    assert retry_fault(STALE, (), 0, 2) is None
    assert retry_fault("move_to: timeout", ("timeout",), 0, 2) == "timeout"


def test_at_most_max_retries_moves_again_in_the_cells_loop() -> None:
    """The loop of RosCell._execute / _static_picture_move: a stream fault every time makes
    1 + max_retries moves; a stream fault then the move's own failure makes 2."""
    for max_retries in (0, 1, 2, 3):
        moves = 0
        for attempt in range(max_retries + 1):
            moves += 1
            if retry_fault(SENSOR_GAP, PARAMS.retry_on, attempt, max_retries) is None:
                break
        assert moves == max_retries + 1
    failures = iter([STALE, _force_limit(), STALE])
    moves = 0
    for attempt in range(PARAMS.max_retries + 1):
        moves += 1
        if retry_fault(next(failures), PARAMS.retry_on, attempt, PARAMS.max_retries) is None:
            break
    assert moves == 2


@pytest.mark.parametrize(("attempt", "max_retries", "field"), [
    (-1, 2, "attempt"), (3, 2, "attempt"), (0, -1, "max_retries")])
def test_out_of_range_counts_are_refused_naming_them(attempt: int, max_retries: int,
                                                     field: str) -> None:
    with pytest.raises(ValueError, match=f"{field} must be"):
        retry_fault(STALE, PARAMS.retry_on, attempt, max_retries)
