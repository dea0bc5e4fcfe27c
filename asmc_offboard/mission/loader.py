"""Mission files: parse and validate YAML into a compiled ``Mission``.

Every error is a ``MissionError`` naming the file, the segment (index and kind), the key and what
is allowed. The keys each segment kind and trajectory shape accept are ``SEGMENT_KEYS`` and
``SHAPE_KEYS``. Reading the file in ``load_mission`` is the only I/O.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from asmc_offboard.config import Bound, Section, parse_yaml_file
from asmc_offboard.errors import ConfigError, MissionError
from asmc_offboard.mission.actions import ACTION_KEYS, parse_actions
from asmc_offboard.mission.model import (
    MIN_JERK_PEAK_SPEED,
    Mission,
    SafetyLimits,
    Segment,
    SegmentKind,
    Shape,
    _sample_segment,
    shape_function,
)

# Each range written once: the checks below and the descriptions in SEGMENT_KEYS / SHAPE_KEYS
ALTITUDE_M = Bound(0.0, 100.0, lo_open=True)
CLIMB_SPEED_M_S = Bound(0.0, 5.0, lo_open=True)
YAW_DEG = Bound(-180.0, 180.0)
GOTO_SPEED_M_S = Bound(0.0, 10.0, lo_open=True)
LEG_DURATION_S = Bound(0.0, 600.0, lo_open=True)
TRAJECTORY_DURATION_S = Bound(0.0, 3600.0, lo_open=True)
LAND_SPEED_M_S = Bound(0.0, 2.0, lo_open=True)
HANDOVER_ALTITUDE_M = Bound(0.0, 2.0)
SHAPE_BOUNDS: dict[str, Bound] = {
    "radius_m": Bound(0.0, 100.0, lo_open=True), "omega_rad_s": Bound(0.0, 5.0, lo_open=True),
    "climb_m_s": Bound(-2.0, 2.0), "size_x_m": Bound(0.0, 100.0, lo_open=True),
    "size_y_m": Bound(0.0, 100.0, lo_open=True), "speed_m_s": Bound(0.0, 10.0, lo_open=True)}
MAX_TILT_DEG = Bound(0.0, 80.0, lo_open=True)
MAX_SPEED_M_S = Bound(0.0, 30.0, lo_open=True)
MIN_ALTITUDE_M = Bound(-10.0, 100.0)


def _num(bound: Bound, note: str = "") -> str:
    return f"number in {bound.text()}" + (f", {note}" if note else "")


_SHAPE_NUM = {k: _num(b) for k, b in SHAPE_BOUNDS.items()}

# key -> (required, description). The description is what an error message shows as "allowed".
SEGMENT_KEYS: dict[SegmentKind, dict[str, tuple[bool, str]]] = {
    SegmentKind.TAKEOFF: {
        "altitude_m": (True, _num(ALTITUDE_M, "metres above the origin")),
        "speed_m_s": (False, _num(CLIMB_SPEED_M_S, "peak climb speed (default 0.5)")),
        "yaw_deg": (False, _num(YAW_DEG)),
    },
    SegmentKind.GOTO: {
        "position_enu_m": (True, "list of 3 numbers [x_east, y_north, z_up], metres"),
        "speed_m_s": (False, _num(GOTO_SPEED_M_S, "peak speed (give speed_m_s or duration_s)")),
        "duration_s": (False, _num(LEG_DURATION_S) + " (give speed_m_s or duration_s)"),
        "yaw_deg": (False, _num(YAW_DEG)),
    },
    SegmentKind.HOLD: {
        "duration_s": (True, _num(LEG_DURATION_S)),
        "yaw_deg": (False, _num(YAW_DEG) + " (turns smoothly during the hold)"),
    },
    SegmentKind.TRAJECTORY: {
        "shape": (True, "one of " + ", ".join(s.value for s in Shape)),
        "duration_s": (True, _num(TRAJECTORY_DURATION_S, "including the ramps")),
        "ramp_s": (False, "number in [0, duration_s/2] (default 2), speed ramp in and out"),
    },
    SegmentKind.LAND: {
        "speed_m_s": (False, _num(LAND_SPEED_M_S, "peak descent speed (default 0.4)")),
        "handover_altitude_m": (
            False,
            _num(HANDOVER_ALTITUDE_M, "altitude above origin where the autopilot's LAND takes "
                                      "over (default 0.2)"),
        ),
    },
}

SHAPE_KEYS: dict[Shape, dict[str, tuple[bool, str]]] = {
    Shape.RISING_CIRCLE: {
        "radius_m": (True, _SHAPE_NUM["radius_m"]),
        "omega_rad_s": (True, _SHAPE_NUM["omega_rad_s"] + ", angular rate"),
        "climb_m_s": (True, _SHAPE_NUM["climb_m_s"]),
    },
    Shape.HELIX: {
        "radius_m": (True, _SHAPE_NUM["radius_m"]),
        "omega_rad_s": (True, _SHAPE_NUM["omega_rad_s"] + ", angular rate"),
        "climb_m_s": (True, _SHAPE_NUM["climb_m_s"]),
    },
    Shape.CIRCLE: {
        "radius_m": (True, _SHAPE_NUM["radius_m"]),
        "omega_rad_s": (True, _SHAPE_NUM["omega_rad_s"] + ", angular rate"),
    },
    Shape.FIGURE_EIGHT: {
        "size_x_m": (True, _SHAPE_NUM["size_x_m"] + ", half-width along x"),
        "size_y_m": (True, _SHAPE_NUM["size_y_m"] + ", half-height along y"),
        "omega_rad_s": (True, _SHAPE_NUM["omega_rad_s"] + ", rate of the x oscillation"),
    },
    Shape.LINE: {
        "direction_enu": (True, "list of 3 numbers, not all zero (normalised)"),
        "speed_m_s": (True, _SHAPE_NUM["speed_m_s"]),
    },
}


# ----------------------------------------------------------------------------- validation


class _Ctx:
    """Builds error messages: '<file>: segment 2 (goto): key 'speed_m_s': ...'."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, key: str, problem: str) -> MissionError:
        return MissionError(f"{self.source}: {where}: key '{key}': {problem}")

    def section(self, where: str, d: dict, prefix: str = "") -> Section:
        """``d`` read through config.Section (its rules), failing with this file's MissionError."""
        return Section(d, self.source, prefix,
                       lambda key, problem: self.fail(where, key, problem))


