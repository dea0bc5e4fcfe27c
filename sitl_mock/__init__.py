"""sitl_mock: a pure-Python MAVLink vehicle that stands in for PX4 or ArduPilot SITL.

It flies the control core's Eq. 8 model (`asmc_offboard.sim.vehicle_sim`) and speaks MAVLink 2 over
real sockets with pymavlink. See docs/mock.md for what it emulates and what it does not.
"""

from __future__ import annotations

from sitl_mock.options import MockOptions
from sitl_mock.vehicle import MockVehicle

__all__ = ["MockOptions", "MockVehicle"]
