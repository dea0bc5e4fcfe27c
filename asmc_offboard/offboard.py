"""The offboard control loop: mission reference -> ASMC -> setpoint, once per telemetry sample.

`AsmcPilot` implements the session's `Pilot`: each fresh sample it computes the controller dt from
the vehicle's clock (``Telemetry.time_boot_s``, so a mock at any ``--speedup`` flies the same),
samples the mission reference, checks the safety limits, runs the outer ASMC (`asmc.OuterAsmc`),
maps the force to normalised thrust (`thrust.py`, freezing the outer integrators when it
saturates) and, at the `rates` level, runs the inner ASMC (`asmc.InnerAsmc`) and converts its torque
to a body-rate setpoint (`rates.py`). Every cycle goes to the flight log.

`fly_mission(...)` ties link, session, pilot and log together for the CLI and the tests.
"""

from __future__ import annotations

import asyncio
import math
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asmc_offboard.asmc import InnerAsmc, OuterAsmc, OuterCommand
from asmc_offboard.config import (
    CONFIG_DIR,
    ControllerConfig,
    Section,
    VehicleParams,
    load_controller,
    load_vehicle,
    read_yaml,
)
from asmc_offboard.errors import ConfigError, LinkTimeout
from asmc_offboard.flightlog import PHASE_CODES, FlightLog
from asmc_offboard.frames import euler_to_quat
from asmc_offboard.link.base import Link, Telemetry
from asmc_offboard.mission import Mission, SegmentKind
from asmc_offboard.rates import RateModel, euler_rates_from_body, torque_to_body_rates
from asmc_offboard.safety import check_limits
from asmc_offboard.session import (
    CommandLevel,
    OffboardSession,
    Phase,
    PilotOutput,
    SessionInterrupted,
    SessionOptions,
    SessionResult,
    Setpoint,
)
from asmc_offboard.thrust import Saturation, ThrustCommand, ThrustMap, map_thrust
from asmc_offboard.trajectories import RefSample

DEFAULT_OFFBOARD = CONFIG_DIR / "offboard.yaml"
NAN3 = (math.nan, math.nan, math.nan)
MAX_CLOCK_REPEATS = 50   # samples with a vehicle clock that did not advance (≈ 1 s at 50 Hz)


@dataclass(frozen=True)
class OffboardConfig:
    """configs/offboard.yaml: session timing, thrust mapping and the rates-level model."""

    session: SessionOptions
    max_dt_s: float
    thrust_min_norm: float
    thrust_max_norm: float
    tilt_compensation: bool
    tilt_comp_max_rad: float
    rate_time_constant_s: tuple[float, float, float]
    rate_max_rad_s: tuple[float, float, float]
    source: str = ""


def load_offboard(path: str | Path | None = None, **session_overrides: object) -> OffboardConfig:
    """Load and validate the offboard settings; ConfigError names file, key and range."""
    path = Path(path) if path else DEFAULT_OFFBOARD
    sec = Section(read_yaml(path), path, "").section("offboard")
    sec.reject_unknown({"telemetry_rate_hz", "stream_before_s", "stale_after_s",
                        "command_timeout_s", "arm_timeout_s", "land_timeout_s", "ready_timeout_s",
                        "idle_thrust_norm", "max_dt_s", "thrust", "rates", "streams_off"})
    thr = sec.section("thrust")
    thr.reject_unknown({"min_norm", "max_norm", "tilt_compensation", "tilt_comp_max_rad"})
    rat = sec.section("rates")
    rat.reject_unknown({"time_constant_s", "rate_max_rad_s"})
    session = SessionOptions(
        telemetry_rate_hz=sec.number("telemetry_rate_hz", 5.0, 1000.0),
        stream_before_s=sec.number("stream_before_s", 1.0, 10.0),
        stale_after_s=sec.number("stale_after_s", 0.05, 1.0),
        command_timeout_s=sec.number("command_timeout_s", 0.1, 30.0),
        arm_timeout_s=sec.number("arm_timeout_s", 0.1, 120.0),
        ready_timeout_s=sec.number("ready_timeout_s", 0.1, 600.0),
        land_timeout_s=sec.number("land_timeout_s", 0.0, 600.0),
        idle_thrust_norm=sec.number("idle_thrust_norm", 0.0, 0.3),
        streams_off=_names(sec, "streams_off"),
    )
    if session_overrides:
        session = SessionOptions(**{**session.__dict__, **session_overrides})
    lo = thr.number("min_norm", 0.0, 0.5)
    return OffboardConfig(
        session=session,
        max_dt_s=sec.number("max_dt_s", 0.001, 1.0),
        thrust_min_norm=lo,
        thrust_max_norm=thr.number("max_norm", max(lo, 0.5), 1.0, lo_open=True),
        tilt_compensation=thr.boolean("tilt_compensation", True),
        tilt_comp_max_rad=thr.number("tilt_comp_max_rad", 0.0, 1.4),
        rate_time_constant_s=tuple(rat.vector("time_constant_s", 3, 1e-3, 1.0)),
        rate_max_rad_s=tuple(rat.vector("rate_max_rad_s", 3, 0.1, 20.0)),
        source=str(path),
    )


