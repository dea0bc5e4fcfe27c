"""Reference trajectories as typed objects: the paper's rising circle, circle, helix,
figure-eight, line and a fixed setpoint. Each evaluates r(t) in ENU (metres, seconds) with the
same compiled function the simulator uses, so missions and scenarios see identical references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asmc_offboard.core import layout as L
from asmc_offboard.core.reference import reference_at


@dataclass(frozen=True)
class RefSample:
    """r(t): position, velocity, acceleration (ENU) and yaw, yaw rate, yaw acceleration."""

    pos_enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    acc_enu_m_s2: np.ndarray
    yaw_rad: float
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0

    def as_vector(self) -> np.ndarray:
        """The 12-slot reference vector of the compiled controller (layout.R_*)."""
        return np.concatenate([self.pos_enu_m, self.vel_enu_m_s, self.acc_enu_m_s2,
                               [self.yaw_rad, self.yaw_rate_rad_s, self.yaw_acc_rad_s2]])


class Trajectory:
    """A reference r(t) defined by a compiled parameter vector (see core/reference.py)."""

    def __init__(self, params: np.ndarray) -> None:
        self.params = np.zeros(L.NRP)
        self.params[: len(params)] = params

    def vector(self, t_s: float) -> np.ndarray:
        out = np.zeros(L.NR)
        reference_at(self.params, float(t_s), out)
        return out

    def __call__(self, t_s: float) -> RefSample:
        v = self.vector(t_s)
        return RefSample(v[0:3], v[3:6], v[6:9], float(v[9]), float(v[10]), float(v[11]))

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """r(t) for an array of times: (len(t), 12)."""
        return np.array([self.vector(t) for t in np.asarray(t_s, dtype=float)])


def setpoint(position_m, yaw_rad: float = 0.0) -> Trajectory:
    x, y, z = position_m
    return Trajectory(np.array([L.REF_SETPOINT, x, y, z, yaw_rad]))


def helix(center_m, radius_m: float, omega_rad_s: float, climb_m_s: float = 0.0,
          phase_rad: float = -math.pi / 2, yaw_rad: float = 0.0) -> Trajectory:
    """x = cx + r cos(ωt + φ0), y = cy + r sin(ωt + φ0), z = z0 + climb·t."""
    cx, cy, z0 = center_m
    return Trajectory(np.array([L.REF_HELIX, cx, cy, z0, radius_m, omega_rad_s, phase_rad,
                                climb_m_s, yaw_rad]))


def rising_circle(center_m=(0.0, 1.0, 1.0), radius_m: float = 1.0, omega_rad_s: float = 0.5,
                  climb_m_s: float = 0.1, yaw_rad: float = 0.0) -> Trajectory:
    """The paper's scenario B: x = sin(0.5t), y = 1 − cos(0.5t), z = 1 + 0.1t with the defaults."""
    return helix(center_m, radius_m, omega_rad_s, climb_m_s, -math.pi / 2, yaw_rad)


def circle(center_m, radius_m: float, omega_rad_s: float, yaw_rad: float = 0.0) -> Trajectory:
    return helix(center_m, radius_m, omega_rad_s, 0.0, -math.pi / 2, yaw_rad)


def figure_eight(center_m, ax_m: float, ay_m: float, omega_rad_s: float,
                 yaw_rad: float = 0.0) -> Trajectory:
    """x = cx + ax sin ωt, y = cy + (ay/2) sin 2ωt, z constant (a lemniscate of Gerono)."""
    cx, cy, z = center_m
    return Trajectory(np.array([L.REF_FIGURE8, cx, cy, z, ax_m, ay_m, omega_rad_s, yaw_rad]))


def line(start_m, velocity_m_s, yaw_rad: float = 0.0) -> Trajectory:
    return Trajectory(np.array([L.REF_LINE, *start_m, *velocity_m_s, yaw_rad]))
