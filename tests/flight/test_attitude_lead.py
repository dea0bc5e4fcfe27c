"""The attitude lead (attitude_lead.py) and the rates level's gain overrides (flight/settings.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_offboard

from asmc_offboard.errors import ConfigError
from asmc_offboard.flight.attitude_lead import AttitudeLead
from asmc_offboard.flight.settings import (
    lead_time_constants,
    load_offboard,
    rates_level_controller,
)
from asmc_offboard.link.modes import AutopilotKind


def _first_order_plant(tau, commands, dt, sub=20):
    """τ φ̇ = φ_sp − φ integrated finely, φ_sp held over each control period."""
    phi, out = 0.0, []
    for c in commands:
        for _ in range(sub):
            phi += (c - phi) / tau * (dt / sub)
        out.append(phi)
    return np.array(out)


def test_that_a_first_order_loop_behind_the_lead_follows_the_filtered_command():
    # the lead's claim: τ φ̇ + φ = τ φ̇_f + φ_f, so φ tracks φ_f; without the lead φ lags by
    # atan(ω τ) = 8.8 deg at ω = 1 rad/s, τ = 0.154 s
    tau, dt, w = 1 / 6.5, 0.02, 1.0
    t = np.arange(0, 20, dt)
    cmd = 0.1 * np.sin(w * t)
    lead = AttitudeLead((tau, tau), filter_omega_rad_s=20.0)
    sent = np.array([lead.update(c, 0.0, dt)[0] for c in cmd])
    with_lead = _first_order_plant(tau, sent, dt)
    without = _first_order_plant(tau, cmd, dt)
    late = t > 5
    err_with = np.sqrt(np.mean((with_lead[late] - cmd[late]) ** 2))
    err_without = np.sqrt(np.mean((without[late] - cmd[late]) ** 2))
    # first-order lag: |φ − u| = A ω τ / sqrt(1 + ω² τ²) in steady state (RMS: / sqrt 2)
    expected = 0.1 * w * tau / math.sqrt(1 + (w * tau) ** 2) / math.sqrt(2)
    assert err_without == pytest.approx(expected, rel=0.05)
    # the filter's own phase at 1 rad/s (2ζ/ω_f = 0.1 s, 5.7 deg) is what remains
    assert err_with < 0.7 * err_without


def test_that_a_constant_command_passes_unchanged_and_is_clipped_to_the_tilt_limit():
    lead = AttitudeLead((0.15, 0.15), tilt_max_rad=0.6)
    for _ in range(200):
        out = lead.update(0.2, -0.1, 0.02)
    assert out == pytest.approx((0.2, -0.1), abs=1e-9)
    lead.reset()
    assert lead.update(1.0, -1.0, 0.02) == (0.6, -0.6)


@pytest.mark.parametrize("bad", [(-0.1, 0.1), (0.1,), (math.nan, 0.1), (2.0, 0.1)])
def test_that_a_bad_time_constant_is_refused(bad):
    with pytest.raises(ValueError, match="time_constant_s"):
        AttitudeLead(bad)


def test_that_the_lead_time_constants_come_from_each_autopilots_parameters():
    assert lead_time_constants(AutopilotKind.PX4, {"MC_ROLL_P": 6.5, "MC_PITCH_P": 5.0}) == \
        pytest.approx((1 / 6.5, 0.2))
    assert lead_time_constants(AutopilotKind.ARDUPILOT, {"ATC_INPUT_TC": 0.15}) == (0.15, 0.15)
    assert lead_time_constants(AutopilotKind.PX4, {"MC_ROLL_P": 6.5}) is None    # pitch missing
    assert lead_time_constants(AutopilotKind.ARDUPILOT, {}) is None


def test_that_the_rates_level_flies_its_own_inner_gains_within_the_sampling_bound():
    cfg = bundled_offboard()
    ctrl = rates_level_controller(bundled_controller(), cfg.rates_inner_gains)
    assert bundled_controller().asmc.channel("roll").k1 == 16.0           # the simulator's own
    for j, axis in enumerate(("roll", "pitch", "yaw")):
        g = ctrl.asmc.channel(axis)
        tau = cfg.rate_time_constant_s[j]
        # docs/control-law.md: the measured-rate feedback gain 1 − τ (k1 + C2 + Ĉmax) stays in (−1, 1)
        assert 0.0 < tau * (g.k1 + g.c2 + g.c_hat_max / g.boundary) <= 0.9, axis


def test_that_an_inconsistent_rates_override_names_the_key(tmp_path):
    p = tmp_path / "off.yaml"
    text = Path("configs/offboard.yaml").read_text().replace(
        "roll:  {k1: 6.0", "roll:  {c_hat0: 9.0, k1: 6.0")
    p.write_text(text)
    with pytest.raises(ConfigError, match="roll.c_hat0"):
        rates_level_controller(bundled_controller(), load_offboard(p).rates_inner_gains)
    p.write_text(text.replace("c_hat0: 9.0, ", "bogus: 1, "))
    with pytest.raises(ConfigError, match="bogus"):
        load_offboard(p)
