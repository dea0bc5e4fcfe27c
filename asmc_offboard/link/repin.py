"""Re-learning the autopilot's UDP address on evidence (issue 23; docs/security.md).

The pymavlink backend pins the autopilot's address at its first HEARTBEAT and drops datagrams
from every other address before parsing them. An autopilot that comes back from another port
(a MAVLink router restarted, PX4 restarted on a new port) was then dropped for good: 10 of 10
of its packets counted as spoofed, and the setpoints and the LAND went to the old port. A new
address may now take the pin over, but only on evidence that the autopilot moved, never merely
because someone else sends packets:

1. **The pinned address is silent**: no datagram at all from it for `REPIN_SILENCE_S`. While
   it sends anything, no other address is even parsed (that would be a spoofer beside it).
2. **The new address is the autopilot**: at least `REPIN_MIN_HEARTBEATS` HEARTBEATs from it,
   the first and the last `REPIN_MIN_SPAN_S` apart and none more than `REPIN_MAX_GAP_S` apart,
   each with the autopilot's system and component id, the same autopilot kind (PX4/ArduPilot)
   and a vehicle type, each passing its CRC (bytes from that address that do not parse restart
   the run), all received after the pinned address's last datagram. On a signed link every one
   of those frames must carry a valid, fresh signature (`SignatureVerifier`): a signed link
   never re-pins to unsigned traffic.
3. **No rival**: no other address has sent a frame carrying the autopilot's system id (and, on a
   signed link, a valid signature) during this silence within `REPIN_CONFLICT_WINDOW_S`. Two
   claimants are a conflict: nothing changes (`repin_conflicts`), their datagrams stay dropped.

The work stays bounded. Datagrams from other addresses are looked at only while the pinned
address has been silent for `REPIN_LISTEN_AFTER_S`; of those, only datagrams that carry a
HEARTBEAT frame of the autopilot's ids (`carries_heartbeat`: one C-level search and at most
`SCAN_MAX_HITS` byte checks, no parsing) are parsed, and no more than `ParseBudget` allows:
`REPIN_PARSE_PER_ADDRESS_HZ` per address and `REPIN_PARSE_TOTAL_HZ` in all, for at most
`REPIN_MAX_ADDRESSES` addresses at a time. Everything else is dropped unparsed, as before.

`REPIN_SILENCE_S` is longer than the longest `stale_after_s` a session accepts
(flight/settings.py `STALE_AFTER_MAX_S`): a flight that loses its autopilot has ended before
any re-pin can happen, so a re-pin never feeds a flying control loop with a new sender's
telemetry (a re-pin while engaging stops the engage: flight/session.py); it lets the hand-back
reach an autopilot that only moved (flight/handback.py).

Pure logic, no I/O, no clock: the backend passes every time.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, field

REPIN_LISTEN_AFTER_S = 0.5  # pinned address silent this long: other addresses' HEARTBEATs parsed
REPIN_SILENCE_S = 1.5  # pinned address silent this long: another address may take over
REPIN_MIN_HEARTBEATS = 2  # HEARTBEATs of the autopilot a new address must have sent
REPIN_MIN_SPAN_S = 0.8  # ... spread over at least this (a 1 Hz autopilot: two beats, jittered)
REPIN_MAX_GAP_S = 2.5  # a longer gap between a new address's HEARTBEATs restarts its run
REPIN_CONFLICT_WINDOW_S = 5.0  # a rival's claim this recent (in this silence) blocks a re-pin
REPIN_PARSE_PER_ADDRESS_HZ = 10.0  # candidate datagrams parsed per address per second
REPIN_PARSE_TOTAL_HZ = 40.0  # ... over all addresses
REPIN_MAX_ADDRESSES = 8  # addresses budgeted at a time (more: the newcomers are not parsed)
REPIN_HISTORY = 8  # re-pins remembered for LinkStats.repin_history
SCAN_MAX_HITS = 16  # candidate HEARTBEAT headers checked per datagram before giving up
HEARTBEAT_LEN = 9  # HEARTBEAT's payload (its last byte, mavlink_version, is never 0)


def carries_heartbeat(data: bytes, system: int, component: int) -> bool:
    """Whether ``data`` (one datagram) holds the header of a HEARTBEAT from ``system`` /
    ``component``, MAVLink 2 or 1. No CRC, no parse (that follows if it does): bytes.find for
    the ids followed by message id 0 and at most `SCAN_MAX_HITS` checks of the bytes before."""
    needle = bytes((system & 0xFF, component & 0xFF, 0))
    at = data.find(needle)
    for _ in range(SCAN_MAX_HITS):
        if at < 0:
            return False
        # MAVLink 2: FD len incompat compat seq SYS COMP msgid(3, little-endian)
        if at >= 5 and data[at - 5] == 0xFD and data[at - 4] == HEARTBEAT_LEN and \
                data[at + 3:at + 5] == b"\0\0":
            return True
        # MAVLink 1: FE len seq SYS COMP msgid
        if at >= 3 and data[at - 3] == 0xFE and data[at - 2] == HEARTBEAT_LEN:
            return True
        at = data.find(needle, at + 1)
    return False


class ParseBudget:
    """Token buckets that bound how many candidate datagrams are parsed: per address and in all
    (reader thread only). A bucket holds one second of its rate and refills continuously, so a
    sender over its rate has datagrams admitted spread over time, not phase-locked."""

    def __init__(self, per_address_hz: float = REPIN_PARSE_PER_ADDRESS_HZ,
                 total_hz: float = REPIN_PARSE_TOTAL_HZ,
                 max_addresses: int = REPIN_MAX_ADDRESSES) -> None:
        self.per_address_hz = float(per_address_hz)
        self.total_hz = float(total_hz)
        self.max_addresses = int(max_addresses)
        self._total = (self.total_hz, -1.0)  # (tokens, refilled at)
        self._addresses: dict[Hashable, tuple[float, float]] = {}

    @staticmethod
    def _refill(bucket: tuple[float, float], rate: float, now: float) -> float:
        tokens, at = bucket
        return rate if at < 0 else min(rate, tokens + (now - at) * rate)

    def admit(self, addr: Hashable, now: float) -> bool:
        """Take one token from ``addr``'s bucket and the total; False (nothing taken) if either
        is empty, or if ``addr`` is new and `max_addresses` others are still budgeted."""
        bucket = self._addresses.get(addr)
        if bucket is None:
            if len(self._addresses) >= self.max_addresses:
                rate = self.per_address_hz  # forget addresses whose bucket has refilled (idle)
                self._addresses = {a: b for a, b in self._addresses.items()
                                   if self._refill(b, rate, now) < rate}
                if len(self._addresses) >= self.max_addresses:
                    return False
            bucket = (self.per_address_hz, -1.0)
        mine = self._refill(bucket, self.per_address_hz, now)
        total = self._refill(self._total, self.total_hz, now)
        if mine < 1.0 or total < 1.0:
            self._addresses[addr] = (mine, now)
            self._total = (total, now)
            return False
        self._addresses[addr] = (mine - 1.0, now)
        self._total = (total - 1.0, now)
        return True


@dataclass
class _Candidate:
    heartbeats: deque[float] = field(default_factory=lambda: deque(maxlen=16))
    last_claim_s: float = float("-inf")  # its last frame with the autopilot's system id


@dataclass
class RepinTracker:
    """The evidence of rules 1-3 (module docstring) for the addresses that are not pinned, and the
    re-pins and conflicts it led to. The backend calls `claim` for every frame from another
    address that carries the autopilot's system id (verified, on a signed link) and `broken` for a
    datagram of such an address that failed to parse; `claim` says when to re-pin."""

    repins: int = 0
    conflicts: int = 0  # would-be re-pins refused: another address claimed the autopilot too
    history: deque[str] = field(default_factory=lambda: deque(maxlen=REPIN_HISTORY))
    _candidates: dict[Hashable, _Candidate] = field(default_factory=dict)
    _silent_since_s: float = float("nan")  # the pinned address's last datagram, for this evidence
    conflict_reported: bool = False  # a conflict of this silence was logged already

    def _episode(self, silent_since_s: float) -> None:
        """Evidence is only what arrived after the pinned address's last datagram: a newer
        datagram from it (it is alive) throws all of it away."""
        if silent_since_s != self._silent_since_s:
            self._candidates.clear()
            self._silent_since_s = silent_since_s
            self.conflict_reported = False

    def broken(self, addr: Hashable, silent_since_s: float) -> None:
        """A datagram from ``addr`` did not parse: its run of well-formed HEARTBEATs restarts."""
        self._episode(silent_since_s)
        cand = self._candidates.get(addr)
        if cand is not None:
            cand.heartbeats.clear()

    def claim(self, addr: Hashable, rx_s: float, silent_since_s: float,
              heartbeat: bool) -> bool:
        """A frame with the autopilot's system id from ``addr`` (not the pinned address),
        received at ``rx_s``; ``heartbeat``: it is a HEARTBEAT of the autopilot itself (its
        component, its autopilot kind, a vehicle type). ``silent_since_s``: when the pinned
        address's last datagram arrived. True: ``addr`` takes over the pin now."""
        self._episode(silent_since_s)
        if rx_s <= silent_since_s:
            return False  # older than the pinned address's last word: no evidence
        cand = self._candidates.get(addr)
        if cand is None:
            if len(self._candidates) >= 4 * REPIN_MAX_ADDRESSES:
                return False  # bounded: a newcomer beyond this is never re-pinned to
            cand = self._candidates[addr] = _Candidate()
        cand.last_claim_s = rx_s
        if not heartbeat:
            return False
        beats = cand.heartbeats
        if beats and rx_s - beats[-1] > REPIN_MAX_GAP_S:
            beats.clear()
        beats.append(rx_s)
        if rx_s - silent_since_s < REPIN_SILENCE_S:
            return False
        if len(beats) < REPIN_MIN_HEARTBEATS or beats[-1] - beats[0] < REPIN_MIN_SPAN_S:
            return False
        if self.rivals(addr, rx_s):
            self.conflicts += 1
            return False
        return True

    def rivals(self, addr: Hashable, now_s: float) -> list[Hashable]:
        """Other addresses that claimed the autopilot during this silence, recently."""
        since = max(self._silent_since_s, now_s - REPIN_CONFLICT_WINDOW_S)
        return [a for a, c in self._candidates.items() if a != addr and c.last_claim_s > since]

    def repinned(self, old: str | None, new: str | None) -> None:
        """Record a re-pin (``old`` -> ``new``, as text) and forget the evidence."""
        self.repins += 1
        self.history.append(f"{old} -> {new}")
        self._candidates.clear()
        self._silent_since_s = float("nan")
        self.conflict_reported = False

    def pending(self) -> bool:
        """Some address has sent the autopilot's HEARTBEAT during this silence."""
        return any(c.heartbeats for c in self._candidates.values())
