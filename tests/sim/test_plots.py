"""Figures draw only panels that have data (the attitude-level gains figure had three empty
roll / pitch / yaw panels)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from asmc_offboard.sim.plots import gain_channels, plot_all


def _flight(c_hat_channels: list[int], n: int = 50) -> SimpleNamespace:
    t = np.linspace(0.0, 1.0, n)
    c_hat = np.zeros((n, 6))
    for j in c_hat_channels:
        c_hat[:, j] = 0.1 + t
    return SimpleNamespace(t_s=t, state=np.zeros((n, 12)), ref=np.zeros((n, 12)),
                           u=np.zeros((n, 4)), att_d=np.zeros((n, 3)), c_hat=c_hat,
                           c1=np.full(6, 0.5))


def test_that_an_attitude_level_flight_gets_gain_panels_for_x_y_z_only(tmp_path):
    assert gain_channels({"asmc (attitude)": _flight([0, 1, 2])}) == [0, 1, 2]
    assert gain_channels({"asmc (rates)": _flight([0, 1, 2, 3, 4, 5])}) == [0, 1, 2, 3, 4, 5]
    assert gain_channels({"asmc": _flight([0, 1, 2]), "benchmark": _flight([])}) == list(range(6))
    paths = plot_all({"asmc (attitude)": _flight([0, 1, 2])}, tmp_path)
    assert (tmp_path / "gains.png") in paths and (tmp_path / "gains.png").stat().st_size > 5000
