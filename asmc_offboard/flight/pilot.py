"""The offboard control loop: mission reference -> ASMC -> setpoint, once per telemetry sample.

`AsmcPilot` implements the session's `Pilot`: each fresh sample it computes the controller dt from
the vehicle's clock (``Telemetry.time_boot_s``, so a mock at any ``--speedup`` flies the same),
samples the mission reference, checks the safety limits, runs the outer ASMC (`asmc.OuterAsmc`),
maps the force to normalised thrust (`thrust.py`, freezing the outer integrators when it
saturates) and, at the `rates` level, runs the inner ASMC (`asmc.InnerAsmc`) and converts its torque
to a body-rate setpoint (`rates.py`). Every cycle goes to the flight log.

`flight.mission_flight.fly_mission` ties link, session, pilot and log together.
"""

from __future__ import annotations

import math

import numpy as np

from asmc_offboard.config import (
    ControllerConfig,
    VehicleParams,
)
from asmc_offboard.control.asmc import ControllerKind, InnerAsmc, OuterAsmc, OuterCommand
from asmc_offboard.control.trajectories import RefSample
from asmc_offboard.flight.attitude_lead import AttitudeLead
from asmc_offboard.flight.log import (
    INNER_NOT_RUN,
    NAN3,
    SEGMENT_KIND_CODES,
    FlightLog,
    InnerLoopRecord,
    LogRow,
)
from asmc_offboard.flight.mission_clock import LIFTOFF_HEIGHT_M, TAKEOFF_WAIT_MAX_S, MissionClock
from asmc_offboard.flight.rates import RateModel, euler_rates_from_body, torque_to_body_rates
from asmc_offboard.flight.safety import Breach, BreachKind, check_limits
from asmc_offboard.flight.settings import (
    LEAD_PARAMS,
    OffboardConfig,
    lead_time_constants,
    outer_controller,
    rates_level_controller,
)
from asmc_offboard.flight.thrust import Saturation, ThrustCommand, ThrustMap, map_thrust
from asmc_offboard.flight.types import (
    AttitudeTarget,
    CommandLevel,
    PilotOutput,
    PositionTarget,
)
from asmc_offboard.frames import euler_to_quat
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import AutopilotKind, LandedState
from asmc_offboard.mission import Mission, Reference, Segment, SegmentKind

TOUCHDOWN_ERR_M = 0.08   # land segment: this far above the reference and no longer descending...
TOUCHDOWN_VZ_M_S = 0.05  # ...(vertical speed above -this): the ground holds it, hand over to LAND
GROUND_HOLD_M = 0.15     # rates level: inner loop held at rest below this height in the takeoff
# takeoff: below LIFTOFF_HEIGHT_M the ground holds the vehicle, and the outer loop's ∫e and Γ̂
# are held (they wound up to -2.1 m/s² against it in ArduPilot's spool-up)


def touched_down(tel: Telemetry, kind: SegmentKind, err: np.ndarray, vel: np.ndarray) -> bool:
    """Touchdown before the land segment's end: hand over to the autopilot's LAND at once.
    On real PX4 the estimate's altitude drifted +0.27 m in a flight, so the vehicle sat on
    the ground while the reference still descended, and the horizontal channels wound up
    against ground friction into a tilt breach (2 of 3 MAVSDK runs)."""
    return kind is SegmentKind.LAND and (
        tel.landed_state is LandedState.ON_GROUND
        or (err[2] > TOUCHDOWN_ERR_M and vel[2] > -TOUCHDOWN_VZ_M_S))


def liftoff_breach(clock: MissionClock, height_m: float) -> Breach | None:
    """The takeoff waited for the vehicle longer than TAKEOFF_WAIT_MAX_S: it did not lift."""
    if not clock.waited_too_long:
        return None
    what = ("did not leave the ground" if height_m < LIFTOFF_HEIGHT_M
            else "stopped climbing in the takeoff")
    return Breach(BreachKind.LIFTOFF, clock.held_stalled_s, TAKEOFF_WAIT_MAX_S,
                  f"still {height_m:.2f} m above the arming point after "
                  f"{clock.held_stalled_s:.1f} s of takeoff: {what}")


