"""The autopilot logic shared by both personalities, and the interface each one defines: arming
and its requests, the mode and command handlers, the failsafes, on top of
`asmc_offboard.sim.vehicle_sim.VehicleSim` (the physics and inner loops) and of the vehicle's own
flight behaviours (`sitl_mock.behaviours`).

Each autopilot tick (default 2 ms of simulated time) the personality first checks its failsafes,
then `FlightBehaviours.update` turns the current `Nav` behaviour into one held command for the
sim. Everything here runs on simulated time ``t_s``; no clocks, no sockets. ENU world, FLU body.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from asmc_offboard.config import VehicleParams
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import PositionGains, VehicleSim, VehicleState
from sitl_mock.behaviours import FlightBehaviours, Nav, Setpoint
from sitl_mock.behaviours import SetpointKind as SetpointKind  # re-exported
from sitl_mock.disturbances import UNDISTURBED, Disturbances
from sitl_mock.params import ParamTable
from sitl_mock.protocol import mavlink as ml

FORCE_MAGIC = 21196.0  # COMPONENT_ARM_DISARM param2 that forces the arm or disarm


def command_param(v: float) -> float:
    """A COMMAND_LONG/INT parameter as a number: NaN (MAVSDK's 'unset') and ±inf read as 0."""
    return float(v) if math.isfinite(v) else 0.0


@dataclass(frozen=True)
class AutopilotEvent:
    """Something the log and the tests want to see: arming, mode changes, failsafes."""

    t_s: float
    text: str


class AutopilotCore(FlightBehaviours):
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
    #: SERVO_OUTPUT_RAW of a disarmed motor [us] (PX4 SITL's pwm_out_sim 900, Copter MOT_PWM_MIN)
    disarmed_pwm_us: ClassVar[int]
    #: (MAV_RESULT, STATUSTEXT) of a disarm refused because the vehicle is flying
    disarm_in_air_refusal: ClassVar[tuple[int, str]]
    #: the simulator's parameter-driven disturbances (sitl_mock/disturbances.py)
    disturbance_model: ClassVar[type[Disturbances]] = Disturbances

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
        self.disturbances = self.disturbance_model(params, vehicle)
        self._plant_input = UNDISTURBED   # what the sim holds (VehicleSim.set_disturbance)
        self.gripper_state: str | None = None   # the last DO_GRIPPER accepted: release / grab
        self.servo_pwm_us: dict[int, int] = {}   # the last DO_SET_SERVO accepted per channel

    def tick(self, tick_s: float) -> None:
        """One autopilot tick at the simulated time: the failsafes, then the held command over
        ``tick_s`` of physics; afterwards ``t_s`` and ``st`` are the new time's. What
        `MockVehicle` runs every tick, and what in-process tests drive."""
        t = self.sim.t_s
        self.t_s = t
        self.check_failsafes(t)
        sp = self.setpoint
        # a companion's position target flies on the autopilot's own gains (its parameters);
        # the vehicle's other behaviours on the controller config's cascade
        flying_target = (self.nav is Nav.EXTERNAL and sp is not None
                         and sp.kind is SetpointKind.POSITION)
        self.sim.set_position_gains(self.position_gains() if flying_target else None)
        self.update(t, tick_s)
        self._apply_disturbances(t, tick_s)
        self.sim.advance(tick_s)
        self.t_s = self.sim.t_s
        self.st = self.sim.state()

    def _apply_disturbances(self, t_s: float, tick_s: float) -> None:
        """The disturbance parameters as they are now, on the plant for this tick."""
        plant = self.disturbances.update(t_s, tick_s, lambda: self.sim.state(noisy=False))
        if plant != self._plant_input:   # held by the sim until changed
            self.sim.set_disturbance(plant.mass_scale, plant.acc_enu_m_s2, plant.ang_acc_rad_s2)
            self._plant_input = plant
        for text in self.disturbances.events:
            self.event(text)
        self.disturbances.events.clear()

    # --- payload commands (MAV_CMD_DO_GRIPPER, MAV_CMD_DO_SET_SERVO) -----------------------------

    def gripper_command(self, p: tuple[float, ...], enabled: bool, refusal: int) -> int:
        """DO_GRIPPER (param1 instance, param2 0 release / 1 grab): ``refusal`` when the
        vehicle has no gripper enabled."""
        if not enabled:
            self.event("gripper command refused: no gripper enabled")
            return refusal
        action = round(command_param(p[1]))
        if action not in (0, 1):
            return ml.MAV_RESULT_DENIED
        self.gripper_state = "release" if action == 0 else "grab"
        self.event(f"gripper {int(command_param(p[0]))} {self.gripper_state}")
        return ml.MAV_RESULT_ACCEPTED

    def servo_command(self, p: tuple[float, ...], motor_channels: int) -> int:
        """DO_SET_SERVO (param1 channel, param2 PWM us): FAILED for a motor's channel."""
        channel, pwm = round(command_param(p[0])), round(command_param(p[1]))
        if not 1 <= channel <= 32 or channel <= motor_channels or not 500 <= pwm <= 2500:
            self.event(f"servo {channel} pwm {pwm} refused")
            return ml.MAV_RESULT_FAILED
        self.servo_pwm_us[channel] = pwm
        self.event(f"servo {channel} pwm {pwm}")
        return ml.MAV_RESULT_ACCEPTED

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

    def motor_outputs_norm(self) -> tuple[float, float, float, float]:
        """The four motor outputs 0..1 (SERVO_OUTPUT_RAW): each rotor's thrust b Ω² on the same
        thrust curve as the collective (four rotors carrying m0 g read the hover thrust); 0
        when disarmed (the outputs at their disarmed minimum)."""
        if not self.armed:
            return (0.0, 0.0, 0.0, 0.0)
        b = self.vehicle.thrust_coeff
        return tuple(float(np.clip(self.thrust_n_to_norm(4.0 * b * float(w) ** 2), 0.0, 1.0))
                     for w in self.st.rotor_speed_rad_s[:4])  # type: ignore[return-value]

    def position_gains(self) -> PositionGains | None:
        """The gains of the autopilot's position controller for a companion's position target
        (`PositionGains`, from the personality's parameters); None: the vehicle config's."""
        return None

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
