"""The mock vehicle (personality + realistic physics) behind the Link interface, in simulated time.

`MockSimLink` runs exactly what `sitl-mock` runs per tick (`sitl_mock.vehicle.build_autopilot`:
the PX4 or ArduPilot personality on `RealisticSim`), but in-process and without sockets or a
wall clock: each `next_telemetry()` advances the autopilot tick by tick to the next sample time
of a 50 Hz LOCAL_POSITION_NED stream (on PX4's 8 ms grid with the realism model), and every
setpoint is wire-encoded and handed to the personality's SET_ATTITUDE_TARGET handler at the
current tick. The same seed and configs therefore give the same flight bit for bit, so closed-loop
regression tests on it are deterministic (the socket e2e flights in tests/flight/test_*_e2e.py are not:
the client's latency moves the sample at which a setpoint lands).
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
from bundled_configs import bundled_mock_options
from fakes import SimLink

from asmc_offboard import frames
from asmc_offboard.errors import CommandRejected
from asmc_offboard.link.base import CommandAck, Telemetry
from asmc_offboard.link.modes import AutopilotKind, decode_mode, encode_mode
from asmc_offboard.link.pymavlink_backend import ATTITUDE_TYPE_MASK, RATES_TYPE_MASK
from sitl_mock.protocol import mavlink as ml
from sitl_mock.streams import StreamScheduler
from sitl_mock.telemetry import SUPPORTED, TelemetryBuilder
from sitl_mock.vehicle import build_autopilot

TICK_S = 0.002
LPOS = ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED


class MockSimLink(SimLink):
    """`fly_mission` against the mock's personality and physics, in simulated time only."""

    def __init__(self, autopilot: str = "px4", realism: bool = True, seed: int = 0,
                 rate_hz: float = 50.0, latency_ticks: int = 0) -> None:
        super().__init__(rate_hz=rate_hz)
        self.kind = AutopilotKind(autopilot)
        self.autopilot = self.kind
        opts = bundled_mock_options(autopilot=self.kind, realism=realism, seed=seed,
                                    ready_after_s=0.0)
        self.ap, self.sim, model = build_autopilot(opts)
        self.hover = self.ap.hover_norm()
        quantum = model.telemetry_quantum_s if model is not None else 0.0
        self._sched = StreamScheduler({LPOS: rate_hz}, SUPPORTED, quantum_s=quantum)
        self._tb = TelemetryBuilder(self.ap, opts.resolved_home)
        self._mav = ml.MAVLink(None, srcSystem=245, srcComponent=191)
        # a client's reply reaches the vehicle this many 2 ms ticks after the sample (0: at once;
        # over loopback at --speedup 3 a few ms of wall time are a few ticks)
        self.latency_ticks = int(latency_ticks)
        self._pending: list[tuple[int, object]] = []
        self._ticks = 0
        if self.kind is AutopilotKind.ARDUPILOT:
            self.ap.params.set("GUID_OPTIONS", 8)  # fly --set-guid-options
        self._advance(3.0)  # past ArduPilot's boot ("ArduPilot Ready" at 2.45 s)

    # --- time --------------------------------------------------------------------------------
    def _tick(self) -> None:
        ap, sim = self.ap, self.sim
        self._ticks += 1
        while self._pending and self._pending[0][0] <= self._ticks:
            ap.handle_attitude_target(self._pending.pop(0)[1], sim.t_s)
        ap.tick(TICK_S)
        ap.statustexts.clear()

    def _advance(self, seconds: float) -> None:
        for _ in range(round(seconds / TICK_S)):
            self._tick()

    async def next_telemetry(self, timeout_s):
        await asyncio.sleep(0)
        for _ in range(1000):
            self._tick()
            if LPOS in self._sched.due(self.sim.t_s):
                break
        self.n += 1
        self._rx = time.monotonic()
        self.armed = self.ap.armed
        if self.on_sample is not None:
            self.on_sample(self.n)
        return self._tel()

    def _tel(self) -> Telemetry:
        st = self.ap.st
        q = tuple(float(v) for v in frames.euler_to_quat(st.euler_rad))
        mode = decode_mode(self.kind, self.ap.custom_mode())
        from asmc_offboard.link.modes import LandedState
        landed = LandedState.from_wire(self._tb.landed_state())
        return Telemetry(st.t_s, st.t_s, st.t_s, self._rx,
                         tuple(float(v) for v in st.pos_enu_m),
                         tuple(float(v) for v in st.vel_enu_m_s), q,
                         tuple(float(v) for v in st.euler_rad),
                         tuple(float(v) for v in st.body_rates_flu_rad_s), self.ap.armed, mode,
                         self.ap.custom_mode(), landed, self.n)

    # --- commands ----------------------------------------------------------------------------
    async def request_message_interval(self, message, rate_hz, timeout_s=3.0):
        """SET_MESSAGE_INTERVAL as the mock's stream scheduler takes it: the LOCAL_POSITION_NED
        rate paces next_telemetry() (the session asks for the level's telemetry rate)."""
        if message == "LOCAL_POSITION_NED":
            self._sched.set_rate_hz(LPOS, float(rate_hz), self.sim.t_s)

    async def get_param(self, name, timeout_s=3.0):
        return self.ap.params.get(name)

    async def set_param(self, name, value, timeout_s=3.0):
        self.ap.params.set(name, value)
        return self.ap.params.get(name)

    async def command_long(self, command, params=(), timeout_s=3.0):
        p = tuple(params) + (0.0,) * (7 - len(params))
        results = self.ap.handle_command(int(command), p, 0.0)
        return CommandAck(command, results[0], "")

    async def set_mode(self, mode, timeout_s=3.0, confirm=True):
        self.mode_requests.append((mode, timeout_s, confirm))
        mc = encode_mode(self.kind, mode)
        p = (mc.param1_base_mode, mc.param2_custom_mode, mc.param3_custom_sub_mode, 0, 0, 0, 0)
        result = self.ap.handle_command(ml.MAV_CMD_DO_SET_MODE, p, 0.0)[0]
        if result != ml.MAV_RESULT_ACCEPTED:
            raise CommandRejected(f"DO_SET_MODE {mode.name}: result {result}")
        self.mode = mode
        self.modes.append(mode)

    async def arm(self, timeout_s=3.0):
        result = self.ap.arm_request(False)
        if result != ml.MAV_RESULT_ACCEPTED:
            raise CommandRejected(f"arm: result {result}")
        self.armed = True

    async def disarm(self, timeout_s=3.0, force=False):
        self.ap.disarm_request(force)
        self.armed = self.ap.armed

    def _deliver(self, msg) -> None:
        wire = msg.pack(self._mav)
        decoded = ml.MAVLink(None).decode(bytearray(wire))
        if self.latency_ticks <= 0:
            self.ap.handle_attitude_target(decoded, self.sim.t_s)
        else:
            self._pending.append((self._ticks + self.latency_ticks, decoded))

    async def send_attitude_target(self, q_enu_flu, thrust_norm):
        self.sent.append((self.sim.t_s, "attitude", thrust_norm))
        q_ned = [float(v) for v in frames.quat_enu_flu_to_ned_frd(q_enu_flu)]
        self._deliver(ml.MAVLink_set_attitude_target_message(
            round(self.sim.t_s * 1e3), 1, 1, ATTITUDE_TYPE_MASK, q_ned, 0.0, 0.0, 0.0,
            float(thrust_norm)))

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm):
        self.sent.append((self.sim.t_s, "rates", thrust_norm))
        frd = [float(v) for v in frames.rates_flu_to_frd_rad_s(np.asarray(rates_flu_rad_s))]
        self._deliver(ml.MAVLink_set_attitude_target_message(
            round(self.sim.t_s * 1e3), 1, 1, RATES_TYPE_MASK, [1.0, 0.0, 0.0, 0.0], *frd,
            float(thrust_norm)))
