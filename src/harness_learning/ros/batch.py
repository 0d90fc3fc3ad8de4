"""sim_node's publishing: the streams' rates and batched publishing of a high-rate topic over
rospy's TCPROS connections."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

import rospy
from rospy.msg import serialize_message


class Batch:
    """Messages of one topic collected and written to each subscriber in one socket write.

    TCPROS frames are length-prefixed, so the concatenated frames are the byte stream rospy
    would send one by one; only the wakeups of the subscribers are fewer. `add(msg)`
    serialises at once (the message may be reused); `flush()` writes. A publisher without
    rospy's `impl` (a test double) gets each message through publish() instead.
    """

    def __init__(self, publisher) -> None:
        self.publisher = publisher
        self.impl = getattr(publisher, "impl", None)
        self.buffer = io.BytesIO()

    def add(self, msg) -> None:
        impl = self.impl
        if impl is None:
            self.publisher.publish(msg)
        elif impl.connections:
            impl.seq += 1
            serialize_message(self.buffer, impl.seq, msg)

    def flush(self) -> None:
        data = self.buffer.getvalue()
        if not data:
            return
        self.buffer.seek(0)
        self.buffer.truncate(0)
        for connection in list(self.impl.connections):
            try:
                connection.write_data(data)
            except Exception:  # as rospy's publish(): a failed connection is dropped
                with contextlib.suppress(Exception):
                    connection.close()  # calls back into the topic's remove_connection


@dataclass(frozen=True)
class Rates:
    """Publishing rates [Hz of simulated time]; 0 = never (top_camera_moving only)."""

    joint_state: float = 250.0
    clock: float = 250.0
    top_camera: float = 2.0
    top_camera_moving: float = 0.0
    wrist_camera: float = 1.0
    markers: float = 2.0

    def __post_init__(self) -> None:
        for key, value in vars(self).items():
            least = "≥ 0" if key == "top_camera_moving" else "> 0"
            if not (value >= 0.0 if key == "top_camera_moving" else value > 0.0):
                raise ValueError(f"sim_node rate {key} = {value!r} Hz: must be {least}")

    @staticmethod
    def from_parameters() -> Rates:
        """From the private parameters ~<field>_rate (~marker_rate for markers)."""
        d = Rates()
        return Rates(**{f: float(rospy.get_param(f"~{f.rstrip('s')}_rate", v))
                        for f, v in vars(d).items()})


def every(rate: float, dt: float) -> int:
    """Steps of dt [s] between two events at rate [Hz]; 0 = never."""
    return max(1, round(1.0 / rate / dt)) if rate > 0.0 else 0
