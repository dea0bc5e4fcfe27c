"""What the session, the pilot and their callers exchange: command levels, the setpoint sent each
cycle (`AttitudeTarget`), the `Pilot` protocol and its output, the session's options, phases,
exit reasons (with the mode each hands the vehicle back in) and result."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol

from asmc_offboard.flight.ownership import Takeover
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import AutopilotKind, FlightMode


class Phase(enum.Enum):
    IDLE = "idle"
    PREFLIGHT = "preflight"
    STREAMING = "streaming"
    ENGAGING = "engaging"
    ARMING = "arming"
    FLYING = "flying"
    HANDING_BACK = "handing_back"
    DONE = "done"



class ExitReason(enum.Enum):
    FINISHED = "finished"
    INTERRUPTED = "interrupted"  # Ctrl-C / SIGTERM
    SAFETY_BREACH = "safety_breach"
    STALE_TELEMETRY = "stale_telemetry"  # heartbeat still fresh, position/attitude not
    LINK_LOST = "link_lost"  # nothing at all from the vehicle
    ERROR = "error"  # an exception in the flight code or a rejected command
    # someone else took the vehicle (flight/ownership.py): an operator's or an RC pilot's mode,
    # an autopilot failsafe, or a disarm the session did not ask for; nothing is handed back
    OPERATOR_TAKEOVER = "operator_takeover"  # the mode changed
    VEHICLE_DISARMED = "vehicle_disarmed"  # disarmed (kill switch, crash or landing detector)
    # a mission action was refused or unanswered and the mission says on_refused: hold
    ACTION_REFUSED = "action_refused"


class CommandLevel(enum.Enum):
    ATTITUDE = "attitude"  # quaternion + thrust (the autopilot's attitude loop)
    RATES = "rates"  # body rates + thrust (the autopilot's rate loop)


# What the vehicle is handed back in, by exit reason. After a link loss the request is sent
# best-effort (it may never arrive); the autopilot's own offboard-loss failsafe is the backstop.
# A takeover hands nothing back: the vehicle already has an owner (TAKEN_OVER).
TAKEN_OVER = frozenset({ExitReason.OPERATOR_TAKEOVER, ExitReason.VEHICLE_DISARMED})
HANDBACK: dict[ExitReason, FlightMode] = {
    ExitReason.FINISHED: FlightMode.LAND,
    ExitReason.INTERRUPTED: FlightMode.LAND,
    ExitReason.SAFETY_BREACH: FlightMode.HOLD,
    ExitReason.STALE_TELEMETRY: FlightMode.HOLD,
    ExitReason.LINK_LOST: FlightMode.LAND,
    ExitReason.ERROR: FlightMode.LAND,
    ExitReason.ACTION_REFUSED: FlightMode.HOLD,
}


@dataclass(frozen=True)
class AttitudeTarget:
    """One SET_ATTITUDE_TARGET: attitude (w, x, y, z of FLU in ENU) or FLU body rates, + thrust."""

    level: CommandLevel
    thrust_norm: float
    q_enu_flu: tuple[float, float, float, float] | None = None
    rates_flu_rad_s: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        rates = self.level is CommandLevel.RATES
        if (self.rates_flu_rad_s if rates else self.q_enu_flu) is None:
            field_name = "rates_flu_rad_s" if rates else "q_enu_flu"
            raise ValueError(f"a {self.level.value} setpoint needs its {field_name}")


@dataclass(frozen=True)
class PositionTarget:
    """One SET_POSITION_TARGET_LOCAL_NED for the autopilot's own position controller (``fly
    --controller autopilot``): position [m], velocity [m/s] and acceleration [m/s²] in world
    ENU, relative to the autopilot's local origin (LOCAL_POSITION_NED's), and yaw [rad, ENU]."""

    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc_enu_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0

    @property
    def thrust_norm(self) -> float:
        """No thrust is commanded (the autopilot's controller chooses it): NaN, for the status
        line and the log, which show an AttitudeTarget's thrust here."""
        return math.nan


Setpoint = AttitudeTarget | PositionTarget


@dataclass(frozen=True)
class PilotOutput:
    """What the pilot returns each cycle: the setpoint and how the flight stands."""

    setpoint: AttitudeTarget | PositionTarget
    finished: bool = False
    breach: str | None = None  # a safety-limit message: ends offboard into hold
    pos_err_m: float = math.nan  # for the status line
    land_handover: bool = False  # the land segment reached its handover altitude
    # where the mission stands, for the status line: mission time from arming [s], the segment
    # flown (index from 0, of segment_count, its kind's name) and the mission time left [s]
    mission_time_s: float = math.nan
    segment_index: int = -1
    segment_count: int = 0
    segment_kind: str = ""
    time_left_s: float = math.nan


class Pilot(Protocol):
    """The controller the session flies: one call per fresh telemetry sample. Everything the
    session and `fly_mission` ask of a pilot is declared here (STYLE 16)."""

    def wanted_params(self, autopilot: AutopilotKind) -> tuple[str, ...]:
        """Autopilot parameters the pilot wants read in preflight (handed to `configure`)."""

    def configure(self, params: dict[str, float], autopilot: AutopilotKind | None = None) -> None:
        """Called once before `begin`, with the parameters of `wanted_params` that answered."""

    def begin(self, tel: Telemetry, hover_thrust_norm: float) -> None:
        """Called once when armed, with the sample that defines the mission origin."""

    def step(self, tel: Telemetry, link_age_s: float) -> PilotOutput:
        """Compute this cycle's setpoint from the sample (dt from its time_boot_s)."""


@dataclass(frozen=True)
class SessionOptions:
    """Timing and behaviour of a session. The timing comes from configs/offboard.yaml (settings.py
    reads every one of these without a default: the file is the one place they are set); the last
    five are chosen per flight by the pilot (level, parameters, rate floor) and default to off."""

    telemetry_rate_hz: float
    # streams this link does not need, turned off to save the companion's CPU (the autopilot's
    # other links, e.g. a GCS's, keep their own rates); best-effort
    streams_off: tuple[str, ...]
    # ODOMETRY is asked for at this rate for its reset_counter (PX4: EKF2's resets), so that the
    # plausibility gate takes a reported reset as one; 0: not asked for
    estimator_reset_rate_hz: float
    stream_before_s: float  # vehicle time of idle setpoints before asking for the mode
    ready_timeout_s: float  # wall time to wait for the first position + attitude sample
    stale_after_s: float  # wall time without a fresh sample that ends the flight
    command_timeout_s: float
    arm_timeout_s: float  # wall time to keep retrying a temporarily rejected arm
    land_timeout_s: float  # wall time to wait for disarm after handing back into LAND
    idle_thrust_norm: float
    lost_link_mode_timeout_s: float  # wall time the hand-back's mode request waits after a loss
    arm_retry_period_s: float  # wall time between arm requests while temporarily rejected
    stale_resend_period_s: float  # wall time between re-sends of the last setpoint, no sample
    level: CommandLevel = CommandLevel.ATTITUDE
    set_guid_options: bool = False  # ArduPilot: allowed to set GUID_OPTIONS bit 3 ourselves
    # autopilot parameters the pilot models the autopilot's loops with (read in preflight,
    # best-effort: one that cannot be read is a note and the pilot falls back to its default)
    pilot_params: tuple[str, ...] = ()
    status_period_s: float = 0.5  # wall time between status lines; <= 0 disables them
    # the sample rate measured while streaming before arming (vehicle clock) must reach this, or
    # the session refuses to arm (LinkTooSlow); 0 disables the check (offboard.min_control_rate_hz)
    min_telemetry_rate_hz: float = 0.0
    # fly a vehicle that is already armed (someone flies it): without this the session refuses
    # (VehicleAlreadyArmed); with it, it takes it over where it is (--take-over-armed)
    take_over_armed: bool = False
    # the pilot sends position targets (fly --controller autopilot): the streams before arming
    # and at the hand-back hold a position instead of an attitude, ArduPilot's GUID_OPTIONS is
    # not needed, and a landed ArduPilot is sent MAV_CMD_NAV_TAKEOFF to this height [m] first
    position_targets: bool = False
    takeoff_height_m: float = 1.0
    # SERVO_OUTPUT_RAW is asked for at this rate in preflight, best-effort (flight.csv's
    # motor_out_mean); 0: not asked for
    motor_output_rate_hz: float = 0.0


@dataclass
class SessionResult:
    """How a session ended (mutable while it runs; read after the ``async with``)."""

    reason: ExitReason | None = None
    detail: str = ""
    handback_mode: FlightMode | None = None
    handback_ok: bool = False
    cycles: int = 0
    detect_latency_s: float = math.nan  # link loss: wall time from last sample to detection
    phases: list[Phase] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # non-fatal problems (stream stop, hand-back)
    streams_kept: list[str] = field(default_factory=list)  # streams_off the autopilot declined
    takeover: Takeover | None = None  # who took the vehicle, when (flight/ownership.py)
