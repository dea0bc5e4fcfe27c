"""Mission files: validation messages (file, segment, key, allowed) and the compiled reference."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from asmc_offboard.errors import MissionError
from asmc_offboard.mission import (
    SegmentKind,
    _warp,
    compile_mission,
    load_mission,
    min_jerk,
)

MISSIONS = Path(__file__).resolve().parents[2] / "configs" / "missions"

BASE = [{"kind": "takeoff", "altitude_m": 1.0},
        {"kind": "hold", "duration_s": 1.0},
        {"kind": "land"}]


def mission_with(segment: dict, index: int = 2) -> dict:
    segs = [dict(s) for s in BASE]
    segs.insert(index, segment)
    return {"name": "t", "segments": segs}


# (document, message fragments that must all appear)
ERROR_CASES = [
    (mission_with({"kind": "jump"}), ["m.yaml", "segment 2", "key 'kind'", "'jump' unknown",
                                      "allowed: takeoff, goto, hold, trajectory, land"]),
    (mission_with({"kind": "goto", "position_enu_m": [1, 2]}),
     ["segment 2 (goto)", "key 'position_enu_m'", "must be a list of 3 numbers"]),
    (mission_with({"kind": "goto", "position_enu_m": [1, 1, 1]}),
     ["segment 2 (goto)", "key 'speed_m_s'", "give speed_m_s (m/s) or duration_s"]),
    (mission_with({"kind": "goto", "position_enu_m": [1, 1, 1], "speed_m_s": 50}),
     ["segment 2 (goto)", "key 'speed_m_s'", "= 50 is out of range; allowed: (0, 10]"]),
    (mission_with({"kind": "goto", "position_enu_m": [1, 1, 1], "duration_s": 0.1}),
     ["segment 2 (goto)", "key 'duration_s'", "peak speed above 10 m/s"]),
    (mission_with({"kind": "hold", "duration_s": 1, "speed": 3}),
     ["segment 2 (hold)", "key 'speed'", "unknown key; allowed: duration_s, yaw_deg"]),
    (mission_with({"kind": "hold"}), ["segment 2 (hold)", "key 'duration_s'", "missing"]),
    (mission_with({"kind": "hold", "duration_s": "long"}),
     ["segment 2 (hold)", "key 'duration_s'", "must be a number, got 'long'"]),
    (mission_with({"kind": "trajectory", "shape": "square", "duration_s": 5}),
     ["segment 2 (trajectory)", "key 'shape'", "'square' unknown",
      "rising_circle, circle, figure_eight, line, helix"]),
    (mission_with({"kind": "trajectory", "shape": "circle", "duration_s": 5, "radius_m": 1}),
     ["segment 2 (trajectory, circle)", "key 'omega_rad_s'", "missing"]),
    (mission_with({"kind": "trajectory", "shape": "circle", "duration_s": 5, "radius_m": 1,
                   "omega_rad_s": 0.5, "ramp_s": 0}),
     ["segment 2 (trajectory, circle)", "key 'ramp_s'", "would step the reference velocity"]),
    (mission_with({"kind": "trajectory", "shape": "line", "duration_s": 5,
                   "direction_enu": [0, 0, 0], "speed_m_s": 1}),
     ["segment 2 (trajectory, line)", "key 'direction_enu'", "all zero"]),
    (mission_with({"kind": "takeoff", "altitude_m": 2}),
     ["segment 2 (takeoff)", "key 'kind'", "only segment 0 may be a takeoff"]),
    (mission_with({"kind": "land"}, index=1),
     ["segment 1 (land)", "key 'kind'", "land must be the last segment"]),
    ({"segments": [{"kind": "hold", "duration_s": 1}]},
     ["segment 0 (hold)", "key 'kind'", "the first segment must be 'takeoff'"]),
    ({"segments": []}, ["key 'segments'", "empty"]),
    ({"segment": []}, ["top level", "key 'segment'", "unknown key"]),
    ({"segments": BASE, "safety": {"max_tilt_deg": 95}},
     ["safety", "key 'max_tilt_deg'", "allowed: (0, 80]"]),
    (mission_with({"kind": "hold", "duration_s": float("inf")}),
     ["segment 2 (hold)", "key 'duration_s'", "= inf is not a finite number"]),
    (mission_with({"kind": "goto", "position_enu_m": [1, float("nan"), 1], "speed_m_s": 1}),
     ["segment 2 (goto)", "key 'position_enu_m.1'", "not a finite number"]),
    ({"segments": BASE, "safety": {"geofence_enu_m": {"x": [-5, float("inf")]}}},
     ["safety", "key 'geofence_enu_m.x.1'", "= inf is not a finite number"]),
    ({"segments": BASE, "safety": {"geofence_enu_m": {"x": [3, -3]}}},
     ["safety", "key 'geofence_enu_m.x'", "min < max"]),
    (mission_with({"kind": "goto", "position_enu_m": [8, 0, 1], "speed_m_s": 1}) | {
        "safety": {"geofence_enu_m": {"x": [-5, 5]}}},
     ["segment 2 (goto)", "key 'geofence_enu_m'", "leaves the geofence on x"]),
    (mission_with({"kind": "goto", "position_enu_m": [4, 0, 1], "speed_m_s": 2.5}) | {
        "safety": {"max_speed_m_s": 2.0}},
     ["segment 2 (goto)", "key 'max_speed_m_s'", "above safety.max_speed_m_s = 2"]),
]


@pytest.mark.parametrize("doc, fragments", ERROR_CASES,
                         ids=[f"case{i}" for i in range(len(ERROR_CASES))])
def test_that_a_bad_mission_names_file_segment_key_and_allowed_values(tmp_path, doc, fragments):
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(MissionError) as err:
        load_mission(path)
    msg = str(err.value)
    assert str(path) in msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_that_unreadable_and_non_yaml_files_are_named(tmp_path):
    with pytest.raises(MissionError, match="nope.yaml: cannot be read"):
        load_mission(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("segments: [\n")
    with pytest.raises(MissionError, match=r"bad.yaml:2:1: is not valid YAML: "):
        load_mission(bad)


def test_that_min_jerk_has_zero_rate_at_the_ends_and_peak_speed_1_875():
    assert min_jerk(0.0) == (0.0, 0.0, 0.0)
    s, ds, dds = min_jerk(1.0)
    assert (s, ds, dds) == (1.0, 0.0, 0.0)
    assert min_jerk(0.5)[1] == pytest.approx(1.875)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)


def test_that_the_time_warp_ramps_rate_smoothly_and_is_identity_in_the_middle():
    tau, rate, drate = _warp(0.0, 10.0, 2.0)
    assert (tau, rate, drate) == (0.0, 0.0, 0.0)
    assert _warp(5.0, 10.0, 2.0) == (4.0, 1.0, 0.0)
    tau_end, rate_end, _ = _warp(10.0, 10.0, 2.0)
    assert tau_end == pytest.approx(8.0) and rate_end == pytest.approx(0.0)
    # continuity of tau and its rate across the ramp boundaries
    for t in (2.0, 8.0):
        a, b = _warp(t - 1e-7, 10.0, 2.0), _warp(t + 1e-7, 10.0, 2.0)
        assert a[0] == pytest.approx(b[0], abs=1e-6) and a[1] == pytest.approx(b[1], abs=1e-5)


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.name)
def test_that_bundled_missions_compile_to_a_continuous_reference(path):
    m = load_mission(path)
    assert m.segments[0].kind is SegmentKind.TAKEOFF
    d = m.sample(0.002)
    p, v, a = d["pos_enu_m"], d["vel_enu_m_s"], d["acc_enu_m_s2"]
    assert np.allclose(p[0], 0.0) and np.allclose(v[0], 0.0) and np.allclose(v[-1], 0.0, atol=1e-6)
    # velocity and acceleration are the derivatives (trapezoid rule) and never jump
    assert np.abs(np.diff(p, axis=0) / 0.002 - 0.5 * (v[1:] + v[:-1])).max() < 1e-3
    assert np.abs(np.diff(v, axis=0) / 0.002 - 0.5 * (a[1:] + a[:-1])).max() < 1e-2
    assert np.abs(np.diff(v, axis=0)).max() < 0.01
    assert np.abs(np.diff(a, axis=0)).max() < 0.05


def test_that_the_rising_circle_segment_follows_the_papers_curve_after_its_ramp():
    doc = {"segments": [
        {"kind": "takeoff", "altitude_m": 1.0},
        {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0, "omega_rad_s": 0.5,
         "climb_m_s": 0.1, "duration_s": 20.0, "ramp_s": 2.0},
        {"kind": "land"}]}
    m = compile_mission(doc, "inline")
    seg = m.segments[1]
    t = seg.t0_s + 10.0  # 9 s of shape time after the ramp's 1 s lag
    ref = m.reference(t)
    tau = 9.0
    expect = np.array([math.sin(0.5 * tau), 1 - math.cos(0.5 * tau), 1.0 + 0.1 * tau])
    assert ref.pos_enu_m == pytest.approx(expect, abs=1e-9)
    assert ref.vel_enu_m_s == pytest.approx([0.5 * math.cos(0.5 * tau),
                                             0.5 * math.sin(0.5 * tau), 0.1], abs=1e-9)
    assert ref.acc_enu_m_s2 == pytest.approx([-0.25 * math.sin(0.5 * tau),
                                              0.25 * math.cos(0.5 * tau), 0.0], abs=1e-9)
    assert ref.segment_index == 1
    assert m.ends_with_land and m.segments[-1].handover_altitude_m == 0.2


def test_that_goto_duration_follows_its_peak_speed_and_yaw_turns_smoothly():
    m = compile_mission({"segments": [
        {"kind": "takeoff", "altitude_m": 2.0, "speed_m_s": 1.0},
        {"kind": "goto", "position_enu_m": [3.0, 4.0, 2.0], "speed_m_s": 1.0, "yaw_deg": 90}]})
    takeoff, goto = m.segments
    assert takeoff.duration_s == pytest.approx(1.875 * 2.0 / 1.0)
    assert goto.duration_s == pytest.approx(1.875 * 5.0)
    mid = m.reference(goto.t0_s + goto.duration_s / 2)
    assert np.linalg.norm(mid.vel_enu_m_s) == pytest.approx(1.0)
    assert mid.yaw_rad == pytest.approx(math.pi / 4)
    assert m.reference(m.duration_s).pos_enu_m == pytest.approx([3.0, 4.0, 2.0])
    assert not m.ends_with_land
