"""MAVLink I/O of the mock vehicle: one `VehicleLink` per pymavlink connection string.

The socket comes from ``pymavlink.mavutil.mavlink_connection`` (``udpout:127.0.0.1:14540`` as PX4
SITL's offboard link does, ``udpin:...``, ``tcpin:127.0.0.1:5760`` as ArduPilot SITL does,
``tcp:...`` to dial out), or a serial device from ``mavutil.mavserial`` (``/dev/ttyACM0,921600``,
``/dev/pts/3,57600``: a pty of `sitl_mock.pty_relay`; a serial link is a byte stream like TCP and
always has a peer). Parsing and encoding use a MAVLink 2 `MAVLink` object of the
``ardupilotmega`` dialect (a superset of ``common``) in robust mode, so nothing on the wire can
raise out of `VehicleLink.poll`:

* bytes that are not a MAVLink frame, frames with a bad CRC or length, unknown message ids,
  frames that fail signature checks and datagrams that end inside a frame are *dropped and
  counted* in `LinkCounters`;
* messages addressed to another system or component (``target_system`` / ``target_component``
  neither ours nor 0) are dropped and counted;
* more than ``max_messages_per_poll`` messages in one poll (a flood) are read and dropped, so
  one tick's work is bounded.

A UDP datagram is one unit: whatever is left in the parser at the end of a datagram is a
truncated frame (counted) and does not spill into the next datagram. TCP is a stream; a closed
TCP client is noticed (``recv`` returns b"") and the listening socket accepts the next one.
"""

from __future__ import annotations

import errno
import select
import socket
import struct
from dataclasses import dataclass, fields

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard.link.pymavlink_transport import reset_tcpin

mavlink = mavlink2  # the dialect module: constants and message classes

ALLOWED_SCHEMES = ("udpin", "udpout", "udp", "tcpin", "tcp")
_MAX_READS_PER_POLL = 512
UDP_RCVBUF_BYTES = 1 << 20


@dataclass
class LinkCounters:
    """What one link received and what it dropped, by reason (counts of messages or frames)."""

    bytes_received: int = 0
    datagrams_received: int = 0  # reads: UDP datagrams, TCP chunks
    messages_received: int = 0
    messages_accepted: int = 0
    bad_frames: int = 0  # bad prefix, CRC, length, incompat flags: pymavlink's bad_data
    unknown_messages: int = 0  # well-formed frame, message id not in the dialect
    truncated_frames: int = 0  # UDP datagram that ended inside a frame
    bad_signature: int = 0  # signing on: unsigned or wrongly signed (see signing.py)
    wrong_target: int = 0
    flood_dropped: int = 0
    messages_sent: int = 0
    send_errors: int = 0
    decode_errors: int = 0  # anything else pymavlink raised while decoding

    def dropped_total(self) -> int:
        return (self.bad_frames + self.unknown_messages + self.truncated_frames
                + self.bad_signature + self.wrong_target + self.flood_dropped
                + self.decode_errors)

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ReceivedMessage:
    """A message that passed all checks, with the link index it arrived on."""

    link_index: int
    msg: object  # a pymavlink MAVLink_message


SERIAL_PREFIX = "/dev/"
DEFAULT_SERIAL_BAUD = 115200


def parse_serial(conn: str) -> tuple[str, int] | None:
    """``/dev/ttyX[,BAUD]`` -> (device, baud), None for a socket connection string.

    ValueError (naming what is allowed) for a serial string with a bad baud rate."""
    conn = conn.strip()
    if not conn.startswith(SERIAL_PREFIX):
        return None
    device, sep, baud = conn.partition(",")
    if not device[len(SERIAL_PREFIX):] or (sep and not baud):
        raise ValueError(f"connection string {conn!r}: expected /dev/DEVICE[,BAUD], "
                         "e.g. /dev/pts/3,57600")
    if not baud:
        return device, DEFAULT_SERIAL_BAUD
    try:
        rate = int(baud)
    except ValueError:
        raise ValueError(f"connection string {conn!r}: baud rate {baud!r} is not an "
                         "integer (e.g. 57600, 115200, 921600)") from None
    if not 300 <= rate <= 12_000_000:
        raise ValueError(f"connection string {conn!r}: baud rate {rate} outside 300..12000000")
    return device, rate


