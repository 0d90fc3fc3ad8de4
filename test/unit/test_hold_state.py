"""After a stop the learning server holds the arm at a joint state measured at or after the
stop (arm_state.hold_from_latest: the rule ArmChannel's hold waits on), else at
arm_state.hold_estimate, which judges the latest state by when it was measured (its stamp),
not when it arrived.

Why: while the arm moves, a state measured before the stop lies behind it, and the controller
refuses a hold farther than its max_start_distance from the joints, so the arm goes on (the
start-up race of test_fresh_state.py ended so: a hold 0.0655 rad behind the arm, > 0.05).
"""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning.execution.arm_state import HOLD_STATE_WAIT, hold_estimate, hold_from_latest

LOWER, UPPER = -np.full(7, 3.0), np.full(7, 3.0)  # [rad] joint limits of these tests
MAX_AGE = 0.2  # [s] robot.yaml server.joint_state_timeout
TIMES = np.array([0.0, 2.0])  # [s] a plan: every joint from 0 to 1 rad in 2 s
JOINTS = np.array([np.zeros(7), np.ones(7)])


def test_a_state_measured_at_or_after_the_stop_is_held_at_once() -> None:
    assert hold_from_latest(10.000, 10.0, 10.0) is True
    assert hold_from_latest(10.004, 10.0, 10.001) is True  # the server's clock behind


def test_a_state_measured_before_the_stop_is_waited_past_until_the_wait_is_over() -> None:
    assert hold_from_latest(9.996, 10.0, 10.0) is None
    assert hold_from_latest(None, 10.0, 10.0 + HOLD_STATE_WAIT / 2) is None
    assert hold_from_latest(9.996, 10.0, 10.0 + HOLD_STATE_WAIT) is False
    assert hold_from_latest(None, 10.0, 10.0 + HOLD_STATE_WAIT) is False


def test_the_estimate_judges_the_latest_state_by_its_stamp_not_its_arrival() -> None:
    q = np.full(7, 0.3)
    # Measured 50 ms before now: it shows the arm.
    np.testing.assert_array_equal(
        hold_estimate(q, 9.95, 10.0, MAX_AGE, TIMES, JOINTS, 0.5, LOWER, UPPER), q)
    # Measured 1.5 s before now (arrived just now, from a backlog): the plan at 0.5 s instead.
    np.testing.assert_allclose(
        hold_estimate(q, 8.5, 10.0, MAX_AGE, TIMES, JOINTS, 0.5, LOWER, UPPER),
        np.full(7, 0.25))


def test_the_estimate_uses_only_finite_joints_within_the_limits() -> None:
    q = np.full(7, 0.3)
    out = np.array([0.3, 0.3, 0.3, 3.5, 0.3, 0.3, 0.3])
    np.testing.assert_allclose(
        hold_estimate(out, 9.99, 10.0, MAX_AGE, TIMES, JOINTS, 1.0, LOWER, UPPER),
        np.full(7, 0.5))  # out of the limits: the plan
    bad_plan = np.array([np.full(7, np.nan), np.full(7, np.nan)])
    np.testing.assert_array_equal(
        hold_estimate(q, 5.0, 10.0, MAX_AGE, TIMES, bad_plan, 1.0, LOWER, UPPER), q)
    assert hold_estimate(None, None, 10.0, MAX_AGE, TIMES, bad_plan, 1.0, LOWER, UPPER) is None


def test_a_stop_on_a_moving_arm_is_held_at_the_first_state_measured_after_it() -> None:
    """A force-limit stop at the wrench stamped 10.003 s; joint states every 4 ms (sim_node),
    each arriving 2 ms after it was measured; the arm moves 0.5 rad/s on every joint. The
    latest state at the stop (10.000) is 1.5 mrad behind where the arm was then; the hold
    waits for the one of 10.004 (0.5 mrad ahead of the arm at the stop)."""
    speed, stop = 0.5, 10.003  # [rad/s], [s]
    states = [(t, t + 0.002, np.full(7, speed * (t - 9.0))) for t in np.arange(9.96, 10.1, 0.004)]
    held = None
    for now in np.round(np.arange(stop, stop + HOLD_STATE_WAIT, 0.0005), 6):
        stamp, _, q = [s for s in states if s[1] <= now][-1]
        decision = hold_from_latest(stamp, stop, now)
        if decision is not None:
            held = (now, stamp, q) if decision else None
            break
    assert held is not None
    assert held[1] == pytest.approx(10.004) and held[0] == pytest.approx(10.006)
    assert np.max(np.abs(held[2] - speed * (stop - 9.0))) == pytest.approx(0.0005)
