"""The mock's parameter-driven disturbances, as the real simulators apply theirs (docs/mock.md).

Each autopilot tick the personality's `Disturbances` reads its parameters (live, like the real
SITLs: a PARAM_SET takes effect at the next tick) and the vehicle's true state, and hands the
plant a true-mass scale and Eq. 8's disturbance accelerations μ (`VehicleSim.set_disturbance`).
The controller's nominal model never changes: this is what it has to estimate.

PX4 SIH (src/modules/simulation/simulator_sih/sih.cpp, v1.16):

* ``SIH_MASS`` [kg, default 1.0]: the true mass. SIH's default airframe weighs 1.0 kg; the mock's
  weighs the vehicle file's nominal mass, so the mock reads SIH_MASS relative to its default:
  true mass = nominal x SIH_MASS / 1.0 (1.3 is a 30 % payload on both).
* ``SIH_T_MAX`` [N, default 5.0]: thrust of one propeller at full output; SIH's thrust is
  T_MAX x (u1 + u2 + u3 + u4), so the same normalised command gives T_MAX / 5.0 of the thrust:
  the delivered thrust is scaled by SIH_T_MAX / 5.0 (an added μ along the body z axis).

ArduPilot SITL (libraries/SITL/SITL.cpp, SIM_Aircraft.cpp, SIM_Frame.cpp, SIM_Motor.cpp,
AP_HAL_SITL/SITL_State.cpp):

* ``SIM_WIND_SPD`` [m/s, 0], ``SIM_WIND_DIR`` [deg, 180: the direction the wind comes *from*,
  true], ``SIM_WIND_TURB`` [m/s, 0], ``SIM_WIND_TC`` [s, 5: the wind slews to a new speed and
  direction with this time constant], ``SIM_WIND_T`` [0: square law below ``SIM_WIND_T_ALT``
  (60 m), the speed times sqrt(height / WIND_T_ALT); 1: none; 2: linear, WIND_T_COEF].
  Turbulence: each step a new random azimuth and a first-order-filtered N(0, 1) speed whose
  stationary standard deviation is SIM_WIND_TURB and whose correlation time is SITL's (0.98 per
  1200 Hz step, 42 ms), horizontal and vertical, only when airborne. The force is SITL's default
  frame's drag, per body axis on the air-relative velocity v: momentum drag
  mdrag x sqrt(rho A T) x v plus areaCd x rho / 2 x v |v|, as an acceleration (the frame's mass 3 kg,
  hover thrust, disc area 0.385 m², mdrag 0.2, areaCd from its 45 deg at 15.08 m/s reference).
* ``SIM_SHOVE_X/Y/Z`` [m/s², body FRD] for ``SIM_SHOVE_TIME`` [ms]: added to the body
  acceleration from the first tick SHOVE_TIME is non-zero, for that long; then SHOVE_TIME is set
  back to 0 (silently, as SITL's ``shove.t.set(0)``).
* ``SIM_ENGINE_FAIL`` [bitmask of servo outputs, 0] and ``SIM_ENGINE_MUL`` [0..1, default 0]:
  the outputs whose bit is set are scaled by ENGINE_MUL; here the thrust of those motors. The
  default frame ``quad`` is a + quad: motor 1 right, 2 left, 3 front, 4 back (SIM_Frame.cpp
  quad_plus_motors). The lost thrust lowers the collective thrust and, through the geometry, is
  a roll or pitch torque; the lost rotor drag torque a yaw torque (the mock's Eq. 9 rotor model).

No clocks or sockets; randomness from one seeded generator (`seed`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from asmc_offboard.config import VehicleParams
from sitl_mock.params import ParamTable

SIH_MASS_DEFAULT_KG = 1.0
SIH_T_MAX_DEFAULT_N = 5.0

# SITL's default multicopter frame (SIM_Frame.h) and where its drag comes from (SIM_Frame.cpp)
SITL_FRAME_MASS_KG = 3.0
SITL_REF_SPEED_M_S = 15.08
SITL_REF_ANGLE_DEG = 45.0
SITL_DISC_AREA_M2 = 0.385
SITL_MDRAG_COEF = 0.2
SITL_REF_ALT_M = 593.0
SITL_RATE_HZ = 1200.0      # SIM_RATE_HZ: the step the turbulence filter runs at
SITL_TURB_IIR = 0.98       # SIM_Aircraft::update_wind, per step
SITL_WIND_START_S = 5.0    # SITL_State: no wind in the first 5 s (airspeed calibration)
GRAVITY_M_S2 = 9.80665
# ArduPilot + quad (quad_plus_motors): motor number -> the mock's rotor index (Eq. 9: 0 front,
# 1 right, 2 back, 3 left)
PLUS_MOTOR_TO_ROTOR = {1: 1, 2: 3, 3: 0, 4: 2}


def euler_to_rot(euler_rad: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles (roll, pitch, yaw; ENU/FLU) -> the body-to-world rotation matrix, the
    one Eq. 8 uses (its third column is the thrust direction of core.dynamics.derivative)."""
    cr, sr = math.cos(euler_rad[0]), math.sin(euler_rad[0])
    cp, sp = math.cos(euler_rad[1]), math.sin(euler_rad[1])
    cy, sy = math.cos(euler_rad[2]), math.sin(euler_rad[2])
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def air_density_kg_m3(alt_amsl_m: float) -> float:
    """ISA density (AP_Baro::get_air_density_for_alt_amsl, troposphere)."""
    return 1.225 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 4.25588


