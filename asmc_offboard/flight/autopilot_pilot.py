"""The autopilot's own position controller as a fourth controller (``fly --controller autopilot``).

`AutopilotPilot` implements the session's `Pilot` like `pilot.AsmcPilot` does, with the same
mission clock (the vehicle's ``time_boot_s``), the same reference, safety limits, touchdown
hand-over and flight log, but computes no command: each cycle the mission's reference
(position, velocity, acceleration and yaw, ENU, relative to the arming origin) goes to the
autopilot as a `PositionTarget` (SET_POSITION_TARGET_LOCAL_NED, docs/flying.md), and PX4's
mc_pos_control / ArduPilot's AC_PosControl fly it. So one mission compares all four controllers
on the same vehicle. The log's thrust and attitude-command columns are NaN (not commanded);
ref_*, pos_*, err_* are filled as for the others.
"""

from __future__ import annotations

import numpy as np

from asmc_offboard.flight.log import FlightLog
from asmc_offboard.flight.mission_clock import MissionClock
from asmc_offboard.flight.pilot import (
    liftoff_breach,
    mission_log_row,
    mission_output,
    touched_down,
)
from asmc_offboard.flight.safety import check_limits
from asmc_offboard.flight.types import PilotOutput, PositionTarget
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.mission import Mission, SegmentKind

AUTOPILOT_CONTROLLER = "autopilot"  # the --controller name and meta.json's "controller"
# the rate the reference is streamed at must keep both autopilots' offboard timeouts far away
# (PX4 COM_OF_LOSS_T 1 s; ArduPilot's GUID_TIMEOUT 3 s) and sample the reference finely; the
# tracking loop itself runs on the autopilot
AUTOPILOT_MIN_RATE_HZ = 10.0
MAX_DT_S = 0.1  # the logged dt is clamped to this (a gap in telemetry, not a control input)


class AutopilotPilot:
    """One mission flown by the autopilot's position controller; see the module docstring."""

    def __init__(self, mission: Mission, log: FlightLog | None = None) -> None:
        self.mission, self.log = mission, log
        self.origin_enu_m = np.zeros(3)
        self.clock = MissionClock(mission, MAX_DT_S)
        self._last: PilotOutput | None = None
        self.errors_m: list[float] = []  # |position error| per cycle (for tests / summaries)

    # ---- session.Pilot -----------------------------------------------------------------------

    def wanted_params(self, autopilot: AutopilotKind) -> tuple[str, ...]:
        return ()

    def configure(self, params: dict[str, float], autopilot: AutopilotKind | None = None) -> None:
        return None

    def begin(self, tel: Telemetry, hover_thrust_norm: float) -> None:
        self.origin_enu_m = np.array(tel.pos_enu_m, dtype=float)
        self.clock.begin(tel.time_boot_s)

    def step(self, tel: Telemetry, link_age_s: float) -> PilotOutput:
        dt = self.clock.advance(tel.time_boot_s)
        if dt is None:
            return self._last  # type: ignore[return-value]  # None only after a first cycle
        pos = np.array(tel.pos_enu_m, dtype=float)
        vel = np.array(tel.vel_enu_m_s, dtype=float)
        height = float(pos[2] - self.origin_enu_m[2])
        # the same takeoff leash as the ASMC's: ArduPilot's GUIDED takeoff (docs/flying.md)
        # spools its motors up before it climbs, and the mission must not be in its hold by then
        t_m = self.clock.mission_time(tel.time_boot_s, height, float(vel[2]))
        ref = self.mission.reference(t_m)
        seg = self.mission.segments[ref.segment_index]
        ref_pos = self.origin_enu_m + ref.pos_enu_m
        err = pos - ref_pos
        err_norm = float(np.linalg.norm(err))
        self.errors_m.append(err_norm)
        roll, pitch, _ = tel.euler_rad
        airborne = seg.kind not in (SegmentKind.TAKEOFF, SegmentKind.LAND)
        breach = (check_limits(self.mission.safety, pos - self.origin_enu_m, vel, roll, pitch,
                               airborne)
                  or liftoff_breach(self.clock, height))
        sp = PositionTarget(tuple(float(v) for v in ref_pos),
                            tuple(float(v) for v in ref.vel_enu_m_s),
                            tuple(float(v) for v in ref.acc_enu_m_s2), float(ref.yaw_rad))
        finished = t_m >= self.mission.duration_s or touched_down(tel, seg.kind, err, vel)
        out = mission_output(self.mission, t_m, ref, sp, breach, err_norm, finished)
        self._last = out
        if self.log is not None:
            self.log.write(mission_log_row(tel, t_m, dt, ref, seg.kind, ref_pos, pos, vel, err,
                                           link_age_s))
        return out
