"""Everything that configures one mock vehicle, validated once (CLI and in-process use alike)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import InnerLoopKind
from sitl_mock.protocol import validate_connection_string
from sitl_mock.telemetry import ARDUPILOT_HOME, PX4_HOME, Home

SCENARIOS = ("none", "A", "B", "C")
SPEEDUP_RANGE = (0.01, 1000.0)  # simulated seconds per wall second
DEFAULT_CONNECT = {AutopilotKind.PX4: "udpout:127.0.0.1:14540",
                   AutopilotKind.ARDUPILOT: "tcpin:127.0.0.1:5760"}
DEFAULT_READY_AFTER_S = {AutopilotKind.PX4: 2.0, AutopilotKind.ARDUPILOT: 5.0}
NOISE_KEYS = ("pos_m", "vel_m_s", "att_rad", "rate_rad_s")


@dataclass(frozen=True, kw_only=True)
class MockOptions:
    """Configuration of a `MockVehicle`.

    ``speedup``: simulated seconds per wall second. ``tick_s``: the autopilot tick (commands and
    setpoints received are applied at the next tick; physics always steps at ``physics_dt_s``).
    ``ready_after_s``: sim time after boot at which GPS/EKF/home become valid (None: personality
    default, PX4 2 s, ArduPilot 5 s; the real SITLs took ~10 s and ~40 s).
    ``wait_for_client``: hold the clock at 0 until a client is heard (ArduPilot SITL does this;
    default on for ArduPilot when every link is a server link).
    The config files the vehicle flies are named explicitly (the command line passes the bundled
    ones, `sitl_mock.cli.bundled_configs`): ``vehicle_path`` (its model), ``controller_path``
    (the gains of its own attitude loop and position cascade), ``scenarios_path`` (needed unless
    ``scenario`` is "none") and ``realism_path`` (needed with ``realism``).
    """

    autopilot: AutopilotKind = AutopilotKind.PX4
    connect: tuple[str, ...] = ()
    speedup: float = 1.0
    scenario: str = "none"
    inner: InnerLoopKind = InnerLoopKind.ASMC
    seed: int = 0
    noise_std: dict[str, float] = field(default_factory=dict)
    signing_key: bytes | None = None
    home: Home | None = None
    ready_after_s: float | None = None
    tick_s: float = 0.002
    physics_dt_s: float = 0.001
    wait_for_client: bool | None = None
    log_path: Path | None = None
    log_every_s: float = 0.01
    system_id: int = 1
    component_id: int = 1
    max_sim_s: float | None = None
    # fault injection: from sim time T on, LOCAL_POSITION_NED reports north + DX metres (an
    # estimator reset, or a spoofer sending from the autopilot's own address)
    position_jump: tuple[float, float] | None = None
    # an estimator reset as PX4's EKF2 makes them: until sim time T the reported yaw is DEG off
    # the truth; at T it is corrected (a jump of DEG) and ODOMETRY.reset_counter counts it (real
    # PX4 SIH: 7.7 deg at its in-flight yaw alignment, 13 s after arming)
    yaw_reset: tuple[float, float] | None = None
    # position_jump as an estimator reset (a GPS position reset): ODOMETRY.reset_counter counts
    # it; False: a jump nothing explains (a spoofer at the autopilot's address)
    position_jump_counted: bool = False
    # the realism model (sitl_mock/realism.py, configs/realism.yaml): on by default; False is the
    # ideal vehicle (no drag, lag, estimate error or telemetry grid) of `sitl-mock --ideal`
    realism: bool = True
    # lockstep (sitl_mock/lockstep.py): while a companion flies the vehicle (armed, external
    # setpoints), the clock does not run more than ``lockstep_lead_s`` of sim time past a
    # telemetry sample that no setpoint has answered yet, waiting up to ``lockstep_timeout_s``
    # of wall time for the answer (then it runs free until the next setpoint: a controller that
    # died still meets the autopilot's failsafes)
    lockstep: bool = False
    lockstep_lead_s: float = 0.02
    lockstep_timeout_s: float = 0.15
    vehicle_path: Path
    controller_path: Path
    scenarios_path: Path | None = None
    realism_path: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "autopilot", AutopilotKind.parse(self.autopilot)
                           if not isinstance(self.autopilot, AutopilotKind) else self.autopilot)
        object.__setattr__(self, "inner", InnerLoopKind(self.inner))
        conns = self.connect or (DEFAULT_CONNECT[self.autopilot],)
        object.__setattr__(self, "connect", tuple(validate_connection_string(c) for c in conns))
        lo, hi = SPEEDUP_RANGE
        if not (math.isfinite(self.speedup) and lo <= self.speedup <= hi):
            raise ValueError(f"speedup = {self.speedup!r}; allowed {lo:g} .. {hi:g}")
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario = {self.scenario!r}; allowed {', '.join(SCENARIOS)}")
        if self.scenario != "none" and self.scenarios_path is None:
            raise ValueError(f"scenario = {self.scenario!r} needs scenarios_path (the file that "
                             "defines it, e.g. configs/scenarios.yaml)")
        if self.realism and self.realism_path is None:
            raise ValueError("realism needs realism_path (the realism model, e.g. "
                             "configs/realism.yaml); realism=False is the ideal vehicle")
        unknown = set(self.noise_std) - set(NOISE_KEYS)
        if unknown or any(not (v >= 0.0 and math.isfinite(v)) for v in self.noise_std.values()):
            raise ValueError(f"noise_std {self.noise_std!r}: keys from {', '.join(NOISE_KEYS)}, "
                             "values finite and >= 0")
        if not 1e-4 <= self.physics_dt_s <= 0.01:
            raise ValueError(f"physics_dt_s = {self.physics_dt_s}; allowed 1e-4 .. 0.01")
        ratio = self.tick_s / self.physics_dt_s
        if not (1.0 <= ratio <= 50.0 and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"tick_s = {self.tick_s}: must be 1..50 whole physics steps of "
                             f"{self.physics_dt_s} s")
        if self.ready_after_s is not None and not 0.0 <= self.ready_after_s <= 600.0:
            raise ValueError(f"ready_after_s = {self.ready_after_s}; allowed 0 .. 600 s")
        if not 1 <= self.system_id <= 255 or not 1 <= self.component_id <= 255:
            raise ValueError("system_id and component_id must be in 1..255")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError("signing_key must be 32 bytes (see sitl_mock.signing.load_key)")
        if self.position_jump is not None:
            at, dx = self.position_jump
            if not (math.isfinite(at) and at >= 0.0 and math.isfinite(dx)):
                raise ValueError(f"position_jump = {self.position_jump!r}; allowed (T >= 0 s, "
                                 "finite DX m)")
        if self.yaw_reset is not None:
            at, deg = self.yaw_reset
            if not (math.isfinite(at) and at >= 0.0 and math.isfinite(deg) and abs(deg) <= 180):
                raise ValueError(f"yaw_reset = {self.yaw_reset!r}; allowed (T >= 0 s, "
                                 "|DEG| <= 180)")
        if not 0.0 <= self.lockstep_lead_s <= 1.0 or not 0.0 < self.lockstep_timeout_s <= 10.0:
            raise ValueError(f"lockstep_lead_s = {self.lockstep_lead_s}, lockstep_timeout_s = "
                             f"{self.lockstep_timeout_s}; allowed 0 .. 1 s and (0, 10] s")
        if self.log_every_s <= 0.0:
            raise ValueError(f"log_every_s = {self.log_every_s}; must be > 0")

    @property
    def resolved_home(self) -> Home:
        if self.home is not None:
            return self.home
        return PX4_HOME if self.autopilot is AutopilotKind.PX4 else ARDUPILOT_HOME

    @property
    def resolved_ready_after_s(self) -> float:
        if self.ready_after_s is not None:
            return float(self.ready_after_s)
        return DEFAULT_READY_AFTER_S[self.autopilot]

    @property
    def resolved_wait_for_client(self) -> bool:
        if self.wait_for_client is not None:
            return self.wait_for_client
        servers = all(c.startswith(("tcpin", "udpin")) for c in self.connect)
        return self.autopilot is AutopilotKind.ARDUPILOT and servers
