#!/usr/bin/env python3
"""learn.launch end to end in simulation: sim_node, learning server, camera node and the
supervisor, two generations of one learner on spc1: the GA (learn_integration.test) or the
trust-region BO (learn_integration_bo.test).

Parameters: ~run_dir; ~trials: the trials of the run (its budget); ~learner: the kind the run
must have learned with (learn.launch's learner:=); ~population: paths per generation (the
GA's population, bo's and profile's batch), checked against the checkpoint's learner config;
~first_generation: the trials of generation 0 (default ~population; the profile learner's is
the initial path alone: 1); ~task_file; ~evaluation_runs: the run's evaluation_runs (0: no
evaluation.jsonl).

Waits (wall clock) until the supervisor has written its report, then checks every line of
trials.jsonl, the checkpoint (a learner that resumes from it), best_path.yaml, the report
files and the latched /harness/paths markers.
"""

import json
import time
import unittest
from pathlib import Path as FsPath

import numpy as np
import rospy
import rostest
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.learning import scoring
from harness_learning.learning.learners import from_state
from harness_learning.tasks.path import load_task

WAIT = 380.0  # [s] wall time for the whole run
FIELDS = {"trial", "generation", "score_kind", "wall_time", "path", "success", "insertion",
          "forces", "score", "waypoint_samples", "duration", "message", "timing",
          "failure_kind", "failure_time", "failure_fraction",
          "bias"}  # bias: the sensor tare of the trial (ExecutePath result.bias)


class LearnIntegrationTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("learn_integration_test")
        cls.run_dir = FsPath(rospy.get_param("~run_dir"))
        cls.n_trials = int(rospy.get_param("~trials"))
        cls.population = int(rospy.get_param("~population"))
        cls.kind = str(rospy.get_param("~learner"))
        cls.first_generation = int(rospy.get_param("~first_generation", cls.population))
        cls.task = load_task(rospy.get_param("~task_file"))
        cls.evaluation_runs = int(rospy.get_param("~evaluation_runs", 0))
        deadline = time.monotonic() + WAIT
        report = cls.run_dir / "report.md"
        while not report.exists() and time.monotonic() < deadline and not rospy.is_shutdown():
            time.sleep(1.0)
        if not report.exists():
            raise AssertionError(f"no report in {cls.run_dir} after {WAIT} s")
        cls.lines = [json.loads(x) for x in (cls.run_dir / "trials.jsonl").read_text()
                     .splitlines()]
        cls.checkpoint = json.loads((cls.run_dir / "checkpoint.json").read_text())

    def generation_of(self, k):
        """The generation of trial k (0-based): generation 0 holds first_generation trials,
        every later one population."""
        if k < self.first_generation:
            return 0
        return 1 + (k - self.first_generation) // self.population

    def test_trials_jsonl_has_one_complete_line_per_trial_of_two_generations(self):
        self.assertEqual(len(self.lines), self.n_trials)
        for k, line in enumerate(self.lines):
            self.assertEqual(set(line) - {"penalties"}, FIELDS, f"line {k}")
            self.assertEqual(line["trial"], k)
            self.assertEqual(line["generation"], self.generation_of(k))
            self.assertEqual(line["score_kind"], "peak_mean_variance")
            if line["success"] and line["insertion"]:
                self.assertEqual(len(line["forces"]), 1000)
                self.assertGreater(line["score"], scoring.FAILURE_SCORE)
                self.assertGreater(line["duration"], 0.0)
                # Measured waypoint samples (DESIGN §9): one per point, start included, in
                # the order the arm passed them.
                samples = line["waypoint_samples"]
                self.assertEqual(len(samples), len(line["path"]["waypoints"]), f"line {k}")
                self.assertEqual(samples, sorted(samples))
                self.assertTrue(0 <= samples[0] and samples[-1] <= 999, samples)
            else:
                self.assertEqual(line["score"], scoring.FAILURE_SCORE)
                self.assertNotEqual(line["message"], "")
            self.assertIn("execute", line["timing"])
            self.assertEqual((len(line["bias"]["force"]), len(line["bias"]["torque"])), (3, 3))
        wall = [x["wall_time"] for x in self.lines]
        self.assertEqual(wall, sorted(wall))

    def test_first_trial_runs_the_initial_path_and_it_inserts(self):
        first = self.lines[0]
        positions = np.array([w["position"] for w in first["path"]["waypoints"]])
        np.testing.assert_allclose(positions, self.task.initial_path.positions, atol=1e-12)
        self.assertTrue(first["success"], first["message"])
        self.assertTrue(first["insertion"], first["message"])

    def test_checkpoint_has_seen_every_trial_and_restores_the_learner(self):
        self.assertEqual(self.checkpoint["trials"], self.n_trials)
        learner = from_state(self.checkpoint["learner"])
        self.assertEqual(learner.kind, self.kind)
        per_generation = "batch" if self.kind in ("bo", "profile") else "population"
        self.assertEqual(getattr(learner.config, per_generation), self.population)
        self.assertEqual(learner.config.budget, self.n_trials)
        self.assertEqual(learner.trials, self.n_trials)
        self.assertEqual(learner.generation, self.generation_of(self.n_trials))
        self.assertEqual(len(learner.ask()), self.population)
        best = learner.result
        self.assertIsNotNone(best)
        scores = [x["score"] for x in self.lines if x["success"] and x["insertion"]]
        self.assertGreaterEqual(best.mean_score, min(scores))

    def test_best_path_yaml_is_a_task_file_of_the_best_path(self):
        best = load_task(self.run_dir / "best_path.yaml")
        learner = from_state(self.checkpoint["learner"])
        np.testing.assert_allclose(best.initial_path.positions, learner.result.path.positions,
                                   atol=1e-9)

    def test_report_figures_and_table_are_written(self):
        for name in ("scores.png", "forces.png", "paths.png", "report.md"):
            self.assertGreater((self.run_dir / name).stat().st_size, 0, name)

    def test_the_evaluation_reran_the_initial_and_the_learned_path_after_learning(self):
        file = self.run_dir / "evaluation.jsonl"
        if not self.evaluation_runs:
            self.assertFalse(file.exists())
            return
        runs = [json.loads(x) for x in file.read_text().splitlines()]
        self.assertEqual([r["role"] for r in runs], ["initial", "result"] * self.evaluation_runs)
        best = load_task(self.run_dir / "best_path.yaml").initial_path.positions
        for r in runs:
            positions = np.array([w["position"] for w in r["path"]["waypoints"]])
            expected = self.task.initial_path.positions if r["role"] == "initial" else best
            np.testing.assert_allclose(positions, expected, atol=1e-9)
            self.assertTrue(r["success"] and r["insertion"], r["message"])
        self.assertGreater(min(r["wall_time"] for r in runs), self.lines[-1]["wall_time"])
        self.assertIn("of the evaluation after learning", (self.run_dir / "report.md").read_text())

    def test_markers_show_initial_every_explored_path_and_the_best(self):
        array = rospy.wait_for_message("/harness/paths", MarkerArray, timeout=10.0)
        by_ns = {}
        for m in array.markers:
            self.assertEqual(m.type, Marker.LINE_STRIP)
            self.assertEqual(m.header.frame_id, "panda_link0")
            by_ns.setdefault(m.ns, []).append(m)
        self.assertEqual(len(by_ns["initial"]), 1)
        self.assertEqual(len(by_ns["explored"]), self.n_trials)
        self.assertEqual(len(by_ns["best"]), 1)
        initial = np.array([[p.x, p.y, p.z] for p in by_ns["initial"][0].points])
        np.testing.assert_allclose(initial, self.task.initial_path.positions, atol=1e-9)
        last = np.array([[p.x, p.y, p.z] for p in by_ns["explored"][-1].points])
        last_trial = np.array([w["position"] for w in self.lines[-1]["path"]["waypoints"]])
        np.testing.assert_allclose(last, last_trial, atol=1e-9)
        self.assertGreater(by_ns["best"][0].color.g, by_ns["best"][0].color.r)
        self.assertGreater(by_ns["initial"][0].color.r, by_ns["initial"][0].color.g)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learn_integration", LearnIntegrationTest)