def validate_connection_string(conn: str) -> str:
    """Check that ``conn`` is ``scheme:host:port`` with a supported scheme, or a serial device
    ``/dev/ttyX[,BAUD]`` (default 115200 baud); return it stripped."""
    conn = conn.strip()
    if parse_serial(conn) is not None:
        return conn
    parts = conn.split(":")
    if len(parts) != 3 or parts[0] not in ALLOWED_SCHEMES:
        raise ValueError(
            f"connection string {conn!r}: expected <scheme>:<host>:<port> with scheme one of "
            f"{', '.join(ALLOWED_SCHEMES)} (pymavlink syntax, e.g. udpout:127.0.0.1:14540), "
            "or a serial device /dev/DEVICE[,BAUD] (e.g. /dev/ttyACM0,921600)")
    try:
        port = int(parts[2])
    except ValueError:
        raise ValueError(f"connection string {conn!r}: port {parts[2]!r} is not an integer") from None
    if not 0 < port < 65536:
        raise ValueError(f"connection string {conn!r}: port {port} outside 1..65535")
    return conn


def _is_serial_error(exc: BaseException) -> bool:
    """pyserial's SerialException (e.g. 'device reports readiness to read but returned no
    data' when the other end of a pty went away), or an OSError of the device."""
    try:
        import serial
    except ImportError:  # pragma: no cover - pymavlink's serial needs pyserial anyway
        return isinstance(exc, OSError)
    return isinstance(exc, (serial.SerialException, OSError))


def message_targets(msg: object) -> tuple[int | None, int | None]:
    """(target_system, target_component) of a message, None where the message has no such field."""
    return (getattr(msg, "target_system", None), getattr(msg, "target_component", None))


