"""The cells' side of the learning server: ExecutePath and MoveTo goals, realigned with the
board, with a lost server told apart from a failed path.

An action server is *lost* when its status topic (actionlib's heartbeat, published by the
server several times a second) loses its publisher — the server's process died: its
connection closed — or stays silent for ``heartbeat_timeout`` of both wall and ROS time (a
hung server). A goal in progress then raises :class:`ServerLostError` at once instead of waiting
for its result timeout; :meth:`ArmClient.wait_for_return` waits (wall time) for a respawned
server.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import actionlib
import numpy as np
import rospy
from actionlib_msgs.msg import GoalStatusArray

from harness_learning.alignment.realignment import realign_path
from harness_learning.msg import ExecutePathAction, ExecutePathGoal, MoveToAction, MoveToGoal
from harness_learning.ros import convert
from harness_learning.tasks import path as hl_path

POLL = 0.05  # [s] wall time between checks of a goal in progress


class ServerLostError(RuntimeError):
    """The action server of a goal disappeared (see the module docstring)."""

    def __init__(self, action: str, node: str, why: str) -> None:
        super().__init__(f"action server {action} (node {node}) lost: {why}")
        self.action, self.node = action, node


class ActionLink:
    """An action client whose server's heartbeat is watched.

    Built on actionlib's ActionClient, not its SimpleActionClient: the simple client drops (and
    logs as an error, "Got a transition callback on a goal handle that we're not tracking") a
    transition that comes before its send_goal has returned; one from a server that answers at
    once (a rejected goal, on a loaded machine) could be the goal's last, and the goal would wait
    for its timeout. Here a goal's end is read from its own handle."""

    def __init__(self, action: str, action_type: Any, heartbeat_timeout: float) -> None:
        self.action = action
        self.client = actionlib.ActionClient(action, action_type)
        self.heartbeat_timeout = heartbeat_timeout
        self.node = "unknown"  # the server's node name, from its status messages
        self._beat_wall = self._beat_ros = None
        self._connected = False
        self._status = rospy.Subscriber(f"{action}/status", GoalStatusArray, self._beat,
                                        queue_size=1)

    def _beat(self, msg: GoalStatusArray) -> None:
        self._beat_wall, self._beat_ros = time.monotonic(), rospy.get_time()
        self.node = msg._connection_header.get("callerid", self.node)

    def connect(self, timeout: float) -> bool:
        """Wait up to `timeout` [s] (ROS time) for the server."""
        self._connected = self.client.wait_for_server(rospy.Duration(timeout))
        return self._connected

    def lost(self) -> str | None:
        """Why the connected server counts as lost, None while it is there."""
        if not self._connected:
            return None
        if self._status.get_num_connections() == 0:
            return f"its status topic {self.action}/status has no publisher any more"
        if self._beat_wall is not None:
            silent_wall = time.monotonic() - self._beat_wall
            silent_ros = rospy.get_time() - self._beat_ros
            if min(silent_wall, silent_ros) > self.heartbeat_timeout:
                return (f"no status on {self.action}/status for {silent_wall:.1f} s "
                        f"(heartbeat_timeout {self.heartbeat_timeout} s)")
        return None

    def call(self, goal: Any, timeout: float) -> Any:
        """Send `goal`, wait for its result (None: no result within `timeout` [s] of ROS time,
        or shutdown; the goal is cancelled). Raises ServerLostError when the server disappears."""
        why = self.lost()
        if why is not None:
            raise ServerLostError(self.action, self.node, why)
        changed = threading.Event()
        handle = self.client.send_goal(goal, transition_cb=lambda _handle: changed.set())
        sent = rospy.get_time()
        # Dropping the handle at the return stops tracking the goal.
        while handle.get_comm_state() != actionlib.CommState.DONE:
            changed.wait(POLL)
            changed.clear()
            why = self.lost()
            if why is not None:
                # A hung server gets the cancel when it wakes up; a dead one never will.
                handle.cancel()
                raise ServerLostError(self.action, self.node, why)
            if rospy.is_shutdown() or rospy.get_time() - sent > timeout:
                handle.cancel()
                return None
        return handle.get_result()

    def wait_for_return(self, timeout: float) -> bool:
        """Wait up to `timeout` [s] of wall time for the server to be back (a status message
        from a connected publisher, and actionlib's own connection check)."""
        lost_at = time.monotonic()
        deadline = lost_at + timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            back = (self._status.get_num_connections() > 0 and self._beat_wall is not None
                    and self._beat_wall > lost_at)
            if back and self.client.wait_for_server(rospy.Duration(1.0)):
                return True
            time.sleep(0.1)
        return False


