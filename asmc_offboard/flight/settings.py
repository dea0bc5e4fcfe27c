"""The offboard settings (configs/offboard.yaml) as a validated `OffboardConfig`: the session's timing,
the thrust mapping, the rates level's inner gains and autopilot model, the optional attitude lead."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from asmc_offboard.config import ControllerConfig, Section, read_yaml
from asmc_offboard.errors import ConfigError
from asmc_offboard.flight.types import CommandLevel, SessionOptions
from asmc_offboard.link.modes import AutopilotKind

# the longest stale_after_s accepted: a flight that loses its autopilot ends within it, before the
# link may re-learn the autopilot's address (link/repin.py REPIN_SILENCE_S is longer)
STALE_AFTER_MAX_S = 1.0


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
    connect_timeout_s: float  # fly / inspect: wall time for the HEARTBEAT on --connect
    mock_connect_timeout_s: float  # the same for the bundled mock fly starts
    mavsdk_stall_timeout_s: float  # MAVSDK backend: setpoint stall that stops its re-sending
    lead_enabled: bool = False
    lead_filter_omega_rad_s: float = 20.0
    lead_time_constant_s: tuple[float, float] | None = None  # None: from the autopilot's params
    # rates level: inner-loop gains for flying through an autopilot's rate loop (per axis
    # overrides of the controller's roll/pitch/yaw channels; empty = the controller's own)
    rates_inner_gains: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    # rates level: the outer (x, y, z) channels' overrides; the companion's own inner loop through
    # the autopilot's rate loop is slower than the autopilot's attitude loop, so the outer loop
    # flies slower gains there (empty = the controller's own)
    rates_outer_gains: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    rates_filter_omega_rad_s: float | None = None  # rates level: the inner command filter's ω
    # rates level: its own telemetry (= control) rate; None = session.telemetry_rate_hz
    rates_telemetry_rate_hz: float | None = None
    source: str = ""

    def telemetry_rate_hz(self, level: CommandLevel) -> float:
        """The telemetry rate asked for, and so the control rate, at this command level."""
        if level is CommandLevel.RATES and self.rates_telemetry_rate_hz is not None:
            return self.rates_telemetry_rate_hz
        return self.session.telemetry_rate_hz


def load_offboard(path: str | Path, **session_overrides: object) -> OffboardConfig:
    """Load and validate the offboard settings at ``path``; ConfigError names file, key and
    range. ``session_overrides`` replace fields of the session's options (e.g. a CLI flag)."""
    path = Path(path)
    sec = Section(read_yaml(path), path, "").section("offboard")
    sec.reject_unknown({"telemetry_rate_hz", "stream_before_s", "stale_after_s",
                        "command_timeout_s", "arm_timeout_s", "land_timeout_s", "ready_timeout_s",
                        "idle_thrust_norm", "max_dt_s", "thrust", "rates", "streams_off",
                        "attitude_lead", "lost_link_mode_timeout_s", "arm_retry_period_s",
                        "stale_resend_period_s", "connect_timeout_s", "mock_connect_timeout_s",
                        "mavsdk_stall_timeout_s", "estimator_reset_rate_hz"})
    thr = sec.section("thrust")
    thr.reject_unknown({"min_norm", "max_norm", "tilt_compensation", "tilt_comp_max_rad"})
    rat = sec.section("rates")
    rat.reject_unknown({"time_constant_s", "rate_max_rad_s", "inner_gains", "outer_gains",
                        "command_filter_omega_rad_s", "telemetry_rate_hz"})
    lead = sec.section("attitude_lead") if "attitude_lead" in sec.data else None
    if lead is not None:
        lead.reject_unknown({"enabled", "filter_omega_rad_s", "time_constant_s"})
    session = SessionOptions(
        telemetry_rate_hz=sec.number("telemetry_rate_hz", 5.0, 1000.0),
        stream_before_s=sec.number("stream_before_s", 1.0, 10.0),
        stale_after_s=sec.number("stale_after_s", 0.05, STALE_AFTER_MAX_S),
        command_timeout_s=sec.number("command_timeout_s", 0.1, 30.0),
        arm_timeout_s=sec.number("arm_timeout_s", 0.1, 120.0),
        ready_timeout_s=sec.number("ready_timeout_s", 0.1, 600.0),
        land_timeout_s=sec.number("land_timeout_s", 0.0, 600.0),
        idle_thrust_norm=sec.number("idle_thrust_norm", 0.0, 0.3),
        lost_link_mode_timeout_s=sec.number("lost_link_mode_timeout_s", 0.05, 5.0),
        arm_retry_period_s=sec.number("arm_retry_period_s", 0.01, 5.0),
        stale_resend_period_s=sec.number("stale_resend_period_s", 0.005, 0.2),
        streams_off=_names(sec, "streams_off"),
        estimator_reset_rate_hz=sec.number("estimator_reset_rate_hz", 0.0, 50.0),
    )
    if session_overrides:
        session = dataclasses.replace(session, **session_overrides)
    lo = thr.number("min_norm", 0.0, 0.5)
    return OffboardConfig(
        session=session,
        max_dt_s=sec.number("max_dt_s", 0.001, 1.0),
        connect_timeout_s=sec.number("connect_timeout_s", 0.1, 600.0),
        mock_connect_timeout_s=sec.number("mock_connect_timeout_s", 0.1, 600.0),
        mavsdk_stall_timeout_s=sec.number("mavsdk_stall_timeout_s", 0.05, 2.0),
        thrust_min_norm=lo,
        thrust_max_norm=thr.number("max_norm", max(lo, 0.5), 1.0, lo_open=True),
        tilt_compensation=thr.boolean("tilt_compensation", True),
        tilt_comp_max_rad=thr.number("tilt_comp_max_rad", 0.0, 1.4),
        rate_time_constant_s=tuple(rat.vector("time_constant_s", 3, 1e-3, 1.0)),
        rate_max_rad_s=tuple(rat.vector("rate_max_rad_s", 3, 0.1, 20.0)),
        lead_enabled=lead.boolean("enabled", False) if lead is not None else False,
        lead_filter_omega_rad_s=(lead.number("filter_omega_rad_s", 1.0, 200.0, default=20.0)
                                 if lead is not None else 20.0),
        lead_time_constant_s=_lead_tau(lead),
        rates_inner_gains=_channel_gains(rat, "inner_gains", ("roll", "pitch", "yaw")),
        rates_outer_gains=_channel_gains(rat, "outer_gains", ("x", "y", "z")),
        rates_filter_omega_rad_s=(rat.number("command_filter_omega_rad_s", 1.0, 200.0)
                                  if "command_filter_omega_rad_s" in rat.data else None),
        rates_telemetry_rate_hz=(rat.number("telemetry_rate_hz", 5.0, 1000.0)
                                 if "telemetry_rate_hz" in rat.data else None),
        source=str(path),
    )


