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


def _axes_of(monkeypatch) -> dict[str, list]:
    """(ylabel, title, line labels) of each visible axes, per figure file, as plot_all saves it."""
    import asmc_offboard.sim.plots as plots

    seen: dict[str, list] = {}
    real_save = plots._save

    def save(fig, path):
        seen[path.name] = [(a.get_ylabel(), a.get_title(), [ln.get_label() for ln in a.lines])
                           for a in fig.axes if a.get_visible()]
        return real_save(fig, path)
    monkeypatch.setattr(plots, "_save", save)
    return seen


def test_that_an_attitude_level_flight_draws_thrust_alone_and_gains_with_units(tmp_path,
                                                                                monkeypatch):
    seen = _axes_of(monkeypatch)
    flight = _flight([0, 1, 2])
    flight.u[:, 0] = 6.4  # thrust only: the torques are the autopilot's, zero in the log
    plot_all({"asmc (attitude)": flight}, tmp_path, "Flight 'x':")
    assert [ylabel for ylabel, _, _ in seen["controls.png"]] == ["u1 thrust [N]"]
    assert [ylabel for ylabel, _, _ in seen["gains.png"]] == ["Ĉ x [m/s²]", "Ĉ y [m/s²]",
                                                              "Ĉ z [m/s²]"]
    assert not any("benchmark C1" in labels for _, _, labels in seen["gains.png"])


def test_that_each_controller_gets_its_own_column_of_controls(tmp_path, monkeypatch):
    seen = _axes_of(monkeypatch)
    asmc, bench = _flight([0, 1, 2, 3, 4, 5]), _flight([])
    for f, amp in ((asmc, 0.01), (bench, 3.0)):
        f.u[:, 0], f.u[:, 1], f.u[:, 2] = 6.4, amp, -amp   # roll, pitch torques; yaw zero
    plot_all({"asmc": asmc, "benchmark": bench}, tmp_path)
    axes = seen["controls.png"]
    assert [title for _, title, _ in axes if title] == ["asmc", "benchmark"]
    assert [ylabel for ylabel, _, _ in axes if ylabel] == ["u1 thrust [N]", "u2 roll [N m]",
                                                           "u3 pitch [N m]"]
    gains = seen["gains.png"]
    assert gains[3][0] == "Ĉ roll [rad/s²]" and "benchmark C1" in gains[3][2]


def test_that_segment_starts_close_on_the_screen_share_one_label():
    from asmc_offboard.sim.plots import label_groups

    pixels = np.array([[100.0, 100.0], [300.0, 100.0], [110.0, 120.0], [300.0, 139.0],
                       [500.0, 500.0]])
    names = ["0:takeoff", "1:hold", "2:goto", "3:trajectory", "4:land"]
    assert label_groups(pixels, names, 40.0) == [(0, ["0:takeoff", "2:goto"]),
                                                 (1, ["1:hold", "3:trajectory"]),
                                                 (4, ["4:land"])]
