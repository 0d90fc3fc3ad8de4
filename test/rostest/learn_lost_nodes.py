#!/usr/bin/env python3
"""A node of learn.launch SIGKILLed in the middle of the first trial's path.

Starts ``rosrun harness_learning learn`` (launch/learn.launch in the simulation through
harness_learning.ros.launcher, which gives the launch an exit status) on the rostest master,
waits until the first trial's ExecutePath is under way (feedback progress in 0.2..0.8), and
SIGKILLs ``~kill``:

* learning_server (respawned by the launch): the supervisor stops the trial without scoring
  it, waits for the new server, runs the trial again, and learns to the budget; the launch
  exits 0, the killed trial's line says ``server_lost: 1`` and is the initial path, inserted,
  with a force score; no line holds the failure score −10⁶ of a missing result. With
  ``~record`` (record:=true) every trial's line names its rosbag, which holds the streams.
* learning_server with ``~respawn`` false (respawn_server:=false): after ``~server_wait`` the
  supervisor gives up naming the node, and the launch exits 1 with no trial recorded.
* sim_node (required): the launch ends with a non-zero exit status naming sim_node, and the
  cut-short trial is not in trials.jsonl.
"""

import json
import os
import signal
import subprocess
import time
import unittest
import xmlrpc.client
from pathlib import Path as FsPath

import numpy as np
import rosbag
import rosgraph
import rospy
import rostest
from harness_learning.msg import ExecutePathActionFeedback

from harness_learning.learning import scoring
from harness_learning.tasks.path import load_task

WAIT = 300.0  # [s] wall time for the launch to get to the kill, and then to its end


def node_pid(name: str) -> int:
    api = rosgraph.Master("/learn_lost_nodes_test").lookupNode(name)
    code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/learn_lost_nodes_test")
    if code != 1:
        raise AssertionError(f"getPid of {name} failed: {code}")
    return int(pid)


def lines_of(run_dir: FsPath) -> list[dict]:
    f = run_dir / "trials.jsonl"
    return [json.loads(x) for x in f.read_text().splitlines()] if f.exists() else []


class LearnLostNodesTest(unittest.TestCase):
    def test_a_killed_node_is_told_apart_from_a_bad_path(self):
        rospy.init_node("learn_lost_nodes_test")
        kill = rospy.get_param("~kill")
        run_dir = FsPath(rospy.get_param("~run_dir"))
        budget = int(rospy.get_param("~budget"))
        task = load_task(rospy.get_param("~task_file"))
        record = bool(rospy.get_param("~record", False))
        respawn = bool(rospy.get_param("~respawn", True))
        server_wait = float(rospy.get_param("~server_wait", 150.0))
        run_dir.parent.mkdir(parents=True, exist_ok=True)
        progress = []
        rospy.Subscriber("/learning_server/execute_path/feedback", ExecutePathActionFeedback,
                         lambda m: progress.append(m.feedback.progress))
        log_file = run_dir.parent / f"{run_dir.name}.log"
        with log_file.open("w") as log:
            launch = subprocess.Popen(
                ["rosrun", "harness_learning", "learn", "task:=spc1", "seed:=1",
                 f"run_dir:={run_dir}", f"budget:={budget}", "population:=2", "elite:=1",
                 "report:=false", f"server_wait:={server_wait}",
                 f"respawn_server:={'true' if respawn else 'false'}",
                 f"record:={'true' if record else 'false'}"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            deadline = time.monotonic() + WAIT
            while not any(0.2 < p < 0.8 for p in progress):
                self.assertLess(time.monotonic(), deadline, "the first trial never got going")
                self.assertIsNone(launch.poll(), "the launch ended early")
                time.sleep(0.05)
            self.assertEqual(lines_of(run_dir), [], "the kill came after the first trial")
            killed = node_pid(f"/{kill}")
            os.kill(killed, signal.SIGKILL)
            status = launch.wait(WAIT)
        finally:
            if launch.poll() is None:
                os.killpg(launch.pid, signal.SIGINT)
                launch.wait(30.0)
        output = log_file.read_text()
        lines = lines_of(run_dir)
        if not respawn:
            self.assertEqual(status, 1, output[-2000:])
            self.assertIn(f"node /{kill} did not come back within {server_wait} s", output)
            self.assertIn("required node supervisor ended (exit status 1)", output)
            self.assertEqual(lines, [], "the trial of the lost server was recorded")
            return
        if kill == "sim_node":
            self.assertNotEqual(status, 0, output[-2000:])
            self.assertIn("required node sim_node ended", output)
            self.assertEqual(lines, [], "the trial cut short by the kill was recorded")
            return
        self.assertEqual(status, 0, output[-2000:])
        self.assertEqual(len(lines), budget)
        first = lines[0]
        self.assertEqual(first.get("server_lost"), 1, first["message"])
        np.testing.assert_allclose([w["position"] for w in first["path"]["waypoints"]],
                                   task.initial_path.positions, atol=1e-12)
        self.assertTrue(first["success"] and first["insertion"], first["message"])
        self.assertGreater(first["score"], scoring.FAILURE_SCORE)
        for line in lines:
            self.assertNotIn("no result", line["message"])
        self.assertIn("running trial 0 again", output)
        self.assertIn("restarting process", output)  # roslaunch respawned learning_server
        if record:
            self.check_bags(run_dir, lines)

    def check_bags(self, run_dir: FsPath, lines: list[dict]) -> None:
        """Each trial's bag (the re-run's for the killed trial) holds the streams."""
        for k, line in enumerate(lines):
            self.assertEqual(line["bag"], f"bags/trial_{k:04d}.bag")
            with rosbag.Bag(str(run_dir / line["bag"])) as bag:
                topics = set(bag.get_type_and_topic_info().topics)
            self.assertLessEqual({"/ft_sensor/wrench", "/contact_force", "/joint_states",
                                  "/position_joint_trajectory_controller/command"}, topics,
                                 f"trial {k}")
        self.assertEqual(sorted(p.name for p in (run_dir / "bags").iterdir()),
                         [f"trial_{k:04d}.bag" for k in range(len(lines))])


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learn_lost_nodes", LearnLostNodesTest)
