"""The project's exception hierarchy (docs/architecture.md)."""

from __future__ import annotations


class AsmcError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(AsmcError, ValueError):
    """A configuration file is missing, malformed or holds a value out of range.

    The message always names the file, the key and what is allowed.
    """

    def __init__(self, path: str, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__(f"{self.path}: key '{key}': {problem}")


class MissionError(AsmcError, ValueError):
    """A mission file is malformed: the message names the file, the segment and the key."""


class LinkTimeout(AsmcError, TimeoutError):
    """Nothing (or nothing fresh) arrived from the vehicle within the allowed time."""


class ImplausibleTelemetry(AsmcError):
    """Telemetry kept arriving but none of it was physically plausible (link/plausibility.py):
    spoofed packets from the autopilot's address, or an estimator jump. The flight holds.

    A sibling of `LinkTimeout`, not a kind of it: the link is alive, what it carries cannot be
    trusted, so every handler names both outcomes and the order of ``except`` clauses decides
    nothing (STYLE 17)."""


class LinkUnavailable(AsmcError):
    """The link cannot be opened at all (a serial device that does not exist, a backend whose
    package is not installed): waiting longer would not help."""


class SetpointUnsupported(AsmcError):
    """The link cannot send the setpoint the chosen controller needs (e.g. position targets
    through MAVSDK to ArduPilot): refused before anything is asked of the vehicle."""


class LinkTooSlow(AsmcError):
    """The link cannot carry the control loop's rate (by its baud rate before connecting, or by
    the sample rate measured before arming): the session refuses to arm."""


class SigningError(AsmcError, ValueError):
    """A key file or timestamp file that cannot be used (the message names the file)."""


class SigningRequired(AsmcError):
    """The autopilot signs its MAVLink traffic and will ignore this unsigned link (or the
    backend cannot sign at all)."""


class SessionInterrupted(AsmcError):
    """Ctrl-C / SIGTERM arrived before the flight began: nothing more is asked of the vehicle
    (no mode change, no arming); the session hands back and closes its log."""


class MissingExtra(AsmcError):
    """A command needs a package of an optional extra that is not installed."""


class MockExited(AsmcError):
    """The bundled mock vehicle's process ended while `fly` still needed it."""


class CommandRejected(AsmcError):
    """The autopilot answered a command with a result other than ACCEPTED.

    ``command`` is the MAV_CMD id and ``result`` the MAV_RESULT (with its name) when the refusal
    came as a COMMAND_ACK; all three are None for refusals of another kind (a parameter echo).
    """

    def __init__(self, message: str, command: int | None = None, result: int | None = None,
                 result_name: str | None = None) -> None:
        super().__init__(message)
        self.command = command
        self.result = result
        self.result_name = result_name


class ControlRelinquished(AsmcError):
    """The link has yielded the vehicle (someone else took it over, flight/ownership.py): it
    sends no command any more. Raised by a command asked for after that; setpoints are dropped
    and counted instead."""


class VehicleTakenOver(AsmcError):
    """The vehicle left the mode or the armed state the session put it in without being asked
    (an operator, an RC pilot or an autopilot failsafe): the session stops commanding it and
    hands nothing back. ``result.reason`` of the session says which."""


class VehicleAlreadyArmed(AsmcError):
    """``fly`` found the vehicle armed (someone is flying it) and was not told to take it over
    (``--take-over-armed``): nothing was asked of it."""
