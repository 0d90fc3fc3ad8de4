"""One rosbag per trial: every message of a set of topics while a trial runs.

The supervisor (learn.launch record:=true) builds one TrialBagRecorder for the run, calls
start(i) as trial i (its trials.jsonl index) begins and stop() when it ends. The bag is
written as directory/trial_NNNN.bag.active and renamed to trial_NNNN.bag once it is closed and
fsync'ed, so a trial_NNNN.bag is always complete (a crash leaves only an .active file, which
`rosbag reindex` can repair). Messages are stamped with their receipt time (rospy.Time.now():
simulated time in the simulation), as `rosbag record` does.

Read a bag back with `rosbag info`, `rosbag play`, `rostopic echo -b BAG -p TOPIC` or rqt_bag.
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path

import rosbag
import rospy

from harness_learning.learning.memory import fsync_path

DIGITS = 4  # trial_NNNN.bag


def bag_name(trial_index: int) -> str:
    """trial_NNNN.bag of a trials.jsonl index (>= 0)."""
    if isinstance(trial_index, bool) or not isinstance(trial_index, int) or trial_index < 0:
        raise ValueError(f"trial_index = {trial_index!r}: must be an integer >= 0")
    return f"trial_{trial_index:0{DIGITS}d}.bag"


def check_directory(directory: Path, min_free_bytes: int) -> None:
    """Creates `directory` and proves it writable (a probe file, so that root on a read-only
    file system is refused too) with at least min_free_bytes free. OSError naming the path."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".probe_"):
            pass
    except OSError as error:
        raise OSError(error.errno, f"trial bags: directory {directory} is not writable: "
                                   f"{error.strerror or error}") from error
    stat = os.statvfs(directory)
    free = stat.f_bavail * stat.f_frsize
    if free < min_free_bytes:
        raise OSError(f"trial bags: directory {directory} has {free / 1e6:.1f} MB free, less "
                      f"than the {min_free_bytes / 1e6:.1f} MB required (min_free_bytes)")


class TrialBagRecorder:
    """Records `topics` (any message type) into one bag per trial under `directory`.

    Construction checks the directory (created when missing; OSError naming it when it is not
    writable or has less than min_free_bytes [bytes] free; ValueError for an empty topic list)
    and subscribes to the topics, so that the check fails at the start of a run, never in it.
    """

    def __init__(self, directory: Path, topics: Sequence[str],
                 min_free_bytes: int = 100_000_000) -> None:
        self.directory = Path(directory)
        self.topics = [str(t) for t in topics]
        if not self.topics or any(not t for t in self.topics):
            raise ValueError(f"trial bags for {self.directory}: topics = {self.topics!r:.200}: "
                             "need at least one non-empty topic name")
        if min_free_bytes < 0:
            raise ValueError(f"trial bags: min_free_bytes = {min_free_bytes!r}: must be >= 0")
        check_directory(self.directory, int(min_free_bytes))
        self._lock = threading.Lock()
        self._bag: rosbag.Bag | None = None
        self._active: Path | None = None
        self._path: Path | None = None
        self.messages = 0  # written into the current (or last) bag
        self._subscribers = [rospy.Subscriber(t, rospy.AnyMsg, self._on_message, callback_args=t,
                                              queue_size=1000) for t in self.topics]

    @property
    def recording(self) -> bool:
        """True between start() and stop()."""
        return self._bag is not None

    def start(self, trial_index: int) -> Path:
        """Opens directory/trial_NNNN.bag (written as .active until stop) and records every
        message of the topics from now on. A bag still open is stopped first. Returns the
        bag's final path."""
        path = self.directory / bag_name(trial_index)
        self.stop()
        active = path.with_name(path.name + ".active")
        bag = rosbag.Bag(str(active), "w")
        with self._lock:
            self._bag, self._active, self._path, self.messages = bag, active, path, 0
        return path

    def stop(self) -> None:
        """Closes the bag, fsyncs it and gives it its final name. Safe to call twice."""
        with self._lock:
            bag, active, path = self._bag, self._active, self._path
            self._bag = self._active = None
        if bag is None:
            return
        bag.close()
        fsync_path(active)
        os.replace(active, path)
        fsync_path(self.directory)

    def close(self) -> None:
        """Stops recording and unsubscribes from the topics."""
        self.stop()
        for subscriber in self._subscribers:
            subscriber.unregister()
        self._subscribers = []

    def _on_message(self, msg: rospy.AnyMsg, topic: str) -> None:
        header = msg._connection_header
        raw_type = type("RawType", (), {"_md5sum": header["md5sum"],
                                        "_full_text": header.get("message_definition", ""),
                                        "_type": header["type"]})
        stamp = rospy.Time.now()
        with self._lock:
            if self._bag is None:
                return
            self._bag.write(topic, (header["type"], msg._buff, header["md5sum"], raw_type),
                            t=stamp, raw=True)
            self.messages += 1
