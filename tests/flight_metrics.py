"""The tracking metric the flight tests compare against their bounds, defined once."""

from __future__ import annotations

import numpy as np

from asmc_offboard.flight.log import position_rmse_m, steady_state_mask


def steady_rmse(data: dict[str, np.ndarray]) -> float:
    """Steady-state 3-D position RMSE [m] of a flight log's rows (read_flight_log's data): the
    trajectory segments from 4 s after each starts to 2 s before it ends, as `fly` reports it."""
    return position_rmse_m(data, steady_state_mask(data))
