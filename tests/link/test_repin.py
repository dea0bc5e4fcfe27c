"""Re-pinning the autopilot's UDP address on evidence (link/repin.py, issue 23): over real sockets
on 127.0.0.1, the pymavlink backend against test autopilots, each a thread with a UDP socket of
its own (so a fresh source port each time one "restarts") that sends HEARTBEAT and telemetry to
the link's udpin port, answers COMMAND_LONG the way PX4 does and records what reaches it.

What is checked: an autopilot that moved port is re-pinned within the bound and gets the setpoints
and commands there, none going to the old port any more; a spoofer beside the live autopilot never
takes the pin (and is never even parsed); two claimants after the autopilot died are a conflict;
a signed link never re-pins to unsigned or wrongly signed heartbeats; a flood during the silence
is parsed within the budget and does not stop a genuine re-pin; and the hand-back after a lost
link reaches an autopilot that only moved, leaves one that came back rebooted (disarmed) or in its
failsafe's mode alone, and ends as quickly as before on a dead link.
"""

from __future__ import annotations

import asyncio
import random
import socket
import threading
import time
from collections import Counter

import pytest
from bundled_configs import bundled_offboard
from pymavlink.dialects.v10 import ardupilotmega as ml1
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.flight.handback import HandBack
from asmc_offboard.flight.settings import STALE_AFTER_MAX_S
from asmc_offboard.flight.types import ExitReason, SessionResult
from asmc_offboard.link import FlightMode, Link
from asmc_offboard.link.loopback import free_port
from asmc_offboard.link.modes import (
    PX4_MAIN_AUTO,
    PX4_MAIN_OFFBOARD,
    PX4_SUB_AUTO_LAND,
    PX4_SUB_AUTO_LOITER,
    px4_custom_mode,
)
from asmc_offboard.link.repin import (
    REPIN_LISTEN_AFTER_S,
    REPIN_MIN_SPAN_S,
    REPIN_PARSE_PER_ADDRESS_HZ,
    REPIN_SILENCE_S,
    ParseBudget,
    RepinTracker,
    carries_heartbeat,
)
from asmc_offboard.link.signing import SigningConfig, timestamp_from_unix

KEY = bytes(range(32))
OFFBOARD = px4_custom_mode(PX4_MAIN_OFFBOARD)
LAND = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND)
HOLD = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)
HB_HZ = 5.0  # the test autopilots beat faster than PX4's 1 Hz, to keep the tests short


