"""What `asmc-offboard fly` says while it flies and leaves behind, run as a user runs it (the
command in its own process against the bundled mock, or against mock processes it did not start):
phase lines, the live status line on a file and on a terminal, the log's columns and parameters,
meta.json after a failed connect, and --target-system with two vehicles on one port."""

from __future__ import annotations

import json
import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest_mock import free_port, mock_process
from pymavlink import mavutil

from asmc_offboard.flight.log import INNER_COLUMNS, read_flight_log
from asmc_offboard.flight.status import STATUS_WIDTH

pytestmark = pytest.mark.e2e

SCRIPT = Path(sys.executable).with_name("asmc-offboard")
CLI = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-P", "-m", "asmc_offboard"]
PHASES = ("-- connected: px4, system 1 component 1, at udpin:127.0.0.1:",
          "-- mission 'hover' (17.5 s) at the attitude level with the asmc controller",
          "-- preflight: hover thrust 0.50 (MPC_THR_HOVER)",
          "-- streaming setpoints",
          "-- OFFBOARD requested (",  # the rate measured while streaming: below
          "-- OFFBOARD confirmed",
          "-- arming",
          "-- armed: flying 'hover' (17.5 s, 3 segments)",
          "-- handing back: LAND",
          "-- landed: LAND confirmed, disarmed")
STATUS = re.compile(r"T\+ *\d+\.\ds (takeoff|hold|land) +(\d)/3 left +\d+\.\ds err \d\.\d{3}m "
                    r"thr \d\.\d\d +\d+/s +\d+ms lost \d+$")


def run(cwd: Path, *args: str, timeout: float = 150) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, check=False, stdin=subprocess.DEVNULL)


def test_that_fly_says_each_phase_and_writes_plain_status_lines_to_a_file(tmp_path):
    proc = run(tmp_path, "fly", "hover", "--speedup", "4", "--log", "flight")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert "\r" not in proc.stderr  # stderr is a pipe: no carriage-return updates
    assert lines[1].startswith("waiting for heartbeat from udpin:127.0.0.1:")
    phases = [ln for ln in lines if ln.startswith("-- ")]
    assert len(phases) == len(PHASES)
    for line, expected in zip(phases, PHASES):
        assert line.startswith(expected), (line, expected)
    rate_hz = int(re.match(r"-- OFFBOARD requested \((\d+) Hz telemetry\)$", phases[4]).group(1))
    assert 40 <= rate_hz <= 55  # asked for 50 Hz (offboard.yaml); measured 47-50 on the mock
    # the status lines: between arming and the hand-back, every ~2 s of wall time (the flight
    # takes ~4.4 s at speed-up 4), each one shorter than 80 columns
    status = lines[lines.index(phases[-3]) + 1:lines.index(phases[-2])]
    assert 1 <= len(status) <= 4, status
    for line in status:
        assert STATUS.match(line), line
        assert len(line) <= STATUS_WIDTH
    # the first one as the takeoff begins: within a few cycles of it whatever the scheduling
    # (beside a C++ build it came at T+0.1 s, left 17.4 s)
    assert re.match(r"T\+  0\.[0-2]s takeoff    1/3 left 17\.[3-5]s", status[0]), status[0]
    # a mission with no trajectory: no "RMSE: nan"
    assert re.search(r"^control cycles: \d+; trajectory steady-state position RMSE: none$",
                     proc.stdout, re.M)
    assert "nan" not in proc.stdout
    assert all(len(line) <= 80 for line in proc.stdout.splitlines())


def test_that_the_status_line_rewrites_itself_on_a_terminal(tmp_path):
    master, slave = pty.openpty()
    proc = subprocess.Popen([*CLI, "fly", "hover", "--speedup", "4", "--log", "flight"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=slave,
                            stdin=subprocess.DEVNULL, text=True)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=150)
    os.close(master)
    screen = b"".join(chunks).decode()
    assert proc.returncode == 0, screen
    updates = [u for u in screen.split("\r") if u.startswith("T+")]
    assert len(updates) >= 5  # every 0.5 s on a terminal (flight: ~4.4 s)
    for update in updates:
        line = update.split("\n")[0].rstrip(" ")
        assert STATUS.match(line), line
        assert len(update.split("\n")[0]) <= STATUS_WIDTH  # padding included
    # the phase line after the live line starts on a line of its own
    assert "\n-- handing back: LAND\n-- landed: LAND confirmed, disarmed\n" in \
        screen.replace("\r\n", "\n")


