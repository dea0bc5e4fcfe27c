"""How fast the control loop must run for the controller's gains, and the serial link's plan for it:
`min_control_rate_hz` (refused below it, before arming) and `plan_serial_link` (the stream rate a
baud rate carries)."""

from __future__ import annotations

from dataclasses import dataclass

from asmc_offboard.config import (
    ControllerConfig,
)
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.errors import LinkTooSlow
from asmc_offboard.flight.settings import (
    OffboardConfig,
    outer_controller,
    rates_level_controller,
)
from asmc_offboard.flight.types import CommandLevel, SessionOptions
from asmc_offboard.link.budget import LinkPlan, plan_link, serial_baud

# The fastest mode of a loop closed over the link may advance at most this much per sample
# (λ T, rad). A sample-and-hold lags by ω T / 2 at frequency ω, so at the fastest loop's crossover
# (≈ λ) this costs <= 0.25 rad (14°) of phase margin. PROJECT CHOICE: the 50 Hz default keeps
# every loop below it (outer z 0.24, rates-level roll 0.36), as flown on real PX4 and ArduPilot.
MAX_PHASE_PER_SAMPLE_RAD = 0.5

# serial links, while streaming before arming: telemetry falling this far behind the vehicle clock,
# or more corrupted frames than this fraction of the samples, means the link is queueing/overrunning
SERIAL_QUEUE_LAG_MAX_S = 0.1
SERIAL_CORRUPT_MAX = 0.05


@dataclass(frozen=True)
class ControlRateNeed:
    """The slowest sample rate the controller's gains tolerate, and the loop that sets it."""

    min_rate_hz: float
    loop: str  # e.g. "z channel" or "roll channel (rates level)"
    fastest_rad_s: float  # λ of that loop

    def explain(self) -> str:
        return (f"{self.loop}: fastest mode {self.fastest_rad_s:g} rad/s, at most "
                f"{MAX_PHASE_PER_SAMPLE_RAD:g} rad per sample")


def _channel_speed(g, kind: ControllerKind) -> float:
    """λ of one sliding channel: the gain on the error rate ė, k1 + C2 + Ĉmax/Φ (the switching
    term's slope in its boundary layer); the benchmark's sign(s) chatters at any rate, so only its
    linear part counts."""
    lam = g.k1 + g.c2
    if kind is ControllerKind.ASMC and g.boundary > 0.0:
        lam += g.c_hat_max / g.boundary
    return lam


def min_control_rate_hz(controller: ControllerConfig, level: CommandLevel,
                        offboard: OffboardConfig,
                        kind: ControllerKind = ControllerKind.ASMC) -> ControlRateNeed:
    """The minimum telemetry (= control) rate for the loops the companion closes over the link.

    Each loop's fastest mode λ (rad/s) must move at most ``MAX_PHASE_PER_SAMPLE_RAD`` per sample,
    so the rate is ``max λ / MAX_PHASE_PER_SAMPLE_RAD``. Outer loop (both levels): x, y, z. At the
    `rates` level also the inner loop with the rates level's own gains and its command filter
    (configs/offboard.yaml). The PID cascade: its velocity (and at `rates` its rate) P gains.
    Pure math."""
    kind = ControllerKind(kind)
    loops: dict[str, float] = {}
    if kind is ControllerKind.PID:
        pid = controller.pid
        loops["velocity loop (xy)"] = pid.vel_p_xy
        loops["velocity loop (z)"] = pid.vel_p_z
        if level is CommandLevel.RATES:
            for axis, p in zip(("roll", "pitch", "yaw"), pid.rate_p):
                loops[f"{axis} rate loop (rates level)"] = p
    else:
        outer = outer_controller(controller, level, offboard)
        for axis in ("x", "y", "z"):
            loops[f"{axis} channel"] = _channel_speed(outer.asmc.channel(axis), kind)
        if level is CommandLevel.RATES:
            inner = rates_level_controller(controller, offboard.rates_inner_gains,
                                           offboard.rates_filter_omega_rad_s, offboard.source)
            for axis in ("roll", "pitch", "yaw"):
                loops[f"{axis} channel (rates level)"] = _channel_speed(inner.asmc.channel(axis),
                                                                        kind)
            loops["command filter (rates level)"] = inner.asmc.filter_omega_rad_s
    loop, lam = max(loops.items(), key=lambda kv: kv[1])
    return ControlRateNeed(lam / MAX_PHASE_PER_SAMPLE_RAD, loop, lam)


