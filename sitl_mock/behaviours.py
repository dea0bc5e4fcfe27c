"""The vehicle's own flight behaviours, the base of `sitl_mock.autopilot.AutopilotCore`: each tick
`FlightBehaviours.update` turns the current `Nav` behaviour into one held command for the sim:

* ``TAKEOFF``: climb straight up to the target height along a reference ramped at the climb speed;
* ``POS_HOLD``: hold a captured position (PX4 POSCTL / AUTO.LOITER, Copter LOITER, BRAKE, idle GUIDED);
* ``ALT_HOLD``: wings level, hold height, horizontal velocity free (PX4 ALTCTL, Copter ALT_HOLD,
  GUIDED_NOGPS without targets, GUIDED after GUID_TIMEOUT): implemented as a position command at the
  vehicle's own horizontal position and velocity, so the cascade asks for no horizontal acceleration;
* ``LAND``: descend at the landing speed, cut the motors on touchdown;
* ``RETURN``: climb to the return height, fly to home at cruise speed, then land;
* ``MANUAL``: level attitude at a fixed normalised thrust (centred sticks with no RC);
* ``EXTERNAL``: the companion's setpoint (attitude + thrust, body rates + thrust, or position).

The state read here (``sim``, ``st``, ``armed``, ...) is set up by `AutopilotCore.__init__`;
the speeds and delays are hooks the personalities override. Simulated time ``t_s`` only; no
clocks, no sockets. ENU world, FLU body.
"""

from __future__ import annotations

import abc
import enum
import math
from dataclasses import dataclass

import numpy as np

LANDED_DEBOUNCE_S = 0.2  # on the ground this long before the motors are cut in LAND
TAKEOFF_DONE_TOL_M = 0.15
RETURN_ARRIVE_TOL_M = 0.3
REF_DECEL_M_S2 = 1.0  # references slow down before their target (a trapezoid, not a step)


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
    # position targets: None for a group the type_mask ignores; NaN for one ignored axis (PX4
    # ignores axis by axis: the cascade then tracks from where the vehicle is on that axis)
    pos_enu_m: tuple[float, float, float] | None = None
    vel_enu_m_s: tuple[float, float, float] | None = None
    yaw_rad: float | None = None
    acc_enu_m_s2: tuple[float, float, float] | None = None


class FlightBehaviours(abc.ABC):
    """The `Nav` behaviours and their references (see the module docstring)."""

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
