"""Optional MAVLink 2 message signing for the mock vehicle.

The key file holds the 32-byte secret in one of three forms (first match wins):

* exactly 32 raw bytes;
* 64 hexadecimal characters (whitespace around them ignored);
* any other text: a passphrase, hashed with SHA-256 (what MAVProxy's ``signing setup`` does).

With signing on, every message the vehicle sends is signed, and incoming messages must carry a
valid signature (correct key, timestamp not going backwards per link/system/component stream).
Unsigned or badly signed messages are dropped and counted as ``bad_signature``; only
HEARTBEAT and RADIO_STATUS are let through unsigned (as ArduPilot does), so a client can still
be seen, but no unsigned command, setpoint or parameter write ever acts.
"""

from __future__ import annotations

import hashlib
import re
import time
from pathlib import Path

from sitl_mock.protocol import mavlink

# Signing timestamps count 10 µs units since 2015-01-01T00:00:00Z.
_EPOCH_2015_S = 1420070400
UNSIGNED_ALLOWED_MSG_IDS = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT,
                                      mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def load_key(path: str | Path) -> bytes:
    """Read a signing key file -> 32-byte secret; ValueError naming the file if unusable."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read signing key file: {exc.strerror}") from None
    if len(raw) == 32:
        return raw
    text = raw.decode("utf-8", errors="replace").strip()
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    if not text:
        raise ValueError(f"{p}: signing key file is empty; expected 32 raw bytes, 64 hex "
                         "characters or a passphrase")
    return hashlib.sha256(text.encode("utf-8")).digest()


def signing_timestamp_now(wall_time_s: float | None = None) -> int:
    """The current MAVLink signing timestamp (10 µs units since 2015)."""
    t = time.time() if wall_time_s is None else wall_time_s
    return int((t - _EPOCH_2015_S) * 100_000)


def _allow_unsigned(_mav: object, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED_MSG_IDS


def enable_signing(mav: mavlink.MAVLink, key: bytes, link_id: int = 0) -> None:
    """Sign outgoing messages and require signatures on incoming ones."""
    if len(key) != 32:
        raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.timestamp = signing_timestamp_now()
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = _allow_unsigned
