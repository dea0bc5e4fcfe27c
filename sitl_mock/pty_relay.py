"""A paced serial relay: two pseudo-terminals joined by a wire that carries ``baud / 10`` bytes/s.

A pty pair moves bytes as fast as the kernel copies them, so a "57600 baud" link made of ptys alone
never runs out of bandwidth. This relay puts a UART's limits in between::

    autopilot  <->  slave A  |  master A  <-- paced relay -->  master B  |  slave B  <->  companion

It opens two pty pairs (``os.openpty``), sets both slaves raw (no echo, no line editing, no CR/LF
translation), and copies bytes master A -> master B and master B -> master A, each direction paced
to ``baud / 10`` bytes per second (8N1: a start bit, 8 data bits, a stop bit per byte). Bytes that
arrive faster than the wire carries them wait in a bounded per-direction buffer; when it is full
the *oldest* bytes are dropped, as a UART's FIFO overruns, and counted. The relay keeps both slaves
open itself, so either side may close and reopen its device without the other seeing a hang-up.

Use::

    python -m sitl_mock.pty_relay --baud 57600          # prints "/dev/pts/N /dev/pts/M", runs
                                                        # until SIGTERM / Ctrl-C, then a JSON
                                                        # line of counters

or in Python::

    with PtyRelay(57600) as relay:                       # a thread; .paths = (A, B)
        ...
        relay.counters()

Linux/POSIX only (ptys). Timing uses ``time.monotonic()``; the wire is modelled as a token bucket
whose burst is ``burst_s`` of wire time, so over any window longer than that the byte rate never
exceeds ``baud / 10``.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import sys
import threading
import time
import tty
from dataclasses import asdict, dataclass
from typing import Self

BITS_PER_BYTE = 10  # 8N1
DEFAULT_BUFFER_BYTES = 4096  # per direction: ~ a kernel tty buffer; 0.71 s of wire at 57600
DEFAULT_BURST_S = 0.004  # token-bucket depth in wire time (>= 1 byte)
MAX_READ_BYTES = 65536
_IDLE_WAIT_S = 0.05  # nothing queued: wake at least this often to notice stop()


@dataclass
class DirectionCounters:
    """What one direction of the relay carried (bytes)."""

    received: int = 0  # read from the sending side's master
    delivered: int = 0  # written to the receiving side's master (passed the paced wire)
    dropped: int = 0  # oldest bytes discarded because the buffer was full (overrun)
    peak_queued: int = 0  # most bytes ever waiting for the wire


class _Direction:
    """One way through the relay: a bounded queue and a token bucket."""

    def __init__(self, src: int, dst: int, bytes_per_s: float, capacity: int,
                 burst_bytes: float, now_s: float) -> None:
        self.src, self.dst = src, dst
        self.rate = bytes_per_s
        self.capacity = capacity
        self.burst = burst_bytes
        self.tokens = burst_bytes
        self.last_s = now_s
        self.queue = bytearray()
        self.blocked = False  # the last write was short: wait until dst is writable
        self.c = DirectionCounters()

    def take_in(self, data: bytes) -> None:
        self.c.received += len(data)
        self.queue += data
        excess = len(self.queue) - self.capacity
        if excess > 0:  # overrun: the oldest bytes are lost, the newest kept
            del self.queue[:excess]
            self.c.dropped += excess
        self.c.peak_queued = max(self.c.peak_queued, len(self.queue))

    def refill(self, now_s: float) -> None:
        self.tokens = min(self.burst, self.tokens + (now_s - self.last_s) * self.rate)
        self.last_s = now_s

    def sendable(self) -> int:
        return min(len(self.queue), int(self.tokens))

    def wait_s(self) -> float:
        """Wire time until the next chunk (half the burst, or all that is queued) may go; inf
        if nothing is queued. Sending in chunks keeps the loop near 500 wake-ups a second."""
        if not self.queue:
            return float("inf")
        need = min(float(len(self.queue)), max(1.0, 0.5 * self.burst))
        return max(0.0, (need - self.tokens) / self.rate)

    def sent(self, n: int) -> None:
        del self.queue[:n]
        self.tokens -= n
        self.c.delivered += n


def _check_baud(baud: int) -> int:
    if isinstance(baud, bool) or not isinstance(baud, int) or not 300 <= baud <= 12_000_000:
        raise ValueError(f"baud = {baud!r}: allowed an integer 300 .. 12000000 "
                         "(e.g. 57600, 115200, 921600)")
    return baud


class PtyRelay:
    """Two pty pairs joined by a paced, bounded wire; see the module docstring."""

    def __init__(self, baud: int, buffer_bytes: int = DEFAULT_BUFFER_BYTES,
                 burst_s: float = DEFAULT_BURST_S) -> None:
        self.baud = _check_baud(baud)
        if not isinstance(buffer_bytes, int) or not 64 <= buffer_bytes <= 1 << 24:
            raise ValueError(f"buffer_bytes = {buffer_bytes!r}: allowed an integer 64 .. 16777216")
        if not 0.0 < burst_s <= 1.0:
            raise ValueError(f"burst_s = {burst_s!r}: allowed (0, 1] s")
        self.bytes_per_s = baud / BITS_PER_BYTE
        self.buffer_bytes = buffer_bytes
        self.burst_bytes = max(1.0, self.bytes_per_s * burst_s)
        self._fds: list[int] = []  # master A, slave A, master B, slave B
        self.paths: tuple[str, str] | None = None
        self._dirs: list[_Direction] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r = self._wake_w = -1

    # --- lifecycle -------------------------------------------------------------------------

    def open(self) -> tuple[str, str]:
        """Create both pty pairs (idempotent); returns the two slave paths (A, B)."""
        if self.paths is not None:
            return self.paths
        try:
            for _ in range(2):
                master, slave = os.openpty()
                self._fds += [master, slave]
                tty.setraw(slave)  # no echo, no canonical mode, no output processing
                os.set_blocking(master, False)
            self._wake_r, self._wake_w = os.pipe()
            os.set_blocking(self._wake_r, False)
        except OSError:
            self.close()
            raise
        ma, sa, mb, sb = self._fds
        now = time.monotonic()
        self._dirs = [_Direction(ma, mb, self.bytes_per_s, self.buffer_bytes, self.burst_bytes, now),
                      _Direction(mb, ma, self.bytes_per_s, self.buffer_bytes, self.burst_bytes, now)]
        self.paths = (os.ttyname(sa), os.ttyname(sb))
        return self.paths

    def close(self) -> None:
        for fd in [*self._fds, self._wake_r, self._wake_w]:
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._fds, self._wake_r, self._wake_w = [], -1, -1

    def start(self) -> Self:
        """Open the ptys and relay in a daemon thread."""
        self.open()
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="pty-relay", daemon=True)
        self._thread.start()
        return self

    def request_stop(self) -> None:
        """Ask `run` to return (safe from a signal handler or another thread)."""
        self._stop.set()
        if self._wake_w >= 0:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass

    def stop(self) -> None:
        """Stop the relay thread (bounded: 2 s) and close every descriptor."""
        self.request_stop()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.close()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- observation -----------------------------------------------------------------------

    def counters(self) -> dict[str, object]:
        """{'a_to_b': {...}, 'b_to_a': {...}, 'baud': N, 'queued_a_to_b': n, ...} (a snapshot)."""
        with self._lock:
            out: dict[str, object] = {"baud": self.baud, "buffer_bytes": self.buffer_bytes}
            for name, d in zip(("a_to_b", "b_to_a"), self._dirs):
                out[name] = asdict(d.c)
                out[f"queued_{name}"] = len(d.queue)
            return out

    # --- the loop --------------------------------------------------------------------------

    def run(self) -> None:
        """Relay until `request_stop()`. Each pass: read what both masters have, refill the
        token buckets, write what the wire allows, then sleep until the next chunk may go, a
        side has something to read, or a full receiving tty has room again."""
        self.open()
        dirs = self._dirs
        while not self._stop.is_set():
            wait = min(_IDLE_WAIT_S, *(d.wait_s() for d in dirs if not d.blocked))
            wlist = [d.dst for d in dirs if d.blocked]
            try:
                readable, writable, _ = select.select([d.src for d in dirs] + [self._wake_r],
                                                      wlist, [], wait)
            except (OSError, ValueError):
                return  # descriptors closed under us: stop() ran
            now = time.monotonic()
            with self._lock:
                for d in dirs:
                    if d.src in readable:
                        data = self._read(d.src)
                        if data:
                            d.take_in(data)
                    if d.dst in writable:
                        d.blocked = False
                    d.refill(now)
                    n = d.sendable()
                    if n > 0 and not d.blocked:
                        written = self._write(d.dst, d.queue, n)
                        d.sent(written)
                        d.blocked = written < n  # the receiving tty is full: wait for room
            if self._wake_r in readable:
                try:
                    os.read(self._wake_r, 64)
                except OSError:
                    pass

    @staticmethod
    def _read(fd: int) -> bytes:
        try:
            return os.read(fd, MAX_READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO: the other end of this pty is closed right now
            return b""

    @staticmethod
    def _write(fd: int, queue: bytearray, n: int) -> int:
        """Write up to n bytes from the head of queue; returns how many the kernel took."""
        try:
            return os.write(fd, bytes(queue[:n]))
        except (BlockingIOError, InterruptedError):
            return 0  # the receiving tty's input buffer is full: the bytes wait (or overrun)
        except OSError:
            return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sitl_mock.pty_relay",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--baud", type=int, required=True,
                   help="line rate in bit/s; the wire carries baud/10 bytes/s (8N1)")
    p.add_argument("--buffer", type=int, default=DEFAULT_BUFFER_BYTES, metavar="BYTES",
                   help=f"per-direction buffer; the oldest bytes are dropped when it is full "
                        f"(default {DEFAULT_BUFFER_BYTES})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        relay = PtyRelay(args.baud, args.buffer)
        a, b = relay.open()
    except (ValueError, OSError) as exc:
        print(f"pty_relay: {exc}", file=sys.stderr)
        return 2

    def _on_signal(_signum: int, _frame: object) -> None:
        relay.request_stop()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    print(f"{a} {b}", flush=True)
    print(f"pty_relay: {a} <-> {b} at {args.baud} baud ({relay.bytes_per_s:.0f} bytes/s each way),"
          f" buffer {args.buffer} bytes; SIGTERM / Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        relay.run()
    finally:
        summary = relay.counters()
        relay.close()
        print(json.dumps(summary, sort_keys=True), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
