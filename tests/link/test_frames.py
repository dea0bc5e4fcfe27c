"""Frames: known answers, round trips (property tests) and agreement with pymavlink."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from pymavlink.quaternion import Quaternion, QuaternionBase

from asmc_offboard import frames

finite = st.floats(-1e3, 1e3, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
# pitch away from ±π/2, where roll/yaw are not unique
euler = st.tuples(angle, st.floats(-1.5, 1.5), angle)
quat = st.tuples(*(st.floats(-1, 1, allow_nan=False),) * 4).filter(
    lambda q: sum(c * c for c in q) > 1e-3
)


def _sin_pitch(q):
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return 2 * (w * y - x * z)


# Euler angles are only meaningful away from gimbal lock (|pitch| -> π/2)
quat_no_lock = quat.filter(lambda q: abs(_sin_pitch(q)) < 0.999)

T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D = np.diag([1.0, -1.0, -1.0])


def same_rotation(q1, q2, atol=1e-9):
    """Quaternions equal up to the double-cover sign."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return np.allclose(q1, q2, atol=atol) or np.allclose(q1, -q2, atol=atol)


@pytest.mark.parametrize(
    "ned, enu",
    [
        ((1.0, 2.0, -3.0), (2.0, 1.0, 3.0)),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((-5.0, 0.5, 10.0), (0.5, -5.0, -10.0)),
    ],
)
def test_that_positions_swap_xy_and_negate_z(ned, enu):
    assert_allclose(frames.ned_to_enu(ned), enu)
    assert_allclose(frames.enu_to_ned(enu), ned)
    assert_allclose(frames.vel_ned_to_enu_m_s(ned), enu)


def test_that_stacks_of_vectors_convert_row_by_row():
    ned = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    assert_allclose(frames.ned_to_enu(ned), [[2.0, 1.0, -3.0], [5.0, 4.0, -6.0]])
    assert_allclose(frames.ned_to_enu(ned), (T @ ned.T).T)


def test_that_body_rates_flip_y_and_z():
    assert_allclose(frames.rates_frd_to_flu_rad_s((0.1, 0.2, 0.3)), (0.1, -0.2, -0.3))
    assert_allclose(frames.rates_flu_to_frd_rad_s((0.1, -0.2, -0.3)), (0.1, 0.2, 0.3))


@pytest.mark.parametrize(
    "yaw_ned, yaw_enu",
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2), (-math.pi / 2, -math.pi)],
)
def test_that_yaw_is_pi_over_2_minus_heading(yaw_ned, yaw_enu):
    # north (0) is +90° from east; east (π/2) is 0; south is -90°; west wraps to -π
    assert frames.yaw_ned_to_enu_rad(yaw_ned) == pytest.approx(yaw_enu, abs=1e-12)


def test_that_euler_conversion_keeps_roll_negates_pitch_and_maps_yaw():
    assert_allclose(
        frames.euler_ned_frd_to_enu_flu_rad((0.1, -0.2, 0.3)), (0.1, 0.2, math.pi / 2 - 0.3)
    )


def test_that_identity_ned_attitude_is_facing_north_in_enu():
    # FRD aligned with NED: nose north, in ENU that is yaw +π/2, level
    q_enu = frames.quat_ned_frd_to_enu_flu((1.0, 0.0, 0.0, 0.0))
    assert_allclose(frames.quat_to_euler(q_enu), (0.0, 0.0, math.pi / 2), atol=1e-12)
    assert_allclose(frames.quat_to_dcm(q_enu) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


def test_that_known_quaternion_matches_textbook_values():
    # 90° yaw about z: (cos 45°, 0, 0, sin 45°)
    assert_allclose(
        frames.euler_to_quat((0.0, 0.0, math.pi / 2)),
        (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)),
        atol=1e-12,
    )


@settings(max_examples=200, deadline=None)
@given(vec3)
def test_that_vector_conversions_round_trip(v):
    assert_allclose(frames.enu_to_ned(frames.ned_to_enu(v)), v)
    assert_allclose(frames.flu_to_frd(frames.frd_to_flu(v)), v)


