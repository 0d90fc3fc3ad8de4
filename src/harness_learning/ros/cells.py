"""The learning loop's cells behind ROS: the simulation (sim_node) and the robot.

(Over 400 lines: the two cells and the two transits are one trial's choreography; they
share the clients and the retry rule.)

Both perform a trial the same way (thesis Algorithm 3's inner loop): ExecutePath of the
candidate (run again, at most max_retries times, after a stream fault that is no fault of the
path) → on success release the bundle and move to the picture pose → GetMask and the insertion
check on the task's clip region → restore the start state. They differ in the restore:
:class:`SimCell` calls sim_node's reset service; :class:`RobotCell` goes back down to where the
bundle was released, grasps it and runs the task's path reversed. The transit moves are a
:class:`MoveToTransit` (the MoveTo action: the named picture pose after a lift; to a point,
MoveTo a pose ``lift`` above it, then ExecutePath down) or a :class:`StraightTransit`
(ExecutePath only: a lift, then the task's picture position; above the point, then down).

When the learning server is lost during a trial (arm_client.ServerLostError) the trial is stopped
and not scored; the cell waits up to ``server_wait`` for the server to come back, restores the
start state and runs the trial again (at most ``max_retries`` times); otherwise it raises
:class:`NodeLostError` naming the node, and the supervisor exits with status 1.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path as FsPath
from typing import Any, TypeVar

import numpy as np
import rospy
from std_srvs.srv import Trigger

from harness_learning.alignment.realignment import AlignmentRecord, realign_path, shift_parameters
from harness_learning.learning.loop import TrialOutcome
from harness_learning.learning.memory import SIMULATION_FAULT
from harness_learning.learning.trial_log import TrialClock
from harness_learning.msg import MoveToGoal
from harness_learning.ros import convert
from harness_learning.ros.arm_client import ArmClient, ServerLostError
from harness_learning.ros.supervisor_params import SupervisorParams
from harness_learning.srv import GetMask
from harness_learning.tasks import path as hl_path
from harness_learning.vision import clip_check

T = TypeVar("T")


class NodeLostError(RuntimeError):
    """A node the cell needs is gone for good."""


SIMULATION_FAULT_RUNS = 2  # runs of a trial whose simulation diverges: the first, one re-run


def retry_fault(failure: str | None, retry_on: Sequence[str], attempt: int,
                max_retries: int) -> str | None:
    """The entry of retry_on to make a move (a trial's ExecutePath, take_static's picture
    move) again for, or None: the move's outcome stands.

    failure: the failure message of attempt `attempt` (0: the first move; None: it succeeded,
    or gave no result); retry_on: the messages of stream faults that are no fault of the move
    (sensor timeout, joint states stale, no /joint_states: SupervisorParams.retry_on), matched
    as substrings (the server puts them inside longer messages); max_retries: the moves made
    again at most, so attempt max_retries is the last. None for a success, for any other
    failure (the move's own: force limit, unreachable, a planning error) and once the retries
    are used up. ValueError naming attempt or max_retries when out of range.
    """
    if max_retries < 0:
        raise ValueError(f"max_retries must be >= 0, got {max_retries!r}")
    if not 0 <= attempt <= max_retries:
        raise ValueError(f"attempt must be in [0, max_retries = {max_retries}], got {attempt!r}")
    if failure is None or attempt == max_retries:
        return None
    return next((f for f in retry_on if f in failure), None)


def measured_times(result: Any, n_points: int) -> np.ndarray | None:
    """(N_p,) [s] the result's waypoint_times within [0, duration], or None (absent, not one
    per point, not finite: the learner then estimates the samples from the path length). A
    point measured as passed just outside the trajectory (the arm's state is sampled) is put
    at its start or end; a warning names a time off by more than 1 % of the duration."""
    times = np.asarray(tuple(getattr(result, "waypoint_times", ()) or ()), dtype=float)
    duration = float(result.duration)
    if not times.size:
        return None
    if times.size != n_points or not np.isfinite(times).all() or not duration > 0.0:
        rospy.logwarn("ExecutePath result has waypoint_times %s for a path of %d points and "
                      "duration %r s: ignored", np.array2string(times, precision=3)[:200],
                      n_points, duration)
        return None
    clipped = np.clip(times, 0.0, duration)
    off = float(np.abs(clipped - times).max())
    if off > 0.01 * duration:
        rospy.logwarn("ExecutePath waypoint_times %s reach %.3f s outside the trajectory "
                      "[0, %.3f] s: clipped", np.array2string(times, precision=3)[:200], off,
                      duration)
    return clipped


def result_extras(result: Any, n_points: int) -> tuple[np.ndarray | None, dict[str, Any]]:
    """(waypoint_times (N_p,) [s] or None, {"bias": {"force", "torque"}}) of an ExecutePath
    result; fields the built messages do not have yet are read as absent."""
    times = measured_times(result, n_points)
    extra: dict[str, Any] = {}
    bias = getattr(result, "bias", None)
    if bias is not None:
        extra["bias"] = {"force": [bias.force.x, bias.force.y, bias.force.z],
                         "torque": [bias.torque.x, bias.torque.y, bias.torque.z]}
    return times, extra


def trial_failure_time(result: Any, success: bool, inserted: bool) -> float | None:
    """[s] from the trajectory's start at which a trial failed, None on success or without a
    result. ExecutePath's result carries no stop time of its own: its duration is the time
    from the first command to the end of the goal, which for a stopped motion (force limit,
    fault) is when the server's monitor saw the stop (at most one monitor period after the
    wrench that tripped it) and for a motion that ran to the end but did not insert is its
    end."""
    if result is None or (success and inserted):
        return None
    return float(result.duration)


class StraightTransit:
    """Transit moves by ExecutePath only."""

    def __init__(self, arm: ArmClient, params: SupervisorParams) -> None:
        self.arm, self.params = arm, params

    def to_picture(self, board_point: np.ndarray, name: str) -> tuple[bool, str]:
        """From `board_point` [m] (where the bundle was released) up by `lift`, then to the
        task's picture position."""
        lifted = board_point + np.array([0.0, 0.0, self.params.lift])
        return self.arm.move_ok(np.array([lifted]), self.params.move_speed, name,
                                then=[self.arm.task.picture_position])

    def above(self, point: np.ndarray, name: str) -> tuple[bool, str]:
        """To the pose `lift` above `point` [m] (reached by the approach's own move)."""
        return True, ""


