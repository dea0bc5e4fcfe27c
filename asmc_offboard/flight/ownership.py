"""Who flies the vehicle: the session's expectation of every autopilot HEARTBEAT, and the takeover
it reports when a heartbeat says otherwise (docs/safety.md).

The pilot on the RC, the operator in a ground station and the autopilot's own failsafes outrank
the companion computer. Each HEARTBEAT of the autopilot carries its mode and armed flag; the
session states what it expects in each phase (`OwnershipWatch.expect`) and checks every
heartbeat against it (`OwnershipWatch.check`). A mode or armed state the session did not ask for
is a `Takeover`: the flight is over, and the vehicle already has an owner, so nothing is handed
back to it. Pure logic: no I/O, no clock (the caller passes the heartbeat's arrival time).

What is expected, by phase (session.py):

============================  ===================  =====================================
phase                         mode                 armed
============================  ===================  =====================================
PREFLIGHT, STREAMING          any                  as found at connect
ENGAGING (mode confirmed)     the offboard mode    as found at connect
ARMING (arm confirmed)        the offboard mode    True
FLYING                        the offboard mode    True
HANDING_BACK, DONE            not checked (our own mode request)
============================  ===================  =====================================
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from asmc_offboard.link.base import StatusText, VehicleState
from asmc_offboard.link.modes import AutopilotKind, FlightMode, mode_label


class TakeoverKind(enum.Enum):
    MODE_CHANGED = "mode_changed"  # an operator, an RC switch or a failsafe picked another mode
    DISARMED = "disarmed"  # a disarm the session did not ask for (kill switch, crash, landing)
    ARMED = "armed"  # someone armed the vehicle while the session had not (before arming)


@dataclass(frozen=True)
class Takeover:
    """A heartbeat that broke the session's expectation: what it showed and when."""

    kind: TakeoverKind
    autopilot: AutopilotKind
    mode: FlightMode
    custom_mode: int
    armed: bool
    expected_mode: FlightMode | None
    heartbeat_monotonic_s: float  # this computer's clock at the heartbeat's arrival
    heartbeat_index: int
    phase: str  # the session phase it happened in
    statustexts: tuple[StatusText, ...] = ()  # the autopilot's last words before it

    @property
    def mode_name(self) -> str:
        """The new mode as the autopilot names it (PX4 'AUTO.RTL', ArduPilot 'LOITER')."""
        return mode_label(self.autopilot, self.custom_mode)

    def describe(self) -> str:
        """One line for the exit detail and the status line."""
        if self.kind is TakeoverKind.MODE_CHANGED:
            what = (f"the vehicle left {self.expected_mode.name if self.expected_mode else '?'} "
                    f"for {self.mode_name}")
        elif self.kind is TakeoverKind.DISARMED:
            what = f"the vehicle disarmed (mode {self.mode_name})"
        else:
            what = f"the vehicle was armed by someone else (mode {self.mode_name})"
        line = f"{what} during {self.phase}: stopped commanding it, nothing handed back"
        if self.statustexts:
            line += "; autopilot said: " + " | ".join(t.text for t in self.statustexts)
        return line

    def record(self, t0_monotonic_s: float) -> dict[str, object]:
        """For meta.json: times relative to ``t0_monotonic_s`` (the log's start)."""
        return {
            "kind": self.kind.value,
            "mode": self.mode_name,
            "custom_mode": self.custom_mode,
            "armed": self.armed,
            "expected_mode": self.expected_mode.value if self.expected_mode else None,
            "phase": self.phase,
            "heartbeat_s": round(self.heartbeat_monotonic_s - t0_monotonic_s, 4),
            "heartbeat_index": self.heartbeat_index,
            "statustexts": [{"severity": t.severity, "text": t.text,
                             "t_s": round(t.received_monotonic_s - t0_monotonic_s, 4)}
                            for t in self.statustexts],
        }


class OwnershipWatch:
    """The session's expectation of the vehicle's mode and armed state (see the module docstring).

    ``expect(mode, armed)`` sets it (None: not checked); ``stop()`` ends the checks (the session
    now asks for modes itself); ``check(state)`` returns the `Takeover` a heartbeat shows, once:
    after the first, every later heartbeat returns None (the flight is already over).
    """

    def __init__(self, autopilot: AutopilotKind) -> None:
        self.autopilot = autopilot
        self.mode: FlightMode | None = None
        self.armed: bool | None = None
        self.phase = "preflight"
        self.active = False
        self.takeover: Takeover | None = None

    def expect(self, phase: str, mode: FlightMode | None, armed: bool | None) -> None:
        self.phase, self.mode, self.armed, self.active = phase, mode, armed, True

    def stop(self) -> None:
        self.active = False

    def check(self, state: VehicleState,
              statustexts: tuple[StatusText, ...] = ()) -> Takeover | None:
        if not self.active or self.takeover is not None:
            return None
        if self.armed is not None and state.armed is not self.armed:
            kind = TakeoverKind.DISARMED if self.armed else TakeoverKind.ARMED
        elif self.mode is not None and state.mode is not self.mode:
            kind = TakeoverKind.MODE_CHANGED
        else:
            return None
        self.takeover = Takeover(kind, self.autopilot, state.mode, state.custom_mode, state.armed,
                                 self.mode, state.received_monotonic_s, state.index, self.phase,
                                 statustexts)
        return self.takeover
