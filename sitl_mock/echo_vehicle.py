"""A minimal scripted MAVLink vehicle for link-layer tests and the link benchmark
(benchmarks/bench_link.py), so it lives in the package, beside the mock it is not.

Not a simulator (that is `sitl_mock`): it holds a fixed pose, answers the protocol the way
docs/mavlink.md says PX4 / ArduPilot do, and measures what it receives. Run it in its own process:

    python -m sitl_mock.echo_vehicle --autopilot px4 --connect udpout:127.0.0.1:PORT

Behaviour:
* HEARTBEAT (component 1, QUADROTOR, the autopilot's MAV_AUTOPILOT, custom_mode in its
  encoding) at ``--heartbeat-hz``; telemetry (LOCAL_POSITION_NED, ATTITUDE_QUATERNION,
  ATTITUDE, EXTENDED_SYS_STATE, SYS_STATUS) only at the rates asked with SET_MESSAGE_INTERVAL.
* The fixed pose: position NED (1, 2, −3) m, velocity NED (0.1, 0.2, −0.3) m/s,
  Euler NED (0.1, −0.2, 0.3) rad, body rates FRD (0.01, 0.02, 0.03) rad/s.
* Parameters: PX4 sends integers byte-wise, ArduPilot as floats. PX4 acks DO_SET_MODE twice.
* PX4 refuses to arm (TEMPORARILY_REJECTED) until SET_ATTITUDE_TARGET has streamed ≥ 1 s.
* ``--ignore-command N`` never acks command N; ``--reject-command N:RESULT`` answers RESULT;
  ``--garbage-hz`` sends random junk and corrupted packets between the valid ones (with
  ``--nonsense`` also NaN positions and zero quaternions);
  ``--silent-after S`` stops transmitting after S s (a cut link).
* On exit (``--duration`` elapsed) it prints one JSON line with what it measured: setpoint
  count, receive-interval percentiles, and telemetry-sent -> next-setpoint-received latency.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import struct
import sys
import time
from typing import Any

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard.frames import euler_to_quat
from asmc_offboard.link.modes import (
    ARDUPILOT_COPTER_MODES,
    AutopilotKind,
    FlightMode,
    px4_custom_mode,
)
from asmc_offboard.link.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    decode_param_value,
    encode_param_value,
)

POS_NED_M = (1.0, 2.0, -3.0)
VEL_NED_M_S = (0.1, 0.2, -0.3)
EULER_NED_RAD = (0.1, -0.2, 0.3)
RATES_FRD_RAD_S = (0.01, 0.02, 0.03)

PARAMS: dict[AutopilotKind, dict[str, tuple[float, int]]] = {
    AutopilotKind.PX4: {
        "MPC_THR_HOVER": (0.5, MAV_PARAM_TYPE_REAL32),
        "COM_OF_LOSS_T": (1.0, MAV_PARAM_TYPE_REAL32),
        "COM_OBL_RC_ACT": (0, MAV_PARAM_TYPE_INT32),
        "SYS_AUTOSTART": (10040, MAV_PARAM_TYPE_INT32),
        "COM_DISARM_PRFLT": (10.0, MAV_PARAM_TYPE_REAL32),
    },
    AutopilotKind.ARDUPILOT: {
        "MOT_THST_HOVER": (0.39, MAV_PARAM_TYPE_REAL32),
        "GUID_OPTIONS": (0, MAV_PARAM_TYPE_INT32),
        "GUID_TIMEOUT": (3.0, MAV_PARAM_TYPE_REAL32),
        "FS_GCS_ENABLE": (0, MAV_PARAM_TYPE_INT32),
    },
}


class EchoVehicle:
    """The vehicle's state machine; `run` drives it with a non-blocking poll loop."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.kind = AutopilotKind.parse(args.autopilot)
        self.conn: Any = None
        self.t0 = time.monotonic()
        self.armed = False
        self.custom_mode = (
            px4_custom_mode(4, 3)
            if self.kind is AutopilotKind.PX4
            else ARDUPILOT_COPTER_MODES[FlightMode.STABILIZE]
        )
        self.params = {k: [v, t] for k, (v, t) in PARAMS[self.kind].items()}
        self.intervals_s: dict[int, float] = {}
        self.next_send_s: dict[int, float] = {}
        self.setpoint_rx_s: list[float] = []
        self.setpoint_type_masks: dict[int, int] = {}
        self.last_setpoint: dict[str, Any] = {}
        self.stream_start_s: float | None = None
        self.pending_tel_s: float | None = None  # send time of the newest unanswered sample
        self.latencies_s: list[float] = []
        self.rejects = dict(self._parse_reject(r) for r in args.reject_command)
        self.garbage_sent = 0
        self.companion_heartbeats = 0
        self.stop_requested = False
        rng_seed = int(args.seed)
        self.rng = random.Random(rng_seed)
        q = euler_to_quat(EULER_NED_RAD)
        self.q_ned_frd = [float(v) for v in q]

    @staticmethod
    def _parse_reject(text: str) -> tuple[int, int]:
        cmd, _, result = text.partition(":")
        return int(cmd), int(result or 4)

    def boot_ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000)

    def silent(self) -> bool:
        return self.args.silent_after is not None and (
            time.monotonic() - self.t0 > self.args.silent_after
        )

    # --- transmit -----------------------------------------------------------------------------
    def heartbeat(self) -> None:
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        )
        ap = (
            mavlink2.MAV_AUTOPILOT_PX4
            if self.kind is AutopilotKind.PX4
            else mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        )
        self.conn.mav.heartbeat_send(
            mavlink2.MAV_TYPE_QUADROTOR,
            ap,
            base,
            self.custom_mode,
            mavlink2.MAV_STATE_ACTIVE if self.armed else mavlink2.MAV_STATE_STANDBY,
        )

    def send_stream(self, msg_id: int, now: float) -> None:
        t = self.boot_ms()
        mav = self.conn.mav
        if msg_id == mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            mav.local_position_ned_send(t, *POS_NED_M, *VEL_NED_M_S)
            self.pending_tel_s = now
        elif msg_id == mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            mav.attitude_quaternion_send(t, *self.q_ned_frd, *RATES_FRD_RAD_S)
            self.pending_tel_s = now  # the later half of the pair starts the latency clock
        elif msg_id == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
            mav.attitude_send(t, *EULER_NED_RAD, *RATES_FRD_RAD_S)
        elif msg_id == mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(0, 2 if self.armed else 1)
        elif msg_id == mavlink2.MAVLINK_MSG_ID_SYS_STATUS:
            mav.sys_status_send(0, 0, 0, 0, 12000, -1, -1, 0, 0, 0, 0, 0, 0)

    def send_nonsense(self) -> None:
        """Well-framed messages with meaningless content: NaN position, zero quaternion."""
        t = self.boot_ms()
        nan = float("nan")
        self.conn.mav.local_position_ned_send(t, nan, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.conn.mav.attitude_quaternion_send(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.garbage_sent += 1

    def send_garbage(self) -> None:
        junk = bytes(self.rng.getrandbits(8) for _ in range(self.rng.randint(5, 40)))
        msg = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
        packet = bytearray(msg.pack(self.conn.mav))
        packet[-1] ^= 0xFF  # broken CRC
        self.conn.write(junk + bytes(packet))
        self.garbage_sent += 1

    def ack(self, command: int, result: int, msg: Any) -> None:
        self.conn.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def param_value(self, name: str) -> None:
        value, ptype = self.params[name]
        wire = encode_param_value(value, ptype, self.kind)
        names = list(self.params)
        self.conn.mav.param_value_send(name.encode(), wire, ptype, len(names), names.index(name))

    # --- receive ------------------------------------------------------------------------------
    def on_message(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            if (
                msg.get_srcComponent() == 191
                and msg.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER
                and msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID
            ):
                self.companion_heartbeats += 1
        elif mtype == "SET_ATTITUDE_TARGET":
            prev = self.setpoint_rx_s[-1] if self.setpoint_rx_s else None
            if prev is None or now - prev > 0.5:
                self.stream_start_s = now
            self.setpoint_rx_s.append(now)
            self.setpoint_type_masks[msg.type_mask] = (
                self.setpoint_type_masks.get(msg.type_mask, 0) + 1
            )
            self.last_setpoint = {
                "q": list(msg.q),
                "thrust": msg.thrust,
                "rates": [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate],
                "type_mask": msg.type_mask,
            }
            if self.pending_tel_s is not None:
                self.latencies_s.append(now - self.pending_tel_s)
                self.pending_tel_s = None
        elif mtype == "COMMAND_LONG":
            self.on_command(msg, now)
        elif mtype == "PARAM_REQUEST_READ":
            name = msg.param_id.split("\x00")[0]
            if name in self.params:
                self.param_value(name)
        elif mtype == "PARAM_SET":
            name = msg.param_id.split("\x00")[0]
            if name in self.params:
                raw = struct.pack("<f", msg.param_value)
                self.params[name][0] = decode_param_value(raw, self.params[name][1], self.kind)
                self.param_value(name)

    def on_command(self, msg: Any, now: float) -> None:
        cmd = msg.command
        if cmd in self.args.ignore_command:
            return
        if cmd in self.rejects:
            self.ack(cmd, self.rejects[cmd], msg)
            return
        result = mavlink2.MAV_RESULT_ACCEPTED
        if cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), msg.param2
            if interval_us < 0:
                self.intervals_s.pop(msg_id, None)
            else:
                period = max(interval_us, 1000.0) / 1e6
                self.intervals_s[msg_id] = period
                # phase-align streams of equal rate so a position + attitude pair leaves together
                self.next_send_s[msg_id] = (int(now / period) + 1) * period
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            if self.kind is AutopilotKind.PX4:
                self.custom_mode = px4_custom_mode(int(msg.param2), int(msg.param3))
                self.ack(cmd, result, msg)  # PX4 acks DO_SET_MODE twice (docs/mavlink.md)
            else:
                self.custom_mode = int(msg.param2)
        elif cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1.0:
                streaming = (
                    self.stream_start_s is not None
                    and self.setpoint_rx_s
                    and now - self.setpoint_rx_s[-1] < 0.5
                    and now - self.stream_start_s >= 1.0
                )
                if self.kind is AutopilotKind.PX4 and not streaming:
                    result = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
                else:
                    self.armed = True
            else:
                self.armed = False
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
        self.ack(cmd, result, msg)
        self.heartbeat()  # reflect the change at once

    # --- loop ---------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        url = self.args.connect
        if url.startswith("tcpin:"):
            self.conn = mavutil.mavtcpin(url[6:])
        elif url.startswith("tcp:"):
            self.conn = mavutil.mavtcp(url[4:])
        else:
            self.conn = mavutil.mavudp(url.split(":", 1)[1], input=url.startswith("udpin:"))
        self.conn.mav = mavlink2.MAVLink(self.conn, srcSystem=self.args.sysid, srcComponent=1)
        self.conn.mav.robust_parsing = True
        self.conn.first_byte = False
        end = time.monotonic() + self.args.duration
        next_hb = next_garbage = time.monotonic()
        signal.signal(signal.SIGTERM, self._on_sigterm)
        print("READY", flush=True)
        while (now := time.monotonic()) < end and not self.stop_requested:
            if not self.silent():
                if now >= next_hb:
                    self.heartbeat()
                    next_hb = now + 1.0 / self.args.heartbeat_hz
                for msg_id, period in list(self.intervals_s.items()):
                    if now >= self.next_send_s.get(msg_id, now):
                        self.send_stream(msg_id, now)
                        nxt = self.next_send_s.get(msg_id, now) + period
                        if nxt < now:  # fell behind: back onto the shared phase grid
                            nxt = (int(now / period) + 1) * period
                        self.next_send_s[msg_id] = nxt
                if self.args.garbage_hz > 0 and now >= next_garbage:
                    self.send_garbage()
                    if self.args.nonsense:
                        self.send_nonsense()
                    next_garbage = now + 1.0 / self.args.garbage_hz
            while (msg := self.conn.recv_msg()) is not None:
                if msg.get_type() != "BAD_DATA" and not self.silent():
                    self.on_message(msg, time.monotonic())
            wake = min([next_hb, end, *self.next_send_s.values()])
            self.conn.select(max(0.0, min(wake - time.monotonic(), 0.02)))
        return self.report()

    def _on_sigterm(self, signum: int, frame: Any) -> None:
        self.stop_requested = True  # finish the loop and print the report

    def report(self) -> dict[str, Any]:
        rx = np.asarray(self.setpoint_rx_s)
        intervals_ms = np.diff(rx) * 1e3 if rx.size > 1 else np.zeros(0)
        lat_ms = np.asarray(self.latencies_s) * 1e3

        def pct(a: np.ndarray, p: float) -> float | None:
            return float(np.percentile(a, p)) if a.size else None

        return {
            "setpoints": int(rx.size),
            "setpoint_rate_hz": float((rx.size - 1) / (rx[-1] - rx[0])) if rx.size > 1 else 0.0,
            "interval_p50_ms": pct(intervals_ms, 50),
            "interval_p99_ms": pct(intervals_ms, 99),
            "interval_max_ms": pct(intervals_ms, 100),
            "latency_p50_ms": pct(lat_ms, 50),
            "latency_p99_ms": pct(lat_ms, 99),
            "latency_samples": int(lat_ms.size),
            "type_masks": {str(k): v for k, v in self.setpoint_type_masks.items()},
            "last_setpoint": self.last_setpoint,
            "armed": self.armed,
            "custom_mode": self.custom_mode,
            "garbage_sent": self.garbage_sent,
            "companion_heartbeats": self.companion_heartbeats,
            "params": {k: v[0] for k, v in self.params.items()},
        }


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default="px4")
    p.add_argument(
        "--connect",
        required=True,
        help="pymavlink URL on 127.0.0.1: udpout:/udpin:/tcpin:/tcp:HOST:PORT",
    )
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--duration", type=float, default=30.0, help="seconds until exit")
    p.add_argument("--heartbeat-hz", type=float, default=1.0)
    p.add_argument("--garbage-hz", type=float, default=0.0)
    p.add_argument(
        "--nonsense",
        action="store_true",
        help="with --garbage-hz also send NaN positions and zero quaternions",
    )
    p.add_argument("--silent-after", type=float, default=None)
    p.add_argument("--ignore-command", type=int, action="append", default=[])
    p.add_argument("--reject-command", action="append", default=[], metavar="CMD:RESULT")
    p.add_argument("--seed", type=int, default=1)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.duration <= 0 or args.heartbeat_hz <= 0:
        print("duration and heartbeat-hz must be positive", file=sys.stderr)
        return 2
    report = EchoVehicle(args).run()
    sys.stdout.write("REPORT " + json.dumps(report) + os.linesep)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
