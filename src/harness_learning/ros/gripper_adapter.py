"""Grasp/release as std_srvs/Trigger services, forwarded to franka_gripper's actions.

The supervisor only knows two Trigger services (`~grasp`, `~release`); in simulation sim_node
serves them, on the lab machine this adapter does, by sending goals to franka_gripper's
`grasp` and `move` action servers. franka_ros is not packaged for Debian, so its messages are
imported when the node starts, never at module import: nothing here is needed to build or test.

Parameters (private, units in brackets):
  ~gripper_ns     franka_gripper's namespace (default /franka_gripper)
  ~grasp_width    [m] expected bundle width between the fingers
  ~epsilon_inner  [m] accepted width below grasp_width
  ~epsilon_outer  [m] accepted width above grasp_width
  ~grasp_speed    [m/s] finger speed while closing
  ~grasp_force    [N] grip force
  ~open_width     [m] finger opening on release
  ~open_speed     [m/s] finger speed while opening
  ~timeout        [s] longest wait for an action server or a goal's result
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import actionlib
import rospy
from std_srvs.srv import Trigger, TriggerResponse


@dataclass(frozen=True)
class GripperConfig:
    """Grip parameters, validated at load (lengths [m], speeds [m/s], force [N], time [s])."""

    gripper_ns: str = "/franka_gripper"
    grasp_width: float = 0.004
    epsilon_inner: float = 0.004
    epsilon_outer: float = 0.02
    grasp_speed: float = 0.05
    grasp_force: float = 20.0
    open_width: float = 0.04
    open_speed: float = 0.1
    timeout: float = 10.0

    def __post_init__(self) -> None:
        limits = {
            "grasp_width": (0.0, 0.08),
            "epsilon_inner": (0.0, 0.08),
            "epsilon_outer": (0.0, 0.08),
            "grasp_speed": (1e-4, 0.1),
            "grasp_force": (1.0, 70.0),
            "open_width": (0.0, 0.08),
            "open_speed": (1e-4, 0.1),
            "timeout": (0.1, 600.0),
        }
        for name, (low, high) in limits.items():
            value = getattr(self, name)
            if not isinstance(value, int | float) or not low <= value <= high:
                raise ValueError(f"gripper {name} = {value!r} must be in [{low}, {high}]")
        if self.open_width <= self.grasp_width:
            raise ValueError(
                f"gripper open_width = {self.open_width} m must exceed "
                f"grasp_width = {self.grasp_width} m"
            )

    @classmethod
    def from_params(cls) -> GripperConfig:
        """Read the private parameters, falling back to the defaults above."""
        defaults = cls()
        values = {
            name: rospy.get_param(f"~{name}", getattr(defaults, name))
            for name in cls.__dataclass_fields__
        }
        return cls(**values)


def _franka_gripper_msg():
    """franka_gripper.msg, imported at run time; a clear error when franka_ros is absent."""
    try:
        return importlib.import_module("franka_gripper.msg")
    except ImportError as error:
        raise RuntimeError(
            "gripper_adapter needs franka_ros' franka_gripper messages (source the franka_ros "
            f"workspace before starting it): {error}"
        ) from error


class GripperAdapter:
    """Serves ~grasp and ~release, each one blocking action goal to franka_gripper."""

    def __init__(self, config: GripperConfig) -> None:
        self._config = config
        self._msg = _franka_gripper_msg()
        ns = config.gripper_ns.rstrip("/")
        self._grasp = actionlib.SimpleActionClient(f"{ns}/grasp", self._msg.GraspAction)
        self._move = actionlib.SimpleActionClient(f"{ns}/move", self._msg.MoveAction)
        for client, name in ((self._grasp, "grasp"), (self._move, "move")):
            if not client.wait_for_server(rospy.Duration(config.timeout)):
                raise RuntimeError(
                    f"franka_gripper action server {ns}/{name} not available after "
                    f"{config.timeout} s"
                )
        self._services = [
            rospy.Service("~grasp", Trigger, self._on_grasp),
            rospy.Service("~release", Trigger, self._on_release),
        ]

    def _send(self, client, goal, what: str) -> TriggerResponse:
        client.send_goal(goal)
        if not client.wait_for_result(rospy.Duration(self._config.timeout)):
            client.cancel_goal()
            return TriggerResponse(False, f"{what}: no result after {self._config.timeout} s")
        result = client.get_result()
        if result is None or not result.success:
            error = getattr(result, "error", "") if result is not None else "no result"
            return TriggerResponse(False, f"{what} failed: {error}")
        return TriggerResponse(True, "")

    def _on_grasp(self, _request) -> TriggerResponse:
        c = self._config
        goal = self._msg.GraspGoal(
            width=c.grasp_width,
            epsilon=self._msg.GraspEpsilon(inner=c.epsilon_inner, outer=c.epsilon_outer),
            speed=c.grasp_speed,
            force=c.grasp_force,
        )
        return self._send(self._grasp, goal, f"grasp to {c.grasp_width} m at {c.grasp_force} N")

    def _on_release(self, _request) -> TriggerResponse:
        c = self._config
        goal = self._msg.MoveGoal(width=c.open_width, speed=c.open_speed)
        return self._send(self._move, goal, f"open to {c.open_width} m")


def main() -> None:
    rospy.init_node("gripper_adapter")
    GripperAdapter(GripperConfig.from_params())
    rospy.spin()
