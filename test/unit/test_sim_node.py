"""sim_node's stepping and reset (harness_learning.ros.sim_node.SimNode) without a ROS master:
publishers that only record what they are given."""

from __future__ import annotations

import numpy as np
import pytest

from harness_learning.execution.planning import check_start
from harness_learning.ros.sim_node import Rates, SimNode
from harness_learning.sim import World, load_board_config
from harness_learning.sim.runner import PACKAGE_ROOT, TRACKING_SETTLE, Runner, task_positions


class Recorder:
    """Stands in for rospy.Publisher: keeps the stamp [s] of each message published; nobody
    subscribes the wrist camera."""

    def __init__(self, topic: str, kind, queue_size=None) -> None:
        self.topic, self.published, self.last = topic, [], None

    def get_num_connections(self) -> int:
        return 0 if "wrist" in self.topic else 1

    def publish(self, msg) -> None:
        stamp = msg.clock if hasattr(msg, "clock") else getattr(msg, "header", None)
        stamp = stamp if stamp is None or hasattr(stamp, "to_sec") else stamp.stamp
        self.published.append(None if stamp is None else stamp.to_sec())
        if hasattr(msg, "wrench"):
            f, t = msg.wrench.force, msg.wrench.torque
            self.last = (f.x, f.y, f.z, t.x, t.y, t.z)


@pytest.fixture(scope="module")
def node():
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), noise=False)
    return SimNode(world, Runner(world), "spc1", Rates(wrist_camera=10.0),
                   make_publisher=Recorder)


def test_reset_to_a_named_state_restores_it_but_the_clock_never_goes_back(node):
    world = node.world
    world.save_state("named")
    saved_time, saved_cable = world.time, world.cable_points("spc")
    q = world.joint_positions
    q_moved = q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    node.command(world.time, np.array([0.0, 0.2]), np.vstack([q, q_moved]))
    for _ in range(300):
        node.step_once()
    assert not np.allclose(world.joint_positions, q)
    before = world.time
    node.reset_world("named")
    assert world.time >= before > saved_time
    np.testing.assert_allclose(world.cable_points("spc"), saved_cable, atol=1e-6)
    np.testing.assert_allclose(world.joint_positions, q)
    node.step_once()  # the arm holds the restored joints, it does not return to q_moved
    np.testing.assert_allclose(world.joint_positions, q, atol=1e-9)
    node.reset_world("named")
    clock = node.clock_pub.published
    assert clock and np.all(np.diff(clock) > 0.0)


def test_streams_come_at_their_rates_the_top_camera_only_at_rest_the_wrist_only_when_watched(
        node):
    world = node.world
    for pub in (node.clock_pub, node.wrench_pub, node.joint_pub, node.top_pub):
        pub.published.clear()
    t0 = world.time
    q = world.joint_positions
    node.command(t0, np.array([0.0, 0.6]), np.vstack([q, q + 0.05]))  # 0.6 s + settling
    while world.time < t0 + 1.5:
        node.step_once()
    span = world.time - t0
    assert len(node.wrench_pub.published) == pytest.approx(1000 * span, abs=2)
    assert len(node.joint_pub.published) == pytest.approx(250 * span, abs=2)
    assert len(node.clock_pub.published) == pytest.approx(250 * span, abs=2)
    top = np.array(node.top_pub.published)
    assert top.size >= 1 and np.all(top >= t0 + 0.6), top  # none while moving
    assert top[0] <= t0 + 0.6 + TRACKING_SETTLE + 0.002, top  # the first at once at rest
    assert not node.wrist_pub.published  # 10 Hz, but only while subscribed


def test_a_trajectory_whose_first_point_is_far_from_the_joints_is_refused(node):
    world = node.world
    q = world.joint_positions
    far = q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2 * node.max_start_distance])
    node.command(world.time, np.array([0.0, 0.5]), np.vstack([far, far]))
    for _ in range(100):
        node.step_once()
    np.testing.assert_allclose(world.joint_positions, q, atol=1e-9)
    with pytest.raises(ValueError, match="from the current joints"):
        check_start(far, q, tuple(f"panda_joint{i}" for i in range(1, 8)),
                    node.max_start_distance)


def test_grasp_with_no_bundle_between_the_fingers_fails_saying_so(node):
    node.reset_world("initial")  # the fingers high above the board
    with pytest.raises(RuntimeError, match="bundle"):
        node._grasp()
    assert node.world.grasped is None


def _trial(node, state: str, seed: int, idle_steps: int, delay: float, plan) -> np.ndarray:
    """The wrench readings [N, N·m] of one trial after ~reset to state and an idle time."""
    node.reset_world(state, trial_seed=seed)
    for _ in range(idle_steps):
        node.step_once()
    node.command(node.world.time + delay, plan.times, plan.joints)
    readings = []
    while len(readings) < 500:
        node.step_once()
        if not node._frozen:
            readings.append(node.wrench_pub.last)
    return np.array(readings)


