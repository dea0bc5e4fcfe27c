"""The one link interface between the offboard controller and an autopilot (docs/architecture.md).

Use::

    link = await Link.connect("udpin:127.0.0.1:14540", timeout_s=10.0)
    try:
        await link.request_telemetry(rate_hz=50.0)
        hover = await link.get_param("MPC_THR_HOVER")
        tel = await link.next_telemetry(timeout_s=0.5)      # telemetry-driven control loop
        await link.send_attitude_target(q_enu_flu, thrust_norm=0.5)
    finally:
        await link.close()

or ``async with await Link.connect(...) as link:``.

Everything the caller sees is in the package's inside frames (world ENU, body FLU, SI units,
rad); conversion to the wire's NED/FRD happens in `asmc_offboard.frames`, called only by the
backends. Backends are chosen from the connection URL by the explicit table `BACKENDS`
(never an environment variable):

=================================  ==========  =========================================
URL                                backend     meaning
=================================  ==========  =========================================
``udpin:0.0.0.0:14540``            pymavlink   listen on UDP (PX4 SITL's offboard port)
``udpout:HOST:PORT``               pymavlink   send to HOST:PORT, learn the reply address
``udp:HOST:PORT``                  pymavlink   alias of udpin
``tcp:HOST:PORT``                  pymavlink   connect to a TCP server (ArduPilot SITL 5760)
``tcpin:HOST:PORT``                pymavlink   accept one TCP client
``/dev/ttyACM0,921600``, ``COM3``  pymavlink   serial device, optional ``,BAUD``
``pymavlink+<any of the above>``   pymavlink   explicit
``mavsdk+udpin://HOST:PORT``       mavsdk      MAVSDK-Python (``pip install asmc-offboard[mavsdk]``)
``mavsdk+tcp://HOST:PORT``, ...    mavsdk      any MAVSDK connection URL after ``mavsdk+``
=================================  ==========  =========================================

The grammar and its one parser are in `asmc_offboard.link.urls` (`parse_url`, `ConnectionUrl`).
MAVSDK-style URLs without ``mavsdk+`` are translated to the pymavlink form (`MAVSDK_SCHEMES`):
``udp://:14540`` and ``udpin://0.0.0.0:14540`` -> ``udpin:0.0.0.0:14540``, ``tcp://H:P`` and
``tcpout://H:P`` -> ``tcp:H:P``, ``serial:///dev/ttyACM0:57600`` -> ``/dev/ttyACM0,57600``.
A serial device that does not exist, or a backend whose package is not installed, raises
`LinkUnavailable` at once (no retry can help).
"""

from __future__ import annotations

import abc
import importlib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING

from asmc_offboard.errors import LinkUnavailable as LinkUnavailable  # re-exported
from asmc_offboard.errors import SetpointUnsupported
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState
from asmc_offboard.link.urls import parse_url
from asmc_offboard.link.urls import resolve_url as resolve_url  # re-exported

if TYPE_CHECKING:
    from asmc_offboard.link.signing import SigningConfig

DEFAULT_URL = "udpin:0.0.0.0:14540"
DEFAULT_CONNECT_TIMEOUT_S = 10.0
DEFAULT_COMMAND_TIMEOUT_S = 3.0
COMPANION_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER (docs/mavlink.md)
COMPANION_HEARTBEAT_PERIOD_S = 1.0
MOTOR_COUNT = 4  # the vehicle model is a quadrotor (docs/model.md): SERVO_OUTPUT_RAW 1..4
MOTOR_OUTPUT_STALE_S = 1.0  # a SERVO_OUTPUT_RAW older than this (wall time) is not reported
MOTOR_OUTPUT_RATE_HZ = 20.0  # asked for with the telemetry (best-effort)

# backend name -> module defining `open_link(url, **options) -> Link` (awaitable)
BACKENDS: dict[str, str] = {
    "pymavlink": "asmc_offboard.link.pymavlink_backend",
    "mavsdk": "asmc_offboard.link.mavsdk_backend",
}