class MoveToTransit(StraightTransit):
    """Transit moves by the MoveTo action (collision-free)."""

    def to_picture(self, board_point: np.ndarray, name: str) -> tuple[bool, str]:
        return self.arm.move_to(MoveToGoal(named=self.params.picture_pose,
                                           lift=self.params.picture_lift))

    def above(self, point: np.ndarray, name: str) -> tuple[bool, str]:
        task = self.arm.task
        above = point + np.array([0.0, 0.0, self.params.lift])
        target = hl_path.Path((hl_path.Waypoint(tuple(above)),), name=name, frame=task.frame,
                              orientation=task.orientation)
        if self.arm.shift is not None:
            target = realign_path(target, self.arm.shift)
        pose = convert.pose_stamped(target.waypoints[0].position, target.orientation,
                                    target.frame)
        return self.arm.move_to(MoveToGoal(pose=pose))


class RosCell(ABC):
    """What the simulation and the robot cells share (see the module docstring).
    `recorder`: a harness_learning.ros.trial_bag.TrialBagRecorder or None."""

    def __init__(self, params: SupervisorParams, task: hl_path.Task, arm: ArmClient,
                 transit: StraightTransit, recorder: Any = None) -> None:
        self.params, self.task, self.arm, self.transit = params, task, arm, transit
        self.recorder = recorder
        self.initial_path = task.initial_path
        camera = clip_check.load_camera_config(params.camera_config)
        self.roi = camera.roi(task.clip)
        self._opening_kernel = camera.opening_kernel
        self._min_blob_area = camera.min_blob_area
        self._get_mask = rospy.ServiceProxy(params.get_mask_service, GetMask)
        self._release = rospy.ServiceProxy(params.release_service, Trigger)
        self._grasp = rospy.ServiceProxy(params.grasp_service, Trigger)
        self._realign = rospy.ServiceProxy(params.realign_service, Trigger)
        self.released_at: np.ndarray | None = None  # where the bundle was let go [m]
        self.simulation_faults = 0  # runs of the current trial that the simulation ruined

    # --- the Cell protocol ---------------------------------------------------------------

    def prepare(self) -> None:
        """Connect, realign (realign), take the camera's static frame."""
        self.arm.connect(self.params.connect_timeout)
        for proxy in self._services():
            try:
                proxy.wait_for_service(self.params.connect_timeout)
            except rospy.ROSException as error:
                raise RuntimeError(f"service {proxy.resolved_name} not available after "
                                   f"{self.params.connect_timeout} s") from error
        if self.params.realign:
            self._despite_lost_server("realign", self.realign_board)
        self._despite_lost_server("the static frame", self.take_static)

    def perform(self, path: hl_path.Path, trial_index: int) -> TrialOutcome:
        """Execute, check, restore (see the module docstring)."""
        clock = TrialClock()
        outcome, lost = self._despite_lost_server(
            f"trial {trial_index}", lambda: self._trial(path, trial_index, clock), clock)
        outcome.timing = dict(clock.laps)
        if lost:
            outcome.extra["server_lost"] = lost
        return outcome

    # --- the choreography ----------------------------------------------------------------

    @abstractmethod
    def restore(self, released_at: np.ndarray | None) -> None:
        """Back to the start with the bundle grasped; `released_at` [m]: where the fingers
        let it go (None: still grasped)."""

    def _services(self) -> list[rospy.ServiceProxy]:
        proxies = [self._get_mask, self._release, self._grasp]
        return proxies + ([self._realign] if self.params.realign else [])

    def _before_realign(self) -> None:  # noqa: B027 (a hook: the robot cell needs nothing)
        """What the marker-view move needs first (the simulation's start state, released)."""

    def _despite_lost_server(self, what: str, step: Callable[[], T],
                             clock: TrialClock | None = None) -> tuple[T, int]:
        """Run `step`; when the learning server is lost, wait for it, restore, run it again.
        Returns step's value and the number of losses; the waits are laps of `clock`."""
        lost = 0
        while True:
            try:
                if lost:
                    self.restore(self.released_at)
                    self.released_at = None
                value = step()
                return value, lost
            except ServerLostError as error:
                lost += 1
                if clock is not None:
                    clock.lap("server_lost", own=False)
                if lost > self.params.max_retries:
                    raise NodeLostError(f"{error}; lost {lost} times during {what}: giving up") \
                        from error
                rospy.logwarn("%s stopped, not scored: %s; waiting up to %.0f s for %s to come "
                              "back, then running it again", what, error,
                              self.params.server_wait, error.node)
                if not self.arm.wait_for_return(self.params.server_wait):
                    raise NodeLostError(f"{error}; node {error.node} did not come back within "
                                   f"{self.params.server_wait} s") from error
                rospy.loginfo("%s is back: restoring the start and running %s again",
                              error.node, what)
                if clock is not None:
                    clock.lap("server_lost", own=False)

    def _trial(self, path: hl_path.Path, trial_index: int, clock: TrialClock) -> TrialOutcome:
        extra: dict[str, Any] = {}
        if self.recorder is not None:
            bag = self.recorder.start(trial_index)
            extra["bag"] = os.path.relpath(bag, self.params.run_dir)
        try:
            result = self._execute(path, trial_index, clock)
            success = result is not None and result.success
            if result is None:
                message = f"execute: no result within {self.params.action_timeout} s"
            else:
                message = "" if success else f"execute failed: {result.message or 'no message'}"
            inserted = False
            if success:
                ok, release_message = self._trigger(self._release)
                if ok:
                    self.released_at = np.asarray(self.initial_path.waypoints[-1].position)
                inserted, message = self._picture() if ok else (False, release_message)
                clock.lap("picture", own=False)
        finally:
            if self.recorder is not None:
                self.recorder.stop()
        times, result_extra = (None, {}) if result is None else result_extras(result, len(path))
        if self.simulation_faults:
            extra["simulation_faults"] = self.simulation_faults
            if not success and result is not None and result.message.startswith(SIMULATION_FAULT):
                extra["failure"] = SIMULATION_FAULT
        self.restore(self.released_at)
        self.released_at = None
        clock.lap("restore", own=False)
        return TrialOutcome(success=success, insertion=inserted,
                            forces=np.asarray(result.forces if success else [], dtype=float),
                            duration=0.0 if result is None else float(result.duration),
                            waypoint_times=times, message=message, extra=extra | result_extra,
                            failure_time=trial_failure_time(result, success, inserted))

    def _execute(self, path: hl_path.Path, trial_index: int, clock: TrialClock) -> Any:
        """ExecutePath of `path`, run again after a stream fault (retry_on) and, once, after
        a simulation fault (sim_node restored the start state; the re-run is the trial)."""
        self.simulation_faults = 0
        for attempt in range(self.params.max_retries + 1):
            result = self.arm.execute_path(path)
            clock.lap("execute", own=False)
            message = None if result is None else result.message
            if message is not None and message.startswith(SIMULATION_FAULT):
                self.simulation_faults += 1
                if self.simulation_faults >= SIMULATION_FAULT_RUNS:
                    return result
                rospy.logwarn("trial %d: %s: not the path's result; restore and run it again",
                              trial_index, message)
                self.restore(None)
                clock.lap("restore", own=False)
                continue
            fault = retry_fault(message, self.params.retry_on, attempt, self.params.max_retries)
            if fault is None:
                return result
            rospy.logwarn("trial %d: %r, not the path's fault: restore and run it again "
                          "(retry %d of %d)", trial_index, result.message, attempt + 1,
                          self.params.max_retries)
            self.restore(None)
            clock.lap("restore", own=False)
        return result

    def _trigger(self, proxy: rospy.ServiceProxy) -> tuple[bool, str]:
        try:
            response = proxy()
        except rospy.ServiceException as error:
            return False, f"{proxy.resolved_name}: {error}"
        return bool(response.success), f"{proxy.resolved_name}: {response.message}"

    def _mask(self, new_static: bool):
        """GetMask, tried up to mask_attempts times: (response, "") or (None, why)."""
        message = ""
        for attempt in range(1, self.params.mask_attempts + 1):
            try:
                response = self._get_mask(new_static=new_static)
            except rospy.ServiceException as error:
                response, message = None, f"get_mask failed: {error}"
            else:
                if response.success:
                    return response, ""
                message = f"get_mask failed: {response.message}"
            rospy.logwarn("%s (attempt %d of %d)", message, attempt, self.params.mask_attempts)
        return None, message

    def _picture(self) -> tuple[bool, str]:
        """Move to the picture position and check the insertion: (inserted, message)."""
        end = np.asarray(self.initial_path.waypoints[-1].position)
        ok, message = self.transit.to_picture(end, f"{self.task.name}_picture")
        if not ok:
            return False, f"picture move failed: {message}"
        response, message = self._mask(new_static=False)
        if response is None:
            return False, message
        check = clip_check.insertion_detected(convert.mask_to_array(response.mask), self.roi,
                                          self._opening_kernel, self._min_blob_area)
        what = f"{check.n_components} components {list(check.areas)} px in {self.task.clip}"
        return check.inserted, ("" if check.inserted else f"not inserted: {what}")

    def realign_board(self) -> None:
        """Fetch the board shift since calibration from the alignment node (realign)."""
        record = FsPath(self.params.alignment_record)
        if not record.exists():
            raise RuntimeError(f"realign: no calibration record {record}; call "
                               "/alignment_node/calibrate with the board in its calibration "
                               "place first")
        self._before_realign()
        ok, message = self._trigger(self._realign)
        if not ok:
            raise RuntimeError(f"realign failed: {message}")
        self.arm.shift = AlignmentRecord.load(record).shift
        s = shift_parameters(self.arm.shift)
        rospy.loginfo("realigned task %s by dx=%+.1f mm dy=%+.1f mm yaw=%+.2f°", self.task.name,
                      s["x"] * 1e3, s["y"] * 1e3, s["yaw_deg"])

    def take_static(self) -> None:
        """The camera's static frame: the bundle at its start, the arm at the picture position."""
        self.restore(None)
        start = np.asarray(self.initial_path.waypoints[0].position)
        ok, message = self._trigger(self._release)
        if not ok:
            raise RuntimeError(f"release for the static frame failed: {message}")
        self.released_at = start
        ok, message = self._static_picture_move(start)
        if not ok:
            raise RuntimeError(f"could not reach the picture pose for the static frame: "
                               f"{message}")
        response, message = self._mask(new_static=True)
        if response is None:
            raise RuntimeError(f"static frame failed: {message}")
        self.restore(start)
        self.released_at = None

    def _static_picture_move(self, start: np.ndarray) -> tuple[bool, str]:
        """take_static's picture move (the bundle released at `start` [m]), made again after
        a stream fault that is no fault of the move (retry_on, as a trial's ExecutePath), at
        most max_retries times: back to the start, grasp, release, move."""
        for attempt in range(self.params.max_retries + 1):
            ok, message = self.transit.to_picture(start, "static_picture")
            fault = retry_fault(None if ok else message, self.params.retry_on, attempt,
                                self.params.max_retries)
            if fault is None:
                return ok, message
            rospy.logwarn("static frame: %r, not the move's fault: restore and move again "
                          "(retry %d of %d)", message, attempt + 1, self.params.max_retries)
            self.restore(start)
            released, release_message = self._trigger(self._release)
            if not released:
                return False, f"release for the static frame failed: {release_message}"
        return ok, message


