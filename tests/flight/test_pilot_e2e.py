"""End-to-end flights: the offboard controller against the mock vehicle in its own process.

Every test starts `sitl-mock` as a subprocess on a free 127.0.0.1 port (PX4: it sends UDP to the
port, as PX4 SITL does; ArduPilot: it serves TCP, as ArduPilot SITL does), flies over the real
pymavlink link, and always kills the mock in teardown. The mock runs `SPEEDUP` times faster than
real time; the controller's dt comes from the vehicle's clock, so the flight is the same.
The mock's own trajectory log (`--log`, with mode names and its events) is the ground truth for
what the vehicle did after the controller let go.

The mock runs its realism model (configs/realism.yaml: real PX4 / ArduPilot SITL's lags, drag and
estimate error) except where a test is about the protocol, not tracking (`ideal=True`).
"""

from __future__ import annotations

import asyncio
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from proposed_gains import proposed_xy

from asmc_offboard.cli import main
from asmc_offboard.cli.fly_cmd import connect_with_retry, mock_command
from asmc_offboard.config import DEFAULT_CONTROLLER, DEFAULT_VEHICLE, load_controller, load_vehicle
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.flight.log import TLOG_NAME, position_rmse_m, read_flight_log, steady_state_mask
from asmc_offboard.flight.pilot import fly_mission
from asmc_offboard.flight.settings import load_offboard
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import COMPANION_COMPONENT_ID
from asmc_offboard.link.modes import AutopilotKind, FlightMode, encode_mode
from asmc_offboard.mission import compile_mission

CONTROLLER, VEHICLE = load_controller(DEFAULT_CONTROLLER), load_vehicle(DEFAULT_VEHICLE)

# generous bounds: on a fresh clone the mock's first start may still compile numba kernels
pytestmark = [pytest.mark.e2e, pytest.mark.timeout(150)]

SPEEDUP = 3.0
AUTOPILOTS = [AutopilotKind.PX4, AutopilotKind.ARDUPILOT]
ROOT = Path(__file__).resolve().parents[2]

# The paper's rising circle, short: 14 s on the circle (2 s speed ramps), then land. The takeoff
# climbs at 0.5 m/s as configs/missions/rising_circle.yaml does: ArduPilot spools its motors up for
# 2.4 s before it leaves the ground, and a 1 m/s takeoff to 1 m is over by then (a min-altitude
# breach, on the realistic mock as it would be on the real Copter).
CIRCLE = {
    "name": "e2e-rising-circle",
    "safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 4], "z": [-0.5, 5]},
               "max_tilt_deg": 35, "max_speed_m_s": 3.0, "min_altitude_m": 0.3},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
        {"kind": "hold", "duration_s": 1.0},
        {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0, "omega_rad_s": 0.5,
         "climb_m_s": 0.1, "duration_s": 14.0, "ramp_s": 2.0},
        {"kind": "land", "speed_m_s": 1.0},
    ],
}
# A goto that leaves the fence at x = 1.5 m (compile-time check skipped on purpose).
BREACH = {
    "name": "e2e-geofence",
    "allow_geofence_breach": True,
    "safety": {"geofence_enu_m": {"x": [-1.5, 1.5], "y": [-1.5, 1.5], "z": [-0.5, 3]}},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 1.0},
        {"kind": "goto", "position_enu_m": [3.0, 0.0, 1.0], "speed_m_s": 1.0},
        {"kind": "land"},
    ],
}


