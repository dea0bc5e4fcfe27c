"""Probe real PX4 / ArduPilot SITL for the behaviours the mock copies (issue 12) and keep the wire.

    /tmp/heavy .venv/bin/python scripts/sitl_probe.py px4 --out /tmp/probe-px4
    /tmp/heavy .venv/bin/python scripts/sitl_probe.py ardupilot --out /tmp/probe-ap

One autopilot boots (tests/sitl_autopilots.py), this script talks raw pymavlink to it and writes
``probe.tlog`` (both directions of the offboard link), ``truth.tlog`` (the simulator's ground truth:
PX4 SIH's HIL_STATE_QUATERNION display link on udp 19410; ArduPilot's SIMSTATE on the same link)
and ``probe.json`` (the timings below, on the autopilot's own clock where it sends one).

PX4 (v1.16 SIH): listen 20 s to what it streams unasked; 50 Hz position + attitude; stream level
attitude targets, OFFBOARD, arm; thrust 0.75 for 3 s, 0.5 for 2 s; stop the stream; note when it
leaves OFFBOARD; command AUTO.LAND at once; wait (<= 90 s) for the disarm.

ArduPilot (Copter 4.7 SITL): GUIDED right after the first HEARTBEAT (disarmed, no position yet),
and again after its "ArduPilot Ready" (the first one does not survive the boot); note the boot time of the first LOCAL_POSITION_NED; arm, NAV_TAKEOFF to 5 m; 15 s of level attitude
targets in climb-rate mode (thrust 0.5 holds); LAND; wait for the disarm.

``sitl_probe.py trim PROBE.tlog FIXTURE.tlog`` keeps what the tests read (tests/fixtures/).

With ``--fly MISSION`` it flies the mission with ``asmc-offboard fly`` instead (log in
``OUT/flight``) while recording the truth beside it (ArduPilot: SIMSTATE on a second link,
``--serial1 udpclient:127.0.0.1:14561``), for `scripts/identify_realism.py`. ArduPilot's own
dataflash log is kept too (``OUT/dataflash/*.BIN``): its SIM2 / SIM records are SITL's truth on the
autopilot's clock, the clock of LOCAL_POSITION_NED's ``time_boot_ms``, so estimate - truth needs no
wall-clock mapping and has no quantisation; use it (``identify_realism.py --truth X.BIN``), not the
SIMSTATE record, whose 1e-7 deg steps and arrival jitter read as centimetres of "estimate error".
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path

from pymavlink import mavutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from sitl_autopilots import ArduPilotSitl, Px4Sitl

from asmc_offboard.link.tlog import TlogWriter

ml = mavutil.mavlink
SRC_SYS, SRC_COMP = 245, 191


class Probe:
    """One pymavlink link that records both directions and keeps what the probe needs."""

    def __init__(self, url: str, tlog: Path, truth_url: str | None, truth_tlog: Path) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=SRC_SYS,
                                               source_component=SRC_COMP, dialect="common")
        self.tlog = TlogWriter(tlog).open()
        raw_write = self.conn.write

        def write(buf: bytes) -> None:
            self.tlog.write(bytes(buf))
            raw_write(buf)

        self.conn.write = write
        self.truth = None
        self.truth_tlog = None
        if truth_url:
            self.truth = mavutil.mavlink_connection(truth_url, dialect="common")
            self.truth_tlog = TlogWriter(truth_tlog).open()
        self.last: dict[str, object] = {}
        self.first_wall: dict[str, float] = {}
        self.first_boot_ms: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.statustexts: list[tuple[float, str]] = []
        self.mode_changes: list[tuple[float, int, int, int]] = []  # wall, boot_ms, custom, base
        self._hb: tuple[int, int] | None = None
        self.boot_ms = 0
        self.wall0 = time.monotonic()

    def pump(self, duration_s: float, until=None) -> bool:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            got = False
            msg = self.conn.recv_match(blocking=False)
            while msg is not None:
                got = True
                self._note(msg)
                msg = self.conn.recv_match(blocking=False)
            if self.truth is not None:
                tm = self.truth.recv_match(blocking=False)
                while tm is not None:
                    got = True
                    if tm.get_type() != "BAD_DATA":
                        self.truth_tlog.write(tm.get_msgbuf())
                    tm = self.truth.recv_match(blocking=False)
            if until is not None and until():
                return True
            if not got:
                time.sleep(0.001)
        return until() if until is not None else True

    def _note(self, msg) -> None:
        typ = msg.get_type()
        if typ == "BAD_DATA":
            return
        self.tlog.write(msg.get_msgbuf())
        if msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
            return
        now = time.monotonic() - self.wall0
        self.counts[typ] = self.counts.get(typ, 0) + 1
        self.last[typ] = msg
        if hasattr(msg, "time_boot_ms"):
            self.boot_ms = int(msg.time_boot_ms)
        if typ not in self.first_wall:
            self.first_wall[typ] = now
            self.first_boot_ms[typ] = self.boot_ms
        if typ == "STATUSTEXT":
            self.statustexts.append((self.boot_ms / 1e3, msg.text))
        if typ == "HEARTBEAT":
            hb = (int(msg.custom_mode), int(msg.base_mode))
            if hb != self._hb:
                self.mode_changes.append((now, self.boot_ms, *hb))
                self._hb = hb

    def armed(self) -> bool:
        hb = self.last.get("HEARTBEAT")
        return bool(hb is not None and hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)

    def custom_mode(self) -> int:
        hb = self.last.get("HEARTBEAT")
        return int(hb.custom_mode) if hb is not None else -1

    def command(self, cmd: int, *params: float, timeout_s: float = 3.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        acks: list[int] = []

        def acked() -> bool:
            a = self.last.pop("COMMAND_ACK", None)
            if a is not None and a.command == cmd:
                acks.append(int(a.result))
            return bool(acks)

        self.pump(timeout_s, acked)
        return acks[0] if acks else None

    def interval(self, msg_id: int, hz: float) -> int | None:
        return self.command(ml.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def attitude_target(self, yaw_ned_rad: float, thrust: float) -> None:
        q = [math.cos(yaw_ned_rad / 2), 0.0, 0.0, math.sin(yaw_ned_rad / 2)]
        self.conn.mav.set_attitude_target_send(self.boot_ms, 1, 1, 0x07, q, 0.0, 0.0, 0.0, thrust)

    def stream(self, duration_s: float, yaw: float, thrust: float, rate_hz: float = 50.0) -> None:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.attitude_target(yaw, thrust)
            self.pump(1.0 / rate_hz)

    def record(self) -> dict:
        """What the vehicle said and did during the probe: its STATUSTEXTs, mode changes and
        message counts."""
        return {"statustexts": self.statustexts, "mode_changes": self.mode_changes,
                "message_counts": self.counts}

    def close(self) -> None:
        self.tlog.close()
        if self.truth_tlog is not None:
            self.truth_tlog.close()

    def z_up_m(self) -> float:
        lp = self.last.get("LOCAL_POSITION_NED")
        return -float(lp.z) if lp is not None else float("nan")


def probe_px4(out: Path) -> dict:
    res: dict = {"autopilot": Px4Sitl.version}
    with Px4Sitl(log_path=out / "px4.sitl.log"):
        pr = Probe(Px4Sitl.url, out / "probe.tlog", "udpin:127.0.0.1:19410", out / "truth.tlog")
        try:
            pr.pump(20.0)
            res["unasked_streams_per_s_first_20s"] = {k: round(v / 20.0, 2)
                                                     for k, v in sorted(pr.counts.items())}
            res["first_local_position_ned_boot_s"] = pr.first_boot_ms.get("LOCAL_POSITION_NED",
                                                                          -1) / 1e3
            pr.pump(20.0, lambda: "LOCAL_POSITION_NED" in pr.last
                    and "HOME_POSITION" in pr.first_wall)
            pr.interval(ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50.0)
            pr.interval(ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 50.0)
            pr.truth.mav.command_long_send(1, 1, ml.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                           ml.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 2e4,
                                           0, 0, 0, 0, 0)
            yaw = float(pr.last["ATTITUDE"].yaw) if "ATTITUDE" in pr.last else 0.0
            pr.stream(1.5, yaw, 0.0)
            res["offboard_ack"] = pr.command(ml.MAV_CMD_DO_SET_MODE, 1, 6, 0)
            arm = None
            for _ in range(10):
                pr.attitude_target(yaw, 0.0)
                arm = pr.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=0.5)
                if arm == ml.MAV_RESULT_ACCEPTED:
                    break
                pr.stream(0.3, yaw, 0.0)
            res["arm_ack"] = arm
            z0 = pr.z_up_m()
            t_up = pr.boot_ms / 1e3
            pr.stream(3.0, yaw, 0.75)
            res["climb_after_0.75_for_3s_m"] = pr.z_up_m() - z0
            pr.stream(2.0, yaw, 0.5)
            last_sp_boot_s = pr.boot_ms / 1e3
            last_sp_wall = time.monotonic()
            res["thrust_up_boot_s"] = t_up
            res["last_setpoint_boot_s"] = last_sp_boot_s
            left = pr.pump(10.0, lambda: (pr.custom_mode() >> 16) & 0xFF != 6)
            res["left_offboard_after_s"] = (time.monotonic() - last_sp_wall) if left else None
            res["failsafe_mode"] = pr.custom_mode()
            res["z_at_failsafe_m"] = pr.z_up_m()
            res["land_ack"] = pr.command(ml.MAV_CMD_DO_SET_MODE, 1, 4, 6)
            t_land = time.monotonic()
            z_max = [pr.z_up_m()]

            def disarmed() -> bool:
                z_max[0] = max(z_max[0], pr.z_up_m())
                return not pr.armed()

            ok = pr.pump(90.0, disarmed)
            res["disarmed_after_land_s"] = (time.monotonic() - t_land) if ok else None
            res["z_max_after_land_cmd_m"] = z_max[0]
            res.update(pr.record())
        finally:
            pr.close()
    return res


def probe_ardupilot(out: Path) -> dict:
    res: dict = {"autopilot": ArduPilotSitl.version}
    with ArduPilotSitl(log_path=out / "ardupilot.sitl.log"):
        time.sleep(1.0)
        pr = None
        for _ in range(30):
            try:
                pr = Probe(ArduPilotSitl.url, out / "probe.tlog", None, out / "truth.tlog")
                break
            except OSError:
                time.sleep(1.0)
        if pr is None:
            raise RuntimeError("ArduPilot SITL did not open tcp 5760")
        try:
            pr.pump(10.0, lambda: "HEARTBEAT" in pr.last)
            res["guided_at_first_heartbeat_ack"] = pr.command(ml.MAV_CMD_DO_SET_MODE, 1, 4)
            for mid in (ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                        ml.MAVLINK_MSG_ID_ATTITUDE, ml.MAVLINK_MSG_ID_SIMSTATE,
                        ml.MAVLINK_MSG_ID_SIM_STATE):
                pr.interval(mid, 50.0)
            pr.interval(ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0)
            pr.pump(15.0, lambda: any("Ready" in t for _, t in pr.statustexts))
            pr.pump(1.0)
            res["mode_after_ready"] = pr.custom_mode()
            res["guided_after_ready_no_position_ack"] = pr.command(ml.MAV_CMD_DO_SET_MODE, 1, 4)
            pr.pump(1.5)
            res["mode_after_second_guided"] = pr.custom_mode()
            pr.pump(90.0, lambda: "LOCAL_POSITION_NED" in pr.first_wall)
            res["first_local_position_ned_boot_s"] = pr.first_boot_ms.get("LOCAL_POSITION_NED",
                                                                          -1) / 1e3
            res["first_local_position_ned_wall_s"] = pr.first_wall.get("LOCAL_POSITION_NED")
            arm = None
            for _ in range(30):
                arm = pr.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                if arm == ml.MAV_RESULT_ACCEPTED:
                    break
                pr.pump(1.0)
            res["arm_ack"] = arm
            res["takeoff_ack"] = pr.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
            pr.pump(20.0, lambda: pr.z_up_m() > 4.8)
            res["z_after_takeoff_m"] = pr.z_up_m()
            pr.pump(3.0)
            yaw = float(pr.last["ATTITUDE"].yaw)
            z0 = pr.z_up_m()
            pr.stream(15.0, yaw, 0.5)
            res["z_change_climb_rate_0.5_15s_m"] = pr.z_up_m() - z0
            res["land_ack"] = pr.command(ml.MAV_CMD_DO_SET_MODE, 1, 9)
            t_land = time.monotonic()
            ok = pr.pump(60.0, lambda: not pr.armed())
            res["disarmed_after_land_s"] = (time.monotonic() - t_land) if ok else None
            res.update(pr.record())
        finally:
            pr.close()
    return res


def _record_truth(url: str, path: Path, msg_id: int, stop: threading.Event) -> None:
    """Record the simulator's ground truth (asked for at 50 Hz) until ``stop``."""
    conn = mavutil.mavlink_connection(url, source_system=SRC_SYS, source_component=SRC_COMP,
                                      dialect="common")
    tlog = TlogWriter(path).open()
    asked = 0.0
    try:
        while not stop.is_set():
            msg = conn.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            tlog.write(msg.get_msgbuf())
            if time.monotonic() - asked > 5.0:  # (re)ask: the link may have just come up
                conn.mav.command_long_send(1, 1, ml.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                           2e4, 0, 0, 0, 0, 0)
                asked = time.monotonic()
    finally:
        tlog.close()


