"""metrics (docs/model.md) against known answers."""

from __future__ import annotations

import numpy as np
import pytest

from asmc_offboard.sim import metrics


def test_that_step_response_finds_overshoot_and_settling():
    t = np.arange(0, 10, 0.001)
    wn, zeta = 2.0, 0.5
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    over, settle = metrics.step_response(t, y, 0.0, 1.0)
    assert over == pytest.approx(100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)), rel=1e-3)
    assert 3.0 < settle < 4.5      # 4/(ζ ωn) = 4 s is the envelope estimate


def test_that_total_variation_and_effort_are_exact():
    u = np.array([0.0, 1.0, -1.0, 2.0])
    c = metrics.control_effort(u, 0.5, np.ones(4, bool))
    assert c.tv == 6.0 and c.tv_per_s == pytest.approx(4.0)
    assert c.effort == pytest.approx((0 + 1 + 1 + 4) * 0.5)
    assert c.ss_peak_to_peak == 3.0


def test_that_high_frequency_fraction_separates_slow_and_fast_signals():
    dt = 1e-3
    t = np.arange(0, 10, dt)
    assert metrics.hf_power_fraction(np.sin(2 * np.pi * 1 * t), dt) < 0.01
    assert metrics.hf_power_fraction(np.sin(2 * np.pi * 50 * t), dt) > 0.99


def test_that_tracking_metrics_are_computed_per_axis_and_window():
    t = np.arange(0, 20, 0.01)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.1
    err[t >= 10, 1] = -0.2
    m = metrics.compute(t, err, np.ones((t.size, 4)), 0.01, 10.0)
    assert m.axes["x"].rmse_m == pytest.approx(0.1)
    assert m.axes["x"].iae_m_s == pytest.approx(2.0)
    assert m.axes["y"].ss_mean_abs_m == pytest.approx(0.2)
    assert m.ss_rmse_3d_m == pytest.approx(np.sqrt(0.01 + 0.04))
    assert m.axes["x"].itae_m_s2 == pytest.approx(0.1 * np.sum(t) * 0.01)