def test_that_an_attitude_level_log_has_only_columns_with_data(tmp_path):
    proc = run(tmp_path, "fly", "hover", "--speedup", "4", "--log", "flight", "--quiet")
    assert proc.returncode == 0, proc.stderr
    data, meta = read_flight_log(tmp_path / "flight")
    header = (tmp_path / "flight" / "flight.csv").read_text().splitlines()[0].split(",")
    assert meta["columns"] == header == list(data)
    assert not set(INNER_COLUMNS) & set(header)
    assert meta["columns_omitted"]["columns"] == list(INNER_COLUMNS)
    all_nan = [c for c in header if np.isnan(data[c]).all()]
    assert all_nan == []
    assert meta["autopilot_params"] == {"MPC_THR_HOVER": pytest.approx(0.5)}
    assert meta["autopilot_params_set"] == {}
    report = run(tmp_path, "report", "flight", "--out", "report")
    assert report.returncode == 0, report.stderr
    assert (tmp_path / "report" / "controls.png").stat().st_size > 10_000


def test_that_meta_json_records_guid_options_found_and_set_on_ardupilot(tmp_path):
    proc = run(tmp_path, "fly", "hover", "--autopilot", "ardupilot", "--speedup", "2",
               "--log", "flight", "--quiet")
    meta = json.loads((tmp_path / "flight" / "meta.json").read_text())
    assert meta["exit_reason"] in ("finished", "safety_breach"), proc.stderr
    assert meta["autopilot_params"]["GUID_OPTIONS"] == 0  # the mock starts as ArduPilot does
    assert meta["autopilot_params"]["MOT_THST_HOVER"] == pytest.approx(0.39, abs=1e-6)
    assert meta["autopilot_params_set"] == {"GUID_OPTIONS": {"found": 0, "set_to": 8}}
    assert "-- preflight: GUID_OPTIONS 0 -> 8 (set bit 3: thrust is thrust)" in proc.stderr


def test_that_a_connect_without_heartbeat_leaves_meta_json_saying_why(tmp_path):
    port = free_port()
    url = f"udpin:127.0.0.1:{port}"
    proc = run(tmp_path, "fly", "hover", "--connect", url, "--connect-timeout", "6",
               "--log", "flight")
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert lines[0] == f"waiting for heartbeat from {url} ..."
    assert lines[1] == f"waiting for heartbeat from {url} ... 5 s"
    assert lines[-1].startswith(f"asmc-offboard: error: no autopilot HEARTBEAT on {url}")
    meta = json.loads((tmp_path / "flight" / "meta.json").read_text())
    assert meta["exit_reason"] == "no_heartbeat" and meta["url"] == url
    assert meta["exit_detail"].startswith(f"no autopilot HEARTBEAT on {url} within")
    assert meta["files"] == ["flight.tlog"] and meta["rows"] == 0


def test_that_a_mock_that_dies_at_once_leaves_meta_json_naming_it(tmp_path):
    proc = run(tmp_path, "fly", "hover", "--quiet", "--log", "flight",
               "--mock-arg=--no-such-option")
    assert proc.returncode == 2
    meta = json.loads((tmp_path / "flight" / "meta.json").read_text())
    assert meta["exit_reason"] == "mock_exited" and meta["url"].startswith("udpin:127.0.0.1:")
    assert "exited with code 2 while fly was connecting to it" in meta["exit_detail"]
    assert "mock.log" in meta["files"]