def fly_with_truth(autopilot: str, out: Path, mission: Path, extra: list[str]) -> dict:
    """One `asmc-offboard fly` on real SITL while the simulator's truth is recorded beside it."""
    import subprocess

    from sitl_autopilots import fly_argv

    if autopilot == "px4":
        cls, sitl = Px4Sitl, Px4Sitl(log_path=out / "px4.sitl.log")
        truth_url, msg_id = "udpin:127.0.0.1:19410", ml.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
    else:
        cls = ArduPilotSitl
        sitl = ArduPilotSitl(log_path=out / "ardupilot.sitl.log",
                             extra_args=["--serial1", "udpclient:127.0.0.1:14561"],
                             keep_dataflash=out / "dataflash")
        truth_url, msg_id = "udpin:127.0.0.1:14561", ml.MAVLINK_MSG_ID_SIMSTATE
    stop = threading.Event()
    rec = threading.Thread(target=_record_truth, args=(truth_url, out / "truth.tlog", msg_id, stop),
                           daemon=True)
    with sitl:
        rec.start()
        argv = fly_argv(cls, mission, out / "flight", extra=extra)
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=400, check=False)
        stop.set()
        rec.join(timeout=5)
    res = {"autopilot": cls.version, "argv": argv, "exit_code": proc.returncode,
           "stdout_tail": proc.stdout[-2000:], "stderr_tail": proc.stderr[-2000:]}
    return res


