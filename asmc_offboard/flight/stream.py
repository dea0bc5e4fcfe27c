"""The setpoint stream: one setpoint per fresh telemetry sample, from a background task.

PX4 refuses OFFBOARD (and arming in it) until setpoints have streamed for about a second, and both
autopilots leave offboard control when the stream stops (docs/mavlink.md). The session therefore
streams before it asks for the mode (an idle setpoint: level, current yaw, idle thrust) and while
it asks for the hand-back mode (a hover setpoint), each as a `SetpointStream`; in flight the loop
itself sends one setpoint per sample (`send_setpoint`).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Self

from asmc_offboard.errors import ImplausibleTelemetry, LinkTimeout
from asmc_offboard.flight.types import AttitudeTarget, CommandLevel, Phase, PositionTarget
from asmc_offboard.frames import euler_to_quat
from asmc_offboard.link.base import Link, Telemetry, gate_note

# the phases in which the stream is what arming waits on: telemetry that stays stale then ends it
ENGAGING_PHASES = (Phase.STREAMING, Phase.ENGAGING, Phase.ARMING)


def idle_setpoint(tel: Telemetry | None, idle_thrust_norm: float) -> AttitudeTarget:
    """Level, the vehicle's current yaw (0 without a sample), idle thrust."""
    yaw = tel.yaw_rad if tel is not None else 0.0
    q = tuple(float(v) for v in euler_to_quat((0.0, 0.0, yaw)))
    return AttitudeTarget(CommandLevel.ATTITUDE, idle_thrust_norm, q_enu_flu=q)


def hover_setpoint(tel: Telemetry | None, hover_thrust_norm: float,
                   idle_thrust_norm: float) -> AttitudeTarget:
    """Level at the current yaw with the hover thrust (0.5 if unknown) while armed, idle thrust
    otherwise: what keeps the autopilot's offboard-loss failsafe from racing a hand-back."""
    sp = idle_setpoint(tel, idle_thrust_norm)
    thrust = hover_thrust_norm if math.isfinite(hover_thrust_norm) else 0.5
    armed = tel is not None and tel.armed
    return AttitudeTarget(sp.level, thrust if armed else idle_thrust_norm, sp.q_enu_flu)


class PositionHold:
    """``make`` for a `SetpointStream` of position targets (``fly --controller autopilot``):
    hold where the vehicle was at the first sample (zero velocity and acceleration, its yaw),
    or, with ``follow``, where it is at each sample (on the ground before arming: the target
    stays under the vehicle, so arming in OFFBOARD / GUIDED asks it to go nowhere)."""

    def __init__(self, follow: bool = False) -> None:
        self.follow = follow
        self._held: PositionTarget | None = None

    def __call__(self, tel: Telemetry | None) -> PositionTarget:
        if tel is None:
            if self._held is None:
                raise LinkTimeout("no position sample to hold: nothing to stream")
            return self._held
        if self._held is None or self.follow:
            self._held = PositionTarget(tuple(float(v) for v in tel.pos_enu_m),
                                        yaw_rad=float(tel.yaw_rad))
        return self._held


async def send_setpoint(link: Link, sp: AttitudeTarget | PositionTarget) -> None:
    """One setpoint: SET_POSITION_TARGET_LOCAL_NED for a `PositionTarget`, SET_ATTITUDE_TARGET
    with body rates or attitude, as an `AttitudeTarget`'s level says."""
    if isinstance(sp, PositionTarget):
        await link.send_position_target(sp.pos_enu_m, sp.vel_enu_m_s, sp.acc_enu_m_s2,
                                        sp.yaw_rad)
    elif sp.level is CommandLevel.RATES and sp.rates_flu_rad_s is not None:
        await link.send_rates_target(sp.rates_flu_rad_s, sp.thrust_norm)
    elif sp.level is CommandLevel.ATTITUDE and sp.q_enu_flu is not None:
        await link.send_attitude_target(sp.q_enu_flu, sp.thrust_norm)
    else:  # AttitudeTarget.__post_init__ makes this unreachable; a check, not an assert (-O)
        raise ValueError(f"a {sp.level.value} setpoint without its {sp.level.value}")


