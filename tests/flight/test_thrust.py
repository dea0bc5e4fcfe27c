"""Force -> normalised thrust: hover point, tilt compensation, saturation."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from asmc_offboard.flight.thrust import Saturation, ThrustMap, map_thrust, tilt_compensated_force_n

TM = ThrustMap(hover_thrust_norm=0.5, mass_nominal_kg=0.65, g_m_s2=9.81,
               thrust_min_norm=0.05, thrust_max_norm=0.95, tilt_comp_max_rad=1.0)


def test_that_the_nominal_weight_maps_to_the_hover_parameter():
    assert TM.force_to_norm(0.65 * 9.81) == pytest.approx(0.5)
    ardu = ThrustMap(0.374, 0.65)
    assert ardu.force_to_norm(0.65 * 9.81) == pytest.approx(0.374)
    # linear: twice the weight is twice the hover thrust
    assert ardu.force_to_norm(2 * 0.65 * 9.81) == pytest.approx(0.748)
    assert TM.norm_to_force(0.5) == pytest.approx(6.3765)


def test_that_hover_with_level_attitude_needs_no_compensation():
    cmd = map_thrust(TM, 6.3765, acc_z_cmd_m_s2=0.0, roll_rad=0.0, pitch_rad=0.0)
    assert cmd.thrust_norm == pytest.approx(0.5) and cmd.saturation is Saturation.NONE


def test_that_tilt_compensation_keeps_the_vertical_force():
    roll, pitch = 0.3, -0.2
    f = tilt_compensated_force_n(6.3765, roll, pitch, 1.0)
    assert f * math.cos(roll) * math.cos(pitch) == pytest.approx(6.3765)
    # at a tilt beyond the cap the divisor is floored at cos(cap)
    assert tilt_compensated_force_n(1.0, 1.3, 0.0, 1.0) == pytest.approx(1.0 / math.cos(1.0))


def test_that_at_steady_tilt_compensation_equals_the_converters_u1():
    ux, uz = 2.0, 0.5  # a steady 2 m/s^2 pull east
    u1 = 0.65 * math.sqrt(ux**2 + (uz + 9.81) ** 2)
    pitch = math.atan2(ux, uz + 9.81)
    cmd = map_thrust(TM, u1, acc_z_cmd_m_s2=uz, roll_rad=0.0, pitch_rad=pitch)
    assert cmd.thrust_n == pytest.approx(u1)
    assert map_thrust(TM, u1).thrust_n == pytest.approx(u1)  # no compensation requested


def test_that_saturation_is_reported_on_each_side():
    hi = map_thrust(TM, 20.0)
    assert hi.thrust_norm == 0.95 and hi.saturation is Saturation.HIGH
    assert hi.thrust_request_n == 20.0 and hi.thrust_n == pytest.approx(TM.max_force_n)
    lo = map_thrust(TM, 0.1)
    assert lo.thrust_norm == 0.05 and lo.saturation is Saturation.LOW


@given(st.floats(-50, 50), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_that_the_wire_thrust_is_always_within_its_limits(uz, roll, pitch):
    cmd = map_thrust(TM, 6.0, acc_z_cmd_m_s2=uz, roll_rad=roll, pitch_rad=pitch)
    assert 0.05 <= cmd.thrust_norm <= 0.95
    assert (cmd.saturation is Saturation.NONE) == (0.05 <= TM.force_to_norm(cmd.thrust_request_n)
                                                   <= 0.95)


@pytest.mark.parametrize("kwargs, match", [
    ({"hover_thrust_norm": 1.2, "mass_nominal_kg": 0.65}, "hover_thrust_norm"),
    ({"hover_thrust_norm": 0.5, "mass_nominal_kg": 0.0}, "mass_nominal_kg"),
    ({"hover_thrust_norm": 0.5, "mass_nominal_kg": 0.65, "thrust_max_norm": 0.4},
     "thrust_max_norm"),
])
def test_that_bad_thrust_maps_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ThrustMap(**kwargs)
