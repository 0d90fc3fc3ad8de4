"""A motion is planned only from a joint state measured after its goal came
(execution.fresh_start_state: the rule the learning server's ArmChannel.start_joints and
alignment_node wait on), and, in the simulation, only once the server's clock runs: a goal that
came before its first /clock counts from the clock's first reading (arm_state.goal_since, the
start-up race at the end).

The race it closes (alignment_calibrate_sim on a loaded machine, reproduced with the rostest's
own numbers below): test 1's view move stopped at t = 5.320 s (sim time); test 2's ~reset put
the arm back at the start between two physics steps, at t = 5.332, just after the state of
5.332 (the arm where test 1 left it) went out; sim_node then rendered a top-camera frame, its
clock standing at 5.332 while the release and the goal came. The server, its clock at 5.332,
planned from that state; by the time the trajectory went out (after the 0.2 s tare) the states
after the reset had come, 0.7319 rad away on panda_joint7: refused, > max_start_distance.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning.execution.arm_state import goal_since
from harness_learning.execution.planning import fresh_start_state
from harness_learning.execution.validation import GoalError

TIMEOUT = 0.2  # [s] robot.yaml server.joint_state_timeout


def test_a_state_stamped_after_the_goal_came_is_planned_from() -> None:
    assert fresh_start_state(10.004, 10.0, 10.004, TIMEOUT)
    assert fresh_start_state(10.004, 10.0, 10.001, TIMEOUT)  # a clock behind the stream


def test_a_state_stamped_at_the_goals_instant_is_not_the_reset_may_follow_it() -> None:
    # The failure: the goal came at 5.332 (the server's clock), the latest state stamped
    # 5.332 showed the arm before the reset that sim_node made right after publishing it.
    assert not fresh_start_state(5.332, 5.332, 5.332, TIMEOUT)
    assert fresh_start_state(5.336, 5.332, 5.336, TIMEOUT)  # the next step's, after the reset


def test_a_state_stamped_before_the_goal_is_waited_past_however_recently_it_arrived() -> None:
    # The server's latest state is stamped 4 ms before the goal came (the reset in between):
    # it is not planned from; the server waits for the next one.
    assert not fresh_start_state(9.996, 10.0, 10.0, TIMEOUT)
    assert not fresh_start_state(9.996, 10.0, 10.0 + TIMEOUT, TIMEOUT)  # the wait's last instant


def test_no_newer_state_within_joint_state_timeout_is_a_stale_failure_naming_the_stamps() -> None:
    with pytest.raises(GoalError, match=r"^joint states stale: last /joint_states stamped "
                                        r"t = 9\.950 s, 0\.050 s before the goal came "
                                        r"\(t = 10\.000 s\), and none newer within "
                                        r"joint_state_timeout 0\.2 s; cannot plan from the "
                                        r"current state$"):
        fresh_start_state(9.95, 10.0, 10.0 + TIMEOUT + 0.001, TIMEOUT)


def test_no_state_at_all_is_waited_for_then_named() -> None:
    assert not fresh_start_state(None, 10.0, 10.1, TIMEOUT)
    with pytest.raises(GoalError, match=r"^no /joint_states received yet; cannot plan"):
        fresh_start_state(None, 10.0, 10.3, TIMEOUT)


def test_the_alignment_race_replayed_plans_from_the_state_after_the_reset() -> None:
    """The failed run's states as the server got them (stamp [s], arrival [s] on the server's
    clock, panda_joint7 [rad]): the arm held where test 1 stopped it until the reset at 5.332,
    the goal at 5.332, sim_node's next step (after a top-camera frame) at 5.336."""
    held, start = 0.5537, -0.1782  # [rad] joint 7 before and after the reset (the failure's)
    deliveries = [(5.328, 5.328, held), (5.332, 5.332, held), (5.336, 5.336, start),
                  (5.340, 5.340, start)]
    came = 5.332  # the latest state that had arrived then (held) is what the server planned
    planned = None  # from before, 0.7319 rad from the arm after the reset
    for now in np.round(np.arange(came, came + TIMEOUT, 0.001), 6):
        stamp, _, q7 = [d for d in deliveries if d[1] <= now][-1]  # the latest delivered
        if fresh_start_state(stamp, came, now, TIMEOUT):
            planned = (now, stamp, q7)
            break
    assert planned == (pytest.approx(5.336), 5.336, start)


# The start-up race (rviz_screenshot.test in a fresh-clone suite at load 3-8; its logs, server
# clock [s]): sim_node spun up at world time 4.792 (its start state is built by simulating
# first); the supervisor's reset, release and MoveTo to the picture pose followed; the learning
# server got the goal before its first /clock, planned at t = 0.000 and stamped the transit 0,
# which sim_node started at its own time; at the server's first /clock, 5.572, the monitor
# found 5.572 s elapsed > 3.51 s + settle_time 2.0 s: "timeout" with the arm mid-transit, and
# its hold, at the server's latest (lagging) state, was 0.0655 rad behind the moving arm:
# refused by sim_node (> max_start_distance 0.05), the arm went on, the supervisor exited.
FIRST_CLOCK = 5.572  # [s] the server's first /clock reading in that run
TRANSIT, SETTLE = 3.51, 2.0  # [s] the transit's duration, robot.yaml server.settle_time


def test_a_goal_before_the_first_clock_waits_for_the_clock() -> None:
    assert goal_since(0.0, 0.0) is None  # the clock reads 0: no instant yet, wait
    # Without the wait, every state counts as measured after the goal and the trajectory is
    # timed from 0: over before it started.
    assert fresh_start_state(0.004, 0.0, 0.0, TIMEOUT)
    assert FIRST_CLOCK - 0.0 > TRANSIT + SETTLE


def test_a_goal_before_the_first_clock_counts_from_the_clocks_first_reading() -> None:
    since = goal_since(0.0, FIRST_CLOCK)
    assert since == FIRST_CLOCK
    assert not fresh_start_state(5.568, since, FIRST_CLOCK, TIMEOUT)  # measured before it
    assert fresh_start_state(5.576, since, 5.576, TIMEOUT)


def test_a_goal_while_the_clock_runs_keeps_its_own_instant() -> None:
    assert goal_since(5.332, 5.340) == 5.332
    assert goal_since(5.332, 0.0) == 5.332  # only a goal that came at 0 has none
