"""Why the robot must hold: stale data and clock jumps (the dropped connection is the link's).

``StreamClock`` watches one topic: each message's header stamp against the
local receive clock. A stamp that goes backwards, or runs ahead of the time
that passed locally by more than ``clock_jump_s``, is a clock jump; a topic
whose last message arrived more than ``stale_after_s`` ago is stale. The same
rules serve the live link (receive clock: ``time.monotonic``) and
``peekpass replan-rosbag`` (receive clock: the bag's log times).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class StreamClock:
    """Freshness and clock checks of one topic.

    Attributes:
        topic: the topic's name (for the messages).
        stale_after_s: longest allowed age of the last message [s].
        clock_jump_s: largest allowed lead of the stamp over the receive clock [s].
        count: messages accepted so far.
        last_stamp_s, last_received_s: of the newest accepted message (NaN before one).
    """

    topic: str
    stale_after_s: float
    clock_jump_s: float
    count: int = 0
    last_stamp_s: float = math.nan
    last_received_s: float = math.nan

    def check(self, stamp_s: float, received_s: float) -> str:
        """Why a message stamped ``stamp_s``, received at ``received_s``, is a clock jump, or ``""``."""
        if not self.count:
            return ""
        d_stamp = stamp_s - self.last_stamp_s
        d_recv = received_s - self.last_received_s
        if d_stamp < 0.0:
            return (f"clock jump on {self.topic}: stamp went back {-d_stamp:.3f} s "
                    f"({self.last_stamp_s:.3f} -> {stamp_s:.3f})")
        if d_stamp - d_recv > self.clock_jump_s:
            return f"clock jump on {self.topic}: stamp ran {d_stamp - d_recv:.3f} s ahead (> {self.clock_jump_s:g} s)"
        return ""

    def record(self, stamp_s: float, received_s: float) -> None:
        """Count a message in: the topic is fresh from ``received_s`` and later stamps compare with ``stamp_s``."""
        self.count += 1
        self.last_stamp_s, self.last_received_s = stamp_s, received_s

    def age_s(self, now_s: float) -> float:
        """Seconds since the last accepted message (inf before one)."""
        return math.inf if not self.count else max(0.0, now_s - self.last_received_s)

    def stale(self, now_s: float) -> str:
        """Why the topic is stale at ``now_s``, or ``""``."""
        if not self.count:
            return f"no {self.topic} received"
        age = self.age_s(now_s)
        if age > self.stale_after_s:
            return f"stale {self.topic}: last message {age:.3f} s ago (> {self.stale_after_s:g} s)"
        return ""

    def stamp_now_s(self, now_s: float) -> float:
        """The sender's clock at ``now_s``, extrapolated from the last message (NaN before one)."""
        return self.last_stamp_s + (now_s - self.last_received_s)
