"""Junk UDP datagrams to a port on 127.0.0.1, as a hostile sender on the network would.

Each datagram is ``--size`` bytes of seeded random junk (not MAVLink), sent from one socket of
its own (another port than the autopilot's) at ``--rate-hz`` (0: as fast as this one process
can send) for ``--seconds`` or until SIGINT. Prints one JSON line at the end: datagrams and bytes sent, the
source port, the rate achieved. Loopback only: the target host is fixed to 127.0.0.1.

    python scripts/junk_flood.py --port 14550 --rate-hz 20 --seconds 10
    python scripts/junk_flood.py --port 14550 --rate-hz 0 --seconds 10      # flat out
"""

from __future__ import annotations

import argparse
import json
import random
import socket
import time


def flood(port: int, rate_hz: float, seconds: float, size: int, seed: int = 23) -> dict:
    rng = random.Random(seed)
    junk = [rng.randbytes(size) for _ in range(8)]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sent = 0
    t0 = time.monotonic()
    end = t0 + seconds
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    next_t = t0
    try:
        while (now := time.monotonic()) < end:
            if period and now < next_t:
                time.sleep(next_t - now)
                continue
            try:
                sock.sendto(junk[sent % len(junk)], ("127.0.0.1", port))
                sent += 1
            except (BlockingIOError, ConnectionRefusedError):
                pass  # the receiver is not there (yet), or the kernel's buffer is full
            next_t += period
    except KeyboardInterrupt:  # SIGINT: stop early, still report
        pass
    elapsed = time.monotonic() - t0
    source_port = sock.getsockname()[1]
    sock.close()
    return {"sent": sent, "bytes": sent * size, "source_port": source_port,
            "rate_hz": sent / elapsed if elapsed > 0 else 0.0, "seconds": elapsed}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--port", type=int, required=True, help="target UDP port on 127.0.0.1")
    p.add_argument("--rate-hz", type=float, default=20.0, help="datagrams/s; 0 = flat out")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--size", type=int, default=65000, help="bytes per datagram (<= 65507)")
    a = p.parse_args(argv)
    if not 1 <= a.size <= 65507:
        raise SystemExit(f"--size {a.size}: allowed 1..65507 (a UDP datagram)")
    print(json.dumps(flood(a.port, a.rate_hz, a.seconds, a.size)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