class ArmClient:
    """ExecutePath and (optionally) MoveTo of one task's cell; paths on the board are given in
    the calibration frame and carried along with the board `shift` (4×4, realign) if set."""

    def __init__(self, task: hl_path.Task, execute_action: str, move_to_action: str | None,
                 action_timeout: float, heartbeat_timeout: float) -> None:
        self.task = task
        self.action_timeout = action_timeout
        self.execute = ActionLink(execute_action, ExecutePathAction, heartbeat_timeout)
        self.move_to_link = (None if move_to_action is None
                             else ActionLink(move_to_action, MoveToAction, heartbeat_timeout))
        self.shift: np.ndarray | None = None  # board shift since calibration (4×4), realign

    @property
    def links(self) -> list[ActionLink]:
        return [x for x in (self.execute, self.move_to_link) if x is not None]

    def connect(self, timeout: float) -> None:
        """Wait for the action servers (timeout [s], ROS time each)."""
        for link in self.links:
            if not link.connect(timeout):
                raise RuntimeError(f"action server {link.action} not available after "
                                   f"{timeout} s")

    def wait_for_return(self, timeout: float) -> bool:
        """Wait up to `timeout` [s] (wall) for every lost action server to come back."""
        deadline = time.monotonic() + timeout
        return all(link.lost() is None
                   or link.wait_for_return(max(0.0, deadline - time.monotonic()))
                   for link in self.links)

    def execute_path(self, path: hl_path.Path, aligned: bool = False) -> Any:
        """ExecutePath of `path` (calibration frame, realigned unless `aligned`): the result,
        None on timeout. Raises ServerLostError."""
        if self.shift is not None and not aligned:
            path = realign_path(path, self.shift)
        return self.execute.call(ExecutePathGoal(path=convert.tool_path_to_msg(path)),
                                 self.action_timeout)

    def move(self, positions: np.ndarray, speed: float, name: str,
             then: Sequence[Sequence[float]] = ()) -> Any:
        """ExecutePath through `positions` (M, 3) [m, calibration frame: realigned], then the
        off-board points `then` (not realigned); returns the result (None: timeout)."""
        board = tuple(hl_path.Waypoint(tuple(p)) for p in np.asarray(positions, dtype=float))
        extra = tuple(hl_path.Waypoint(tuple(float(v) for v in p)) for p in then)
        request = hl_path.Path(board + extra, name=name, frame=self.task.frame,
                               orientation=self.task.orientation, speed=speed)
        if self.shift is not None:
            moved = realign_path(request, self.shift)
            request = replace(moved, waypoints=moved.waypoints[:len(board)] + extra)
        return self.execute_path(request, aligned=True)

    def move_ok(self, positions: np.ndarray, speed: float, name: str,
                then: Sequence[Sequence[float]] = ()) -> tuple[bool, str]:
        """:meth:`move` as (success, why not)."""
        result = self.move(positions, speed, name, then)
        if result is None or not result.success:
            return False, "timeout" if result is None else result.message
        return True, ""

    def move_to(self, goal: MoveToGoal) -> tuple[bool, str]:
        """MoveTo `goal` (action_timeout): (success, message). Raises ServerLostError."""
        if self.move_to_link is None:
            raise RuntimeError("move_to: no MoveTo action configured (use_move_to is false)")
        result = self.move_to_link.call(goal, self.action_timeout)
        if result is None or not result.success:
            return False, f"move_to: {'timeout' if result is None else result.message}"
        return True, ""
