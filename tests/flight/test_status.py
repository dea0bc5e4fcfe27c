"""The live status line (80 columns, mission time, segment, time left) and the console that shows
it: carriage-return updates on a terminal, plain lines at a lower rate elsewhere."""

from __future__ import annotations

import dataclasses
import io
import math

import pytest

from asmc_offboard.flight.status import STATUS_WIDTH, Console, FlightStatus, format_status
from asmc_offboard.link.base import LinkStats

LINK = LinkStats(rx_messages=1000, rx_bad=0, rx_lost=0, tx_messages=500, rx_rate_hz=674.0,
                 heartbeat_age_s=0.3, telemetry_age_s=0.002, telemetry_samples=400)


def test_that_the_status_line_shows_mission_time_segment_and_time_left():
    line = format_status(FlightStatus(8.14, 1, 3, "hold", 9.36, 0.0794, 0.4612, LINK))
    assert line == "T+  8.1s hold       2/3 left  9.4s err 0.079m thr 0.46 674/s  2ms lost 0"


@pytest.mark.parametrize("status", [
    FlightStatus(999.9, 11, 12, "trajectory", 999.9, 9.999, 1.0, dataclasses.replace(
        LINK, rx_rate_hz=9999.0, telemetry_age_s=0.999, rx_lost=99999, signed=True,
        rx_rejected=999, rx_spoofed=99, rx_implausible=9)),
    FlightStatus(45.0, 2, 4, "trajectory", 20.0, 0.05, 0.5, dataclasses.replace(
        LINK, signed=True, rx_rejected=3, rx_spoofed=1, rx_implausible=2)),
    FlightStatus(math.nan, -1, 0, "", math.nan, math.nan, 0.5, LINK),
    FlightStatus(1.0, 0, 3, "takeoff", 16.5, 0.01, 0.51, dataclasses.replace(LINK, rx_lost=-1)),
])
def test_that_the_status_line_fits_80_columns(status):
    line = format_status(status)
    assert len(line) <= STATUS_WIDTH == 79
    assert line.startswith("T+")
    assert " left" in line and " err " in line and " thr " in line


def test_that_the_security_part_is_shortened_before_it_is_dropped():
    st = dataclasses.replace(LINK, signed=True, rx_rejected=3, rx_spoofed=1, rx_implausible=2)
    line = format_status(FlightStatus(45.0, 2, 4, "trajectory", 20.0, 0.05, 0.5, st))
    assert line == ("T+ 45.0s trajectory 3/4 left 20.0s err 0.050m thr 0.50 674/s  2ms"
                    " sig r3 s1 i2")


def test_that_on_a_terminal_the_line_is_rewritten_and_a_phase_line_starts_fresh():
    out = io.StringIO()
    console = Console(out, tty=True)
    console.live("T+ long line")
    console.live("T+ short")
    console.say("handing back: LAND")
    assert out.getvalue() == "\rT+ long line\rT+ short    \n-- handing back: LAND\n"


def test_that_elsewhere_status_lines_are_plain_and_every_two_seconds():
    out = io.StringIO()
    now = [0.0]
    console = Console(out, tty=False, clock=lambda: now[0])
    for k in range(11):  # one update every 0.5 s for 5 s
        now[0] = 0.5 * k
        console.live(f"T+{now[0]:.1f}")
    console.line("TAKEN OVER: mode changed")  # never dropped
    assert out.getvalue().splitlines() == ["T+0.0", "T+2.0", "T+4.0",
                                           "TAKEN OVER: mode changed"]


def test_that_a_broken_stderr_does_not_raise():
    out = io.StringIO()
    out.close()
    console = Console(out, tty=False)
    console.say("arming")
    console.live("T+ 1.0")
    console.end()
