"""Plant profiles: the true (time-varying) mass and the disturbance accelerations μ(t).

A `PlantProfile` is what the controller does not know: payload carried and discharged, wind-like
sinusoids and steps (docs/model.md#scenarios). It packs into the compiled simulator's profile vector.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from asmc_offboard.core.layout import NPR, PR_DIST, PR_M0, PR_M1, PR_T0, PR_T1

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class AxisDisturbance:
    """μ(t) = amp sin(omega t + phase) + offset + step·[t ≥ t_step]; m/s² (x, y, z) or rad/s²."""

    amp: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    offset: float = 0.0
    step: float = 0.0
    t_step: float = 0.0

    def at(self, t_s: float) -> float:
        v = self.amp * np.sin(self.omega * t_s + self.phase) + self.offset
        return float(v + (self.step if t_s >= self.t_step else 0.0))


@dataclass(frozen=True)
class PlantProfile:
    """Mass schedule (start_kg until ramp_start_s, linear to end_kg at ramp_end_s) and μ(t)."""

    start_kg: float
    end_kg: float
    ramp_start_s: float = 0.0
    ramp_end_s: float = 0.0
    disturbance: dict[str, AxisDisturbance] = field(default_factory=dict)

    @classmethod
    def nominal(cls, mass_kg: float) -> PlantProfile:
        """The undisturbed plant at its nominal mass."""
        return cls(start_kg=mass_kg, end_kg=mass_kg)

    def mass_kg(self, t_s: float) -> float:
        if t_s <= self.ramp_start_s:
            return self.start_kg
        if t_s >= self.ramp_end_s:
            return self.end_kg
        f = (t_s - self.ramp_start_s) / (self.ramp_end_s - self.ramp_start_s)
        return self.start_kg + f * (self.end_kg - self.start_kg)

    def disturbance_at(self, t_s: float) -> np.ndarray:
        """μ(t) as (6,): x, y, z [m/s²], roll, pitch, yaw [rad/s²]."""
        return np.array([self.disturbance.get(a, AxisDisturbance()).at(t_s) for a in AXES])

    def pack(self) -> np.ndarray:
        """The compiled simulator's profile vector (layout.PR_*)."""
        pr = np.zeros(NPR)
        pr[PR_M0], pr[PR_T0], pr[PR_T1], pr[PR_M1] = (
            self.start_kg, self.ramp_start_s, max(self.ramp_end_s, self.ramp_start_s), self.end_kg)
        for j, axis in enumerate(AXES):
            d = self.disturbance.get(axis, AxisDisturbance())
            pr[PR_DIST + 6 * j: PR_DIST + 6 * j + 6] = (
                d.amp, d.omega, d.phase, d.offset, d.step, d.t_step if d.step != 0.0 else 0.0)
        return pr
