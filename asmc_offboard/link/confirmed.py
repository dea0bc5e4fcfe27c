"""What both backends do the same way on top of their `TelemetryAssembler` (`self._tel`):
telemetry access, and commands confirmed by the ack and then the HEARTBEAT.

A COMMAND_ACK says the autopilot accepted a request, not that it happened; arming and mode
changes are only done when the vehicle's HEARTBEAT shows them. Backends provide `command_long`
and a `TelemetryAssembler` as `self._tel`.
"""

from __future__ import annotations

import time

from asmc_offboard.errors import LinkTimeout
from asmc_offboard.link.base import DEFAULT_COMMAND_TIMEOUT_S
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import FlightMode
from asmc_offboard.link.wire import MAV_CMD_COMPONENT_ARM_DISARM

FORCE_DISARM_MAGIC = 21196.0   # param2 of COMPONENT_ARM_DISARM that overrides the checks


class HeartbeatConfirmed:
    """Mixin: telemetry access, arm / disarm and the mode-change confirmation shared by the
    link backends."""

    def latest_telemetry(self) -> Telemetry | None:
        return self._tel.latest()

    async def next_telemetry(self, timeout_s: float) -> Telemetry:
        return await self._tel.next(timeout_s)

    def is_armed(self) -> bool:
        return self._tel.armed

    def current_mode(self) -> FlightMode:
        return self._tel.mode

    def telemetry_age_s(self) -> float:
        return self._tel.age_s()

    def heartbeat_age_s(self) -> float:
        return self._tel.heartbeat_age_s()

    async def arm(self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S) -> None:
        await self._arm_disarm(True, 0.0, timeout_s)

    async def disarm(self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
                     force: bool = False) -> None:
        await self._arm_disarm(False, FORCE_DISARM_MAGIC if force else 0.0, timeout_s)

    async def _arm_disarm(self, arm: bool, param2: float, timeout_s: float) -> None:
        deadline = time.monotonic() + float(timeout_s)
        await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0, param2),
                                timeout_s)
        if not await self._tel.wait_heartbeat_where(lambda t: t.armed is arm,
                                                    deadline - time.monotonic()):
            raise LinkTimeout(f"{'arm' if arm else 'disarm'} acknowledged but HEARTBEAT does not "
                              f"show it after {timeout_s:.1f} s")

    async def _confirm_mode(self, mode: FlightMode, deadline: float, timeout_s: float) -> None:
        if not await self._tel.wait_heartbeat_where(lambda t: t.mode is mode,
                                                    deadline - time.monotonic()):
            raise LinkTimeout(f"{mode.name} was acknowledged but HEARTBEAT still reports "
                              f"{self._tel.mode.name} after {timeout_s:.1f} s")
