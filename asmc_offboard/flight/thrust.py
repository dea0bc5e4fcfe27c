"""Collective force [N] -> normalised thrust [0..1] for SET_ATTITUDE_TARGET (docs/mavlink.md).

Both autopilots (PX4 always, ArduPilot with GUID_OPTIONS bit 3) read the thrust field as raw
collective thrust, 0 = none, 1 = full, and hover at their hover-thrust parameter (`MPC_THR_HOVER`,
`MOT_THST_HOVER`). Assuming thrust linear in the normalised command around hover:

    thrust_norm = T_hover * u1 / (m0 * g)

so u1 = m0 g (the nominal weight) maps to exactly T_hover. A heavier true vehicle (payload) is an
uncertainty the ASMC absorbs, exactly as in the paper's scenario C.

Tilt compensation: the outer loop's u1 points along the *desired* body z axis. While the attitude
loop is still turning the vehicle, the vertical force is u1 * cos(φ)cos(θ) of the *measured*
attitude. With compensation on, the commanded force is m0 (u_z + g) / (cos φ cos θ)_measured, so the
vertical force equals what the z channel asked for during attitude transients; at steady state
(measured = desired tilt) it equals u1. The divisor is floored at cos(tilt_comp_max_rad).

Saturation clips thrust_norm to [thrust_min_norm, thrust_max_norm] and reports which side was hit,
so the control loop can freeze the outer loop's integrators (anti-windup, see pilot.py).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Saturation(enum.Enum):
    NONE = 0
    LOW = -1
    HIGH = 1


@dataclass(frozen=True)
class ThrustMap:
    """Normalised-thrust model of one vehicle: hover point and saturation limits."""

    hover_thrust_norm: float  # the autopilot's hover thrust parameter, (0, 1)
    mass_nominal_kg: float  # m0, the controller's nominal mass
    g_m_s2: float = 9.81
    thrust_min_norm: float = 0.05
    thrust_max_norm: float = 0.95
    tilt_comp_max_rad: float = 1.0  # cos floor for tilt compensation

    def __post_init__(self) -> None:
        if not 0.0 < self.hover_thrust_norm < 1.0:
            raise ValueError(f"hover_thrust_norm = {self.hover_thrust_norm!r}; allowed (0, 1)")
        if self.mass_nominal_kg <= 0.0 or self.g_m_s2 <= 0.0:
            raise ValueError("mass_nominal_kg and g_m_s2 must be > 0")
        if not 0.0 <= self.thrust_min_norm < self.hover_thrust_norm < self.thrust_max_norm <= 1.0:
            raise ValueError(
                f"need 0 <= thrust_min_norm ({self.thrust_min_norm}) < hover_thrust_norm "
                f"({self.hover_thrust_norm}) < thrust_max_norm ({self.thrust_max_norm}) <= 1")
        if not 0.0 <= self.tilt_comp_max_rad < math.pi / 2:
            raise ValueError(f"tilt_comp_max_rad = {self.tilt_comp_max_rad!r}; allowed [0, pi/2)")

    @property
    def weight_n(self) -> float:
        return self.mass_nominal_kg * self.g_m_s2

    def force_to_norm(self, thrust_n: float) -> float:
        """Unsaturated normalised thrust for a collective force in newtons."""
        return self.hover_thrust_norm * thrust_n / self.weight_n

    def norm_to_force(self, thrust_norm: float) -> float:
        """Collective force in newtons the model predicts for a normalised thrust."""
        return thrust_norm * self.weight_n / self.hover_thrust_norm

    @property
    def max_force_n(self) -> float:
        return self.norm_to_force(self.thrust_max_norm)


@dataclass(frozen=True)
class ThrustCommand:
    """One mapped thrust command."""

    thrust_norm: float  # what goes on the wire, saturated
    thrust_n: float  # the force thrust_norm stands for (after compensation and saturation)
    thrust_request_n: float  # the force asked for before saturation
    saturation: Saturation


def tilt_compensated_force_n(vertical_force_n: float, roll_rad: float, pitch_rad: float,
                             tilt_max_rad: float) -> float:
    """Collective force whose vertical component is vertical_force_n at the measured tilt."""
    cos_tilt = math.cos(roll_rad) * math.cos(pitch_rad)
    return vertical_force_n / max(cos_tilt, math.cos(tilt_max_rad))


def map_thrust(tmap: ThrustMap, u1_n: float, acc_z_cmd_m_s2: float | None = None,
               roll_rad: float = 0.0, pitch_rad: float = 0.0) -> ThrustCommand:
    """Map the outer loop's force to the wire's normalised thrust.

    u1_n: the converter's collective force [N]. acc_z_cmd_m_s2: the z channel's commanded
    acceleration u_z (ENU, up positive) -- when given, the force is tilt-compensated with the
    measured roll/pitch [rad]; when None, u1_n is used as is.
    """
    if acc_z_cmd_m_s2 is None:
        request = float(u1_n)
    else:
        vertical = tmap.mass_nominal_kg * (acc_z_cmd_m_s2 + tmap.g_m_s2)
        request = tilt_compensated_force_n(vertical, roll_rad, pitch_rad, tmap.tilt_comp_max_rad)
    norm = tmap.force_to_norm(request)
    if norm > tmap.thrust_max_norm:
        sat, norm = Saturation.HIGH, tmap.thrust_max_norm
    elif norm < tmap.thrust_min_norm:
        sat, norm = Saturation.LOW, tmap.thrust_min_norm
    else:
        sat = Saturation.NONE
    return ThrustCommand(norm, tmap.norm_to_force(norm), request, sat)
