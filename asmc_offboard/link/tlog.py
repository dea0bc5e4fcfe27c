"""Raw MAVLink stream recording in pymavlink's .tlog format.

Each record is an 8-byte big-endian timestamp (µs since the Unix epoch, wall clock) followed
by the raw MAVLink packet as it travelled. MAVExplorer, QGroundControl and
``pymavlink.mavutil.mavlink_connection(path)`` read it back.

The file is created mode 0600: a signed flight's packets let anyone who can read them test
guessed passphrases offline. A write error (a full disk, ``/dev/full``) never reaches the
caller: the link's sends and receives must go on, so the error is recorded (``errors``,
``last_error``), writing stops (a record cut in half would corrupt the rest of the file) and
what would have been written is counted in ``packets_dropped``.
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
        self.packets_written = 0  # flushed to the file
        self._pending = 0  # written into the buffer since the last flush
        self.packets_dropped = 0  # not written because an earlier write failed
        self.errors = 0
        self.last_error = ""

    def open(self) -> TlogWriter:
        """Create (truncate) the file, mode 0600, and its directory."""
        parent = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(parent, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            if os.path.isfile(self.path):
                os.fchmod(fd, 0o600)  # an older file keeps its mode through O_TRUNC
        except OSError:
            pass
        self._file = os.fdopen(fd, "wb")
        return self

    def _failed(self, exc: OSError) -> None:
        self.errors += 1
        self.last_error = f"{self.path}: {exc.strerror or exc}"

    def write(self, packet: bytes, wall_time_s: float | None = None) -> None:
        """Record one raw packet with its wall-clock time (now if not given)."""
        if not packet:
            return
        if self._file is None:
            if self.errors:
                self.packets_dropped += 1
            return
        t = time.time() if wall_time_s is None else wall_time_s
        self._pending += 1
        try:
            self._file.write(_TIMESTAMP.pack(int(t * 1e6)) + bytes(packet))
            if self._pending >= self._flush_every:
                self._file.flush()
                self.packets_written += self._pending
                self._pending = 0
        except OSError as exc:
            self._failed(exc)
            self._abandon()

    def _abandon(self) -> None:
        """Stop writing: what was buffered since the last good flush is lost (counted)."""
        self.packets_dropped += self._pending
        self._pending = 0
        f, self._file = self._file, None
        if f is not None:
            try:
                f.close()
            except OSError:
                pass  # its buffer cannot be written either: already counted

    def flush(self) -> None:
        if self._file is not None:
            try:
                self._file.flush()
                self.packets_written += self._pending
                self._pending = 0
            except OSError as exc:
                self._failed(exc)
                self._abandon()

    def close(self) -> None:
        """Flush, fsync and close; a failure is recorded (``errors``), never raised."""
        f, self._file = self._file, None
        if f is None:
            return
        try:
            f.flush()
            self.packets_written += self._pending
            self._pending = 0
            os.fsync(f.fileno())
        except OSError as exc:
            self._failed(exc)
            self.packets_dropped += self._pending
            self._pending = 0
        finally:
            try:
                f.close()
            except OSError as exc:
                self._failed(exc)
