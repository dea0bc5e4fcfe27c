"""The relinquish latch of the shared backend base (link/shared.py), without sockets: once the
vehicle is yielded no setpoint leaves and every command raises, whatever the backend (the wire
behaviour of both real backends is tests/link/test_relinquish.py)."""

from __future__ import annotations

import pytest

from asmc_offboard.errors import ControlRelinquished
from asmc_offboard.link.base import CommandAck
from asmc_offboard.link.modes import AutopilotKind, FlightMode
from asmc_offboard.link.shared import BackendBase


class WireRecorder(BackendBase):
    """A backend whose wire is a list: what `command_long` and the setpoints would send."""

    def __init__(self) -> None:
        self._init_shared(None)
        self.url, self.autopilot = "recorder:", AutopilotKind.PX4
        self.target_system = self.target_component = 1
        self.wire: list[str] = []

    async def command_long(self, command, params=(), timeout_s=3.0):
        self._guard_command(f"command {command}")
        self.wire.append(f"command {command}")
        return CommandAck(command, 0, "MAV_RESULT_ACCEPTED")

    async def send_attitude_target(self, q_enu_flu, thrust_norm):
        if not self._withhold_setpoint():
            self.wire.append("attitude")

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm):
        if not self._withhold_setpoint():
            self.wire.append("rates")

    async def _send_param_request(self, name):
        self.wire.append(f"read {name}")

    async def _send_param_set(self, name, wire_value, param_type):
        self.wire.append(f"set {name}")

    def _backend_counters(self):
        return {"rx_bad": 0, "rx_lost": 0, "rx_rejected": 0, "rx_spoofed": 0, "signed": False}

    def set_healthy(self, healthy):
        pass

    signing = None            # an unsigned link: what the Link interface declares
    vehicle_signs = False
    supports_signing_setup = False

    def send_setup_signing(self, key, initial_timestamp):
        raise NotImplementedError("the recorder cannot sign")

    async def close(self):
        pass


async def test_that_before_the_relinquish_everything_is_sent_and_after_it_nothing():
    link = WireRecorder()
    await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
    await link.command_long(511, (31, 1e6))
    assert link.wire == ["attitude", "command 511"] and link.relinquished is None
    link.relinquish("the operator switched to AUTO.RTL")
    for _ in range(3):
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await link.send_rates_target((0.0, 0.0, 0.0), 0.5)
    assert link.stats().setpoints_withheld == 6
    for call in (link.set_mode(FlightMode.HOLD), link.arm(), link.disarm(force=True),
                 link.command_long(176, (1, 4, 3)), link.set_param("GF_ACTION", 0)):
        with pytest.raises(ControlRelinquished, match="AUTO.RTL"):
            await call
    assert link.wire == ["attitude", "command 511"]   # nothing more on the wire
    link.relinquish("a later reason")
    assert link.relinquished == "the operator switched to AUTO.RTL"
