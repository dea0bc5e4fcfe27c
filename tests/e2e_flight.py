"""Helpers for the end-to-end flights (tests/flight/test_*_e2e.py): the mock vehicle in its own
process with its trajectory log, the rising-circle mission they fly, and one flight over the real
pymavlink link.

The mock is `sitl-mock` as a subprocess on a free 127.0.0.1 port (PX4: it sends UDP to the port, as
PX4 SITL does; ArduPilot: it serves TCP, as ArduPilot SITL does); `stop()` always kills it. It runs
`SPEEDUP` times faster than real time; the controller's dt comes from the vehicle's clock, so the
flight is the same. Its trajectory log (`--log`, with mode names and its events) is the ground
truth for what the vehicle did after the controller let go.
"""

from __future__ import annotations

import asyncio
import csv
import os
import signal
import subprocess
from pathlib import Path

from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle

from asmc_offboard.cli.embedded_mock import mock_command
from asmc_offboard.cli.fly_cmd import connect_with_retry
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.flight.log import TLOG_NAME
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link.loopback import stop_process
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.mission import compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()
OFFBOARD = bundled_offboard(status_period_s=0.0, set_guid_options=True)
SPEEDUP = 3.0
AUTOPILOTS = [AutopilotKind.PX4, AutopilotKind.ARDUPILOT]
ROOT = Path(__file__).resolve().parents[1]

# The paper's rising circle, short: 14 s on the circle (2 s speed ramps), then land. The takeoff
# climbs at 0.5 m/s as configs/missions/rising_circle.yaml does: ArduPilot spools its motors up for
# 2.4 s before it leaves the ground, and a 1 m/s takeoff to 1 m is over by then (a min-altitude
# breach, on the realistic mock as it would be on the real Copter).
CIRCLE = {
    "name": "e2e-rising-circle",
    "safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 4], "z": [-0.5, 5]},
               "max_tilt_deg": 35, "max_speed_m_s": 3.0, "min_altitude_m": 0.3},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
        {"kind": "hold", "duration_s": 1.0},
        {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0, "omega_rad_s": 0.5,
         "climb_m_s": 0.1, "duration_s": 14.0, "ramp_s": 2.0},
        {"kind": "land", "speed_m_s": 1.0},
    ],
}


class Mock:
    """sitl-mock in its own process with a trajectory log; stop() kills it for sure."""

    def __init__(self, autopilot: AutopilotKind, directory: Path, scenario: str | None = None,
                 ideal: bool = False, speedup: float | None = None,
                 extra: list[str] | None = None):
        self.speedup = speedup or SPEEDUP
        argv, self.url = mock_command(autopilot, self.speedup, scenario,
                                      (["--ideal"] if ideal else []) + list(extra or []))
        self.csv = directory / "mock.csv"
        argv += ["--log", str(self.csv), "--log-every", "0.05"]
        self.out = open(directory / "mock.out", "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(argv, stdout=self.out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=ROOT)

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGCONT)  # a test may have stopped it (SIGSTOP)
            except ProcessLookupError:
                pass
            stop_process(self.proc, 5.0)
        self.out.close()

    def rows(self) -> list[dict]:
        with open(self.csv, newline="") as f:
            return list(csv.DictReader(f))

    def events(self) -> list[str]:
        p = Path(str(self.csv) + ".events")
        return p.read_text().splitlines() if p.exists() else []


async def fly(mock: Mock, doc: dict, level: CommandLevel, log_dir: Path, during=None,
              kind: ControllerKind = ControllerKind.ASMC, controller=None):
    """Connect to the mock and fly doc; `during(link)` runs alongside (e.g. to cut the link)."""
    mission = compile_mission(doc, doc["name"], check_fence=not doc.get("allow_geofence_breach"))
    # the mock's clock rate is known, as fly knows its embedded mock's (a lockstep mock runs
    # behind its speed-up whenever it waits for us, never ahead)
    link = await connect_with_retry(mock.url, 60.0, None, str(log_dir / TLOG_NAME),
                                    vehicle_clock_rate=mock.speedup)
    side = asyncio.create_task(during(link)) if during else None
    try:
        result, _ = await fly_mission(link, mission, level, OFFBOARD, log_dir,
                                      handle_signals=False, kind=kind,
                                      controller=controller or CONTROLLER, vehicle=VEHICLE)
        after = (link.latest_telemetry(), link.current_mode())
    finally:
        if side is not None:
            side.cancel()
            await asyncio.gather(side, return_exceptions=True)
        await link.close()
    return result, after

