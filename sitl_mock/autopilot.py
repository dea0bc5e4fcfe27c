"""The autopilot logic shared by both personalities: arming, landed state and the vehicle's own
flight behaviours, on top of `asmc_offboard.sim.vehicle_sim.VehicleSim` (the physics and inner loops).

Each autopilot tick (default 2 ms of simulated time) the personality first checks its failsafes,
then `AutopilotCore.update` turns the current `Nav` behaviour into one held command for the sim:

* ``TAKEOFF``: climb straight up to the target height along a reference ramped at the climb speed;
* ``POS_HOLD``: hold a captured position (PX4 POSCTL / AUTO.LOITER, Copter LOITER, BRAKE, idle GUIDED);
* ``ALT_HOLD``: wings level, hold height, horizontal velocity free (PX4 ALTCTL, Copter ALT_HOLD,
  GUIDED_NOGPS without targets, GUIDED after GUID_TIMEOUT): implemented as a position command at the
  vehicle's own horizontal position and velocity, so the cascade asks for no horizontal acceleration;
* ``LAND``: descend at the landing speed, cut the motors on touchdown;
* ``RETURN``: climb to the return height, fly to home at cruise speed, then land;
* ``MANUAL``: level attitude at a fixed normalised thrust (centred sticks with no RC);
* ``EXTERNAL``: the companion's setpoint (attitude + thrust, body rates + thrust, or position).

Everything here runs on simulated time ``t_s``; no clocks, no sockets. ENU world, FLU body.
"""

from __future__ import annotations

import abc
import enum
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from asmc_offboard.config import VehicleParams
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import VehicleSim, VehicleState
from sitl_mock.params import ParamTable
from sitl_mock.protocol import mavlink as ml

LANDED_DEBOUNCE_S = 0.2  # on the ground this long before the motors are cut in LAND
TAKEOFF_DONE_TOL_M = 0.15
RETURN_ARRIVE_TOL_M = 0.3
REF_DECEL_M_S2 = 1.0  # references slow down before their target (a trapezoid, not a step)
FORCE_MAGIC = 21196.0  # COMPONENT_ARM_DISARM param2 that forces the arm or disarm


def command_param(v: float) -> float:
    """A COMMAND_LONG/INT parameter as a number: NaN (MAVSDK's 'unset') and ±inf read as 0."""
    return float(v) if math.isfinite(v) else 0.0


class Nav(enum.Enum):
    """What the vehicle is doing by itself (independent of either autopilot's mode numbers)."""

    IDLE = "idle"  # motors off (disarmed)
    MANUAL = "manual"
    ALT_HOLD = "alt_hold"
    POS_HOLD = "pos_hold"
    TAKEOFF = "takeoff"
    LAND = "land"
    RETURN = "return"
    EXTERNAL = "external"


class SetpointKind(enum.Enum):
    ATTITUDE = "attitude"  # attitude + thrust
    RATES = "rates"  # body rates + thrust
    POSITION = "position"  # position / velocity target for the vehicle's own cascade


@dataclass(frozen=True)
class Setpoint:
    """A companion setpoint after wire decoding, in ENU/FLU, stamped with its sim arrival time."""

    t_s: float
    kind: SetpointKind
    euler_enu_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates_flu_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust_norm: float = 0.0  # as sent (meaning depends on personality)
    q_ned_frd: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    pos_enu_m: tuple[float, float, float] | None = None
    vel_enu_m_s: tuple[float, float, float] | None = None
    yaw_rad: float | None = None


@dataclass(frozen=True)
class AutopilotEvent:
    """Something the log and the tests want to see: arming, mode changes, failsafes."""

    t_s: float
    text: str


