"""MAVLink 2 signing on the offboard side: key files, timestamps, the signature check.

Oracles are independent of the code: SHA-256 of literal passphrases, timestamps computed by
hand from the MAVLink definition (10 µs units since 2015-01-01 UTC = Unix 1420070400), and
packets signed by pymavlink's own sender.
"""

from __future__ import annotations

import hashlib
import os
import stat

import pytest
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.errors import SigningError
from asmc_offboard.link.signing import (
    RESTART_MARGIN_TICKS,
    SignatureVerifier,
    SigningConfig,
    Verdict,
    is_signed,
    load_key_file,
    load_timestamp,
    parse_key,
    save_timestamp,
    start_timestamp,
    timestamp_from_unix,
    timestamp_path,
    write_new_key,
)

KEY = bytes(range(1, 33))


def _private(path, data: bytes):
    path.write_bytes(data)
    path.chmod(0o600)
    return path


def test_that_key_files_load_as_raw_hex_or_passphrase(tmp_path):
    raw = bytes(range(32))
    assert load_key_file(_private(tmp_path / "raw.key", raw)) == raw
    assert load_key_file(_private(tmp_path / "hex.key", raw.hex().upper().encode() + b"\n")) == raw
    # MAVProxy's `signing setup PASSPHRASE` uses sha256(passphrase)
    assert load_key_file(_private(tmp_path / "pass.key", b"correct horse battery staple\n")) == \
        hashlib.sha256(b"correct horse battery staple").digest()
    assert parse_key(b"  " + b"ab" * 32 + b"  ") == bytes([0xAB] * 32)
    with pytest.raises(SigningError, match="empty.key.*empty"):
        load_key_file(_private(tmp_path / "empty.key", b"  \n"))
    with pytest.raises(SigningError, match="missing.key.*cannot read"):
        load_key_file(tmp_path / "missing.key")


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660])
def test_that_a_key_file_others_can_read_is_refused_with_the_fix(tmp_path, mode):
    p = tmp_path / "k.key"
    p.write_bytes(KEY)
    p.chmod(mode)
    with pytest.raises(SigningError) as exc:
        load_key_file(p)
    text = str(exc.value)
    assert str(p) in text and f"{mode:04o}" in text and "chmod 600" in text


def test_that_a_new_key_is_private_random_hex_and_never_overwrites(tmp_path):
    p = tmp_path / "new.key"
    key = write_new_key(p)
    assert stat.S_IMODE(p.stat().st_mode) == 0o600
    assert p.read_text().strip() == key.hex() and len(key) == 32
    assert load_key_file(p) == key
    with pytest.raises(SigningError, match="exists already"):
        write_new_key(p)
    assert load_key_file(p) == key
    other = tmp_path / "other.key"
    assert write_new_key(other) != key  # os.urandom: equal keys would mean no randomness


def test_that_timestamps_count_ten_microseconds_since_2015():
    assert timestamp_from_unix(1420070400.0) == 0
    assert timestamp_from_unix(1420070401.5) == 150_000
    assert timestamp_from_unix(1420070400.0 + 86400) == 8_640_000_000
    assert timestamp_from_unix(0.0) == 0  # a clock in 1970 gives 0, never negative


def test_that_the_timestamp_never_goes_back_across_runs(tmp_path):
    ts_file = timestamp_path(tmp_path / "k.key")
    assert ts_file.name == "k.key.timestamp"
    assert load_timestamp(ts_file) == 0
    now = 1_800_000_000.0  # 2027
    first = start_timestamp(load_timestamp(ts_file), now)
    assert first == timestamp_from_unix(now)
    save_timestamp(ts_file, first + 12345)
    assert stat.S_IMODE(ts_file.stat().st_mode) == 0o600
    # the next run's clock restarted in the past (a companion without RTC): still above
    second = start_timestamp(load_timestamp(ts_file), 1_500_000_000.0)
    assert second == first + 12345 + RESTART_MARGIN_TICKS
    assert second > first
    ts_file.write_text("yesterday\n")
    with pytest.raises(SigningError, match="k.key.timestamp.*non-negative integer"):
        load_timestamp(ts_file)


def test_that_the_config_never_shows_the_key():
    cfg = SigningConfig(KEY)
    assert KEY.hex() not in repr(cfg) and KEY.hex() not in str(cfg)
    assert cfg.fingerprint in repr(cfg)
    with pytest.raises(SigningError, match="32 bytes"):
        SigningConfig(b"short")