def _names(sec: Section, key: str) -> tuple[str, ...]:
    """A list of MAVLink message names (upper case letters, digits, underscores)."""
    raw = sec.data.get(key, [])
    ok = isinstance(raw, list) and all(
        isinstance(n, str) and n.replace("_", "").isalnum() and n.upper() == n for n in raw)
    if not ok:
        raise ConfigError(sec.path, sec.key(key),
                          f"{raw!r}: allowed a list of MAVLink message names, e.g. [ATTITUDE]")
    return tuple(raw)


class AsmcPilot:
    """One mission flown by the ASMC; see the module docstring. Implements session.Pilot."""

    def __init__(self, mission: Mission, level: CommandLevel, offboard: OffboardConfig,
                 controller: ControllerConfig | None = None,
                 vehicle: VehicleParams | None = None, log: FlightLog | None = None) -> None:
        self.mission, self.level, self.cfg, self.log = mission, level, offboard, log
        self.vehicle = vehicle or load_vehicle()
        controller = controller or load_controller()
        self.outer = OuterAsmc(controller, self.vehicle)
        self.inner = InnerAsmc(controller, self.vehicle) if level is CommandLevel.RATES else None
        v = self.vehicle
        self.rate_model = RateModel((v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2),
                                    offboard.rate_time_constant_s, offboard.rate_max_rad_s)
        self.tmap: ThrustMap | None = None
        self.origin_enu_m = np.zeros(3)
        self._t0_s = 0.0
        self._last_t_s = 0.0
        self._last: PilotOutput | None = None
        self._clock_repeats = 0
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

    def begin(self, tel: Telemetry, hover_thrust_norm: float) -> None:
        self.origin_enu_m = np.array(tel.pos_enu_m, dtype=float)
        self._t0_s = self._last_t_s = tel.time_boot_s
        self.tmap = ThrustMap(hover_thrust_norm, self.vehicle.mass_kg, self.vehicle.g_m_s2,
                              self.cfg.thrust_min_norm, self.cfg.thrust_max_norm,
                              self.cfg.tilt_comp_max_rad)
        self.outer.reset()
        if self.inner is not None:
            self.inner.reset()

    def step(self, tel: Telemetry, link_age_s: float) -> PilotOutput:
        assert self.tmap is not None, "begin() first"
        dt = tel.time_boot_s - self._last_t_s
        if dt <= 0.0 and self._last is not None:
            # the same vehicle instant (a re-sent message): repeat, but not forever: a vehicle
            # clock that stops or runs backwards (a reboot) must not keep a stale setpoint alive
            self._clock_repeats += 1
            if self._clock_repeats > MAX_CLOCK_REPEATS:
                raise LinkTimeout(f"the vehicle clock has not advanced for {self._clock_repeats} "
                                  f"samples (time_boot {tel.time_boot_s:.3f} s): stopping")
            return self._last
        self._clock_repeats = 0
        dt = min(max(dt, 1e-4), self.cfg.max_dt_s)
        self._last_t_s = tel.time_boot_s
        t_m = tel.time_boot_s - self._t0_s
        ref = self.mission.reference(t_m)
        seg = self.mission.segments[ref.segment_index]
        pos = np.array(tel.pos_enu_m, dtype=float)
        vel = np.array(tel.vel_enu_m_s, dtype=float)
        roll, pitch, yaw = tel.euler_rad
        ref_pos = self.origin_enu_m + ref.pos_enu_m
        err = pos - ref_pos
        err_norm = float(np.linalg.norm(err))
        self.errors_m.append(err_norm)

        airborne = seg.kind not in (SegmentKind.TAKEOFF, SegmentKind.LAND)
        breach = check_limits(self.mission.safety, pos - self.origin_enu_m, vel, roll, pitch,
                              airborne)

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

        if self.level is CommandLevel.RATES:
            sp, inner = self._rates_setpoint(tel, cmd, thrust, dt)
        else:
            q = euler_to_quat((cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad))
            sp = Setpoint(CommandLevel.ATTITUDE, thrust.thrust_norm,
                          q_enu_flu=tuple(float(v) for v in q))
            inner = NAN3 * 5  # rate command, torque, s, Γ̂, Ĉ of the inner loop: not run

        finished = t_m >= self.mission.duration_s
        out = PilotOutput(sp, finished=finished, breach=breach.message if breach else None,
                          pos_err_m=err_norm,
                          land_handover=finished and self.mission.ends_with_land)
        self._last = out
        if self.log is not None:
            self.log.write((
                tel.time_boot_s, t_m, dt, ref.segment_index, PHASE_CODES[seg.kind],
                *ref_pos, *ref.vel_enu_m_s, *ref.acc_enu_m_s2, ref.yaw_rad,
                *pos, *vel, roll, pitch, yaw, *tel.body_rates_flu_rad_s,
                *err, *cmd.s, *cmd.gamma_hat, *cmd.c_hat, *cmd.acc_cmd_enu_m_s2,
                thrust.thrust_n, thrust.thrust_norm, thrust.saturation.value,
                cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad, *inner, link_age_s))
        return out

    def _rates_setpoint(self, tel: Telemetry, cmd: OuterCommand, thrust: ThrustCommand,
                        dt: float) -> tuple[Setpoint, tuple[float, ...]]:
        """The `rates` level: inner ASMC torque -> body-rate setpoint (rates.py), plus the 15
        inner-loop log values (rate command, torque, s, Γ̂, Ĉ; roll, pitch, yaw each)."""
        assert self.inner is not None
        eul_rates = euler_rates_from_body(tel.euler_rad, tel.body_rates_flu_rad_s)
        ic = self.inner.update(np.array(tel.euler_rad), eul_rates, cmd.roll_rad, cmd.pitch_rad,
                               cmd.yaw_rad, thrust.thrust_n, dt)
        rates = torque_to_body_rates(self.rate_model, ic.torque_nm, tel.euler_rad, eul_rates)
        rates_sp = tuple(float(r) for r in rates)
        logged = (*rates_sp, *ic.torque_nm, *ic.s, *ic.gamma_hat, *ic.c_hat)
        return Setpoint(CommandLevel.RATES, thrust.thrust_norm, rates_flu_rad_s=rates_sp), logged


