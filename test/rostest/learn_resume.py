#!/usr/bin/env python3
"""SIGKILL the supervisor in the middle of a trial, resume, lose and repeat nothing.

Starts ``roslaunch harness_learning learn.launch`` (simulation, population 4, elite 2) on the
rostest master, waits until ``kill_after`` trials are in trials.jsonl and the next trial's
path is being executed (ExecutePath feedback), kills the supervisor with SIGKILL (roslaunch
then takes the rest down: the supervisor is required), and relaunches with resume:=true until
the budget is spent. Then: the lines written before the kill are unchanged, trial indices run
0..budget-1 once each, every generation has exactly `population` trials, and every trial
after the kill ran the path that the learner restored from the checkpoint asked for next.
"""

import json
import os
import signal
import subprocess
import time
import unittest
import xmlrpc.client
from pathlib import Path as FsPath

import rosgraph
import rospy
import rostest
from harness_learning.msg import ExecutePathActionFeedback

from harness_learning.learning.learners import from_state
from harness_learning.learning.memory import RunMemory

WAIT = 200.0  # [s] wall time for one launch to reach its goal


def launch(run_dir: FsPath, budget: int, population: int, resume: bool) -> subprocess.Popen:
    """roslaunch ~launch_file (default: the package's learn.launch) with ~extra_args."""
    launch_file = rospy.get_param("~launch_file", "") or ["harness_learning", "learn.launch"]
    args = ["roslaunch", *([launch_file] if isinstance(launch_file, str) else launch_file),
            "task:=spc1", "seed:=2", f"run_dir:={run_dir}", f"budget:={budget}",
            f"population:={population}", "elite:=2", "report:=false",
            "learner:=ga",  # the GA: a generation is `population` trials, what the test counts
            f"resume:={'true' if resume else 'false'}",
            *str(rospy.get_param("~extra_args", "")).split()]
    log = open(run_dir.parent / f"{run_dir.name}_{'resume' if resume else 'first'}.log", "w")
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def lines_of(run_dir: FsPath) -> list[bytes]:
    f = run_dir / "trials.jsonl"
    return f.read_bytes().splitlines(keepends=True) if f.exists() else []


def supervisor_pid() -> int:
    api = rosgraph.Master("/learn_resume_test").lookupNode("/supervisor")
    code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/learn_resume_test")
    if code != 1:
        raise AssertionError(f"getPid of /supervisor failed: {code}")
    return int(pid)


def wait_exit(process: subprocess.Popen, timeout: float) -> int:
    try:
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(30.0)
        raise AssertionError(f"roslaunch did not end within {timeout} s") from None


class LearnResumeTest(unittest.TestCase):
    def test_sigkill_mid_trial_then_resume_loses_and_repeats_nothing(self):
        rospy.init_node("learn_resume_test")
        run_dir = FsPath(rospy.get_param("~run_dir"))
        budget = int(rospy.get_param("~budget"))
        population = int(rospy.get_param("~population"))
        kill_after = int(rospy.get_param("~kill_after"))
        run_dir.parent.mkdir(parents=True, exist_ok=True)

        progress = []
        rospy.Subscriber("/learning_server/execute_path/feedback", ExecutePathActionFeedback,
                         lambda m: progress.append((time.monotonic(), m.feedback.progress)))
        first = launch(run_dir, budget, population, resume=False)
        try:
            deadline = time.monotonic() + WAIT
            while len(lines_of(run_dir)) < kill_after:
                self.assertLess(time.monotonic(), deadline, "first trials never finished")
                self.assertIsNone(first.poll(), "learn.launch ended early")
                time.sleep(0.2)
            seen = time.monotonic()
            while not any(t > seen and 0.2 < p < 0.8 for t, p in progress):
                self.assertLess(time.monotonic(), deadline, "next trial never got under way")
                time.sleep(0.05)
            os.kill(supervisor_pid(), signal.SIGKILL)
            killed_at = time.monotonic()
            wait_exit(first, 60.0)
        finally:
            if first.poll() is None:
                os.killpg(first.pid, signal.SIGINT)
                first.wait(30.0)
        before = lines_of(run_dir)
        checkpoint = json.loads((run_dir / "checkpoint.json").read_text())
        self.assertGreaterEqual(len(before), kill_after)
        self.assertLess(len(before), budget, "the kill came after the budget was spent")
        self.assertEqual(checkpoint["trials"], len(before))
        # The killed trial was under way: it started before the kill and wrote nothing.
        self.assertTrue(any(t < killed_at for t, _ in progress))

        second = launch(run_dir, budget, population, resume=True)
        try:
            self.assertEqual(wait_exit(second, WAIT), 0)
        finally:
            if second.poll() is None:
                os.killpg(second.pid, signal.SIGINT)
                second.wait(30.0)

        after = lines_of(run_dir)
        self.assertEqual(after[: len(before)], before, "finished trials were rewritten")
        self.assertEqual(len(after), budget)
        records = RunMemory(run_dir).read_trials()
        self.assertEqual([r.trial for r in records], list(range(budget)))
        generations = [r.generation for r in records]
        self.assertEqual(generations, [k // population for k in range(budget)])

        learner = from_state(checkpoint["learner"])
        self.assertEqual(learner.trials, len(before))
        for record in records[len(before):]:
            expected = learner.ask()[0]
            self.assertEqual(record.result.path, expected,
                             f"trial {record.trial} did not run the restored learner's next path")
            learner.tell([record.result])
        final = json.loads((run_dir / "checkpoint.json").read_text())
        self.assertEqual(final["trials"], budget)
        self.assertEqual(final["learner"]["trials"], budget)


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "learn_resume", LearnResumeTest)