@settings(max_examples=200, deadline=None)
@given(euler)
def test_that_euler_quaternion_round_trips(e):
    q = frames.euler_to_quat(e)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert q[0] >= 0.0
    back = frames.quat_to_euler(q)
    assert same_rotation(frames.euler_to_quat(back), q)
    assert_allclose(back[1], e[1], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(euler)
def test_that_euler_frame_change_round_trips_and_matches_matrices(e_ned):
    e_enu = frames.euler_ned_frd_to_enu_flu_rad(e_ned)
    assert same_rotation(
        frames.euler_to_quat(frames.euler_enu_flu_to_ned_frd_rad(e_enu)),
        frames.euler_to_quat(e_ned),
    )
    # R_enu_flu = T · R_ned_frd · D
    r_ned = frames.quat_to_dcm(frames.euler_to_quat(e_ned))
    r_enu = frames.quat_to_dcm(frames.euler_to_quat(e_enu))
    assert_allclose(r_enu, T @ r_ned @ D, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quat)
def test_that_quaternion_frame_change_round_trips_and_matches_matrices(q):
    q_ned = frames.quat_normalize(q)
    q_enu = frames.quat_ned_frd_to_enu_flu(q_ned)
    assert same_rotation(frames.quat_enu_flu_to_ned_frd(q_enu), q_ned)
    assert_allclose(frames.quat_to_dcm(q_enu), T @ frames.quat_to_dcm(q_ned) @ D, atol=1e-9)
    if abs(_sin_pitch(q_ned)) > 0.999:
        return  # the Euler route below is ill-conditioned at gimbal lock
    # it agrees with the Euler-angle route
    assert same_rotation(
        frames.euler_to_quat(frames.euler_ned_frd_to_enu_flu_rad(frames.quat_to_euler(q_ned))),
        q_enu,
        atol=1e-7,
    )


@settings(max_examples=100, deadline=None)
@given(euler)
def test_that_euler_to_quaternion_agrees_with_pymavlink(e):
    ours = frames.euler_to_quat(e)
    theirs = np.asarray(Quaternion(list(e)).q, dtype=float)
    assert same_rotation(ours, theirs, atol=1e-9)
    # and the rotation matrices (pymavlink's Matrix3 and QuaternionBase's ndarray)
    assert_allclose(frames.quat_to_dcm(ours), _rotmat_to_array(Quaternion(list(e)).dcm), atol=1e-9)
    assert_allclose(frames.quat_to_dcm(ours), QuaternionBase(list(e)).dcm, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(quat_no_lock)
def test_that_quaternion_to_euler_agrees_with_pymavlink(q):
    qn = frames.quat_normalize(q)
    ours = frames.quat_to_euler(qn)
    theirs = np.asarray(Quaternion(list(qn)).euler, dtype=float)
    # compare the rotations (Euler angles are not unique near gimbal lock)
    assert same_rotation(frames.euler_to_quat(ours), frames.euler_to_quat(theirs), atol=1e-6)
    assert_allclose(ours, theirs, atol=1e-6)


def _rotmat_to_array(m):
    return np.array([[m.a.x, m.a.y, m.a.z], [m.b.x, m.b.y, m.b.z], [m.c.x, m.c.y, m.c.z]])


def test_that_pymavlink_quaternion_product_agrees():
    a, b = Quaternion([0.1, 0.2, 0.3]), Quaternion([-0.3, 0.4, 1.2])
    assert same_rotation(frames.quat_multiply(a.q, b.q), (a * b).q)


def test_that_bad_shapes_and_zero_quaternions_are_refused():
    with pytest.raises(ValueError, match="shape"):
        frames.ned_to_enu([1.0, 2.0])
    with pytest.raises(ValueError, match="zero or non-finite"):
        frames.quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"\(w, x, y, z\)"):
        frames.quat_ned_frd_to_enu_flu([1.0, 0.0, 0.0])


def test_that_inputs_are_not_mutated():
    v = np.array([1.0, 2.0, 3.0])
    frames.ned_to_enu(v)
    frames.frd_to_flu(v)
    assert_allclose(v, [1.0, 2.0, 3.0])