def mission_output(mission: Mission, t_m: float, ref: Reference,
                   setpoint: AttitudeTarget | PositionTarget, breach: Breach | None,
                   err_norm: float, finished: bool) -> PilotOutput:
    """One cycle's PilotOutput: the setpoint and where the mission stands (both pilots)."""
    return PilotOutput(setpoint, finished=finished, breach=breach.message if breach else None,
                       pos_err_m=err_norm, land_handover=finished and mission.ends_with_land,
                       mission_time_s=t_m, segment_index=ref.segment_index,
                       segment_count=len(mission.segments),
                       segment_kind=mission.segments[ref.segment_index].kind.value,
                       time_left_s=max(0.0, mission.duration_s - t_m))


def mission_log_row(tel: Telemetry, t_m: float, dt_s: float, ref: Reference,
                    kind: SegmentKind, ref_pos: np.ndarray, pos: np.ndarray, vel: np.ndarray, err: np.ndarray,
                    link_age_s: float, **controller: object) -> LogRow:
    """One cycle's log row: the mission and vehicle columns every pilot has, plus
    ``controller``, the LogRow fields of the controller that flew it (NaN where it has none:
    the autopilot's own controller)."""
    fields = dict(s=NAN3, gamma_hat=NAN3, c_hat=NAN3, acc_cmd_enu_m_s2=NAN3,
                  thrust_n=math.nan, thrust_norm=math.nan, thrust_saturation=math.nan,
                  att_cmd_rad=NAN3, inner=INNER_NOT_RUN, att_sent_rad=(math.nan, math.nan))
    fields.update(controller)  # a name LogRow lacks, or one given twice: LogRow's TypeError
    return LogRow(
        t_boot_s=tel.time_boot_s, t_mission_s=t_m, dt_s=dt_s,
        segment=ref.segment_index, segment_kind=SEGMENT_KIND_CODES[kind],
        ref_pos_enu_m=ref_pos, ref_vel_enu_m_s=ref.vel_enu_m_s,
        ref_acc_enu_m_s2=ref.acc_enu_m_s2, ref_yaw_rad=ref.yaw_rad,
        pos_enu_m=pos, vel_enu_m_s=vel, euler_rad=tuple(tel.euler_rad),
        body_rates_flu_rad_s=tel.body_rates_flu_rad_s, err_enu_m=err,
        link_age_s=link_age_s, motor_out_mean=tel.motor_out_mean, **fields)


