"""The wait for a running ROS clock (arm_state.wait_for_clock) that the learning server
(ArmChannel.clock_time) and alignment_node take every "since" instant from.

Under use_sim_time rospy reads 0 until a node's first /clock message; sim_node's clock starts
at ~4.8 s (it simulates the task's start state first). An instant taken at 0 is no instant of
the simulation: alignment_node's capture deadline (0 + capture.timeout 5 s) left 0.21 s after
the first reading, its view move counted any joint state as fresh (stamp > 0), and its
cycle_time held the clock's start; with no /clock at all its cycle never ended (rospy.sleep).
The clock here is a list of readings, as rospy.get_time gives them.
"""

from __future__ import annotations

import time

import pytest

from harness_learning.execution.arm_state import goal_since, wait_for_clock
from harness_learning.execution.planning import fresh_start_state
from harness_learning.execution.validation import GoalError

SIM_START = 4.79  # [s] sim_node's clock at its first /clock (a rostest's run)


def _clock(readings: list[float]):
    """rospy.get_time as a node sees it: the readings in turn, then the last one."""
    it = iter(readings)
    last = [readings[-1]]

    def read() -> float:
        last[0] = next(it, last[0])
        return last[0]
    return read


def test_a_running_clock_is_read_at_once() -> None:
    assert wait_for_clock(_clock([SIM_START]), lambda: False, 1.0) == (SIM_START, None)


def test_a_clock_at_0_is_waited_for_until_its_first_reading() -> None:
    begin = time.monotonic()
    now, waited = wait_for_clock(_clock([0.0, 0.0, 0.0, SIM_START, 4.80]), lambda: False, 1.0,
                                 poll=0.01)
    assert now == SIM_START
    assert waited is not None and 0.025 <= waited <= time.monotonic() - begin


def test_no_clock_is_refused_naming_it_after_the_wall_timeout() -> None:
    begin = time.monotonic()
    with pytest.raises(GoalError, match=r"no /clock within 0\.05 s \(wall\): the ROS clock "
                                        r"reads 0 \(use_sim_time\)"):
        wait_for_clock(_clock([0.0]), lambda: False, 0.05, poll=0.005)
    assert time.monotonic() - begin >= 0.05


def test_a_shutdown_ends_the_wait() -> None:
    with pytest.raises(GoalError, match="shut down while waiting for /clock"):
        wait_for_clock(_clock([0.0]), lambda: True, 10.0)


@pytest.mark.parametrize("timeout", [0.0, -1.0, float("nan")])
def test_a_timeout_that_is_not_positive_is_refused(timeout: float) -> None:
    with pytest.raises(ValueError, match="timeout must be > 0 s"):
        wait_for_clock(_clock([SIM_START]), lambda: False, timeout)


def test_instants_from_the_running_clock_close_alignment_nodes_start_up_hole() -> None:
    """The view move's start state: a joint state stamped at sim_node's start (before its
    release reply) is not fresh for a since read from the running clock; it was for since 0."""
    old_state = SIM_START - 0.004  # published just before the release
    assert fresh_start_state(old_state, 0.0, 0.0, 1.0)  # the hole: since read as 0
    since, _ = wait_for_clock(_clock([0.0, SIM_START]), lambda: False, 1.0, poll=0.001)
    assert not fresh_start_state(old_state, since, since, 1.0)
    assert fresh_start_state(SIM_START + 0.004, since, SIM_START + 0.004, 1.0)
    assert goal_since(0.0, since) == since  # a since of 0 counts from the first reading
