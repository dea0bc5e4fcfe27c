"""Telemetry spoofers for the security tests (mock e2e and real SITL).

`Spoofer` sends from its own UDP socket (another address than the autopilot's). `forged_source`
makes it send IPv4/UDP packets whose *source* is a chosen address (the autopilot's own), through
a raw socket; that needs root (CAP_NET_RAW), and `raw_sockets_allowed()` says whether it is here.

Each spoofer sends LOCAL_POSITION_NED and ATTITUDE_QUATERNION with the autopilot's ids
(system 1, component 1), 50 times a second by default, claiming an offset position and a 30°
roll, optionally signed with a wrong key, and counts SET_ATTITUDE_TARGETs it receives back.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as ml


def raw_sockets_allowed() -> bool:
    try:
        socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW).close()
    except (PermissionError, OSError):
        return False
    return True


def _checksum(data: bytes) -> int:
    if len(data) % 2:
        data += b"\0"
    s = sum(struct.unpack(f"!{len(data) // 2}H", data))
    s = (s >> 16) + (s & 0xFFFF)
    s += s >> 16
    return ~s & 0xFFFF


def ipv4_udp_packet(src: tuple[str, int], dst: tuple[str, int], payload: bytes) -> bytes:
    """An IPv4 + UDP datagram from src to dst (UDP checksum 0: optional over IPv4)."""
    udp = struct.pack("!HHHH", src[1], dst[1], 8 + len(payload), 0) + payload
    header = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, 0, 64, socket.IPPROTO_UDP, 0,
                         socket.inet_aton(src[0]), socket.inet_aton(dst[0]))
    header = header[:10] + struct.pack("!H", _checksum(header)) + header[12:]
    return header + udp


class Spoofer:
    """Forged telemetry to 127.0.0.1:port until `stop()`; `sent` counts the packets."""

    def __init__(self, port: int, rate_hz: float = 50.0, offset_east_m: float = 5.0,
                 forged_source: tuple[str, int] | None = None) -> None:
        self.port, self.rate_hz, self.offset_east_m = port, rate_hz, offset_east_m
        self.forged_source = forged_source
        if forged_source is None:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", 0))
            self.sock.setblocking(False)
            self.source_port = self.sock.getsockname()[1]
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
            self.source_port = forged_source[1]
        self.mav = ml.MAVLink(None, srcSystem=1, srcComponent=1)
        self.sent = 0
        self.received_setpoints = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _send(self, data: bytes) -> None:
        if self.forged_source is None:
            self.sock.sendto(data, ("127.0.0.1", self.port))
        else:
            packet = ipv4_udp_packet(self.forged_source, ("127.0.0.1", self.port), data)
            self.sock.sendto(packet, ("127.0.0.1", 0))
        self.sent += 1

    def _run(self) -> None:
        q = (math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0, 0.0)  # 30° roll
        t0 = time.monotonic()
        while not self._stop.is_set():
            boot_ms = int((time.monotonic() - t0) * 1000) + 10_000
            for msg in (ml.MAVLink_local_position_ned_message(
                            boot_ms, 0.0, self.offset_east_m, -1.0, 0, 0, 0),
                        ml.MAVLink_attitude_quaternion_message(boot_ms, *q, 0, 0, 0)):
                self._send(msg.pack(self.mav))
            if self.forged_source is None:
                self._drain()
            self._stop.wait(1.0 / self.rate_hz)

    def _drain(self) -> None:
        try:
            while True:  # what the controller sends back to us: it must be nothing
                data = self.sock.recv(4096)
                for m in ml.MAVLink(None).parse_buffer(data) or []:
                    if m.get_type() == "SET_ATTITUDE_TARGET":
                        self.received_setpoints += 1
        except BlockingIOError:
            pass


def hold_latency_after_forgery_s(tlog: str | Path) -> float:
    """Wall time in a flight's tlog from the first forged LOCAL_POSITION_NED (a `Spoofer` with
    offset_east_m=2.0: east 2.0, down -1.0 exactly) to the mode request that hands back."""
    f = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    first = hold = None
    while (m := f.recv_match()) is not None:
        if m.get_type() == "LOCAL_POSITION_NED" and first is None and m.y == 2.0 and m.z == -1.0:
            first = m._timestamp
        if first is not None and hold is None and m.get_type() == "COMMAND_LONG" and \
                m.command == ml.MAV_CMD_DO_SET_MODE:
            hold = m._timestamp
    assert first is not None and hold is not None, (first, hold)
    return hold - first
