"""Telemetry messages of the mock vehicle, built from the sim state (ENU/FLU -> NED/FRD).

`TelemetryBuilder.build(msg_id)` returns a pymavlink message for any id in `SUPPORTED`, or None
when the vehicle would not send it now (no local position before the EKF has a GPS origin, no
HOME_POSITION before home is set). Local NED has its origin at home; geodetic positions use a
flat-earth offset from ``--home`` (fine for the few hundred metres a test flies).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from asmc_offboard import frames
from sitl_mock.autopilot import AutopilotCore, Nav, SetpointKind
from sitl_mock.protocol import mavlink as ml

EARTH_RADIUS_M = 6_378_137.0

_SENSORS = (ml.MAV_SYS_STATUS_SENSOR_3D_GYRO | ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | ml.MAV_SYS_STATUS_SENSOR_3D_MAG | ml.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | ml.MAV_SYS_STATUS_SENSOR_GPS | ml.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | ml.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | ml.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | ml.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | ml.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | ml.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | ml.MAV_SYS_STATUS_AHRS
            | ml.MAV_SYS_STATUS_PREARM_CHECK)
_NEEDS_GPS = ml.MAV_SYS_STATUS_SENSOR_GPS | ml.MAV_SYS_STATUS_PREARM_CHECK


@dataclass(frozen=True)
class Home:
    """Home (= local NED origin): latitude, longitude [deg], altitude AMSL [m]."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    @classmethod
    def parse(cls, text: str) -> Home:
        parts = text.split(",")
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"--home {text!r}: expected lat,lon,alt (deg, deg, m AMSL)") from None
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and -500.0 <= alt <= 9000.0):
            raise ValueError(f"--home {text!r}: lat in [-90, 90], lon in [-180, 180], "
                             "alt in [-500, 9000] m")
        return cls(lat, lon, alt)

    def geodetic(self, north_m: float, east_m: float) -> tuple[float, float]:
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M
                                                   * math.cos(math.radians(self.lat_deg))))
        return lat, lon


PX4_HOME = Home(47.397742, 8.545594, 488.0)
ARDUPILOT_HOME = Home(-35.363261, 149.165230, 584.0)

SUPPORTED = frozenset({
    ml.MAVLINK_MSG_ID_HEARTBEAT, ml.MAVLINK_MSG_ID_SYS_STATUS, ml.MAVLINK_MSG_ID_SYSTEM_TIME,
    ml.MAVLINK_MSG_ID_GPS_RAW_INT, ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, ml.MAVLINK_MSG_ID_ATTITUDE,
    ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, ml.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    ml.MAVLINK_MSG_ID_ODOMETRY, ml.MAVLINK_MSG_ID_HIGHRES_IMU, ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    ml.MAVLINK_MSG_ID_HOME_POSITION, ml.MAVLINK_MSG_ID_VFR_HUD, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    ml.MAVLINK_MSG_ID_ALTITUDE, ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
})
PWM_MIN_US, PWM_MAX_US = 1000, 2000  # motor outputs 0..1 on the wire (both autopilots' SITL)


