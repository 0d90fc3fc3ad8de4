"""The supervisor's private parameters: one typed object, read once and validated at start.

Every error names the parameter (``~name``) and the value it got (at most 200 characters).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, fields
from typing import Any

import rospy

from harness_learning.common.quoting import quote_repr
from harness_learning.learning.learners.config import LEARNER_KINDS

BAG_TOPICS = ("/ft_sensor/wrench", "/contact_force", "/joint_states", "/camera_node/mask")


@dataclass(frozen=True)
class SupervisorParams:
    """task_file: config/tasks/<task>.yaml; run_dir: the run directory; learner_config:
    config/learner.yaml; camera_config: config/camera.yaml (clip regions);
    budget: trial budget (0: the learner config's, or on resume the run's); seed, population,
    elite, learner (the kind: ga, cmaes, bo or random): learner overrides for a fresh run
    (-1 / 0 / "": the config's; learner_overrides()); evaluation_runs: after learning, the
    initial and the learned path are each run this many times more (evaluation.jsonl, the
    report's rows; 0: none); resume: continue the run
    in run_dir; warm_start: a run directory of the same task (e.g. learn_offline's) whose best
    path (the GA: its elite paths) and final search step × warm_start_factor a new run
    starts from ("" : none; ignored on resume; harness_learning.learning.warm_start); sim: the
    simulation cell (restore by reset_service) else the robot cell (restore by the robot
    restore path and grasp_service);
    lift [m]: rise above the end before the picture move; move_speed [m/s] of the picture and
    restore moves; action_timeout [s] (ROS time) of one ExecutePath; connect_timeout [s] for
    the servers; mask_attempts: GetMask calls before giving up (a slow camera or simulation);
    retry_on: ExecutePath failure messages that are no fault of the path (sensor, joint-state
    streams), after which the same path is run again, at most max_retries times;
    heartbeat_timeout [s]: the action server is lost when its status topic loses its publisher
    or stays silent this long (wall and ROS time both); server_wait [s] (wall): how long a lost
    server may take to come back before the supervisor gives up (exit status 1); a trial it
    interrupts is run again, at most max_retries times;
    report: write the figures at the end; linger: keep the node (and its latched
    markers) up after learning stopped, until shutdown;
    use_move_to: transit moves (picture pose, robot approach) through the MoveTo action
    move_to_action (else ExecutePath); picture_pose: the named MoveTo pose of the picture,
    reached after a lift of picture_lift [m]; realign: apply the board shift from
    realign_service (its calibration record alignment_record must exist);
    record: write a rosbag of each trial (run_dir/bags/trial_NNNN.bag) with bag_topics and the
    learning server's command_topic (read from command_topic_param).
    """

    task_file: str
    run_dir: str
    learner_config: str
    camera_config: str
    budget: int = 0
    seed: int = -1
    population: int = 0
    elite: int = 0
    learner: str = ""
    evaluation_runs: int = 0
    resume: bool = False
    warm_start: str = ""
    warm_start_factor: float = 1.0
    sim: bool = True
    execute_action: str = "/learning_server/execute_path"
    get_mask_service: str = "/camera_node/get_mask"
    reset_service: str = "/sim_node/reset"
    grasp_service: str = "/sim_node/grasp"
    release_service: str = "/sim_node/release"
    lift: float = 0.05
    move_speed: float = 0.2
    action_timeout: float = 300.0
    connect_timeout: float = 60.0
    mask_attempts: int = 3
    max_retries: int = 2
    retry_on: tuple[str, ...] = ("sensor timeout", "joint states stale", "no /joint_states")
    heartbeat_timeout: float = 5.0
    server_wait: float = 60.0
    report: bool = True
    linger: bool = False
    use_move_to: bool = True
    move_to_action: str = "/learning_server/move_to"
    picture_pose: str = "picture"
    picture_lift: float = 0.06
    realign: bool = False
    realign_service: str = "/alignment_node/realign"
    alignment_record: str = ""
    record: bool = False
    bag_topics: tuple[str, ...] = BAG_TOPICS
    command_topic_param: str = "/learning_server/server/command_topic"

    def __post_init__(self) -> None:
        self._check_types()
        for name in ("task_file", "run_dir", "learner_config", "camera_config"):
            if not getattr(self, name):
                raise ValueError(f"supervisor parameter ~{name} must be set, got empty")
        for name, low in (("budget", 0), ("seed", -1), ("population", 0), ("elite", 0),
                          ("mask_attempts", 1), ("max_retries", 0),
                          ("evaluation_runs", 0)):
            if getattr(self, name) < low:
                raise ValueError(f"supervisor parameter ~{name} must be an integer >= {low}, "
                                 f"got {getattr(self, name)!r}")
        if self.learner and self.learner not in LEARNER_KINDS:
            raise ValueError(f"supervisor parameter ~learner must be one of "
                             f"{', '.join(LEARNER_KINDS)} or empty (the learner config's kind), "
                             f"got {quote_repr(self.learner)}")
        if self.realign and not self.alignment_record:
            raise ValueError("supervisor parameter ~alignment_record must be set when ~realign")
        for name, low, high in (("lift", 0.0, 0.3), ("picture_lift", 0.0, 0.3),
                                ("move_speed", 1e-3, 0.25),
                                ("action_timeout", 1.0, 3600.0),
                                ("connect_timeout", 1.0, 3600.0),
                                ("heartbeat_timeout", 0.5, 600.0),
                                ("server_wait", 0.0, 3600.0),
                                ("warm_start_factor", 1e-3, 1e3)):
            v = getattr(self, name)
            if not low <= v <= high:
                raise ValueError(f"supervisor parameter ~{name} must be in [{low}, {high}], "
                                 f"got {v!r}")

    def learner_overrides(self) -> dict[str, Any]:
        """The keyword overrides of ``load_learner_config`` for a fresh run: seed, population,
        elite and kind, None where the learner config's value stays."""
        return {"seed": None if self.seed < 0 else self.seed,
                "population": self.population or None, "elite": self.elite or None,
                "kind": self.learner or None}

    def _check_types(self) -> None:
        for name, kind in typing.get_type_hints(type(self)).items():
            v = getattr(self, name)
            if kind is float:
                ok = isinstance(v, int | float) and not isinstance(v, bool)
            elif kind is int:
                ok = isinstance(v, int) and not isinstance(v, bool)
            elif kind is bool or kind is str:
                ok = isinstance(v, kind)
            else:  # tuple[str, ...]
                ok = isinstance(v, tuple) and all(isinstance(x, str) for x in v)
            if not ok:
                what = kind.__name__ if kind in (bool, int, float, str) else "a list of strings"
                raise ValueError(f"supervisor parameter ~{name} must be {what}, "
                                 f"got {quote_repr(v)}")

    @classmethod
    def from_params(cls) -> SupervisorParams:
        """The node's private parameters; an unknown one (a typo) is an error."""
        known = {f.name for f in fields(cls)}
        prefix = rospy.get_name().rstrip("/") + "/"
        unknown = sorted(n[len(prefix):] for n in rospy.get_param_names()
                         if n.startswith(prefix) and n[len(prefix):].split("/")[0] not in known)
        if unknown:
            raise ValueError(f"unknown supervisor parameter ~{quote_repr(unknown[0])[1:-1]} "
                             f"(known: {', '.join(sorted(known))})")
        values = {}
        for name in known:
            key = f"~{name}"
            if rospy.has_param(key):
                value = rospy.get_param(key)
                values[name] = tuple(value) if isinstance(value, list) else value
        return cls(**values)