@pytest.mark.parametrize("flag", ["--target-system", "--sysid", "--target-component"])
@pytest.mark.parametrize("value", ["0", "256"])
def test_that_an_id_mavlink_cannot_carry_is_one_line(tmp_path, flag, value):
    proc = run(tmp_path, "fly", "hover", flag, value)
    assert proc.returncode == 2
    name = "--target-component" if flag == "--target-component" else "--target-system"
    assert proc.stderr.splitlines() == [
        f"asmc-offboard: error: {name} {value}: a MAVLink id is 1 to 255 (0 is broadcast)"]


def _two_vehicles(port: int, speedup: str = "1", lockstep: bool = False):
    """Two PX4 mocks, systems 1 and 2, both sending to one UDP port; ``lockstep``: the mocks
    wait for fly's setpoints (sitl_mock/lockstep.py), so a flight does not depend on how fast
    a busy machine runs fly."""
    base = ["--autopilot", "px4", "--connect", f"udpout:127.0.0.1:{port}", "--speedup", speedup,
            *(["--lockstep"] if lockstep else [])]
    return mock_process([*base, "--sysid", "1"]), mock_process([*base, "--sysid", "2"])


@pytest.mark.parametrize(("scheme", "not_found"), [
    ("udpin:127.0.0.1:{}", "asked for system 3 component 1, other autopilots seen "
                           "(system/component): 1/1, 2/1"),
    ("mavsdk+udpin://127.0.0.1:{}", "no autopilot HEARTBEAT from system 3 component 1 on "
                                    "udpin://127.0.0.1:"),
])
def test_that_inspect_picks_the_vehicle_asked_for_and_names_the_others(tmp_path, scheme,
                                                                       not_found):
    port = free_port()
    one, two = _two_vehicles(port)
    with one, two:
        url = scheme.format(port)
        proc = run(tmp_path, "inspect", "--connect", url, "--target-system", "2", "--json")
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["system"] == 2
        assert "-- connected: px4, system 2 component 1;" in proc.stderr
        missing = run(tmp_path, "inspect", "--connect", url, "--sysid", "3",
                      "--connect-timeout", "3")
    assert missing.returncode == 2
    [line] = [ln for ln in missing.stderr.splitlines() if ln.startswith("asmc-offboard:")]
    assert not_found in line


def test_that_fly_with_a_target_system_commands_only_that_vehicle(tmp_path):
    port = free_port()
    # lockstep: without it this flight failed twice beside a C++ build (exit 4, and exit 3 with
    # 35 Hz of telemetry at load 5.5)
    one, two = _two_vehicles(port, speedup="2", lockstep=True)
    with one, two:
        proc = run(tmp_path, "fly", "hover", "--connect", f"udpin:127.0.0.1:{port}",
                   "--target-system", "2", "--log", "flight", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "-- connected: px4, system 2 component 1" in proc.stderr
    # every command and setpoint sent went to system 2 (the tlog holds both directions)
    tlog = mavutil.mavlink_connection(str(tmp_path / "flight" / "flight.tlog"))
    targets = {"COMMAND_LONG": set(), "SET_ATTITUDE_TARGET": set()}
    heard_after_pin = set()
    pinned = False  # at system 2's first HEARTBEAT the link pins its address
    while (msg := tlog.recv_match(type=["COMMAND_LONG", "SET_ATTITUDE_TARGET", "HEARTBEAT"]))\
            is not None:
        if msg.get_type() == "HEARTBEAT":
            if msg.get_srcComponent() == 1:
                pinned = pinned or msg.get_srcSystem() == 2
                if pinned:
                    heard_after_pin.add(msg.get_srcSystem())
            continue
        targets[msg.get_type()].add(msg.target_system)
    # once the link pinned system 2's address, the other vehicle's datagrams were dropped
    # unparsed (the bounded receive path, docs/security.md); before it, whichever mock spoke
    # first is in the tlog (CI: system 1's HEARTBEAT came first in 1 of 3 runs)
    assert pinned and heard_after_pin == {2}
    assert targets == {"COMMAND_LONG": {2}, "SET_ATTITUDE_TARGET": {2}}
