#!/usr/bin/env python3
"""TrialBagRecorder on a real master: published messages land in trial_NNNN.bag, read back
with rosbag.Bag; a read-only or too full directory is refused at construction, path named."""

import os
import pwd
import tempfile
import time
import unittest
from pathlib import Path

import rosbag
import rospy
import rostest
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64

from harness_learning.ros.trial_bag import TrialBagRecorder

TOPICS = ["/ft_sensor/wrench", "/contact_force"]


def wait_for(condition, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return False


def construction_error_as_nobody(directory: Path) -> str:
    """str() of the error TrialBagRecorder(directory) raises in a child running without root's
    rights (root ignores permission bits), '' if it raised none."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: no ROS calls happen before the directory check fails
        os.close(read)
        message = ""
        try:
            if os.geteuid() == 0:
                nobody = pwd.getpwnam("nobody")
                os.setgid(nobody.pw_gid)
                os.setuid(nobody.pw_uid)
            TrialBagRecorder(directory, TOPICS)
        except (OSError, ValueError) as error:
            message = str(error) or "raised"
        os.write(write, message.encode())
        os._exit(0)
    os.close(write)
    chunks = []
    while chunk := os.read(read, 4096):
        chunks.append(chunk)
    os.close(read)
    os.waitpid(pid, 0)
    return b"".join(chunks).decode()


class TrialBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("trial_bag_test")
        cls.wrench_pub = rospy.Publisher(TOPICS[0], WrenchStamped, queue_size=100)
        cls.force_pub = rospy.Publisher(TOPICS[1], Float64, queue_size=100)

    def setUp(self) -> None:
        self.tmp = Path(tempfile.mkdtemp(prefix="trial_bag_test_"))
        os.chmod(self.tmp, 0o755)

    def publish(self, recorder: TrialBagRecorder, forces: list[float]) -> None:
        """Publishes one wrench and one force per value; waits until all were written."""
        before = recorder.messages
        for f in forces:
            w = WrenchStamped()
            w.header.frame_id = "ft_sensor"
            w.wrench.force.z = f
            self.wrench_pub.publish(w)
            self.force_pub.publish(Float64(f))
            time.sleep(0.005)
        self.assertTrue(wait_for(lambda: recorder.messages >= before + 2 * len(forces)),
                        f"{recorder.messages - before} of {2 * len(forces)} messages recorded")

    def test_one_bag_per_trial_with_every_message(self) -> None:
        recorder = TrialBagRecorder(self.tmp / "bags", TOPICS)
        self.assertTrue(wait_for(lambda: self.wrench_pub.get_num_connections() > 0
                                 and self.force_pub.get_num_connections() > 0))
        self.publish_unrecorded(recorder)
        path = recorder.start(3)
        self.assertEqual(path, self.tmp / "bags" / "trial_0003.bag")
        self.publish(recorder, [1.0, 2.0, 3.0, 4.0, 5.0])
        recorder.stop()
        recorder.stop()  # safe twice
        self.assertFalse(recorder.recording)
        self.publish_unrecorded(recorder)
        second = recorder.start(4)
        self.publish(recorder, [7.0])
        recorder.close()  # stops and unsubscribes
        self.assertEqual(sorted(p.name for p in (self.tmp / "bags").iterdir()),
                         ["trial_0003.bag", "trial_0004.bag"])
        with rosbag.Bag(str(path)) as bag:
            self.assertEqual(bag.get_type_and_topic_info().topics[TOPICS[0]].msg_type,
                             "geometry_msgs/WrenchStamped")
            forces = [m.data for _, m, _ in bag.read_messages(topics=[TOPICS[1]])]
            wrenches = [m.wrench.force.z for _, m, _ in bag.read_messages(topics=[TOPICS[0]])]
            frames = {m.header.frame_id for _, m, _ in bag.read_messages(topics=[TOPICS[0]])}
        self.assertEqual(forces, [1.0, 2.0, 3.0, 4.0, 5.0])
        self.assertEqual(wrenches, [1.0, 2.0, 3.0, 4.0, 5.0])
        self.assertEqual(frames, {"ft_sensor"})
        with rosbag.Bag(str(second)) as bag:
            self.assertEqual([m.data for _, m, _ in bag.read_messages(topics=[TOPICS[1]])], [7.0])

    def publish_unrecorded(self, recorder: TrialBagRecorder) -> None:
        """Messages while no trial runs go into no bag."""
        self.force_pub.publish(Float64(-1.0))
        time.sleep(0.3)
        self.assertFalse(recorder.recording)

    def test_read_only_directory_is_refused_naming_it(self) -> None:
        read_only = self.tmp / "read_only"
        read_only.mkdir()
        os.chmod(read_only, 0o555)
        message = construction_error_as_nobody(read_only / "bags")
        self.assertIn(str(read_only / "bags"), message)
        self.assertIn("not writable", message)
        message = construction_error_as_nobody(read_only)
        self.assertIn(str(read_only), message)

    def test_too_little_free_space_is_refused_naming_the_path(self) -> None:
        with self.assertRaisesRegex(OSError, f"{self.tmp}.* MB free, less than"):
            TrialBagRecorder(self.tmp, TOPICS, min_free_bytes=10**18)

    def test_no_topics_is_refused(self) -> None:
        with self.assertRaisesRegex(ValueError, "topics"):
            TrialBagRecorder(self.tmp, [])

    def test_bad_trial_index_is_refused(self) -> None:
        recorder = TrialBagRecorder(self.tmp, TOPICS)
        try:
            with self.assertRaisesRegex(ValueError, "trial_index = -1"):
                recorder.start(-1)
        finally:
            recorder.close()


if __name__ == "__main__":
    rostest.rosrun("harness_learning", "trial_bag_test", TrialBagTest)