def test_reset_gives_the_same_trial_whatever_the_idle_time_and_the_trials_before():
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), noise=True)
    runner = Runner(world)
    node = SimNode(world, runner, "spc1", make_publisher=Recorder, seed=4)
    node.reset_world()
    world.save_state("trial")
    task = runner.task("spc1")
    plan = runner.plan(task_positions(task), task.orientation, task.speed)
    first = _trial(node, "trial", 7, 13, 0.0, plan)
    other = _trial(node, "trial", 8, 0, 0.0021, plan)  # another trial in between
    world.data.time += 100.0  # and a later clock
    again = _trial(node, "trial", 7, 211, 0.0137, plan)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)  # another seed, other noise
    assert np.max(np.abs(first - other)) < 1.0  # ... and only the noise differs


def test_bias_drift_grows_the_published_wrench_with_simulated_time():
    world = World(load_board_config(PACKAGE_ROOT / "config" / "board.yaml"), noise=False)
    node = SimNode(world, Runner(world), "spc1", make_publisher=Recorder,
                   bias_drift=[0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    node.reset_world("initial")
    t0 = node._drift_origin
    for _ in range(300):
        node.step_once()
    drift = np.array(node.wrench_pub.last) - world.wrench()
    np.testing.assert_allclose(drift, [0.0, 0.0, 2.0 * (world.time - t0) / 60.0, 0, 0, 0],
                               atol=1e-12)
    assert drift[2] > 0.009


class Connection:
    """A TCPROS connection double: collects the written bytes, or fails."""

    def __init__(self, fail: bool = False) -> None:
        self.data, self.fail, self.closed = b"", fail, False

    def write_data(self, data: bytes) -> None:
        if self.fail:
            raise OSError("broken pipe")
        self.data += data

    def close(self) -> None:
        self.closed = True


def test_a_batch_writes_the_length_prefixed_frames_rospy_would_and_drops_a_broken_connection():
    import struct
    from types import SimpleNamespace

    import rospy
    from geometry_msgs.msg import WrenchStamped

    from harness_learning.ros.batch import Batch

    good, broken = Connection(), Connection(fail=True)
    batch = Batch(SimpleNamespace(impl=SimpleNamespace(seq=0, connections=[good, broken])))
    msg = WrenchStamped()
    for i in range(3):  # one message object reused, as sim_node does
        msg.header.stamp = rospy.Time.from_sec(1.0 + 0.001 * i)
        msg.wrench.force.z = float(i)
        batch.add(msg)
    assert good.data == b""  # nothing written before the flush
    batch.flush()
    frames, data = [], good.data
    while data:
        (n,) = struct.unpack("<I", data[:4])
        frames.append(WrenchStamped().deserialize(data[4:4 + n]))
        data = data[4 + n:]
    assert [f.wrench.force.z for f in frames] == [0.0, 1.0, 2.0]
    assert [f.header.seq for f in frames] == [1, 2, 3]
    assert [f.header.stamp.to_sec() for f in frames] == pytest.approx([1.0, 1.001, 1.002])
    assert broken.closed and not good.closed
    batch.flush()  # empty: writes nothing
    assert len(good.data) == sum(4 + len(_serialised(f)) for f in frames)


def _serialised(msg) -> bytes:
    import io

    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.getvalue()


class TextRecorder:
    """Stands in for the fault publisher: keeps each message's text."""

    def __init__(self) -> None:
        self.texts: list[str] = []
        self.stamps: list[float] = []

    def get_num_connections(self) -> int:
        return 1

    def publish(self, msg) -> None:
        self.texts.append(msg.status[0].message)
        self.stamps.append(msg.header.stamp.to_sec())


def test_a_diverging_step_restores_the_start_state_and_reports_the_simulation_fault(node):
    world = node.world
    node.reset_world("")
    start_cable, start_q = world.cable_points("spc"), world.joint_positions
    node.fault_pub = faults = TextRecorder()
    q = world.joint_positions
    node.command(world.time, np.array([0.0, 0.5]),
                 np.vstack([q, q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2])]))
    for _ in range(50):
        node.step_once()
    world.data.xfrc_applied[world._cables["spc"][6], :3] = [0.0, 0.0, 1e12]  # a real blow-up
    try:
        for _ in range(5):
            node.step_once()
    finally:
        world.data.xfrc_applied[:] = 0.0
    assert len(faults.texts) == 1, faults.texts
    text = faults.texts[0]
    assert text.startswith("simulation fault: mjWARN_BADQACC") and "in sim_node" in text
    assert "restored the start state of task 'spc1'" in text
    assert faults.stamps[0] == pytest.approx(world.time, abs=0.01)  # the clock never went back
    # The world is the start state again, held still; nothing of the blow-up is left.
    np.testing.assert_allclose(world.cable_points("spc"), start_cable, atol=1e-9)
    np.testing.assert_allclose(world.joint_positions, start_q, atol=1e-12)
    assert np.isfinite(world.data.qvel).all()
    # The next motion runs normally.
    node.command(world.time, np.array([0.0, 0.5]),
                 np.vstack([start_q, start_q + np.array([0.0] * 6 + [0.2])]))
    for _ in range(1500):
        node.step_once()
    assert len(faults.texts) == 1
    assert world.joint_positions[6] == pytest.approx(start_q[6] + 0.2, abs=1e-3)