def _sitl_drag_coefficients() -> tuple[float, float]:
    """(linear [1/s], quadratic [1/m]) drag accelerations of SITL's default frame: per body axis
    a = -(k_lin v + k_quad v |v|) on the air-relative velocity, at hover thrust."""
    rho = air_density_kg_m3(SITL_REF_ALT_M)
    drag_force = SITL_FRAME_MASS_KG * GRAVITY_M_S2 * math.tan(math.radians(SITL_REF_ANGLE_DEG))
    cos_tilt = math.cos(math.radians(SITL_REF_ANGLE_DEG))
    ref_thrust = SITL_FRAME_MASS_KG * GRAVITY_M_S2 / cos_tilt
    momentum = (cos_tilt * SITL_MDRAG_COEF * SITL_REF_SPEED_M_S * cos_tilt
                * math.sqrt(ref_thrust * rho * SITL_DISC_AREA_M2))
    area_cd = (drag_force - momentum) / (0.5 * rho * SITL_REF_SPEED_M_S ** 2)
    hover = SITL_FRAME_MASS_KG * GRAVITY_M_S2
    k_lin = SITL_MDRAG_COEF * math.sqrt(rho * SITL_DISC_AREA_M2 * hover) / SITL_FRAME_MASS_KG
    k_quad = 0.5 * rho * area_cd / SITL_FRAME_MASS_KG
    return k_lin, k_quad


DRAG_LIN_1_S, DRAG_QUAD_1_M = _sitl_drag_coefficients()


@dataclass(frozen=True)
class PlantInput:
    """What the disturbances do to the plant for one tick: the true mass scale and μ."""

    mass_scale: float = 1.0
    acc_enu_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ang_acc_rad_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)


def body_z_enu(euler_rad) -> np.ndarray:
    """The body up axis (FLU z) in ENU: the direction of the rotors' thrust."""
    return euler_to_rot(np.asarray(euler_rad, dtype=float))[:, 2]


def wind_drag_acc_enu(wind_enu_m_s: np.ndarray, vel_enu_m_s: np.ndarray,
                      euler_rad) -> np.ndarray:
    """SITL's default frame's drag [m/s², ENU] on a vehicle at vel in the wind (both ENU m/s):
    per body axis on the air-relative velocity, pushing the vehicle along with the air."""
    rot = euler_to_rot(np.asarray(euler_rad, dtype=float))  # body FLU -> ENU
    v_air_b = rot.T @ (np.asarray(vel_enu_m_s, float) - np.asarray(wind_enu_m_s, float))
    drag_b = -(DRAG_LIN_1_S * v_air_b + DRAG_QUAD_1_M * v_air_b * np.abs(v_air_b))
    return rot @ drag_b


def wind_from_deg_to_enu(speed_m_s: float, from_deg: float) -> np.ndarray:
    """SIM_WIND_DIR (true degrees the wind comes *from*) and speed -> the air's ENU velocity."""
    to = math.radians(from_deg + 180.0)   # it blows towards the opposite bearing
    return np.array([speed_m_s * math.sin(to), speed_m_s * math.cos(to), 0.0])


def engine_fail_input(thrust_per_rotor_n: np.ndarray, mask: int, mul: float,
                      vehicle: VehicleParams, euler_rad, mass_kg: float) -> PlantInput:
    """The thrust and torques lost when the + quad's motors in ``mask`` (bit 0 = motor 1) give
    ``mul`` of their thrust: μ of the lost thrust along the body z axis and the torques (Eq. 9
    geometry and rotor drag) as Euler-angle accelerations. ``thrust_per_rotor_n``: the mock's
    rotors 0..3 (front, right, back, left) now."""
    lost = np.zeros(4)
    for motor, rotor in PLUS_MOTOR_TO_ROTOR.items():
        if mask & (1 << (motor - 1)):
            lost[rotor] = (1.0 - mul) * max(float(thrust_per_rotor_n[rotor]), 0.0)
    if not lost.any():
        return PlantInput()
    v = vehicle
    d_over_b = v.drag_coeff / v.thrust_coeff
    # Eq. 9 with the lost thrust: u2 = l (T4 - T2), u3 = l (T3 - T1), u4 = d/b (T2 + T4 - T1 - T3)
    d_roll = -v.arm_m * (lost[3] - lost[1])
    d_pitch = -v.arm_m * (lost[2] - lost[0])
    d_yaw = -d_over_b * (lost[1] + lost[3] - lost[0] - lost[2])
    acc = -lost.sum() / mass_kg * body_z_enu(euler_rad)
    return PlantInput(1.0, tuple(acc), (d_roll / v.ixx_kg_m2, d_pitch / v.iyy_kg_m2,
                                        d_yaw / v.izz_kg_m2))


