"""ArduPilot Copter personality: mode numbers, parameters and GUIDED rules as Copter 4.7 SITL showed.

Mode: one number in ``DO_SET_MODE.param2`` (or SET_MODE.custom_mode) and in HEARTBEAT
``custom_mode``. Rules recorded from the real Copter (docs/mavlink.md, "ArduPilot Copter"):

* SET_ATTITUDE_TARGET acts only in GUIDED / GUIDED_NOGPS. ``q`` must be unit within 1e-3, the
  body-rate ignore bits must be all set or all clear, otherwise the message is ignored. A target
  with the throttle-ignore bit (e.g. type_mask 0x47) re-initialises guided mode: the copter brakes
  to a position hold (GUIDED) or levels and holds height (GUIDED_NOGPS).
* Thrust is a climb-rate request (0.5 holds, 1 = WPNAV_SPEED_UP, 0 = -WPNAV_SPEED_DN) unless
  GUID_OPTIONS has bit 3 (value 8): then it is raw collective thrust hovering at MOT_THST_HOVER.
* GUID_TIMEOUT after the last target the copter levels and holds height; horizontal velocity is
  no longer controlled (it drifts).
* No LOCAL_POSITION_NED and no arming in GUIDED / LOITER / RTL / BRAKE before the EKF has a GPS
  origin (``ready_after_s``); while disarmed those modes are accepted all the same (checks happen
  at arming, as real Copter SITL did), while armed they are refused. GUIDED_NOGPS, STABILIZE and
  ALT_HOLD work without it.
* Auto-disarm about 2 s after touchdown in LAND / RTL; DISARM_DELAY when armed and never taking off.
* Integer parameters travel cast to float. No GCS heartbeat is required (FS_GCS_ENABLE = 0).
"""

from __future__ import annotations

import enum

import numpy as np

from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import PositionGains
from sitl_mock import setpoints as spd
from sitl_mock.autopilot import AutopilotCore, Nav, Setpoint, SetpointKind, command_param
from sitl_mock.disturbances import CopterSimDisturbances
from sitl_mock.params import (
    MAV_PARAM_TYPE_INT8,
    MAV_PARAM_TYPE_INT16,
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    ParamEncoding,
    ParamSpec,
    ParamTable,
)
from sitl_mock.protocol import mavlink as ml

# BATT_FS_LOW_ACT -> the mode Copter picks (no SmartRTL path or mission here: RTL / LAND)
_BATT_ACTIONS = {1: "LAND", 2: "RTL", 3: "RTL", 4: "LAND", 6: "RTL", 7: "BRAKE"}
GUID_OPTION_THRUST = 8  # GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust, not climb rate
QUAT_UNIT_TOL = 1e-3
LAND_DISARM_S = 2.0  # recorded: disarm about 2 s after touchdown
# "ArduPilot Ready" at 2.451 s of boot time: a mode set before it (acknowledged, and shown in the
# HEARTBEAT) is replaced by the initial mode STABILIZE (tests/fixtures/ardupilot-4.7-boot-guided-
# takeoff.tlog: GUIDED at the first HEARTBEAT -> STABILIZE; GUIDED again at 3.4 s stays)
BOOT_READY_S = 2.451

