"""Signed links, a pinned autopilot address and the plausibility gate, flown against the mock.

Each test runs `sitl-mock` in its own process on free 127.0.0.1 ports and flies with the real
pymavlink backend. A spoofer (tests/spoof.py) sends LOCAL_POSITION_NED and
ATTITUDE_QUATERNION with the autopilot's ids (system 1, component 1) to the controller's port,
50 times a second, claiming the vehicle is 5 m east of where it is and rolled 30°.

Measured on 2026-12-15 on this machine (mock at speed-up 3): the unspoofed short circle
flies to a steady-state RMSE of about 0.002 m; the bound below is 3x the spread seen.
"""

from __future__ import annotations

import asyncio
import socket
from pathlib import Path

import pytest
import yaml
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from conftest_mock import free_port, mock_process
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as ml
from spoof import Spoofer, hold_latency_after_forgery_s, raw_sockets_allowed

from asmc_offboard.cli import main
from asmc_offboard.cli.fly_cmd import connect_with_retry
from asmc_offboard.errors import ImplausibleTelemetry
from asmc_offboard.flight.log import TLOG_NAME, position_rmse_m, read_flight_log, steady_state_mask
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.signing import SigningConfig, write_new_key
from asmc_offboard.mission import compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(180)]

SPEEDUP = 3.0
OFFBOARD = bundled_offboard(status_period_s=0.0, set_guid_options=True)
RMSE_BOUND_M = 0.006  # the unspoofed circle: ~0.002 m (see the module docstring)
SHORT = {
    "name": "security-circle",
    "safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 4], "z": [-0.5, 5]},
               "max_tilt_deg": 35, "max_speed_m_s": 3.0, "min_altitude_m": 0.3},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 1.0},
        {"kind": "hold", "duration_s": 1.0},
        {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0, "omega_rad_s": 0.5,
         "climb_m_s": 0.1, "duration_s": 10.0, "ramp_s": 2.0},
        {"kind": "land", "speed_m_s": 1.0},
    ],
}


async def _fly(url: str, log_dir: Path, signing: SigningConfig | None = None,
               spoofer: Spoofer | None = None):
    """Connect, start the spoofer (once the autopilot is known), fly, stop the spoofer and
    let its last packets land, then read the link's counters."""
    mission = compile_mission(SHORT, SHORT["name"])
    link = await connect_with_retry(url, 60.0, None, str(log_dir / TLOG_NAME), signing)
    try:
        if spoofer is not None:
            spoofer.start()
        try:
            result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                          log_dir, handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
        finally:
            if spoofer is not None:
                spoofer.stop()
        await asyncio.sleep(0.3)
        stats = link.stats()
    finally:
        await link.close()
    data, meta = read_flight_log(log_dir)
    rmse = position_rmse_m(data, steady_state_mask(data))
    return result, stats, rmse, meta


def _mock_args(autopilot: str, *connect: str, extra: tuple[str, ...] = (),
               speedup: float = SPEEDUP) -> list[str]:
    # link security, not tracking: the ideal vehicle (docs/mock.md), so the RMSE bounds below
    # show the flight untouched by the spoofers
    args = ["--autopilot", autopilot, "--ideal", "--speedup", f"{speedup:g}", "--ready-after", "1"]
    for c in connect:
        args += ["--connect", c]
    return args + list(extra)


def _key(tmp_path: Path) -> tuple[Path, SigningConfig]:
    path = tmp_path / "vehicle.key"
    assert main(["signing", "new-key", str(path)]) == 0
    return path, SigningConfig.from_key_file(path)


