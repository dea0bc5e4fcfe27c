"""Optional MAVLink 2 message signing for the mock vehicle, as ArduPilot does it.

Key files are read by `asmc_offboard.link.signing.load_key_file` (32 raw bytes, 64 hex
characters or a passphrase hashed with SHA-256, as MAVProxy's ``signing setup`` does; owner-only
permissions), so the mock and `fly` always agree on what a key file means.

With signing on (``--signing-key`` or a ``SETUP_SIGNING`` message, see handlers.py), every
message the vehicle sends is signed on every link, and incoming messages must carry a valid
signature (correct key, timestamp not going backwards per link/system/component stream).
Unsigned or badly signed messages are dropped and counted as ``bad_signature``. Like ArduPilot
(``GCS_Signing.cpp``): only RADIO_STATUS and RADIO pass unsigned, except on the ArduPilot
personality's first link (ArduPilot's channel 0, taken to be the trusted USB link), which
accepts unsigned messages too. An all-zero key with timestamp 0 turns signing off.
"""

from __future__ import annotations

import time

from asmc_offboard.link.signing import load_key_file, timestamp_from_unix
from sitl_mock.protocol import mavlink

UNSIGNED_ALLOWED_MSG_IDS = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                                      mavlink.MAVLINK_MSG_ID_RADIO})

__all__ = ["UNSIGNED_ALLOWED_MSG_IDS", "disable_signing", "enable_signing", "load_key"]


def load_key(path: object) -> bytes:
    """Read a signing key file -> 32-byte secret; ValueError naming the file if unusable."""
    return load_key_file(path)  # type: ignore[arg-type]


def _allow_listed(_mav: object, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED_MSG_IDS


def _allow_all(_mav: object, _msg_id: int) -> bool:
    return True


def enable_signing(mav: mavlink.MAVLink, key: bytes, link_id: int = 0,
                   trusted_link: bool = False, initial_timestamp: int = 0) -> None:
    """Sign outgoing messages and require signatures on incoming ones (but on a trusted link)."""
    if len(key) != 32:
        raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.timestamp = max(timestamp_from_unix(time.time()),
                                int(initial_timestamp))
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = _allow_all if trusted_link else _allow_listed


def disable_signing(mav: mavlink.MAVLink) -> None:
    mav.signing.secret_key = None
    mav.signing.sign_outgoing = False
    mav.signing.allow_unsigned_callback = None
