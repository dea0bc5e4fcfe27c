"""`asmc-offboard fly` exit codes, through the real command line (cli.main -> fly_cmd._fly ->
fly_mission -> session), with the connection replaced by the in-memory simulated vehicle.

fly_cmd.py documents: 0 finished, 1 error, 2 refused before flying, 3 safety breach (hold),
4 link lost (or telemetry stale), 130 Ctrl-C. Code 2 (bad config / URL) is covered in
test_cli_errors.py and test_offboard_e2e.py.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from fakes import SimLink, replace_state

from asmc_offboard import cli
from asmc_offboard.cli import fly_cmd
from asmc_offboard.errors import CommandRejected
from asmc_offboard.flight.log import read_flight_log
from asmc_offboard.link.modes import FlightMode

REPO = Path(__file__).resolve().parents[2]
MISSION = """name: exit-codes
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 30
segments:
  - {kind: takeoff, altitude_m: 1.0, speed_m_s: 0.5}
  - {kind: hold, duration_s: 3.0}
  - {kind: land, speed_m_s: 0.5}
"""


def _run(tmp_path: Path, monkeypatch, link: SimLink, capsys) -> tuple[int, str, dict]:
    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION)

    async def connect(*_a, **_kw):
        return link
    monkeypatch.setattr(fly_cmd, "connect_with_retry", connect)
    code = cli.main(["fly", str(mission), "--connect", "udpin:127.0.0.1:9", "--quiet",
                     "--log", str(tmp_path / "log")])
    out = capsys.readouterr().out
    _, meta = read_flight_log(tmp_path / "log")
    return code, out, meta


def test_that_a_finished_mission_exits_0(tmp_path, monkeypatch, capsys):
    link = SimLink()
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 0, out
    assert "exit: finished" in out and "handed back in: land (confirmed)" in out
    assert meta["exit_reason"] == "finished" and link.closed and not link.armed


def test_that_a_safety_breach_exits_3_in_hold(tmp_path, monkeypatch, capsys):
    def tilt_at_4s(tel):
        return replace_state(tel, euler_rad=(0.7, 0.0, 0.0)) if tel.time_boot_s >= 4.0 else tel
    link = SimLink(tamper=tilt_at_4s)
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 3, out
    assert "exit: safety_breach (tilt 40.1 deg above 30.0 deg)" in out
    assert link.modes[-1] is FlightMode.HOLD and meta["handback_mode"] == "hold"


def test_that_a_link_cut_exits_4_after_asking_for_land_once(tmp_path, monkeypatch, capsys):
    link = SimLink(silent_after_s=4.0)
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 4, out
    assert meta["exit_reason"] == "link_lost"
    hand_back = link.mode_requests[1:]
    assert hand_back == [(FlightMode.LAND, 0.5, False)]    # once, best-effort
    assert link.healthy_calls == [False]                    # companion heartbeat stopped


def test_that_stale_telemetry_with_a_live_heartbeat_exits_4_in_hold(tmp_path, monkeypatch, capsys):
    link = SimLink(silent_after_s=4.0, heartbeat_lives=True)
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 4, out
    assert meta["exit_reason"] == "stale_telemetry"
    assert link.mode_requests[1:] == [(FlightMode.HOLD, 0.5, False)]
    assert link.modes[-1] is FlightMode.HOLD


def test_that_ctrl_c_exits_130_after_landing(tmp_path, monkeypatch, capsys):
    def ctrl_c(n):
        if n == 400:
            os.kill(os.getpid(), signal.SIGINT)
    link = SimLink(on_sample=ctrl_c)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    finally:
        signal.signal(signal.SIGINT, old)
    assert code == 130, out
    assert meta["exit_reason"] == "interrupted" and link.modes[-1] is FlightMode.LAND
    assert not link.armed


class _SilentOnceArmed(SimLink):
    """The link dies the moment the vehicle arms: the failure reaches fly from the arming step
    (before the flight loop), not from the loop's own stale check."""

    async def arm(self, timeout_s=3.0):
        self.silent_after_s = self.sim.state().t_s
        await asyncio.sleep(1.6)  # the ack comes late: the keep-alive sees > 2 x 0.5 s of silence
        await super().arm(timeout_s)


def test_that_a_link_lost_while_arming_exits_4_not_2(tmp_path, monkeypatch, capsys):
    link = _SilentOnceArmed()
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 4, out                                   # armed: a flight's outcome
    assert meta["exit_reason"] == "link_lost" and meta["handback_mode"] == "land"
    assert link.mode_requests[-1] == (FlightMode.LAND, 0.5, False)


class _RefusesAfterArming(SimLink):
    """The autopilot starts refusing setpoints (a backend raising CommandRejected) in flight."""

    async def send_attitude_target(self, q_enu_flu, thrust_norm):
        if self.armed and self.n >= 300:
            raise CommandRejected("setpoint refused by the autopilot")
        await super().send_attitude_target(q_enu_flu, thrust_norm)


def test_that_a_command_refused_in_flight_exits_1_after_landing(tmp_path, monkeypatch, capsys):
    link = _RefusesAfterArming()
    code, out, meta = _run(tmp_path, monkeypatch, link, capsys)
    assert code == 1, out
    assert meta["exit_reason"] == "error" and "setpoint refused" in meta["exit_detail"]
    assert meta["handback_mode"] == "land" and link.modes[-1] is FlightMode.LAND


class _RefusesToArm(SimLink):
    async def arm(self, timeout_s=3.0):
        raise CommandRejected("arming denied", command=400, result=4, result_name="FAILED")


def test_that_a_vehicle_refusing_to_arm_exits_2_never_armed(tmp_path, monkeypatch, capsys):
    link = _RefusesToArm()
    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION)
    offboard = tmp_path / "offboard.yaml"                  # retry the refused arm for 0.3 s
    offboard.write_text((REPO / "configs" / "offboard.yaml").read_text().replace(
        "arm_timeout_s: 20.0", "arm_timeout_s: 0.3"))

    async def connect(*_a, **_kw):
        return link
    monkeypatch.setattr(fly_cmd, "connect_with_retry", connect)
    code = cli.main(["fly", str(mission), "--connect", "udpin:127.0.0.1:9", "--quiet",
                     "--offboard-config", str(offboard), "--log", str(tmp_path / "log")])
    err = capsys.readouterr().err
    assert code == 2 and "arming refused" in err and "arming denied" in err
    assert not link.armed


DRIVER = r"""
import sys
sys.path.insert(0, {tests!r})
from fakes import SimLink
from asmc_offboard import cli
from asmc_offboard.cli import fly_cmd

class Broken(SimLink):
    async def next_telemetry(self, timeout_s):
        if self.n == 450:
            raise RuntimeError("flight code blew up")
        return await super().next_telemetry(timeout_s)

async def connect(*a, **kw):
    return Broken()
fly_cmd.connect_with_retry = connect
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.e2e
def test_that_an_exception_in_flight_code_exits_1_after_landing(tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION)
    proc = subprocess.run([sys.executable, "-c", DRIVER.format(tests=str(REPO / "tests")),
                           "fly", str(mission), "--connect", "udpin:127.0.0.1:9", "--quiet",
                           "--log", str(tmp_path / "log")], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 1, proc.stderr
    assert "RuntimeError: flight code blew up" in proc.stderr
    _, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "error" and meta["handback_mode"] == "land"