def repin_bound_s(hb_hz: float = HB_HZ, back_after_s: float = 0.3) -> float:
    """Re-pinned this long after the old address's last datagram at the latest, for an autopilot
    back after ``back_after_s``: its first heartbeat that is parsed (listening starts after
    REPIN_LISTEN_AFTER_S) plus the span rounded up to whole beats, or the silence, whichever is
    later, plus a loaded machine's scheduling."""
    beat = 1.0 / hb_hz
    first = max(back_after_s, REPIN_LISTEN_AFTER_S) + beat
    span = beat * -(-REPIN_MIN_SPAN_S // beat)
    return max(REPIN_SILENCE_S + beat, first + span) + 0.5


REPIN_BOUND_S = repin_bound_s()


class Autopilot:
    """A PX4-like test autopilot sending to 127.0.0.1:``port`` from a socket of its own.

    HEARTBEAT at ``hb_hz`` (armed and ``custom_mode`` as set), LOCAL_POSITION_NED and
    ATTITUDE_QUATERNION at 20 Hz on a boot clock that started at ``boot0`` (monotonic; default:
    ``boot_s`` ago); COMMAND_LONG is acked
    (DO_SET_MODE also changes ``custom_mode``). `silence()` stops everything it sends, answers
    included, but it keeps recording what reaches it (an autopilot that is gone, for us).
    ``key``: sign with it; ``corrupt``: send broken copies (bad CRC) instead."""

    def __init__(self, port: int, *, hb_hz: float = HB_HZ, armed: bool = False,
                 custom_mode: int = HOLD, boot_s: float = 10.0, boot0: float | None = None,
                 key: bytes | None = None, sysid: int = 1) -> None:
        self.dest = ("127.0.0.1", port)
        self.hb_hz, self.armed, self.custom_mode = hb_hz, armed, custom_mode
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.mav = ml.MAVLink(None, srcSystem=sysid, srcComponent=1)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = timestamp_from_unix(time.time())
        self.boot0 = time.monotonic() - boot_s if boot0 is None else boot0
        self.sending = True
        self.sent = 0
        self.received: Counter[str] = Counter()
        self.commands: list[tuple[float, int, int, float, float]] = []  # t, cmd, conf, p2, p3
        self.setpoint_times: list[float] = []
        self._parser = ml.MAVLink(None)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def silence(self) -> float:
        self.sending = False
        return time.monotonic()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _send(self, msg) -> None:
        if self.sending:
            self.sock.sendto(bytes(msg.pack(self.mav)), self.dest)
            self.sent += 1

    def _heartbeat(self) -> None:
        base = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            ml.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self._send(ml.MAVLink_heartbeat_message(
            ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_PX4, base, self.custom_mode,
            ml.MAV_STATE_ACTIVE if self.armed else ml.MAV_STATE_STANDBY, 3))

    def _telemetry(self) -> None:
        boot_ms = int((time.monotonic() - self.boot0) * 1000)
        self._send(ml.MAVLink_local_position_ned_message(boot_ms, 1.0, 2.0, -3.0, 0, 0, 0))
        self._send(ml.MAVLink_attitude_quaternion_message(boot_ms, 1.0, 0, 0, 0, 0, 0, 0))

    def _run(self) -> None:
        next_hb = next_tel = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self._heartbeat()
                next_hb += 1.0 / self.hb_hz
            if now >= next_tel:
                self._telemetry()
                next_tel += 0.05
            self._drain()
            self._stop.wait(0.005)

    def _drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, ConnectionRefusedError):
                return
            for m in self._parser.parse_buffer(data) or []:
                kind = m.get_type()
                self.received[kind] += 1
                if kind == "SET_ATTITUDE_TARGET":
                    self.setpoint_times.append(time.monotonic())
                elif kind == "COMMAND_LONG":
                    self.commands.append((time.monotonic(), m.command, m.confirmation,
                                          m.param2, m.param3))
                    if not self.sending:
                        continue  # gone: no answer
                    if m.command == ml.MAV_CMD_DO_SET_MODE:
                        self.custom_mode = px4_custom_mode(int(m.param2), int(m.param3))
                    self._send(ml.MAVLink_command_ack_message(m.command, ml.MAV_RESULT_ACCEPTED))
                    if m.command == ml.MAV_CMD_DO_SET_MODE:
                        self._heartbeat()  # as PX4 does: the new mode at once


class Started:
    """Test autopilots started in a test, all stopped at its end."""

    def __init__(self) -> None:
        self.all: list[Autopilot] = []

    def __call__(self, port: int, **kw) -> Autopilot:
        ap = Autopilot(port, **kw)
        self.all.append(ap)
        return ap


@pytest.fixture
def autopilot():
    started = Started()
    yield started
    for ap in started.all:
        ap.stop()


async def _connect(port: int, **options) -> Link:
    return await Link.connect(f"udpin:127.0.0.1:{port}", timeout_s=3.0, **options)


