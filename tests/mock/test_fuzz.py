"""Fuzz: >= 10,000 seeded random and mutated packets at the mock (UDP, PX4) and a garbage byte
stream (TCP, ArduPilot); afterwards the vehicle still answers and flies, and its counters show
what it dropped and why."""

from __future__ import annotations

import math
import random
import socket
import time

import pytest
from bundled_configs import bundled_mock_options
from conftest_mock import Client, free_port, mock_process
from pymavlink.dialects.v20 import ardupilotmega as ml

pytestmark = pytest.mark.e2e

N_PACKETS = 10_000
SEED = 20221001


class _Sink:
    def write(self, buf: bytes) -> None:
        pass


def _encoder() -> ml.MAVLink:
    return ml.MAVLink(_Sink(), srcSystem=245, srcComponent=190)


def _valid_pool(enc: ml.MAVLink) -> list[bytes]:
    msgs = [
        ml.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        ml.MAVLink_command_long_message(1, 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                        0, 0),
        ml.MAVLink_command_long_message(1, 1, ml.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0),
        ml.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.9),
        ml.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.2, 9),
        ml.MAVLink_param_request_list_message(1, 1),
    ]
    return [m.pack(enc) for m in msgs]


def _fuzz_packets(rng: random.Random, enc: ml.MAVLink) -> tuple[list[bytes], dict[str, int]]:
    pool = _valid_pool(enc)
    kinds = {"random": 0, "mutated": 0, "truncated": 0, "unknown_id": 0, "wrong_target": 0}
    out = []
    for _ in range(N_PACKETS):
        r = rng.random()
        if r < 0.3:
            kinds["random"] += 1
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 280))))
        elif r < 0.65:
            kinds["mutated"] += 1
            pkt = bytearray(rng.choice(pool))
            # 1-3 distinct bytes changed (never undone), keeping the magic so the parser tries it
            for i in rng.sample(range(1, len(pkt)), rng.randint(1, 3)):
                pkt[i] ^= 1 << rng.randrange(8)
            out.append(bytes(pkt))
        elif r < 0.8:
            kinds["truncated"] += 1
            pkt = rng.choice(pool)
            out.append(pkt[: rng.randint(1, len(pkt) - 1)])
        elif r < 0.9:
            kinds["unknown_id"] += 1
            payload = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 40)))
            msgid = rng.randint(60000, 0xFFFFFF)
            hdr = bytes([0xFD, len(payload), 0, 0, rng.randrange(256), 245, 190, msgid & 0xFF,
                         (msgid >> 8) & 0xFF, msgid >> 16])
            out.append(hdr + payload + bytes([rng.randrange(256), rng.randrange(256)]))
        else:
            kinds["wrong_target"] += 1
            m = ml.MAVLink_command_long_message(rng.randint(2, 250), 1,
                                                ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0,
                                                0, 0, 0)
            out.append(m.pack(enc))
    return out, kinds


def _assert_still_answers(c: Client) -> None:
    """The vehicle answers a command the flood never sent (so its ACK cannot be a late one) with
    its AUTOPILOT_VERSION. The flood may have set extreme stream rates: the reply can drown in a
    full receive buffer on a busy machine, so ask up to three times; one answer proves liveness."""
    version = None
    for _ in range(3):
        assert c.ack(ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, timeout_s=5) == 0
        try:
            version = c.wait("AUTOPILOT_VERSION", timeout_s=2.0)
            break
        except AssertionError:
            continue
    assert version is not None
    assert version.capabilities & ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_that_ten_thousand_bad_udp_packets_are_dropped_and_counted_and_the_vehicle_still_flies():
    port = free_port()
    # fuzz tolerance, not tracking: the ideal vehicle (docs/mock.md)
    with mock_process(["--autopilot", "px4", "--ideal", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "5", "--ready-after", "0.5"]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            c.hello()
            mock_addr = next(iter(c.m.clients))
            packets, kinds = _fuzz_packets(random.Random(SEED), _encoder())
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for i, pkt in enumerate(packets):
                    s.sendto(pkt, mock_addr)
                    if i % 25 == 24:
                        time.sleep(0.002)  # stay under the kernel's socket buffer
                # a flood: one burst of valid HEARTBEATs, more than one tick may process
                hb = ml.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(_encoder())
                for _ in range(600):
                    s.sendto(hb, mock_addr)
            c.drain(0.5)  # the client was busy sending: catch up with the telemetry backlog
            counters = c.banner_counters()
            # the vehicle is unharmed: still disarmed, hover parameter untouched, and it flies
            assert c.param_read("MPC_THR_HOVER").param_value == pytest.approx(0.5)
            assert not c.wait("HEARTBEAT").base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
            assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, 3, 0) == ml.MAV_RESULT_ACCEPTED
            assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
            assert c.ack(ml.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 7) == ml.MAV_RESULT_ACCEPTED
            top = c.wait("LOCAL_POSITION_NED", lambda m: m.z < -2.3, timeout_s=8)
            assert abs(top.x) < 0.05 and abs(top.y) < 0.05
            assert c.ack(ml.MAV_CMD_NAV_LAND) == ml.MAV_RESULT_ACCEPTED
            c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED,
                   timeout_s=15)
        finally:
            c.close()
        summary = mp.stop()
    print(f"fuzz sent {kinds}; mock counters at banner: {counters}; final: {summary}")
    dropped = (counters["bad"] + counters["unk"] + counters["trunc"] + counters["tgt"]
               + counters["err"])
    # (UDP: under heavy load the kernel may still drop a few datagrams before the mock sees them)
    assert summary["datagrams_received"] >= 0.9 * N_PACKETS
    assert dropped >= 0.85 * (N_PACKETS - kinds["wrong_target"])
    assert counters["unk"] >= 0.85 * kinds["unknown_id"]
    assert counters["tgt"] >= 0.85 * kinds["wrong_target"]
    assert counters["trunc"] > 0 and counters["bad"] > 0
    assert summary["flood_dropped"] > 0
    assert summary["dropped_total"] >= dropped


