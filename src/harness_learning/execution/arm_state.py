"""Which joint state the learning server may act on, without ROS: the rules its ArmChannel
(ros/arm_channel.py) applies to the goal's start (with execution.fresh_start_state) and to
the hold after a stop, and the wait for a running clock (wait_for_clock) that it and
alignment_node (ros/alignment_node.py) take every "since" instant from.

All times are on one clock, the server's rospy time [s] (simulation time under
use_sim_time); joint states are judged by their header stamps (when they were measured),
never by when they arrived: a subscriber behind its stream on a loaded machine delivers old
states late. Joints (7,) [rad].
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from harness_learning.execution.planning import interpolate_joints, usable_joints
from harness_learning.execution.validation import GoalError

# [s] (rospy) longest wait after a stop for a joint state measured at or after it, before the
# hold goes out at the best estimate instead: several periods of every joint-state stream
# the server meets (robot 1 kHz, simulation 250 Hz, ideal robot 200 Hz).
HOLD_STATE_WAIT = 0.05
CLOCK_START_TIMEOUT = 10.0  # [s] wall: longest wait for a node's first /clock (use_sim_time)


def goal_since(came: float, now: float) -> float | None:
    """The instant [s] a goal's start state must be measured after, or None: wait.

    came [s]: the rospy time when the goal came; now [s]: the rospy time of this check.
    Under use_sim_time rospy reads 0 until the node's first /clock message. A goal that came
    then has no instant of its own: any joint state would count as measured after it,
    including one from before what the goal's sender did just before (the start-up reset),
    and a trajectory stamped 0 would be timed from 0 while the simulation starts it at its
    own time (the race in test/unit/test_fresh_state.py). So: came when the clock ran
    (came > 0); else the clock's first reading once it runs (now > 0); else None (the clock
    still reads 0: wait for it).
    """
    if came > 0.0:
        return came
    if now > 0.0:
        return now
    return None


def wait_for_clock(read: Callable[[], float], stopped: Callable[[], bool], timeout: float,
                   poll: float = 0.005) -> tuple[float, float | None]:
    """(now, waited): the first reading now [s] > 0 of the clock `read` (rospy time), and the
    wall seconds waited for it (None: it ran at the first reading).

    Under use_sim_time rospy reads 0 until the node's first /clock message; an instant taken
    then (a goal's or a move's "since", a deadline) is no instant of the simulation, which
    starts its clock at its own time (sim_node: ~4.8 s, after simulating the task's start
    state): see goal_since. stopped: True when the node shuts down; timeout [s] (wall): the
    longest wait; poll [s] (wall): the period of the readings. GoalError naming /clock when
    the clock still reads 0 after timeout, or on shutdown.
    """
    if not timeout > 0.0:
        raise ValueError(f"wait_for_clock: timeout must be > 0 s (wall), got {timeout!r}")
    begin = time.monotonic()
    deadline = begin + timeout
    waited = False
    while True:
        now = float(read())
        if now > 0.0:
            return now, (time.monotonic() - begin if waited else None)
        waited = True
        if stopped():
            raise GoalError("shut down while waiting for /clock")
        if time.monotonic() > deadline:
            raise GoalError(f"no /clock within {timeout:g} s (wall): the ROS clock reads 0 "
                            "(use_sim_time); cannot plan or time a motion")
        time.sleep(poll)


def hold_from_latest(stamp: float | None, stop: float, now: float,
                     wait: float = HOLD_STATE_WAIT) -> bool | None:
    """Whether the hold after a stop at `stop` [s] goes out now at the latest joint state.

    stamp [s]: header stamp of the latest finite joint state (None: none yet); now [s]: the
    time of this check. True: it was measured at or after the stop, hold there. None: wait
    for one (now - stop < wait [s]). False: the wait is over, hold at hold_estimate. A state
    measured before the stop shows the arm where it was, not where it stopped: while the arm
    moves, a hold there lies behind it, and a controller refuses a hold farther than its
    max_start_distance from the joints (the arm then goes on).
    """
    if stamp is not None and stamp >= stop:
        return True
    if now - stop < wait:
        return None
    return False


def hold_estimate(q: np.ndarray | None, stamp: float | None, now: float, max_age: float,
                  times: np.ndarray, joints: np.ndarray, elapsed: float, lower: np.ndarray,
                  upper: np.ndarray) -> np.ndarray | None:
    """(7,) [rad] the joints to hold at when no state measured at or after the stop came, or
    None (nothing usable).

    q, stamp [s]: the latest finite joint state and its header stamp; max_age [s]
    (joint_state_timeout): the oldest measurement that still shows the arm; times (K,) [s]
    and joints (K, 7) [rad]: the running plan, elapsed [s] since its start. The latest state
    when it was measured within max_age before now, else the planned position at elapsed,
    else the latest state; only finite joints within [lower, upper] (usable_joints).
    """
    recent = q is not None and stamp is not None and now - stamp <= max_age
    candidates = [q if recent else None, interpolate_joints(times, joints, elapsed), q]
    return next((np.asarray(c, dtype=float).copy() for c in candidates
                 if usable_joints(c, lower, upper)), None)
