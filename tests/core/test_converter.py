"""Converter round trip: u → (u1, φd, θd) → Eq. 8 translational accelerations = u."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_vehicle
from hypothesis import given, settings
from hypothesis import strategies as st

from asmc_offboard.config.packing import pack_vehicle
from asmc_offboard.core import dynamics as D
from asmc_offboard.core.converter import clip_acceleration, convert

V = bundled_vehicle()
VP = pack_vehicle(V)


@settings(max_examples=300, deadline=None)
@given(ux=st.floats(-4.0, 4.0), uy=st.floats(-4.0, 4.0), uz=st.floats(-5.0, 8.0),
       psi=st.floats(-np.pi, np.pi))
def test_that_converter_round_trips_through_the_model(ux, uy, uz, psi):
    u1, phi, theta, sat = convert(ux, uy, uz, psi, V.mass_kg, V.g_m_s2, 0.6)
    if sat:   # outside the tilt limits the round trip does not hold by design
        return
    x = np.zeros(12)
    x[6:9] = (phi, theta, psi)
    dx = np.zeros(12)
    D.derivative(x, np.array([u1, 0.0, 0.0, 0.0]), 0.0, V.mass_kg, np.zeros(6), VP, dx)
    np.testing.assert_allclose(dx[3:6], [ux, uy, uz], atol=1e-9)


def test_that_tilt_is_limited_and_flagged():
    u1, phi, theta, sat = convert(6.0, 0.0, -5.0, 0.0, V.mass_kg, V.g_m_s2, 0.6)
    assert sat and theta == pytest.approx(0.6) and phi == 0.0


def test_that_acceleration_limits_clip_and_flag():
    assert clip_acceleration(7.0, -1.0, 9.0, 6.0, -6.0, 8.0) == (6.0, -1.0, 8.0, True)
    assert clip_acceleration(1.0, -1.0, 2.0, 6.0, -6.0, 8.0) == (1.0, -1.0, 2.0, False)


def test_that_hover_command_gives_weight_and_level_attitude():
    u1, phi, theta, sat = convert(0.0, 0.0, 0.0, 0.7, V.mass_kg, V.g_m_s2, 0.6)
    assert (u1, phi, theta, sat) == (pytest.approx(V.mass_kg * V.g_m_s2), 0.0, 0.0, False)
