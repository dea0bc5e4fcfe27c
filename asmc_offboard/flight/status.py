"""What a flight shows while it flies and records when it ends: the phase lines, the live status
line (fitted to 80 columns; ``\\r`` updates on a terminal, plain lines at a lower rate on a file or
journal), its security part, and the link's counters for meta.json."""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

from asmc_offboard.link.base import Link, LinkStats

STATUS_WIDTH = 79        # an 80-column terminal wraps a line of 80 (the cursor's last column)
PLAIN_PERIOD_S = 2.0     # not a terminal: one status line per this much wall time
PHASE_PREFIX = "-- "     # as PX4's offboard examples print their phases


def count_or_na(n: int) -> str:
    return str(n) if n >= 0 else "n/a"


def security_status(st: LinkStats) -> str:
    """The status line's security part: shown when signing is on or something was dropped."""
    if not (st.signed or st.rx_rejected > 0 or st.rx_spoofed > 0 or st.rx_implausible > 0):
        return ""
    return (f" {'signed' if st.signed else 'unsigned'} rej={count_or_na(st.rx_rejected)}"
            f" spoof={count_or_na(st.rx_spoofed)} implaus={st.rx_implausible}")


@dataclasses.dataclass(frozen=True)
class FlightStatus:
    """One status line's content: mission time from arming [s], the segment flown (index from 0,
    count, kind), mission time left [s], |position error| [m], normalised thrust, and the link."""

    mission_time_s: float
    segment_index: int
    segment_count: int
    segment_kind: str
    time_left_s: float
    pos_err_m: float
    thrust_norm: float
    link: LinkStats


def _num(value: float, fmt: str, width: int) -> str:
    return f"{value:{fmt}}" if math.isfinite(value) else "-".rjust(width)


def format_status(s: FlightStatus, width: int = STATUS_WIDTH) -> str:
    """The live status line, at most ``width`` characters, e.g.
    ``T+  8.1s hold       2/3 left  9.4s err 0.079m thr 0.46 674/s  2ms lost 0``: mission time,
    segment kind and number, time left, |position error|, thrust, messages/s and telemetry age.
    To fit, the security part is shortened, then the lost count dropped, then the security part,
    before anything about the flight is."""
    st = s.link
    seg = (f"{s.segment_kind:<10} {s.segment_index + 1}/{s.segment_count}"
           if s.segment_index >= 0 else f"{'-':<10} -/-")
    age_ms = st.telemetry_age_s * 1000.0
    core = (f"T+{_num(s.mission_time_s, '5.1f', 5)}s {seg} left{_num(s.time_left_s, '5.1f', 5)}s"
            f" err {_num(s.pos_err_m, '5.3f', 5)}m thr {_num(s.thrust_norm, '4.2f', 4)}"
            f" {_num(st.rx_rate_hz, '3.0f', 3)}/s {_num(age_ms, '2.0f', 2)}ms")
    lost = f" lost {count_or_na(st.rx_lost)}"
    short = _short_security(st)
    for extra in (lost + security_status(st), lost + short, short, lost, ""):
        if len(core) + len(extra) <= width:
            return core + extra
    return core[:width]


def _short_security(st: LinkStats) -> str:
    if not security_status(st):
        return ""
    return (f" {'sig' if st.signed else 'unsig'} r{count_or_na(st.rx_rejected)}"
            f" s{count_or_na(st.rx_spoofed)} i{st.rx_implausible}")


class Console:
    """The flight's lines on one stream (stderr by default): phase lines (``say``), lines that
    must never be dropped (``line``: a takeover) and the live status line (``live``).

    On a terminal ``live`` rewrites one line with ``\\r``; otherwise (a file, a pipe, a journal)
    it writes a plain line at most every ``plain_period_s`` of wall time. Writing never raises:
    a closed or broken stderr must not stop a flight or its hand-back."""

    def __init__(self, stream: TextIO | None = None, *, tty: bool | None = None,
                 plain_period_s: float = PLAIN_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._stream = stream
        self._tty = tty
        self.plain_period_s = plain_period_s
        self._clock = clock
        self._pending = 0       # length of the \r line on screen (terminal only)
        self._last_plain_s = -math.inf

    @property
    def stream(self) -> TextIO:
        return self._stream if self._stream is not None else sys.stderr

    @property
    def tty(self) -> bool:
        if self._tty is None:
            try:
                self._tty = bool(self.stream.isatty())
            except (AttributeError, ValueError, OSError):
                self._tty = False
        return self._tty

    def say(self, text: str) -> None:
        """A phase line: ``-- text``."""
        self.line(PHASE_PREFIX + text)

    def line(self, text: str) -> None:
        """A whole line, after the live line (if one is on screen)."""
        self._write(("\n" if self._pending else "") + text + "\n")
        self._pending = 0

    def live(self, text: str) -> None:
        """The live status line."""
        if self.tty:
            pad = " " * max(0, self._pending - len(text))
            self._write("\r" + text + pad)
            self._pending = len(text)
            return
        now = self._clock()
        if now - self._last_plain_s < self.plain_period_s:
            return
        self._last_plain_s = now
        self._write(text + "\n")

    def end(self) -> None:
        """Finish the live line (before a summary is printed)."""
        if self._pending:
            self._write("\n")
            self._pending = 0

    def _write(self, data: str) -> None:
        try:
            self.stream.write(data)
            self.stream.flush()
        except (OSError, ValueError):
            pass  # stderr closed or broken: the flight goes on regardless


def link_record(link: Link) -> dict[str, object]:
    """The link's counters and security state for meta.json (never the key itself)."""
    rec: dict[str, object] = dict(dataclasses.asdict(link.stats()))
    signing = link.signing
    rec["signing_key_id"] = signing.fingerprint if signing is not None else None
    return rec  # pinned_address: LinkStats's (UDP: host and port; tcpin: the host alone)