COPTER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("MOT_THST_HOVER", MAV_PARAM_TYPE_REAL32, 0.39, 0.125, 0.6875, "norm",
              "hover throttle (SITL starts at 0.39)"),
    ParamSpec("GUID_OPTIONS", MAV_PARAM_TYPE_INT32, 0, 0, 2047, "bitmask",
              "guided options; bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust"),
    ParamSpec("GUID_TIMEOUT", MAV_PARAM_TYPE_REAL32, 3.0, 0.1, 5.0, "s",
              "guided attitude target timeout"),
    ParamSpec("WPNAV_SPEED_UP", MAV_PARAM_TYPE_REAL32, 250.0, 10.0, 1000.0, "cm/s", "climb speed"),
    ParamSpec("WPNAV_SPEED_DN", MAV_PARAM_TYPE_REAL32, 150.0, 10.0, 500.0, "cm/s",
              "descent speed"),
    ParamSpec("WPNAV_SPEED", MAV_PARAM_TYPE_REAL32, 1000.0, 20.0, 2000.0, "cm/s",
              "horizontal speed (RTL)"),
    ParamSpec("LAND_SPEED", MAV_PARAM_TYPE_INT16, 50, 30, 200, "cm/s", "final landing speed"),
    ParamSpec("RTL_ALT", MAV_PARAM_TYPE_INT32, 1500, 200, 300000, "cm", "return height"),
    ParamSpec("DISARM_DELAY", MAV_PARAM_TYPE_INT8, 10, 0, 127, "s",
              "disarm when landed this long after arming (0 off)"),
    ParamSpec("ARMING_CHECK", MAV_PARAM_TYPE_INT32, 1, 0, 1048575, "bitmask",
              "pre-arm checks (0 skips the position check)"),
    ParamSpec("FS_GCS_ENABLE", MAV_PARAM_TYPE_INT8, 0, 0, 7, "", "GCS failsafe (not emulated)"),
    ParamSpec("SIM_BATT_VOLTAGE", MAV_PARAM_TYPE_REAL32, 12.6, 0.0, 100.0, "V",
              "simulated battery voltage (a test lowers it to trigger the battery failsafe)"),
    ParamSpec("BATT_LOW_VOLT", MAV_PARAM_TYPE_REAL32, 10.5, 0.0, 100.0, "V",
              "low-battery failsafe voltage (0 off)"),
    ParamSpec("BATT_LOW_TIMER", MAV_PARAM_TYPE_INT32, 10, 0, 120, "s",
              "voltage below BATT_LOW_VOLT this long triggers the failsafe"),
    ParamSpec("BATT_FS_LOW_ACT", MAV_PARAM_TYPE_INT8, 0, 0, 7, "",
              "low-battery action: 0 none 1 Land 2 RTL 3 SmartRTL/RTL 4 SmartRTL/Land "
              "5 terminate 6 DO_LAND_START/RTL 7 Brake/Land"),
    ParamSpec("MAV_SYSID", MAV_PARAM_TYPE_INT16, 1, 1, 255, "",
              "system id (read only here; ArduPilot 4.7 renamed SYSID_THISMAV)"),
    # AC_PosControl's Copter defaults (AC_PosControl.cpp): the cascade that flies a companion's
    # position target (PSC_VELZ_P / _I below close its vertical loop)
    ParamSpec("PSC_POSXY_P", MAV_PARAM_TYPE_REAL32, 1.0, 0.5, 2.0, "1/s", "horizontal position P"),
    ParamSpec("PSC_VELXY_P", MAV_PARAM_TYPE_REAL32, 2.0, 0.1, 6.0, "1/s", "horizontal velocity P"),
    ParamSpec("PSC_VELXY_I", MAV_PARAM_TYPE_REAL32, 1.0, 0.02, 1.0, "1/s^2",
              "horizontal velocity I"),
    ParamSpec("PSC_VELXY_D", MAV_PARAM_TYPE_REAL32, 0.25, 0.0, 1.0, "", "horizontal velocity D"),
    ParamSpec("PSC_POSZ_P", MAV_PARAM_TYPE_REAL32, 1.0, 1.0, 3.0, "1/s", "vertical position P"),
    ParamSpec("PSC_VELZ_P", MAV_PARAM_TYPE_REAL32, 5.0, 1.0, 8.0, "1/s",
              "vertical velocity P (climb-rate requests)"),
    ParamSpec("PSC_VELZ_I", MAV_PARAM_TYPE_REAL32, 2.0, 0.0, 10.0, "1/s^2",
              "vertical velocity I (mock: absorbs payload in climb-rate mode)"),
    # SITL's disturbances, read live (sitl_mock/disturbances.py; libraries/SITL/SITL.cpp)
    ParamSpec("SIM_WIND_SPD", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 100.0, "m/s", "wind speed"),
    ParamSpec("SIM_WIND_DIR", MAV_PARAM_TYPE_REAL32, 180.0, -360.0, 360.0, "deg",
              "direction the wind comes from (true)"),
    ParamSpec("SIM_WIND_TURB", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 100.0, "m/s",
              "wind turbulence (standard deviation)"),
    ParamSpec("SIM_WIND_TC", MAV_PARAM_TYPE_REAL32, 5.0, 0.0, 100.0, "s",
              "time constant of wind changes"),
    ParamSpec("SIM_WIND_T", MAV_PARAM_TYPE_INT8, 0, 0, 2, "",
              "wind profile: 0 square law below SIM_WIND_T_ALT, 1 none, 2 linear"),
    ParamSpec("SIM_WIND_T_ALT", MAV_PARAM_TYPE_REAL32, 60.0, 0.0, 10000.0, "m",
              "height of full wind strength"),
    ParamSpec("SIM_WIND_T_COEF", MAV_PARAM_TYPE_REAL32, 0.01, -10.0, 10.0, "1/s",
              "linear wind profile coefficient"),
    ParamSpec("SIM_SHOVE_X", MAV_PARAM_TYPE_REAL32, 0.0, -1000.0, 1000.0, "m/s^2",
              "shove acceleration, body x (forward)"),
    ParamSpec("SIM_SHOVE_Y", MAV_PARAM_TYPE_REAL32, 0.0, -1000.0, 1000.0, "m/s^2",
              "shove acceleration, body y (right)"),
    ParamSpec("SIM_SHOVE_Z", MAV_PARAM_TYPE_REAL32, 0.0, -1000.0, 1000.0, "m/s^2",
              "shove acceleration, body z (down)"),
    ParamSpec("SIM_SHOVE_TIME", MAV_PARAM_TYPE_INT32, 0, 0, 100000, "ms",
              "shove duration; starts the shove, back to 0 when it ends"),
    ParamSpec("SIM_ENGINE_MUL", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 1.0, "",
              "thrust factor of the motors in SIM_ENGINE_FAIL"),
    ParamSpec("SIM_ENGINE_FAIL", MAV_PARAM_TYPE_INT32, 0, 0, 2**31 - 1, "bitmask",
              "motors (bit 0 = servo 1) whose output is scaled by SIM_ENGINE_MUL"),
    ParamSpec("GRIP_ENABLE", MAV_PARAM_TYPE_INT8, 0, 0, 1, "",
              "gripper (DO_GRIPPER FAILED while 0)"),
)