FIXTURE_TYPES = {"HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "STATUSTEXT", "EXTENDED_SYS_STATE",
                 "POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "LOCAL_POSITION_NED",
                 "ATTITUDE_TARGET"}
FIXTURE_FIRST_S = {"ALTITUDE", "HIGHRES_IMU"}  # kept for the first 20 s (unasked streams)
FIXTURE_EVERY = {"ATTITUDE": 5}  # every 5th: a boot clock for messages that carry none


def trim(src: Path, dst: Path, first_s: float = 20.0) -> int:
    """A fixture from a probe.tlog: the messages the tests read (FIXTURE_TYPES), and the
    unasked streams of the first ``first_s`` wall seconds; returns the number kept."""
    m = mavutil.mavlink_connection(str(src), dialect="common")
    out = TlogWriter(dst).open()
    t0 = None
    kept = 0
    seen: dict[str, int] = {}
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        typ = msg.get_type()
        if typ == "BAD_DATA":
            continue
        t0 = msg._timestamp if t0 is None else t0
        seen[typ] = seen.get(typ, 0) + 1
        every = FIXTURE_EVERY.get(typ)
        if (typ in FIXTURE_TYPES or (typ in FIXTURE_FIRST_S and msg._timestamp - t0 < first_s)
                or (every is not None and seen[typ] % every == 1)):
            out.write(msg.get_msgbuf(), msg._timestamp)
            kept += 1
    out.close()
    return kept


def main(argv: list[str] | None = None) -> int:
    if argv is None and len(sys.argv) == 4 and sys.argv[1] == "trim":
        print(trim(Path(sys.argv[2]), Path(sys.argv[3])), "messages kept")
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("autopilot", choices=("px4", "ardupilot"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--fly", type=Path, default=None, metavar="MISSION",
                    help="fly this mission with asmc-offboard while recording the truth")
    ap.add_argument("--fly-arg", action="append", default=[], help="extra fly argument")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.fly is not None:
        res = fly_with_truth(a.autopilot, a.out, a.fly, a.fly_arg)
    else:
        res = probe_px4(a.out) if a.autopilot == "px4" else probe_ardupilot(a.out)
    (a.out / "probe.json").write_text(json.dumps(res, indent=1, default=str))
    print(json.dumps({k: v for k, v in res.items()
                      if k not in ("statustexts", "mode_changes", "message_counts")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
