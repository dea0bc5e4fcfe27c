"""What the real autopilots did, read from the transcripts in tests/fixtures/ (README there).

The mock's behaviour tests compare against these numbers, so a fixture re-recorded from a newer
autopilot moves the targets with it. Times are the autopilot's boot clock (time_boot_ms of its
own messages; our messages are placed at the boot time of the autopilot message before them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil

FIXTURES = Path(__file__).parent / "fixtures"
PX4_LOSS_LAND = FIXTURES / "px4-1.16-offboard-loss-land.tlog"
ARDUPILOT_BOOT = FIXTURES / "ardupilot-4.7-boot-guided-takeoff.tlog"


@dataclass
class Transcript:
    """The messages of one transcript with the boot time each was seen at."""

    rows: list[tuple[float, float, object]] = field(default_factory=list)  # (boot s, wall s, msg)

    def of(self, typ: str, ours: bool | None = None) -> list[tuple[float, object]]:
        out = []
        for t, _, m in self.rows:
            if m.get_type() != typ:
                continue
            from_ap = m.get_srcSystem() == 1 and m.get_srcComponent() == 1
            if ours is None or ours != from_ap:
                out.append((t, m))
        return out

    def z_up_at(self, t_s: float) -> float:
        """The estimate's height (LOCAL_POSITION_NED -z) at the first sample at or after t_s."""
        for t, m in self.of("LOCAL_POSITION_NED", ours=False):
            if t >= t_s - 1e-9:
                return -float(m.z)
        raise ValueError(f"no LOCAL_POSITION_NED at or after {t_s} s")


def read(path: Path) -> Transcript:
    m = mavutil.mavlink_connection(str(path), dialect="common")
    tr = Transcript()
    boot = 0.0
    while True:
        msg = m.recv_match()
        if msg is None:
            return tr
        if msg.get_type() == "BAD_DATA":
            continue
        if (msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1
                and hasattr(msg, "time_boot_ms")):
            boot = msg.time_boot_ms / 1e3
        tr.rows.append((boot, msg._timestamp, msg))


def armed(hb) -> bool:
    return bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