class CopterMode(enum.IntEnum):
    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    POSHOLD = 16
    BRAKE = 17
    GUIDED_NOGPS = 20


_NEEDS_POSITION = {CopterMode.GUIDED, CopterMode.LOITER, CopterMode.RTL, CopterMode.BRAKE,
                   CopterMode.POSHOLD, CopterMode.AUTO}
_ARMABLE = {CopterMode.STABILIZE, CopterMode.ACRO, CopterMode.ALT_HOLD, CopterMode.GUIDED,
            CopterMode.LOITER, CopterMode.POSHOLD, CopterMode.GUIDED_NOGPS}
_GUIDED = {CopterMode.GUIDED, CopterMode.GUIDED_NOGPS}


class CopterAutopilot(AutopilotCore):
    """ArduPilot Copter as a MAVLink peer on its SITL serial0 (tcp 5760) link."""

    kind = AutopilotKind.ARDUPILOT
    mav_autopilot = ml.MAV_AUTOPILOT_ARDUPILOTMEGA
    hover_param = "MOT_THST_HOVER"
    flight_sw_version = (4 << 24) | (7 << 16) | (0 << 8) | 0  # 4.7.0-dev
    capabilities = (ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | ml.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                    | ml.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    usb_vendor_id = 0x1209
    banner = "ArduCopter V4.7.0-dev (sitl_mock)"
    supports_signing_setup = True
    reports_commanded_thrust = False  # the actual throttle output (docs/mavlink.md)
    disarmed_pwm_us = 1000  # MOT_PWM_MIN: disarmed motors at their minimum
    disarm_in_air_refusal = (ml.MAV_RESULT_FAILED, "Disarm: vehicle is flying")
    disturbance_model = CopterSimDisturbances

    @staticmethod
    def make_params() -> ParamTable:
        return ParamTable(COPTER_PARAMS, ParamEncoding.C_CAST)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.battery_failsafe = False
        self._batt_low_since: float | None = None
        self.mode = CopterMode.STABILIZE
        self.manual_thrust_norm = 0.0  # SITL's RC throttle rests at minimum
        self.ignored_targets: dict[str, int] = {}
        self.guided_reinits = 0
        self.guided_timed_out = False
        self.boot_done = False
        self.spool_up_s = 0.0  # realism model: ground spool-up before a GUIDED takeoff
        self._spool_start_s: float | None = None

    def custom_mode(self) -> int:
        return int(self.mode)

    def mode_name(self) -> str:
        return self.mode.name

    # --- modes -------------------------------------------------------------------------------

    def _enter(self, mode: CopterMode, why: str) -> None:
        old = self.mode.name
        self.mode = mode
        self.setpoint = None
        self.guided_timed_out = False
        nav = {CopterMode.STABILIZE: Nav.MANUAL, CopterMode.ACRO: Nav.MANUAL,
               CopterMode.ALT_HOLD: Nav.ALT_HOLD, CopterMode.GUIDED: Nav.POS_HOLD,
               CopterMode.GUIDED_NOGPS: Nav.ALT_HOLD, CopterMode.LOITER: Nav.POS_HOLD,
               CopterMode.POSHOLD: Nav.POS_HOLD, CopterMode.BRAKE: Nav.POS_HOLD,
               CopterMode.RTL: Nav.RETURN, CopterMode.LAND: Nav.LAND,
               CopterMode.AUTO: Nav.POS_HOLD}[mode]
        self.set_nav(nav)
        self.event(f"mode {old} -> {mode.name} ({why})")

    def set_mode(self, custom_mode: int) -> int:
        """DO_SET_MODE param2 / SET_MODE custom_mode: the mode number; returns MAV_RESULT."""
        try:
            mode = CopterMode(int(custom_mode))
        except ValueError:
            return ml.MAV_RESULT_FAILED
        if mode in _NEEDS_POSITION and not self.ready() and self.armed:
            # real Copter 4.7 SITL accepts any mode while disarmed (GUIDED before the EKF has an
            # origin included) and checks at arming; only a flying vehicle is refused
            self.say(ml.MAV_SEVERITY_WARNING, f"Mode change to {mode.name} failed: requires position")
            return ml.MAV_RESULT_FAILED
        if mode == CopterMode.AUTO:
            self.say(ml.MAV_SEVERITY_WARNING, "Mode change to AUTO failed: no mission")
            return ml.MAV_RESULT_FAILED
        if mode != self.mode:
            self._enter(mode, "command")
        return ml.MAV_RESULT_ACCEPTED

    # --- guided targets ------------------------------------------------------------------------

    def _ignore(self, reason: str) -> str:
        self.ignored_targets[reason] = self.ignored_targets.get(reason, 0) + 1
        return reason

    def handle_attitude_target(self, msg: object, t_s: float) -> str:
        if self.mode not in _GUIDED:
            return self._ignore("not_guided")
        f = spd.read_attitude_target(msg)
        if f is None:
            return self._ignore("non_finite")
        if f.throttle_ignored:
            self.guided_reinits += 1
            self._enter(self.mode, "guided re-init: throttle ignored")
            return self._ignore("throttle_ignored")
        if not f.attitude_ignored and abs(f.q_norm() - 1.0) > QUAT_UNIT_TOL:
            return self._ignore("non_unit_quaternion")
        if f.rate_bits not in (0, spd.ATT_RATES_IGNORE):
            return self._ignore("partial_rate_bits")
        use_rates = f.attitude_ignored
        if use_rates and f.rate_bits != 0:
            return self._ignore("nothing_to_track")
        sp = spd.attitude_setpoint(f, t_s, float(np.clip(f.thrust, 0.0, 1.0)), use_rates)
        self.setpoint = sp
        self.guided_timed_out = False
        if self.nav is not Nav.EXTERNAL:
            self.set_nav(Nav.EXTERNAL)
        return "ok"

    def handle_position_target(self, msg: object, t_s: float) -> str:
        """SET_POSITION_TARGET_LOCAL_NED as GCS_MAVLINK_Copter::handle_message_set_position_
        target_local_ned reads it: GUIDED only; a group (position, velocity, acceleration) is
        ignored when any of its bits is set; an unsupported frame, FORCE with an acceleration,
        a combination it has no sub-mode for, or an unusable value re-initialise guided mode
        (brake to a hold). The offset and body frames (7, 8, 9) are not emulated (ignored)."""
        if self.mode != CopterMode.GUIDED:
            return self._ignore("not_guided")
        f = spd.read_position_target(msg)
        if f.frame not in (spd.MAV_FRAME_LOCAL_NED, spd.MAV_FRAME_LOCAL_OFFSET_NED,
                           spd.MAV_FRAME_BODY_NED, spd.MAV_FRAME_BODY_OFFSET_NED):
            return self._guided_reinit("unsupported_frame")
        if f.frame != spd.MAV_FRAME_LOCAL_NED:
            return self._ignore("frame_not_emulated")
        pos_i = f.ignores(spd.POS_IGNORE_POSITION)
        vel_i = f.ignores(spd.POS_IGNORE_VELOCITY)
        acc_i = f.ignores(spd.POS_IGNORE_ACCELERATION)
        if f.force and not acc_i:
            return self._guided_reinit("force_set")
        if not ((not vel_i) or (pos_i and not acc_i) or (not pos_i and acc_i)):
            return self._guided_reinit("invalid_combination")  # e.g. position + acceleration
        sp = spd.position_setpoint(f, t_s, float(self.st.euler_rad[2]), per_axis=False)
        if sp is None:
            return self._guided_reinit("unusable_position_target")
        self.setpoint = sp
        self.guided_timed_out = False
        if self.nav is not Nav.EXTERNAL:
            self.set_nav(Nav.EXTERNAL)  # ends a GUIDED takeoff, as set_destination does
        return "ok"

    def _guided_reinit(self, reason: str) -> str:
        """copter.mode_guided.init(true): the target is dropped and the copter holds."""
        self.guided_reinits += 1
        self._enter(self.mode, f"guided re-init: {reason}")
        return self._ignore(reason)

    def position_gains(self) -> PositionGains:
        """AC_PosControl's gains (PSC_*), as the parameters now are."""
        g = self.params.get
        return PositionGains(g("PSC_POSXY_P"), g("PSC_POSZ_P"), g("PSC_VELXY_P"),
                             g("PSC_VELXY_I"), g("PSC_VELXY_D"), g("PSC_VELZ_P"),
                             g("PSC_VELZ_I"), 0.0)

    def thrust_is_thrust(self) -> bool:
        return bool(self.params.get_int("GUID_OPTIONS") & GUID_OPTION_THRUST)

    def external_command(self, sp: Setpoint, dt_s: float) -> None:
        if sp.kind is SetpointKind.POSITION:
            if self.landed():
                # posvelaccel_control_run: is_disarmed_or_landed() -> make_safe_ground_handling:
                # a landed copter stays on the ground whatever the target (NAV_TAKEOFF lifts it)
                self.sim.command_motors_off()
                return
            # after GUID_TIMEOUT without a target: velocity and acceleration zeroed, the
            # position target held
            stale = self.t_s - sp.t_s > self.params.get("GUID_TIMEOUT")
            spd.command_position_setpoint(self.sim, sp, self.st, hold_only=stale)
            return
        if self.guided_timed_out:
            # levelled, holding height, horizontal velocity uncontrolled
            thrust_n = self.climb_rate_thrust_n(0.0, dt_s, self.params.get("PSC_VELZ_P"),
                                                self.params.get("PSC_VELZ_I"))
            self.sim.command_attitude(0.0, 0.0, float(sp.euler_enu_rad[2]), thrust_n)
            return
        if self._spooling(sp):
            self.sim.command_motors_off()  # zero_throttle_and_relax_ac() until spooled up
            return
        if self.thrust_is_thrust():
            thrust_n = self.thrust_norm_to_n(sp.thrust_norm)
        else:
            thrust_n = self.climb_rate_thrust_n(self.climb_rate_request_m_s(sp.thrust_norm), dt_s,
                                                self.params.get("PSC_VELZ_P"),
                                                self.params.get("PSC_VELZ_I"))
            if self.landed() and sp.thrust_norm <= 0.5:
                self.sim.command_motors_off()
                return
        if sp.kind is SetpointKind.RATES:
            self.sim.command_body_rates(sp.rates_flu_rad_s, thrust_n)
        else:
            self.command_external_attitude(sp, thrust_n)

    def _spooling(self, sp: Setpoint) -> bool:
        """Landed with a positive thrust (or climb) target, Copter spools the motors up first and
        only then leaves the ground (mode_guided.cpp angle_control_run: zero throttle until
        THROTTLE_UNLIMITED). `spool_up_s` (realism model) is how long that took on real SITL."""
        if self.spool_up_s <= 0.0 or not self.landed() or self.airborne_since_arm:
            return False
        climb = sp.thrust_norm if self.thrust_is_thrust() else sp.thrust_norm - 0.5
        if climb <= 0.0:
            self._spool_start_s = None
            return False
        if self._spool_start_s is None:
            self._spool_start_s = self.t_s
        return self.t_s - self._spool_start_s < self.spool_up_s

    def climb_rate_request_m_s(self, thrust_norm: float) -> float:
        """Copter's reading of the thrust field without GUID_OPTIONS bit 3 (0.5 = hold)."""
        if thrust_norm >= 0.5:
            return (thrust_norm - 0.5) * 2.0 * self.params.get("WPNAV_SPEED_UP") / 100.0
        return (thrust_norm - 0.5) * 2.0 * self.params.get("WPNAV_SPEED_DN") / 100.0

    def check_failsafes(self, t_s: float) -> None:
        self.t_s = t_s
        if not self.boot_done and t_s >= BOOT_READY_S:
            self.boot_done = True
            self.say(ml.MAV_SEVERITY_INFO, "ArduPilot Ready")
            if self.mode != CopterMode.STABILIZE and not self.armed:
                self._enter(CopterMode.STABILIZE, "boot: initial mode")
        self._check_battery(t_s)
        sp = self.setpoint
        if (self.mode in _GUIDED and sp is not None and sp.kind is not SetpointKind.POSITION
                and not self.guided_timed_out
                and t_s - sp.t_s > self.params.get("GUID_TIMEOUT")):
            self.guided_timed_out = True
            self.event(f"guided timeout: last target {sp.t_s:.3f} s, levelling")

    def _check_battery(self, t_s: float) -> None:
        """Copter's low-battery failsafe (AP_BattMonitor + Copter::handle_battery_failsafe): the
        voltage below BATT_LOW_VOLT for BATT_LOW_TIMER seconds announces itself in STATUSTEXT,
        then disarms on the ground or takes the BATT_FS_LOW_ACT mode in the air; once per boot."""
        low = self.params.get("BATT_LOW_VOLT")
        volts = self.params.get("SIM_BATT_VOLTAGE")
        if self.battery_failsafe or low <= 0.0 or volts >= low:
            self._batt_low_since = None
            return
        if self._batt_low_since is None:
            self._batt_low_since = t_s
        if t_s - self._batt_low_since < self.params.get_int("BATT_LOW_TIMER"):
            return
        self.battery_failsafe = True
        self.say(ml.MAV_SEVERITY_WARNING, f"Battery 1 is low {volts:.2f}V used 0 mAh")
        action = self.params.get_int("BATT_FS_LOW_ACT")
        if not self.armed:
            return
        if self.landed():
            self.say(ml.MAV_SEVERITY_WARNING, "Battery Failsafe - Disarming")
            self.disarm("battery failsafe")
            return
        self.say(ml.MAV_SEVERITY_WARNING, "Battery Failsafe")
        if action == 5:
            self.disarm("battery failsafe: terminate")
        elif action in _BATT_ACTIONS:
            mode = CopterMode[_BATT_ACTIONS[action]]
            if mode != self.mode:
                self._enter(mode, "battery failsafe")

    # --- arming ------------------------------------------------------------------------------

    def arm_refusal(self) -> int | None:
        if self.params.get_int("ARMING_CHECK") == 0:
            return None
        if self.mode not in _ARMABLE:
            self.say(ml.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
            return ml.MAV_RESULT_FAILED
        if self.mode in _NEEDS_POSITION and not self.ready():
            self.say(ml.MAV_SEVERITY_CRITICAL, "PreArm: Need Position Estimate")
            return ml.MAV_RESULT_FAILED
        return None

    def on_armed(self) -> None:
        self._enter(self.mode, "armed")

    def prearm_disarm_delay_s(self) -> float:
        return float(self.params.get_int("DISARM_DELAY"))

    def land_disarm_delay_s(self) -> float:
        if self.mode in (CopterMode.LAND, CopterMode.RTL):
            return LAND_DISARM_S
        return float(self.params.get_int("DISARM_DELAY"))

    def climb_speed_m_s(self) -> float:
        return self.params.get("WPNAV_SPEED_UP") / 100.0

    def land_speed_m_s(self) -> float:
        return self.params.get_int("LAND_SPEED") / 100.0

    def cruise_speed_m_s(self) -> float:
        return self.params.get("WPNAV_SPEED") / 100.0

    def return_height_m(self) -> float:
        return self.params.get_int("RTL_ALT") / 100.0

    def on_takeoff_complete(self) -> None:
        self.set_nav(Nav.POS_HOLD, self._target_pos)  # stays in GUIDED, holding

    # --- commands ----------------------------------------------------------------------------

    def handle_command(self, command: int, p: tuple[float, ...], home_alt_amsl_m: float) -> list[int]:
        if command == ml.MAV_CMD_DO_SET_MODE:
            if not int(command_param(p[0])) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return [ml.MAV_RESULT_FAILED]
            return [self.set_mode(int(command_param(p[1])))]
        if command == ml.MAV_CMD_COMPONENT_ARM_DISARM:
            return [self.arm_disarm_command(p)]
        if command == ml.MAV_CMD_NAV_TAKEOFF:
            return [self._takeoff(command_param(p[6]))]
        if command == ml.MAV_CMD_NAV_LAND:
            return [self.set_mode(CopterMode.LAND)]
        if command == ml.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return [self.set_mode(CopterMode.RTL)]
        if command == ml.MAV_CMD_DO_GRIPPER:
            return [self.gripper_command(p, self.params.get_int("GRIP_ENABLE") == 1,
                                         ml.MAV_RESULT_FAILED)]
        if command == ml.MAV_CMD_DO_SET_SERVO:   # servo outputs 1-4 are the quad's motors
            return [self.servo_command(p, motor_channels=4)]
        return [ml.MAV_RESULT_UNSUPPORTED]

    def _takeoff(self, height_m: float) -> int:
        if self.mode != CopterMode.GUIDED or not self.armed or not self.landed():
            return ml.MAV_RESULT_FAILED
        self.start_takeoff(max(height_m, 0.5))
        self.event(f"guided takeoff to {height_m:.2f} m")
        return ml.MAV_RESULT_ACCEPTED


__all__ = [
    "COPTER_PARAMS",
    "MAV_PARAM_TYPE_INT8",
    "MAV_PARAM_TYPE_INT16",
    "CopterAutopilot",
    "CopterMode",
]