def _number(ctx: _Ctx, where: str, d: dict, key: str, bound: Bound,
            default: float | None = None) -> float:
    return ctx.section(where, d).within(key, bound, default)


def _vec3(ctx: _Ctx, where: str, d: dict, key: str) -> np.ndarray:
    return np.array(ctx.section(where, d).vector(key, 3), dtype=float)


def _check_keys(ctx: _Ctx, where: str, d: dict, allowed: dict[str, tuple[bool, str]]) -> None:
    for key in d:
        if key not in allowed:
            raise ctx.fail(where, str(key), "unknown key; allowed: " + ", ".join(sorted(allowed)))
    for key, (required, desc) in allowed.items():
        if required and key not in d:
            raise ctx.fail(where, key, f"missing; required: {desc}")


def _parse_safety(ctx: _Ctx, raw: Any) -> SafetyLimits:
    where = "safety"
    allowed = {"geofence_enu_m": (False, "{x: [min, max], y: [min, max], z: [min, max]}"),
               "max_tilt_deg": (False, _num(MAX_TILT_DEG)),
               "max_speed_m_s": (False, _num(MAX_SPEED_M_S)),
               "min_altitude_m": (False, _num(MIN_ALTITUDE_M))}
    if raw is None:
        return SafetyLimits()
    if not isinstance(raw, dict):
        raise ctx.fail(where, "safety", "must be a mapping of " + ", ".join(allowed))
    _check_keys(ctx, where, raw, allowed)
    d = SafetyLimits()
    fence = {"x": d.geofence_x_m, "y": d.geofence_y_m, "z": d.geofence_z_m}
    if "geofence_enu_m" in raw:
        g = raw["geofence_enu_m"]
        if not isinstance(g, dict) or set(g) - {"x", "y", "z"}:
            raise ctx.fail(where, "geofence_enu_m", f"{g!r}: allowed a mapping with keys x, y, z")
        axes = ctx.section(where, g, "geofence_enu_m")  # finite numbers, as everywhere
        for axis, lim in g.items():
            shaped = isinstance(lim, (list, tuple)) and len(lim) == 2
            lo, hi = axes.vector(str(axis), 2) if shaped else (0.0, 0.0)
            if not (shaped and lo < hi):
                raise ctx.fail(where, f"geofence_enu_m.{axis}",
                               f"{lim!r}: allowed [min, max] numbers with min < max (m)")
            fence[axis] = (lo, hi)
    tilt = _number(ctx, where, raw, "max_tilt_deg", MAX_TILT_DEG, math.degrees(d.max_tilt_rad))
    return SafetyLimits(
        geofence_x_m=fence["x"], geofence_y_m=fence["y"], geofence_z_m=fence["z"],
        max_tilt_rad=math.radians(tilt),
        max_speed_m_s=_number(ctx, where, raw, "max_speed_m_s", MAX_SPEED_M_S, d.max_speed_m_s),
        min_altitude_m=_number(ctx, where, raw, "min_altitude_m", MIN_ALTITUDE_M,
                               d.min_altitude_m),
    )