def test_that_setup_installs_the_key_and_a_signed_flight_ignores_an_unsigned_spoofer(
        tmp_path, capsys):
    key_path, cfg = _key(tmp_path)
    tcp, udp = free_port(socket.SOCK_STREAM), free_port()
    # ArduPilot personality: link 0 (tcp, its "channel 0") accepts unsigned, link 1 does not
    with mock_process(_mock_args("ardupilot", f"tcpin:127.0.0.1:{tcp}",
                                 f"udpout:127.0.0.1:{udp}")) as mp:
        assert main(["signing", "setup", "--connect", f"tcp:127.0.0.1:{tcp}",
                     "--key", str(key_path), "--autopilot", "ardupilot"]) == 0
        out = capsys.readouterr().out
        assert f"signing key {cfg.fingerprint} installed on ardupilot system 1" in out
        spoofer = Spoofer(udp)
        result, stats, rmse, meta = asyncio.run(_fly(f"udpin:127.0.0.1:{udp}",
                                                     tmp_path / "log", cfg, spoofer))
        summary = mp.stop()
    assert result.reason is ExitReason.FINISHED and result.handback_ok
    assert rmse < RMSE_BOUND_M
    assert stats.signed and spoofer.sent > 400
    # it sends from another address than the pinned one: dropped before parsing, so before
    # the signature check too (a loaded loopback drops a few)
    assert 0.9 * spoofer.sent <= stats.rx_spoofed + stats.rx_rejected <= spoofer.sent
    assert stats.rx_spoofed >= 0.9 * spoofer.sent
    assert stats.rx_implausible == 0  # nothing forged got as far as the gate
    assert meta["link"]["signing_key_id"] == cfg.fingerprint
    # meta.json is written as the flight ends; the spoofer runs until fly_mission returns, so a
    # few of its packets (2 at 100 pkt/s in a loaded run, 2026-12-15) are counted after that
    assert stats.rx_spoofed - 10 <= meta["link"]["rx_spoofed"] <= stats.rx_spoofed
    # the key is nowhere in the log directory, and the timestamp file moved on
    for f in (tmp_path / "log").iterdir():
        blob = f.read_bytes()
        assert cfg.key not in blob and cfg.key.hex().encode() not in blob, f.name
    assert int(cfg.timestamp_file.read_text()) > 0
    assert summary["bad_signature"] == 0  # every packet of ours verified on the vehicle


def test_that_an_unsigned_fly_is_refused_before_arming_and_a_wrong_key_is_named(
        tmp_path, capsys):
    key_path, _ = _key(tmp_path)
    tcp, udp = free_port(socket.SOCK_STREAM), free_port()
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(SHORT))
    wrong = tmp_path / "wrong.key"
    write_new_key(wrong)
    log = tmp_path / "mock.csv"
    with mock_process(_mock_args("ardupilot", f"tcpin:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{udp}",
                                 extra=("--signing-key", str(key_path), "--log", str(log)))) as mp:
        code = main(["fly", str(mission), "--connect", f"udpin:127.0.0.1:{udp}", "--quiet",
                     "--log", str(tmp_path / "unsigned"), "--set-guid-options"])
        err = capsys.readouterr().err
        assert code == 2
        assert "signs its MAVLink messages" in err and "--signing-key" in err
        code = main(["fly", str(mission), "--connect", f"udpin:127.0.0.1:{udp}", "--quiet",
                     "--log", str(tmp_path / "wrong"), "--signing-key", str(wrong),
                     "--connect-timeout", "2"])
        err = capsys.readouterr().err
        assert code == 2 and "failed the signature check" in err
        mp.stop()
    events = Path(str(log) + ".events").read_text()
    assert "armed" not in events.replace("disarmed", "")  # never armed


def test_that_the_mavsdk_backend_refuses_to_fly_unsigned_when_a_key_is_given(tmp_path, capsys):
    key_path, _ = _key(tmp_path)
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(SHORT))
    code = main(["fly", str(mission), "--connect", "mavsdk+udpin://127.0.0.1:1",
                 "--signing-key", str(key_path), "--quiet", "--log", str(tmp_path / "log"),
                 "--connect-timeout", "2"])
    assert code == 2 and "MAVSDK backend cannot sign" in capsys.readouterr().err


