"""Assembles `Telemetry` samples from position, attitude and state pieces (backend-neutral).

Backends feed wire-frame pieces (NED/FRD, as the messages carry them) from the event-loop
thread; this class converts them once, through `asmc_offboard.frames`, and publishes a sample
whenever both a new position and a new attitude have arrived since the previous sample.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque

import numpy as np

from asmc_offboard import frames
from asmc_offboard.errors import ImplausibleTelemetry, LinkTimeout
from asmc_offboard.link.base import (
    MOTOR_COUNT,
    MOTOR_OUTPUT_STALE_S,
    StatusText,
    Telemetry,
    VehicleState,
    VehicleStateListener,
)
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState, decode_mode
from asmc_offboard.link.plausibility import PlausibilityGate, PlausibilityLimits


def _check_finite(*groups: tuple[float, ...], what: str) -> None:
    """ValueError for a message carrying NaN/inf: such a sample must never reach a controller."""
    for group in groups:
        if not all(math.isfinite(v) for v in group):
            raise ValueError(f"{what} with non-finite values {group!r} dropped")


STATUSTEXT_KEEP = 32  # the autopilot's newest STATUSTEXTs kept for a takeover's cause

# rejected samples closer together than this make one run; a run of hold_after_s holds the flight
PERSIST_GAP_S = 0.1
# the vehicle clock going back more than this is a reboot (time_boot_ms restarts at 0)
REBOOT_CLOCK_BACK_S = 0.5
REBOOT_CONFIRM_S = 0.3  # of the new clock, with no sample of the old one in between


class TelemetryAssembler:
    """Latest vehicle state plus an awaitable stream of position + attitude pairs.

    Not thread-safe: call every method from the event loop's thread.
    """

    def __init__(self, plausibility: PlausibilityLimits | None = None) -> None:
        self.autopilot: AutopilotKind | None = None
        self.gate = PlausibilityGate(plausibility)
        self.implausible = 0  # samples dropped by the gate
        self.implausible_armed = 0  # of them while armed (on the ground a jump may be a reset)
        self.estimator_resets = 0  # changes of the autopilot's reported reset counter
        self.reset_explained = 0  # samples rejected before a reset report that explained them
        self.reboots = 0  # the vehicle's clock started again (time_boot_ms went back > 0.5 s)
        self.last_reboot = ""  # "from X s to Y s" of the last one
        self._newest_t: float | None = None
        self._reboot_since: tuple[float, float] | None = None  # (first, newest) of a new clock
        self._reset_counter: int | None = None
        self.last_implausible = ""
        self._implausible_since: float | None = None  # wall time of the first of a run
        self._last_implausible_rx = -math.inf
        self._pos: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None = (
            None
        )
        self._att: tuple[float, tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = (
            None
        )
        self._pos_new = False
        self._att_new = False
        self._pos_rx_s = -math.inf
        self._att_rx_s = -math.inf
        self.armed = False
        self.custom_mode = 0
        self.mode = FlightMode.UNKNOWN
        self.landed_state = LandedState.UNDEFINED
        self.heartbeat_monotonic_s = -math.inf
        self.heartbeats = 0
        self.state_listener: VehicleStateListener | None = None
        self.texts: deque[StatusText] = deque(maxlen=STATUSTEXT_KEEP)
        self._latest: Telemetry | None = None
        self._motor_out: tuple[float, float] = (math.nan, -math.inf)  # (mean 0..1, rx time)
        self._returned_index = 0
        self._samples = 0
        self._event = asyncio.Event()
        self._heartbeat_event = asyncio.Event()

    # --- feeding (wire frames in) -------------------------------------------------------------
    def on_heartbeat(self, base_mode: int, custom_mode: int, rx_monotonic_s: float) -> None:
        self.armed = bool(int(base_mode) & 128)  # MAV_MODE_FLAG_SAFETY_ARMED
        self.gate.active = self.armed
        if not self.armed:
            self._implausible_since = None
        self.custom_mode = int(custom_mode)
        self.mode = decode_mode(self.autopilot, self.custom_mode)
        self.heartbeat_monotonic_s = rx_monotonic_s
        self.heartbeats += 1
        self._heartbeat_event.set()
        if self.state_listener is not None:
            self.state_listener(VehicleState(self.mode, self.custom_mode, self.armed,
                                             rx_monotonic_s, self.heartbeats))

    def on_statustext(self, severity: int, text: str, rx_monotonic_s: float) -> None:
        self.texts.append(StatusText(int(severity), str(text), rx_monotonic_s))

    def statustexts(self, since_monotonic_s: float = -math.inf) -> list[StatusText]:
        return [t for t in self.texts if t.received_monotonic_s >= since_monotonic_s]

    def on_estimator_reset_counter(self, counter: int | None, t_s: float) -> None:
        """ODOMETRY.reset_counter (PX4: EKF2's quaternion, velocity and position resets
        summed): a change means the estimate jumped on purpose at vehicle time ``t_s``."""
        if counter is None:
            return
        counter = int(counter)
        if self._reset_counter is not None and counter != self._reset_counter:
            self.estimator_resets += 1
            explained, armed = self.gate.note_estimator_reset(t_s)
            # rejected before the report came: a reset, not implausible (they stay dropped)
            self.implausible -= explained
            self.implausible_armed -= armed
            self.reset_explained += explained
            if explained and not self.gate.unexplained_rejections():
                self._implausible_since = None  # the run that could hold the flight is explained
        self._reset_counter = counter

    def on_servo_output_raw(self, servo_raw_us: tuple[int, ...], rx_monotonic_s: float) -> None:
        """SERVO_OUTPUT_RAW's channels 1.. [us]: the mean of the first MOTOR_COUNT as 0..1
        (1000 us = 0, 2000 us = 1, clipped), attached to the samples that follow. A message
        with fewer channels, or an unused channel (0 us), is no motor reading: kept as NaN."""
        motors = [int(v) for v in servo_raw_us[:MOTOR_COUNT]]
        if len(motors) < MOTOR_COUNT or any(v <= 0 for v in motors):
            self._motor_out = (math.nan, rx_monotonic_s)
            return
        norm = [min(max((v - 1000.0) / 1000.0, 0.0), 1.0) for v in motors]
        self._motor_out = (sum(norm) / len(norm), rx_monotonic_s)

    def motor_out_mean(self, now_monotonic_s: float) -> float:
        """The newest motor-output mean, NaN if none came within MOTOR_OUTPUT_STALE_S."""
        value, rx_s = self._motor_out
        return value if now_monotonic_s - rx_s <= MOTOR_OUTPUT_STALE_S else math.nan

    def on_landed_state(self, landed_state: int) -> None:
        self.landed_state = LandedState.from_wire(landed_state)

    def on_local_position_ned(
        self,
        time_boot_ms: float,
        pos_ned_m: tuple[float, float, float],
        vel_ned_m_s: tuple[float, float, float],
        rx_monotonic_s: float,
    ) -> None:
        _check_finite(pos_ned_m, vel_ned_m_s, what="LOCAL_POSITION_NED")
        # ENU <- NED by swapping x/y and negating z; scalar code on the hot path.
        n, e, d = pos_ned_m
        vn, ve, vd = vel_ned_m_s
        t_s = time_boot_ms / 1000.0
        self._note_clock(t_s)
        pos = (float(e), float(n), -float(d))
        vel = (float(ve), float(vn), -float(vd))
        if self._implausible(self.gate.check_position(t_s, pos, vel, rx_monotonic_s),
                             rx_monotonic_s):
            return
        self._pos = (t_s, pos, vel)
        self._pos_rx_s = rx_monotonic_s
        self._pos_new = True
        self._maybe_publish()

    def on_attitude_quaternion(
        self,
        time_boot_ms: float,
        q_ned_frd: tuple[float, float, float, float],
        rates_frd_rad_s: tuple[float, float, float],
        rx_monotonic_s: float,
    ) -> None:
        _check_finite(q_ned_frd, rates_frd_rad_s, what="ATTITUDE_QUATERNION")
        q = frames.quat_ned_frd_to_enu_flu(np.asarray(q_ned_frd, dtype=np.float64))
        self._set_attitude(
            time_boot_ms, q, frames.quat_to_euler(q), rates_frd_rad_s, rx_monotonic_s
        )

    def on_attitude_euler(
        self,
        time_boot_ms: float,
        euler_ned_rad: tuple[float, float, float],
        rates_frd_rad_s: tuple[float, float, float],
        rx_monotonic_s: float,
    ) -> None:
        _check_finite(euler_ned_rad, rates_frd_rad_s, what="ATTITUDE")
        euler = frames.euler_ned_frd_to_enu_flu_rad(np.asarray(euler_ned_rad, dtype=np.float64))
        self._set_attitude(
            time_boot_ms, frames.euler_to_quat(euler), euler, rates_frd_rad_s, rx_monotonic_s
        )

    def _set_attitude(
        self,
        time_boot_ms: float,
        q: np.ndarray,
        euler: np.ndarray,
        rates_frd: tuple[float, float, float],
        rx_monotonic_s: float,
    ) -> None:
        self._note_clock(time_boot_ms / 1000.0)
        q_t = tuple(float(v) for v in q)
        rates_flu = tuple(float(v) for v in frames.rates_frd_to_flu_rad_s(rates_frd))
        if self._implausible(self.gate.check_attitude(time_boot_ms / 1000.0, q_t, rates_flu,
                                                      rx_monotonic_s), rx_monotonic_s):
            return
        self._att = (time_boot_ms / 1000.0, q_t, tuple(float(v) for v in euler), rates_flu)
        self._att_rx_s = rx_monotonic_s
        self._att_new = True
        self._maybe_publish()

    def _note_clock(self, t_s: float) -> None:
        """A reboot shows as the vehicle's clock starting again and staying there: samples
        dated more than REBOOT_CLOCK_BACK_S before the newest, for REBOOT_CONFIRM_S of their own
        clock, with none from the old clock in between (then it is two streams, one forged,
        and the gate's conflict check speaks)."""
        newest = self._newest_t
        if newest is None:
            self._newest_t = t_s
            return
        if t_s >= newest - REBOOT_CLOCK_BACK_S:  # the old clock (or a reordered datagram)
            self._newest_t = max(newest, t_s)
            self._reboot_since = None
            return
        since = self._reboot_since
        if since is None or t_s < since[0] - REBOOT_CLOCK_BACK_S:
            self._reboot_since = (t_s, t_s)
        elif t_s - since[0] >= REBOOT_CONFIRM_S:
            self.reboots += 1
            self.last_reboot = f"its clock went back from {newest:.1f} s to {since[0]:.1f} s"
            self._newest_t, self._reboot_since = t_s, None
        else:
            self._reboot_since = (since[0], max(since[1], t_s))

    def _implausible(self, reason: str | None, rx_monotonic_s: float) -> bool:
        """Count a rejected sample and start (or continue) a streak; True if rejected."""
        if reason is None:
            return False
        self.implausible += 1
        self.last_implausible = reason
        if self.gate.active:  # only a flight holds
            self.implausible_armed += 1
            if self._implausible_since is None or \
                    rx_monotonic_s - self._last_implausible_rx > PERSIST_GAP_S:
                self._implausible_since = rx_monotonic_s  # a new run of rejections
            self._last_implausible_rx = rx_monotonic_s
        self._event.set()  # wake `next`, which decides whether the streak is long enough
        return True

    def implausible_for_s(self) -> float:
        """How long implausible samples have kept arriving (none more than PERSIST_GAP_S
        apart), plausible ones in between or not: wall time, 0 when there is no such run."""
        if self._implausible_since is None:
            return 0.0
        now = time.monotonic()
        if now - self._last_implausible_rx > PERSIST_GAP_S:
            self._implausible_since = None
            return 0.0
        return now - self._implausible_since

    def _maybe_publish(self) -> None:
        if not (self._pos_new and self._att_new) or self._pos is None or self._att is None:
            return
        self._pos_new = self._att_new = False
        self._samples += 1
        pos_t, pos, vel = self._pos
        att_t, q, euler, rates = self._att
        rx_s = max(self._pos_rx_s, self._att_rx_s)
        self._latest = Telemetry(
            time_boot_s=max(pos_t, att_t),
            pos_time_boot_s=pos_t,
            att_time_boot_s=att_t,
            received_monotonic_s=rx_s,
            pos_enu_m=pos,
            vel_enu_m_s=vel,
            quat_enu_flu=q,
            euler_rad=euler,  # type: ignore[arg-type]
            body_rates_flu_rad_s=rates,
            armed=self.armed,
            mode=self.mode,  # type: ignore[arg-type]
            custom_mode=self.custom_mode,
            landed_state=self.landed_state,
            sample_index=self._samples,
            motor_out_mean=self.motor_out_mean(rx_s),
        )
        self._event.set()

    # --- reading ------------------------------------------------------------------------------
    @property
    def samples(self) -> int:
        return self._samples

    def latest(self) -> Telemetry | None:
        return self._latest

    def age_s(self) -> float:
        if self._latest is None:
            return math.inf
        return time.monotonic() - self._latest.received_monotonic_s

    def heartbeat_age_s(self) -> float:
        return time.monotonic() - self.heartbeat_monotonic_s

    async def next(self, timeout_s: float) -> Telemetry:
        """The next sample newer than the last one returned here (see `Link.next_telemetry`)."""
        deadline = time.monotonic() + float(timeout_s)
        while True:
            latest = self._latest
            if latest is not None and latest.sample_index > self._returned_index:
                self._returned_index = latest.sample_index
                return latest
            if self.gate.conflict is not None and not self.armed:
                raise ImplausibleTelemetry(f"conflicting telemetry: {self.gate.conflict}")
            streak = self.implausible_for_s()
            if streak >= self.gate.limits.hold_after_s:
                raise ImplausibleTelemetry(
                    f"implausible telemetry kept arriving for {streak:.2f} s ({self.implausible}"
                    f" samples rejected; last: {self.last_implausible})")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                age = self.age_s()
                raise LinkTimeout(
                    f"no new position + attitude telemetry within {timeout_s:.3f} s "
                    f"(last sample {age:.3f} s ago)"
                    if math.isfinite(age)
                    else f"no position + attitude telemetry within {timeout_s:.3f} s "
                    "(is LOCAL_POSITION_NED streaming? request_telemetry() asks for it)"
                )
            self._event.clear()
            if self._implausible_since is not None:  # wake when the streak would be long enough
                remaining = min(remaining, max(1e-3, self.gate.limits.hold_after_s - streak))
            try:
                await asyncio.wait_for(self._event.wait(), remaining)
            except TimeoutError:
                pass

    async def wait_heartbeat_where(self, predicate, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
        """Wait until ``predicate(self)`` holds after a HEARTBEAT; False on timeout."""
        deadline = time.monotonic() + float(timeout_s)
        while not predicate(self):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._heartbeat_event.clear()
            try:
                await asyncio.wait_for(self._heartbeat_event.wait(), remaining)
            except TimeoutError:
                return bool(predicate(self))
        return True