def check_serial_device(url: str) -> None:
    """A serial URL (``/dev/X[,BAUD]``, pymavlink's form) naming a device that does not exist:
    LinkUnavailable."""
    device = parse_url(url, "pymavlink").device
    if device is not None and device.startswith("/dev/") and not os.path.exists(device):
        raise LinkUnavailable(
            f"serial device {device} does not exist: is the autopilot plugged in and powered? "
            "(ls /dev/ttyACM* /dev/ttyUSB* /dev/serial/by-id/)")


Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Telemetry:
    """One vehicle state sample in the inside frames, built from a position + attitude pair.

    Times: ``time_boot_s`` is the vehicle's clock (the later of the two messages'
    ``time_boot_ms`` / 1000) — use differences of it for the controller dt, so the same code
    runs at any simulator speed-up. ``received_monotonic_s`` is this computer's
    ``time.monotonic()`` when the later message arrived — use it for staleness.
    """

    time_boot_s: float
    pos_time_boot_s: float
    att_time_boot_s: float
    received_monotonic_s: float
    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    quat_enu_flu: Quat  # (w, x, y, z), R(q) maps FLU vectors into ENU
    euler_rad: Vec3  # (roll, pitch, yaw) of FLU in ENU, Z-Y-X
    body_rates_flu_rad_s: Vec3
    armed: bool
    mode: FlightMode
    custom_mode: int  # HEARTBEAT.custom_mode as sent, in the autopilot's encoding
    landed_state: LandedState
    sample_index: int  # 1, 2, ... per link, increases with each new pair
    # the mean of the motor outputs of the newest SERVO_OUTPUT_RAW (its first MOTOR_COUNT
    # channels, 1000..2000 us as 0..1), NaN when none arrived within MOTOR_OUTPUT_STALE_S
    motor_out_mean: float = math.nan

    @property
    def yaw_rad(self) -> float:
        """Yaw of the body x axis from east, anticlockwise (ENU), rad."""
        return self.euler_rad[2]


@dataclass(frozen=True)
class VehicleState:
    """What one HEARTBEAT of the autopilot says about who flies it: its mode and armed flag.

    ``received_monotonic_s`` is this computer's time.monotonic() at its arrival; ``index``
    counts the autopilot's heartbeats on this link (1, 2, ...)."""

    mode: FlightMode
    custom_mode: int  # HEARTBEAT.custom_mode as sent, in the autopilot's encoding
    armed: bool
    received_monotonic_s: float
    index: int


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT of the autopilot (severity: MAV_SEVERITY, 0 emergency .. 7 debug)."""

    severity: int
    text: str
    received_monotonic_s: float


# called in the event loop's thread for every HEARTBEAT of the autopilot, as it is handled
VehicleStateListener = Callable[[VehicleState], None]


@dataclass(frozen=True)
class LinkStats:
    """Link health counters; ages are seconds of time.monotonic() (inf if never received).

    A counter a backend cannot observe is -1 (MAVSDK does not expose rx_bad / rx_lost).
    """

    rx_messages: int  # valid MAVLink messages received
    rx_bad: int  # garbage / CRC failures / unparsable bytes dropped (BAD_DATA)
    rx_lost: int  # messages missing according to sequence-number gaps
    tx_messages: int
    rx_rate_hz: float  # valid messages per second over the last ~1 s
    heartbeat_age_s: float  # since the vehicle's last HEARTBEAT
    telemetry_age_s: float  # since the last complete Telemetry sample
    telemetry_samples: int
    rx_rejected: int = 0  # signing on: unsigned, wrongly signed or replayed packets dropped
    rx_spoofed: int = 0  # UDP: datagrams from another address than the pinned one (unparsed);
    # tcpin: the autopilot's ids from another host
    rx_implausible: int = 0  # position/attitude samples the plausibility gate dropped
    rx_implausible_armed: int = 0  # of them while armed (ground ones may be estimator resets)
    last_implausible: str = ""  # why the gate dropped the last one
    signed: bool = False  # this link signs what it sends and checks what it receives
    setpoints_withheld: int = 0  # setpoints dropped because the link relinquished the vehicle
    rx_overflow: int = 0  # parsed messages dropped because the event loop fell behind
    io_errors: int = 0  # file errors (tlog, signing timestamp) reported, never raised
    rx_interleaved: int = 0  # packets numbered apart from their sender's sequence (a forger)
    estimator_resets: int = 0  # resets the autopilot reported (PX4 ODOMETRY.reset_counter)
    # samples dropped as jumps before the reset report that explains them came (not counted in
    # rx_implausible; never flown on)
    rx_reset_explained: int = 0
    vehicle_reboots: int = 0  # times the vehicle's clock started again (it rebooted)
    last_reboot: str = ""  # how the last one showed ("its clock went back from X s to Y s")
    # the one address the autopilot is believed from ("host:port" on UDP, the host on tcpin);
    # None: not pinned (yet), or a backend that does not pin (MAVSDK)
    pinned_address: str | None = None
    # UDP re-pinning (link/repin.py, docs/security.md); -1: a backend that does not pin (MAVSDK)
    repins: int = 0  # times the pinned address was re-learned (the autopilot moved)
    repin_conflicts: int = 0  # re-pins refused: two addresses claimed the autopilot
    repin_parsed: int = 0  # datagrams from other addresses parsed as evidence (pinned silent)
    repin_history: tuple[str, ...] = ()  # the last few re-pins, "OLD -> NEW", oldest first


def gate_note(stats: LinkStats) -> str:
    """'' or ' (the plausibility gate dropped N samples; the last: why)', for an error that a
    telemetry gap ends: the gap may be the gate's."""
    if stats.rx_implausible <= 0:
        return ""
    return (f" (the plausibility gate dropped {stats.rx_implausible} samples; the last: "
            f"{stats.last_implausible})")


