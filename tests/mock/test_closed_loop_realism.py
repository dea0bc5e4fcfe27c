"""The product's closed loop on the realistic mock (in simulated time, tests/mock_simlink.py):
what broke it on real PX4 breaks it here too, and what flies there flies here.

Each flight is the full rising circle (configs/missions/rising_circle.yaml, 52 s of vehicle time,
2-4 s of wall time) through `fly_mission` against the mock's PX4 / ArduPilot personality on its
realistic physics; deterministic (seeded noise, no wall clock in the loop).

Real-SITL numbers (PX4 v1.16.0 SIH, ArduPilot Copter 4.7-dev; docs/results/real-autopilots.md and
"Mock against real SITL"):
- PX4, configs/controller.yaml (today's faster x/y gains): 0.089 / 0.097 / 0.096 m (2026-12-15).
- PX4, the proposed x/y gains (k1 2, k2 1, C2 2, γ 0.5, the defaults until 2026-12-15): 0.188 m
  (2026-12-15; docs/results: 0.15-0.22 m); Ĉ at most 1.40.
- PX4, the paper's gain law (configs/controller_paper.yaml): Ĉy at its cap of 5, tilt breach at
  t = 34.3 s (2026-12-15; 36 s and 43.7 s on 2026-12-14), RMSE up to the breach 0.146 m.
- PX4, rates level (100 Hz, 30 rad/s command filter, the controller's x/y gains): 0.093, 0.088,
  0.092 m (2026-12-15). At 50 Hz with a 10 rad/s command filter those x/y gains whirled into a tilt
  breach 3-5 s into the takeoff (2 of 2); with the proposed x/y gains there 0.156-0.206 m
  (2026-12-14). With the rates-level constants before commit
  f6e626f (rate-loop time constants 0.03 / 0.03 / 0.06 s, the controller's own inner gains, the
  40 rad/s command filter) it diverged 0.84 s after the start.
- ArduPilot: 0.0044 / 0.0045 / 0.0043 m with today's gains (2026-12-15, 3 runs), 0.016 m with the
  proposed x/y gains, 0.0164 m with the paper's gain law (Ĉ of x / y stays near 0, Ĉz at its cap).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from bundled_configs import bundled_offboard, bundled_vehicle
from mock_simlink import MockSimLink

import asmc_offboard.flight.mission_flight as mission_flight_mod
from asmc_offboard.config import load_controller
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, config_dir
from asmc_offboard.flight.log import position_rmse_m, read_flight_log, steady_state_mask
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.rate_need import ControlRateNeed
from asmc_offboard.flight.settings import load_offboard
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.mission import load_mission

pytestmark = pytest.mark.fast
MISSION = config_dir() / "missions" / "rising_circle.yaml"
PAPER = config_dir() / "controller_paper.yaml"
REAL_RMSE_M = {("px4", "attitude"): 0.094, ("px4", "rates"): 0.091,
               ("ardupilot", "attitude"): 0.0044, ("ardupilot", "paper"): 0.0164,
               ("px4", "proposed"): 0.188, ("ardupilot", "proposed"): 0.016}
PROPOSED_XY = {"k1": 2.0, "k2": 1.0, "c2": 2.0, "gamma": 0.5}  # the x/y gains before 2026-12-15


def _proposed_gains(tmp_path: Path) -> Path:
    """configs/controller.yaml with the proposed x/y gains (the old defaults)."""
    doc = yaml.safe_load(DEFAULT_CONTROLLER.read_text())
    for axis in ("x", "y"):
        doc["asmc"]["channels"][axis].update(PROPOSED_XY)
    path = tmp_path / "controller_proposed_xy.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path
C_HAT_CAP = 5.0  # c_hat_max of the outer channels in both controller configs


async def _fly(tmp_path: Path, autopilot: str = "px4", controller: Path | None = None,
               level: str = "attitude", realism: bool = True, offboard_path: Path | None = None,
               seed: int = 0) -> dict:
    link = MockSimLink(autopilot, realism=realism, seed=seed)
    off = (load_offboard(offboard_path, status_period_s=0.0, set_guid_options=True)
           if offboard_path else bundled_offboard(status_period_s=0.0, set_guid_options=True))
    cfg = load_controller(controller or DEFAULT_CONTROLLER)
    result, _ = await fly_mission(link, load_mission(MISSION), CommandLevel(level), off,
                                  tmp_path / "log", controller=cfg, vehicle=bundled_vehicle(),
                                  handle_signals=False)
    data, _ = read_flight_log(tmp_path / "log")
    mask = steady_state_mask(data)
    return {"reason": result.reason, "rmse": position_rmse_m(data, mask),
            "c_hat_max": max(float(np.nanmax(data[f"c_hat_{a}"])) for a in "xyz"),
            "t_end": float(data["t_mission_s"][-1])}


async def test_that_the_papers_gain_law_ratchets_c_hat_to_its_cap_on_the_realistic_px4_mock(
        tmp_path):
    # measured 2026-12-15 (attitude delay 0.12 s), seeds 0-3: Ĉy 5.0 (cap) every time, tilt
    # breach at t = 43.7-48.0 s, RMSE up to it 0.132-0.153 m (real: Ĉy 5.0, breach at
    # t = 34.3-43.7 s in 4 runs, 0.146 m); the mission's land ends at 52.6 s
    real = await _fly(tmp_path / "r", controller=PAPER)
    assert real["c_hat_max"] >= 0.95 * C_HAT_CAP
    assert real["reason"] is ExitReason.SAFETY_BREACH and real["t_end"] < 50.0
    # the ideal mock hid it: Ĉ never left its start value of 0.1
    ideal = await _fly(tmp_path / "i", controller=PAPER, realism=False)
    assert ideal["reason"] is ExitReason.FINISHED and ideal["c_hat_max"] < 0.2


async def test_that_todays_gain_law_keeps_c_hat_off_its_cap_and_tracks_as_on_real_px4(tmp_path):
    # measured 2026-12-15, seeds 0-1: finished, Ĉ at most 0.17-0.37, RMSE 0.099-0.101 m
    res = await _fly(tmp_path)
    assert res["reason"] is ExitReason.FINISHED
    assert res["c_hat_max"] < 0.5 * C_HAT_CAP
    real = REAL_RMSE_M[("px4", "attitude")]
    assert real / 1.5 <= res["rmse"] <= real * 1.5


async def test_that_the_proposed_xy_gains_track_the_realistic_px4_mock_as_on_real_px4(tmp_path):
    # the old defaults, the other half of the differential check. Measured 2026-12-15, seeds
    # 0-1: finished, Ĉ at most 0.83-1.13, RMSE 0.154-0.162 m (real PX4: 0.188 m)
    res = await _fly(tmp_path, controller=_proposed_gains(tmp_path))
    assert res["reason"] is ExitReason.FINISHED
    assert res["c_hat_max"] < 0.5 * C_HAT_CAP
    real = REAL_RMSE_M[("px4", "proposed")]
    assert real / 1.5 <= res["rmse"] <= real * 1.5


def _old_rates_offboard(tmp_path: Path) -> Path:
    """configs/offboard.yaml with the rates level as it was before commit f6e626f."""
    doc = yaml.safe_load((config_dir() / "offboard.yaml").read_text())
    rates = doc["offboard"]["rates"]
    rates["time_constant_s"] = [0.03, 0.03, 0.06]
    rates["rate_max_rad_s"] = [3.8, 3.8, 3.5]
    rates.pop("inner_gains", None)
    rates.pop("command_filter_omega_rad_s", None)
    rates.pop("telemetry_rate_hz", None)  # then: the session's 50 Hz
    path = tmp_path / "offboard_old_rates.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


async def test_that_the_old_rates_level_constants_diverge_on_the_realistic_px4_mock(
        tmp_path, monkeypatch):
    # today `fly` refuses those gains before arming (they need >= 102 Hz at 50 Hz telemetry);
    # flown anyway, as they were on real PX4 (diverged 0.84 s after the start)
    monkeypatch.setattr(mission_flight_mod, "min_control_rate_hz",
                        lambda *a, **k: ControlRateNeed(1.0, "bypassed", 1.0))
    old = _old_rates_offboard(tmp_path)
    # measured 2026-12-15: tilt breach at t = 3.2 s
    res = await _fly(tmp_path / "r", level="rates", offboard_path=old)
    assert res["reason"] is ExitReason.SAFETY_BREACH and res["t_end"] < 10.0
    # the ideal mock flew them to a 0.5 mm RMSE
    ideal = await _fly(tmp_path / "i", level="rates", offboard_path=old, realism=False)
    assert ideal["reason"] is ExitReason.FINISHED


async def test_that_the_rates_level_at_50_hz_whirls_the_controllers_xy_gains_into_a_breach(tmp_path):
    # the rates level as it was until 2026-12-15 (50 Hz, a 10 rad/s inner command filter) with the
    # controller's own x/y gains: real PX4 breached on tilt 3-5 s into the takeoff (2 of 2), a
    # growing roll/pitch whirl at ~1.1 Hz. Measured here 2026-12-15: breach at t = 2.9 s (seed 0)
    doc = yaml.safe_load((config_dir() / "offboard.yaml").read_text())
    rates = doc["offboard"]["rates"]
    rates.pop("telemetry_rate_hz")
    rates["command_filter_omega_rad_s"] = 10.0
    path = tmp_path / "offboard_50hz.yaml"
    path.write_text(yaml.safe_dump(doc))
    res = await _fly(tmp_path / "r", level="rates", offboard_path=path)
    assert res["reason"] is ExitReason.SAFETY_BREACH and res["t_end"] < 10.0


async def test_that_todays_rates_level_flies_the_realistic_px4_mock_as_real_px4(tmp_path):
    # measured 2026-12-15, seeds 0-1: finished, RMSE 0.098 / 0.098 m (real PX4 0.088-0.093 m)
    res = await _fly(tmp_path, level="rates")
    assert res["reason"] is ExitReason.FINISHED
    real = REAL_RMSE_M[("px4", "rates")]
    assert real / 1.5 <= res["rmse"] <= real * 1.5


async def test_that_the_realistic_ardupilot_mock_tracks_as_real_ardupilot(tmp_path):
    # with the proposed x/y gains (the gains real ArduPilot flew most: 0.016 m, 8 runs).
    # Measured 2026-12-15 with the dataflash-identified estimate error, seeds 0-3: finished, RMSE
    # 0.0133 / 0.0107 / 0.0148 / 0.0158 m; Ĉz reaches its cap during the 2.4 s ground spool-up
    # and leaks away, as on real ArduPilot (Ĉ max 0.099 / 0.099 / 5.0)
    res = await _fly(tmp_path, autopilot="ardupilot", controller=_proposed_gains(tmp_path))
    assert res["reason"] is ExitReason.FINISHED
    real = REAL_RMSE_M[("ardupilot", "proposed")]
    assert real / 1.5 <= res["rmse"] <= real * 1.5
    ideal = await _fly(tmp_path / "i", autopilot="ardupilot", realism=False)
    assert ideal["rmse"] < real / 5.0  # the ideal mock: 0.0009 m, 18x better than the real one


async def test_that_the_realistic_ardupilot_mock_tracks_todays_gains_as_real_ardupilot(tmp_path):
    # real ArduPilot: 0.0044 / 0.0045 / 0.0043 m. The mock gave 0.012-0.013 m until its estimate
    # error was identified against the dataflash truth (configs/realism.yaml: the SIMSTATE-based
    # one had 4-6 mm of white error per sample that the real EKF does not have). Measured
    # 2026-12-15, seeds 0-3: finished, RMSE 0.0041 / 0.0031 / 0.0043 / 0.0046 m
    res = await _fly(tmp_path, autopilot="ardupilot")
    real = REAL_RMSE_M[("ardupilot", "attitude")]
    assert res["reason"] is ExitReason.FINISHED and real / 1.5 <= res["rmse"] <= real * 1.5


async def test_that_the_papers_gain_law_tracks_the_realistic_ardupilot_mock_as_real_ardupilot(
        tmp_path):
    # real ArduPilot finished the rising circle with the paper's law at 0.0164 m (2026-12-15),
    # Ĉx / Ĉy near 0 and Ĉz near its cap in the steady part. Measured 2026-12-15, seeds 0-1:
    # finished, RMSE 0.0133 / 0.0107 m (x / y as with the proposed gains: Ĉx, Ĉy stay near 0)
    res = await _fly(tmp_path, autopilot="ardupilot", controller=PAPER)
    real = REAL_RMSE_M[("ardupilot", "paper")]
    assert res["reason"] is ExitReason.FINISHED and real / 1.5 <= res["rmse"] <= real * 1.5
