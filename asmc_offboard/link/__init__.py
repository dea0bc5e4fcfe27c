"""MAVLink link layer: one async interface (`Link`), backends chosen by connection URL.

See `asmc_offboard.link.base` for the URL table and the interface contract.
"""

from __future__ import annotations

from asmc_offboard.link.base import (
    BACKENDS,
    DEFAULT_URL,
    CommandAck,
    Link,
    LinkStats,
    Telemetry,
    resolve_url,
)
from asmc_offboard.link.modes import (
    AutopilotKind,
    FlightMode,
    LandedState,
    decode_mode,
    encode_mode,
    offboard_mode,
)

__all__ = [
    "BACKENDS",
    "DEFAULT_URL",
    "AutopilotKind",
    "CommandAck",
    "FlightMode",
    "LandedState",
    "Link",
    "LinkStats",
    "Telemetry",
    "decode_mode",
    "encode_mode",
    "offboard_mode",
    "resolve_url",
]
