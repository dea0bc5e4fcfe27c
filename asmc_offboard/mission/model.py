"""Mission model: segment kinds, the compiled ``Mission`` and its smooth reference primitives.

Pure math (no I/O): minimum-jerk legs, the speed-ramp time warp of trajectory segments and the
trajectory shapes (the control core's ``asmc_offboard.control.trajectories``). See the package docstring
for the file format and ``loader.py`` for validation.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from asmc_offboard.control import trajectories
from asmc_offboard.frames import wrap_pi
from asmc_offboard.mission.actions import MissionActions

ShapeFn = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class SegmentKind(str, Enum):
    TAKEOFF = "takeoff"
    GOTO = "goto"
    HOLD = "hold"
    TRAJECTORY = "trajectory"
    LAND = "land"


class Shape(str, Enum):
    RISING_CIRCLE = "rising_circle"
    CIRCLE = "circle"
    FIGURE_EIGHT = "figure_eight"
    LINE = "line"
    HELIX = "helix"


@dataclass(frozen=True)
class SafetyLimits:
    """Limits a flight must respect; a breach ends offboard into hold.

    geofence bounds are ENU metres relative to the mission origin, (min, max) per axis.
    min_altitude_m applies between the end of the takeoff and the start of the land segment.
    """

    geofence_x_m: tuple[float, float] = (-10.0, 10.0)
    geofence_y_m: tuple[float, float] = (-10.0, 10.0)
    geofence_z_m: tuple[float, float] = (-1.0, 10.0)
    max_tilt_rad: float = math.radians(35.0)
    max_speed_m_s: float = 3.0
    min_altitude_m: float = 0.3


@dataclass(frozen=True)
class Reference:
    """One sample of the mission reference, ENU world frame."""

    t_s: float
    pos_enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    acc_enu_m_s2: np.ndarray
    yaw_rad: float
    segment_index: int
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


@dataclass(frozen=True)
class Segment:
    """A compiled segment: starts at t0_s on the mission clock and lasts duration_s."""

    index: int
    kind: SegmentKind
    t0_s: float
    duration_s: float
    start_enu_m: np.ndarray
    end_enu_m: np.ndarray
    yaw_start_rad: float
    yaw_end_rad: float
    shape_fn: ShapeFn | None = None  # trajectory only: shape-local p, v, a at shape time tau
    ramp_s: float = 0.0
    handover_altitude_m: float | None = None  # land only

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s


@dataclass(frozen=True)
class Mission:
    """A validated, compiled mission: sample it with ``reference(t_s)``."""

    name: str
    source: str
    safety: SafetyLimits
    segments: tuple[Segment, ...]
    _starts: tuple[float, ...] = field(repr=False, default=())
    # timed actions (set_param, gripper, servo), on_refused and restore_params (actions.py)
    actions: MissionActions = field(default_factory=MissionActions)

    @property
    def duration_s(self) -> float:
        return self.segments[-1].t1_s if self.segments else 0.0

    @property
    def ends_with_land(self) -> bool:
        return bool(self.segments) and self.segments[-1].kind is SegmentKind.LAND

    def segment_at(self, t_s: float) -> Segment:
        i = max(0, min(len(self.segments) - 1, bisect_right(self._starts, t_s) - 1))
        return self.segments[i]

    def reference(self, t_s: float) -> Reference:
        """Reference at mission time t_s (clamped to [0, duration]); origin-relative ENU."""
        t = min(max(t_s, 0.0), self.duration_s)
        seg = self.segment_at(t)
        pos, vel, acc, yaw, yaw_rate, yaw_acc = _sample_segment(seg, t - seg.t0_s)
        return Reference(t, pos, vel, acc, yaw, seg.index, yaw_rate, yaw_acc)

    def sample(self, dt_s: float = 0.05) -> dict[str, np.ndarray]:
        """Arrays of the whole reference at dt_s (for previews and checks)."""
        ts = np.arange(0.0, self.duration_s + 0.5 * dt_s, dt_s)
        refs = [self.reference(float(t)) for t in ts]
        return {
            "t_s": ts,
            "pos_enu_m": np.array([r.pos_enu_m for r in refs]),
            "vel_enu_m_s": np.array([r.vel_enu_m_s for r in refs]),
            "acc_enu_m_s2": np.array([r.acc_enu_m_s2 for r in refs]),
            "yaw_rad": np.array([r.yaw_rad for r in refs]),
            "segment": np.array([r.segment_index for r in refs]),
        }


# ----------------------------------------------------------------------------- smooth primitives


def min_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk blend s(tau) on tau in [0, 1]: returns (s, ds/dtau, d2s/dtau2)."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


MIN_JERK_PEAK_SPEED = 1.875  # max ds/dtau: peak speed = 1.875 * distance / duration


def _warp(t: float, duration: float, ramp: float) -> tuple[float, float, float]:
    """Shape time tau(t) whose rate ramps 0 -> 1 -> 0 with zero slope at the ends.

    Returns (tau, dtau/dt, d2tau/dt2). With ramp = 0 the warp is the identity.
    """
    if ramp <= 0.0:
        return t, 1.0, 0.0
    t = min(max(t, 0.0), duration)
    half = 0.5 * ramp  # shape time lost in each ramp

    def ramp_in(u: float) -> tuple[float, float, float]:
        sig = u / ramp
        tau = ramp * (2.5 * sig**4 - 3.0 * sig**5 + sig**6)
        rate, drate, _ = min_jerk(sig)
        return tau, rate, drate / ramp

    if t < ramp:
        return ramp_in(t)
    if t <= duration - ramp:
        return t - half, 1.0, 0.0
    total = duration - ramp  # shape time covered by the whole segment
    tau_back, rate, drate = ramp_in(duration - t)
    return total - tau_back, rate, -drate


def _sample_segment(seg: Segment, t: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """(pos, vel, acc) ENU and (yaw, yaw rate, yaw acceleration) at t_s into the segment."""
    if seg.kind is SegmentKind.TRAJECTORY:
        if seg.shape_fn is None:
            raise ValueError(f"trajectory segment without a shape function: {seg!r}")
        tau, rate, drate = _warp(t, seg.duration_s, seg.ramp_s)
        p, v, a = seg.shape_fn(tau)
        return (seg.start_enu_m + p, v * rate, a * rate * rate + v * drate, seg.yaw_start_rad,
                0.0, 0.0)
    s, ds, dds = min_jerk(t / seg.duration_s)
    delta = seg.end_enu_m - seg.start_enu_m
    pos = seg.start_enu_m + s * delta
    vel = delta * ds / seg.duration_s
    acc = delta * dds / seg.duration_s**2
    dyaw = wrap_pi(seg.yaw_end_rad - seg.yaw_start_rad)
    yaw = seg.yaw_start_rad + s * dyaw
    return (pos, vel, acc, wrap_pi(yaw), dyaw * ds / seg.duration_s,
            dyaw * dds / seg.duration_s**2)


# ----------------------------------------------------------------------------- trajectory shapes


def shape_function(shape: Shape, p: dict[str, Any]) -> ShapeFn:
    """Shape-local (p, v, a) at shape time tau, with p(0) = 0 (placed at the segment start).

    The curves are the control core's (``asmc_offboard.control.trajectories``), so a mission and a
    ``simulate`` scenario see the same reference. rising_circle / helix / circle: the paper's
    scenario B family, x = r sin(wt), y = r (1 - cos wt), z = climb t (the circle's centre is r
    north of the start). figure_eight: x = a sin(wt), y = b sin(2wt) (size_y_m = b). line:
    constant velocity along direction_enu.
    """
    if shape in (Shape.RISING_CIRCLE, Shape.HELIX, Shape.CIRCLE):
        r = float(p["radius_m"])
        traj = trajectories.helix((0.0, r, 0.0), r, float(p["omega_rad_s"]),
                                  float(p.get("climb_m_s", 0.0)), -math.pi / 2)
    elif shape is Shape.FIGURE_EIGHT:
        traj = trajectories.figure_eight((0.0, 0.0, 0.0), float(p["size_x_m"]),
                                         2.0 * float(p["size_y_m"]), float(p["omega_rad_s"]))
    else:
        d = np.asarray(p["direction_enu"], dtype=float)
        traj = trajectories.line((0.0, 0.0, 0.0), d / np.linalg.norm(d) * float(p["speed_m_s"]))
    p0 = traj.vector(0.0)[0:3].copy()

    def fn(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = traj.vector(tau)
        return v[0:3] - p0, v[3:6], v[6:9]

    return fn