def _yaw(ctx: _Ctx, where: str, d: dict, current: float) -> float:
    if "yaw_deg" not in d:
        return current
    return math.radians(_number(ctx, where, d, "yaw_deg", YAW_DEG))


def _leg(ctx: _Ctx, where: str, d: dict, start: np.ndarray, end: np.ndarray,
         speed_default: float | None, speed_bound: Bound) -> float:
    """Duration of a min-jerk leg from its speed_m_s (peak, in ``speed_bound``) or duration_s."""
    speed_max = speed_bound.hi
    dist = float(np.linalg.norm(end - start))
    if "duration_s" in d:
        if "speed_m_s" in d:
            raise ctx.fail(where, "duration_s", "give either speed_m_s or duration_s, not both")
        dur = _number(ctx, where, d, "duration_s", LEG_DURATION_S)
        if dist > 0 and MIN_JERK_PEAK_SPEED * dist / dur > speed_max:
            raise ctx.fail(where, "duration_s", f"{dur:g} s gives a peak speed above "
                                                f"{speed_max:g} m/s; allowed >= "
                                                f"{MIN_JERK_PEAK_SPEED * dist / speed_max:.3g} s")
        return dur
    if speed_default is None and "speed_m_s" not in d:
        raise ctx.fail(where, "speed_m_s", "missing; give speed_m_s (m/s) or duration_s (s)")
    speed = _number(ctx, where, d, "speed_m_s", speed_bound, speed_default)
    return max(MIN_JERK_PEAK_SPEED * dist / speed, 1.0)


