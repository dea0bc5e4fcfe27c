"""The one place that converts between the inside frames and the wire frames (docs/frames.md).

Inside the package: world ENU (x east, y north, z up), body FLU (x forward, y left, z up),
Z-Y-X Euler angles (roll φ, pitch θ, yaw ψ) of the body in the world, quaternions (w, x, y, z)
that rotate world -> body in MAVLink's sense, i.e. ``R(q)`` maps a body vector into the world:
``v_enu = R(q_enu_flu) @ v_flu``.

On the wire (PX4, ArduPilot): world NED, body FRD. ``ATTITUDE_QUATERNION.q`` and
``SET_ATTITUDE_TARGET.q`` are ``q_ned_frd`` in the same sense (w, x, y, z).

The relations, derived once:

* ENU <- NED is the matrix ``T = [[0,1,0],[1,0,0],[0,0,-1]] = Rz(π/2) · Rx(π)``.
* FLU <- FRD (and FRD <- FLU) is ``D = diag(1,-1,-1) = Rx(π)``.
* ``R_enu_flu = T · R_ned_frd · D = Rz(π/2 − ψ_ned) · Ry(−θ_ned) · Rx(φ_ned)``, hence
  ``roll_enu = roll_ned``, ``pitch_enu = −pitch_ned``, ``yaw_enu = π/2 − yaw_ned``.

Every function is pure (numpy in, numpy out), accepts array-likes, and never mutates its input.
Vector functions also accept stacks of shape (N, 3) (or (N, 4) for quaternions).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# q of T = Rz(π/2)·Rx(π) (ENU <- NED) and of D = Rx(π) (FRD <-> FLU), both (w, x, y, z).
_SQRT_HALF = math.sqrt(0.5)
Q_ENU_FROM_NED: FloatArray = np.array([0.0, _SQRT_HALF, _SQRT_HALF, 0.0])
Q_FRD_FROM_FLU: FloatArray = np.array([0.0, 1.0, 0.0, 0.0])
# T is symmetric and orthogonal (its own inverse); as a rotation its quaternion's inverse is -q ~ q.
_T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def _vec3(v: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {arr.shape}")
    return arr


def _quat(q: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape[-1:] != (4,):
        raise ValueError(f"{name} must have shape (4,) or (N, 4) as (w, x, y, z), got {arr.shape}")
    return arr


# --- positions and velocities (world frame) --------------------------------------------------


def ned_to_enu(v_ned: ArrayLike) -> FloatArray:
    """World vector NED -> ENU (positions in m, velocities in m/s, accelerations in m/s²)."""
    v = _vec3(v_ned, "v_ned")
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_to_ned(v_enu: ArrayLike) -> FloatArray:
    """World vector ENU -> NED; the same swap as `ned_to_enu` (the map is its own inverse)."""
    v = _vec3(v_enu, "v_enu")
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


pos_ned_to_enu_m = ned_to_enu
pos_enu_to_ned_m = enu_to_ned
vel_ned_to_enu_m_s = ned_to_enu
vel_enu_to_ned_m_s = enu_to_ned
acc_ned_to_enu_m_s2 = ned_to_enu
acc_enu_to_ned_m_s2 = enu_to_ned


# --- body vectors (body rates in rad/s, body forces) ---------------------------------------------


def frd_to_flu(v_frd: ArrayLike) -> FloatArray:
    """Body vector FRD -> FLU: y and z flip (body rates p, q, r in rad/s; body accelerations)."""
    v = _vec3(v_frd, "v_frd")
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def flu_to_frd(v_flu: ArrayLike) -> FloatArray:
    """Body vector FLU -> FRD (the same flip)."""
    v = _vec3(v_flu, "v_flu")
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


rates_frd_to_flu_rad_s = frd_to_flu
rates_flu_to_frd_rad_s = flu_to_frd


# --- Euler angles (Z-Y-X) ---------------------------------------------------------------------


def wrap_pi(angle_rad: ArrayLike) -> FloatArray | float:
    """Wrap an angle to [-π, π)."""
    a = np.asarray(angle_rad, dtype=np.float64)
    wrapped = (a + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def yaw_ned_to_enu_rad(yaw_ned_rad: ArrayLike) -> FloatArray | float:
    """Heading from north, clockwise -> yaw from east, anticlockwise: π/2 − ψ_ned, wrapped."""
    return wrap_pi(math.pi / 2.0 - np.asarray(yaw_ned_rad, dtype=np.float64))


def yaw_enu_to_ned_rad(yaw_enu_rad: ArrayLike) -> FloatArray | float:
    """Inverse of `yaw_ned_to_enu_rad` (the same formula: the map is an involution)."""
    return wrap_pi(math.pi / 2.0 - np.asarray(yaw_enu_rad, dtype=np.float64))


def euler_ned_frd_to_enu_flu_rad(euler_ned_rad: ArrayLike) -> FloatArray:
    """(roll, pitch, yaw) of FRD in NED -> (roll, pitch, yaw) of FLU in ENU, Z-Y-X, rad."""
    e = _vec3(euler_ned_rad, "euler_ned_rad")
    return np.stack([e[..., 0], -e[..., 1], np.asarray(yaw_ned_to_enu_rad(e[..., 2]))], axis=-1)


def euler_enu_flu_to_ned_frd_rad(euler_enu_rad: ArrayLike) -> FloatArray:
    """(roll, pitch, yaw) of FLU in ENU -> (roll, pitch, yaw) of FRD in NED, Z-Y-X, rad."""
    e = _vec3(euler_enu_rad, "euler_enu_rad")
    return np.stack([e[..., 0], -e[..., 1], np.asarray(yaw_enu_to_ned_rad(e[..., 2]))], axis=-1)


# --- quaternions (w, x, y, z) -----------------------------------------------------------------


def quat_multiply(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Hamilton product q1 ⊗ q2 (so that R(q1 ⊗ q2) = R(q1) · R(q2))."""
    a = _quat(q1, "q1")
    b = _quat(q2, "q2")
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternion with w ≥ 0 (one canonical sign of the double cover)."""
    arr = _quat(q, "q")
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if np.any(norm < 1e-12) or not np.all(np.isfinite(norm)):
        raise ValueError(f"quaternion {arr.tolist()} has zero or non-finite norm")
    unit = arr / norm
    sign = np.where(unit[..., :1] < 0.0, -1.0, 1.0)
    return unit * sign


def quat_to_dcm(q: ArrayLike) -> FloatArray:
    """Rotation matrix R(q) (3x3, or (N,3,3)) mapping body vectors into the world frame."""
    u = quat_normalize(q)
    w, x, y, z = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    r = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape(u.shape[:-1] + (3, 3))


def euler_to_quat(euler_rad: ArrayLike) -> FloatArray:
    """Z-Y-X Euler (roll, pitch, yaw) in rad -> unit quaternion (w, x, y, z), w ≥ 0."""
    e = _vec3(euler_rad, "euler_rad")
    cr, sr = np.cos(e[..., 0] / 2), np.sin(e[..., 0] / 2)
    cp, sp = np.cos(e[..., 1] / 2), np.sin(e[..., 1] / 2)
    cy, sy = np.cos(e[..., 2] / 2), np.sin(e[..., 2] / 2)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return quat_normalize(q)


def quat_to_euler(q: ArrayLike) -> FloatArray:
    """Unit quaternion (w, x, y, z) -> Z-Y-X Euler (roll, pitch, yaw) in rad.

    Pitch is in [-π/2, π/2]; roll and yaw in [-π, π]. At gimbal lock (|pitch| = π/2) the split
    between roll and yaw is not unique; the rotation is still reproduced exactly.
    """
    u = quat_normalize(q)
    w, x, y, z = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - x * z), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_ned_frd_to_enu_flu(q_ned_frd: ArrayLike) -> FloatArray:
    """Wire attitude (FRD in NED, e.g. ATTITUDE_QUATERNION.q) -> inside attitude (FLU in ENU)."""
    q = _quat(q_ned_frd, "q_ned_frd")
    return quat_normalize(quat_multiply(quat_multiply(Q_ENU_FROM_NED, q), Q_FRD_FROM_FLU))


def quat_enu_flu_to_ned_frd(q_enu_flu: ArrayLike) -> FloatArray:
    """Inside attitude (FLU in ENU) -> wire attitude (FRD in NED, for SET_ATTITUDE_TARGET.q).

    Uses T⁻¹ = T and D⁻¹ = D (as rotations, up to the quaternion sign fixed by normalisation).
    """
    q = _quat(q_enu_flu, "q_enu_flu")
    return quat_normalize(quat_multiply(quat_multiply(Q_ENU_FROM_NED, q), Q_FRD_FROM_FLU))


