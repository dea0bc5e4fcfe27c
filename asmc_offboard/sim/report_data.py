"""Metrics of a flown scenario (simulated or logged) in one place, for `simulate` and `report`."""

from __future__ import annotations

import numpy as np

from asmc_offboard.sim import metrics


def flight_metrics(flight, steady_state_from_s: float, step_response: bool = False) -> metrics.Metrics:
    """metrics (docs/model.md) of a flight with SimResult attributes (t_s, state, ref, u, dt_s)."""
    pos = flight.state[:, 0:3]
    ref = flight.ref[:, 0:3]
    kwargs = {}
    if step_response:
        kwargs = dict(setpoint_from=pos[0].copy(), setpoint_to=ref[-1].copy(), position=pos)
    dt = float(np.median(np.diff(flight.t_s))) if len(flight.t_s) > 1 else flight.dt_s
    return metrics.compute(flight.t_s, pos - ref, flight.u, dt, steady_state_from_s, **kwargs)
