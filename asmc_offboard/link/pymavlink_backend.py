"""pymavlink backend of `Link` (the default).

Wire protocol, as this driver speaks it:

* Transport from pymavlink's ``mavutil`` classes (udpin/udpout/tcp/tcpin/serial), with the
  parser replaced by a MAVLink 2 ``ardupilotmega`` one (a superset of ``common``; it also
  parses MAVLink 1) so no environment variable decides the protocol version.
* A daemon reader thread blocks in ``select`` on the transport and parses datagram by datagram;
  each datagram's messages, stamped with ``time.monotonic()``, go at once into a bounded queue
  (``RX_QUEUE_MAX``; beyond it they are dropped, ``rx_overflow``) that the asyncio loop drains
  (one ``call_soon_threadsafe`` wake-up per drain). All state lives in the loop's thread;
  sends happen there too.
* Receive path bounded against floods: once the autopilot's UDP address is pinned, datagrams
  from any other address are dropped before parsing (``rx_spoofed``), so they are never parsed,
  logged or handled; datagrams over ``MAX_DATAGRAM_BYTES`` are dropped unparsed (``rx_bad``);
  parser tables and the parameter-name table are bounded. The one exception is re-pinning
  (link/repin.py): while the pinned address is silent, datagrams from others that carry the
  autopilot's HEARTBEAT are parsed, within a budget, as evidence that it moved.
* Garbage (bytes that are not a valid MAVLink packet, CRC failures) arrives from the parser
  as ``BAD_DATA``: counted in ``LinkStats.rx_bad`` and dropped.
* UDP is read datagram by datagram with one parser per source address, so every message is
  known to come from one address and a sender's broken bytes never mix with another's. The
  autopilot's address is pinned at its first HEARTBEAT: afterwards datagrams from any other
  address are dropped unparsed (``rx_spoofed``), and setpoints go to that address only
  (pymavlink's udpin would otherwise send to everyone who ever wrote to the port). An autopilot
  that comes back from another address is re-pinned to when the evidence says it moved: the
  pinned address silent, its heartbeats (signed, on a signed link) from one new address only
  (link/repin.py, ``repins``, ``repin_conflicts``). On tcpin the client's host is pinned the
  same way (never re-pinned); tcp and serial have one peer, the connection itself.
* With a `SigningConfig` every outgoing packet is signed and every incoming one is checked by
  `link.signing.SignatureVerifier` before anything else looks at it; unsigned, wrongly signed
  and replayed packets are dropped (``rx_rejected``). Without one, a signed HEARTBEAT from the
  vehicle sets ``vehicle_signs`` (the autopilot will ignore us: `fly` refuses to go on).
* Position and attitude pass the plausibility gate of `TelemetryAssembler` (link/plausibility.py).
* The vehicle is the first HEARTBEAT from component 1 (MAV_COMP_ID_AUTOPILOT1) whose
  ``autopilot`` is PX4 or ArduPilot and whose ``type`` is not a GCS / onboard controller /
  gimbal / ADS-B; only its system's messages are used afterwards.
* Companion HEARTBEAT: 1 Hz, MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, component
  191, system id = the vehicle's, only while healthy.
* COMMAND_LONG is re-sent every ``COMMAND_RESEND_S`` with a rising ``confirmation`` until
  an ack or the timeout; an ack with result IN_PROGRESS keeps waiting; later duplicate acks
  (PX4 sends two per DO_SET_MODE) find no waiter and are counted in ``duplicate_acks``.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard import frames
from asmc_offboard.errors import LinkTimeout
from asmc_offboard.link.base import (
    COMPANION_COMPONENT_ID,
    COMPANION_HEARTBEAT_PERIOD_S,
    DEFAULT_COMMAND_TIMEOUT_S,
    MOTOR_COUNT,
    CommandAck,
    autopilot_mismatch,
    check_finite,
    check_thrust_norm,
)
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.link.params import param_id_str
from asmc_offboard.link.plausibility import PlausibilityLimits
from asmc_offboard.link.pymavlink_transport import (
    open_transport,
    param_value_bytes,
    reset_tcpin,
)
from asmc_offboard.link.repin import (
    REPIN_LISTEN_AFTER_S,
    REPIN_SILENCE_S,
    ParseBudget,
    RepinTracker,
    carries_heartbeat,
)
from asmc_offboard.link.sequence import SequenceTracker
from asmc_offboard.link.shared import BackendBase, address_text
from asmc_offboard.link.signing import (
    TIMESTAMP_SAVE_PERIOD_S,
    SignatureVerifier,
    SigningConfig,
    SigningError,
    Verdict,
    is_signed,
    load_timestamp,
    save_timestamp,
    start_timestamp,
    timestamp_from_unix,
)
from asmc_offboard.link.tlog import TlogWriter
from asmc_offboard.link.wire import (
    ATTITUDE_TYPE_MASK,
    COMMAND_RESEND_S,
    NOT_A_VEHICLE_TYPES,
    RATES_TYPE_MASK,
    position_target_ned,
    result_name,
)

_log = logging.getLogger(__name__)

# MAVLink 2's largest packet is 280 bytes; autopilots put several in one datagram (PX4 fills
# up to its MTU). Anything larger is not MAVLink traffic: dropped unparsed (rx_bad).
MAX_DATAGRAM_BYTES = 4096
RX_QUEUE_MAX = 4096  # messages parsed but not yet handled: beyond this, dropped (rx_overflow)
MAX_PARAM_NAMES = 4096  # parameter types remembered (a vehicle has ~1,000 parameters)


class PymavlinkLink(BackendBase):
    """`Link` over a pymavlink transport. Create with `open_link` / `Link.connect`."""

    vehicle_signs = False  # `Link.vehicle_signs`; set on the instance by the receive path
    supports_signing_setup = True  # `Link.supports_signing_setup`: send_setup_signing works

    def __init__(
        self,
        url: str,
        conn: Any,
        loop: asyncio.AbstractEventLoop,
        tlog: TlogWriter | None,
        healthy: bool,
        source_system: int | None,
        signing: SigningConfig | None = None,
        plausibility: PlausibilityLimits | None = None,
    ) -> None:
        self.url = url
        self._conn = conn
        self._loop = loop
        self._tlog = tlog
        self._healthy = bool(healthy)
        self._fixed_source_system = source_system
        self.autopilot = AutopilotKind.PX4
        self.target_system = 0
        self.target_component = 0
        self._detected: asyncio.Future[None] = loop.create_future()
        self._expected: AutopilotKind | None = None
        self._init_shared(plausibility)
        self._ack_waiters: dict[int, asyncio.Future[CommandAck]] = {}
        self.duplicate_acks = 0
        self.reader_errors = 0
        self.transport_eof = False
        self._rx_bad = 0
        self._rx_spoofed = 0
        self._rx_overflow = 0  # parsed messages dropped because the loop fell behind
        self.io_errors: deque[str] = deque(maxlen=20)  # tlog, timestamp file, close: newest
        self._io_error_count = 0
        self._rxq: deque[tuple[Any, float, Any, bool]] = deque()
        self._rxq_lock = threading.Lock()
        self._wake_pending = False
        self.vehicle_signs = False  # a signed HEARTBEAT came from the vehicle
        self._pinned: Any = None  # the autopilot's UDP address, from its first HEARTBEAT
        # re-pinning (link/repin.py): the pinned address's last datagram (reader thread), the
        # last datagram from another address while it was silent (reader), the evidence (loop)
        self._pinned_rx_s = -math.inf
        self._other_heard_s = -math.inf
        self._repin = RepinTracker()
        self._repin_budget = ParseBudget()
        self._repin_parsed = 0  # datagrams from other addresses parsed as re-pin evidence
        self._last_repin_s = -math.inf
        self._is_udp = isinstance(conn, mavutil.mavudp)
        self._is_tcpin = isinstance(conn, mavutil.mavtcpin)
        self._rx_parsers: dict[Any, Any] = {}  # source address (None off UDP) -> parser
        self._signing: SigningConfig | None = None
        self._verifier: SignatureVerifier | None = None
        self._timestamp_saved_at = time.monotonic()
        self._seq = SequenceTracker()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._hb_task: asyncio.Task[None] | None = None
        self._closed = False
        self._install_parser(source_system if source_system is not None else 1)
        if signing is not None:
            self.start_signing(signing)

    def _install_parser(self, source_system: int) -> None:
        mav = mavlink2.MAVLink(
            self._conn, srcSystem=source_system, srcComponent=COMPANION_COMPONENT_ID
        )
        mav.robust_parsing = True
        self._conn.mav = mav
        self._conn.first_byte = False  # no auto-switch of pymavlink's global dialect
        self._conn.WIRE_PROTOCOL_VERSION = "2.0"
        if self._tlog is not None:
            mav.set_send_callback(self._log_tx)
        # mavtcp prints and spins on EOF; record it instead and let the reader back off.
        self._conn.handle_eof = self._on_transport_eof
        self._conn.handle_disconnect = self._on_transport_eof

    def _on_transport_eof(self) -> None:
        self.transport_eof = True

    def _log_tx(self, msg: Any) -> None:
        if self._tlog is not None:
            self._tlog.write(msg.get_msgbuf())

    def _new_rx_parser(self) -> Any:
        # Receive-only: no key, so pymavlink parses signed packets without checking them
        # (the verifier does that, see the module docstring).
        mav = mavlink2.MAVLink(None)
        mav.robust_parsing = True
        return mav

    def _parser_for(self, addr: Any) -> Any:
        parser = self._rx_parsers.get(addr)
        if parser is None:
            if len(self._rx_parsers) >= 64:  # a flood of senders: keep only the autopilot's
                pinned = self._rx_parsers.get(self._pinned)
                self._rx_parsers = {} if pinned is None else {self._pinned: pinned}
            parser = self._rx_parsers[addr] = self._new_rx_parser()
        return parser

    # --- signing ------------------------------------------------------------------------------
    def start_signing(self, config: SigningConfig) -> None:
        """Sign from now on, and accept only correctly signed packets (see link/signing.py)."""
        persisted = load_timestamp(config.timestamp_file) if config.timestamp_file else 0
        signing = self._conn.mav.signing
        signing.secret_key = config.key
        signing.link_id = config.link_id
        signing.timestamp = start_timestamp(persisted, time.time())
        signing.sign_outgoing = True
        signing.allow_unsigned_callback = None
        self._verifier = SignatureVerifier(config.key, signing.timestamp)
        self._signing = config
        self._save_timestamp()

    @property
    def signing(self) -> SigningConfig | None:
        return self._signing

    def send_setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        """SETUP_SIGNING to the vehicle (there is no ack: confirm by its signed traffic)."""
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
        self._conn.mav.setup_signing_send(self.target_system, self.target_component,
                                          list(key), int(initial_timestamp))
        self._tx += 1

    def verified_messages(self) -> int:
        """Packets that passed the signature check so far (0 without signing)."""
        return self._verifier.counts[Verdict.OK] if self._verifier is not None else 0

    def _io_error(self, what: str) -> None:
        """Record a file error: reported (LinkStats.io_errors, the log), never raised into a
        send, the receive path or the companion heartbeat."""
        self._io_error_count += 1
        self.io_errors.append(what)
        _log.error("%s", what)

    def _save_timestamp(self) -> None:
        cfg = self._signing
        self._timestamp_saved_at = time.monotonic()
        if cfg is not None and cfg.timestamp_file is not None:
            try:
                save_timestamp(cfg.timestamp_file, self._conn.mav.signing.timestamp)
            except SigningError as exc:  # the link goes on; the next save tries again
                self._io_error(str(exc))

    def _advance_timestamp(self) -> None:
        """Keep our signing clock at or above the wall clock and above what the vehicle uses."""
        if self._verifier is None:
            return
        signing = self._conn.mav.signing
        signing.timestamp = max(signing.timestamp, timestamp_from_unix(time.time()),
                                self._verifier.newest_timestamp + 1)
        self._verifier.own_timestamp = signing.timestamp
        if time.monotonic() - self._timestamp_saved_at >= TIMESTAMP_SAVE_PERIOD_S:
            self._save_timestamp()

    # --- lifecycle ----------------------------------------------------------------------------
    def start(self, expected: AutopilotKind | None, target_system: int | None = None,
              target_component: int | None = None) -> None:
        """Start reading; the vehicle is the first autopilot HEARTBEAT from component 1 (or
        ``target_component``) and, with ``target_system``, from that system only: other
        vehicles on the same link are ignored (``--target-system``, as MAVProxy offers)."""
        self._expected = expected
        self._want = (target_system, target_component)
        self._others: set[tuple[int, int]] = set()  # autopilots passed over for _want
        self._thread = threading.Thread(
            target=self._reader, name=f"mavlink-rx {self.url}", daemon=True
        )
        self._thread.start()
        self._hb_task = self._loop.create_task(self._heartbeat_loop())

    async def wait_detected(self, timeout_s: float) -> None:
        try:
            await asyncio.wait_for(asyncio.shield(self._detected), timeout_s)
        except TimeoutError:
            rejected = self._verifier.rejected if self._verifier is not None else 0
            hint = (f"; {rejected} packets failed the signature check: is the key the one "
                    "installed on the autopilot (asmc-offboard signing setup)?"
                    if rejected else "")
            system, component = self._want
            if system is not None or component is not None:
                seen = ", ".join(f"{s}/{c}" for s, c in sorted(self._others)) or "none"
                hint += (f"; asked for system {system if system is not None else 'any'} "
                         f"component {component or 1}, other autopilots seen (system/"
                         f"component): {seen}")
            raise LinkTimeout(
                f"no autopilot HEARTBEAT on {self.url} within {timeout_s:.1f} s "
                f"({self._rx} messages, {self._rx_bad} bad packets received{hint})"
            ) from None

    async def close(self) -> None:
        """Stop everything and close everything; each failure is recorded in `io_errors`
        (and logged), none stops the rest from closing, none is raised."""
        if self._closed:
            return
        self._closed = True
        if self._hb_task is not None:
            self._hb_task.cancel()
            try:
                await self._hb_task
            except asyncio.CancelledError:
                pass
            except Exception as exc:  # noqa: BLE001 - reported, and the rest still closes
                self._io_error(f"companion heartbeat of {self.url} had failed: {exc!r}")
        self._stop.set()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 1.0)
        closed = LinkTimeout(f"link {self.url} closed")
        for fut in [*self._ack_waiters.values(), *self._param_waiters.values()]:
            if not fut.done():
                fut.set_exception(closed)
        try:
            self._conn.close()
        except OSError as exc:
            self._io_error(f"closing {self.url}: {exc}")
        if self._signing is not None:
            try:
                self._advance_timestamp()
            except SigningError as exc:
                self._io_error(str(exc))
            self._save_timestamp()
        if self._tlog is not None:
            errors = self._tlog.errors
            self._tlog.close()
            if self._tlog.errors > errors or errors:
                self._io_error(f"tlog: {self._tlog.errors} write errors, "
                               f"{self._tlog.packets_dropped} packets not recorded "
                               f"(last: {self._tlog.last_error})")

    # --- receive path -------------------------------------------------------------------------
    def _read_available(self) -> int:
        """Read what is readable now; hand each datagram's messages to the loop at once.
        Returns the bytes read."""
        conn = self._conn
        nbytes = 0
        if self._is_udp:
            for _ in range(256):
                try:
                    data, addr = conn.port.recvfrom(65535)
                except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                    break  # nothing more, or an ICMP reply to an earlier send
                nbytes += len(data)
                now = time.monotonic()
                pinned = self._pinned
                if pinned is not None and addr != pinned:
                    self._rx_spoofed += 1  # not the autopilot: never parsed, never logged ...
                    if self._repin_evidence(addr, data, now):  # ... unless it may have moved
                        self._repin_parsed += 1
                        self._enqueue(self._parse(addr, data), now, addr, candidate=True)
                    continue
                if pinned is not None:
                    self._pinned_rx_s = now
                if len(data) > MAX_DATAGRAM_BYTES:
                    self._rx_bad += 1
                    continue
                self._enqueue(self._parse(addr, data), now, addr)
            return nbytes
        for _ in range(64):
            data = conn.recv(4096)  # tcp, tcpin and serial: one peer, non-blocking
            if not data:
                break
            if isinstance(data, str):
                data = data.encode("latin-1")
            nbytes += len(data)
            peer = self._tcpin_peer()
            self._enqueue(self._parse(peer, data), time.monotonic(), peer)
        return nbytes

    def _repin_evidence(self, addr: Any, data: bytes, now: float) -> bool:
        """Reader thread: parse this datagram from an address that is not pinned, as evidence
        that the autopilot moved there (link/repin.py)? Only while the pinned address is silent,
        only if it carries the autopilot's HEARTBEAT, only within the parse budget."""
        if now - self._pinned_rx_s < REPIN_LISTEN_AFTER_S:
            return False  # the pinned autopilot is alive: this is someone else
        self._other_heard_s = now
        return (len(data) <= MAX_DATAGRAM_BYTES
                and carries_heartbeat(data, self.target_system, self.target_component)
                and self._repin_budget.admit(addr, now))

    def _enqueue(self, msgs: list[Any], rx_s: float, addr: Any, candidate: bool = False) -> None:
        """Reader thread: queue the messages (bounded) and wake the loop if it is not woken.
        ``candidate``: from an address that is not pinned, parsed as re-pin evidence."""
        if not msgs:
            return
        with self._rxq_lock:
            room = RX_QUEUE_MAX - len(self._rxq)
            if room < len(msgs):
                self._rx_overflow += len(msgs) - max(room, 0)
                msgs = msgs[:max(room, 0)]
            self._rxq.extend((m, rx_s, addr, candidate) for m in msgs)
            wake = not self._wake_pending
            self._wake_pending = True
        if wake:
            try:
                self._loop.call_soon_threadsafe(self._drain_rx)
            except RuntimeError:  # loop closed: the link is gone
                self._stop.set()

    def _drain_rx(self) -> None:
        with self._rxq_lock:
            batch = list(self._rxq)
            self._rxq.clear()
            self._wake_pending = False
        self._dispatch(batch)

    def _tcpin_peer(self) -> Any:
        """tcpin: the connected client's host (a reconnecting autopilot keeps its host, not its
        port); None for tcp and serial, whose one peer is the connection itself."""
        port = getattr(self._conn, "port", None) if self._is_tcpin else None
        if port is None:
            return None
        try:
            return port.getpeername()[0]
        except OSError:
            return None

    def _parse(self, addr: Any, data: bytes) -> list[Any]:
        try:
            return self._parser_for(addr).parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink may raise anything on garbage
            self._rx_parsers.pop(addr, None)
            self.reader_errors += 1
            return []

    def _reader(self) -> None:
        conn = self._conn
        idle_readable = 0  # select() said readable but no byte came: EOF or a dead peer
        while not self._stop.is_set():
            try:
                nbytes = self._read_available()
                if nbytes:
                    idle_readable = 0
                elif conn.select(0.05):
                    idle_readable += 1
                    if idle_readable > 8 or self.transport_eof:
                        reset_tcpin(conn)
                        time.sleep(0.05)
            except Exception:  # noqa: BLE001 - a transport hiccup must not kill the reader
                self.reader_errors += 1
                time.sleep(0.05)

    def _dispatch(self, batch: list[tuple[Any, float, Any, bool]]) -> None:
        for msg, rx_s, addr, candidate in batch:
            mtype = msg.get_type()
            if candidate and addr != self._pinned:
                if not self._on_candidate(msg, mtype, rx_s, addr):
                    continue  # evidence only: not the autopilot's (yet)
                self._deliver(msg, mtype, rx_s, addr)  # re-pinned: its first message
                continue
            if mtype == "BAD_DATA":
                self._rx_bad += 1
                continue
            src = msg.get_srcSystem()
            if self._verifier is not None:
                if self._verifier.verify(msg.get_msgbuf(), src, msg.get_srcComponent()) \
                        is not Verdict.OK:
                    continue  # counted by the verifier
                signing = self._conn.mav.signing  # never sign below what the vehicle uses
                signing.timestamp = max(signing.timestamp, self._verifier.newest_timestamp + 1)
            elif mtype == "HEARTBEAT" and src == self.target_system and \
                    is_signed(msg.get_msgbuf()):
                self.vehicle_signs = True
            if self._pinned is not None and addr != self._pinned and src == self.target_system:
                self._rx_spoofed += 1  # the autopilot's ids from somewhere else
                continue
            self._deliver(msg, mtype, rx_s, addr)

    def _deliver(self, msg: Any, mtype: str, rx_s: float, addr: Any) -> None:
        """A message that passed the checks: count, log and handle it."""
        self._count_rx(rx_s)
        self._seq.observe(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
        if self._tlog is not None:  # stamped with its arrival, as the gate judged it
            self._tlog.write(msg.get_msgbuf(), time.time() - (time.monotonic() - rx_s))
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg, rx_s, addr)
            return
        if not self._detected.done() or msg.get_srcSystem() != self.target_system:
            return
        handler = self._HANDLERS.get(mtype)
        if handler is not None:
            try:
                handler(self, msg, rx_s)
            except (ValueError, TypeError, OverflowError):
                # well-framed but meaningless (NaN pose, zero quaternion): drop and count
                self._rx_bad += 1

    def _on_heartbeat(self, msg: Any, rx_s: float, addr: Any = None) -> None:
        if not self._detected.done():
            kind = AutopilotKind.from_heartbeat_autopilot(msg.autopilot)
            want_system, want_component = self._want
            if (
                kind is None
                or msg.type in NOT_A_VEHICLE_TYPES
                or msg.get_srcComponent() != (want_component or mavlink2.MAV_COMP_ID_AUTOPILOT1)
            ):
                return  # a GCS, another companion, or a camera/gimbal of the vehicle
            if want_system is not None and msg.get_srcSystem() != want_system:
                self._others.add((msg.get_srcSystem(), msg.get_srcComponent()))
                return  # another vehicle on the same link
            mismatch = autopilot_mismatch(self._expected, kind, self.url)
            if mismatch is not None:
                self._detected.set_exception(mismatch)
                return
            self.autopilot = kind
            self._tel.autopilot = kind
            self.target_system = msg.get_srcSystem()
            self.target_component = msg.get_srcComponent()
            if self._fixed_source_system is None:
                self._conn.mav.srcSystem = self.target_system
            if self._is_udp and addr is not None:
                self._pin(addr)
            elif self._is_tcpin and addr is not None:
                self._pinned = addr  # a later client from another host cannot take over
            self.vehicle_signs = self.vehicle_signs or (
                self._verifier is None and is_signed(msg.get_msgbuf()))
            self._detected.set_result(None)
        if (msg.get_srcSystem(), msg.get_srcComponent()) == (
            self.target_system,
            self.target_component,
        ):
            self._tel.on_heartbeat(msg.base_mode, msg.custom_mode, rx_s)

    def _pin(self, addr: Any) -> None:
        """Talk to, and believe, only this address from now on (UDP)."""
        # first: the reader must never see the new address pinned and already "silent"
        self._pinned_rx_s = max(self._pinned_rx_s, time.monotonic())
        self._pinned = addr
        conn = self._conn
        if conn.udp_server:
            conn.clients = {addr}
            conn.clients_last_alive = {addr: time.time()}

    def _on_candidate(self, msg: Any, mtype: str, rx_s: float, addr: Any) -> bool:
        """A message parsed from a datagram of an address that is not pinned (its pinned peer
        silent, see `_repin_evidence`): evidence for or against re-pinning (link/repin.py).
        True: ``addr`` is pinned from now on, and this message is its first."""
        silent_since = self._pinned_rx_s
        if mtype == "BAD_DATA":
            self._repin.broken(addr, silent_since)  # not a run of well-formed frames
            return False
        if msg.get_srcSystem() != self.target_system:
            return False  # another system in the same datagram (a router forwards a GCS too)
        if self._verifier is not None:
            # a signed link never re-pins to unsigned traffic: what does not verify is no
            # evidence (counted by the verifier in rx_rejected)
            if self._verifier.verify(msg.get_msgbuf(), msg.get_srcSystem(),
                                     msg.get_srcComponent()) is not Verdict.OK:
                return False
            signing = self._conn.mav.signing  # never sign below what the vehicle uses
            signing.timestamp = max(signing.timestamp, self._verifier.newest_timestamp + 1)
        heartbeat = mtype == "HEARTBEAT" and self._is_the_autopilot(msg)
        if self._repin.claim(addr, rx_s, silent_since, heartbeat):
            self._repin_to(addr, rx_s)
            return True
        rivals = self._repin.rivals(addr, rx_s) if heartbeat else []
        if rivals and not self._repin.conflict_reported:
            self._repin.conflict_reported = True
            _log.warning(
                "%s: the pinned autopilot address %s is silent and %d addresses claim to be it "
                "(%s): not re-pinning to any of them",
                self.url, address_text(self._pinned), len(rivals) + 1,
                ", ".join(str(address_text(a)) for a in [addr, *rivals]))
        return False

    def _is_the_autopilot(self, msg: Any) -> bool:
        """A HEARTBEAT with the detected autopilot's ids, kind and a vehicle type."""
        return ((msg.get_srcSystem(), msg.get_srcComponent())
                == (self.target_system, self.target_component)
                and AutopilotKind.from_heartbeat_autopilot(msg.autopilot) is self.autopilot
                and msg.type not in NOT_A_VEHICLE_TYPES)

    def _repin_to(self, addr: Any, rx_s: float) -> None:
        old = self._pinned
        silent_s = rx_s - self._pinned_rx_s
        self._repin.repinned(address_text(old), address_text(addr))
        self._last_repin_s = rx_s
        self._pin(addr)
        _log.warning(
            "%s: the autopilot now sends from %s (its pinned address %s silent for %.1f s, "
            "no other claimant): re-pinned, setpoints and commands go there",
            self.url, address_text(addr), address_text(old), silent_s)

    @property
    def pinned_address(self) -> Any:
        return self._pinned

    async def wait_repinned(self, timeout_s: float,
                            since_monotonic_s: float = -math.inf) -> bool:
        """True once the pinned UDP address has been re-learned at or after
        ``since_monotonic_s`` (link/repin.py); waits up to ``timeout_s`` while that can still
        happen: the pinned address is silent and either it has not been silent for
        ``REPIN_SILENCE_S`` yet or another address has sent something during the silence.
        False at once when the pinned address is alive, or on a link that pins nothing."""
        deadline = time.monotonic() + float(timeout_s)
        while True:
            if self._repin.repins and self._last_repin_s >= since_monotonic_s:
                return True
            now = time.monotonic()
            silence = now - self._pinned_rx_s
            if not self._is_udp or self._pinned is None or silence < REPIN_LISTEN_AFTER_S:
                return False
            if silence >= REPIN_SILENCE_S and self._other_heard_s <= self._pinned_rx_s:
                return False  # nobody else speaks: a dead link, not a moved autopilot
            if now >= deadline:
                return False
            await asyncio.sleep(0.05)

    def _on_local_position(self, msg: Any, rx_s: float) -> None:
        self._tel.on_local_position_ned(
            msg.time_boot_ms, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz), rx_s
        )

    def _on_attitude_quaternion(self, msg: Any, rx_s: float) -> None:
        self._tel.on_attitude_quaternion(
            msg.time_boot_ms,
            (msg.q1, msg.q2, msg.q3, msg.q4),
            (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
            rx_s,
        )

    def _on_attitude(self, msg: Any, rx_s: float) -> None:
        self._tel.on_attitude_euler(
            msg.time_boot_ms,
            (msg.roll, msg.pitch, msg.yaw),
            (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
            rx_s,
        )

    def _on_extended_sys_state(self, msg: Any, rx_s: float) -> None:
        self._tel.on_landed_state(msg.landed_state)

    def _on_servo_output_raw(self, msg: Any, rx_s: float) -> None:
        if msg.get_srcComponent() != self.target_component or getattr(msg, "port", 0) != 0:
            return  # the autopilot's main outputs only (port 0: servo1..8)
        self._tel.on_servo_output_raw(
            tuple(getattr(msg, f"servo{i}_raw") for i in range(1, MOTOR_COUNT + 1)), rx_s)

    def _on_odometry(self, msg: Any, rx_s: float) -> None:
        # the autopilot's own estimate only: a visual-odometry companion sends ODOMETRY with
        # the vehicle's system id from its own component, and its counter is not the EKF's
        if msg.get_srcComponent() != self.target_component:
            return
        # reset_counter is a MAVLink 2 extension: absent (None) from a MAVLink 1 sender
        self._tel.on_estimator_reset_counter(getattr(msg, "reset_counter", None),
                                             msg.time_usec / 1e6)

    def _on_command_ack(self, msg: Any, rx_s: float) -> None:
        if getattr(msg, "target_system", 0) not in (0, self._conn.mav.srcSystem):
            return
        fut = self._ack_waiters.get(msg.command)
        if fut is None or fut.done():
            self.duplicate_acks += 1
            return
        fut.set_result(CommandAck(msg.command, msg.result, result_name(msg.result)))

    def _on_param_value(self, msg: Any, rx_s: float) -> None:
        name = param_id_str(msg.param_id)
        if name not in self._param_types and len(self._param_types) >= MAX_PARAM_NAMES and \
                name not in self._param_waiters:
            return  # a flood of invented names must not grow the table without bound
        self._on_param_bytes(name, param_value_bytes(msg), msg.param_type)

    def _on_statustext(self, msg: Any, rx_s: float) -> None:
        self._tel.on_statustext(int(msg.severity), param_id_str(msg.text), rx_s)

    _HANDLERS: ClassVar[dict[str, Callable[..., None]]] = {
        "LOCAL_POSITION_NED": _on_local_position,
        "ATTITUDE_QUATERNION": _on_attitude_quaternion,
        "ATTITUDE": _on_attitude,
        "EXTENDED_SYS_STATE": _on_extended_sys_state,
        "ODOMETRY": _on_odometry,
        "SERVO_OUTPUT_RAW": _on_servo_output_raw,
        "COMMAND_ACK": _on_command_ack,
        "PARAM_VALUE": _on_param_value,
        "STATUSTEXT": _on_statustext,
    }

    # --- companion heartbeat --------------------------------------------------------------------
    async def _heartbeat_loop(self) -> None:
        # One beat at once (reaches udpout/tcp peers), one as soon as the vehicle is detected
        # (a udpin link only knows where to send from then on), then every period.
        wake = asyncio.ensure_future(asyncio.shield(self._detected))
        try:
            while True:
                self._advance_timestamp()
                if self._healthy:
                    self._conn.mav.heartbeat_send(
                        mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                        mavlink2.MAV_AUTOPILOT_INVALID,
                        0,
                        0,
                        mavlink2.MAV_STATE_ACTIVE,
                    )
                    self._tx += 1
                if not wake.done():
                    await asyncio.wait({wake}, timeout=COMPANION_HEARTBEAT_PERIOD_S)
                else:
                    await asyncio.sleep(COMPANION_HEARTBEAT_PERIOD_S)
        finally:
            wake.cancel()

    def set_healthy(self, healthy: bool) -> None:
        self._healthy = bool(healthy)

    # --- telemetry ----------------------------------------------------------------------------
    def _backend_counters(self) -> dict[str, Any]:
        return {
            "rx_bad": self._rx_bad,
            "rx_lost": self._seq.lost,
            "rx_rejected": self._verifier.rejected if self._verifier is not None else 0,
            "rx_spoofed": self._rx_spoofed,
            "signed": self._signing is not None,
            "rx_overflow": self._rx_overflow,
            "io_errors": self._io_error_count + (self._tlog.errors if self._tlog else 0),
            "rx_interleaved": self._seq.interleaved,
            "pinned_address": address_text(self._pinned),
            "repins": self._repin.repins,
            "repin_conflicts": self._repin.conflicts,
            "repin_parsed": self._repin_parsed,
            "repin_history": tuple(self._repin.history),
        }

    # --- commands -----------------------------------------------------------------------------
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
    ) -> CommandAck:
        p = self._command_params(params)
        self._guard_command(f"command {command}")
        previous = self._ack_waiters.get(command)
        if previous is not None and not previous.done():
            raise RuntimeError(f"command {command} is already waiting for its ack")
        deadline = time.monotonic() + float(timeout_s)
        confirmation = 0
        try:
            while True:
                self._guard_command(f"command {command}")  # no re-send after a takeover
                fut = self._loop.create_future()
                self._ack_waiters[command] = fut
                self._conn.mav.command_long_send(
                    self.target_system, self.target_component, command, confirmation, *p
                )
                self._tx += 1
                resend_at = time.monotonic() + COMMAND_RESEND_S
                ack = await self._await_ack(fut, min(resend_at, deadline))
                while ack is not None and ack.result == mavlink2.MAV_RESULT_IN_PROGRESS:
                    fut = self._loop.create_future()
                    self._ack_waiters[command] = fut
                    ack = await self._await_ack(fut, deadline)
                if ack is not None:
                    break
                if time.monotonic() >= deadline:
                    raise LinkTimeout(
                        f"no COMMAND_ACK for command {command} within "
                        f"{timeout_s:.2f} s ({confirmation + 1} sends)"
                    )
                confirmation = min(confirmation + 1, 255)
        finally:
            self._ack_waiters.pop(command, None)
        return self._accepted(ack)

    async def _await_ack(
        self, fut: asyncio.Future[CommandAck], until_s: float
    ) -> CommandAck | None:
        try:
            return await asyncio.wait_for(fut, max(0.0, until_s - time.monotonic()))
        except TimeoutError:
            return None

    # --- parameters (the protocol is BackendBase's) --------------------------------------------
    async def _send_param_request(self, name: str) -> None:
        self._conn.mav.param_request_read_send(
            self.target_system, self.target_component, name.encode("ascii"), -1
        )
        self._tx += 1

    async def _send_param_set(self, name: str, wire_value: float, param_type: int) -> None:
        self._conn.mav.param_set_send(
            self.target_system, self.target_component, name.encode("ascii"), wire_value,
            param_type,
        )
        self._tx += 1

    # --- setpoints ----------------------------------------------------------------------------
    def _time_boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000.0) & 0xFFFFFFFF

    async def send_attitude_target(self, q_enu_flu: Sequence[float], thrust_norm: float) -> None:
        q = check_finite(q_enu_flu, 4, "q_enu_flu (w, x, y, z)")
        thrust = check_thrust_norm(thrust_norm)
        if self._withhold_setpoint():
            return
        q_ned = frames.quat_enu_flu_to_ned_frd(q)
        self._conn.mav.set_attitude_target_send(
            self._time_boot_ms(),
            self.target_system,
            self.target_component,
            ATTITUDE_TYPE_MASK,
            [float(v) for v in q_ned],
            0.0,
            0.0,
            0.0,
            thrust,
        )
        self._tx += 1

    async def send_rates_target(self, rates_flu_rad_s: Sequence[float], thrust_norm: float) -> None:
        p, q, r = check_finite(rates_flu_rad_s, 3, "rates_flu_rad_s")
        thrust = check_thrust_norm(thrust_norm)
        if self._withhold_setpoint():
            return
        self._conn.mav.set_attitude_target_send(
            self._time_boot_ms(),
            self.target_system,
            self.target_component,
            RATES_TYPE_MASK,
            [1.0, 0.0, 0.0, 0.0],
            *(float(v) for v in frames.rates_flu_to_frd_rad_s((p, q, r))),
            thrust,
        )
        self._tx += 1

    def position_target_refusal(self) -> str | None:
        return None

    async def send_position_target(self, pos_enu_m: Sequence[float],
                                   vel_enu_m_s: Sequence[float],
                                   acc_enu_m_s2: Sequence[float], yaw_rad: float) -> None:
        t = position_target_ned(pos_enu_m, vel_enu_m_s, acc_enu_m_s2, yaw_rad)
        if self._withhold_setpoint():
            return
        self._conn.mav.set_position_target_local_ned_send(
            self._time_boot_ms(), self.target_system, self.target_component,
            t.coordinate_frame, t.type_mask, *t.pos_ned_m, *t.vel_ned_m_s, *t.acc_ned_m_s2,
            t.yaw_ned_rad, 0.0)
        self._tx += 1


async def open_link(
    url: str,
    *,
    timeout_s: float,
    autopilot: AutopilotKind | None,
    tlog_path: str | None,
    healthy: bool,
    source_system: int | None = None,
    signing: SigningConfig | None = None,
    plausibility: PlausibilityLimits | None = None,
    target_system: int | None = None,
    target_component: int | None = None,
) -> PymavlinkLink:
    """Open the transport, start the reader and the companion heartbeat, detect the vehicle."""
    loop = asyncio.get_running_loop()
    deadline = time.monotonic() + timeout_s
    try:
        conn = await asyncio.wait_for(
            asyncio.to_thread(open_transport, url, timeout_s), timeout_s + 1.0
        )
    except TimeoutError:
        raise LinkTimeout(f"could not open {url} within {timeout_s:.1f} s") from None
    except OSError as exc:
        raise LinkTimeout(f"could not open {url}: {exc}") from exc
    tlog = TlogWriter(tlog_path).open() if tlog_path else None
    link = PymavlinkLink(url, conn, loop, tlog, healthy, source_system, signing, plausibility)
    link.start(autopilot, target_system, target_component)
    try:
        await link.wait_detected(max(0.01, deadline - time.monotonic()))
    except BaseException:
        await link.close()
        raise
    return link