def _trajectory(ctx: _Ctx, where: str, d: dict, index: int, t0: float, start: np.ndarray,
                yaw: float) -> Segment:
    raw_shape = d["shape"]
    try:
        shape = Shape(raw_shape)
    except ValueError:
        raise ctx.fail(where, "shape", f"{raw_shape!r} unknown; allowed: "
                                       + ", ".join(s.value for s in Shape)) from None
    where = f"{where[:-1]}, {shape.value})"
    allowed = dict(SEGMENT_KEYS[SegmentKind.TRAJECTORY])
    allowed.update(SHAPE_KEYS[shape])
    _check_keys(ctx, where, d, allowed)
    params: dict[str, Any] = {}
    for key in SHAPE_KEYS[shape]:
        if key == "direction_enu":
            vec = _vec3(ctx, where, d, key)
            if np.linalg.norm(vec) < 1e-9:
                raise ctx.fail(where, key, "is all zero; allowed a non-zero direction [x, y, z]")
            params[key] = vec
        else:
            params[key] = _number(ctx, where, d, key, SHAPE_BOUNDS[key])
    duration = _number(ctx, where, d, "duration_s", TRAJECTORY_DURATION_S)
    ramp = _number(ctx, where, d, "ramp_s", Bound(0.0, duration / 2.0), min(2.0, duration / 2.0))
    fn = shape_function(shape, params)
    _, v0, a0 = fn(0.0)
    if ramp == 0.0 and (np.linalg.norm(v0) > 1e-9 or np.linalg.norm(a0) > 1e-9):
        raise ctx.fail(where, "ramp_s", "0 would step the reference velocity/acceleration at the "
                                        "segment start; allowed (0, duration_s/2]")
    seg = Segment(index, SegmentKind.TRAJECTORY, t0, duration, start, start, yaw, yaw, fn, ramp)
    end = _sample_segment(seg, duration)[0]
    return Segment(index, SegmentKind.TRAJECTORY, t0, duration, start, end, yaw, yaw, fn, ramp)


def _build_segment(ctx: _Ctx, index: int, raw: Any, t0: float, start: np.ndarray,
                   yaw: float, origin_z: float) -> Segment:
    if not isinstance(raw, dict):
        raise ctx.fail(f"segment {index}", "kind", f"{raw!r}: each segment must be a mapping with "
                                                   "a 'kind'")
    raw_kind = raw.get("kind")
    try:
        kind = SegmentKind(raw_kind)
    except ValueError:
        raise ctx.fail(f"segment {index}", "kind", f"{raw_kind!r} unknown; allowed: "
                       + ", ".join(k.value for k in SegmentKind)) from None
    where = f"segment {index} ({kind.value})"
    body = {k: v for k, v in raw.items() if k != "kind"}
    if kind is SegmentKind.TRAJECTORY:
        return _trajectory(ctx, where, body, index, t0, start, yaw)
    _check_keys(ctx, where, body, SEGMENT_KEYS[kind])
    yaw_end = _yaw(ctx, where, body, yaw)
    handover = None
    if kind is SegmentKind.TAKEOFF:
        alt = _number(ctx, where, body, "altitude_m", ALTITUDE_M)
        end = np.array([start[0], start[1], origin_z + alt])
        dur = _leg(ctx, where, body, start, end, 0.5, CLIMB_SPEED_M_S)
    elif kind is SegmentKind.GOTO:
        end = _vec3(ctx, where, body, "position_enu_m")
        dur = _leg(ctx, where, body, start, end, None, GOTO_SPEED_M_S)
    elif kind is SegmentKind.HOLD:
        end = start.copy()
        dur = _number(ctx, where, body, "duration_s", LEG_DURATION_S)
    else:  # LAND
        handover = _number(ctx, where, body, "handover_altitude_m", HANDOVER_ALTITUDE_M, 0.2)
        end = np.array([start[0], start[1], origin_z + handover])
        dur = _leg(ctx, where, body, start, end, 0.4, LAND_SPEED_M_S)
    return Segment(index, kind, t0, dur, start, end, yaw, yaw_end, handover_altitude_m=handover)


def _check_order(ctx: _Ctx, segs: list[Segment]) -> None:
    if not segs:
        raise ctx.fail("segments", "segments", "empty; allowed a list starting with a takeoff")
    if segs[0].kind is not SegmentKind.TAKEOFF:
        raise ctx.fail(f"segment 0 ({segs[0].kind.value})", "kind",
                       "the first segment must be 'takeoff'")
    for s in segs[1:]:
        if s.kind is SegmentKind.TAKEOFF:
            raise ctx.fail(f"segment {s.index} (takeoff)", "kind",
                           "only segment 0 may be a takeoff")
    for s in segs[:-1]:
        if s.kind is SegmentKind.LAND:
            raise ctx.fail(f"segment {s.index} (land)", "kind", "land must be the last segment")