@dataclass(frozen=True)
class CommandAck:
    """A COMMAND_ACK from the vehicle (result is MAV_RESULT; name e.g. 'MAV_RESULT_ACCEPTED')."""

    command: int
    result: int
    result_name: str


class Link(abc.ABC):
    """Async link to one autopilot. Construct only through `Link.connect` (no I/O in __init__).

    Every waiting method takes ``timeout_s`` and raises `LinkTimeout` when it expires;
    commands answered with a result other than ACCEPTED raise `CommandRejected` carrying
    ``.command``, ``.result`` and ``.result_name``. Duplicate acks are tolerated.
    """

    url: str
    autopilot: AutopilotKind
    target_system: int
    target_component: int

    @staticmethod
    async def connect(
        url: str = DEFAULT_URL,
        *,
        timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
        autopilot: AutopilotKind | str | None = None,
        backend: str | None = None,
        tlog_path: str | None = None,
        healthy: bool = True,
        **options: object,
    ) -> Link:
        """Open the link, wait for the vehicle's HEARTBEAT and detect the autopilot.

        ``autopilot`` (if given) is checked against the HEARTBEAT; a mismatch raises
        ValueError. ``tlog_path`` records the raw stream in both directions (pymavlink's .tlog
        format). ``healthy`` is the initial companion-health flag: the companion HEARTBEAT
        (1 Hz, MAV_TYPE_ONBOARD_CONTROLLER, component 191) is sent only while it is True.
        Raises LinkTimeout if no autopilot HEARTBEAT arrives within ``timeout_s``.
        """
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be a positive number of seconds, got {timeout_s!r}")
        parsed = parse_url(url, backend)
        name, inner = parsed.backend, parsed.url
        expected = AutopilotKind.parse(autopilot) if autopilot is not None else None
        if name == "pymavlink":
            check_serial_device(inner)
        try:
            module = importlib.import_module(BACKENDS[name])
        except ImportError as exc:  # an optional backend (mavsdk extra) that is not installed
            raise LinkUnavailable(f"{url}: {exc}") from None
        return await module.open_link(
            inner,
            timeout_s=float(timeout_s),
            autopilot=expected,
            tlog_path=tlog_path,
            healthy=healthy,
            **options,
        )

    # --- telemetry ---------------------------------------------------------------------------
    @abc.abstractmethod
    def latest_telemetry(self) -> Telemetry | None:
        """The newest complete sample, or None before the first position + attitude pair."""

    @abc.abstractmethod
    async def next_telemetry(self, timeout_s: float) -> Telemetry:
        """The next sample newer than the one this method last returned (single consumer).

        Returns at once if such a sample is already there; otherwise waits for a new
        LOCAL_POSITION_NED + attitude pair. LinkTimeout after ``timeout_s``.
        """

    def is_armed(self) -> bool:
        """Armed according to the vehicle's latest HEARTBEAT (False before any); works without
        position telemetry (e.g. ArduPilot before its EKF has an origin)."""
        tel = self.latest_telemetry()
        return bool(tel is not None and tel.armed)

    def current_mode(self) -> FlightMode:
        """Flight mode according to the vehicle's latest HEARTBEAT (UNKNOWN before any)."""
        tel = self.latest_telemetry()
        return tel.mode if tel is not None else FlightMode.UNKNOWN

    def current_custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of the vehicle's latest HEARTBEAT, in its encoding (0 before
        any), for naming the mode as the autopilot does (`modes.mode_label`)."""
        tel = self.latest_telemetry()
        return tel.custom_mode if tel is not None else 0

    @abc.abstractmethod
    def telemetry_age_s(self) -> float:
        """Seconds (time.monotonic) since the last complete sample; inf if none yet."""

    @abc.abstractmethod
    def heartbeat_age_s(self) -> float:
        """Seconds (time.monotonic) since the vehicle's last HEARTBEAT; inf if none."""

    @abc.abstractmethod
    def stats(self) -> LinkStats:
        """Counters and ages for the status line and the link-loss detector."""

    @abc.abstractmethod
    async def request_message_interval(
        self, message: str | int, rate_hz: float, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for one message (name or id); rate_hz ≤ 0 stops it."""

    async def request_telemetry(
        self, rate_hz: float = 50.0, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> None:
        """Ask for everything `Telemetry` needs: position and attitude at ``rate_hz``,
        EXTENDED_SYS_STATE and SYS_STATUS at 2 Hz."""
        for name in ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION"):
            await self.request_message_interval(name, rate_hz, timeout_s)
        for name in ("EXTENDED_SYS_STATE", "SYS_STATUS"):
            await self.request_message_interval(name, 2.0, timeout_s)

    # --- who flies the vehicle (flight/ownership.py) ---------------------------------------------
    @abc.abstractmethod
    def on_vehicle_state(self, listener: VehicleStateListener | None) -> None:
        """Call ``listener`` with every HEARTBEAT of the autopilot, synchronously as it is
        handled (before any later message), so that a change of mode or armed state is seen
        within one heartbeat. One listener per link; None removes it."""

    @abc.abstractmethod
    def statustexts(self, since_monotonic_s: float = -math.inf) -> list[StatusText]:
        """The autopilot's recent STATUSTEXTs (the newest few dozen), oldest first, received at
        or after ``since_monotonic_s``: where PX4 and ArduPilot name their failsafes."""

    @abc.abstractmethod
    def relinquish(self, reason: str) -> None:
        """Yield the vehicle for good: from now on no setpoint leaves this link (each is dropped
        and counted in ``LinkStats.setpoints_withheld``) and every command, mode change, arming
        or parameter write raises `ControlRelinquished`. Telemetry keeps arriving. Idempotent;
        the first reason is kept. Safe to call from a `VehicleStateListener`."""

    @property
    @abc.abstractmethod
    def relinquished(self) -> str | None:
        """Why the link yielded the vehicle (`relinquish`), or None while it commands it."""

    async def wait_repinned(self, timeout_s: float,
                            since_monotonic_s: float = -math.inf) -> bool:
        """True once the link has re-learned the autopilot's address (it moved: link/repin.py)
        at or after ``since_monotonic_s``, waiting at most ``timeout_s`` while that can still
        happen. This default is for a backend that pins no address (MAVSDK, whose
        mavsdk_server keeps its own remotes, docs/security.md) and for links that cannot move:
        False at once."""
        return False

    # --- companion health ---------------------------------------------------------------------
    @abc.abstractmethod
    def set_healthy(self, healthy: bool) -> None:
        """Report controller health; the companion HEARTBEAT is sent only while True."""

    # --- parameters and commands --------------------------------------------------------------
    @abc.abstractmethod
    async def get_param(
        self, name: str, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> int | float:
        """Read one parameter, decoded by its MAV_PARAM_TYPE (PX4 byte-wise integers)."""

    @abc.abstractmethod
    async def set_param(
        self, name: str, value: float, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> int | float:
        """Write one parameter (its type is read first) and return the value the vehicle echoes;
        CommandRejected if the echo differs."""

    @abc.abstractmethod
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
    ) -> CommandAck:
        """Send COMMAND_LONG (up to 7 params) and wait for its ACCEPTED ack (retrying the send
        with a rising confirmation count while no ack arrives)."""

    @abc.abstractmethod
    async def set_mode(
        self, mode: FlightMode, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S, confirm: bool = True
    ) -> None:
        """DO_SET_MODE in this autopilot's encoding; with ``confirm`` also wait until HEARTBEAT
        reports the mode. ValueError if the autopilot has no such mode."""

    @abc.abstractmethod
    async def arm(self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM(1); waits for the ack and the armed HEARTBEAT."""

    @abc.abstractmethod
    async def disarm(
        self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S, force: bool = False
    ) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM(0) (force: param2 = 21196); waits for disarmed."""

    # --- setpoints ----------------------------------------------------------------------------
    @abc.abstractmethod
    async def send_attitude_target(self, q_enu_flu: Sequence[float], thrust_norm: float) -> None:
        """SET_ATTITUDE_TARGET, type_mask 7 (attitude + thrust, body rates ignored).

        ``q_enu_flu`` (w, x, y, z) is normalised and converted to NED/FRD; ``thrust_norm``
        in [0, 1]. ValueError for non-finite input or thrust outside [0, 1].
        """

    @abc.abstractmethod
    async def send_rates_target(self, rates_flu_rad_s: Sequence[float], thrust_norm: float) -> None:
        """SET_ATTITUDE_TARGET, type_mask 128 (body rates + thrust, attitude ignored).

        Body rates (p, q, r) about FLU axes in rad/s, converted to FRD."""

    def position_target_refusal(self) -> str | None:
        """Why this link cannot send `send_position_target` (one line naming what is not
        supported), or None where it can. This default is for a backend without it."""
        return (f"{type(self).__name__} cannot send SET_POSITION_TARGET_LOCAL_NED "
                "(--controller autopilot)")

    async def send_position_target(self, pos_enu_m: Sequence[float],
                                   vel_enu_m_s: Sequence[float],
                                   acc_enu_m_s2: Sequence[float], yaw_rad: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with `POSITION_TARGET_TYPE_MASK`
        (position, velocity, acceleration and yaw used; yaw rate ignored): the autopilot's own
        position controller tracks it (docs/flying.md).

        Position [m], velocity [m/s] and acceleration [m/s²] in world ENU relative to the local
        origin, yaw [rad] from east anticlockwise; converted to NED here through
        `asmc_offboard.frames`. ValueError for non-finite input; `SetpointUnsupported` where
        ``position_target_refusal()`` names a reason (this default: always)."""
        raise SetpointUnsupported(self.position_target_refusal() or "position targets")

    # --- signing ------------------------------------------------------------------------------
    @property
    @abc.abstractmethod
    def signing(self) -> SigningConfig | None:
        """The key this link signs with and checks against; None: unsigned (MAVSDK: always)."""

    @property
    @abc.abstractmethod
    def vehicle_signs(self) -> bool:
        """A signed HEARTBEAT came from the vehicle (it will ignore an unsigned link); False
        where the backend cannot see signatures (MAVSDK)."""

    @property
    @abc.abstractmethod
    def supports_signing_setup(self) -> bool:
        """`send_setup_signing` can install a key on the vehicle (pymavlink; not MAVSDK)."""

    @abc.abstractmethod
    def send_setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        """Send SETUP_SIGNING with ``key`` (32 bytes); `SigningRequired` where the backend
        cannot (``supports_signing_setup`` False)."""

    # --- lifetime -----------------------------------------------------------------------------
    @abc.abstractmethod
    async def close(self) -> None:
        """Stop background tasks, flush and close the tlog, close the transport. Idempotent."""

    async def __aenter__(self) -> Link:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()


def autopilot_mismatch(expected: AutopilotKind | None, found: AutopilotKind,
                       url: str) -> ValueError | None:
    """The error for a vehicle whose HEARTBEAT names another autopilot than the one the caller
    asked for; None when it is that one (or the caller asked for any)."""
    if expected is None or found is expected:
        return None
    return ValueError(f"expected a {expected.value} autopilot on {url}, "
                      f"but its HEARTBEAT says {found.value}")


def check_thrust_norm(thrust_norm: float) -> float:
    """Validate a normalised thrust: finite and in [0, 1]."""
    t = float(thrust_norm)
    if not (math.isfinite(t) and 0.0 <= t <= 1.0):
        raise ValueError(f"thrust_norm must be in [0, 1], got {thrust_norm!r}")
    return t


def check_finite(values: Sequence[float], n: int, name: str) -> tuple[float, ...]:
    """Validate a length-n sequence of finite floats."""
    vals = tuple(float(v) for v in values)
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{name} must be {n} finite numbers, got {values!r}")
    return vals