def _sender(key: bytes | None, timestamp: int, sysid: int = 1, link_id: int = 0) -> ml.MAVLink:
    mav = ml.MAVLink(None, srcSystem=sysid, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = timestamp
        mav.signing.link_id = link_id
    return mav


def _heartbeat(mav: ml.MAVLink) -> bytes:
    return bytes(ml.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))


def test_that_the_verifier_accepts_good_and_rejects_unsigned_forged_and_replayed():
    t0 = 900_000_000_000
    v = SignatureVerifier(KEY, own_timestamp=t0)
    good = _sender(KEY, t0)
    first = _heartbeat(good)
    assert is_signed(first) and len(first) == 12 + 9 + 13
    assert v.verify(first, 1, 1) is Verdict.OK
    assert v.verify(_heartbeat(good), 1, 1) is Verdict.OK  # timestamp +1: newer
    assert v.verify(first, 1, 1) is Verdict.REPLAY  # the same packet again
    assert v.verify(_heartbeat(_sender(None, 0)), 1, 1) is Verdict.UNSIGNED
    assert v.verify(_heartbeat(_sender(bytes(32), t0 + 10)), 1, 1) is Verdict.BAD_SIGNATURE
    tampered = bytearray(_heartbeat(good))
    tampered[12] ^= 0x01  # one payload bit
    assert v.verify(bytes(tampered), 1, 1) is Verdict.BAD_SIGNATURE
    # a new stream more than a minute behind our own clock is a replay of old traffic
    old = _sender(KEY, t0 - 61 * 100_000, sysid=7)
    assert v.verify(_heartbeat(old), 7, 1) is Verdict.REPLAY
    recent = _sender(KEY, t0 - 59 * 100_000, sysid=8)
    assert v.verify(_heartbeat(recent), 8, 1) is Verdict.OK
    assert v.rejected == 5 and v.counts[Verdict.OK] == 3


def test_that_a_forged_packet_with_a_huge_timestamp_cannot_lock_out_the_real_stream():
    # pymavlink 2.4's own check stores the stream timestamp before checking the signature;
    # ours stores it only for a valid signature.
    t0 = 900_000_000_000
    v = SignatureVerifier(KEY, own_timestamp=t0)
    forged = _heartbeat(_sender(bytes(32), 2**47))  # wrong key, timestamp far in the future
    assert v.verify(forged, 1, 1) is Verdict.BAD_SIGNATURE
    assert v.verify(_heartbeat(_sender(KEY, t0)), 1, 1) is Verdict.OK


def test_that_the_key_file_must_belong_to_the_owner_only_even_if_it_was_fine_before(tmp_path):
    p = _private(tmp_path / "k.key", KEY)
    assert SigningConfig.from_key_file(p).key == KEY
    os.chmod(p, 0o644)
    with pytest.raises(SigningError, match="chmod 600"):
        SigningConfig.from_key_file(p)


def test_that_real_ardupilot_traffic_verifies_in_both_directions():
    """A transcript of real ArduPilot 4.7 SITL signing (tests/fixtures/README.md): every packet
    it sent verifies with our verifier, and every packet we sent carries a signature the same
    check accepts, with timestamps rising per stream."""
    from pathlib import Path

    from pymavlink import mavutil

    fixtures = Path(__file__).parents[1] / "fixtures"
    key = bytes.fromhex((fixtures / "ardupilot-4.7-signed.key.hex").read_text().strip())
    tlog = mavutil.mavlink_connection(str(fixtures / "ardupilot-4.7-signed.tlog"),
                                      dialect="ardupilotmega")
    theirs, ours = SignatureVerifier(key), SignatureVerifier(key)
    counts = {"ardupilot": 0, "ours": 0}
    first = None
    while (m := tlog.recv_match()) is not None:
        who = "ardupilot" if m.get_srcComponent() == 1 else "ours"
        v = theirs if who == "ardupilot" else ours
        assert v.verify(m.get_msgbuf(), m.get_srcSystem(), m.get_srcComponent()) is Verdict.OK
        counts[who] += 1
        if first is None and who == "ardupilot":
            first = bytes(m.get_msgbuf())
    assert counts["ardupilot"] > 300 and counts["ours"] > 100
    assert theirs.verify(first, 1, 1) is Verdict.REPLAY  # the transcript replayed: refused
    wrong = SignatureVerifier(bytes(32))
    assert wrong.verify(first, 1, 1) is Verdict.BAD_SIGNATURE