UNDISTURBED = PlantInput()


class Disturbances:
    """No disturbance parameters (the base of both personalities' models)."""

    def __init__(self, params: ParamTable, vehicle: VehicleParams, seed: int = 0) -> None:
        self.params = params
        self.vehicle = vehicle
        self.rng = np.random.default_rng(seed)
        self.events: list[str] = []   # what changed this tick, for the mock's event log
        self._said: dict[str, str] = {}
        self._said_values: tuple = ()   # the parameter values last described

    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def _note(self, key: str, text: str) -> None:
        """An event when a disturbance's description changes (not every tick; the first
        description, the defaults at boot, is recorded silently)."""
        if self._said.get(key) != text:
            if key in self._said:
                self.events.append(text)
            self._said[key] = text

    def update(self, t_s: float, tick_s: float, state: Callable[[], object]) -> PlantInput:
        """The plant input for the tick from t_s; ``state()`` gives the sim's true VehicleState
        (called only when a disturbance needs it: an undisturbed tick costs a few lookups)."""
        return UNDISTURBED


class SihDisturbances(Disturbances):
    """PX4 SIH: SIH_MASS (true mass) and SIH_T_MAX (thrust per normalised command)."""

    def update(self, t_s: float, tick_s: float, state: Callable[[], object]) -> PlantInput:
        mass, t_max = self.params.get("SIH_MASS"), self.params.get("SIH_T_MAX")
        if (mass, t_max) != self._said_values:
            self._said_values = (mass, t_max)
            self._note("mass", f"disturbance: true mass {mass / SIH_MASS_DEFAULT_KG:.3g} x "
                               f"nominal (SIH_MASS {mass:g} kg)")
            self._note("tmax", f"disturbance: thrust {t_max / SIH_T_MAX_DEFAULT_N:.3g} x "
                               f"commanded (SIH_T_MAX {t_max:g} N)")
        mass_scale = mass / SIH_MASS_DEFAULT_KG
        thrust_scale = t_max / SIH_T_MAX_DEFAULT_N
        if thrust_scale == 1.0:
            return UNDISTURBED if mass_scale == 1.0 else PlantInput(mass_scale)
        st = state()
        mass_kg = self.vehicle.mass_kg * mass_scale
        acc = (thrust_scale - 1.0) * float(st.thrust_n) / mass_kg * body_z_enu(st.euler_rad)
        return PlantInput(mass_scale, tuple(acc))


