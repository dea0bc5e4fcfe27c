"""In-memory Links for the session and closed-loop tests (no sockets, no processes).

- `FakeLink`: scripted telemetry on a wall-clock period, a recording of every call, and knobs for
  the failure paths: a link cut (`silent_after`: telemetry *and* heartbeat stop), stale telemetry
  with a live heartbeat (`telemetry_silent_after`), a mode change confirmed late
  (`mode_confirm_delay_s`), a LAND that never disarms (`land_disarms=False`), a hook on set_mode.
  Heartbeat age and telemetry age are tracked separately, as the real backends do.
- `SimLink`: the core's VehicleSim behind the Link interface, stepped by simulated time; it can
  report positions in a local frame whose origin is not where the vehicle stands (`frame_offset`),
  tamper with the telemetry it reports (`tamper`), go silent (`silent_after_s`), or never disarm.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np
from bundled_configs import bundled_controller, bundled_vehicle

from asmc_offboard.errors import CommandRejected, ControlRelinquished, LinkTimeout, SigningRequired
from asmc_offboard.flight.types import AttitudeTarget, CommandLevel, PilotOutput
from asmc_offboard.frames import euler_to_quat, quat_to_euler
from asmc_offboard.link.base import CommandAck, Link, LinkStats, StatusText, Telemetry, VehicleState
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState
from asmc_offboard.sim.profiles import PlantProfile
from asmc_offboard.sim.vehicle_sim import VehicleSim

Q_LEVEL = (1.0, 0.0, 0.0, 0.0)


class ScriptedPilot:
    """Returns attitude setpoints; finishes after `steps`, breaches at `breach_at`."""

    def __init__(self, steps: int = 20, breach_at: int | None = None, raise_at: int | None = None,
                 on_step=None) -> None:
        self.steps, self.breach_at, self.raise_at, self.on_step = steps, breach_at, raise_at, on_step
        self.n = 0
        self.began_with = None
        self.configured_with = None

    def wanted_params(self, autopilot):
        return ()

    def configure(self, params, autopilot=None):
        self.configured_with = (dict(params), autopilot)

    def begin(self, tel, hover_thrust_norm):
        self.began_with = (tel.sample_index, hover_thrust_norm)

    def step(self, tel, link_age_s):
        self.n += 1
        if self.on_step:
            self.on_step(self.n)
        if self.raise_at == self.n:
            raise RuntimeError("controller blew up")
        breach = "geofence: x = 6.00 m outside [-5, 5] m" if self.breach_at == self.n else None
        return PilotOutput(AttitudeTarget(CommandLevel.ATTITUDE, 0.42, q_enu_flu=Q_LEVEL),
                           finished=self.n >= self.steps, breach=breach, pos_err_m=0.01)


class HeartbeatFake:
    """What both fakes do about who flies the vehicle, as the real backends do: a HEARTBEAT
    (mode, armed) to the `on_vehicle_state` listener every `heartbeat_every` samples, the
    STATUSTEXTs `say` queued, and `relinquish`: afterwards a setpoint is counted in `withheld`
    (not sent) and a command raises ControlRelinquished, both recorded in `after_relinquish`.
    Unsigned, as the MAVSDK backend is (`Link.signing` and the rest)."""

    heartbeat_every = 5
    signing = None
    vehicle_signs = False
    supports_signing_setup = False

    def send_setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        raise SigningRequired("a fake link cannot sign")

    def _init_heartbeats(self) -> None:
        self.listener = None
        self.heartbeats = 0
        self.texts: list[StatusText] = []
        self.relinquish_reason: str | None = None
        self.withheld = 0
        self.after_relinquish: list[str] = []

    def on_vehicle_state(self, listener) -> None:
        self.listener = listener

    def statustexts(self, since_monotonic_s: float = -float("inf")) -> list[StatusText]:
        return [t for t in self.texts if t.received_monotonic_s >= since_monotonic_s]

    def say(self, text: str, severity: int = 4) -> None:
        self.texts.append(StatusText(severity, text, time.monotonic()))

    def relinquish(self, reason: str) -> None:
        if self.relinquish_reason is None:
            self.relinquish_reason = reason

    @property
    def relinquished(self) -> str | None:
        return self.relinquish_reason

    def heartbeat(self, mode: FlightMode, armed: bool) -> None:
        self.heartbeats += 1
        if self.listener is not None:
            self.listener(VehicleState(mode, 0, armed, time.monotonic(), self.heartbeats))

    def _guard(self, what: str) -> None:
        if self.relinquish_reason is not None:
            self.after_relinquish.append(what)
            raise ControlRelinquished(f"{what} after relinquish")

    def _withhold(self, what: str) -> bool:
        if self.relinquish_reason is None:
            return False
        self.withheld += 1
        self.after_relinquish.append(what)
        return True


class FakeLink(HeartbeatFake, Link):
    """Telemetry every `period_s` of wall time, vehicle clock advancing `vehicle_dt_s` a sample.

    Knobs: `arm_rejections` (arm answered TEMPORARILY_REJECTED that many times), `params`,
    `silent_after` (stop all telemetry and heartbeats after that many samples: a link cut),
    `telemetry_silent_after` (stop position/attitude after that many samples while the heartbeat
    goes on), `reject_modes`, `mode_confirm_delay_s` (set_mode returns only after that much wall
    time: the autopilot confirms late), `land_disarms` (LAND disarms a few samples later),
    `on_set_mode(mode)` (called as a mode request arrives), `on_sample(n)` (called with each
    sample index), `pos_enu_m` (the position every sample reports).

    `calls` records every call: ("set_mode", mode, time_boot_s, timeout_s, confirm),
    ("set_mode_done", mode, time_boot_s), ("attitude", q, thrust, time_boot_s), ...
    """

    def __init__(self, autopilot: AutopilotKind = AutopilotKind.PX4, *, period_s: float = 0.002,
                 vehicle_dt_s: float = 0.01, arm_rejections: int = 0,
                 params: dict[str, float] | None = None, silent_after: int | None = None,
                 telemetry_silent_after: int | None = None,
                 reject_modes: Sequence[FlightMode] = (), mode_confirm_delay_s: float = 0.0,
                 land_disarms: bool = True,
                 on_set_mode: Callable[[FlightMode], None] | None = None,
                 on_sample: Callable[[int], None] | None = None,
                 pos_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.url = "fake:"
        self.autopilot = autopilot
        self.target_system, self.target_component = 1, 1
        self.period_s, self.vehicle_dt_s = period_s, vehicle_dt_s
        self.arm_rejections = arm_rejections
        self.params = dict(params or {"MPC_THR_HOVER": 0.5, "MOT_THST_HOVER": 0.39,
                                      "GUID_OPTIONS": 8})
        self.silent_after = silent_after
        self.telemetry_silent_after = telemetry_silent_after
        self.reject_modes = set(reject_modes)
        self.mode_confirm_delay_s = mode_confirm_delay_s
        self.land_disarms = land_disarms
        self.on_set_mode = on_set_mode
        self.on_sample = on_sample
        self.pos_enu_m = pos_enu_m
        self.calls: list[tuple] = []  # (name, args..., time_boot_s at the call)
        self.mode = FlightMode.POSITION
        self.armed = False
        self.healthy = True
        self.samples = 0
        self.time_boot_s = 0.0
        self._last_rx = time.monotonic()
        self._cut_at: float | None = None   # wall time the heartbeat stopped
        self._land_countdown: int | None = None
        self.closed = False
        self._init_heartbeats()

    def _tel(self) -> Telemetry:
        return Telemetry(self.time_boot_s, self.time_boot_s, self.time_boot_s, self._last_rx,
                         self.pos_enu_m, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0), self.armed, self.mode, 0, LandedState.ON_GROUND,
                         self.samples)

    def _silent(self) -> bool:
        """Link cut: nothing at all arrives any more (heartbeat included)."""
        return self.silent_after is not None and self.samples >= self.silent_after

    def _telemetry_silent(self) -> bool:
        return self._silent() or (self.telemetry_silent_after is not None
                                  and self.samples >= self.telemetry_silent_after)

    def latest_telemetry(self) -> Telemetry | None:
        return self._tel() if self.samples else None

    async def next_telemetry(self, timeout_s: float) -> Telemetry:
        if self._telemetry_silent():
            if self._silent() and self._cut_at is None:
                self._cut_at = self._last_rx
            await asyncio.sleep(timeout_s)
            raise LinkTimeout(f"no telemetry within {timeout_s} s")
        await asyncio.sleep(self.period_s)
        self.samples += 1
        self.time_boot_s += self.vehicle_dt_s
        self._last_rx = time.monotonic()
        if self._land_countdown is not None:
            self._land_countdown -= 1
            if self._land_countdown <= 0:
                self.armed = False
        if self.on_sample is not None:
            self.on_sample(self.samples)
        if self.samples % self.heartbeat_every == 0:
            self.heartbeat(self.mode, self.armed)
        return self._tel()

    def telemetry_age_s(self) -> float:
        return time.monotonic() - self._last_rx

    def heartbeat_age_s(self) -> float:
        if self._silent():
            cut = self._cut_at if self._cut_at is not None else self._last_rx
            return time.monotonic() - cut
        return 0.05   # HEARTBEAT at 1 Hz-ish on a live link: always recent here

    def stats(self) -> LinkStats:
        return LinkStats(self.samples, 0, 0, len(self.calls), 100.0, self.heartbeat_age_s(),
                         self.telemetry_age_s(), self.samples)

    async def request_message_interval(self, message, rate_hz, timeout_s=3.0) -> None:
        self.calls.append(("interval", message, rate_hz, self.time_boot_s))

    def set_healthy(self, healthy: bool) -> None:
        self.healthy = healthy
        self.calls.append(("healthy", healthy, self.time_boot_s))

    async def get_param(self, name, timeout_s=3.0):
        self.calls.append(("get_param", name, self.time_boot_s))
        if name not in self.params:   # a real autopilot does not answer for a missing name
            raise LinkTimeout(f"no PARAM_VALUE for {name}")
        return self.params[name]

    async def set_param(self, name, value, timeout_s=3.0):
        self._guard("set_param")
        self.calls.append(("set_param", name, value, self.time_boot_s))
        self.params[name] = value
        return value

    async def command_long(self, command, params=(), timeout_s=3.0) -> CommandAck:
        self._guard("command_long")
        self.calls.append(("command_long", command, tuple(params), self.time_boot_s))
        return CommandAck(command, 0, "MAV_RESULT_ACCEPTED")

    async def set_mode(self, mode, timeout_s=3.0, confirm=True) -> None:
        self._guard("set_mode")
        self.calls.append(("set_mode", mode, self.time_boot_s, timeout_s, confirm))
        if self.on_set_mode is not None:
            self.on_set_mode(mode)
        if self._silent():
            await asyncio.sleep(timeout_s)
            raise LinkTimeout(f"no ack for DO_SET_MODE within {timeout_s} s")
        if mode in self.reject_modes:
            raise CommandRejected(f"DO_SET_MODE {mode.value} rejected", 176, 2,
                                  "MAV_RESULT_DENIED")
        if self.mode_confirm_delay_s > 0.0:
            await asyncio.sleep(self.mode_confirm_delay_s)
        self.mode = mode
        if mode is FlightMode.LAND and self.armed and self.land_disarms:
            self._land_countdown = 5
        self.calls.append(("set_mode_done", mode, self.time_boot_s))

    async def arm(self, timeout_s=3.0) -> None:
        self._guard("arm")
        self.calls.append(("arm", self.time_boot_s))
        if self.arm_rejections > 0:
            self.arm_rejections -= 1
            raise CommandRejected("arm: MAV_RESULT_TEMPORARILY_REJECTED", 400, 1,
                                  "MAV_RESULT_TEMPORARILY_REJECTED")
        self.armed = True

    async def disarm(self, timeout_s=3.0, force=False) -> None:
        self._guard("disarm")
        self.calls.append(("disarm", self.time_boot_s))
        self.armed = False

    async def send_attitude_target(self, q_enu_flu, thrust_norm) -> None:
        if self._withhold("attitude"):
            return
        self.calls.append(("attitude", tuple(q_enu_flu), thrust_norm, self.time_boot_s))

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm) -> None:
        if self._withhold("rates"):
            return
        self.calls.append(("rates", tuple(rates_flu_rad_s), thrust_norm, self.time_boot_s))

    async def close(self) -> None:
        self.closed = True

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def mode_requests(self) -> list[tuple]:
        return [c for c in self.calls if c[0] == "set_mode"]


class SimLink(HeartbeatFake, Link):
    """VehicleSim behind the Link interface: telemetry at `rate_hz` of simulated time, each
    next_telemetry() advances the physics one period with the last setpoint held. Thrust maps
    to newtons through the hover parameter and the *nominal* mass, as a real autopilot does.

    `frame_offset`: the reported local position is the vehicle's plus this (an autopilot's local
    origin is where its estimator started, not where the vehicle stands). `tamper(tel)`: returns
    the telemetry to report instead (a sensor or estimator fault). `silent_after_s`: after that
    much simulated time nothing arrives any more (heartbeat included, unless `heartbeat_lives`:
    then only position/attitude stop). `land_disarms`: LAND
    descends and disarms on the ground; False: it never disarms. `on_sample(n)`: called with
    each sample index.
    """

    def __init__(self, hover: float = 0.5, profile: PlantProfile | None = None,
                 rate_hz: float = 100.0, *, frame_offset=(0.0, 0.0, 0.0),
                 tamper: Callable[[Telemetry], Telemetry] | None = None,
                 silent_after_s: float | None = None, heartbeat_lives: bool = False,
                 land_disarms: bool = True, on_sample: Callable[[int], None] | None = None) -> None:
        self.url, self.autopilot = "sim:", AutopilotKind.PX4
        self.target_system = self.target_component = 1
        self.vehicle = bundled_vehicle()
        self.sim = VehicleSim(self.vehicle, bundled_controller(), profile=profile)
        self.hover, self.period = hover, 1.0 / rate_hz
        self.frame_offset = np.asarray(frame_offset, dtype=float)
        self.tamper, self.silent_after_s = tamper, silent_after_s
        self.heartbeat_lives = heartbeat_lives
        self.land_disarms, self.on_sample = land_disarms, on_sample
        self.mode, self.armed, self.n = FlightMode.POSITION, False, 0
        self.modes: list[FlightMode] = []
        self.mode_requests: list[tuple[FlightMode, float, bool]] = []  # (mode, timeout, confirm)
        self.sent: list[tuple[float, str, float]] = []   # (sim time, kind, thrust) per setpoint
        self.healthy_calls: list[bool] = []
        # parameters besides MPC_THR_HOVER (a test adds its own), and every set: (name, value,
        # sim time)
        self.params: dict[str, float] = {}
        self.param_sets: list[tuple[str, float, float]] = []
        self.closed = False
        self._rx = time.monotonic()
        self._silent_since: float | None = None
        self._init_heartbeats()

    def _silent(self) -> bool:
        return self.silent_after_s is not None and self.sim.state().t_s >= self.silent_after_s

    def _tel(self) -> Telemetry:
        st = self.sim.state()
        q = tuple(float(v) for v in euler_to_quat(st.euler_rad))
        pos = tuple(float(v) for v in np.asarray(st.pos_enu_m) + self.frame_offset)
        tel = Telemetry(st.t_s, st.t_s, st.t_s, self._rx, pos,
                        tuple(float(v) for v in st.vel_enu_m_s), q,
                        tuple(float(v) for v in st.euler_rad),
                        tuple(float(v) for v in st.body_rates_flu_rad_s), self.armed, self.mode, 0,
                        LandedState.ON_GROUND if st.on_ground else LandedState.IN_AIR, self.n)
        return self.tamper(tel) if self.tamper is not None else tel

    def latest_telemetry(self):
        return self._tel() if self.n else None

    async def next_telemetry(self, timeout_s):
        if self._silent():
            if self._silent_since is None:
                self._silent_since = self._rx
            await asyncio.sleep(timeout_s)
            raise LinkTimeout(f"no telemetry within {timeout_s} s")
        await asyncio.sleep(0)
        self.sim.advance(self.period)
        self.n += 1
        self._rx = time.monotonic()
        if self.mode is FlightMode.LAND:  # the autopilot's land: descend, disarm on the ground
            st = self.sim.state()
            self.sim.command_position((st.pos_enu_m[0], st.pos_enu_m[1], -1.0))
            if st.on_ground and self.land_disarms:
                self.armed = False
                self.sim.command_motors_off()
        elif self.mode is FlightMode.HOLD:
            st = self.sim.state()
            self.sim.command_position(st.pos_enu_m)
        if self.on_sample is not None:
            self.on_sample(self.n)
        if self.n % self.heartbeat_every == 0:
            self.heartbeat(self.mode, self.armed)
        return self._tel()

    def telemetry_age_s(self):
        return time.monotonic() - self._rx

    def heartbeat_age_s(self):
        if self._silent_since is not None and not self.heartbeat_lives:
            return time.monotonic() - self._silent_since
        return 0.05

    def stats(self):
        return LinkStats(self.n, 0, 0, self.n, 100.0, 0.0, 0.0, self.n)

    async def request_message_interval(self, message, rate_hz, timeout_s=3.0):
        return None

    def set_healthy(self, healthy):
        self.healthy_calls.append(healthy)

    async def get_param(self, name, timeout_s=3.0):
        table = {"MPC_THR_HOVER": self.hover, **self.params}
        if name not in table:   # a real autopilot does not answer for a missing name
            raise LinkTimeout(f"no PARAM_VALUE for {name}")
        return table[name]

    async def set_param(self, name, value, timeout_s=3.0):
        self._guard("set_param")
        self.param_sets.append((name, value, self.sim.state().t_s))
        self.params[name] = value
        return value

    async def command_long(self, command, params=(), timeout_s=3.0):
        return CommandAck(command, 0, "MAV_RESULT_ACCEPTED")

    async def set_mode(self, mode, timeout_s=3.0, confirm=True):
        self._guard("set_mode")
        self.mode_requests.append((mode, timeout_s, confirm))
        if self._silent() and not self.heartbeat_lives:
            await asyncio.sleep(min(timeout_s, 0.5))
            raise LinkTimeout(f"no ack for DO_SET_MODE within {timeout_s} s")
        self.mode = mode
        self.modes.append(mode)

    async def arm(self, timeout_s=3.0):
        self._guard("arm")
        self.armed = True

    async def disarm(self, timeout_s=3.0, force=False):
        self._guard("disarm")
        self.armed = False

    def _thrust_n(self, thrust_norm):
        return thrust_norm / self.hover * self.vehicle.mass_kg * self.vehicle.g_m_s2

    async def send_attitude_target(self, q_enu_flu, thrust_norm):
        if self._withhold("attitude"):
            return
        self.sent.append((self.sim.state().t_s, "attitude", thrust_norm))
        if self.armed and self.mode is FlightMode.OFFBOARD:
            r, p, y = quat_to_euler(q_enu_flu)
            self.sim.command_attitude(r, p, y, self._thrust_n(thrust_norm))

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm):
        if self._withhold("rates"):
            return
        self.sent.append((self.sim.state().t_s, "rates", thrust_norm))
        if self.armed and self.mode is FlightMode.OFFBOARD:
            self.sim.command_body_rates(rates_flu_rad_s, self._thrust_n(thrust_norm))

    async def close(self):
        self.closed = True


def replace_state(tel: Telemetry, **kw) -> Telemetry:
    """`tel` with some of pos_enu_m, vel_enu_m_s, euler_rad replaced (quaternion kept consistent)."""
    out = dataclasses.replace(tel, **kw)
    if "euler_rad" in kw:
        q = tuple(float(v) for v in euler_to_quat(kw["euler_rad"]))
        out = dataclasses.replace(out, quat_enu_flu=q)
    return out
