"""MAVLink 2 message signing for the offboard link: keys, timestamps, verification.

The design and its reasons are in docs/security.md. In short:

* A key file holds the 32-byte secret as 32 raw bytes, 64 hexadecimal characters, or any
  other text, taken as a passphrase and hashed with SHA-256 (what MAVProxy's ``signing setup``
  does). The file must not be readable by group or others: `load_key_file` refuses it.
* Signing timestamps count 10 µs units since 2015-01-01 UTC. Ours never go backwards across
  runs: the highest one used is kept beside the key (``KEY.timestamp``) and the next run starts
  above it, so a companion whose clock restarts in the past cannot be replayed against.
* `SignatureVerifier` checks every incoming packet itself (pymavlink 2.4's own check records a
  stream's timestamp before checking the signature, so one forged packet with a huge timestamp
  would lock the real autopilot's stream out). A stream's timestamp advances only on a valid
  signature; a new stream is accepted up to one minute behind our own timestamp (the MAVLink
  signing rule).

Nothing here does network I/O; the file functions are the only I/O, and the key itself is never
written anywhere (logs and meta.json record only its SHA-256 fingerprint).
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import re
import stat
import struct
from dataclasses import dataclass
from pathlib import Path

from asmc_offboard.errors import SigningError

EPOCH_2015_UNIX_S = 1_420_070_400
TICKS_PER_S = 100_000  # 10 µs units
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S  # a new stream may start a minute behind us
SIGNATURE_BLOCK_LEN = 13  # link id (1) + timestamp (6) + signature (6)
MAVLINK2_MAGIC = 0xFD
IFLAG_SIGNED = 0x01
TIMESTAMP_SUFFIX = ".timestamp"
# Safety margin added on start above the persisted timestamp: it covers what was sent after the
# last periodic save (`TIMESTAMP_SAVE_PERIOD_S`) if the previous run died without closing.
TIMESTAMP_SAVE_PERIOD_S = 10.0
RESTART_MARGIN_TICKS = int(2 * TIMESTAMP_SAVE_PERIOD_S * TICKS_PER_S)



def parse_key(raw: bytes, source: str = "key") -> bytes:
    """Key file contents -> the 32-byte secret (raw, hex, or a passphrase's SHA-256)."""
    if len(raw) == 32:
        return bytes(raw)
    text = raw.decode("utf-8", errors="replace").strip()
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    if not text:
        raise SigningError(f"{source}: signing key file is empty; expected 32 raw bytes, "
                           "64 hex characters or a passphrase")
    return hashlib.sha256(text.encode("utf-8")).digest()


def check_private(path: Path) -> None:
    """SigningError unless ``path`` is a regular file readable by its owner only."""
    try:
        st = path.stat()
    except OSError as exc:
        raise SigningError(f"{path}: cannot read signing key file: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SigningError(f"{path}: signing key must be a regular file")
    if os.name == "posix" and st.st_mode & 0o077:
        raise SigningError(
            f"{path}: signing key file is accessible by group or others (mode "
            f"{stat.S_IMODE(st.st_mode):04o}); allowed: owner only. Run: chmod 600 {path}")


def load_key_file(path: str | Path) -> bytes:
    """Read a key file (refusing one that group or others can read) -> 32-byte secret."""
    p = Path(path)
    check_private(p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SigningError(f"{p}: cannot read signing key file: {exc.strerror}") from None
    return parse_key(raw, str(p))


def write_new_key(path: str | Path) -> bytes:
    """Create a random key file (64 hex characters, mode 0600); refuses to overwrite one."""
    p = Path(path)
    key = os.urandom(32)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise SigningError(f"{p}: exists already; refusing to overwrite a signing key") from None
    except OSError as exc:
        raise SigningError(f"{p}: cannot create signing key file: {exc.strerror}") from None
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key


def key_fingerprint(key: bytes) -> str:
    """A short public name for a key (first 8 bytes of its SHA-256, hex): safe to log."""
    return hashlib.sha256(b"asmc-offboard key id" + key).hexdigest()[:16]


def timestamp_from_unix(unix_s: float) -> int:
    """MAVLink signing timestamp (10 µs since 2015) of a Unix time; 0 before 2015."""
    return max(0, int((unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S))


def timestamp_path(key_path: str | Path) -> Path:
    return Path(str(key_path) + TIMESTAMP_SUFFIX)


def load_timestamp(path: Path) -> int:
    """The persisted timestamp (0 if the file does not exist yet)."""
    try:
        text = path.read_text().strip()
    except FileNotFoundError:
        return 0
    except OSError as exc:
        raise SigningError(f"{path}: cannot read signing timestamp: {exc.strerror}") from None
    if not text.isdigit():
        raise SigningError(f"{path}: signing timestamp must be a non-negative integer "
                           f"(10 µs units since 2015), got {text[:40]!r}")
    return int(text)


def save_timestamp(path: Path, timestamp: int) -> None:
    """Persist ``timestamp`` atomically (write a temporary file, then rename), mode 0600."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.fchmod(fd, 0o600)  # a leftover .tmp keeps its old mode through O_TRUNC
        with os.fdopen(fd, "w") as f:
            f.write(f"{int(timestamp)}\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise SigningError(f"{path}: cannot write signing timestamp: {exc.strerror}") from None


def start_timestamp(persisted: int, unix_now_s: float) -> int:
    """First timestamp of a run: above the wall clock and above everything sent before."""
    return max(timestamp_from_unix(unix_now_s), persisted + RESTART_MARGIN_TICKS if persisted
               else 0)


@dataclass(frozen=True)
class SigningConfig:
    """What a link needs to sign: the secret, where its timestamp lives, our link id."""

    key: bytes
    timestamp_file: Path | None = None
    link_id: int = 0

    def __post_init__(self) -> None:
        if len(self.key) != 32:
            raise SigningError(f"signing key must be 32 bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise SigningError(f"signing link id must be 0..255, got {self.link_id}")

    @classmethod
    def from_key_file(cls, path: str | Path, link_id: int = 0) -> SigningConfig:
        return cls(load_key_file(path), timestamp_path(path), link_id)

    @property
    def fingerprint(self) -> str:
        return key_fingerprint(self.key)

    def __repr__(self) -> str:  # never print the secret
        return f"SigningConfig(key=<{self.fingerprint}>, timestamp_file={self.timestamp_file})"


class Verdict(enum.Enum):
    OK = "ok"
    UNSIGNED = "unsigned"  # no signature block (or a MAVLink 1 packet)
    BAD_SIGNATURE = "bad_signature"  # wrong key or altered bytes
    REPLAY = "replay"  # valid signature, timestamp not newer than the stream's last


def is_signed(msgbuf: bytes) -> bool:
    """True when a complete MAVLink packet carries the signed flag."""
    return len(msgbuf) > 2 and msgbuf[0] == MAVLINK2_MAGIC and bool(msgbuf[2] & IFLAG_SIGNED)


_TS = struct.Struct("<IH")


class SignatureVerifier:
    """Checks incoming packets against one key; keeps per-stream timestamps (not thread-safe)."""

    def __init__(self, key: bytes, own_timestamp: int = 0) -> None:
        if len(key) != 32:
            raise SigningError(f"signing key must be 32 bytes, got {len(key)}")
        self._key = bytes(key)
        self.own_timestamp = int(own_timestamp)  # what we sign with; see `observe`
        self._streams: dict[tuple[int, int, int], int] = {}
        self.counts: dict[Verdict, int] = {v: 0 for v in Verdict}
        self.newest_timestamp = 0  # highest valid timestamp seen from any stream

    def verify(self, msgbuf: bytes, src_system: int, src_component: int) -> Verdict:
        verdict = self._check(bytes(msgbuf), src_system, src_component)
        self.counts[verdict] += 1
        return verdict

    def _check(self, buf: bytes, src_system: int, src_component: int) -> Verdict:
        if not is_signed(buf) or len(buf) < 12 + SIGNATURE_BLOCK_LEN:
            return Verdict.UNSIGNED
        link_id = buf[-13]
        low, high = _TS.unpack(buf[-12:-6])
        timestamp = low | (high << 32)
        digest = hashlib.sha256(self._key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, buf[-6:]):
            return Verdict.BAD_SIGNATURE
        stream = (link_id, src_system, src_component)
        last = self._streams.get(stream)
        if last is None:
            if timestamp + NEW_STREAM_WINDOW_TICKS < self.own_timestamp:
                return Verdict.REPLAY
        elif timestamp <= last:
            return Verdict.REPLAY
        self._streams[stream] = timestamp
        self.newest_timestamp = max(self.newest_timestamp, timestamp)
        return Verdict.OK

    @property
    def rejected(self) -> int:
        return sum(n for v, n in self.counts.items() if v is not Verdict.OK)
