"""End-to-end flights, how well they track: the offboard controller against the mock vehicle in its
own process (tests/e2e_flight.py), over the real pymavlink link.

The steady-state position RMSE of the rising circle per autopilot and command level, of the
baseline controllers and of scenario C's payload, each against the measured value; and that the
mock's speed-up (wall-clock pacing) does not change the flight. The mock runs its realism model
(configs/realism.yaml: real PX4 / ArduPilot SITL's lags, drag and estimate error) except where a
test is about the plant model or the pacing, not the autopilot (`ideal=True`).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from e2e_flight import AUTOPILOTS, CIRCLE, CONTROLLER, Mock, fly
from flight_metrics import steady_rmse
from proposed_gains import proposed_xy

from asmc_offboard.cli import main
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.modes import AutopilotKind, FlightMode

# generous bounds: on a fresh clone the mock's first start may still compile numba kernels
pytestmark = [pytest.mark.e2e, pytest.mark.timeout(150)]

# Steady-state RMSE on the realistic mock (configs/realism.yaml), 3 runs of each flight at speed-up
# 3 on 2026-12-15 (another engineer's suite alongside), min-max [m]: px4 attitude 0.1310-0.1313,
# px4 rates 0.1420-0.1457 (speed-up 3; at speed-up 1, as flown since: 0.1421-0.1447),
# ardupilot attitude 0.00391 (3 of 3), ardupilot rates 0.00376 (3 of 3; the 100 Hz rates level of
# e5af668; on a lockstep mock, as flown since 2026-12-25: 0.00421-0.00422, 2 runs) (both re-measured with the dataflash-identified ArduPilot estimate error, 2026-12-15;
# before: 0.0159 / 0.0161),
# px4 benchmark 0.1370-0.1413, px4 pid 0.3935-0.3942 (the estimate error is
# seeded, so runs differ only by where the client's replies land). Bounds: 1.5x the largest (the
# real SITL numbers are within 1.5x of these: docs/results/real-autopilots.md, "Mock against real SITL"). Scenario C, on the
# ideal vehicle (10 runs, 2026-12-15): px4 0.03747-0.03756, ardupilot 0.03966-0.03973 m, bound
# the 10 cm acceptance bound (tighter than 3x).
RMSE_BOUND_M = {(AutopilotKind.PX4, CommandLevel.ATTITUDE): 1.5 * 0.1313,
                (AutopilotKind.PX4, CommandLevel.RATES): 1.5 * 0.1457,
                (AutopilotKind.ARDUPILOT, CommandLevel.ATTITUDE): 1.5 * 0.00391,
                (AutopilotKind.ARDUPILOT, CommandLevel.RATES): 1.5 * 0.00376}
BASELINE_BOUND_M = {ControllerKind.BENCHMARK: 1.5 * 0.1413, ControllerKind.PID: 1.5 * 0.3942}
SCENARIO_C_BOUND_M = min(0.10, 3 * 0.03973)

# for the speed-up comparison: short, no trajectory segment
SHORT = {
    "name": "e2e-short",
    "safety": {"geofence_enu_m": {"x": [-2, 3], "y": [-2, 2], "z": [-0.5, 3]}},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 1.0},
        {"kind": "goto", "position_enu_m": [1.0, 0.0, 1.0], "speed_m_s": 1.0},
        {"kind": "hold", "duration_s": 1.0},
        {"kind": "land", "speed_m_s": 1.0},
    ],
}


@pytest.mark.parametrize("level", [CommandLevel.ATTITUDE, CommandLevel.RATES], ids=lambda l: l.value)
@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_the_rising_circle_is_tracked_near_the_measured_rmse(mock_factory, tmp_path,
                                                                        autopilot, level, capsys):
    # PX4's rates level at real time, as real PX4 flew it: the speed-up multiplies this computer's
    # reply latency in vehicle time, and the realistic PX4 mock's rates level limit-cycles into a
    # tilt breach once replies land ~20 ms late (2026-12-15: in simulated time 16 ms flew, 20 ms
    # did not, tests/mock_simlink.py latency_ticks; at --speedup 3 under a loaded suite it breached
    # once in 4 runs)
    slow = autopilot is AutopilotKind.PX4 and level is CommandLevel.RATES
    # ArduPilot's rates level streams at 100 Hz: at speed-up 3 that is 300 samples a second to
    # consume, and beside a C++ build the loop took 57 of each vehicle second before arming
    # (LinkTooSlow, < 60 Hz). Lockstep (sitl_mock/lockstep.py): the mock waits for our reply,
    # so what reaches the loop does not depend on how busy the machine is
    lockstep = autopilot is AutopilotKind.ARDUPILOT and level is CommandLevel.RATES
    mock = mock_factory(autopilot, speedup=1.0 if slow else None,
                        extra=["--lockstep"] if lockstep else None)
    result, (after, _) = await fly(mock, CIRCLE, level, tmp_path / "log")
    rmse = steady_rmse(read_flight_log(tmp_path / "log")[0])
    assert result.reason is ExitReason.FINISHED, result.detail
    assert rmse <= RMSE_BOUND_M[(autopilot, level)]
    assert result.handback_mode is FlightMode.LAND and result.handback_ok
    assert after is not None and not after.armed  # landed and disarmed by the autopilot
    _, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "finished" and meta["hover_thrust_norm"] > 0
    assert (tmp_path / "log" / TLOG_NAME).stat().st_size > 10_000
    # `report` reads the same log into the simulate metrics
    assert main(["report", str(tmp_path / "log"), "--json", "--no-plots"]) == 0
    doc = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert doc["trajectory_steady_state_rmse_m"] == pytest.approx(rmse)
    assert doc["meta"]["level"] == level.value
    print(f"\n{autopilot.value} {level.value}: steady-state position RMSE {rmse:.5f} m")


@pytest.mark.parametrize("kind", [ControllerKind.BENCHMARK, ControllerKind.PID],
                         ids=lambda k: k.value)
async def test_that_the_baseline_controllers_fly_the_rising_circle_too(mock_factory, tmp_path,
                                                                       kind):
    mock = mock_factory(AutopilotKind.PX4)
    # the benchmark's C1 sgn(s) with today's faster x/y gains breached on tilt on the realistic
    # PX4 mock (2026-12-15, not flown so on real PX4): it flies the proposed x/y gains, with which
    # its bound was measured and with which real PX4 flew it (docs/results/real-autopilots.md)
    ctrl = proposed_xy(CONTROLLER) if kind is ControllerKind.BENCHMARK else None
    result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log", kind=kind,
                          controller=ctrl)
    rmse = steady_rmse(read_flight_log(tmp_path / "log")[0])
    print(f"\npx4 {kind.value}: steady-state position RMSE {rmse:.5f} m")
    _, meta = read_flight_log(tmp_path / "log")
    assert result.reason is ExitReason.FINISHED, result.detail
    assert meta["controller"] == kind.value
    assert rmse <= BASELINE_BOUND_M[kind]


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_scenario_c_payload_and_disturbance_stay_near_the_measured_rmse(
        mock_factory, tmp_path, autopilot):
    # the SPEC's payload claim is about the plant model: the ideal vehicle (docs/mock.md)
    mock = mock_factory(autopilot, scenario="C", ideal=True)
    result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log")
    rmse = steady_rmse(read_flight_log(tmp_path / "log")[0])
    print(f"\n{autopilot.value} scenario C: steady-state position RMSE {rmse:.5f} m")
    assert result.reason is ExitReason.FINISHED, result.detail
    assert rmse <= SCENARIO_C_BOUND_M
    data, meta = read_flight_log(tmp_path / "log")
    # the payload is a real uncertainty: with 0.80-0.83 kg on a 0.65 kg model (vehicle time
    # 5-9 s) the controller needs about 0.81 / 0.65 = 1.25 x the hover thrust parameter
    t, z = data["t_boot_s"], data["pos_z_m"]
    early = (t >= 5.0) & (t <= 9.0) & (z > 0.5)
    assert np.median(data["thrust_norm"][early]) / meta["hover_thrust_norm"] > 1.15


async def test_that_the_flight_is_the_same_at_speedup_1_and_3(tmp_path):
    """dt comes from the vehicle clock: wall-clock pacing must not change the flight."""
    logs = {}
    for speedup in (1.0, 3.0):
        directory = tmp_path / f"x{speedup:g}"
        directory.mkdir()
        # the pacing, not tracking: the ideal vehicle (the realism model's 16 / 24 ms telemetry
        # grid and its estimate error would move dt and the comparison)
        mock = Mock(AutopilotKind.PX4, directory, ideal=True, speedup=speedup)
        try:
            result, _ = await fly(mock, SHORT, CommandLevel.ATTITUDE, directory / "log")
        finally:
            mock.stop()
        assert result.reason is ExitReason.FINISHED, result.detail
        logs[speedup], _ = read_flight_log(directory / "log")
    slow, fast = logs[1.0], logs[3.0]
    t = np.linspace(0.5, slow["t_mission_s"][-1] - 0.1, 200)
    diff = max(float(np.max(np.abs(np.interp(t, fast["t_mission_s"], fast[f"pos_{a}_m"])
                                   - np.interp(t, slow["t_mission_s"], slow[f"pos_{a}_m"]))))
               for a in "xyz")
    span = {k: float(v["t_boot_s"][-1] - v["t_boot_s"][0]) for k, v in logs.items()}
    print(f"\nmax position difference speedup 1 vs 3: {diff * 1000:.2f} mm; cycles "
          f"{len(slow['t_boot_s'])} vs {len(fast['t_boot_s'])}; vehicle s {span[1.0]:.3f} vs "
          f"{span[3.0]:.3f}")
    # The mock's physics runs on its own clock, but a setpoint lands speed-up x latency later in
    # vehicle time: 2-4 mm apart on an idle machine, 7.6 mm with a C++ build on both cores.
    assert diff < 0.015
    # What wall-clock pacing would break is the controller's dt. It is the vehicle clock's step
    # between the samples flown on: 20 ms (50 Hz), and summed it is the flight's vehicle time
    # whatever the cycle count. The count is not compared: a loaded machine merges samples
    # at speed-up 3 (313 cycles against 278 beside a C++ build, 47 Hz), each a 40 ms dt.
    assert np.median(slow["dt_s"]) == pytest.approx(0.02) == np.median(fast["dt_s"])
    for k, v in logs.items():  # exactly the vehicle clock's steps (clamped at max_dt_s 0.1 s)
        np.testing.assert_allclose(v["dt_s"][1:], np.clip(np.diff(v["t_boot_s"]), 1e-4, 0.1),
                                   atol=1e-6, err_msg=f"speed-up {k:g}")
    # the same mission, flown in the same vehicle time (up to one cycle's step either way)
    step = max(float(np.max(np.diff(v["t_boot_s"]))) for v in logs.values())
    assert span[3.0] == pytest.approx(span[1.0], abs=step + 0.001)
