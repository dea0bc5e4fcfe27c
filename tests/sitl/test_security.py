"""Signing, pinning and the plausibility gate against REAL ArduPilot and PX4 SITL (marked `sitl`).

ArduPilot (one boot, its SERIAL1 sent to our UDP port with ``--serial1 udpclient:...``):
1. the rising circle unsigned over that UDP link, twice (the second is the baseline);
2. ``asmc-offboard signing setup`` over tcp:5760 (ArduPilot's channel 0, which it always accepts
   unsigned: the trusted link), then
3. an unsigned ``fly`` over UDP is refused before arming, and
4. the rising circle signed over UDP, while a spoofer sends unsigned telemetry with the
   autopilot's ids to the same port: it must finish with the baseline's RMSE (within 10 %) and
   count the spoofer's packets as rejected.

PX4 v1.16 has no signing: the rising circle while one spoofer sends from another address and,
once airborne, a second forges PX4's own source address (127.0.0.1:14580) through a raw socket.
The first is dropped by the pinned address; the second by the plausibility gate, and because it
persists the flight is handed back in HOLD within 0.5 s. Then the forger runs from the start:
two streams before arming, so `fly` refuses.

Run with the other SITL tests (docs/sitl.md): ``.venv/bin/python -m pytest -m sitl -v``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sitl_autopilots import ArduPilotSitl, Px4Sitl
from spoof import Spoofer, hold_latency_after_forgery_s, raw_sockets_allowed

from asmc_offboard.flight.log import position_rmse_m, read_flight_log, steady_state_mask

pytestmark = [pytest.mark.sitl, pytest.mark.e2e, pytest.mark.timeout(1500)]

ROOT = Path(__file__).resolve().parents[2]
CIRCLE = ROOT / "configs" / "missions" / "rising_circle.yaml"
AP_UDP_PORT = 14561  # ArduPilot SERIAL1 -> this port
PX4_SOURCE = ("127.0.0.1", 14580)  # PX4 SITL's offboard link sends from here to 14540
PX4_BOUND_M = 0.25  # tests/sitl/test_flights.py: PX4 measured 0.15-0.21 m


def _cli(*args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "asmc_offboard.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout_s,
                          stdin=subprocess.DEVNULL, check=False)


def _fly(url: str, log_dir: Path, autopilot: str, *extra: str) -> tuple[int, float, dict, str]:
    proc = _cli("fly", str(CIRCLE), "--connect", url, "--autopilot", autopilot, "--log",
                str(log_dir), "--quiet", "--connect-timeout", "60", *extra)
    out = proc.stdout + proc.stderr
    if not (log_dir / "flight.csv").exists():
        return proc.returncode, float("nan"), {}, out
    data, meta = read_flight_log(log_dir)
    rmse = position_rmse_m(data, steady_state_mask(data)) if len(data["t_boot_s"]) else float("nan")
    return proc.returncode, rmse, meta, out


def test_that_ardupilot_flies_signed_with_the_unsigned_rmse_and_refuses_unsigned(tmp_path):
    why = ArduPilotSitl.missing()
    if why:
        pytest.skip(why)
    url = f"udpin:127.0.0.1:{AP_UDP_PORT}"
    key = tmp_path / "ardupilot.key"
    results: dict[str, object] = {}
    with ArduPilotSitl(log_path=tmp_path / "ardupilot.log",
                       # SERIAL0 without ":wait": SITL would not start before tcp:5760 is used
                       extra_args=["--serial0", "tcp:0",
                                   "--serial1", f"udpclient:127.0.0.1:{AP_UDP_PORT}"]):
        # ArduPilot tracks a little better from its second flight after boot on (0.0161 m, then
        # 0.0138 m on 2026-12-15): compare the signed flight with a later unsigned one
        code, rmse_first, _, out = _fly(url, tmp_path / "unsigned-1", "ardupilot",
                                        "--set-guid-options")
        assert code == 0, out[-3000:]
        code, rmse_unsigned, _, out = _fly(url, tmp_path / "unsigned-2", "ardupilot")
        assert code == 0, out[-3000:]
        assert _cli("signing", "new-key", str(key)).returncode == 0
        setup = _cli("signing", "setup", "--connect", ArduPilotSitl.url, "--key", str(key),
                     "--autopilot", "ardupilot", "--connect-timeout", "30")
        assert setup.returncode == 0, setup.stdout + setup.stderr
        assert "installed on ardupilot system 1" in setup.stdout
        code, _, _, out = _fly(url, tmp_path / "refused", "ardupilot")
        assert code == 2 and "signs its MAVLink messages" in out, out[-3000:]
        spoofer = Spoofer(AP_UDP_PORT)
        spoofer.start()
        try:
            code, rmse_signed, meta, out = _fly(url, tmp_path / "signed", "ardupilot",
                                                "--signing-key", str(key))
        finally:
            spoofer.stop()
        assert code == 0, out[-3000:]
    results.update(unsigned_first=rmse_first, unsigned=rmse_unsigned, signed=rmse_signed,
                   rejected=meta["link"]["rx_rejected"], spoofed=meta["link"]["rx_spoofed"],
                   sent=spoofer.sent)
    (tmp_path / "results.json").write_text(json.dumps(results))
    print("ardupilot signing:", results)
    assert meta["exit_reason"] == "finished" and meta["handback_ok"]
    assert abs(rmse_signed - rmse_unsigned) <= 0.10 * rmse_unsigned
    # the spoofer sends from another address than ArduPilot's: dropped before parsing
    # (rx_spoofed), so before the signature check too (rx_rejected: what reached it). On
    # 2026-12-25: 5776 + 84 of 6056; the test had counted rx_rejected alone, from before the
    # address check moved ahead of parsing (7870f36)
    assert meta["link"]["signed"] and spoofer.sent > 1000
    assert meta["link"]["rx_spoofed"] + meta["link"]["rx_rejected"] >= 0.9 * spoofer.sent
    assert meta["link"]["rx_implausible_armed"] == 0  # on the ground a yaw alignment may jump


def _wait_mission_time(log_dir: Path, proc: subprocess.Popen, t_mission_s: float,
                       timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    csv_path = log_dir / "flight.csv"
    while time.monotonic() < deadline:
        assert proc.poll() is None, "fly ended before the spoofer started"
        if csv_path.exists():
            lines = csv_path.read_text().splitlines()
            if len(lines) > 2 and float(lines[-2].split(",")[1]) >= t_mission_s:
                return
        time.sleep(0.1)
    raise AssertionError(f"fly did not reach mission time {t_mission_s} s")


@pytest.mark.skipif(not raw_sockets_allowed(), reason="forging PX4's source address needs a raw "
                    "socket (root / CAP_NET_RAW)")
def test_that_px4_ignores_a_spoofer_elsewhere_and_forged_packets_from_its_own_address(tmp_path):
    why = Px4Sitl.missing()
    if why:
        pytest.skip(why)
    elsewhere = Spoofer(14540)
    forged = Spoofer(14540, offset_east_m=2.0, forged_source=PX4_SOURCE)
    log_dir = tmp_path / "spoofed"
    with Px4Sitl(log_path=tmp_path / "px4.log"):
        elsewhere.start()
        proc = subprocess.Popen(
            [sys.executable, "-m", "asmc_offboard.cli", "fly", str(CIRCLE), "--connect",
             Px4Sitl.url, "--autopilot", "px4", "--log", str(log_dir), "--quiet",
             "--connect-timeout", "60"], cwd=ROOT, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            _wait_mission_time(log_dir, proc, 8.0)  # airborne, on the way to the circle
            forged.start()
            out, _ = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
            elsewhere.stop()
            forged.stop()
    # the same forger running before arming (a fresh boot: the flight above ended in HOLD, in
    # the air): two streams, so no flight at all
    with Px4Sitl(log_path=tmp_path / "px4-early.log"):
        forged_early = Spoofer(14540, offset_east_m=2.0, forged_source=PX4_SOURCE)
        forged_early.start()
        try:
            code_early, _, _, out_early = _fly(Px4Sitl.url, tmp_path / "forged-early", "px4")
        finally:
            forged_early.stop()
    data, meta = read_flight_log(log_dir)
    link = meta["link"]
    err = np.sqrt(data["err_x_m"] ** 2 + data["err_y_m"] ** 2 + data["err_z_m"] ** 2)
    latency = hold_latency_after_forgery_s(log_dir / "flight.tlog")
    print("px4 spoofers:", {"max_err_m": float(err.max()), "hold_latency_s": latency,
                            "sent_elsewhere": elsewhere.sent, "sent_forged": forged.sent,
                            **link})
    # the forger keeps sending from PX4's own address: never flown on, held within 0.5 s
    assert proc.returncode == 3, out[-3000:]
    assert meta["exit_reason"] == "safety_breach" and meta["handback_mode"] == "hold"
    assert "implausible telemetry kept arriving" in meta["exit_detail"]
    assert latency <= 0.5
    assert float(err.max()) < 0.7  # PX4's own error stays below ~0.45 m; a forged sample: 2 m
    assert link["pinned_address"] == f"{PX4_SOURCE[0]}:{PX4_SOURCE[1]}"
    # (it also sent while PX4 booted and fly was not listening yet: 88 % counted on 2026-12-15)
    assert link["rx_spoofed"] >= 0.75 * elsewhere.sent > 500
    assert link["rx_implausible"] >= 0.5 * forged.sent > 10
    assert elsewhere.received_setpoints == 0
    assert code_early == 2 and "conflicting telemetry" in out_early, out_early[-3000:]