class SetpointStream:
    """``make(sample)`` sent on every fresh telemetry sample from `start()` until `stop()`.

    When no fresh sample arrives within ``stale_after_s`` (wall time) the last known sample's
    setpoint is sent again; while ``phase()`` is one of ``ENGAGING_PHASES`` the stream ends with
    the error instead once telemetry is implausible or older than twice ``stale_after_s`` (never
    arm on it). ``started`` is set once ``duration_s`` of vehicle time has been streamed;
    ``last_sample`` is the newest sample streamed against (``None``: none yet).
    """

    def __init__(self, link: Link,
                 make: Callable[[Telemetry | None], AttitudeTarget | PositionTarget],
                 stale_after_s: float, phase: Callable[[], Phase], *,
                 last_sample: Telemetry | None = None, duration_s: float = 0.0,
                 resend_period_s: float) -> None:
        self.link = link
        self.resend_period_s = resend_period_s
        self.make = make
        self.stale_after_s = stale_after_s
        self.phase = phase
        self.duration_s = duration_s
        self.last_sample = last_sample
        self.started = asyncio.Event()
        self._stop = asyncio.Event()
        self._task: asyncio.Task | None = None

    def start(self) -> Self:
        self._task = asyncio.create_task(self._run())
        return self

    def check(self) -> None:
        """Re-raise the stream's failure (e.g. stale telemetry) if it has ended."""
        if self._task is not None and self._task.done():
            self._task.result()

    async def stop(self) -> BaseException | None:
        """Stop the stream, returning its exception if it failed.

        A flag as well as cancel(): on Python 3.11 ``asyncio.wait_for`` can swallow a
        cancellation that arrives as its inner wait completes (frequent at high telemetry
        rates), so cancel() alone may leave the stream running; the flag ends it at the next
        sample. Bounded: gives up after ~2 s (the task is then left cancelled-pending).
        """
        self._stop.set()
        task = self._task
        if task is None:
            return None
        for _ in range(20):
            if task.done():
                break
            task.cancel()
            await asyncio.wait({task}, timeout=0.1)
        if task.done() and not task.cancelled():
            return task.exception()
        return None

    async def _last_known(self, stale_check: bool) -> Telemetry | None:
        """The sample to keep streaming against when no new one came: the last known one,
        bounded (with ``stale_check``, LinkTimeout once telemetry is twice the stale age old)."""
        tel = self.last_sample
        if stale_check and tel is not None and \
                self.link.telemetry_age_s() > 2.0 * self.stale_after_s:
            raise LinkTimeout(f"telemetry went stale ({self.link.telemetry_age_s():.2f} s)"
                              f" during {self.phase().value}: not engaging"
                              f"{gate_note(self.link.stats())}")
        await asyncio.sleep(self.resend_period_s)
        return tel

    async def _run(self) -> None:
        t0: float | None = None
        while not self._stop.is_set():
            try:
                tel = await self.link.next_telemetry(timeout_s=self.stale_after_s)
            except ImplausibleTelemetry:
                if self.phase() in ENGAGING_PHASES:
                    raise  # e.g. two telemetry streams: no origin can be trusted, never arm
                tel = await self._last_known(stale_check=False)
                if tel is None:
                    continue
            except LinkTimeout:
                tel = await self._last_known(stale_check=self.phase() in ENGAGING_PHASES)
                if tel is None:
                    continue
            if self._stop.is_set():
                break
            self.last_sample = tel
            await send_setpoint(self.link, self.make(tel))
            if t0 is None:
                t0 = tel.time_boot_s
            if tel.time_boot_s - t0 >= self.duration_s:
                self.started.set()
