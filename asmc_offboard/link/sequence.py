"""Lost-packet accounting from MAVLink sequence numbers, one counter per sender.

Every MAVLink sender (system id, component id) numbers its packets 0..255 and wraps. A gap in
one sender's numbers is that many packets lost between it and us; the numbers of different
senders (an autopilot's component 1 and its camera, a GCS forwarded by the autopilot) are
independent and must not be compared with each other. A number that repeats or steps back a
little is a duplicate or a reordered datagram, not 255 losses: steps "back" by up to
`REORDER_WINDOW` are counted as `reordered` and do not move the expected number.

Pure bookkeeping, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

REORDER_WINDOW = 32  # a step of 256 - k (k <= 32) is read as a late or repeated packet


@dataclass
class SequenceTracker:
    """Counts lost, reordered and received packets per (system id, component id)."""

    lost: int = 0
    reordered: int = 0
    received: int = 0
    _next: dict[tuple[int, int], int] = field(default_factory=dict)
    per_sender_lost: dict[tuple[int, int], int] = field(default_factory=dict)

    def observe(self, sysid: int, compid: int, seq: int) -> int:
        """Account one packet; returns how many packets this one shows lost (>= 0)."""
        key = (int(sysid), int(compid))
        seq = int(seq) & 0xFF
        self.received += 1
        expected = self._next.get(key)
        if expected is None:
            self._next[key] = (seq + 1) & 0xFF
            return 0
        gap = (seq - expected) & 0xFF
        if gap >= 256 - REORDER_WINDOW:  # behind the expected number: duplicate or late
            self.reordered += 1
            return 0
        self._next[key] = (seq + 1) & 0xFF
        if gap:
            self.lost += gap
            self.per_sender_lost[key] = self.per_sender_lost.get(key, 0) + gap
        return gap
