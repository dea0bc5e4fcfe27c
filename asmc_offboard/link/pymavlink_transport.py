"""pymavlink transports for the pymavlink backend: opening them and their quirks."""

from __future__ import annotations

import time
from typing import Any

from pymavlink import mavutil


def open_transport(url: str, connect_timeout_s: float) -> Any:
    """Open a mavutil transport (blocking: run in a thread). Serial: '/dev/ttyX[,BAUD]'."""
    if url.startswith("tcp:"):
        deadline = time.monotonic() + connect_timeout_s
        while True:
            try:
                return mavutil.mavtcp(url[4:], retries=0)
            except OSError:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.1)
    if url.startswith("tcpin:"):
        return mavutil.mavtcpin(url[6:])
    for prefix, is_input in (("udpin:", True), ("udp:", True), ("udpout:", False)):
        if url.startswith(prefix):
            return mavutil.mavudp(url[len(prefix) :], input=is_input)
    if url.startswith("udpbcast:"):
        return mavutil.mavudp(url[9:], input=False, broadcast=True)
    device, _, baud = url.partition(",")
    try:
        baud_rate = int(baud) if baud else 115200
    except ValueError:
        raise ValueError(f"serial baud rate must be an integer in {url!r}") from None
    return mavutil.mavserial(device, baud=baud_rate)


def reset_tcpin(conn: Any) -> None:
    """After EOF on an accepted TCP client, drop it so a new client can be accepted."""
    if isinstance(conn, mavutil.mavtcpin) and conn.port is not None:
        try:
            conn.port.close()
        except OSError:
            pass
        conn.port = None
        conn.fd = conn.listen.fileno()


def param_value_bytes(msg: Any) -> bytes:
    """The 4 raw bytes of PARAM_VALUE.param_value as received (exact for any bit pattern)."""
    buf = msg.get_msgbuf()
    header = 10 if buf and buf[0] == 0xFD else 6
    raw = bytes(buf[header : header + 4]).ljust(4, b"\x00")
    return raw