class AutopilotCore(abc.ABC):
    """Flight behaviours and arming state; personalities subclass it (px4.py, ardupilot.py).

    Everything `tick`, the message handlers (handlers.py) and the telemetry (telemetry.py) use
    of a personality is declared here: the class attributes below and the abstract methods.
    """

    kind: ClassVar[AutopilotKind]
    mav_autopilot: ClassVar[int]  # HEARTBEAT.autopilot (MAV_AUTOPILOT)
    flight_sw_version: ClassVar[int]  # AUTOPILOT_VERSION.flight_sw_version
    capabilities: ClassVar[int]  # AUTOPILOT_VERSION.capabilities (MAV_PROTOCOL_CAPABILITY bits)
    usb_vendor_id: ClassVar[int]  # AUTOPILOT_VERSION.vendor_id
    banner: ClassVar[str]  # the firmware banner DO_SEND_BANNER answers with
    #: hover-thrust parameter name of the personality (MPC_THR_HOVER / MOT_THST_HOVER)
    hover_param: ClassVar[str]
    #: SETUP_SIGNING installs a key (ArduPilot); False: the message is refused (PX4 v1.16)
    supports_signing_setup: ClassVar[bool]
    #: ATTITUDE_TARGET reports the commanded thrust (PX4); False: the actual output (ArduPilot)
    reports_commanded_thrust: ClassVar[bool]
    #: (MAV_RESULT, STATUSTEXT) of a disarm refused because the vehicle is flying
    disarm_in_air_refusal: ClassVar[tuple[int, str]]

    def __init__(self, sim: VehicleSim, vehicle: VehicleParams, params: ParamTable,
                 ready_after_s: float) -> None:
        self.sim = sim
        self.vehicle = vehicle
        self.params = params
        self.ready_after_s = float(ready_after_s)
        self.armed = False
        self.armed_at_s = 0.0
        self.airborne_since_arm = False
        self.touchdown_at_s: float | None = None
        self.nav = Nav.IDLE
        self.nav_since_s = 0.0
        self.setpoint: Setpoint | None = None
        self.manual_thrust_norm = 0.0
        self.st: VehicleState = sim.state()
        self._ref_pos = np.array(self.st.pos_enu_m, dtype=float)
        self._ref_yaw = float(self.st.euler_rad[2])
        self._target_pos = self._ref_pos.copy()
        self._return_phase = 0
        self._vz_integral = 0.0
        self.last_thrust_norm_cmd = 0.0
        self.last_q_target_ned_frd: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        # the thrust the vehicle really hovers at (realism model); None: the hover parameter
        self.true_hover_norm: float | None = None
        self.statustexts: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) to send
        self.events: list[AutopilotEvent] = []
        self.t_s = 0.0

    def tick(self, tick_s: float) -> None:
        """One autopilot tick at the simulated time: the failsafes, then the held command over
        ``tick_s`` of physics; afterwards ``t_s`` and ``st`` are the new time's. What
        `MockVehicle` runs every tick, and what in-process tests drive."""
        t = self.sim.t_s
        self.t_s = t
        self.check_failsafes(t)
        self.update(t, tick_s)
        self.sim.advance(tick_s)
        self.t_s = self.sim.t_s
        self.st = self.sim.state()

    # --- small helpers ---------------------------------------------------------------------------

    def ready(self, t_s: float | None = None) -> bool:
        """GPS fix, EKF and home position available (``ready_after_s`` of sim time after boot)."""
        return (self.t_s if t_s is None else t_s) >= self.ready_after_s

    def landed(self) -> bool:
        return bool(self.st.on_ground)

    def say(self, severity: int, text: str) -> None:
        self.statustexts.append((severity, text[:50]))

    def event(self, text: str) -> None:
        self.events.append(AutopilotEvent(self.t_s, text))

    def weight_nominal_n(self) -> float:
        return self.vehicle.mass_kg * self.vehicle.g_m_s2

    def hover_norm(self) -> float:
        return float(self.params.get(self.hover_param))

    def thrust_curve_hover_norm(self) -> float:
        """The normalised thrust that really carries m0 g: the realism model's true hover thrust,
        or the hover parameter on the ideal vehicle."""
        return self.true_hover_norm if self.true_hover_norm is not None else self.hover_norm()

    def thrust_norm_to_n(self, thrust_norm: float) -> float:
        """Normalised collective thrust -> newtons: T / T_hover * m0 g (m0 nominal, not true)."""
        return max(0.0, thrust_norm) / self.thrust_curve_hover_norm() * self.weight_nominal_n()

    def thrust_n_to_norm(self, thrust_n: float) -> float:
        return thrust_n / self.weight_nominal_n() * self.thrust_curve_hover_norm()

    # --- arming ----------------------------------------------------------------------------------

    def arm(self, reason: str) -> None:
        if self.armed:
            return
        self.armed = True
        self.armed_at_s = self.t_s
        self.airborne_since_arm = not self.landed()
        self.touchdown_at_s = None
        self._capture_position()
        self.event(f"armed ({reason})")

    def disarm(self, reason: str) -> None:
        if not self.armed:
            return
        self.armed = False
        self.sim.command_motors_off()
        self.event(f"disarmed ({reason})")

    def arm_request(self, force: bool) -> int:
        """An arm command; returns MAV_RESULT (``force``: the personality's checks skipped)."""
        if self.armed:
            return ml.MAV_RESULT_ACCEPTED
        if not force:
            refusal = self.arm_refusal()
            if refusal is not None:
                return refusal
        self.arm("command")
        self.on_armed()
        return ml.MAV_RESULT_ACCEPTED

    def disarm_request(self, force: bool) -> int:
        """A disarm command; returns MAV_RESULT (refused in the air unless ``force``)."""
        if not self.armed:
            return ml.MAV_RESULT_ACCEPTED
        if not self.landed() and not force:
            result, text = self.disarm_in_air_refusal
            self.say(ml.MAV_SEVERITY_CRITICAL, text)
            return result
        self.disarm("command" + (" (forced)" if force else ""))
        return ml.MAV_RESULT_ACCEPTED

    def arm_disarm_command(self, p: tuple[float, ...]) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM (param1 >= 0.5 arms; param2 = 21196 forces)."""
        force = abs(command_param(p[1]) - FORCE_MAGIC) < 0.5
        arm = command_param(p[0]) >= 0.5
        return self.arm_request(force) if arm else self.disarm_request(force)

    def system_status(self) -> int:
        """HEARTBEAT.system_status (MAV_STATE)."""
        return ml.MAV_STATE_ACTIVE if self.armed else ml.MAV_STATE_STANDBY

    # --- what each personality defines ---------------------------------------------------------

    @staticmethod
    @abc.abstractmethod
    def make_params() -> ParamTable:
        """The personality's parameter table, at its defaults."""

    @abc.abstractmethod
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of the current mode."""

    @abc.abstractmethod
    def mode_name(self) -> str:
        """The current mode as the autopilot names it (AUTO.LOITER, GUIDED)."""

    @abc.abstractmethod
    def set_mode(self, custom_mode: int) -> int:
        """A mode request, the mode encoded as HEARTBEAT.custom_mode encodes it (SET_MODE's
        field); returns MAV_RESULT."""

    @abc.abstractmethod
    def check_failsafes(self, t_s: float) -> None:
        """The autopilot's own failsafes at sim time ``t_s``, before the tick's command."""

    @abc.abstractmethod
    def handle_command(self, command: int, p: tuple[float, ...],
                       home_alt_amsl_m: float) -> list[int]:
        """A flight command (COMMAND_LONG / COMMAND_INT params ``p``); one MAV_RESULT per
        COMMAND_ACK to send, [MAV_RESULT_UNSUPPORTED] for a command it does not know."""

    @abc.abstractmethod
    def handle_attitude_target(self, msg: object, t_s: float) -> str:
        """SET_ATTITUDE_TARGET at sim time ``t_s``: 'ok' or why it was ignored (a counter)."""

    @abc.abstractmethod
    def handle_position_target(self, msg: object, t_s: float) -> str:
        """SET_POSITION_TARGET_LOCAL_NED at sim time ``t_s``: 'ok' or why it was ignored."""

    @abc.abstractmethod
    def arm_refusal(self) -> int | None:
        """The MAV_RESULT refusing an unforced arm now (after saying why), or None to arm."""

    @abc.abstractmethod
    def on_armed(self) -> None:
        """Start the current mode's behaviour once armed by a command."""

    @abc.abstractmethod
    def external_command(self, sp: Setpoint, dt_s: float) -> None:
        """Apply a companion setpoint to the sim (personalities map the thrust field)."""

    # --- behaviour switching ---------------------------------------------------------------------

    def _capture_position(self) -> None:
        self._ref_pos = np.array(self.st.pos_enu_m, dtype=float)
        self._ref_yaw = float(self.st.euler_rad[2])
        self._target_pos = self._ref_pos.copy()

    def set_nav(self, nav: Nav, target_pos_enu_m: np.ndarray | None = None) -> None:
        """Switch behaviour at the current sim time; the references restart from here."""
        self._capture_position()
        if target_pos_enu_m is not None:
            self._target_pos = np.array(target_pos_enu_m, dtype=float)
        self._return_phase = 0
        self._vz_integral = 0.0
        if nav is not self.nav:
            self.event(f"nav {self.nav.value} -> {nav.value}")
        self.nav = nav
        self.nav_since_s = self.t_s

    def start_takeoff(self, height_m: float) -> None:
        target = self._ref_from_state()
        target[2] = max(float(height_m), self.st.pos_enu_m[2])
        self.set_nav(Nav.TAKEOFF, target)

    def _ref_from_state(self) -> np.ndarray:
        return np.array(self.st.pos_enu_m, dtype=float)

    # --- hooks for the personalities ---------------------------------------------------------

    def on_takeoff_complete(self) -> None:
        """Called once the takeoff height is reached; default: hold there."""
        self.set_nav(Nav.POS_HOLD, self._target_pos)

    def prearm_disarm_delay_s(self) -> float:
        """Disarm if still on the ground this long after arming (<= 0: never)."""
        return 0.0

    def land_disarm_delay_s(self) -> float:
        """Disarm this long after touchdown (<= 0: never)."""
        return 0.0

    def climb_speed_m_s(self) -> float:
        return 1.0

    def land_speed_m_s(self) -> float:
        return 0.7

    def cruise_speed_m_s(self) -> float:
        return 5.0

    def return_height_m(self) -> float:
        return 10.0

    # --- the tick --------------------------------------------------------------------------------

    def update(self, t_s: float, dt_s: float) -> None:
        """Run one autopilot tick at sim time ``t_s``: landed logic, then the held command."""
        self.t_s = t_s
        if self.st.t_s != self.sim.t_s:  # the loop refreshes it after each advance
            self.st = self.sim.state()
        if not self.armed:
            self.sim.command_motors_off()
            return
        self._landed_logic(t_s)
        if not self.armed:
            return
        handler = {
            Nav.IDLE: self._run_idle, Nav.MANUAL: self._run_manual,
            Nav.ALT_HOLD: self._run_alt_hold, Nav.POS_HOLD: self._run_pos_hold,
            Nav.TAKEOFF: self._run_takeoff, Nav.LAND: self._run_land,
            Nav.RETURN: self._run_return, Nav.EXTERNAL: self._run_external,
        }[self.nav]
        handler(dt_s)

    def _landed_logic(self, t_s: float) -> None:
        on_ground = self.landed()
        if not on_ground:
            self.airborne_since_arm = True
            self.touchdown_at_s = None
            return
        if self.touchdown_at_s is None:
            self.touchdown_at_s = t_s
        if not self.airborne_since_arm:
            delay = self.prearm_disarm_delay_s()
            if delay > 0.0 and t_s - self.armed_at_s >= delay:
                self.say(6, "Disarmed: no takeoff after arming")
                self.disarm("no takeoff")
            return
        delay = self.land_disarm_delay_s()
        if delay > 0.0 and t_s - self.touchdown_at_s >= delay:
            self.say(6, "Landing detected, disarmed")
            self.disarm("landed")

    def _ground_idle(self) -> bool:
        """Own modes keep the motors at idle while landed (only takeoff/return/external lift)."""
        if self.landed():
            self.sim.command_motors_off()
            return True
        return False

    def _run_idle(self, dt_s: float) -> None:
        self.sim.command_motors_off()

    def _run_manual(self, dt_s: float) -> None:
        thrust_n = self.thrust_norm_to_n(self.manual_thrust_norm)
        if self.landed() and thrust_n < self.weight_nominal_n():
            self.sim.command_motors_off()
            return
        self.sim.command_attitude(0.0, 0.0, self._ref_yaw, thrust_n)

    def _run_alt_hold(self, dt_s: float) -> None:
        if self._ground_idle():
            return
        p, v = self.st.pos_enu_m, self.st.vel_enu_m_s
        self.sim.command_position((p[0], p[1], self._target_pos[2]), (v[0], v[1], 0.0),
                                  yaw_rad=self._ref_yaw)

    def _run_pos_hold(self, dt_s: float) -> None:
        if self._ground_idle():
            return
        self.sim.command_position(tuple(self._target_pos), yaw_rad=self._ref_yaw)

    def _ramp(self, target: np.ndarray, speed_m_s: float, dt_s: float) -> np.ndarray:
        """Move the reference toward ``target`` at ``speed_m_s``; return the feed-forward velocity."""
        delta = target - self._ref_pos
        dist = float(np.linalg.norm(delta))
        speed_m_s = min(speed_m_s, math.sqrt(2.0 * REF_DECEL_M_S2 * dist))
        step = speed_m_s * dt_s
        if dist <= step or dist < 1e-9:
            self._ref_pos = target.copy()
            return np.zeros(3)
        direction = delta / dist
        self._ref_pos = self._ref_pos + direction * step
        return direction * speed_m_s

    def _run_takeoff(self, dt_s: float) -> None:
        vel = self._ramp(self._target_pos, self.climb_speed_m_s(), dt_s)
        self.sim.command_position(tuple(self._ref_pos), tuple(vel), yaw_rad=self._ref_yaw)
        if (np.array_equal(self._ref_pos, self._target_pos)
                and self.st.pos_enu_m[2] >= self._target_pos[2] - TAKEOFF_DONE_TOL_M):
            self.event(f"takeoff complete at {self.st.pos_enu_m[2]:.2f} m")
            self.on_takeoff_complete()

    def _run_land(self, dt_s: float) -> None:
        if self.landed() and self.t_s - (self.touchdown_at_s or self.t_s) >= LANDED_DEBOUNCE_S:
            self.sim.command_motors_off()
            return
        v = self.land_speed_m_s()
        self._ref_pos[2] = min(self._ref_pos[2], self.st.pos_enu_m[2] + 0.5) - v * dt_s
        self.sim.command_position((self._target_pos[0], self._target_pos[1], self._ref_pos[2]),
                                  (0.0, 0.0, -v), yaw_rad=self._ref_yaw)

    def _run_return(self, dt_s: float) -> None:
        home_xy = np.zeros(2)
        if self._return_phase == 0:  # climb
            z_ret = max(self.return_height_m(), float(self._target_pos[2]))
            target = np.array([self._target_pos[0], self._target_pos[1], z_ret])
            vel = self._ramp(target, self.climb_speed_m_s(), dt_s)
            if np.array_equal(self._ref_pos, target):
                self._target_pos = np.array([home_xy[0], home_xy[1], z_ret])
                self._return_phase = 1
        elif self._return_phase == 1:  # cruise home
            vel = self._ramp(self._target_pos, self.cruise_speed_m_s(), dt_s)
            near = np.linalg.norm(self.st.pos_enu_m[:2] - home_xy) < RETURN_ARRIVE_TOL_M
            if np.array_equal(self._ref_pos, self._target_pos) and near:
                self.event("return: over home, landing")
                self._target_pos = np.array([home_xy[0], home_xy[1], self._ref_pos[2]])
                self._return_phase = 2
        else:
            self._run_land(dt_s)
            return
        self.sim.command_position(tuple(self._ref_pos), tuple(vel), yaw_rad=self._ref_yaw)

    def _run_external(self, dt_s: float) -> None:
        sp = self.setpoint
        if sp is None:
            self._run_pos_hold(dt_s)
            return
        self.external_command(sp, dt_s)

    # --- shared pieces of external control -----------------------------------------------------

    def command_external_attitude(self, sp: Setpoint, thrust_n: float) -> None:
        roll, pitch, yaw = sp.euler_enu_rad
        self.sim.command_attitude(roll, pitch, yaw, thrust_n)

    def climb_rate_thrust_n(self, vz_ref_m_s: float, dt_s: float, kp: float, ki: float) -> float:
        """A small vertical velocity PI loop: climb-rate request -> collective thrust [N]."""
        err = vz_ref_m_s - float(self.st.vel_enu_m_s[2])
        if not self.landed():
            self._vz_integral = float(np.clip(self._vz_integral + ki * err * dt_s, -5.0, 5.0))
        acc = kp * err + self._vz_integral
        roll, pitch = float(self.st.euler_rad[0]), float(self.st.euler_rad[1])
        tilt = max(math.cos(roll) * math.cos(pitch), 0.5)
        return max(0.0, self.vehicle.mass_kg * (self.vehicle.g_m_s2 + acc) / tilt)