class Mock:
    """sitl-mock in its own process with a trajectory log; stop() kills it for sure."""

    def __init__(self, autopilot: AutopilotKind, directory: Path, scenario: str | None = None,
                 ideal: bool = False, speedup: float | None = None):
        argv, self.url = mock_command(autopilot, speedup or SPEEDUP, scenario,
                                      ["--ideal"] if ideal else [])
        self.csv = directory / "mock.csv"
        argv += ["--log", str(self.csv), "--log-every", "0.05"]
        self.out = open(directory / "mock.out", "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(argv, stdout=self.out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=ROOT)

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self.out.close()

    def rows(self) -> list[dict]:
        with open(self.csv, newline="") as f:
            return list(csv.DictReader(f))

    def events(self) -> list[str]:
        p = Path(str(self.csv) + ".events")
        return p.read_text().splitlines() if p.exists() else []


@pytest.fixture
def mock_factory(tmp_path):
    mocks: list[Mock] = []

    def make(autopilot: AutopilotKind, scenario: str | None = None, ideal: bool = False,
             speedup: float | None = None) -> Mock:
        m = Mock(autopilot, tmp_path, scenario, ideal, speedup)
        mocks.append(m)
        return m

    yield make
    for m in mocks:
        m.stop()


OFFBOARD = load_offboard(status_period_s=0.0, set_guid_options=True)
# Steady-state RMSE on the realistic mock (configs/realism.yaml), 3 runs of each flight at speed-up
# 3 on 2026-12-15 (another engineer's suite alongside), min-max [m]: px4 attitude 0.1310-0.1313,
# px4 rates 0.1420-0.1457 (speed-up 3; at speed-up 1, as flown since: 0.1421-0.1447),
# ardupilot attitude 0.00391 (3 of 3), ardupilot rates 0.00376 (3 of 3; the 100 Hz rates level of
# e5af668) (both re-measured with the dataflash-identified ArduPilot estimate error, 2026-12-15;
# before: 0.0159 / 0.0161),
# px4 benchmark 0.1370-0.1413, px4 pid 0.3935-0.3942 (the estimate error is
# seeded, so runs differ only by where the client's replies land). Bounds: 1.5x the largest (the
# real SITL numbers are within 1.5x of these: README "Mock against real SITL"). Scenario C, on the
# ideal vehicle (10 runs, 2026-12-15): px4 0.03747-0.03756, ardupilot 0.03966-0.03973 m, bound
# the 10 cm acceptance bound (tighter than 3x).
RMSE_BOUND_M = {(AutopilotKind.PX4, CommandLevel.ATTITUDE): 1.5 * 0.1313,
                (AutopilotKind.PX4, CommandLevel.RATES): 1.5 * 0.1457,
                (AutopilotKind.ARDUPILOT, CommandLevel.ATTITUDE): 1.5 * 0.00391,
                (AutopilotKind.ARDUPILOT, CommandLevel.RATES): 1.5 * 0.00376}
BASELINE_BOUND_M = {ControllerKind.BENCHMARK: 1.5 * 0.1413, ControllerKind.PID: 1.5 * 0.3942}
SCENARIO_C_BOUND_M = min(0.10, 3 * 0.03973)


async def fly(mock: Mock, doc: dict, level: CommandLevel, log_dir: Path, during=None,
              kind: ControllerKind = ControllerKind.ASMC, controller=None):
    """Connect to the mock and fly doc; `during(link)` runs alongside (e.g. to cut the link)."""
    mission = compile_mission(doc, doc["name"], check_fence=not doc.get("allow_geofence_breach"))
    link = await connect_with_retry(mock.url, 60.0, None, str(log_dir / TLOG_NAME))
    side = asyncio.create_task(during(link)) if during else None
    try:
        result, _ = await fly_mission(link, mission, level, OFFBOARD, log_dir,
                                      handle_signals=False, kind=kind,
                                      controller=controller or CONTROLLER, vehicle=VEHICLE)
        after = (link.latest_telemetry(), link.current_mode())
    finally:
        if side is not None:
            side.cancel()
            await asyncio.gather(side, return_exceptions=True)
        await link.close()
    return result, after


def steady_rmse(log_dir: Path) -> float:
    data, _ = read_flight_log(log_dir)
    return position_rmse_m(data, steady_state_mask(data, settle_s=4.0, trim_end_s=2.0))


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
    mock = mock_factory(autopilot, speedup=1.0 if slow else None)
    result, (after, _) = await fly(mock, CIRCLE, level, tmp_path / "log")
    rmse = steady_rmse(tmp_path / "log")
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
    # its bound was measured and with which real PX4 flew it (README)
    ctrl = proposed_xy(CONTROLLER) if kind is ControllerKind.BENCHMARK else None
    result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log", kind=kind,
                          controller=ctrl)
    rmse = steady_rmse(tmp_path / "log")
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
    rmse = steady_rmse(tmp_path / "log")
    print(f"\n{autopilot.value} scenario C: steady-state position RMSE {rmse:.5f} m")
    assert result.reason is ExitReason.FINISHED, result.detail
    assert rmse <= SCENARIO_C_BOUND_M
    data, meta = read_flight_log(tmp_path / "log")
    # the payload is a real uncertainty: with 0.80-0.83 kg on a 0.65 kg model (vehicle time
    # 5-9 s) the controller needs about 0.81 / 0.65 = 1.25 x the hover thrust parameter
    t, z = data["t_boot_s"], data["pos_z_m"]
    early = (t >= 5.0) & (t <= 9.0) & (z > 0.5)
    assert np.median(data["thrust_norm"][early]) / meta["hover_thrust_norm"] > 1.15


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_a_link_cut_is_detected_within_a_second_and_the_controller_stops(
        mock_factory, tmp_path, autopilot):
    mock = mock_factory(autopilot)
    stopped = {}

    async def cut(link):
        while True:
            tel = link.latest_telemetry()
            if tel is not None and tel.armed and tel.pos_enu_m[2] > 0.8:
                break
            await asyncio.sleep(0.02)
        os.kill(mock.proc.pid, signal.SIGSTOP)  # the vehicle stops answering
        stopped["t"] = time.monotonic()

    result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log", during=cut)
    ended = time.monotonic()
    print(f"\n{autopilot.value}: link loss detected {result.detect_latency_s:.3f} s after the "
          f"last sample; session over {ended - stopped['t']:.3f} s after SIGSTOP")
    assert result.reason is ExitReason.LINK_LOST
    assert result.detect_latency_s <= 1.0      # stale_after_s = 0.5 (measured 0.50 s)
    # detection (0.5 s) + the best-effort hand-back request (0.5 s) + closing: measured 1.0 s
    # idle; the two timeouts plus a loaded machine's scheduling stay under 3 s
    assert ended - stopped["t"] <= 3.0
    data, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "link_lost" and meta["rows"] == len(data["t_boot_s"]) > 50
    # on the wire (this computer's side of the tlog): LAND asked for exactly once (a resend of
    # an unacknowledged command carries confirmation > 0), nothing else asked after it, and no
    # setpoint or companion HEARTBEAT sent once the link was declared lost
    sent = _sent_messages(tmp_path / "log" / TLOG_NAME)
    land = encode_mode(autopilot, FlightMode.LAND)
    mode_cmds = [i for i, m in enumerate(sent) if m.get_type() == "COMMAND_LONG"
                 and m.command == DO_SET_MODE]
    lands = [i for i in mode_cmds if (sent[i].param2, sent[i].param3)
             == (land.param2_custom_mode, land.param3_custom_sub_mode)]
    assert lands, "no LAND request was sent"
    assert sent[lands[0]].confirmation == 0
    assert sum(1 for i in lands if sent[i].confirmation == 0) == 1
    assert all(i in lands for i in mode_cmds if i > lands[0])
    assert not [m for m in sent[lands[0]:] if m.get_type() in ("SET_ATTITUDE_TARGET",
                                                                "HEARTBEAT")]
    assert any(m.get_type() == "SET_ATTITUDE_TARGET" for m in sent[:lands[0]])


