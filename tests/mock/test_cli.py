"""The `sitl-mock` command line: a scripted run with a scenario, noise and a log, bad input, and
the validation of the options it builds (`MockOptions`)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import pytest
from bundled_configs import bundled_mock_options
from conftest_mock import REPO, free_port

from sitl_mock import cli
from sitl_mock.telemetry import Home


@pytest.mark.e2e
def test_that_a_cli_run_logs_the_trajectory_and_prints_its_counters(tmp_path):
    log = tmp_path / "mock.csv"
    out = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "--autopilot", "px4", "--ideal", "--connect",
         f"udpout:127.0.0.1:{free_port()}", "--speedup", "50", "--duration", "2", "--scenario",
         "C", "--inner", "pid", "--noise", "pos_m=0.01", "--seed", "3", "--log", str(log),
         "--log-every", "0.02"], cwd=REPO, capture_output=True, timeout=60, check=True)
    summary = json.loads(out.stdout.decode().strip().splitlines()[-1])
    assert summary["sim_time_s"] == pytest.approx(2.0)
    assert summary["messages_sent"] > 100 and summary["dropped_total"] == 0
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == 100
    assert [float(r["t_s"]) for r in rows[:3]] == pytest.approx([0.02, 0.04, 0.06])
    z = [float(r["z_enu_m"]) for r in rows]
    assert 0.002 < max(abs(v) for v in z) < 0.06  # noise of 1 cm on a vehicle at rest
    assert {r["armed"] for r in rows} == {"0"} and {r["mode"] for r in rows} == {"POSCTL"}


@pytest.mark.e2e   # the CLI in its own process
@pytest.mark.parametrize("args, message", [
    (["--speedup", "0"], "speedup"),
    (["--signing-key", "/nonexistent/key"], "cannot read signing key"),
])
def test_that_bad_cli_input_exits_2_with_a_clear_message(args, message):
    out = subprocess.run([sys.executable, "-m", "sitl_mock", *args], cwd=REPO,
                         capture_output=True, timeout=30)
    assert out.returncode == 2
    assert message in out.stderr.decode()


@pytest.mark.parametrize("kwargs, match", [
    ({"speedup": 0.0}, "speedup"),
    ({"scenario": "D"}, "scenario = 'D'; allowed none, A, B, C"),
    ({"connect": ("serial:/dev/ttyS0",)}, "scheme one of"),
    ({"connect": ("udpout:127.0.0.1:99999",)}, "port 99999"),
    ({"tick_s": 0.0025}, "whole physics steps"),
    ({"noise_std": {"wind": 1.0}}, "noise_std"),
    # the configs it flies are named, never assumed (sitl_mock.cli.bundled_configs names them)
    ({"scenario": "C", "scenarios_path": None}, "scenario = 'C' needs scenarios_path"),
    ({"realism_path": None}, "realism needs realism_path"),
])
def test_that_bad_options_name_the_key_and_the_allowed_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bundled_mock_options(**kwargs)


def test_that_the_cli_reports_bad_arguments_and_exits_2(capsys):
    assert cli.main(["--connect", "bogus"]) == 2
    assert "bogus" in capsys.readouterr().err
    assert cli.main(["--home", "91,0,0"]) == 2
    assert "lat in [-90, 90]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--autopilot", "inav"])
    assert Home.parse("1,2,3").geodetic(0.0, 0.0) == (1.0, 2.0)
    lat, _ = Home.parse("0,0,0").geodetic(1000.0, 0.0)
    assert lat == pytest.approx(math.degrees(1000.0 / 6_378_137.0))
