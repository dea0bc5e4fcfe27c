"""MAVLink 2 signing: with a key file the mock signs what it sends and refuses unsigned or
wrongly signed commands (no ACK, counted), while signed ones act."""

from __future__ import annotations

import socket

import pytest
from conftest_mock import Client, free_port, mock_process
from pymavlink.dialects.v20 import ardupilotmega as ml

pytestmark = pytest.mark.e2e


def test_that_with_signing_on_unsigned_commands_are_refused_and_signed_ones_act(tmp_path):
    key = bytes(range(1, 33))
    key_file = tmp_path / "mock.key"
    key_file.write_text(key.hex())
    key_file.chmod(0o600)
    port = free_port()
    with mock_process(["--autopilot", "px4", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "4", "--ready-after", "0.5",
                       "--signing-key", str(key_file)]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            hb = c.hello()  # the mock sends to its udpout peer whether or not it hears us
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


def test_that_ardupilot_setup_signing_signs_every_link_trusts_only_the_first_and_not_when_armed(
        tmp_path):
    """As real ArduPilot 4.7 did in SITL (2026-12-15, tests/sitl/test_security.py): after
    SETUP_SIGNING on SERIAL0 it signs on every link, keeps accepting unsigned commands on SERIAL0
    (channel 0) only, and ignores SETUP_SIGNING while armed (a STATUSTEXT says so)."""
    key = bytes(range(2, 34))
    tcp, udp = free_port(socket.SOCK_STREAM), free_port()
    with mock_process(["--autopilot", "ardupilot", "--connect", f"tcpin:127.0.0.1:{tcp}",
                       "--connect", f"udpout:127.0.0.1:{udp}", "--speedup", "4",
                       "--ready-after", "0.5"]) as mp:
        trusted = Client(f"tcp:127.0.0.1:{tcp}")
        other = Client(f"udpin:127.0.0.1:{udp}")
        try:
            trusted.hello()
            other.hello()
            assert other.ack(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
                ml.MAV_RESULT_ACCEPTED  # no signing yet: anything goes
            trusted.mav.setup_signing_send(1, 1, list(key), 1)
            signed = other.wait("HEARTBEAT", lambda m: len(m.get_msgbuf()) == 12 + 9 + 13)
            assert signed is not None  # the other link signs now too
            # the trusted link still takes unsigned commands, the other one does not
            assert trusted.ack(ml.MAV_CMD_REQUEST_MESSAGE,
                               ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ml.MAV_RESULT_ACCEPTED
            other.mav.command_long_send(1, 1, ml.MAV_CMD_REQUEST_MESSAGE, 0,
                                        ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
            assert not [m for m in other.drain(0.5) if m.get_type() == "COMMAND_ACK"]
            other.m.setup_signing(key, sign_outgoing=True)
            assert other.ack(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
                ml.MAV_RESULT_ACCEPTED
            # armed (forced: no need to wait for a position): a new key is refused with a
            # STATUSTEXT, the old one stays
            assert other.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == ml.MAV_RESULT_ACCEPTED
            trusted.mav.setup_signing_send(1, 1, list(bytes(32)), 0)
            trusted.wait("STATUSTEXT", lambda m: "Won't setup signing when armed" in m.text)
            assert other.ack(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
                ml.MAV_RESULT_ACCEPTED  # still verified with the old key
        finally:
            trusted.close()
            other.close()
        mp.stop()
