"""Batched publishing of a high-rate topic over rospy's TCPROS connections."""

from __future__ import annotations

import contextlib
import io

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
