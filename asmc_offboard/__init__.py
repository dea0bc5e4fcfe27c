"""asmc-offboard: integral adaptive sliding-mode control for quadcopters, flown over MAVLink."""

from __future__ import annotations

from asmc_offboard import numba_cache

__version__ = "0.1.0"

# before any module of the package imports numba: compiled kernels go to a per-user cache
# folder, never into the installed package (numba_cache.py)
numba_cache.configure()