def test_that_a_key_file_others_can_read_stops_fly_before_connecting(tmp_path, capsys):
    key_path, _ = _key(tmp_path)
    key_path.chmod(0o644)
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(SHORT))
    code = main(["fly", str(mission), "--connect", "udpin:127.0.0.1:1", "--quiet",
                 "--signing-key", str(key_path), "--log", str(tmp_path / "log")])
    err = capsys.readouterr().err
    assert code == 2 and str(key_path) in err and "chmod 600" in err


def test_that_a_spoofer_at_another_address_is_dropped_counted_and_gets_no_setpoints(tmp_path):
    udp = free_port()
    with mock_process(_mock_args("px4", f"udpout:127.0.0.1:{udp}")) as mp:
        spoofer = Spoofer(udp)
        result, stats, rmse, meta = asyncio.run(_fly(f"udpin:127.0.0.1:{udp}", tmp_path / "log",
                                                     spoofer=spoofer))
        mp.stop()
    assert result.reason is ExitReason.FINISHED and result.handback_ok
    assert rmse < RMSE_BOUND_M
    assert spoofer.sent > 400
    assert 0.9 * spoofer.sent <= stats.rx_spoofed <= spoofer.sent
    assert stats.rx_implausible == 0, (stats.rx_implausible, stats.last_implausible)
    assert spoofer.received_setpoints == 0  # pymavlink's udpin would have sent it every one
    host, port = meta["link"]["pinned_address"].split(":")
    assert host == "127.0.0.1" and int(port) != spoofer.source_port


def _hold_latency_s(tlog: Path, jump_boot_s: float) -> float:
    """Wall time from the first LOCAL_POSITION_NED at or after the jump to the HOLD request."""
    f = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    first = hold = None
    while True:
        m = f.recv_match()
        if m is None:
            break
        t = m._timestamp
        if m.get_type() == "LOCAL_POSITION_NED" and first is None and \
                m.time_boot_ms / 1000.0 >= jump_boot_s:
            first = t
        if first is not None and m.get_type() == "COMMAND_LONG" and \
                m.command == ml.MAV_CMD_DO_SET_MODE and hold is None:
            hold = t
    assert first is not None and hold is not None, (first, hold)
    return hold - first


def test_that_a_position_jump_in_flight_is_never_flown_on_and_holds_within_half_a_second(
        tmp_path):
    udp = free_port()
    jump_s = 12.0  # vehicle time: on the circle
    with mock_process(_mock_args("px4", f"udpout:127.0.0.1:{udp}",
                                 extra=("--position-jump", f"{jump_s}:1.0"))) as mp:
        result, stats, _rmse, _meta = asyncio.run(_fly(f"udpin:127.0.0.1:{udp}", tmp_path / "log"))
        mp.stop()
    assert result.reason is ExitReason.SAFETY_BREACH
    assert "implausible telemetry kept arriving" in result.detail and "position" in result.detail
    assert result.handback_mode.value == "hold" and result.handback_ok
    assert stats.rx_implausible >= 3
    data, _ = read_flight_log(tmp_path / "log")
    # no logged (= flown) sample carries the 1 m jump: the tracking error stays small
    err = (data["err_x_m"] ** 2 + data["err_y_m"] ** 2 + data["err_z_m"] ** 2) ** 0.5
    assert float(err.max()) < 0.2
    assert _hold_latency_s(tmp_path / "log" / TLOG_NAME, jump_s) <= 0.5


def test_that_an_estimator_reset_on_the_ground_does_not_stop_the_flight(tmp_path):
    udp = free_port()
    with mock_process(_mock_args("px4", f"udpout:127.0.0.1:{udp}",
                                 extra=("--position-jump", "1.5:0.8"))) as mp:
        result, stats, rmse, _ = asyncio.run(_fly(f"udpin:127.0.0.1:{udp}", tmp_path / "log"))
        mp.stop()
    assert result.reason is ExitReason.FINISHED and rmse < RMSE_BOUND_M
    # the jumped samples of its first 0.5 s (resync_after_s) are rejected, then it is a reset:
    # at 50 Hz, 25 positions and the one that completes the 0.5 s
    assert 20 <= stats.rx_implausible <= 30