async def fly_mission(link: Link, mission: Mission, level: CommandLevel, offboard: OffboardConfig,
                      log_dir: str | Path | None = None,
                      status: Callable[[str], None] | None = None,
                      controller: ControllerConfig | None = None,
                      vehicle: VehicleParams | None = None,
                      handle_signals: bool = True) -> tuple[SessionResult, AsmcPilot]:
    """Fly ``mission`` over an open ``link``; Ctrl-C / SIGTERM end it into LAND.

    Returns the session result and the pilot (its ``errors_m`` for summaries). The flight log
    (if ``log_dir``) is closed with the exit reason on every path.
    """
    meta = {"mission": mission.name, "mission_file": mission.source, "level": level.value,
            "autopilot": link.autopilot.value, "url": link.url,
            "offboard_config": offboard.source}
    log = FlightLog(log_dir, meta).open() if log_dir is not None else None
    options = SessionOptions(**{**offboard.session.__dict__, "level": level})
    try:
        pilot = AsmcPilot(mission, level, offboard, controller, vehicle, log)
    except BaseException:
        if log is not None:
            log.close(exit_reason="error")
        raise
    session = OffboardSession(link, options, log, status)
    loop = asyncio.get_running_loop()
    installed: list[int] = []
    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, session.interrupt)
                installed.append(sig)
            except (NotImplementedError, RuntimeError, ValueError):
                pass
    try:
        async with session:
            await session.fly(pilot)
    except SessionInterrupted:
        pass   # Ctrl-C before the flight began: handed back, result.reason says so
    finally:
        for sig in installed:
            loop.remove_signal_handler(sig)
        if log is not None and session.phase is not Phase.DONE:
            log.close(exit_reason="error")
    return session.result, pilot
