"""What the mock does with each accepted incoming message (commands, parameters, setpoints).

Commands (COMMAND_LONG and COMMAND_INT alike) always get a COMMAND_ACK addressed to the sender:
first the generic ones every autopilot answers here (message intervals, message requests,
capabilities, home, banner), then the personality's flight commands; anything else is
MAV_RESULT_UNSUPPORTED. Replies go back on the link the request came in; STATUSTEXTs to all.

``MAV_CMD_DO_SEND_BANNER`` answers with the firmware banner and three STATUSTEXTs of the mock's
protocol counters (``mock rx ok=... bytes=...``, ``mock drop bad=... unk=... trunc=...``,
``mock drop sig=... tgt=... flood=... err=...``), so a client in another process can read them.
"""

from __future__ import annotations

import struct
import time
from typing import TYPE_CHECKING

from sitl_mock.autopilot import command_param
from sitl_mock.protocol import mavlink as ml
from sitl_mock.streams import DATA_STREAM_GROUPS

if TYPE_CHECKING:
    from sitl_mock.vehicle import MockVehicle

class MessageHandlers:
    """Dispatch table from message type to handler, bound to one `MockVehicle`."""

    def __init__(self, vehicle: MockVehicle) -> None:
        self.v = vehicle
        self.rejected: dict[str, int] = {}
        self._table = {
            "COMMAND_LONG": self._command_long,
            "COMMAND_INT": self._command_int,
            "SET_MODE": self._set_mode,
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
            "SET_ATTITUDE_TARGET": self._attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self._position_target,
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "TIMESYNC": self._timesync,
            "SETUP_SIGNING": self._setup_signing,
        }

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def dispatch(self, link_index: int, msg: object) -> None:
        """Handle one accepted message; a value no handler can use is counted, never raised."""
        handler = self._table.get(msg.get_type())
        if handler is None:
            return
        try:
            handler(link_index, msg)
        except (ValueError, ArithmeticError, TypeError, struct.error) as exc:
            self.reject("handler_error")
            self.v.ap.event(f"{msg.get_type()} not handled: {type(exc).__name__}: {exc}")

    # --- commands ------------------------------------------------------------------------------

    def _command_long(self, li: int, m: object) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(li, m, int(m.command), tuple(float(x) for x in p))

    def _command_int(self, li: int, m: object) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        self._command(li, m, int(m.command), tuple(float(x) for x in p))

    def _ack(self, li: int, m: object, command: int, result: int) -> None:
        hdr = m.get_header()
        self.v.send_to(li, ml.MAVLink_command_ack_message(command, result, 0, 0, hdr.srcSystem,
                                                          hdr.srcComponent))

    def _command(self, li: int, m: object, command: int, p: tuple[float, ...]) -> None:
        generic = self._generic_command(li, command, p)
        if generic is not None:
            result, followup = generic
            self._ack(li, m, command, result)
            if followup is not None:
                self.v.send_to(li, followup)
            self.v.ap.event(f"command {command} p1={p[0]:g} p2={p[1]:g} -> {result}")
            return
        home_alt = self.v.telemetry.home.alt_amsl_m
        results = self.v.ap.handle_command(command, p, home_alt)
        for result in results:
            self._ack(li, m, command, result)
        self.v.ap.event(f"command {command} p1={p[0]:g} p2={p[1]:g} -> {results[0]}")

    def _generic_command(self, li: int, command: int, p: tuple[float, ...]
                         ) -> tuple[int, object | None] | None:
        v, t = self.v, self.v.ap.t_s
        if command == ml.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = v.streams[li].set_interval_us(int(command_param(p[0])), command_param(p[1]), t)
            return (ml.MAV_RESULT_ACCEPTED if ok else ml.MAV_RESULT_DENIED), None
        if command == ml.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(command_param(p[0]))
            if not 0 <= msg_id <= 0xFFFF:  # MESSAGE_INTERVAL.message_id is a uint16
                return ml.MAV_RESULT_DENIED, None
            iv = v.streams[li].interval_s(msg_id)
            interval_us = -1 if iv is None else round(iv * 1e6)
            return ml.MAV_RESULT_ACCEPTED, ml.MAVLink_message_interval_message(msg_id, interval_us)
        if command == ml.MAV_CMD_REQUEST_MESSAGE:
            msg = v.telemetry.build(int(command_param(p[0])))
            return (ml.MAV_RESULT_ACCEPTED, msg) if msg is not None else (ml.MAV_RESULT_FAILED,
                                                                          None)
        if command == ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return ml.MAV_RESULT_ACCEPTED, v.telemetry.autopilot_version()
        if command == ml.MAV_CMD_GET_HOME_POSITION:
            msg = v.telemetry.home_position()
            return (ml.MAV_RESULT_ACCEPTED, msg) if msg is not None else (ml.MAV_RESULT_FAILED,
                                                                          None)
        if command == ml.MAV_CMD_DO_SEND_BANNER:
            self._banner()
            return ml.MAV_RESULT_ACCEPTED, None
        return None

    def _banner(self) -> None:
        ap = self.v.ap
        c = {}
        for link in self.v.links:
            for k, val in link.counters.as_dict().items():
                c[k] = c.get(k, 0) + val
        ap.say(ml.MAV_SEVERITY_INFO, ap.banner)
        ap.say(ml.MAV_SEVERITY_INFO,
               f"mock rx ok={c['messages_accepted']} bytes={c['bytes_received']}")
        ap.say(ml.MAV_SEVERITY_INFO, f"mock drop bad={c['bad_frames']} unk={c['unknown_messages']}"
                                     f" trunc={c['truncated_frames']}")
        ap.say(ml.MAV_SEVERITY_INFO, f"mock drop sig={c['bad_signature']} tgt={c['wrong_target']}"
                                     f" flood={c['flood_dropped']} err={c['decode_errors']}")

    def _setup_signing(self, li: int, m: object) -> None:
        """ArduPilot's handle_setup_signing: refused while armed (a STATUSTEXT, no ack), else the
        key is active at once on every link; an all-zero key with timestamp 0 turns signing off.
        PX4 v1.16 has no signing: its personality ignores the message."""
        ap = self.v.ap
        if not ap.supports_signing_setup:
            self.reject("setup_signing_unsupported")
            return
        if ap.armed:
            ap.say(ml.MAV_SEVERITY_WARNING, "ERROR: Won't setup signing when armed")
            return
        key = bytes(m.secret_key)
        off = not any(key) and int(m.initial_timestamp) == 0
        self.v.set_signing_key(None if off else key, int(m.initial_timestamp))
        ap.event("signing " + ("disabled" if off else "key installed") + " by SETUP_SIGNING")

    def _set_mode(self, li: int, m: object) -> None:
        ap = self.v.ap
        if not int(m.base_mode) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = ml.MAV_RESULT_DENIED
        else:
            result = ap.set_mode(int(m.custom_mode))
        self._ack(li, m, ml.MAVLINK_MSG_ID_SET_MODE, result)

    # --- parameters ----------------------------------------------------------------------------

    def _param_value_msg(self, name: str) -> object:
        table = self.v.ap.params
        spec = table.spec(name)
        return ml.MAVLink_param_value_message(name.encode("ascii"), table.wire_value(name),
                                              spec.param_type, len(table), table.index_of(name))

    def _param_list(self, li: int, m: object) -> None:
        for name in self.v.ap.params.names():
            self.v.send_to(li, self._param_value_msg(name))

    def _param_name(self, raw: object) -> str:
        if isinstance(raw, bytes):
            raw = raw.decode("ascii", errors="replace")
        return str(raw).rstrip("\x00")

    def _param_read(self, li: int, m: object) -> None:
        table = self.v.ap.params
        name = self._param_name(m.param_id)
        if int(m.param_index) >= 0:
            name = table.name_at(int(m.param_index)) or ""
        if name not in table:
            self.reject("param_unknown")
            return  # real autopilots stay silent (PX4 may send a PARAM_ERROR); clients time out
        self.v.send_to(li, self._param_value_msg(name))

    def _param_set(self, li: int, m: object) -> None:
        table = self.v.ap.params
        name = self._param_name(m.param_id)
        if name not in table:
            self.reject("param_unknown")
            return
        try:
            table.set_from_wire(name, float(m.param_value), int(m.param_type))
            self.v.ap.event(f"param {name} = {table.get(name):g}")
        except ValueError as exc:
            self.reject("param_invalid")
            self.v.ap.say(ml.MAV_SEVERITY_WARNING, f"param {name} refused")
            self.v.ap.event(f"param {name} refused: {exc}")
        self.v.send_to(li, self._param_value_msg(name))  # the (possibly unchanged) value

    # --- setpoints -----------------------------------------------------------------------------

    def _attitude_target(self, li: int, m: object) -> None:
        result = self.v.ap.handle_attitude_target(m, self.v.ap.t_s)
        if result != "ok":
            self.reject(f"attitude_target_{result}")

    def _position_target(self, li: int, m: object) -> None:
        result = self.v.ap.handle_position_target(m, self.v.ap.t_s)
        if result != "ok":
            self.reject(f"position_target_{result}")

    def _request_data_stream(self, li: int, m: object) -> None:
        ids = DATA_STREAM_GROUPS.get(int(m.req_stream_id))
        if ids is None:
            self.reject("data_stream_unknown")
            return
        rate = float(m.req_message_rate) if int(m.start_stop) else 0.0
        for msg_id in ids:
            self.v.streams[li].set_rate_hz(msg_id, rate, self.v.ap.t_s)

    def _timesync(self, li: int, m: object) -> None:
        if int(m.tc1) == 0:
            now_ns = int(self.v.ap.t_s * 1e9) or time.monotonic_ns()
            self.v.send_to(li, ml.MAVLink_timesync_message(now_ns, int(m.ts1)))