class CopterSimDisturbances(Disturbances):
    """ArduPilot SITL: wind with turbulence, the shove and a motor's thrust loss."""

    def __init__(self, params: ParamTable, vehicle: VehicleParams, seed: int = 0) -> None:
        super().__init__(params, vehicle, seed)
        self.wind_speed_active_m_s = 0.0
        self.wind_dir_active_deg = 0.0
        self._turb_h = 0.0
        self._turb_v = 0.0
        self._shove_left_s: float | None = None

    def _wind_enu(self, t_s: float, tick_s: float, height_m: float, airborne: bool) -> np.ndarray:
        p = self.params
        if t_s < SITL_WIND_START_S:
            return np.zeros(3)
        tc = max(p.get("SIM_WIND_TC"), 0.1)
        alpha = tick_s / (tick_s + tc)   # calc_lowpass_alpha_dt(dt, 1/tc)
        self.wind_speed_active_m_s += (p.get("SIM_WIND_SPD") - self.wind_speed_active_m_s) * alpha
        turn = (p.get("SIM_WIND_DIR") - self.wind_dir_active_deg + 180.0) % 360.0 - 180.0
        self.wind_dir_active_deg = (self.wind_dir_active_deg + turn * alpha + 180.0) % 360.0 - 180.0
        speed = self.wind_speed_active_m_s
        kind, ref_alt = p.get_int("SIM_WIND_T"), p.get("SIM_WIND_T_ALT")
        if kind == 0 and height_m < ref_alt:
            speed *= math.sqrt(max(height_m / ref_alt, 0.0))
        elif kind == 2:
            speed += (height_m - ref_alt) * p.get("SIM_WIND_T_COEF")
        wind = wind_from_deg_to_enu(max(speed, 0.0), self.wind_dir_active_deg)
        turb = p.get("SIM_WIND_TURB")
        if turb > 0.0 and airborne:
            c = SITL_TURB_IIR ** (SITL_RATE_HZ * tick_s)   # SITL's filter at this tick
            gain = turb * math.sqrt(1.0 - c * c)          # stationary std = SIM_WIND_TURB
            self._turb_h = c * self._turb_h + gain * float(self.rng.normal())
            self._turb_v = c * self._turb_v + gain * float(self.rng.normal())
            az = float(self.rng.uniform(0.0, 2.0 * math.pi))
            # SITL adds (cos az, sin az, 1) x speeds in NED; ENU: east = sin-part, up = -down
            wind = wind + np.array([math.sin(az) * self._turb_h, math.cos(az) * self._turb_h,
                                    -self._turb_v])
        return wind

    def _shove_acc_enu(self, tick_s: float, euler_rad) -> np.ndarray:
        p = self.params
        if p.get("SIM_SHOVE_TIME") <= 0.0:
            self._shove_left_s = None
            return np.zeros(3)
        if self._shove_left_s is None:
            self._shove_left_s = p.get("SIM_SHOVE_TIME") / 1000.0
            self.events.append(f"shove: ({p.get('SIM_SHOVE_X'):g}, {p.get('SIM_SHOVE_Y'):g}, "
                               f"{p.get('SIM_SHOVE_Z'):g}) m/s^2 body FRD for "
                               f"{p.get('SIM_SHOVE_TIME'):g} ms")
        if self._shove_left_s <= 1e-12:
            self._shove_left_s = None
            p.set("SIM_SHOVE_TIME", 0.0)   # as SITL: shove.t.set(0), no PARAM_VALUE sent
            self.events.append("shove: ended (SIM_SHOVE_TIME -> 0)")
            return np.zeros(3)
        self._shove_left_s -= tick_s
        frd = np.array([p.get("SIM_SHOVE_X"), p.get("SIM_SHOVE_Y"), p.get("SIM_SHOVE_Z")])
        flu = np.array([frd[0], -frd[1], -frd[2]])
        return euler_to_rot(np.asarray(euler_rad, dtype=float)) @ flu

    def update(self, t_s: float, tick_s: float, state: Callable[[], object]) -> PlantInput:
        p = self.params
        speed, turb = p.get("SIM_WIND_SPD"), p.get("SIM_WIND_TURB")
        mask, mul = p.get_int("SIM_ENGINE_FAIL"), p.get("SIM_ENGINE_MUL")
        values = (speed, p.get("SIM_WIND_DIR"), turb, mask, mul)
        if values != self._said_values:
            self._said_values = values
            self._note("wind", f"disturbance: wind {speed:g} m/s from {values[1]:g} deg, "
                               f"turbulence {turb:g} m/s")
            self._note("engine", f"disturbance: SIM_ENGINE_FAIL mask {mask} at SIM_ENGINE_MUL "
                                 f"{mul:g}" if mask else "disturbance: no engine failure")
        if (speed == 0.0 and turb == 0.0 and self.wind_speed_active_m_s < 1e-6 and not mask
                and p.get("SIM_SHOVE_TIME") <= 0.0 and self._shove_left_s is None):
            # nothing set: a few lookups a tick; with no wind blowing its direction is moot, so
            # it follows SIM_WIND_DIR at once (SITL slews it from boot: converged by then)
            self.wind_dir_active_deg = (p.get("SIM_WIND_DIR") + 180.0) % 360.0 - 180.0
            return UNDISTURBED
        st = state()
        airborne = not st.on_ground
        wind = self._wind_enu(t_s, tick_s, float(st.pos_enu_m[2]), airborne)
        acc = np.zeros(3)
        if np.any(wind != 0.0) and airborne:
            acc += wind_drag_acc_enu(wind, st.vel_enu_m_s, st.euler_rad)
        acc += self._shove_acc_enu(tick_s, st.euler_rad)
        ang = np.zeros(3)
        state = st
        if mask and not state.on_ground:
            rotor_thrust = self.vehicle.thrust_coeff * np.asarray(state.rotor_speed_rad_s) ** 2
            fail = engine_fail_input(rotor_thrust, mask, mul, self.vehicle, state.euler_rad,
                                     float(state.mass_kg))
            acc += np.asarray(fail.acc_enu_m_s2)
            ang = np.asarray(fail.ang_acc_rad_s2)
        return PlantInput(1.0, tuple(acc), tuple(ang))