async def _wait_for(cond, timeout_s: float) -> float:
    """Poll ``cond`` until it holds; the time it held (monotonic), or AssertionError."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:.2f} s")
        await asyncio.sleep(0.01)
    return time.monotonic()


def text(addr) -> str:
    return f"{addr[0]}:{addr[1]}"


# --- the rules, without sockets ---------------------------------------------------------------


def _hb(mav, sysid=1, compid=1) -> bytes:
    mav.srcSystem, mav.srcComponent = sysid, compid
    return bytes(ml.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))


def test_that_the_heartbeat_scan_finds_v1_v2_and_signed_heartbeats_of_the_ids_only():
    mav = ml.MAVLink(None)
    tel = bytes(ml.MAVLink_local_position_ned_message(1, 1, 2, 3, 0, 0, 0).pack(mav))
    assert carries_heartbeat(tel + _hb(mav) + tel, 1, 1)  # PX4 packs several per datagram
    assert not carries_heartbeat(tel + tel, 1, 1)
    assert not carries_heartbeat(_hb(mav, sysid=2), 1, 1)  # another system
    assert not carries_heartbeat(_hb(mav, compid=100), 1, 1)  # the vehicle's camera
    signed = ml.MAVLink(None, srcSystem=1, srcComponent=1)
    signed.signing.secret_key, signed.signing.sign_outgoing = KEY, True
    signed.signing.timestamp = 1
    assert carries_heartbeat(_hb(signed), 1, 1)
    v1 = ml1.MAVLink(None, srcSystem=1, srcComponent=1)
    v1_hb = bytes(ml1.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(v1))
    assert v1_hb[0] == 0xFE and carries_heartbeat(v1_hb, 1, 1)
    # junk full of the ids' bytes costs at most SCAN_MAX_HITS checks, and finds nothing
    assert not carries_heartbeat(bytes([1, 1, 0]) * 1300, 1, 1)


def test_that_the_parse_budget_bounds_each_address_and_the_total():
    budget = ParseBudget(per_address_hz=10, total_hz=25, max_addresses=3)
    t = 100.0
    assert sum(budget.admit("a", t) for _ in range(100)) == 10  # one second's worth at once
    assert sum(budget.admit("b", t) for _ in range(100)) == 10
    assert sum(budget.admit("c", t) for _ in range(100)) == 5  # the total ran out
    assert not budget.admit("d", t)  # a fourth address while three are budgeted
    admitted = 0
    for i in range(1, 201):  # "a" floods for 2 s: refilled at its rate, no faster
        admitted += budget.admit("a", t + i * 0.01)
    assert 19 <= admitted <= 21
    assert budget.admit("d", t + 5.0)  # idle addresses are forgotten


def test_that_evidence_from_before_the_pinned_address_spoke_again_is_thrown_away():
    tr = RepinTracker()
    t0 = 50.0  # the pinned address's last datagram
    for k in range(5):  # heartbeats at 0.6 .. 1.4 s: not silent long enough yet
        assert not tr.claim("b", t0 + 0.6 + 0.2 * k, t0, heartbeat=True)
    assert tr.claim("b", t0 + REPIN_SILENCE_S, t0, heartbeat=True)
    tr = RepinTracker()
    for k in range(5):
        tr.claim("b", t0 + 0.6 + 0.2 * k, t0, heartbeat=True)
    t1 = t0 + 1.45  # the pinned address speaks again: all of it was a spoofer beside it
    assert not tr.claim("b", t1 + 0.9, t1, heartbeat=True)
    # silent long enough now, but the evidence restarted at t1 spans only 0.6 s
    assert not tr.claim("b", t1 + REPIN_SILENCE_S, t1, heartbeat=True)
    assert tr.claim("b", t1 + 0.9 + REPIN_MIN_SPAN_S + 0.05, t1, heartbeat=True)
    assert tr.repins == 0  # counted by the backend once it has re-pinned (`repinned`)


def test_that_no_repin_can_happen_while_a_flight_still_flies():
    # a flight that stops hearing its autopilot ends (stale telemetry, link lost) within
    # stale_after_s; only after that may another address take the pin (link/repin.py)
    assert REPIN_SILENCE_S > STALE_AFTER_MAX_S
    assert REPIN_LISTEN_AFTER_S <= bundled_offboard().session.stale_after_s


# --- over real sockets ------------------------------------------------------------------------

@pytest.mark.e2e
@pytest.mark.timeout(60)
@pytest.mark.parametrize("hb_hz", [HB_HZ, 1.0], ids=["5Hz", "1Hz-as-PX4"])
async def test_that_an_autopilot_that_moved_port_is_re_pinned_and_gets_setpoints_there(
        autopilot, hb_hz):
    port = free_port()
    old = autopilot(port, hb_hz=hb_hz)
    link = await _connect(port)
    try:
        assert link.stats().pinned_address == text(old.address)
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await _wait_for(lambda: old.received["SET_ATTITUDE_TARGET"] == 1, 1.0)
        silent_at = old.silence()  # the router restarts ...
        await asyncio.sleep(0.3)
        new = autopilot(port, boot0=old.boot0, hb_hz=hb_hz)  # ... the same one, a new port
        bound = repin_bound_s(hb_hz)
        repinned_at = await _wait_for(lambda: link.stats().repins == 1, bound + 1.0)
        print(f"\n{hb_hz:g} Hz heartbeats: re-pinned {repinned_at - silent_at:.2f} s after the "
              f"old address fell silent (bound {bound:.2f} s)")
        assert repinned_at - silent_at <= bound
        assert repinned_at - silent_at >= REPIN_SILENCE_S
        stats = link.stats()
        assert stats.pinned_address == text(new.address)
        assert stats.repin_history == (f"{text(old.address)} -> {text(new.address)}",)
        assert stats.repin_conflicts == 0
        assert stats.rx_spoofed > 0  # its datagrams before the re-pin were dropped
        assert 2 <= stats.repin_parsed <= 2 + (repinned_at - silent_at) * hb_hz
        before = old.received["SET_ATTITUDE_TARGET"]
        for _ in range(10):
            await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
            await asyncio.sleep(0.01)
        await link.set_mode(FlightMode.LAND, timeout_s=2.0)  # acked and confirmed by the new one
        await _wait_for(lambda: new.received["SET_ATTITUDE_TARGET"] == 10, 1.0)
        assert old.received["SET_ATTITUDE_TARGET"] == before  # nothing to the old port
        assert [c[1] for c in new.commands] == [ml.MAV_CMD_DO_SET_MODE]
        assert not old.commands
        tel = await link.next_telemetry(timeout_s=1.0)  # the new address's telemetry is used
        assert tel.pos_enu_m == pytest.approx((2.0, 1.0, 3.0))
        assert link.heartbeat_age_s() < 0.5 and link.stats().repins == 1
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_a_spoofer_beside_the_live_autopilot_never_takes_the_pin(autopilot):
    port = free_port()
    real = autopilot(port)
    link = await _connect(port)
    try:
        spoofer = autopilot(port, hb_hz=20.0, armed=True, custom_mode=OFFBOARD)
        await asyncio.sleep(REPIN_SILENCE_S + 1.5)
        for _ in range(5):
            await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await asyncio.sleep(0.2)
        stats = link.stats()
        assert stats.repins == 0 and stats.pinned_address == text(real.address)
        assert stats.repin_parsed == 0  # the autopilot never fell silent: never even parsed
        assert 0.9 * spoofer.sent <= stats.rx_spoofed <= spoofer.sent
        assert spoofer.received["SET_ATTITUDE_TARGET"] == 0
        assert real.received["SET_ATTITUDE_TARGET"] == 5
        assert not link.is_armed()  # the spoofer's armed OFFBOARD heartbeats were not believed
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_two_claimants_after_the_autopilot_died_are_a_conflict_and_nothing_moves(
        autopilot):
    port = free_port()
    real = autopilot(port)
    link = await _connect(port)
    try:
        real.silence()
        one, two = autopilot(port), autopilot(port)
        await asyncio.sleep(REPIN_BOUND_S + 1.0)
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await asyncio.sleep(0.2)
        stats = link.stats()
        assert stats.repins == 0 and stats.pinned_address == text(real.address)
        assert stats.repin_conflicts >= 1
        assert one.received["SET_ATTITUDE_TARGET"] == two.received["SET_ATTITUDE_TARGET"] == 0
        assert real.received["SET_ATTITUDE_TARGET"] == 1  # still to the pinned address only
        two.silence()  # the rival stops: after the conflict window the other may take over
        await _wait_for(lambda: link.stats().repins == 1, 5.0 + REPIN_BOUND_S)
        assert link.stats().pinned_address == text(one.address)
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_a_signed_link_never_re_pins_to_unsigned_or_wrongly_signed_heartbeats(
        autopilot):
    port = free_port()
    real = autopilot(port, key=KEY)
    link = await _connect(port, signing=SigningConfig(KEY))
    try:
        assert link.stats().signed
        rejected = link.stats().rx_rejected
        real.silence()
        unsigned = autopilot(port)
        wrong = autopilot(port, key=bytes(32))
        await asyncio.sleep(REPIN_BOUND_S + 0.5)
        stats = link.stats()
        assert stats.repins == 0 and stats.pinned_address == text(real.address)
        assert stats.repin_parsed > 0  # looked at, and refused
        assert stats.rx_rejected > rejected
        assert stats.repin_conflicts == 0  # what does not verify claims nothing, not even a rival
        signed = autopilot(port, key=KEY)  # the autopilot itself, from another port
        await _wait_for(lambda: link.stats().repins == 1, REPIN_BOUND_S)
        assert link.stats().pinned_address == text(signed.address)
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await _wait_for(lambda: signed.received["SET_ATTITUDE_TARGET"] == 1, 1.0)
        assert unsigned.received["SET_ATTITUDE_TARGET"] == wrong.received[
            "SET_ATTITUDE_TARGET"] == 0
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_a_flood_during_the_silence_is_parsed_within_the_budget(autopilot):
    """Junk from another port, every datagram made to look like it carries the autopilot's
    HEARTBEAT (a broken CRC), flat out while the autopilot is silent: at most the per-address
    budget is parsed, and the autopilot that moved is still re-pinned."""
    port = free_port()
    real = autopilot(port)
    link = await _connect(port)
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rng = random.Random(23)
        hb = bytearray(_hb(ml.MAVLink(None)))
        junk = []
        for _ in range(64):
            frame = bytearray(hb)
            frame[-1] ^= 0xFF  # CRC broken: the scan passes it, the parser says BAD_DATA
            junk.append(bytes(frame) + rng.randbytes(rng.randrange(0, 1200)))
        silent_at = real.silence()
        sent, t_end = 0, silent_at + 2.5
        moved = None
        while time.monotonic() < t_end:
            for _ in range(20):
                flood.sendto(junk[sent % 64], ("127.0.0.1", port))
                sent += 1
            if moved is None and time.monotonic() > silent_at + 0.3:
                moved = autopilot(port)
            await asyncio.sleep(0.002)
        flooded_s = time.monotonic() - silent_at
        await _wait_for(lambda: link.stats().repins == 1, REPIN_BOUND_S)
        stats = link.stats()
        assert sent > 2000
        assert stats.pinned_address == text(moved.address)
        # the flooder's share: one second's burst plus its rate; the autopilot's beats besides
        assert stats.repin_parsed <= (REPIN_PARSE_PER_ADDRESS_HZ * (1.0 + flooded_s)
                                      + HB_HZ * flooded_s + 1)
        assert stats.rx_spoofed >= 0.3 * sent  # the rest the kernel dropped: a full buffer
    finally:
        flood.close()
        await link.close()


async def _hand_back_after_a_loss(link: Link, armed_by_us: bool = True) -> tuple[
        SessionResult, list[str], float]:
    opts = bundled_offboard(status_period_s=0.0).session
    result = SessionResult(reason=ExitReason.LINK_LOST)
    said: list[str] = []
    t0 = time.monotonic()
    await HandBack(link, opts, result, say=said.append).run(None, armed_by_us, 0.5)
    return result, said, time.monotonic() - t0


@pytest.mark.e2e
@pytest.mark.timeout(60)
@pytest.mark.parametrize(("back_as", "lands"), [
    ("moved", True),        # a router restart: still armed in OFFBOARD at a new port
    ("rebooted", False),    # a new boot: disarmed, its clock from 0
    ("failsafe", False),    # its offboard-loss failsafe already has it (AUTO.LOITER)
])
async def test_that_the_lost_link_hand_back_reaches_an_autopilot_that_only_moved(
        autopilot, back_as, lands):
    port = free_port()
    old = autopilot(port, armed=True, custom_mode=OFFBOARD)
    link = await _connect(port)
    try:
        await _wait_for(link.is_armed, 1.0)
        old.silence()
        await asyncio.sleep(0.3)
        state = {"moved": dict(armed=True, custom_mode=OFFBOARD, boot0=old.boot0),
                 "rebooted": dict(armed=False, custom_mode=HOLD, boot_s=0.5),
                 "failsafe": dict(armed=True, custom_mode=HOLD)}[back_as]
        new = autopilot(port, **state)
        await asyncio.sleep(0.2)  # the session detects the loss 0.5 s after the last sample
        result, said, took = await _hand_back_after_a_loss(link)
        assert link.stats().repins == 1 and link.stats().pinned_address == text(new.address)
        # the first LAND went once to the old address, unanswered
        assert [(c[1], c[2]) for c in old.commands] == [(ml.MAV_CMD_DO_SET_MODE, 0)]
        assert result.notes[0].startswith("hand-back to land failed")
        lands_at_new = [c for c in new.commands if c[1] == ml.MAV_CMD_DO_SET_MODE]
        if lands:
            assert result.handback_ok and new.custom_mode == LAND
            assert [(c[3], c[4]) for c in lands_at_new] == [(PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND)]
            assert "confirmed there" in result.notes[-1]
            assert any("handing back LAND there" in s for s in said)
        else:
            assert not result.handback_ok and not new.commands
            assert ("disarmed" if back_as == "rebooted" else "AUTO.LOITER") in result.notes[-1]
            assert new.custom_mode == HOLD
        assert took < 0.5 + REPIN_BOUND_S + 2.0
        assert not old.setpoint_times and not new.setpoint_times  # lost: nothing streamed
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_a_dead_link_hand_back_ends_without_waiting_for_a_repin(autopilot):
    port = free_port()
    old = autopilot(port, armed=True, custom_mode=OFFBOARD)
    link = await _connect(port)
    try:
        await _wait_for(link.is_armed, 1.0)
        silent_at = old.silence()
        await asyncio.sleep(0.5)
        result, _, took = await _hand_back_after_a_loss(link)
        ended = time.monotonic() - silent_at
        assert not result.handback_ok and link.stats().repins == 0
        # the unanswered request (0.5 s), then only until the silence could have re-pinned
        # (+1 s for a loaded machine's scheduling; waiting out a re-pin would take the hand-
        # back's REPIN_WAIT_S, 5 s)
        assert took < 0.5 + REPIN_SILENCE_S and ended < REPIN_SILENCE_S + 1.0
        assert not await link.wait_repinned(1.0)  # nobody else speaks: at once
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_a_live_link_says_no_repin_at_once(autopilot):
    port = free_port()
    autopilot(port)
    link = await _connect(port)
    try:
        t0 = time.monotonic()
        assert not await link.wait_repinned(5.0)
        assert time.monotonic() - t0 < 0.5  # at once, not the 5 s it may wait
    finally:
        await link.close()


@pytest.mark.e2e
@pytest.mark.timeout(60)
async def test_that_mavsdk_pins_nothing_and_follows_every_sender_spoofer_or_moved_autopilot(
        autopilot):
    """What docs/security.md says of the MAVSDK backend, measured: mavsdk_server sends to every
    address that has sent it MAVLink and takes the autopilot's messages from each. A spoofer
    beside the live autopilot gets our commands and its heartbeats are believed; once the
    autopilot is silent, the other address is followed without any evidence (as a moved
    autopilot would be). There is nothing to re-pin: repins is -1 ("not seen")."""
    pytest.importorskip("mavsdk")
    port = free_port()
    real = autopilot(port)
    link = await Link.connect(f"mavsdk+udpin://127.0.0.1:{port}", timeout_s=10.0)
    try:
        other = autopilot(port, armed=True, custom_mode=OFFBOARD)
        await _wait_for(lambda: other.received["HEARTBEAT"] >= 2, 3.0)  # ours, to it too
        await link.set_mode(FlightMode.LAND, timeout_s=3.0)
        for ap in (other, real):  # each of them got it (the first ack ended the wait)
            await _wait_for(lambda ap=ap: any(c[1] == ml.MAV_CMD_DO_SET_MODE
                                              for c in ap.commands), 1.0)
        real.silence()
        await _wait_for(link.is_armed, 3.0)  # the other address's "armed" heartbeats believed
        stats = link.stats()
        assert stats.repins == -1 and stats.pinned_address is None
        assert not await link.wait_repinned(1.0)
    finally:
        await link.close()
