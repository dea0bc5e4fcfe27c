"""asmc-offboard: integral adaptive sliding-mode control for quadcopters, flown over MAVLink."""

from __future__ import annotations

__version__ = "0.1.0"