class AsmcPilot:
    """One mission flown by the ASMC; see the module docstring. Implements session.Pilot."""

    def __init__(self, mission: Mission, level: CommandLevel, offboard: OffboardConfig,
                 controller: ControllerConfig, vehicle: VehicleParams,
                 log: FlightLog | None = None,
                 kind: ControllerKind = ControllerKind.ASMC) -> None:
        self.mission, self.level, self.cfg, self.log = mission, level, offboard, log
        self.vehicle = vehicle
        self.kind = ControllerKind(kind)
        self.outer = OuterAsmc(outer_controller(controller, level, offboard), self.vehicle,
                               self.kind)
        self.inner = (InnerAsmc(rates_level_controller(controller, offboard.rates_inner_gains,
                                                       offboard.rates_filter_omega_rad_s,
                                                       offboard.source),
                                self.vehicle, self.kind)
                      if level is CommandLevel.RATES else None)
        v = self.vehicle
        self.rate_model = RateModel((v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2),
                                    offboard.rate_time_constant_s, offboard.rate_max_rad_s)
        self.tmap: ThrustMap | None = None
        self.lead: AttitudeLead | None = None
        self.tilt_max_rad = controller.asmc.limits.tilt_max_rad
        self.origin_enu_m = np.zeros(3)
        self.clock = MissionClock(mission, offboard.max_dt_s)
        self._last: PilotOutput | None = None
        self.errors_m: list[float] = []  # |position error| per cycle (for tests / summaries)
        self._warm_up()

    def _warm_up(self) -> None:
        """Run the compiled kernels once so no JIT compile lands inside the flight loop."""
        ref = RefSample(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
        cmd = self.outer.update(np.zeros(3), np.zeros(3), ref, 0.0, 0.01)
        if self.inner is not None:
            self.inner.update(np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, cmd.thrust_n, 0.01)
            self.inner.reset()
        self.outer.reset()

    # ---- session.Pilot -----------------------------------------------------------------------

    def wanted_params(self, autopilot: AutopilotKind) -> tuple[str, ...]:
        """Autopilot parameters this pilot models the autopilot's loops with (read in preflight)."""
        if (self.level is CommandLevel.ATTITUDE and self.cfg.lead_enabled
                and self.cfg.lead_time_constant_s is None):
            return LEAD_PARAMS[autopilot]
        return ()

    def configure(self, params: dict[str, float], autopilot: AutopilotKind | None = None) -> None:
        """Set up the attitude lead from the autopilot's parameters (or the configured τ)."""
        if self.level is not CommandLevel.ATTITUDE or not self.cfg.lead_enabled:
            self.lead = None
            return
        tau = self.cfg.lead_time_constant_s
        if tau is None and autopilot is not None:
            tau = lead_time_constants(autopilot, params)
        self.lead = (AttitudeLead(tau, self.cfg.lead_filter_omega_rad_s, self.tilt_max_rad)
                     if tau is not None else None)

    def begin(self, tel: Telemetry, hover_thrust_norm: float) -> None:
        self.origin_enu_m = np.array(tel.pos_enu_m, dtype=float)
        self.clock.begin(tel.time_boot_s)
        self.tmap = ThrustMap(hover_thrust_norm, self.vehicle.mass_kg, self.vehicle.g_m_s2,
                              self.cfg.thrust_min_norm, self.cfg.thrust_max_norm,
                              self.cfg.tilt_comp_max_rad)
        self.outer.reset()
        if self.inner is not None:
            self.inner.reset()
        if self.lead is not None:
            self.lead.reset()

    def step(self, tel: Telemetry, link_age_s: float) -> PilotOutput:
        if self.tmap is None:
            raise RuntimeError("AsmcPilot.step() called before begin()")
        dt = self.clock.advance(tel.time_boot_s)
        if dt is None:
            return self._last  # type: ignore[return-value]  # None only after a first cycle
        pos = np.array(tel.pos_enu_m, dtype=float)
        vel = np.array(tel.vel_enu_m_s, dtype=float)
        height = float(pos[2] - self.origin_enu_m[2])
        t_m = self.clock.mission_time(tel.time_boot_s, height, float(vel[2]))
        ref = self.mission.reference(t_m)
        seg = self.mission.segments[ref.segment_index]
        ref_pos = self.origin_enu_m + ref.pos_enu_m
        err = pos - ref_pos
        err_norm = float(np.linalg.norm(err))
        self.errors_m.append(err_norm)
        breach = self._check_limits(seg, pos, vel, tel.euler_rad)
        breach = breach or liftoff_breach(self.clock, height)
        if seg.kind is SegmentKind.TAKEOFF and height < LIFTOFF_HEIGHT_M:
            # the ground holds the vehicle: ∫e and Γ̂ would only wind up against it
            self.outer.hold_integrators()
        cmd, thrust = self._outer_step(tel, pos, vel, ref, ref_pos, dt)
        sp, inner, sent = self._setpoint(tel, seg.kind, pos, cmd, thrust, dt)
        finished = t_m >= self.mission.duration_s or touched_down(tel, seg.kind, err, vel)
        out = mission_output(self.mission, t_m, ref, sp, breach, err_norm, finished)
        self._last = out
        if self.log is not None:
            self.log.write(mission_log_row(
                tel, t_m, dt, ref, seg.kind, ref_pos, pos, vel, err, link_age_s,
                s=cmd.s, gamma_hat=cmd.gamma_hat, c_hat=cmd.c_hat,
                acc_cmd_enu_m_s2=cmd.acc_cmd_enu_m_s2, thrust_n=thrust.thrust_n,
                thrust_norm=thrust.thrust_norm, thrust_saturation=thrust.saturation.value,
                att_cmd_rad=(cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad), inner=inner,
                att_sent_rad=sent))
        return out

    @property
    def mission_clock_held_s(self) -> float:
        """Vehicle seconds the mission clock waited for the vehicle in takeoffs."""
        return self.clock.held_s

    def _check_limits(self, seg: Segment, pos: np.ndarray, vel: np.ndarray,
                      euler_rad: tuple[float, float, float]) -> Breach | None:
        """The mission's safety limits, relative to the arming origin (minimum altitude only
        between takeoff and land)."""
        roll, pitch, _ = euler_rad
        airborne = seg.kind not in (SegmentKind.TAKEOFF, SegmentKind.LAND)
        breach = check_limits(self.mission.safety, pos - self.origin_enu_m, vel, roll, pitch,
                              airborne)
        return breach

    def _outer_step(self, tel: Telemetry, pos: np.ndarray, vel: np.ndarray, ref: Reference,
                    ref_pos: np.ndarray, dt: float) -> tuple[OuterCommand, ThrustCommand]:
        """The outer ASMC on this sample and its force as normalised thrust."""
        roll, pitch, yaw = tel.euler_rad
        rs = RefSample(ref_pos, ref.vel_enu_m_s, ref.acc_enu_m_s2, ref.yaw_rad,
                       ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2)
        # At the attitude level the autopilot turns to the reference yaw, so roll and pitch must
        # be the tilt *at that yaw* (else the force is rotated by the yaw error); at the rates
        # level the companion's inner loop tilts from the measured heading.
        conv_yaw = ref.yaw_rad if self.level is CommandLevel.ATTITUDE else yaw
        cmd = self.outer.update(pos, vel, rs, conv_yaw, dt)
        acc_z = float(cmd.acc_cmd_enu_m_s2[2]) if self.cfg.tilt_compensation else None
        thrust = map_thrust(self.tmap, cmd.thrust_n, acc_z, roll, pitch)
        if thrust.saturation is not Saturation.NONE:
            self.outer.hold_integrators()  # anti-windup: hold ∫e and Γ̂ while thrust saturates
        return cmd, thrust

    def _setpoint(self, tel: Telemetry, kind: SegmentKind, pos: np.ndarray, cmd: OuterCommand,
                  thrust: ThrustCommand, dt: float
                  ) -> tuple[AttitudeTarget, InnerLoopRecord, tuple[float, float]]:
        """The setpoint of the command level, the inner loop's log record and the (roll, pitch)
        sent [rad] (NaN at the rates level)."""
        if self.level is CommandLevel.RATES:
            if kind is SegmentKind.TAKEOFF and pos[2] - self.origin_enu_m[2] < GROUND_HOLD_M:
                # still on (or just above) the ground: the ground, not the rate loop, holds the
                # attitude, so the inner loop's integrators and adaptive gains would only wind up
                # against it (on real PX4 that whipped the yaw at lift-off); keep them at rest
                self.inner.reset()
            sp, inner = self._rates_setpoint(tel, cmd, thrust, dt)
            return sp, inner, (math.nan, math.nan)
        roll_sp, pitch_sp = cmd.roll_rad, cmd.pitch_rad
        if self.lead is not None:
            roll_sp, pitch_sp = self.lead.update(roll_sp, pitch_sp, dt)
        q = euler_to_quat((roll_sp, pitch_sp, cmd.yaw_rad))
        sp = AttitudeTarget(CommandLevel.ATTITUDE, thrust.thrust_norm,
                            q_enu_flu=tuple(float(v) for v in q))
        return sp, INNER_NOT_RUN, (roll_sp, pitch_sp)


    def _rates_setpoint(self, tel: Telemetry, cmd: OuterCommand, thrust: ThrustCommand,
                        dt: float) -> tuple[AttitudeTarget, InnerLoopRecord]:
        """The `rates` level: inner ASMC torque -> body-rate setpoint (rates.py), and the inner
        loop's record for the log."""
        if self.inner is None:
            raise RuntimeError("the rates level needs the inner loop (level 'rates' at creation)")
        eul_rates = euler_rates_from_body(tel.euler_rad, tel.body_rates_flu_rad_s)
        ic = self.inner.update(np.array(tel.euler_rad), eul_rates, cmd.roll_rad, cmd.pitch_rad,
                               cmd.yaw_rad, thrust.thrust_n, dt)
        rates = torque_to_body_rates(self.rate_model, ic.torque_n_m, tel.euler_rad, eul_rates)
        if np.any(np.abs(rates) >= np.asarray(self.rate_model.rate_max_rad_s) - 1e-9):
            self.inner.hold_integrators()  # anti-windup: the rate setpoint is clipped
        rates_sp = tuple(float(r) for r in rates)
        logged = InnerLoopRecord(rate_cmd_rad_s=rates_sp, torque_n_m=tuple(ic.torque_n_m),
                                 s=tuple(ic.s), gamma_hat=tuple(ic.gamma_hat),
                                 c_hat=tuple(ic.c_hat))
        return AttitudeTarget(CommandLevel.RATES, thrust.thrust_norm, rates_flu_rad_s=rates_sp), logged
