"""Lost-packet accounting from MAVLink sequence numbers, one counter per sender.

Every MAVLink sender (system id, component id) numbers its packets 0..255 and wraps. A gap in
one sender's numbers is that many packets lost between it and us; the numbers of different
senders (an autopilot's component 1 and its camera, a GCS forwarded by the autopilot) are
independent and must not be compared with each other. A number that repeats or steps back a
little is a duplicate or a reordered datagram, not 255 losses: steps "back" by up to
`REORDER_WINDOW` are counted as `reordered` and do not move the expected number.

A gap is counted only once the sender's numbering goes on from it (`CONFIRM_AFTER` more
packets in a row) without the old numbering coming back. A forger that sends with the
autopilot's ids (from its address, or before it was pinned) numbers its packets its own way;
interleaved with the autopilot's, each of its packets is a jump that the next genuine packet
contradicts. Those are counted as `interleaved`, not as thousands of losses of the autopilot
(issue 23: rx_lost 15,382 against 3,267 messages received). A forger that sends bursts of
more than `CONFIRM_AFTER` consecutive numbers is still counted as loss.

Pure bookkeeping, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

REORDER_WINDOW = 32  # a step of 256 - k (k <= 32) is read as a late or repeated packet
CONFIRM_AFTER = 2  # packets that must continue a jump in the numbering before it is a loss


@dataclass
class SequenceTracker:
    """Counts lost, reordered, interleaved and received packets per (system id, component id)."""

    lost: int = 0
    reordered: int = 0
    interleaved: int = 0  # packets numbered apart from the sender's own sequence, contradicted
    received: int = 0
    _next: dict[tuple[int, int], int] = field(default_factory=dict)
    # key -> (gap, next number of the jumped-to numbering, packets that continued it)
    _jump: dict[tuple[int, int], tuple[int, int, int]] = field(default_factory=dict)
    per_sender_lost: dict[tuple[int, int], int] = field(default_factory=dict)

    def observe(self, sysid: int, compid: int, seq: int) -> int:
        """Account one packet; returns how many packets are counted lost by it (>= 0)."""
        key = (int(sysid), int(compid))
        seq = int(seq) & 0xFF
        self.received += 1
        expected = self._next.get(key)
        if expected is None:
            self._next[key] = (seq + 1) & 0xFF
            return 0
        jump = self._jump.get(key)
        if seq == expected:  # the sender's numbering goes on: any jump was someone else's
            self._next[key] = (seq + 1) & 0xFF
            if jump is not None:
                self.interleaved += 1 + jump[2]
                del self._jump[key]
            return 0
        if jump is not None and seq == jump[1]:
            gap, _, seen = jump
            if seen + 1 < CONFIRM_AFTER:
                self._jump[key] = (gap, (seq + 1) & 0xFF, seen + 1)
                return 0
            del self._jump[key]  # confirmed: packets were lost, the numbering moved on
            self._next[key] = (seq + 1) & 0xFF
            self.lost += gap
            self.per_sender_lost[key] = self.per_sender_lost.get(key, 0) + gap
            return gap
        gap = (seq - expected) & 0xFF
        if gap >= 256 - REORDER_WINDOW:  # behind the expected number: duplicate or late
            self.reordered += 1
            return 0
        if jump is not None:
            self.interleaved += 1 + jump[2]
        self._jump[key] = (gap, (seq + 1) & 0xFF, 0)
        return 0
