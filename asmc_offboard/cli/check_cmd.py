"""`asmc-offboard check MISSION`: validate a mission and preview it, without flying.

Prints each segment (timing, start and end, peak speed and acceleration), checks the reference
against the controller's converter limits (horizontal / vertical acceleration, tilt) and the
mission's safety limits, and writes a preview figure (3-D path, position, speed and acceleration
against time). Exit codes: 0 valid and feasible, 1 valid but infeasible for the controller limits,
2 invalid (the error names file, segment and key).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from asmc_offboard.cli.extras import optional
from asmc_offboard.cli.paths import output_file
from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_VEHICLE, mission_path
from asmc_offboard.mission import Mission, load_mission


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="validate a mission and write a preview plot (no flight)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", help="mission YAML file, or the name of a bundled mission")
    p.add_argument("--out", type=Path, default=None,
                   help="preview PNG path (default out/check/<mission>.png)")
    p.add_argument("--no-plot", action="store_true", help="validate only")
    p.add_argument("--config", type=Path, default=None,
                   help="controller config, for its limits (default: the bundled controller.yaml)")
    p.add_argument("--vehicle", type=Path, default=None,
                   help="vehicle config, for its g (default: the bundled vehicle_os4.yaml)")
    p.set_defaults(func=run)


def feasibility(mission: Mission, acc_xy_max: float, acc_z_min: float, acc_z_max: float,
                tilt_max_rad: float, g: float) -> tuple[dict[str, float], list[str]]:
    """Peak reference demands and the list of limits they exceed (empty: feasible)."""
    d = mission.sample(0.02)
    acc, vel = d["acc_enu_m_s2"], d["vel_enu_m_s"]
    a_xy = np.linalg.norm(acc[:, 0:2], axis=1)
    tilt = np.arctan2(a_xy, acc[:, 2] + g)
    peaks = {"speed_m_s": float(np.max(np.linalg.norm(vel, axis=1))),
             "acc_xy_m_s2": float(np.max(a_xy)), "acc_z_min_m_s2": float(np.min(acc[:, 2])),
             "acc_z_max_m_s2": float(np.max(acc[:, 2])), "tilt_rad": float(np.max(tilt))}
    problems = []
    if peaks["acc_xy_m_s2"] > acc_xy_max:
        problems.append(f"horizontal acceleration {peaks['acc_xy_m_s2']:.2f} m/s^2 > converter "
                        f"limit {acc_xy_max:g}")
    if peaks["acc_z_max_m_s2"] > acc_z_max or peaks["acc_z_min_m_s2"] < acc_z_min:
        problems.append(f"vertical acceleration outside [{acc_z_min:g}, {acc_z_max:g}] m/s^2")
    limit = min(tilt_max_rad, mission.safety.max_tilt_rad)
    if peaks["tilt_rad"] > limit:
        problems.append(f"needs {math.degrees(peaks['tilt_rad']):.1f} deg of tilt > "
                        f"{math.degrees(limit):.1f} deg")
    return peaks, problems


def run(args: argparse.Namespace) -> int:
    # MissionError -> exit 2 with file/segment/key
    mission = load_mission(mission_path(args.mission))
    lim = load_controller(args.config or DEFAULT_CONTROLLER).asmc.limits
    g = load_vehicle(args.vehicle or DEFAULT_VEHICLE).g_m_s2
    s = mission.safety
    print(f"mission '{mission.name}' ({mission.source}): {len(mission.segments)} segments, "
          f"{mission.duration_s:.1f} s")
    print(f"safety: fence x {_span(s.geofence_x_m)} y {_span(s.geofence_y_m)} z "
          f"{_span(s.geofence_z_m)} m, tilt <= {math.degrees(s.max_tilt_rad):.0f} deg, "
          f"speed <= {s.max_speed_m_s:g} m/s, altitude >= {s.min_altitude_m:g} m")
    print(f"{'#':>2} {'kind':<10} {'t0 s':>7} {'dur s':>7}  {'start ENU m':<22} {'end ENU m':<22}")
    for seg in mission.segments:
        print(f"{seg.index:>2} {seg.kind.value:<10} {seg.t0_s:7.2f} {seg.duration_s:7.2f}  "
              f"{_v(seg.start_enu_m):<22} {_v(seg.end_enu_m):<22}")
    _print_actions(mission)
    peaks, problems = feasibility(mission, lim.acc_xy_max_m_s2, lim.acc_z_min_m_s2,
                                  lim.acc_z_max_m_s2, lim.tilt_max_rad, g)
    print(f"peaks: speed {peaks['speed_m_s']:.2f} m/s, horizontal acc "
          f"{peaks['acc_xy_m_s2']:.2f} m/s^2, vertical acc [{peaks['acc_z_min_m_s2']:.2f}, "
          f"{peaks['acc_z_max_m_s2']:.2f}] m/s^2, tilt {math.degrees(peaks['tilt_rad']):.1f} deg")
    if not args.no_plot:
        out = output_file(args.out or Path("out") / "check" / f"{Path(args.mission).stem}.png",
                          "--out")
        plots = optional("asmc_offboard.sim.plots", "the preview figure", "pass --no-plot")
        print(f"preview: {plots.plot_mission_preview(mission, out)}")
    for prob in problems:
        print(f"INFEASIBLE: {prob}")
    print("OK" if not problems else "mission is valid but infeasible for the controller limits")
    return 0 if not problems else 1


def _print_actions(mission: Mission) -> None:
    """The mission's timed actions (validated with the file), when it has any."""
    spec = mission.actions
    if not spec.actions:
        return
    print(f"actions: {len(spec.actions)}, on_refused {spec.on_refused.value}, restore_params "
          f"{str(spec.restore_params).lower()}")
    for a in spec.actions:
        when = (f"segment {a.at_segment} start" if a.at_segment is not None else "at_s")
        print(f"{a.index:>2} {a.kind.value:<10} {a.due_s:7.2f}  {a.what} ({when})")


def _span(lo_hi) -> str:
    """A fence interval as plain numbers: [-2, 2] (not [np.float64(-2.0), ...])."""
    return "[" + ", ".join(f"{float(x):g}" for x in lo_hi) + "]"


def _v(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:6.2f}" for x in v) + "]"
