#!/usr/bin/env python3
"""SIGKILL the harness supervisor during sub-path 3 and during the final run; resume each time.

Starts ``roslaunch harness_learning harness.launch`` (simulation, budget ~budget per
sub-path, population ~population, elite 1) on the rostest master. Waits until the third
sub-path's run directory holds a trial, kills the harness supervisor with SIGKILL (it is
required: roslaunch takes the rest down), relaunches with resume:=true, kills it again once the
final run has written its first cable, and relaunches until it ends. Then: the lines written
before each kill are unchanged, every sub-path's trial indices run 0..budget-1 once, the final
run executed each cable's concatenated learned path once (one line per cable) and the camera
confirmed all six insertions. /harness/harness_paths (latched, every message the whole harness):
at the first kill it holds the six initial paths, the learned paths of spc1 and spc2 only, tpc1
highlighted; at the end every sub-path's initial and learned path (the run directory's best
path), none dimmed.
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
import rosgraph
import rospy
import rostest
from visualization_msgs.msg import Marker, MarkerArray

from harness_learning.harness import directory as harness_dir
from harness_learning.harness import plan as harness_plan
from harness_learning.learning.memory import RunMemory
from harness_learning.ros import harness_markers as hm

WAIT = 900.0  # [s] wall time for one launch to reach its goal (a loaded 2-core machine)
TASKS = ["spc1", "spc2", "tpc1", "tpc2", "epc1", "epc2"]


def launch(run_dir: FsPath, budget: int, population: int, resume: bool, k: int):
    args = ["roslaunch", "harness_learning", "harness.launch", f"run_dir:={run_dir}",
            f"budget:={budget}", f"population:={population}", "elite:=1", "seed:=3",
            "learner:=ga",  # the GA, whose generations of `population` the budget was sized for
            "evaluation_runs:=0",  # the evaluation runs: learn_integration_bo, test_offline_harness
            f"resume:={'true' if resume else 'false'}"]
    log = open(run_dir.parent / f"{run_dir.name}_{k}.log", "w")
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def lines(file: FsPath) -> list[bytes]:
    return file.read_bytes().splitlines(keepends=True) if file.exists() else []


def harness_pid() -> int:
    api = rosgraph.Master("/harness_resume_test").lookupNode("/harness_supervisor")
    code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/harness_resume_test")
    if code != 1:
        raise AssertionError(f"getPid of /harness_supervisor failed: {code}")
    return int(pid)


def stop(process: subprocess.Popen, timeout: float) -> int:
    try:
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(30.0)
        raise AssertionError(f"roslaunch did not end within {timeout} s") from None


def paths_of(array: MarkerArray) -> dict[tuple[str, int], Marker]:
    return {(m.ns, m.id): m for m in array.markers if m.action == Marker.ADD}


class HarnessResumeTest(unittest.TestCase):
    def last_paths(self) -> dict[tuple[str, int], Marker]:
        """The last /harness/harness_paths message received (a latched topic: each launch's
        supervisor sends its latest when it connects)."""
        self.assertTrue(self.paths, "nothing received on /harness/harness_paths")
        return paths_of(self.paths[-1])

    def kill_when(self, process, ready, what: str) -> None:
        deadline = time.monotonic() + WAIT
        try:
            while not ready():
                self.assertLess(time.monotonic(), deadline, f"never reached: {what}")
                self.assertIsNone(process.poll(), f"harness.launch ended before {what}")
                time.sleep(0.2)
            os.kill(harness_pid(), signal.SIGKILL)
            stop(process, 60.0)
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
                process.wait(30.0)

    def test_sigkill_during_sub_path_3_and_the_final_run(self):
        rospy.init_node("harness_resume_test")
        run_dir = FsPath(rospy.get_param("~run_dir"))
        budget, population = int(rospy.get_param("~budget")), int(rospy.get_param("~population"))
        run_dir.parent.mkdir(parents=True, exist_ok=True)
        final = run_dir / "final" / "final.jsonl"
        self.paths: list[MarkerArray] = []
        rospy.Subscriber("/harness/harness_paths", MarkerArray, self.paths.append)

        first = launch(run_dir, budget, population, False, 0)
        self.kill_when(first, lambda: len(lines(run_dir / "tpc1" / "trials.jsonl")) >= 1,
                       "a trial of sub-path 3")
        before = {t: lines(run_dir / t / "trials.jsonl") for t in TASKS}
        self.assertEqual([len(before[t]) for t in TASKS[:2]], [budget, budget])
        self.assertTrue(1 <= len(before["tpc1"]) < budget, len(before["tpc1"]))
        during = self.last_paths()
        self.assertEqual(sorted((ns, i) for ns, i in during if i != hm.LABEL_ID),
                         sorted([(t, hm.INITIAL_ID) for t in TASKS]
                                + [(t, hm.LEARNED_ID) for t in TASKS[:2]]))
        self.assertEqual({t: during[(t, hm.INITIAL_ID)].scale.x for t in TASKS},
                         {t: hm.HIGHLIGHT_WIDTH if t == "tpc1" else hm.DIM_WIDTH
                          for t in TASKS})
        self.assertIn("learning", during[("tpc1", hm.LABEL_ID)].text)

        second = launch(run_dir, budget, population, True, 1)
        self.kill_when(second, lambda: len(lines(final)) >= 1, "the final run's first cable")
        mid = {t: lines(run_dir / t / "trials.jsonl") for t in TASKS}
        final_before = lines(final)

        third = launch(run_dir, budget, population, True, 2)
        try:
            self.assertEqual(stop(third, WAIT), 0)
        finally:
            if third.poll() is None:
                os.killpg(third.pid, signal.SIGINT)
                third.wait(30.0)

        for t in TASKS:
            after = lines(run_dir / t / "trials.jsonl")
            self.assertEqual(after[:len(before[t])], before[t], f"{t}: trials rewritten")
            self.assertEqual(after, mid[t], f"{t}: trials after the learning phase")
            records = RunMemory(run_dir / t).read_trials()
            self.assertEqual([r.trial for r in records], list(range(budget)), t)
        state = json.loads((run_dir / harness_dir.STATE_FILE).read_text())
        self.assertEqual(sorted(state["finished"]), sorted(TASKS))
        self.assertEqual(state["final"], "done")
        done = [json.loads(x) for x in lines(final)]
        self.assertEqual(lines(final)[:len(final_before)], final_before)
        self.assertEqual([d["cable"] for d in done], ["spc", "tpc", "epc"])
        plan = harness_plan.load_plan(harness_config())
        hd = harness_dir.HarnessDir(run_dir, plan)
        for d, cable in zip(done, plan.cables, strict=True):
            self.assertTrue(d["success"], d["message"])
            self.assertEqual(d["path"], hd.cable_path(cable).positions.tolist())
        self.assertEqual(done[-1]["insertions"], {f"{c}/{clip}": True for c in ("spc", "tpc",
                                                  "epc") for clip in ("clip1", "clip2")})
        self.assertTrue((run_dir / "report.md").is_file())
        end = self.last_paths()
        for t in TASKS:
            for marker_id, want in ((hm.INITIAL_ID, plan.sub_paths[TASKS.index(t)].task
                                     .initial_path.positions),
                                    (hm.LEARNED_ID, hd.learned_path(t).positions)):
                marker = end[(t, marker_id)]
                got = np.array([[p.x, p.y, p.z] for p in marker.points])
                np.testing.assert_allclose(got, want, err_msg=f"{t} marker {marker_id}")
                self.assertEqual(marker.scale.x, hm.HIGHLIGHT_WIDTH * (
                    hm.LEARNED_SCALE if marker_id == hm.LEARNED_ID else 1.0), t)


def harness_config() -> FsPath:
    import rospkg

    return FsPath(rospkg.RosPack().get_path("harness_learning")) / "config" / "harness.yaml"


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "harness_resume", HarnessResumeTest)
