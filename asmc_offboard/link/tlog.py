"""Raw MAVLink stream recording in pymavlink's .tlog format.

Each record is an 8-byte big-endian timestamp (µs since the Unix epoch, wall clock) followed
by the raw MAVLink packet as it travelled. MAVExplorer, QGroundControl and
``pymavlink.mavutil.mavlink_connection(path)`` read it back.
"""

from __future__ import annotations

import os
import struct
import time
from typing import BinaryIO

_TIMESTAMP = struct.Struct(">Q")


class TlogWriter:
    """Append packets to a .tlog file; flushed on `flush`, `close` and every ``flush_every``."""

    def __init__(self, path: str | os.PathLike[str], flush_every: int = 200) -> None:
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.path = os.fspath(path)
        self._flush_every = flush_every
        self._file: BinaryIO | None = None
        self.packets_written = 0

    def open(self) -> TlogWriter:
        """Create (truncate) the file and its directory."""
        parent = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(parent, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        return self

    def write(self, packet: bytes, wall_time_s: float | None = None) -> None:
        """Record one raw packet with its wall-clock time (now if not given)."""
        if self._file is None or not packet:
            return
        t = time.time() if wall_time_s is None else wall_time_s
        self._file.write(_TIMESTAMP.pack(int(t * 1e6)) + bytes(packet))
        self.packets_written += 1
        if self.packets_written % self._flush_every == 0:
            self._file.flush()

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None