def test_that_a_garbage_tcp_stream_is_survived_by_the_copter():
    port = free_port(socket.SOCK_STREAM)
    rng = random.Random(SEED + 1)
    with mock_process(["--autopilot", "ardupilot", "--ideal", "--connect",
                       f"tcpin:127.0.0.1:{port}",
                       "--speedup", "4"]) as mp:
        c = Client(f"tcp:127.0.0.1:{port}")
        try:
            c.hello()
            enc = _encoder()
            pool = _valid_pool(enc)
            for _ in range(2000):
                chunk = bytearray(rng.choice(pool))
                chunk[rng.randrange(1, len(chunk))] ^= 1 << rng.randrange(8)
                c.m.write(bytes(chunk) + bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 30))))
            c.drain(0.3)
            c.hello()
            assert c.param_read("GUID_OPTIONS").param_value == 0.0
            _assert_still_answers(c)
        finally:
            c.close()
        summary = mp.stop()
    assert summary["bad_frames"] + summary["unknown_messages"] + summary["decode_errors"] > 100


_EXTREMES = (float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 1e-38, 0.0, 1.0, -1.0,
             0.5, 21196.0, 6.0, 4.0)
_COMMANDS = (ml.MAV_CMD_DO_SET_MODE, ml.MAV_CMD_COMPONENT_ARM_DISARM, ml.MAV_CMD_NAV_TAKEOFF,
             ml.MAV_CMD_NAV_LAND, ml.MAV_CMD_NAV_RETURN_TO_LAUNCH, ml.MAV_CMD_SET_MESSAGE_INTERVAL,
             ml.MAV_CMD_GET_MESSAGE_INTERVAL, ml.MAV_CMD_REQUEST_MESSAGE,
             ml.MAV_CMD_DO_FLIGHTTERMINATION, ml.MAV_CMD_GET_HOME_POSITION, 31337)


def _extreme_messages(rng: random.Random, names: tuple[str, ...], n: int) -> list:
    """Well-formed messages of every handled type with edge-case values in every field."""
    def x():
        return rng.choice(_EXTREMES)

    def i32():
        return rng.choice((0, 1, -1, 2**31 - 1, -(2**31)))

    out = []
    for _ in range(n):
        k = rng.randrange(7)
        if k == 0:
            out.append(ml.MAVLink_command_long_message(1, 1, rng.choice(_COMMANDS), 0, *[
                x() for _ in range(7)]))
        elif k == 1:
            out.append(ml.MAVLink_command_int_message(1, 1, rng.randrange(20), rng.choice(
                _COMMANDS), 0, 0, x(), x(), x(), x(), i32(), i32(), x()))
        elif k == 2:
            out.append(ml.MAVLink_set_attitude_target_message(
                0, 1, 1, rng.randrange(256), [x() for _ in range(4)], x(), x(), x(), x()))
        elif k == 3:
            out.append(ml.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, rng.choice((1, 1, 8)), rng.randrange(4096), *[x() for _ in range(11)]))
        elif k == 4:
            out.append(ml.MAVLink_param_set_message(1, 1, rng.choice(names).encode(), x(),
                                                    rng.randrange(12)))
        elif k == 5:
            out.append(ml.MAVLink_set_mode_message(1, rng.randrange(256), rng.randrange(2**32)))
        else:
            out.append(ml.MAVLink_request_data_stream_message(1, 1, rng.randrange(256),
                                                              rng.randrange(65536), 1))
    return out


def _wait_received(v, n: int, timeout_s: float = 10.0) -> None:  # noqa: ANN001
    """Until the mock has received n datagrams in all (bounded wait)."""
    deadline = time.monotonic() + timeout_s
    while v.counters()["datagrams_received"] < n and time.monotonic() < deadline:
        time.sleep(0.005)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_that_well_formed_messages_with_extreme_values_never_break_the_vehicle(autopilot):
    from sitl_mock import MockVehicle

    port = free_port()
    opts = bundled_mock_options(autopilot=autopilot, connect=(f"udpin:127.0.0.1:{port}",),
                                speedup=5, ready_after_s=0.2, wait_for_client=False)
    rng = random.Random(SEED + 2)
    with MockVehicle(opts) as v:
        c = Client(f"udpout:127.0.0.1:{port}")
        try:
            c.hello()
            base = v.counters()["datagrams_received"]
            for i, msg in enumerate(_extreme_messages(rng, v.ap.params.names(), 3000)):
                c.mav.send(msg)
                if i % 100 == 99:  # batches of 100 (< the 200-per-tick flood cap), each taken in
                    _wait_received(v, base + i + 1)  # before the next, on any machine
            c.drain(0.5)
            assert v._thread is not None and v._thread.is_alive()
            _assert_still_answers(c)
            st = v.sim.state()
            assert all(math.isfinite(val) for val in (*st.pos_enu_m, *st.vel_enu_m_s))
            counters = v.counters()
        finally:
            c.close()
    print(f"{autopilot}: {counters}")
    # every datagram accounted for: acted on, or dropped as a flood when a tick had > 200
    assert counters["messages_accepted"] + counters["flood_dropped"] == counters[
        "datagrams_received"]
    assert counters["messages_accepted"] > 2900  # all of them, but what UDP may lose
