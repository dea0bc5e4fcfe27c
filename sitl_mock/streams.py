"""Telemetry stream scheduling in simulated time.

Each message id has an interval in sim seconds (or none: not streamed). `StreamScheduler.due`
returns the ids whose next send time has come; the next time advances by whole intervals, so the
same sequence of ``due(t)`` calls gives the same messages at any ``--speedup``.

PX4 streams a default set on its onboard link (rates below, lower than PX4's ``onboard`` mode to
keep the Python process light; any rate can be changed by SET_MESSAGE_INTERVAL). ArduPilot
streams nothing but HEARTBEAT until asked (SET_MESSAGE_INTERVAL or the legacy
REQUEST_DATA_STREAM groups).
"""

from __future__ import annotations

import math

from sitl_mock.protocol import mavlink as ml

HEARTBEAT = ml.MAVLINK_MSG_ID_HEARTBEAT

PX4_DEFAULT_RATES_HZ: dict[int, float] = {
    ml.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    ml.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    ml.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    ml.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 20.0,
    ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    ml.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    ml.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    ml.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    ml.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    # real PX4 v1.16 SIH sent these unasked on its onboard link too (tests/fixtures/
    # px4-1.16-offboard-loss-land.tlog: 9.7 and 48 per s in the first 20 s)
    ml.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    ml.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    # mavlink_main.cpp, MAVLINK_MODE_ONBOARD (the 14540 link): SERVO_OUTPUT_RAW_0 at 10 Hz
    ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
}

ARDUPILOT_DEFAULT_RATES_HZ: dict[int, float] = {
    ml.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
}

# ArduPilot's legacy REQUEST_DATA_STREAM groups (MAV_DATA_STREAM_*) -> message ids
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    ml.MAV_DATA_STREAM_RAW_SENSORS: (ml.MAVLINK_MSG_ID_HIGHRES_IMU,),
    ml.MAV_DATA_STREAM_EXTENDED_STATUS: (ml.MAVLINK_MSG_ID_SYS_STATUS,
                                         ml.MAVLINK_MSG_ID_GPS_RAW_INT,
                                         ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    ml.MAV_DATA_STREAM_POSITION: (ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                  ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    ml.MAV_DATA_STREAM_RC_CHANNELS: (ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),  # SRx_RC_CHAN
    ml.MAV_DATA_STREAM_EXTRA1: (ml.MAVLINK_MSG_ID_ATTITUDE,),
    ml.MAV_DATA_STREAM_EXTRA2: (ml.MAVLINK_MSG_ID_VFR_HUD,),
    ml.MAV_DATA_STREAM_EXTRA3: (ml.MAVLINK_MSG_ID_SYSTEM_TIME,),
}
DATA_STREAM_GROUPS[ml.MAV_DATA_STREAM_ALL] = tuple(
    i for ids in list(DATA_STREAM_GROUPS.values()) for i in ids)

MAX_RATE_HZ = 500.0


class StreamScheduler:
    """Per-message intervals in sim seconds and the next sim time each message is due."""

    def __init__(self, default_rates_hz: dict[int, float], supported: frozenset[int],
                 quantum_s: float = 0.0) -> None:
        self.supported = supported
        # > 0: messages leave only on this grid of sim time (PX4's estimator publishes every
        # 8 ms, so a 20 ms stream goes out 16 / 24 ms apart; configs/realism.yaml)
        self.quantum_s = float(quantum_s)
        self._defaults = {k: 1.0 / v for k, v in default_rates_hz.items() if v > 0.0}
        self._interval: dict[int, float] = dict(self._defaults)
        self._next: dict[int, float] = {k: 0.0 for k in self._interval}

    def interval_s(self, msg_id: int) -> float | None:
        return self._interval.get(msg_id)

    def set_interval_us(self, msg_id: int, interval_us: float, t_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 stop, 0 default, > 0 interval in µs.

        Returns False for a message this vehicle cannot send or a nonsensical interval.
        """
        if msg_id not in self.supported or math.isnan(interval_us):
            return False
        if interval_us < -0.5:
            self._interval.pop(msg_id, None)
            self._next.pop(msg_id, None)
            return True
        if interval_us < 0.5:
            if msg_id in self._defaults:
                self._interval[msg_id] = self._defaults[msg_id]
                self._next[msg_id] = t_s
            else:
                self._interval.pop(msg_id, None)
                self._next.pop(msg_id, None)
            return True
        interval_s = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        self._interval[msg_id] = interval_s
        self._next[msg_id] = t_s
        return True

    def set_rate_hz(self, msg_id: int, rate_hz: float, t_s: float) -> bool:
        if rate_hz <= 0.0:
            return self.set_interval_us(msg_id, -1, t_s)
        return self.set_interval_us(msg_id, 1e6 / rate_hz, t_s)

    def due(self, t_s: float) -> list[int]:
        """Ids due at sim time ``t_s``; each is rescheduled by whole intervals past ``t_s``."""
        out: list[int] = []
        if self.quantum_s > 0.0:
            k = round(t_s / self.quantum_s)
            if abs(t_s - k * self.quantum_s) > 1e-6:
                return out
        for msg_id, t_next in self._next.items():
            if t_next <= t_s + 1e-9:
                out.append(msg_id)
                iv = self._interval[msg_id]
                n = int((t_s - t_next) / iv) + 1
                self._next[msg_id] = t_next + n * iv
        return out
