#!/usr/bin/env python3
"""contact_force_node: one module and one vector message per wrench, header passed through."""

import subprocess
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import roslib.packages
import rospy
import rostest
import yaml
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from std_msgs.msg import Float64

ROBOT_YAML = Path(__file__).resolve().parents[2] / "config" / "robot.yaml"
N_SAMPLES = 60
RATE = 200.0  # [Hz] of the published wrenches


def wrench_samples(seed: int) -> np.ndarray:
    """(N, 6) random wrenches [N, N·m] in the sensor frame."""
    return np.random.default_rng(seed).uniform(-2.0, 2.0, size=(N_SAMPLES, 6))


def expected_vector(w: np.ndarray, d_sc: float) -> np.ndarray:
    """F^C = (Ty/d_sc, -Tx/d_sc, Fz) [N], DESIGN §6, computed independently of the core."""
    return np.stack([w[:, 4] / d_sc, -w[:, 3] / d_sc, w[:, 2]], axis=1)


class Recorder:
    def __init__(self, ns: str) -> None:
        self.lock = threading.Lock()
        self.modules: list[float] = []
        self.vectors: list[Vector3Stamped] = []
        self.subs = [
            rospy.Subscriber(f"{ns}/contact_force", Float64, self._on_module, queue_size=1000),
            rospy.Subscriber(
                f"{ns}/contact_force/vector", Vector3Stamped, self._on_vector, queue_size=1000
            ),
        ]
        self.pub = rospy.Publisher(f"{ns}/ft_sensor/wrench", WrenchStamped, queue_size=1000)

    def _on_module(self, msg: Float64) -> None:
        with self.lock:
            self.modules.append(msg.data)

    def _on_vector(self, msg: Vector3Stamped) -> None:
        with self.lock:
            self.vectors.append(msg)

    def wait_connected(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.pub.get_num_connections() > 0 and all(
                s.get_num_connections() > 0 for s in self.subs
            ):
                return
            time.sleep(0.05)
        raise AssertionError("contact_force_node did not connect")

    def send(self, wrenches: np.ndarray) -> list[rospy.Time]:
        stamps = []
        rate = rospy.Rate(RATE)
        for i, w in enumerate(wrenches):
            msg = WrenchStamped()
            msg.header.seq = i
            msg.header.frame_id = "ft_sensor"
            msg.header.stamp = rospy.Time(1000 + i // 10, (i % 10) * 100_000_000)
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = w[:3]
            msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = w[3:]
            self.pub.publish(msg)
            stamps.append(msg.header.stamp)
            rate.sleep()
        return stamps

    def wait_count(self, n: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.modules) >= n and len(self.vectors) >= n:
                    break
            time.sleep(0.05)
        time.sleep(0.3)  # anything beyond n would arrive now


def run_node_alone(*args: str) -> subprocess.CompletedProcess:
    """Runs contact_force_node with command-line remappings until it exits (at most 20 s)."""
    exe = roslib.packages.find_node("harness_learning", "contact_force_node")[0]
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=20)


class ContactForceNodeTest(unittest.TestCase):
    def check(self, ns: str, d_sc: float, seed: int) -> None:
        rec = Recorder(ns)
        rec.wait_connected()
        wrenches = wrench_samples(seed)
        stamps = rec.send(wrenches)
        rec.wait_count(N_SAMPLES)
        self.assertEqual(len(rec.modules), N_SAMPLES)
        self.assertEqual(len(rec.vectors), N_SAMPLES)
        expected = expected_vector(wrenches, d_sc)
        got = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in rec.vectors])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rec.modules, np.linalg.norm(expected, axis=1), rtol=1e-12)
        self.assertEqual([m.header.stamp for m in rec.vectors], stamps)
        self.assertEqual({m.header.frame_id for m in rec.vectors}, {"ft_sensor"})

    def test_contact_force_uses_d_sc_of_robot_yaml(self) -> None:
        d_sc = yaml.safe_load(ROBOT_YAML.read_text())["tool"]["d_sc"]
        self.check("", d_sc, seed=1)

    def test_contact_force_uses_the_d_sc_argument(self) -> None:
        self.check("/override", 0.05, seed=2)

    def test_non_positive_d_sc_stops_the_node_with_an_error_naming_it(self) -> None:
        proc = run_node_alone("__name:=bad_d_sc", "_d_sc:=-0.02")
        self.assertEqual(proc.returncode, 1)
        self.assertIn("d_sc must be a finite distance > 0 m, got -0.02", proc.stdout + proc.stderr)

    def test_missing_d_sc_stops_the_node_with_an_error_naming_the_parameter(self) -> None:
        proc = run_node_alone("__name:=no_d_sc")
        self.assertEqual(proc.returncode, 1)
        self.assertIn("/no_d_sc/d_sc", proc.stdout + proc.stderr)


if __name__ == "__main__":
    rospy.init_node("contact_force_node_test")
    rostest.rosrun("harness_learning", "contact_force_node_test", ContactForceNodeTest)