FORGED_SKIP = pytest.mark.skipif(not raw_sockets_allowed(), reason="forging a source address "
                                 "needs a raw socket (root / CAP_NET_RAW)")


async def _fly_forged(udp: int, log_dir: Path, start_when_airborne: bool):
    """Fly with a spoofer that forges the mock's own address (so pinning cannot tell), started
    at once or once the vehicle is armed and 0.5 m up."""
    mission = compile_mission(SHORT, SHORT["name"])
    link = await connect_with_retry(f"udpin:127.0.0.1:{udp}", 60.0, None,
                                    str(log_dir / TLOG_NAME))
    spoofer = Spoofer(udp, offset_east_m=2.0, forged_source=link.pinned_address)

    async def start_later():
        while start_when_airborne:
            tel = link.latest_telemetry()
            if tel is not None and tel.armed and tel.pos_enu_m[2] > 0.5:
                break
            await asyncio.sleep(0.01)
        spoofer.start()

    starter = asyncio.create_task(start_later())
    try:
        result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD, log_dir,
                                      handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    finally:
        starter.cancel()
        if spoofer._thread.is_alive():
            spoofer.stop()
        await asyncio.sleep(0.3)
        stats = link.stats()
        await link.close()
    return result, stats, spoofer.sent


@FORGED_SKIP
def test_that_forged_telemetry_from_the_pinned_address_in_flight_is_never_flown_on_and_holds(
        tmp_path):
    """The forger keeps sending beside the real samples: none of its samples is flown on, and
    because it persists, the flight is handed back in HOLD within 0.5 s."""
    udp = free_port()
    with mock_process(_mock_args("px4", f"udpout:127.0.0.1:{udp}")) as mp:
        result, stats, sent = asyncio.run(_fly_forged(udp, tmp_path / "log", True))
        mp.stop()
    data, _ = read_flight_log(tmp_path / "log")
    assert result.reason is ExitReason.SAFETY_BREACH, result.detail
    assert "implausible telemetry kept arriving" in result.detail
    assert result.handback_mode.value == "hold" and result.handback_ok
    assert stats.rx_spoofed == 0  # it came from the pinned address
    assert stats.rx_implausible >= 0.9 * sent > 5
    err = (data["err_x_m"] ** 2 + data["err_y_m"] ** 2 + data["err_z_m"] ** 2) ** 0.5
    assert float(err.max()) < 0.2  # no forged sample (2 m away) was flown on
    assert hold_latency_after_forgery_s(tmp_path / "log" / TLOG_NAME) <= 0.5


@FORGED_SKIP
def test_that_forged_telemetry_beside_the_real_one_before_arming_stops_the_flight(tmp_path):
    """Two telemetry streams from the autopilot's address, one forged: the mission origin
    cannot be trusted, so the session never arms. (Speed-up 1: the 1.2 s of streaming before
    the mode request then outlasts the 0.5 s the gate needs to see two streams.)"""
    udp = free_port()
    log = tmp_path / "mock.csv"
    with mock_process(_mock_args("px4", f"udpout:127.0.0.1:{udp}", speedup=1.0,
                                 extra=("--log", str(log)))) as mp:
        with pytest.raises(ImplausibleTelemetry,
                           match=r"conflicting telemetry: two (position|attitude) streams"):
            asyncio.run(_fly_forged(udp, tmp_path / "log", False))
        mp.stop()
    events = Path(str(log) + ".events").read_text()
    assert "armed" not in events.replace("disarmed", "")  # never armed
    assert "offboard" not in events.lower()  # not even the offboard mode was asked for
