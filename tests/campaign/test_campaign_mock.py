"""`asmc-offboard campaign` flying the mock vehicle, run as a user runs it (every flight a real
`fly` process over loopback sockets to a mock in its own process): the embedded mock, a mock
started by the campaign as a target's autopilot and reused, resuming, and Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from asmc_offboard.campaign.runner import finished
from asmc_offboard.link.loopback import free_port

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

CLI = [sys.executable, "-P", "-m", "asmc_offboard"]


def campaign(cwd: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "campaign", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, check=False, stdin=subprocess.DEVNULL)


def _processes_mentioning(text: str) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd:
            pids.append(int(proc.name))
    return pids


def test_that_a_tiny_campaign_flies_the_embedded_mock_and_tabulates_it(tmp_path):
    (tmp_path / "c.yaml").write_text(
        "runs: 1\ncontrollers: [asmc, pid]\noutput: out\n"
        "targets:\n  - {name: mock, autopilot: px4, speedup: 4, missions: [hover]}\n")
    proc = campaign(tmp_path, "c.yaml")
    assert proc.returncode == 0, proc.stderr
    assert "2 flights, 2 finished" in proc.stdout
    out = tmp_path / "out"
    doc = json.loads((out / "results.json").read_text())
    flights = {f["controller"]: f for f in doc["flights"]}
    assert set(flights) == {"asmc", "pid"}
    for f in flights.values():
        assert f["exit_reason"] == "finished" and f["exit_code"] == 0
        assert f["rows"] > 500            # ~820 cycles measured at 50 Hz
        assert 0.0 < f["rmse_m"] < 0.5    # measured 0.09 m (asmc), 0.22 m (pid)
        assert f["events"] == []          # hover has no mission actions
    (whole,) = doc["summary"]
    ratio = whole["ratios"]["pid"]["rmse_m"]
    assert ratio == pytest.approx(flights["asmc"]["rmse_m"] / flights["pid"]["rmse_m"])
    md = (out / "results.md").read_text()
    assert "2 flights: 2 finished, 0 not" in md
    assert "| mock | hover | asmc | 1 | finished |" in md
    assert f"| mock | hover | whole flight | {flights['asmc']['rmse_m']:.3f} | " \
           f"{flights['pid']['rmse_m']:.3f} | {ratio:.2f} |" in md
    assert (out / "mock" / "hover" / "compare.png").stat().st_size > 10_000
    assert (out / "mock" / "hover" / "asmc" / "run-1" / "mock.log").exists()
    # resumable: nothing is flown again, the results are the same flights
    again = campaign(tmp_path, "c.yaml")
    assert again.returncode == 0, again.stderr
    assert "flown 0, already flown 2" in again.stderr
    rows = {f["controller"]: f["rows"]
            for f in json.loads((out / "results.json").read_text())["flights"]}
    assert rows == {c: f["rows"] for c, f in flights.items()}


def test_that_a_launched_autopilot_serves_every_flight_of_its_target_then_stops(tmp_path):
    port = free_port()
    mark = f"udpout:127.0.0.1:{port}"
    (tmp_path / "c.yaml").write_text(
        "runs: 1\ncontrollers: [pid, asmc]\noutput: out\ntargets:\n"
        f"  - name: px4\n    autopilot: px4\n    connect: udpin:127.0.0.1:{port}\n"
        f"    launch: {{command: [{sys.executable}, -P, -m, sitl_mock, --autopilot, px4, "
        f"--connect, '{mark}', --speedup, '2'], ready_after_s: 1, per: target}}\n"
        "    between_flights_s: 1\n    missions: [hover]\n")
    proc = campaign(tmp_path, "c.yaml")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("starting the autopilot of px4") == 1   # one instance, two flights
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    assert [f["exit_reason"] for f in doc["flights"]] == ["finished", "finished"]
    (log,) = (tmp_path / "out" / "px4" / "sitl").glob("*.log")
    assert "sitl-mock: px4 on " + mark in log.read_text()
    assert _processes_mentioning(mark) == []   # stopped when the target was done


def test_that_ctrl_c_lands_the_flight_stops_the_autopilot_and_writes_the_results(tmp_path):
    port = free_port()
    mark = f"udpout:127.0.0.1:{port}"
    (tmp_path / "c.yaml").write_text(
        "runs: 2\ncontrollers: [asmc]\noutput: out\ntargets:\n"
        f"  - name: px4\n    autopilot: px4\n    connect: udpin:127.0.0.1:{port}\n"
        f"    launch: {{command: [{sys.executable}, -P, -m, sitl_mock, --autopilot, px4, "
        f"--connect, '{mark}', --speedup, '2'], ready_after_s: 1, per: target}}\n"
        "    missions: [hover]\n")
    p = subprocess.Popen([*CLI, "campaign", "c.yaml"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    csv = tmp_path / "out" / "px4" / "hover" / "asmc" / "run-1" / "flight.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:   # armed and climbing: 100 rows (2 s of flight)
        if csv.exists() and len(csv.read_text().splitlines()) > 100:
            break
        time.sleep(0.2)
    else:
        p.kill()
        pytest.fail("the first flight did not start")
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    assert "campaign interrupted" in stderr
    meta = json.loads(csv.with_name("meta.json").read_text())
    assert meta["exit_reason"] == "interrupted"
    assert meta["handback_mode"] is not None      # it landed (handed back), not killed
    md = (tmp_path / "out" / "results.md").read_text()
    assert "| px4 | hover | asmc | 1 | interrupted |" in md
    assert "| px4 | hover | asmc | 2 | not_flown |" in md
    assert _processes_mentioning(str(tmp_path)) == []   # no fly left behind
    assert _processes_mentioning(mark) == []            # nor the autopilot it started
    # the interrupted flight is flown again when the campaign resumes
    assert not finished(csv.parent)