INNER_GAIN_KEYS = ("k1", "k2", "c2", "gamma", "c_hat0", "c_hat_max", "gamma_max", "eps",
                   "adapt_filter_s", "adapt_noise_k", "adapt_leak_1_s")


def _channel_gains(rat: Section, key: str, axes: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """rates.<key>: {axis: {k1: .., k2: .., ...}} overriding the controller's channels."""
    if key not in rat.data:
        return {}
    sec = rat.section(key)
    sec.reject_unknown(set(axes))
    out: dict[str, dict[str, float]] = {}
    for axis in axes:
        if axis not in sec.data:
            continue
        ax = sec.section(axis)
        ax.reject_unknown(set(INNER_GAIN_KEYS))
        out[axis] = {k: ax.number(k, 0.0, 1e5) for k in INNER_GAIN_KEYS if k in ax.data}
    return out


def rates_level_controller(controller: ControllerConfig, gains: dict[str, dict[str, float]],
                           filter_omega_rad_s: float | None = None,
                           source: str = "configs/offboard.yaml",
                           key: str = "inner_gains") -> ControllerConfig:
    """The controller with the rates level's channel gains (offboard.rates.<key>; and the inner
    command filter) in place of its own."""
    if filter_omega_rad_s is not None:
        controller = dataclasses.replace(controller, asmc=dataclasses.replace(
            controller.asmc, filter_omega_rad_s=filter_omega_rad_s))
    if not gains:
        return controller
    channels = dict(controller.asmc.channels)
    for axis, over in gains.items():
        g = dataclasses.replace(channels[axis], **over)
        if g.c_hat0 > g.c_hat_max:
            raise ConfigError(source, f"offboard.rates.{key}.{axis}.c_hat0",
                              f"= {g.c_hat0:g} exceeds c_hat_max = {g.c_hat_max:g}")
        channels[axis] = g
    asmc = dataclasses.replace(controller.asmc, channels=channels)
    return dataclasses.replace(controller, asmc=asmc)


def outer_controller(controller: ControllerConfig, level: CommandLevel,
                     offboard: OffboardConfig) -> ControllerConfig:
    """The controller the outer loop flies at this command level: at the rates level with
    offboard.rates.outer_gains in place of the controller's x, y, z channels."""
    if level is not CommandLevel.RATES or not offboard.rates_outer_gains:
        return controller
    return rates_level_controller(controller, offboard.rates_outer_gains, None, offboard.source,
                                  key="outer_gains")


def _lead_tau(lead: Section | None) -> tuple[float, float] | None:
    """attitude_lead.time_constant_s: 'auto' (from the autopilot's parameters) or [roll, pitch]."""
    if lead is None or lead.data.get("time_constant_s", "auto") == "auto":
        return None
    return tuple(lead.vector("time_constant_s", 2, 0.0, 1.0))  # type: ignore[return-value]


# the autopilot parameters that give the attitude loop's time constant (attitude_lead.py)
LEAD_PARAMS = {AutopilotKind.PX4: ("MC_ROLL_P", "MC_PITCH_P"),
               AutopilotKind.ARDUPILOT: ("ATC_INPUT_TC",)}


def lead_time_constants(autopilot: AutopilotKind, params: dict[str, float],
                        ) -> tuple[float, float] | None:
    """τ (roll, pitch) of the autopilot's attitude loop from its parameters, None if unknown.

    PX4's attitude loop is proportional, ω_sp = P (q_sp ⊖ q): τ = 1 / MC_ROLL_P, 1 / MC_PITCH_P.
    ArduPilot shapes an attitude target with time constant ATC_INPUT_TC and tracks the shaped
    target with rate feed-forward: τ = ATC_INPUT_TC on both axes."""
    if autopilot is AutopilotKind.PX4:
        p = [params.get(n, math.nan) for n in LEAD_PARAMS[autopilot]]
        if all(math.isfinite(v) and v > 1.0 for v in p):
            return (1.0 / p[0], 1.0 / p[1])
        return None
    tc = params.get("ATC_INPUT_TC", math.nan)
    if math.isfinite(tc) and 0.0 <= tc <= 1.0:
        return (tc, tc)
    return None


def _names(sec: Section, key: str) -> tuple[str, ...]:
    """A list of MAVLink message names (upper case letters, digits, underscores)."""
    raw = sec.data.get(key, [])
    ok = isinstance(raw, list) and all(
        isinstance(n, str) and n.replace("_", "").isalnum() and n.upper() == n for n in raw)
    if not ok:
        raise ConfigError(sec.path, sec.key(key),
                          f"{raw!r}: allowed a list of MAVLink message names, e.g. [ATTITUDE]")
    return tuple(raw)