class SimCell(RosCell):
    """The simulated board: the start state comes back by sim_node's reset service."""

    def __init__(self, params: SupervisorParams, task: hl_path.Task, arm: ArmClient,
                 transit: StraightTransit, recorder: Any = None) -> None:
        super().__init__(params, task, arm, transit, recorder)
        self._reset = rospy.ServiceProxy(params.reset_service, Trigger)

    def _services(self) -> list[rospy.ServiceProxy]:
        return [*super()._services(), self._reset]

    def _before_realign(self) -> None:
        # The marker-view move is made without the bundle (as the calibration was): the
        # world's start state, released; take_static's reset grasps it again.
        for proxy in (self._reset, self._release):
            ok, message = self._trigger(proxy)
            if not ok:
                raise RuntimeError(f"realign: {message}")

    def restore(self, released_at: np.ndarray | None) -> None:
        ok, message = self._trigger(self._reset)
        if not ok:
            raise RuntimeError(f"restore failed: {message}")
        # No wait: the world stays still after a reset until the next trial moves it, and the
        # learning server plans only from a joint state stamped after the goal came.


class RobotCell(RosCell):
    """The robot: down to where the bundle was released, grasp, the task's path reversed back
    to the start (or, still grasped, straight back above the start and down to it)."""

    def _approach(self, point: np.ndarray, name: str) -> tuple[bool, str]:
        """To `point` [m, calibration frame] from above: the transit to a pose `lift` above
        it, then ExecutePath down to it."""
        ok, message = self.transit.above(point, name)
        if not ok:
            return False, message
        above = point + np.array([0.0, 0.0, self.params.lift])
        return self.arm.move_ok(np.array([above, point]), self.params.move_speed, name)

    def restore(self, released_at: np.ndarray | None) -> None:
        start = np.asarray(self.initial_path.waypoints[0].position)
        if released_at is None:
            ok, message = self._approach(start, f"{self.task.name}_restore")
            if not ok:
                raise RuntimeError(f"restore failed: no approach to {start.tolist()} m: "
                                   f"{message}")
            return
        ok, message = self._approach(released_at, "approach")
        if not ok:
            raise RuntimeError(f"restore failed: no approach to {released_at.tolist()} m: "
                               f"{message}")
        ok, message = self._trigger(self._grasp)
        if not ok:
            raise RuntimeError(f"restore failed: {message}")
        if np.allclose(released_at, start):
            return
        ok, message = self.arm.move_ok(self.initial_path.positions[::-1], self.task.speed,
                                       f"{self.task.name}_restore")
        if not ok:
            raise RuntimeError(f"restore path failed: {message}")