def _check_inside(ctx: _Ctx, mission: Mission) -> None:
    """Reject a mission whose reference leaves the geofence or exceeds the speed limit."""
    lim = mission.safety
    fence = np.array([lim.geofence_x_m, lim.geofence_y_m, lim.geofence_z_m])
    for seg in mission.segments:
        ts = np.linspace(seg.t0_s, seg.t1_s, max(int(seg.duration_s / 0.05), 2))
        for t in ts:
            ref = mission.reference(float(t))
            outside = (ref.pos_enu_m < fence[:, 0]) | (ref.pos_enu_m > fence[:, 1])
            if outside.any():
                axis = "xyz"[int(np.argmax(outside))]
                raise ctx.fail(f"segment {seg.index} ({seg.kind.value})", "geofence_enu_m",
                               f"the reference leaves the geofence on {axis} at t = {t:.2f} s "
                               f"(position {np.round(ref.pos_enu_m, 3).tolist()} m, fence "
                               f"{axis}: {fence['xyz'.index(axis)].tolist()})")
            speed = float(np.linalg.norm(ref.vel_enu_m_s))
            if speed > lim.max_speed_m_s + 1e-9:
                raise ctx.fail(f"segment {seg.index} ({seg.kind.value})", "max_speed_m_s",
                               f"the reference reaches {speed:.2f} m/s at t = {t:.2f} s, above "
                               f"safety.max_speed_m_s = {lim.max_speed_m_s:g}")


def compile_mission(raw: Any, source: str = "<mission>", *, check_fence: bool = True) -> Mission:
    """Validate a parsed mission document and compile it into a ``Mission``.

    check_fence=False skips the compile-time geofence / speed check (a test uses it to fly a
    mission that deliberately breaches the fence, to exercise the in-flight safety hold).
    """
    ctx = _Ctx(source)
    top = {"name": (False, "string"), "description": (False, "string"),
           "safety": (False, "mapping"), "segments": (True, "list of segments"),
           "allow_geofence_breach": (False, "boolean (tests only: skip the compile-time check)"),
           "actions": (False, "list of timed actions, each at_s or at_segment and one of "
                              + ", ".join(k for k in ACTION_KEYS if not k.startswith("at_"))),
           "on_refused": (False, "continue or hold (what a refused action does)"),
           "restore_params": (False, "boolean (default true): set the actions' parameters back "
                                     "after the flight")}
    if not isinstance(raw, dict):
        raise ctx.fail("top level", "segments", "the file must be a mapping with 'segments'")
    _check_keys(ctx, "top level", raw, top)
    if not isinstance(raw["segments"], list):
        raise ctx.fail("top level", "segments", "must be a list of segments")
    safety = _parse_safety(ctx, raw.get("safety"))
    segs: list[Segment] = []
    pos, yaw, t = np.zeros(3), 0.0, 0.0
    for i, s in enumerate(raw["segments"]):
        seg = _build_segment(ctx, i, s, t, pos, yaw, 0.0)
        segs.append(seg)
        pos, yaw, t = seg.end_enu_m.copy(), seg.yaw_end_rad, seg.t1_s
    _check_order(ctx, segs)
    starts = tuple(s.t0_s for s in segs)
    actions = parse_actions(ctx, raw, starts, segs[-1].t1_s)
    mission = Mission(str(raw.get("name", Path(source).stem)), source, safety, tuple(segs),
                      starts, actions)
    if check_fence and not raw.get("allow_geofence_breach", False):
        _check_inside(ctx, mission)
    return mission


def load_mission(path: str | Path) -> Mission:
    """Read and compile a mission YAML file; errors name the file, segment and key."""
    p = Path(path)
    try:
        raw = parse_yaml_file(p)
    except ConfigError as exc:  # the file itself: unreadable, not text, not YAML
        raise MissionError(str(exc)) from None  # "path[:line:col]: problem", one line
    return compile_mission(raw, str(p))
