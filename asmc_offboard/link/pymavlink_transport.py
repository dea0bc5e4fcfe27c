"""pymavlink transports for the pymavlink backend: opening them and their quirks."""

from __future__ import annotations

import time
from typing import Any

from pymavlink import mavutil

from asmc_offboard.link.urls import parse_url


def open_transport(url: str, connect_timeout_s: float) -> Any:
    """Open a mavutil transport for a pymavlink-form URL (`link.urls`; blocking: run in a
    thread). Serial: '/dev/ttyX[,BAUD]'."""
    parsed = parse_url(url, "pymavlink")
    scheme, address = parsed.scheme, parsed.rest
    if scheme == "tcp":
        deadline = time.monotonic() + connect_timeout_s
        while True:
            try:
                return mavutil.mavtcp(address, retries=0)
            except OSError:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.1)
    if scheme == "tcpin":
        return mavutil.mavtcpin(address)
    if scheme in ("udpin", "udp", "udpout"):
        return mavutil.mavudp(address, input=scheme != "udpout")
    if scheme == "udpbcast":
        return mavutil.mavudp(address, input=False, broadcast=True)
    return mavutil.mavserial(parsed.device, baud=parsed.baud)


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
