"""A vehicle in a process of its own on this computer (`fly`'s embedded mock, the tests'
vehicles): a free loopback port, the pair of URLs that connect the two sides, and stopping the
process within a bound. Everything binds 127.0.0.1 only."""

from __future__ import annotations

import socket
import subprocess
from typing import Any

TRANSPORTS = ("udp", "tcp")


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that was free a moment ago (UDP: SOCK_DGRAM, TCP: SOCK_STREAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback_urls(transport: str) -> tuple[str, str]:
    """(the vehicle's URL, ours) on a fresh loopback port: "udp" as PX4 SITL does it (the vehicle
    sends to the port we listen on), "tcp" as ArduPilot SITL does it (the vehicle serves)."""
    if transport == "udp":
        port = free_port(socket.SOCK_DGRAM)
        return f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    if transport == "tcp":
        port = free_port(socket.SOCK_STREAM)
        return f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    raise ValueError(f"transport must be one of {TRANSPORTS}, got {transport!r}")


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> tuple[Any, Any]:
    """SIGTERM (if still running), wait up to timeout_s, then SIGKILL; returns the process's
    remaining (stdout, stderr) (None for streams that are not pipes)."""
    if proc.poll() is None:
        proc.terminate()
    try:
        return proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate(timeout=timeout_s)
