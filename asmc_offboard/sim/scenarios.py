"""The paper's three scenarios (docs/model.md#scenarios), loaded from `configs/scenarios.yaml`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from asmc_offboard.config import Section, read_yaml
from asmc_offboard.control import trajectories as tr
from asmc_offboard.errors import ConfigError
from asmc_offboard.sim.profiles import AXES, AxisDisturbance, PlantProfile

SCENARIO_NAMES = ("A", "B", "C")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    dt_s: float
    steady_state_from_s: float
    reference: tr.Trajectory
    reference_kind: str
    profile: PlantProfile


def _reference(sec: Section) -> tuple[tr.Trajectory, str]:
    kind = sec.choice("kind", ("setpoint", "rising_circle", "circle", "figure_eight", "line"))
    yaw = sec.number("yaw_rad", -3.2, 3.2, default=0.0)
    if kind == "setpoint":
        return tr.setpoint(sec.vector("position_m", 3), yaw), kind
    if kind in ("rising_circle", "circle"):
        center = sec.vector("center_m", 3)
        radius = sec.number("radius_m", 0.0, 1e3, lo_open=True)
        omega = sec.number("omega_rad_s", -10.0, 10.0)
        climb = sec.number("climb_m_s", -10.0, 10.0, default=0.0) if kind == "rising_circle" else 0.0
        return tr.rising_circle(center, radius, omega, climb, yaw), kind
    if kind == "figure_eight":
        return tr.figure_eight(sec.vector("center_m", 3), sec.number("ax_m", 0.0, 1e3),
                               sec.number("ay_m", 0.0, 1e3), sec.number("omega_rad_s", -10, 10),
                               yaw), kind
    return tr.line(sec.vector("start_m", 3), sec.vector("velocity_m_s", 3, -20, 20), yaw), kind


def _profile(sec: Section, nominal_mass_kg: float) -> PlantProfile:
    if sec.has("mass"):
        m = sec.section("mass")
        m.reject_unknown({"start_kg", "ramp_start_s", "ramp_end_s", "end_kg"})
        start = m.number("start_kg", 0.0, 100.0, lo_open=True)
        end = m.number("end_kg", 0.0, 100.0, lo_open=True)
        t0 = m.number("ramp_start_s", 0.0, 1e5)
        t1 = m.number("ramp_end_s", t0, 1e5)
    else:
        start = end = nominal_mass_kg
        t0 = t1 = 0.0
    dist: dict[str, AxisDisturbance] = {}
    if sec.has("disturbance"):
        d = sec.section("disturbance")
        d.reject_unknown(set(AXES))
        for axis in AXES:
            if d.has(axis):
                a = d.section(axis)
                a.reject_unknown({"amp", "omega", "phase", "offset", "step", "t_step"})
                dist[axis] = AxisDisturbance(
                    amp=a.number("amp", -100, 100, default=0.0),
                    omega=a.number("omega", -1e3, 1e3, default=0.0),
                    phase=a.number("phase", -10, 10, default=0.0),
                    offset=a.number("offset", -100, 100, default=0.0),
                    step=a.number("step", -100, 100, default=0.0),
                    t_step=a.number("t_step", 0.0, 1e5, default=0.0))
    return PlantProfile(start_kg=start, end_kg=end, ramp_start_s=t0, ramp_end_s=t1,
                        disturbance=dist)


def load_scenario(name: str, path: str | Path, *, nominal_mass_kg: float) -> Scenario:
    """Scenario A, B or C from the scenario definitions at ``path`` (configs/scenarios.yaml).
    nominal_mass_kg (the vehicle config's mass: the caller resolves it) is the plant mass where
    the file gives no schedule."""
    path = Path(path)
    root = Section(read_yaml(path), path, "")
    root.reject_unknown({"physics_dt_s", "steady_state_from_s", "scenarios"})
    dt = root.number("physics_dt_s", 1e-5, 0.01)
    ss = root.number("steady_state_from_s", 0.0, 1e5)
    scen = root.section("scenarios")
    if name not in scen.data:
        raise ConfigError(str(path), f"scenarios.{name}",
                          f"is not defined; defined: {', '.join(sorted(scen.data))}")
    sec = scen.section(name)
    sec.reject_unknown({"description", "duration_s", "reference", "mass", "disturbance"})
    ref, kind = _reference(sec.section("reference"))
    return Scenario(name=name, description=sec.text("description", ""),
                    duration_s=sec.number("duration_s", 0.0, 1e5, lo_open=True), dt_s=dt,
                    steady_state_from_s=ss, reference=ref, reference_kind=kind,
                    profile=_profile(sec, nominal_mass_kg))
