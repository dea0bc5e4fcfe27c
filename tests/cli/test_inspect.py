"""`asmc-offboard inspect` as a user runs it: a subprocess against the bundled mock, both
personalities, with its real output and exit code."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.e2e


def run_cli(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "asmc_offboard", *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def _line(out: str, label: str) -> str:
    (line,) = [ln for ln in out.splitlines() if ln.startswith(label)]
    return line


def test_that_inspect_on_the_px4_mock_reports_ready_in_80_columns():
    proc = run_cli("inspect")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "Traceback" not in proc.stderr
    assert all(len(ln) <= 80 for ln in out.splitlines())
    assert _line(out, "autopilot").split()[1:3] == ["PX4", "1.16.0,"]  # the mock's version
    assert "disarmed" in _line(out, "state")
    assert _line(out, "estimator").startswith("estimator    [ok] ready: local position")
    assert _line(out, "hover thrust").endswith("MPC_THR_HOVER = 0.500")
    tel = _line(out, "telemetry")
    assert "[ok]" in tel and "asked 50 Hz, got" in tel
    got_hz = float(tel.split("got ")[1].split()[0])
    assert 40.0 <= got_hz <= 55.0
    assert _line(out, "signing").startswith("signing      [ok] off:")
    assert _line(out, "COM_OF_LOSS_T").split()[1:3] == ["1", "ok"]
    assert _line(out, "COM_OBL_RC_ACT").split()[1:3] == ["0", "ok"]
    assert _line(out, "result").startswith("result       ready for fly")
    assert "waiting for heartbeat from udpin:127.0.0.1:" in proc.stderr


def test_that_inspect_on_the_ardupilot_mock_asks_for_guid_options_bit_3_and_exits_3():
    proc = run_cli("inspect", "--autopilot", "ardupilot")
    assert proc.returncode == 3, proc.stderr
    out = proc.stdout
    assert all(len(ln) <= 80 for ln in out.splitlines())
    assert "ArduPilot 4.7.0-dev" in _line(out, "autopilot")
    assert _line(out, "hover thrust").endswith("MOT_THST_HOVER = 0.390")
    assert _line(out, "GUID_OPTIONS").split()[1:3] == ["0", "fix"]
    assert "set 8" in out and "--set-guid-options" in out
    assert _line(out, "GUID_TIMEOUT").split()[1:3] == ["3", "ok"]
    assert _line(out, "result").startswith("result       NOT ready for fly")


def test_that_inspect_json_is_one_object_with_every_verdict():
    proc = run_cli("inspect", "--json", "--passive")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["autopilot"] == "px4" and doc["ready"] is True
    assert doc["telemetry"] == "info" and "--passive" in doc["telemetry_note"]
    assert doc["rates_hz"]["asked"] == {}
    assert doc["rates_hz"]["unasked"]["HEARTBEAT"] > 0
    names = [p["name"] for p in doc["params"]]
    assert names[:3] == ["MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT"]
    assert {p["verdict"] for p in doc["params"]} <= {"ok", "info", "warn", "fix", "absent"}


def test_that_inspect_with_nothing_listening_is_one_line_and_exit_2():
    proc = run_cli("inspect", "--connect", "tcp:127.0.0.1:9", "--connect-timeout", "1")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("asmc-offboard: error:")
