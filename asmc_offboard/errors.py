"""The project's exception hierarchy (STYLE §9)."""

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


class CommandRejected(AsmcError):
    """The autopilot answered a command with a result other than ACCEPTED."""


class SafetyViolation(AsmcError):
    """A safety limit (geofence, tilt, speed, altitude) was breached in flight."""
