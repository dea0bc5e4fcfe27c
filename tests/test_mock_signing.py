"""MAVLink 2 signing: with a key file the mock signs what it sends and refuses unsigned or
wrongly signed commands (no ACK, counted), while signed ones act."""

from __future__ import annotations

import hashlib

import pytest
from conftest_mock import Client, free_port, mock_process
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock.signing import load_key

pytestmark = pytest.mark.e2e


def test_that_key_files_load_as_raw_hex_or_passphrase(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw.key").write_bytes(raw)
    (tmp_path / "hex.key").write_text(raw.hex().upper() + "\n")
    (tmp_path / "pass.key").write_text("correct horse battery staple\n")
    (tmp_path / "empty.key").write_text("  \n")
    assert load_key(tmp_path / "raw.key") == raw
    assert load_key(tmp_path / "hex.key") == raw
    assert load_key(tmp_path / "pass.key") == hashlib.sha256(
        b"correct horse battery staple").digest()
    with pytest.raises(ValueError, match="empty.key.*empty"):
        load_key(tmp_path / "empty.key")
    with pytest.raises(ValueError, match="missing.key"):
        load_key(tmp_path / "missing.key")


def test_that_with_signing_on_unsigned_commands_are_refused_and_signed_ones_act(tmp_path):
    key = bytes(range(1, 33))
    key_file = tmp_path / "mock.key"
    key_file.write_text(key.hex())
    port = free_port()
    with mock_process(["--autopilot", "px4", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "4", "--ready-after", "0.5",
                       "--signing-key", str(key_file)]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            hb = c.hello()  # an unsigned HEARTBEAT is let through, like ArduPilot does
            assert hb.get_signed() is False  # our parser has no key: it cannot check
            assert len(hb.get_msgbuf()) == 12 + 9 + 13  # header + payload + signature block
            c.wait_sim(0.6)
            c.mav.command_long_send(1, 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            c.mav.param_set_send(1, 1, b"MPC_THR_HOVER", 0.3, 9)
            late = c.drain(0.5)
            assert not [m for m in late if m.get_type() in ("COMMAND_ACK", "PARAM_VALUE")]

            c.m.setup_signing(bytes(32), sign_outgoing=True)  # the wrong key
            c.mav.command_long_send(1, 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert not [m for m in c.drain(0.5) if m.get_type() == "COMMAND_ACK"]

            c.m.setup_signing(key, sign_outgoing=True)
            assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
            armed = c.wait("HEARTBEAT", lambda m: m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
            assert armed.get_signed() is True  # verified with the right key
            assert c.param_read("MPC_THR_HOVER").param_value == pytest.approx(0.5)
            counters = c.banner_counters()
        finally:
            c.close()
        summary = mp.stop()
    assert counters["sig"] >= 3  # unsigned COMMAND_LONG and PARAM_SET, wrongly signed command
    assert summary["bad_signature"] >= 3
