"""End-to-end flights that end early: the offboard controller against the mock vehicle in its own
process (tests/e2e_flight.py), over the real pymavlink link, and what the vehicle does once the
controller lets go.

A cut link (detected within a second, LAND asked for once, nothing sent after it), a killed
controller (the autopilot's own offboard-loss failsafe), Ctrl-C (it lands and the log is complete)
and a geofence breach (offboard ends into hold). The mock's trajectory log is the ground truth for
what the vehicle did afterwards.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from e2e_flight import AUTOPILOTS, CIRCLE, ROOT, SPEEDUP, fly

from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import COMPANION_COMPONENT_ID
from asmc_offboard.link.modes import AutopilotKind, FlightMode, encode_mode

# generous bounds: on a fresh clone the mock's first start may still compile numba kernels
pytestmark = [pytest.mark.e2e, pytest.mark.timeout(150)]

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
    # detection (0.5 s) + the best-effort hand-back request (0.5 s) + the wait for a moved
    # autopilot to show up, which ends once the silence reaches REPIN_SILENCE_S (1.5 s) with
    # nobody else sending (flight/handback.py; UDP only) + closing: measured 1.0 s idle before
    # that wait, now 1.57 s on PX4 (UDP) and 1.05 s on ArduPilot (TCP: nothing to re-pin); the
    # timeouts plus a loaded machine's scheduling stay under 3 s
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


def _wait_mock_time(mock, t_s: float, timeout_s: float) -> None:  # noqa: ANN001
    """Until the mock's trajectory log (written in chunks) reaches vehicle time t_s; a deadline
    only bounds a mock that stopped."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        times = []
        for row in mock.rows():
            try:
                times.append(float(row["t_s"]))
            except (TypeError, ValueError):
                pass  # the line being written
        if times and max(times) >= t_s:
            return
        time.sleep(0.2)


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
        data, _ = read_flight_log(log_dir)  # the killed controller's log is readable up to its end
        assert len(data["t_boot_s"]) > 100
        t_kill = float(data["t_boot_s"][-1])
        # 5 s of vehicle time after the kill, however slowly a busy machine runs the mock
        _wait_mock_time(mock, t_kill + 5.0, timeout_s=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    mock.stop()
    rows = mock.rows()
    events = "\n".join(mock.events())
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