DO_SET_MODE = 176


def _sent_messages(tlog: Path) -> list:
    """The messages this computer sent (companion component 191), in order, from a tlog."""
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(tlog))
    out = []
    while (m := conn.recv_match()) is not None:
        if m.get_type() != "BAD_DATA" and m.get_srcComponent() == COMPANION_COMPONENT_ID:
            out.append(m)
    return out


def _fly_cli(args: list[str], log_dir: Path) -> subprocess.Popen:
    argv = [sys.executable, "-m", "asmc_offboard", "fly", *args, "--log", str(log_dir),
            "--quiet", "--set-guid-options"]
    return subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, text=True)


def _mission_file(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _wait_flying(log_dir: Path, proc: subprocess.Popen, t_mission_s: float,
                 timeout_s: float = 90.0) -> None:
    """Wait until the fly process's log shows mission time t_mission_s."""
    deadline = time.monotonic() + timeout_s
    csv_path = log_dir / "flight.csv"
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        if csv_path.exists():
            lines = csv_path.read_text().splitlines()
            if len(lines) > 2:
                last = lines[-2].split(",")  # [-1] may be half-written
                if float(last[1]) >= t_mission_s:
                    return
        time.sleep(0.05)
    raise AssertionError(f"the controller did not reach mission time {t_mission_s} s")


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
def test_that_a_killed_controller_leaves_the_vehicle_to_its_own_failsafe(mock_factory, tmp_path,
                                                                         autopilot):
    mock = mock_factory(autopilot)
    log_dir = tmp_path / "log"
    proc = _fly_cli([str(_mission_file(tmp_path, CIRCLE)), "--connect", mock.url], log_dir)
    try:
        _wait_flying(log_dir, proc, 5.0)
        proc.kill()  # SIGKILL: no hand-back, no cleanup
        proc.wait(timeout=5)
        time.sleep(5.0 / SPEEDUP)  # 5 s of vehicle time
    finally:
        if proc.poll() is None:
            proc.kill()
    mock.stop()
    rows = mock.rows()
    events = "\n".join(mock.events())
    data, _ = read_flight_log(log_dir)  # the killed controller's log is readable up to its end
    assert len(data["t_boot_s"]) > 100
    t_kill = float(data["t_boot_s"][-1])
    late = [r for r in rows if float(r["t_s"]) > t_kill + 4.0]
    assert late, "the mock's log must cover 4 s after the kill"
    last = late[-1]
    if autopilot is AutopilotKind.PX4:
        # COM_OF_LOSS_T = 1 s, COM_OBL_RC_ACT = 0: PX4 leaves OFFBOARD for Position, and with no
        # RC it descends (as real PX4 v1.16 SIH did: tests/fixtures/px4-1.16-offboard-loss-land.tlog)
        assert "offboard loss failsafe" in events and "nav external -> land" in events
        assert "OFFBOARD" not in last["mode"].upper()
        z_kill = max(float(r["z_enu_m"]) for r in rows if float(r["t_s"]) <= t_kill + 1.0)
        assert float(last["z_enu_m"]) < z_kill - 0.5  # came down (and may have disarmed since)
    else:
        # GUID_TIMEOUT = 3 s: ArduPilot levels and holds its height (still GUIDED); the attitude
        # is the mock's estimate (0.6-0.9 mrad error std, configs/realism.yaml)
        assert "guided timeout" in events
        assert abs(float(last["roll_rad"])) < 0.05 and abs(float(last["pitch_rad"])) < 0.05
        assert float(last["z_enu_m"]) > 0.5 and last["armed"] == "1"  # still flying


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
def test_that_ctrl_c_lands_and_leaves_a_complete_log(tmp_path, autopilot):
    log_dir = tmp_path / "log"
    # no --connect: the fly command starts the bundled mock itself (the README's first command)
    proc = _fly_cli([str(_mission_file(tmp_path, CIRCLE)), "--autopilot", autopilot.value,
                     "--speedup", f"{SPEEDUP:g}"], log_dir)
    try:
        _wait_flying(log_dir, proc, 6.0)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=40)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
    assert proc.returncode == 130, out
    data, meta = read_flight_log(log_dir)
    assert meta["exit_reason"] == "interrupted"
    assert meta["handback_mode"] == "land" and meta["handback_ok"] is True
    assert meta["notes"] == []  # e.g. no "still armed 30 s after LAND": it saw the landing
    assert meta["rows"] == len(data["t_boot_s"]) == meta["cycles"]
    assert data["t_mission_s"][-1] >= 6.0
    assert (log_dir / TLOG_NAME).stat().st_size > 10_000
    assert "exit: interrupted" in out
    # fly's own mock flies the realism model unless told otherwise (--mock-arg=--ideal)
    assert "realism model" in (log_dir / "mock.log").read_text().splitlines()[0]


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_a_geofence_breach_ends_offboard_into_hold(mock_factory, tmp_path, autopilot):
    # where the vehicle holds is checked on the mock's log, i.e. its estimate: the ideal vehicle
    mock = mock_factory(autopilot, ideal=True)
    result, (after, mode) = await fly(mock, BREACH, CommandLevel.ATTITUDE, tmp_path / "log")
    assert result.reason is ExitReason.SAFETY_BREACH and "geofence: x" in result.detail
    assert result.handback_mode is FlightMode.HOLD and result.handback_ok
    assert mode is FlightMode.HOLD and after.armed  # HEARTBEAT after the hand-back
    await asyncio.sleep(3.0 / SPEEDUP)
    mock.stop()
    rows = mock.rows()
    last = rows[-1]
    # the autopilot holds near the fence (x = 1.5 m), well short of the goto's 3 m, in the air
    assert 1.2 < float(last["x_enu_m"]) < 2.0 and float(last["z_enu_m"]) > 0.6
    assert last["armed"] == "1"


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


async def test_that_the_flight_is_the_same_at_speedup_1_and_3(tmp_path, monkeypatch):
    """dt comes from the vehicle clock: wall-clock pacing must not change the flight."""
    logs = {}
    for speedup in (1.0, 3.0):
        monkeypatch.setattr(sys.modules[__name__], "SPEEDUP", speedup)
        directory = tmp_path / f"x{speedup:g}"
        directory.mkdir()
        # the pacing, not tracking: the ideal vehicle (the realism model's 16 / 24 ms telemetry
        # grid and its estimate error would move dt and the comparison)
        mock = Mock(AutopilotKind.PX4, directory, ideal=True)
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
    print(f"\nmax position difference speedup 1 vs 3: {diff * 1000:.2f} mm; cycles "
          f"{len(slow['t_boot_s'])} vs {len(fast['t_boot_s'])}")
    assert diff < 0.005
    assert np.median(slow["dt_s"]) == pytest.approx(0.02) == np.median(fast["dt_s"])
    assert abs(len(slow["t_boot_s"]) - len(fast["t_boot_s"])) <= 0.05 * len(slow["t_boot_s"])