class VehicleLink:
    """One MAVLink connection of the vehicle (sysid/compid of the autopilot it emulates)."""

    def __init__(self, conn: str, system_id: int = 1, component_id: int = 1,
                 max_messages_per_poll: int = 200) -> None:
        self.conn_str = validate_connection_string(conn)
        self.system_id = system_id
        self.component_id = component_id
        self.max_messages_per_poll = max_messages_per_poll
        self.counters = LinkCounters()
        self._file: object | None = None
        self.mav: mavlink2.MAVLink | None = None
        self._is_udp = self.conn_str.startswith("udp")
        self._is_tcpin = self.conn_str.startswith("tcpin")
        self.serial = parse_serial(self.conn_str)  # (device, baud) of a serial link, else None
        self.last_bad_reason: str = ""

    # --- lifecycle ------------------------------------------------------------------------------

    def open(self) -> None:
        """Open the socket (bind/listen/connect as the scheme says). OSError if the port is taken."""
        if self._file is not None:
            return
        if self.serial is not None:
            # pyserial on the device (a tty: a UART, a USB CDC port or a pty); the baud rate
            # matters to a real UART and is ignored by a pty (see sitl_mock/pty_relay.py)
            device, baud = self.serial
            try:
                self._file = mavutil.mavserial(device, baud=baud, source_system=self.system_id,
                                               source_component=self.component_id)
            except Exception as exc:  # noqa: BLE001 - pyserial's SerialException (an OSError)
                raise OSError(f"cannot open serial device {device}: {exc}") from None
        elif self.conn_str.startswith("tcp:"):
            # Dial out without pymavlink's blocking retry loop: a refused connection is an error.
            self._file = mavutil.mavlink_connection(self.conn_str, source_system=self.system_id,
                                                    source_component=self.component_id,
                                                    retries=0)
        else:
            self._file = mavutil.mavlink_connection(self.conn_str, source_system=self.system_id,
                                                    source_component=self.component_id)
        sock = getattr(self._file, "port", None)
        if self._is_udp and isinstance(sock, socket.socket):
            try:  # room for bursts while a tick is busy (the kernel caps it at rmem_max)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
            except OSError:
                pass
        mav = mavlink2.MAVLink(self._file, srcSystem=self.system_id,
                               srcComponent=self.component_id, use_native=False)
        mav.robust_parsing = True
        self.mav = mav

    def close(self) -> None:
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
        self._file = None

    def fileno(self) -> int | None:
        """The socket to select() on (the listening socket of a tcpin link with no client)."""
        if self._file is None:
            return None
        port = getattr(self._file, "port", None)
        if isinstance(port, socket.socket):
            return port.fileno()
        listen = getattr(self._file, "listen", None)
        if isinstance(listen, socket.socket):
            return listen.fileno()
        return getattr(self._file, "fd", None)

    @property
    def has_peer(self) -> bool:
        """True when sending reaches someone (udpout, tcp, a connected tcpin, a heard-from udpin)."""
        f = self._file
        if f is None:
            return False
        if self._is_tcpin:
            return getattr(f, "port", None) is not None
        if self._is_udp and getattr(f, "udp_server", False):
            return bool(getattr(f, "clients", None))
        return True

    # --- receive ---------------------------------------------------------------------------------

    def _read_chunk(self) -> bytes:
        f = self._file
        try:
            data = f.recv(65535)
        except (BlockingIOError, InterruptedError):
            return b""
        except Exception as exc:  # serial: a vanished device is "nothing there"
            if self.serial is None or not _is_serial_error(exc):
                raise
            return b""
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED, errno.ECONNRESET, errno.EAGAIN):
                return b""
            raise
        if isinstance(data, str):  # pymavlink returns "" for "nothing there"
            return b""
        if self._is_tcpin and len(data) == 0 and getattr(f, "port", None) is not None:
            self._drop_tcp_client()
        return bytes(data)

    def _drop_tcp_client(self) -> None:
        reset_tcpin(self._file)  # back to the listening socket: the next client is accepted
        self._reset_parser()

    def _reset_parser(self) -> None:
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def poll(self, link_index: int = 0) -> list[ReceivedMessage]:
        """Read everything waiting on the socket; return the accepted messages in order."""
        if self._file is None:
            return []
        out: list[ReceivedMessage] = []
        for _ in range(_MAX_READS_PER_POLL):
            data = self._read_chunk()
            if not data:
                break
            self.counters.bytes_received += len(data)
            self.counters.datagrams_received += 1
            self._parse(data, link_index, out)
            if self._is_udp and self.mav.buf_len() > 0:
                self.counters.truncated_frames += 1
                self._reset_parser()
        return out

    def _parse(self, data: bytes, link_index: int, out: list[ReceivedMessage]) -> None:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception as exc:  # noqa: BLE001 - pymavlink may raise anything on garbage
            self.counters.decode_errors += 1
            self.last_bad_reason = f"{type(exc).__name__}: {exc}"
            self._reset_parser()
            return
        for m in msgs:
            self._classify(m, link_index, out)

    def _classify(self, m: object, link_index: int, out: list[ReceivedMessage]) -> None:
        c = self.counters
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            reason = str(getattr(m, "reason", ""))
            self.last_bad_reason = reason
            if "signature" in reason:
                c.bad_signature += 1
            else:
                c.bad_frames += 1
            return
        if isinstance(m, mavlink2.MAVLink_unknown) or mtype.startswith("UNKNOWN"):
            c.unknown_messages += 1
            return
        c.messages_received += 1
        tsys, tcomp = message_targets(m)
        if tsys not in (None, 0, self.system_id) or tcomp not in (None, 0, self.component_id):
            c.wrong_target += 1
            return
        if len(out) >= self.max_messages_per_poll:
            c.flood_dropped += 1
            return
        c.messages_accepted += 1
        out.append(ReceivedMessage(link_index, m))

    # --- send ------------------------------------------------------------------------------------

    def send(self, msg: object) -> None:
        """Encode and send one message; silently nothing when there is no peer yet."""
        if self._file is None or not self.has_peer:
            return
        try:
            self.mav.send(msg)
            self.counters.messages_sent += 1
        except OSError:
            pass  # peer gone (UDP ECONNREFUSED, TCP EPIPE): telemetry is best effort
        except (struct.error, ValueError, OverflowError):
            self.counters.send_errors += 1  # a field out of its wire range: not sent


def wait_readable(links: list[VehicleLink], timeout_s: float) -> None:
    """Sleep up to ``timeout_s`` or until any link's socket is readable."""
    fds = [fd for fd in (lnk.fileno() for lnk in links) if fd is not None]
    if timeout_s <= 0.0:
        return
    if not fds:
        select.select([], [], [], timeout_s)
        return
    try:
        select.select(fds, [], [], timeout_s)
    except (OSError, ValueError):
        pass


__all__ = [
    "LinkCounters",
    "ReceivedMessage",
    "VehicleLink",
    "mavlink",
    "parse_serial",
    "validate_connection_string",
    "wait_readable",
]
