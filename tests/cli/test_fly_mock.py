"""`asmc-offboard fly` and the mock vehicle it starts itself (no --connect), run as a user runs it:
the command in its own process, the mock in another (cli/embedded_mock.py)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPT = Path(sys.executable).with_name("asmc-offboard")
# the console script as installed; -P keeps this test's own cwd out of the parent if it is absent
FLY = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-P", "-m", "asmc_offboard"]
DECOY = 'raise ImportError("the decoy {name}/ of the current folder was imported")\n'


def fly(cwd: Path, *args: str, timeout: float = 120) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    proc = subprocess.run([*FLY, "fly", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, check=False, stdin=subprocess.DEVNULL)
    return proc, time.monotonic() - t0


def error_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("asmc-offboard: error:")]


@pytest.mark.e2e
def test_that_fly_run_beside_a_decoy_package_flies_the_installed_one(tmp_path):
    # Fixture: the folder looks like a checkout's root, with packages of the same names that
    # cannot be imported (the checkout's asmc_offboard/ lacks asmc_offboard.defaults)
    for name in ("asmc_offboard", "sitl_mock"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(DECOY.format(name=name))
    # Test
    # speed-up 2: a 2-core machine busy with a C++ build cannot keep the mock and fly on
    # schedule at 10 (a 20 ms stall of ours is 0.2 s of held setpoints in its time: a tilt
    # breach in 1 of 6 runs idle) nor at 4 (a 30.3° tilt breach, once, beside two g++ -O2)
    proc, _ = fly(tmp_path, "hover", "--speedup", "2", "--quiet", "--log", "flight")
    # Assert: the mock (started by fly, from this folder) flew the whole mission
    mock_log = (tmp_path / "flight" / "mock.log").read_text()
    assert "decoy" not in mock_log and "decoy" not in proc.stderr
    assert proc.returncode == 0, proc.stderr + mock_log
    assert "exit: finished" in proc.stdout


@pytest.mark.e2e
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_that_fly_stops_at_once_with_the_mock_log_when_its_mock_dies_while_connecting(
        tmp_path, autopilot):
    # an argument the mock refuses: it exits at once, before its first HEARTBEAT
    proc, took = fly(tmp_path, "hover", "--autopilot", autopilot, "--quiet", "--log", "flight",
                     "--mock-arg=--no-such-option")
    assert proc.returncode == 2, proc.stderr
    assert took < 20.0  # not the 90 s connect timeout (measured 2.4 s PX4 / 3.5 s ArduPilot)
    [line] = error_lines(proc.stderr)
    assert "the bundled mock vehicle" in line and "exited with code 2" in line
    assert "while fly was connecting to it" in line
    assert f"last lines of {Path('flight') / 'mock.log'}" in line
    assert "unrecognized arguments: --no-such-option" in line  # the mock's own last line


@pytest.mark.e2e
def test_that_fly_ends_with_an_error_naming_the_mock_when_it_dies_in_flight(tmp_path):
    # Fixture: a real-time hover (17.5 s), the mock killed once the flight has begun
    proc = subprocess.Popen([*FLY, "fly", "hover", "--quiet", "--log", "flight"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    try:
        started = proc.stderr.readline()
        pid = int(re.search(r"\(pid (\d+)\)", started).group(1))
        assert proc.stderr.readline().startswith("waiting for heartbeat from udpin:")
        assert proc.stderr.readline().startswith("-- connected: px4, system 1")
        # engaged and flying: the flight log has its first cycles (~3.5 s idle; a wall-time
        # sleep would be the machine's)
        csv_path = tmp_path / "flight" / "flight.csv"
        deadline = time.monotonic() + 60.0
        while not (csv_path.exists() and len(csv_path.read_text().splitlines()) > 10):
            assert time.monotonic() < deadline and proc.poll() is None, "never flew"
            time.sleep(0.05)
        # Test
        os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()
        out, err = proc.communicate(timeout=60)
        took = time.monotonic() - killed
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    # Assert: the link loss ends the flight (exit 4) within its staleness limit, and the cause
    # is named (measured: 1.4 s from the kill to fly's exit)
    assert proc.returncode == 4, err
    assert took < 10.0
    assert "exit: link_lost" in out
    [line] = error_lines(err)
    assert f"(pid {pid}) was killed by signal 9 while fly was flying it" in line
    assert "sitl-mock: px4 on udpout:" in line  # the last line the mock wrote


@pytest.mark.e2e
@pytest.mark.parametrize(("args", "named"), [
    (["--scenario", "D"], "--scenario: key 'scenario': = 'D' is not a scenario of the bundled "
                          "mock; allowed: none, A, B, C"),
    (["--speedup", "0"], "--speedup: key 'speedup': = 0 is out of range; allowed 0.01 .. 1000"),
    (["--speedup", "nan"], "--speedup: key 'speedup': = nan is out of range"),
])
def test_that_a_value_the_mock_would_refuse_is_one_line_before_anything_starts(
        tmp_path, args, named):
    proc, took = fly(tmp_path, "hover", *args)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == error_lines(proc.stderr)  # nothing but the error
    [line] = error_lines(proc.stderr)
    assert named in line
    assert took < 20.0
    assert not (tmp_path / "logs").exists()  # no flight, no log folder, no mock started


def test_that_the_mock_accepts_exactly_what_fly_lets_through():
    # one list of scenarios and one speed-up range, the mock's (sitl_mock/options.py)
    from asmc_offboard.cli.embedded_mock import check_mock_options
    from asmc_offboard.errors import ConfigError
    from sitl_mock.cli import bundled_configs
    from sitl_mock.options import SCENARIOS, MockOptions

    for scenario in SCENARIOS:
        for speedup in (0.01, 1.0, 1000.0):
            check_mock_options(speedup, scenario)
            MockOptions(**bundled_configs(), speedup=speedup, scenario=scenario)
    for speedup in (0.0099, 1000.1, float("inf")):
        with pytest.raises(ConfigError):
            check_mock_options(speedup, None)
        with pytest.raises(ValueError):
            MockOptions(**bundled_configs(), speedup=speedup)


@pytest.mark.e2e
@pytest.mark.timeout(240)
def test_that_fly_controller_autopilot_flies_the_bundled_hover_on_the_ardupilot_mock(tmp_path):
    # the whole command as a user types it: the embedded ArduPilot mock, GUIDED takeoff first
    proc, _ = fly(tmp_path, "hover", "--controller", "autopilot", "--autopilot", "ardupilot",
                  "--speedup", "3", "--log", "flight", timeout=200)
    assert proc.returncode == 0, proc.stderr
    assert "as position targets for the autopilot's own controller" in proc.stderr
    assert re.search(r"-- GUIDED takeoff to \d+\.\d\d m \(MAV_CMD_NAV_TAKEOFF\)", proc.stderr)
    assert "streaming position targets" in proc.stderr
    assert "exit: finished" in proc.stdout and "handed back in: land (confirmed)" in proc.stdout
    meta = json.loads((tmp_path / "flight" / "meta.json").read_text())
    assert meta["controller"] == "autopilot" and "motor_out_mean" in meta["columns"]
    assert meta["autopilot_params_set"] == {}  # GUID_OPTIONS is not needed for position targets