class TelemetryBuilder:
    """Builds the vehicle's messages from the autopilot's latest state snapshot."""

    def __init__(self, ap: AutopilotCore, home: Home) -> None:
        self.ap = ap
        self.home = home
        self.position_jump: tuple[float, float] | None = None  # (from sim time s, north m)
        self.yaw_reset: tuple[float, float] | None = None  # (at sim time s, yaw error deg before)
        self.position_jump_counted = False  # the jump is an estimator reset (counted)
        self._ned_cache: tuple[object, tuple] | None = None

    # --- conversions -----------------------------------------------------------------------------

    def _time_boot_ms(self) -> int:
        return round(self.ap.t_s * 1000.0) & 0xFFFFFFFF

    def _time_usec(self) -> int:
        return round(self.ap.t_s * 1e6)

    def _ned(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(pos, vel, euler, body rates, q) on the wire frames, computed once per state."""
        st = self.ap.st
        if self._ned_cache is not None and self._ned_cache[0] is st:
            return self._ned_cache[1]
        out = self._ned_of(st)
        if self.yaw_reset is not None and self.ap.t_s < self.yaw_reset[0]:
            pos, vel, euler, rates, q = out
            euler = euler.copy()  # NED yaw is clockwise: the estimate's heading error
            euler[2] = (euler[2] + math.radians(self.yaw_reset[1]) + math.pi) % (2 * math.pi) \
                - math.pi
            out = (pos, vel, euler, rates, frames.euler_to_quat(euler))
        self._ned_cache = (st, out)
        return out

    def _reset_counter(self) -> int:
        """ODOMETRY.reset_counter: the estimator resets made so far."""
        t = self.ap.t_s
        return int(self.yaw_reset is not None and t >= self.yaw_reset[0]) + int(
            self.position_jump_counted and self.position_jump is not None
            and t >= self.position_jump[0])

    @staticmethod
    def _ned_of(st) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        pos = frames.pos_enu_to_ned_m(st.pos_enu_m)
        vel = frames.vel_enu_to_ned_m_s(st.vel_enu_m_s)
        euler = frames.euler_enu_flu_to_ned_frd_rad(st.euler_rad)
        rates = frames.rates_flu_to_frd_rad_s(st.body_rates_flu_rad_s)
        q = frames.euler_to_quat(euler)
        return pos, vel, euler, rates, q

    # --- messages --------------------------------------------------------------------------------

    def build(self, msg_id: int) -> object | None:
        fn = _BUILDERS.get(msg_id)
        return None if fn is None else fn(self)

    def heartbeat(self) -> object:
        ap = self.ap
        base = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if ap.armed:
            base |= ml.MAV_MODE_FLAG_SAFETY_ARMED
        if ap.nav in (Nav.POS_HOLD, Nav.TAKEOFF, Nav.LAND, Nav.RETURN, Nav.ALT_HOLD):
            base |= ml.MAV_MODE_FLAG_STABILIZE_ENABLED | ml.MAV_MODE_FLAG_GUIDED_ENABLED
        return ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, ap.mav_autopilot, base,
                                            ap.custom_mode(), ap.system_status(), 3)

    def sys_status(self) -> object:
        health = _SENSORS if self.ap.ready() else _SENSORS & ~_NEEDS_GPS
        return ml.MAVLink_sys_status_message(_SENSORS, _SENSORS, health, 250, 16200, 150, 90,
                                             0, 0, 0, 0, 0, 0)

    def system_time(self) -> object:
        return ml.MAVLink_system_time_message(int(time.time() * 1e6), self._time_boot_ms())

    def gps_raw_int(self) -> object:
        pos, vel, _, _, _ = self._ned()
        lat, lon = self.home.geodetic(pos[0], pos[1])
        ready = self.ap.ready()
        ground_speed = math.hypot(vel[0], vel[1])
        cog = (math.degrees(math.atan2(vel[1], vel[0])) % 360.0) * 100 if ground_speed > 0.2 else 0
        return ml.MAVLink_gps_raw_int_message(
            self._time_usec(), 3 if ready else 1, int(lat * 1e7), int(lon * 1e7),
            int((self.home.alt_amsl_m - pos[2]) * 1000), 70 if ready else 9999,
            100 if ready else 9999, int(ground_speed * 100), int(cog), 12 if ready else 3)

    def global_position_int(self) -> object:
        pos, vel, euler, _, _ = self._ned()
        lat, lon = self.home.geodetic(pos[0], pos[1])
        hdg = int((math.degrees(euler[2]) % 360.0) * 100)
        return ml.MAVLink_global_position_int_message(
            self._time_boot_ms(), int(lat * 1e7), int(lon * 1e7),
            int((self.home.alt_amsl_m - pos[2]) * 1000), int(-pos[2] * 1000),
            int(vel[0] * 100), int(vel[1] * 100), int(vel[2] * 100), hdg)

    def local_position_ned(self) -> object | None:
        if not self.ap.ready():
            return None
        pos, vel, _, _, _ = self._ned()
        if self.position_jump is not None and self.ap.t_s >= self.position_jump[0]:
            pos = (pos[0] + self.position_jump[1], pos[1], pos[2])
        return ml.MAVLink_local_position_ned_message(self._time_boot_ms(), *pos, *vel)

    def attitude(self) -> object:
        _, _, euler, rates, _ = self._ned()
        return ml.MAVLink_attitude_message(self._time_boot_ms(), *euler, *rates)

    def attitude_quaternion(self) -> object:
        _, _, _, rates, q = self._ned()
        return ml.MAVLink_attitude_quaternion_message(self._time_boot_ms(), *q, *rates)

    def attitude_target(self) -> object:
        ap = self.ap
        sp = ap.setpoint
        actual = ap.thrust_n_to_norm(ap.st.thrust_n)
        if ap.nav is Nav.EXTERNAL and sp is not None and sp.kind is not SetpointKind.POSITION:
            # PX4 reports the commanded thrust; ArduPilot the actual throttle output (docs/mavlink.md, ArduPilot Copter)
            thrust = sp.thrust_norm if ap.reports_commanded_thrust else actual
            mask = 7 if sp.kind is SetpointKind.ATTITUDE else 128
            rates = frames.rates_flu_to_frd_rad_s(sp.rates_flu_rad_s)
            return ml.MAVLink_attitude_target_message(self._time_boot_ms(), mask, sp.q_ned_frd,
                                                      *rates, float(thrust))
        _, _, _, _, q = self._ned()
        return ml.MAVLink_attitude_target_message(self._time_boot_ms(), 7, q, 0.0, 0.0, 0.0,
                                                  float(actual))

    def odometry(self) -> object | None:
        if not self.ap.ready():
            return None
        pos, vel, _, rates, q = self._ned()
        vel_frd = frames.quat_to_dcm(q).T @ vel  # ODOMETRY velocity is in the child frame
        nan21 = [float("nan")] * 21
        return ml.MAVLink_odometry_message(
            self._time_usec(), ml.MAV_FRAME_LOCAL_NED, ml.MAV_FRAME_BODY_FRD, *pos, q, *vel_frd,
            *rates, nan21, nan21, self._reset_counter(), ml.MAV_ESTIMATOR_TYPE_GPS, 100)

    def highres_imu(self) -> object:
        st = self.ap.st
        r_enu_flu = frames.quat_to_dcm(frames.euler_to_quat(st.euler_rad))
        g = self.ap.vehicle.g_m_s2
        specific_force_flu = r_enu_flu.T @ (np.asarray(st.acc_enu_m_s2) + np.array([0.0, 0.0, g]))
        acc_frd = frames.flu_to_frd(specific_force_flu)
        gyro_frd = frames.rates_flu_to_frd_rad_s(st.body_rates_flu_rad_s)
        alt = self.home.alt_amsl_m + float(st.pos_enu_m[2])
        press_hpa = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
        return ml.MAVLink_highres_imu_message(self._time_usec(), *acc_frd, *gyro_frd,
                                              0.21, 0.0, 0.42, press_hpa, 0.0, alt, 25.0,
                                              0b1_1111_1111_1111)

    def altitude(self) -> object:
        """ALTITUDE: AMSL / local / relative heights from the estimate (m; NaN for no terrain)."""
        pos = self._ned()[0]
        amsl = self.home.alt_amsl_m - float(pos[2])
        nan = float("nan")
        return ml.MAVLink_altitude_message(self._time_usec(), amsl, amsl, -float(pos[2]),
                                           -float(pos[2]), nan, nan)

    def servo_output_raw(self) -> object:
        """SERVO_OUTPUT_RAW port 0: the four motor outputs (`AutopilotCore.motor_outputs_norm`)
        as 1000..2000 us (disarmed: the personality's `disarmed_pwm_us`), channels 5..8 unused
        (0)."""
        if not self.ap.armed:
            us = [self.ap.disarmed_pwm_us] * 4
        else:
            us = [int(round(PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * u))
                  for u in self.ap.motor_outputs_norm()]
        return ml.MAVLink_servo_output_raw_message(self._time_usec() & 0xFFFFFFFF, 0, *us,
                                                   0, 0, 0, 0)

    def extended_sys_state(self) -> object:
        return ml.MAVLink_extended_sys_state_message(ml.MAV_VTOL_STATE_UNDEFINED,
                                                     self.landed_state())

    def landed_state(self) -> int:
        ap = self.ap
        if not ap.armed or ap.landed():
            return ml.MAV_LANDED_STATE_ON_GROUND
        if ap.nav is Nav.TAKEOFF:
            return ml.MAV_LANDED_STATE_TAKEOFF
        if ap.nav is Nav.LAND:
            return ml.MAV_LANDED_STATE_LANDING
        return ml.MAV_LANDED_STATE_IN_AIR

    def home_position(self) -> object | None:
        if not self.ap.ready():
            return None
        h = self.home
        return ml.MAVLink_home_position_message(
            int(h.lat_deg * 1e7), int(h.lon_deg * 1e7), int(h.alt_amsl_m * 1000), 0.0, 0.0, 0.0,
            (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, self._time_usec())

    def vfr_hud(self) -> object:
        pos, vel, euler, _, _ = self._ned()
        throttle = int(np.clip(self.ap.thrust_n_to_norm(self.ap.st.thrust_n) * 100, 0, 100))
        return ml.MAVLink_vfr_hud_message(0.0, math.hypot(vel[0], vel[1]),
                                          int(math.degrees(euler[2]) % 360.0), throttle,
                                          self.home.alt_amsl_m - pos[2], -vel[2])

    def autopilot_version(self) -> object:
        ap = self.ap
        return ml.MAVLink_autopilot_version_message(
            ap.capabilities, ap.flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            ap.usb_vendor_id, 0x0011, 0x4D4F434B00000001)


_BUILDERS = {
    ml.MAVLINK_MSG_ID_HEARTBEAT: TelemetryBuilder.heartbeat,
    ml.MAVLINK_MSG_ID_SYS_STATUS: TelemetryBuilder.sys_status,
    ml.MAVLINK_MSG_ID_SYSTEM_TIME: TelemetryBuilder.system_time,
    ml.MAVLINK_MSG_ID_GPS_RAW_INT: TelemetryBuilder.gps_raw_int,
    ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: TelemetryBuilder.global_position_int,
    ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED: TelemetryBuilder.local_position_ned,
    ml.MAVLINK_MSG_ID_ATTITUDE: TelemetryBuilder.attitude,
    ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: TelemetryBuilder.attitude_quaternion,
    ml.MAVLINK_MSG_ID_ATTITUDE_TARGET: TelemetryBuilder.attitude_target,
    ml.MAVLINK_MSG_ID_ODOMETRY: TelemetryBuilder.odometry,
    ml.MAVLINK_MSG_ID_HIGHRES_IMU: TelemetryBuilder.highres_imu,
    ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: TelemetryBuilder.extended_sys_state,
    ml.MAVLINK_MSG_ID_HOME_POSITION: TelemetryBuilder.home_position,
    ml.MAVLINK_MSG_ID_VFR_HUD: TelemetryBuilder.vfr_hud,
    ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION: TelemetryBuilder.autopilot_version,
    ml.MAVLINK_MSG_ID_ALTITUDE: TelemetryBuilder.altitude,
    ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: TelemetryBuilder.servo_output_raw,
}