def plan_serial_link(url: str, telemetry_rate_hz: float, need: ControlRateNeed,
                     signed: bool = False) -> LinkPlan | None:
    """The link budget of a serial URL (None for UDP / TCP): the telemetry rate that fits, at most
    the configured `telemetry_rate_hz` (OffboardConfig.telemetry_rate_hz(level)).
    Raises LinkTooSlow (naming the baud rate and the rates) when the link cannot carry the loop."""
    baud = serial_baud(url)
    if baud is None:
        return None
    plan = plan_link(baud, telemetry_rate_hz, need.min_rate_hz, signed)
    if not plan.carries_loop:
        raise LinkTooSlow(plan.refusal(need.explain()))
    return plan


def streamed_rate_hz(seen: list[tuple[float, float]]) -> float:
    """The telemetry rate the loop really gets over a link, from the (vehicle time, arrival time)
    of the distinct samples streamed against before arming (the vehicle clock, so a mock's
    speed-up does not count); 0 with fewer than two samples."""
    span = seen[-1][0] - seen[0][0] if len(seen) > 1 else 0.0
    return (len(seen) - 1) / span if span > 0.0 else 0.0


def check_streamed_rate(seen: list[tuple[float, float]], corrupted: int, url: str,
                        opt: SessionOptions) -> None:
    """LinkTooSlow if the streamed rate (`streamed_rate_hz`) is below what the loop needs, or if
    a serial link falls behind the vehicle clock or corrupts frames (`corrupted`: the frames
    dropped while streaming); refused before the mode change and arming."""
    span = seen[-1][0] - seen[0][0] if len(seen) > 1 else 0.0
    measured_hz = streamed_rate_hz(seen)
    baud = serial_baud(url)
    over = f" over a {baud}-baud serial link" if baud is not None else ""
    if measured_hz < opt.min_telemetry_rate_hz:
        raise LinkTooSlow(
            f"telemetry arrived at {measured_hz:.1f} samples/s{over} "
            f"({len(seen)} samples in {span:.2f} s of vehicle time while streaming, "
            f"{opt.telemetry_rate_hz:g} Hz requested), but the control loop needs "
            f">= {opt.min_telemetry_rate_hz:.0f} Hz: not arming")
    if baud is not None and len(seen) > 1:
        # A serial link that carries less than its baud rate says (a radio whose air rate is
        # lower, a mis-set SERIALn_BAUD) queues: the samples arrive ever later than the vehicle
        # clock, then its buffers overrun and frames arrive corrupted. Either would be flown as
        # seconds of delay. A real autopilot's clock runs at wall speed; a mock run faster only
        # makes the lag negative.
        lag = (seen[-1][1] - seen[0][1]) - span
        if lag > SERIAL_QUEUE_LAG_MAX_S or corrupted > SERIAL_CORRUPT_MAX * len(seen):
            raise LinkTooSlow(
                f"the {baud}-baud serial link does not keep up: over {span:.2f} s of vehicle "
                f"time the telemetry fell {lag:.2f} s behind and {corrupted} corrupted frames "
                f"arrived ({len(seen)} samples at {opt.telemetry_rate_hz:g} Hz requested); it "
                f"carries less than {baud} baud (a radio's air rate, the autopilot's "
                f"SERIALn_BAUD?): not arming")
