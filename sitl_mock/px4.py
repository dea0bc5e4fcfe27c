"""PX4 personality: mode encoding, parameters and command rules as PX4 v1.16 SITL showed them.

Mode: ``DO_SET_MODE(param1 = CUSTOM_MODE_ENABLED, param2 = main, param3 = sub)``; HEARTBEAT
``custom_mode = main << 16 | sub << 24``. Rules recorded from the real PX4 (docs/mavlink.md, "PX4"):

* DO_SET_MODE to OFFBOARD is accepted while disarmed with no setpoint stream, but arming in
  OFFBOARD is refused (TEMPORARILY_REJECTED, no STATUSTEXT) until SET_ATTITUDE_TARGET /
  SET_POSITION_TARGET_LOCAL_NED has streamed for `OFFBOARD_STREAM_MIN_S`.
* Every DO_SET_MODE is acknowledged twice.
* In OFFBOARD, armed, with no setpoint for COM_OF_LOSS_T, the vehicle switches to the mode
  COM_OBL_RC_ACT names (0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold, 6 Terminate,
  7 Disarm) and says so in a STATUSTEXT carrying both sim times in ms.
* Thrust is raw collective thrust 0..1, hovering at MPC_THR_HOVER.
* COM_DISARM_PRFLT: disarm when no takeoff this long after arming; COM_DISARM_LAND after landing.
* Integer parameters travel byte-wise in PARAM_VALUE.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from asmc_offboard.link.modes import AutopilotKind, px4_custom_mode
from asmc_offboard.sim.vehicle_sim import PositionGains
from sitl_mock import setpoints as spd
from sitl_mock.autopilot import AutopilotCore, Nav, Setpoint, SetpointKind, command_param
from sitl_mock.disturbances import SihDisturbances
from sitl_mock.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    ParamEncoding,
    ParamSpec,
    ParamTable,
)
from sitl_mock.protocol import mavlink as ml

OFFBOARD_STREAM_MIN_S = 1.0  # setpoints must have streamed this long before arming in OFFBOARD
MODE_ACK_COPIES = 2

PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("MPC_THR_HOVER", MAV_PARAM_TYPE_REAL32, 0.5, 0.1, 0.8, "norm", "hover thrust"),
    ParamSpec("COM_OF_LOSS_T", MAV_PARAM_TYPE_REAL32, 1.0, 0.0, 60.0, "s",
              "offboard setpoint loss timeout"),
    ParamSpec("COM_OBL_RC_ACT", MAV_PARAM_TYPE_INT32, 0, 0, 7, "",
              "offboard loss action: 0 Pos 1 Alt 2 Manual 3 RTL 4 Land 5 Hold 6 Term 7 Disarm"),
    ParamSpec("COM_DISARM_PRFLT", MAV_PARAM_TYPE_REAL32, 10.0, -1.0, 20.0, "s",
              "disarm if no takeoff after arming (<= 0 off)"),
    ParamSpec("COM_DISARM_LAND", MAV_PARAM_TYPE_REAL32, 2.0, -1.0, 20.0, "s",
              "disarm after landing (<= 0 off)"),
    ParamSpec("MIS_TAKEOFF_ALT", MAV_PARAM_TYPE_REAL32, 2.5, 0.0, 80.0, "m", "takeoff height"),
    ParamSpec("MPC_TKO_SPEED", MAV_PARAM_TYPE_REAL32, 1.5, 1.0, 5.0, "m/s", "takeoff climb speed"),
    ParamSpec("MPC_LAND_SPEED", MAV_PARAM_TYPE_REAL32, 0.7, 0.6, 2.0, "m/s", "landing speed"),
    ParamSpec("MPC_Z_V_AUTO_DN", MAV_PARAM_TYPE_REAL32, 1.5, 0.5, 4.0, "m/s",
              "auto descent speed (landing above MPC_LAND_ALT1)"),
    ParamSpec("MPC_LAND_ALT1", MAV_PARAM_TYPE_REAL32, 10.0, 0.0, 122.0, "m",
              "landing slows down below this height"),
    ParamSpec("MPC_LAND_ALT2", MAV_PARAM_TYPE_REAL32, 5.0, 0.0, 122.0, "m",
              "landing at MPC_LAND_SPEED below this height"),
    ParamSpec("MPC_XY_CRUISE", MAV_PARAM_TYPE_REAL32, 5.0, 3.0, 20.0, "m/s", "return speed"),
    ParamSpec("RTL_RETURN_ALT", MAV_PARAM_TYPE_REAL32, 60.0, 0.0, 150.0, "m", "return height"),
    # mc_pos_control's gains (multicopter_position_control_gain_params.c, v1.16 defaults): the
    # cascade that flies a companion's position target
    ParamSpec("MPC_XY_P", MAV_PARAM_TYPE_REAL32, 0.95, 0.0, 2.0, "1/s", "horizontal position P"),
    ParamSpec("MPC_Z_P", MAV_PARAM_TYPE_REAL32, 1.0, 0.1, 1.5, "1/s", "vertical position P"),
    ParamSpec("MPC_XY_VEL_P_ACC", MAV_PARAM_TYPE_REAL32, 1.8, 1.2, 5.0, "1/s",
              "horizontal velocity P"),
    ParamSpec("MPC_XY_VEL_I_ACC", MAV_PARAM_TYPE_REAL32, 0.4, 0.0, 60.0, "1/s^2",
              "horizontal velocity I"),
    ParamSpec("MPC_XY_VEL_D_ACC", MAV_PARAM_TYPE_REAL32, 0.2, 0.1, 2.0, "",
              "horizontal velocity D"),
    ParamSpec("MPC_Z_VEL_P_ACC", MAV_PARAM_TYPE_REAL32, 4.0, 2.0, 15.0, "1/s",
              "vertical velocity P"),
    ParamSpec("MPC_Z_VEL_I_ACC", MAV_PARAM_TYPE_REAL32, 2.0, 0.2, 3.0, "1/s^2",
              "vertical velocity I"),
    ParamSpec("MPC_Z_VEL_D_ACC", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 2.0, "", "vertical velocity D"),
    ParamSpec("MAV_SYS_ID", MAV_PARAM_TYPE_INT32, 1, 1, 250, "", "system id (read only here)"),
    ParamSpec("SYS_AUTOSTART", MAV_PARAM_TYPE_INT32, 1100, 0, 9999999, "", "airframe (SIH quad)"),
    ParamSpec("NAV_DLL_ACT", MAV_PARAM_TYPE_INT32, 0, 0, 6, "", "GCS loss action (not emulated)"),
    ParamSpec("COM_RC_IN_MODE", MAV_PARAM_TYPE_INT32, 4, 0, 4, "", "RC input (4: none)"),
    ParamSpec("COM_FAIL_ACT_T", MAV_PARAM_TYPE_REAL32, 5.0, 0.0, 25.0, "s",
              "failsafe: Hold this long before the action (geofence Return / Land)"),
    ParamSpec("GF_ACTION", MAV_PARAM_TYPE_INT32, 2, 0, 5, "",
              "geofence breach: 0 none 1 warning 2 Hold 3 Return 4 terminate 5 Land"),
    ParamSpec("GF_MAX_HOR_DIST", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 10000.0, "m",
              "geofence: horizontal distance from home (0 off)"),
    ParamSpec("GF_MAX_VER_DIST", MAV_PARAM_TYPE_REAL32, 0.0, 0.0, 10000.0, "m",
              "geofence: height above home (0 off)"),
    # SIH, read live (sitl_mock/disturbances.py): the mock's airframe weighs its nominal mass at
    # SIH_MASS 1.0 and carries SIH_MASS / 1.0 of it; thrust is SIH_T_MAX / 5.0 of the command's
    ParamSpec("SIH_MASS", MAV_PARAM_TYPE_REAL32, 1.0, 0.01, 100.0, "kg",
              "SIH vehicle mass (true mass = nominal x SIH_MASS / 1.0)"),
    ParamSpec("SIH_T_MAX", MAV_PARAM_TYPE_REAL32, 5.0, 0.0, 100.0, "N",
              "SIH max thrust of one propeller (thrust x SIH_T_MAX / 5.0)"),
    ParamSpec("PD_GRIPPER_EN", MAV_PARAM_TYPE_INT32, 0, 0, 1, "",
              "payload deliverer gripper (DO_GRIPPER UNSUPPORTED while 0)"),
)


class Px4Main(enum.IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoSub(enum.IntEnum):
    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


# GF_ACTION value -> (main, sub) of the failsafe mode; 0/1 do nothing, 4 terminates
_GF_ACTIONS = {2: (Px4Main.AUTO, Px4AutoSub.LOITER), 3: (Px4Main.AUTO, Px4AutoSub.RTL),
               5: (Px4Main.AUTO, Px4AutoSub.LAND)}
# COM_OBL_RC_ACT value -> (main, sub) of the failsafe mode; 6/7 handled separately
_OBL_ACTIONS = {0: (Px4Main.POSCTL, 0), 1: (Px4Main.ALTCTL, 0), 2: (Px4Main.STABILIZED, 0),
                3: (Px4Main.AUTO, Px4AutoSub.RTL), 4: (Px4Main.AUTO, Px4AutoSub.LAND),
                5: (Px4Main.AUTO, Px4AutoSub.LOITER)}
_MANUAL_MAINS = (Px4Main.MANUAL, Px4Main.STABILIZED, Px4Main.ACRO)
_NEEDS_POSITION = {(Px4Main.POSCTL, 0), (Px4Main.AUTO, Px4AutoSub.LOITER),
                   (Px4Main.AUTO, Px4AutoSub.TAKEOFF), (Px4Main.AUTO, Px4AutoSub.RTL)}


class Px4Autopilot(AutopilotCore):
    """The PX4 multicopter as a MAVLink peer on its offboard link."""

    kind = AutopilotKind.PX4
    mav_autopilot = ml.MAV_AUTOPILOT_PX4
    hover_param = "MPC_THR_HOVER"
    flight_sw_version = (1 << 24) | (16 << 16) | (0 << 8) | 255  # 1.16.0 official
    capabilities = (ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                    | ml.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    usb_vendor_id = 0x26AC
    banner = "PX4 v1.16.0 (sitl_mock)"
    supports_signing_setup = False  # PX4 v1.16 has no signing: SETUP_SIGNING is ignored
    reports_commanded_thrust = True
    disarmed_pwm_us = 900  # PWMSim.hpp PWM_SIM_DISARMED_MAGIC
    disarm_in_air_refusal = (ml.MAV_RESULT_TEMPORARILY_REJECTED, "Disarming denied: not landed")
    disturbance_model = SihDisturbances

    @staticmethod
    def make_params() -> ParamTable:
        return ParamTable(PX4_PARAMS, ParamEncoding.BYTEWISE)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.main = Px4Main.POSCTL
        self.sub = 0
        self.manual_thrust_norm = self.hover_norm()  # centred throttle stick hovers
        self._takeoff_height_m = self.params.get("MIS_TAKEOFF_ALT")
        self._stream_start_s: float | None = None
        self._last_sp_s: float | None = None
        self._fence_breached = False
        self._delayed_action: tuple[float, int, int] | None = None  # (due at, main, sub)

    # --- mode -------------------------------------------------------------------------------

    def custom_mode(self) -> int:
        return px4_custom_mode(self.main, self.sub)

    def mode_name(self) -> str:
        if self.main == Px4Main.AUTO:
            return f"AUTO.{Px4AutoSub(self.sub).name}"
        return Px4Main(self.main).name

    def _enter(self, main: int, sub: int, why: str, hold_target=None) -> None:
        """Switch mode and start its behaviour (no checks: callers check)."""
        old = self.mode_name()
        self.main, self.sub = Px4Main(main), int(sub)
        self.manual_thrust_norm = self.thrust_curve_hover_norm()
        if self.main == Px4Main.OFFBOARD:
            self.set_nav(Nav.EXTERNAL)
        elif self.main in (Px4Main.POSCTL, Px4Main.ALTCTL) and self.armed and not self.has_rc():
            # no stick input: real PX4 v1.16 SIH kept POSCTL in its HEARTBEAT after an offboard
            # loss but descended (landed_state LANDING 0.4 s later, down at up to 1.7 m/s;
            # tests/fixtures/px4-1.16-offboard-loss-land.tlog)
            self.set_nav(Nav.LAND)
        elif self.main == Px4Main.ALTCTL:
            self.set_nav(Nav.ALT_HOLD)
        elif self.main in _MANUAL_MAINS:
            self.set_nav(Nav.MANUAL)
        elif (self.main, self.sub) == (Px4Main.AUTO, Px4AutoSub.TAKEOFF):
            self._begin_takeoff(self.params.get("MIS_TAKEOFF_ALT"))
        elif (self.main, self.sub) == (Px4Main.AUTO, Px4AutoSub.LAND):
            self.set_nav(Nav.LAND)
        elif (self.main, self.sub) == (Px4Main.AUTO, Px4AutoSub.RTL):
            self.set_nav(Nav.RETURN)
        else:
            self.set_nav(Nav.POS_HOLD, hold_target)
        self.event(f"mode {old} -> {self.mode_name()} ({why})")

    def has_rc(self) -> bool:
        """Manual control input exists: never here (no RC, no joystick, as the SITL runs), so
        Position and Altitude mode have no sticks to hold with."""
        return False

    def _begin_takeoff(self, height_m: float) -> None:
        if self.armed:
            self.start_takeoff(height_m)
        else:
            self.set_nav(Nav.POS_HOLD)  # takes off when armed (see arm handling)
        self._takeoff_height_m = float(height_m)

    def on_takeoff_complete(self) -> None:
        self._enter(Px4Main.AUTO, Px4AutoSub.LOITER, "takeoff complete", self._target_pos.copy())

    def set_mode(self, custom_mode: int) -> int:
        """SET_MODE body: ``custom_mode = main << 16 | sub << 24``; returns MAV_RESULT."""
        cm = int(custom_mode)
        return self._set_main_sub((cm >> 16) & 0xFF, (cm >> 24) & 0xFF)

    def _set_main_sub(self, main: float, sub: float) -> int:
        """DO_SET_MODE / SET_MODE body on (main, sub); returns MAV_RESULT."""
        try:
            main = Px4Main(int(main))
            sub = Px4AutoSub(int(sub)) if main == Px4Main.AUTO else 0
        except ValueError:
            return ml.MAV_RESULT_DENIED
        if main == Px4Main.AUTO and sub in (Px4AutoSub.NONE, Px4AutoSub.READY):
            sub = Px4AutoSub.LOITER
        if main == Px4Main.AUTO and sub == Px4AutoSub.MISSION:
            self.say(ml.MAV_SEVERITY_CRITICAL, "Mission rejected: no mission uploaded")
            return ml.MAV_RESULT_DENIED
        if (main, sub) in _NEEDS_POSITION and not self.ready():
            self.say(ml.MAV_SEVERITY_CRITICAL, "Switching denied: no valid position estimate")
            return ml.MAV_RESULT_TEMPORARILY_REJECTED
        if main == Px4Main.OFFBOARD and self.armed and not self.stream_fresh():
            self.say(ml.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
            return ml.MAV_RESULT_TEMPORARILY_REJECTED
        if (main, sub) != (self.main, self.sub):
            self._enter(main, sub, "command")
        return ml.MAV_RESULT_ACCEPTED

    # --- offboard stream ---------------------------------------------------------------------

    def _note_setpoint(self, sp: Setpoint) -> None:
        loss_t = self.params.get("COM_OF_LOSS_T")
        if self._last_sp_s is None or sp.t_s - self._last_sp_s > loss_t:
            self._stream_start_s = sp.t_s
        self._last_sp_s = sp.t_s
        self.setpoint = sp

    def stream_fresh(self) -> bool:
        return (self._last_sp_s is not None
                and self.t_s - self._last_sp_s <= self.params.get("COM_OF_LOSS_T"))

    def stream_duration_s(self) -> float:
        if not self.stream_fresh() or self._stream_start_s is None:
            return 0.0
        return self.t_s - self._stream_start_s

    def handle_attitude_target(self, msg: object, t_s: float) -> str:
        """SET_ATTITUDE_TARGET; returns 'ok' or why it was ignored (for the counters)."""
        f = spd.read_attitude_target(msg)
        if f is None:
            return "non_finite"
        if f.attitude_ignored and f.rate_bits == spd.ATT_RATES_IGNORE:
            return "nothing_to_track"
        if f.throttle_ignored:
            thrust = self.setpoint.thrust_norm if self.setpoint is not None else 0.0
        elif f.type_mask & spd.ATT_THRUST_BODY_SET:
            thrust = -f.thrust_body[2]
        else:
            thrust = f.thrust
        thrust = float(np.clip(thrust, 0.0, 1.0))
        try:
            sp = spd.attitude_setpoint(f, t_s, thrust, use_rates=f.attitude_ignored)
        except ValueError:
            return "zero_quaternion"
        self._note_setpoint(sp)
        return "ok"

    def handle_position_target(self, msg: object, t_s: float) -> str:
        """SET_POSITION_TARGET_LOCAL_NED as mavlink_receiver.cpp reads it: LOCAL_NED axis by
        axis (an ignored axis is NaN: not controlled), BODY_NED velocity/acceleration only (not
        emulated here: ignored), any other frame refused with a critical STATUSTEXT, as are
        FORCE with an acceleration and a target with nothing set."""
        f = spd.read_position_target(msg)
        if f.frame != spd.MAV_FRAME_LOCAL_NED:
            if f.frame == spd.MAV_FRAME_BODY_NED:
                return "body_frame_not_emulated"
            self.say(ml.MAV_SEVERITY_CRITICAL,
                     f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {f.frame} unsupported")
            return "unsupported_frame"
        if f.force and (f.type_mask & spd.POS_IGNORE_ACCELERATION) != spd.POS_IGNORE_ACCELERATION:
            self.say(ml.MAV_SEVERITY_CRITICAL, "SET_POSITION_TARGET_LOCAL_NED force not supported")
            return "force_not_supported"
        sp = spd.position_setpoint(f, t_s, float(self.st.euler_rad[2]), per_axis=True)
        if sp is None:
            self.say(ml.MAV_SEVERITY_CRITICAL, "SET_POSITION_TARGET_LOCAL_NED invalid")
            return "unusable_position_target"
        self._note_setpoint(sp)
        return "ok"

    def position_gains(self) -> PositionGains:
        """mc_pos_control's gains (MPC_*_P, MPC_*_VEL_*_ACC), as the parameters now are."""
        g = self.params.get
        return PositionGains(g("MPC_XY_P"), g("MPC_Z_P"), g("MPC_XY_VEL_P_ACC"),
                             g("MPC_XY_VEL_I_ACC"), g("MPC_XY_VEL_D_ACC"), g("MPC_Z_VEL_P_ACC"),
                             g("MPC_Z_VEL_I_ACC"), g("MPC_Z_VEL_D_ACC"))

    def external_command(self, sp: Setpoint, dt_s: float) -> None:
        if sp.kind is SetpointKind.POSITION:
            spd.command_position_setpoint(self.sim, sp, self.st)
            return
        thrust_n = self.thrust_norm_to_n(sp.thrust_norm)
        self.last_thrust_norm_cmd = sp.thrust_norm
        if sp.kind is SetpointKind.RATES:
            self.sim.command_body_rates(sp.rates_flu_rad_s, thrust_n)
        else:
            self.command_external_attitude(sp, thrust_n)

    def check_failsafes(self, t_s: float) -> None:
        self.t_s = t_s
        self._check_geofence()
        self._run_delayed_action()
        if not (self.armed and self.main == Px4Main.OFFBOARD):
            return
        loss_t = self.params.get("COM_OF_LOSS_T")
        last = self._last_sp_s if self._last_sp_s is not None else self.armed_at_s
        if t_s - last <= loss_t:
            return
        action = self.params.get_int("COM_OBL_RC_ACT")
        self.say(ml.MAV_SEVERITY_WARNING,
                 f"Offboard lost: sp {last * 1e3:.0f} ms fs {t_s * 1e3:.0f} ms")
        self.event(f"offboard loss failsafe: last setpoint {last:.3f} s, action {action}")
        self.setpoint = None
        if action == 6:
            self.say(ml.MAV_SEVERITY_EMERGENCY, "Failsafe: flight termination")
            self.disarm("termination")
            self._enter(Px4Main.AUTO, Px4AutoSub.LOITER, "failsafe termination")
        elif action == 7:
            self.disarm("offboard loss")
            self._enter(Px4Main.POSCTL, 0, "failsafe disarm")
        else:
            main, sub = _OBL_ACTIONS[action]
            if (main, sub) in _NEEDS_POSITION and not self.ready():
                main, sub = Px4Main.AUTO, Px4AutoSub.LAND
            self._enter(main, sub, "failsafe offboard loss")

    def _run_delayed_action(self) -> None:
        """The failsafe's own action once its Hold delay is over, unless someone changed the
        mode (or disarmed) meanwhile."""
        if self._delayed_action is None:
            return
        due, main, sub = self._delayed_action
        if not self.armed or (self.main, self.sub) != (Px4Main.AUTO, Px4AutoSub.LOITER):
            self._delayed_action = None
        elif self.t_s >= due:
            self._delayed_action = None
            self._enter(main, sub, "failsafe action after the hold delay")

    def _check_geofence(self) -> None:
        """PX4's geofence (GF_MAX_HOR_DIST / GF_MAX_VER_DIST from home, GF_ACTION), checked in
        flight in any mode: a breach is the autopilot's failsafe, announced as an event (no
        STATUSTEXT, as PX4 1.16 does)."""
        if not self.armed or self.landed():
            self._fence_breached = False
            return
        hor, ver = self.params.get("GF_MAX_HOR_DIST"), self.params.get("GF_MAX_VER_DIST")
        pos = self.sim.state().pos_enu_m
        outside = ((ver > 0.0 and float(pos[2]) >= ver)
                   or (hor > 0.0 and float(np.hypot(pos[0], pos[1])) >= hor))
        if not outside or self._fence_breached:
            self._fence_breached = outside and self._fence_breached
            return
        self._fence_breached = True
        action = self.params.get_int("GF_ACTION")
        self.event(f"geofence breach at height {float(pos[2]):.2f} m, action {action}")
        if action == 4:
            self.disarm("geofence termination")
            self._enter(Px4Main.AUTO, Px4AutoSub.LOITER, "failsafe termination")
        elif action in _GF_ACTIONS:
            main, sub = _GF_ACTIONS[action]
            delay = self.params.get("COM_FAIL_ACT_T")
            hold = (Px4Main.AUTO, Px4AutoSub.LOITER)
            if delay > 0.1 and (main, sub) != hold:
                # PX4's failsafe framework (failsafe/framework.cpp): Hold for COM_FAIL_ACT_T
                # first, the action after it (seen on real SITL: AUTO.LOITER, then AUTO.RTL)
                self._delayed_action = (self.t_s + delay, main, sub)
                main, sub = hold
            if (main, sub) != (self.main, self.sub):
                self._enter(main, sub, "failsafe geofence")

    # --- arming ------------------------------------------------------------------------------

    def arm_refusal(self) -> int | None:
        if self.main == Px4Main.OFFBOARD and self.stream_duration_s() < OFFBOARD_STREAM_MIN_S:
            return ml.MAV_RESULT_TEMPORARILY_REJECTED  # as recorded: no STATUSTEXT
        if not self.ready():
            self.say(ml.MAV_SEVERITY_CRITICAL, "Arming denied: no valid position estimate")
            return ml.MAV_RESULT_TEMPORARILY_REJECTED
        if (self.main, self.sub) in {(Px4Main.AUTO, Px4AutoSub.LAND),
                                     (Px4Main.AUTO, Px4AutoSub.RTL)}:
            self.say(ml.MAV_SEVERITY_CRITICAL, "Arming denied: not in an armable mode")
            return ml.MAV_RESULT_TEMPORARILY_REJECTED
        return None

    def on_armed(self) -> None:
        if (self.main, self.sub) == (Px4Main.AUTO, Px4AutoSub.TAKEOFF):
            self.start_takeoff(self._takeoff_height_m)
        else:
            self._enter(self.main, self.sub, "armed")

    def prearm_disarm_delay_s(self) -> float:
        return self.params.get("COM_DISARM_PRFLT")

    def land_disarm_delay_s(self) -> float:
        return self.params.get("COM_DISARM_LAND")

    def climb_speed_m_s(self) -> float:
        return self.params.get("MPC_TKO_SPEED")

    def land_speed_m_s(self) -> float:
        """PX4's landing speed: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below
        MPC_LAND_ALT2, linear in between (mc_pos_control; real SIH descended at 1.5 m/s from
        16 m, tests/fixtures/px4-1.16-offboard-loss-land.tlog)."""
        slow, fast = self.params.get("MPC_LAND_SPEED"), self.params.get("MPC_Z_V_AUTO_DN")
        alt1, alt2 = self.params.get("MPC_LAND_ALT1"), self.params.get("MPC_LAND_ALT2")
        h = float(self.st.pos_enu_m[2])
        if h >= alt1 or alt1 <= alt2:
            return fast if h >= alt1 else slow
        if h <= alt2:
            return slow
        return slow + (fast - slow) * (h - alt2) / (alt1 - alt2)

    def cruise_speed_m_s(self) -> float:
        return self.params.get("MPC_XY_CRUISE")

    def return_height_m(self) -> float:
        return self.params.get("RTL_RETURN_ALT")

    # --- commands ----------------------------------------------------------------------------

    def handle_command(self, command: int, p: tuple[float, ...], home_alt_amsl_m: float) -> list[int]:
        """Flight commands; returns one MAV_RESULT per COMMAND_ACK to send (DO_SET_MODE: two)."""
        if command == ml.MAV_CMD_DO_SET_MODE:
            if not int(command_param(p[0])) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return [ml.MAV_RESULT_DENIED] * MODE_ACK_COPIES
            return [self._set_main_sub(command_param(p[1]), command_param(p[2]))] * MODE_ACK_COPIES
        if command == ml.MAV_CMD_COMPONENT_ARM_DISARM:
            return [self.arm_disarm_command(p)]
        if command == ml.MAV_CMD_NAV_TAKEOFF:
            return [self._takeoff_command(p[6], home_alt_amsl_m)]
        if command == ml.MAV_CMD_NAV_LAND:
            return [self._set_main_sub(Px4Main.AUTO, Px4AutoSub.LAND)]
        if command == ml.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return [self._set_main_sub(Px4Main.AUTO, Px4AutoSub.RTL)]
        if command == ml.MAV_CMD_DO_FLIGHTTERMINATION:
            if command_param(p[0]) >= 0.5:
                self.say(ml.MAV_SEVERITY_EMERGENCY, "Flight termination active")
                self.disarm("termination")
            return [ml.MAV_RESULT_ACCEPTED]
        if command == ml.MAV_CMD_DO_GRIPPER:   # the payload_deliverer module, when enabled
            return [self.gripper_command(p, self.params.get_int("PD_GRIPPER_EN") == 1,
                                         ml.MAV_RESULT_UNSUPPORTED)]
        return [ml.MAV_RESULT_UNSUPPORTED]   # DO_SET_SERVO too: PX4 has DO_SET_ACTUATOR

    def _takeoff_command(self, alt_amsl_m: float, home_alt_amsl_m: float) -> int:
        if not self.ready():
            self.say(ml.MAV_SEVERITY_CRITICAL, "Takeoff denied: no valid position estimate")
            return ml.MAV_RESULT_TEMPORARILY_REJECTED
        height = self.params.get("MIS_TAKEOFF_ALT")
        if math.isfinite(alt_amsl_m) and abs(alt_amsl_m) < 1e6:  # given: AMSL altitude
            height = max(alt_amsl_m - home_alt_amsl_m, 0.5)
        self.main, self.sub = Px4Main.AUTO, Px4AutoSub.TAKEOFF
        self._begin_takeoff(height)
        self.event(f"mode -> AUTO.TAKEOFF to {height:.2f} m")
        return ml.MAV_RESULT_ACCEPTED

