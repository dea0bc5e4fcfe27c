"""The mission clock: mission time from the vehicle's clock, and a takeoff that waits for lift-off.

Both pilots (`pilot.AsmcPilot`, `autopilot_pilot.AutopilotPilot`) fly the mission's reference at
the mission time this clock gives:

- its seconds are the vehicle's (``Telemetry.time_boot_s``), so a mock at any ``--speedup`` flies
  the same mission; the same vehicle instant twice is a repeat (the caller repeats its last
  output), and a clock that stops for `MAX_CLOCK_REPEATS` samples ends the flight;
- from a takeoff segment on, the reference is leashed to the vehicle: it may lead the vehicle's
  height by at most `TAKEOFF_LEASH_M`; while it would lead by more, the mission clock runs only
  as far as the leash allows (never past the takeoff while the vehicle lags it). Real ArduPilot Copter 4.7 sat 2.4 s on the ground after arming in
  GUIDED while its motors spooled up (and its GUIDED takeoff for `--controller autopilot` waits
  the same); with a free clock the takeoff reference ran 0.7 m ahead and the bundled hover left
  the ground at 2.04 m/s, a speed breach (asmc), or the mission was in its hold with the vehicle
  at 0.13 m, a minimum-altitude breach (autopilot). The held time is `held_s`; held more than
  `TAKEOFF_WAIT_MAX_S` with the vehicle on the ground (below `LIFTOFF_HEIGHT_M`) or not climbing
  (slower than `STALL_CLIMB_M_S`), the takeoff has failed (`waited_too_long`).

Pure bookkeeping on the numbers it is given: no I/O.
"""

from __future__ import annotations

from asmc_offboard.errors import LinkTimeout
from asmc_offboard.mission import Mission, SegmentKind

MAX_CLOCK_REPEATS = 50      # samples with a vehicle clock that did not advance (≈ 1 s at 50 Hz)
TAKEOFF_LEASH_M = 0.10      # in a takeoff, the reference leads the vehicle by at most this
TAKEOFF_WAIT_MAX_S = 10.0   # vehicle seconds the takeoff may wait for a vehicle on the ground
LIFTOFF_HEIGHT_M = 0.05     # below this height above the arming point the vehicle is on the ground
STALL_CLIMB_M_S = 0.05      # held while climbing slower than this (or on the ground): stalled
_BISECT_STEPS = 30          # the leashed instant to ~1e-9 of the interval searched


class MissionClock:
    """Mission time for one flight; see the module docstring."""

    def __init__(self, mission: Mission, max_dt_s: float) -> None:
        self.mission = mission
        self.max_dt_s = float(max_dt_s)
        self._t0_s = 0.0
        self._last_boot_s = 0.0
        self._started = False
        self._repeats = 0
        self._t_m = 0.0
        self.held_s = 0.0
        self.held_on_ground_s = 0.0
        self.held_stalled_s = 0.0

    def begin(self, time_boot_s: float) -> None:
        """Mission time 0 is this vehicle instant (arming)."""
        self._t0_s = self._last_boot_s = float(time_boot_s)
        self._started = False
        self._repeats = 0
        self._t_m = self.held_s = self.held_on_ground_s = self.held_stalled_s = 0.0

    def advance(self, time_boot_s: float) -> float | None:
        """The cycle's dt [s] by the vehicle clock (clamped to [1e-4, max_dt_s]), or None for the
        same vehicle instant again; LinkTimeout once the clock has stopped for good (a vehicle
        clock that stops or runs backwards, a reboot, must not keep a stale setpoint alive)."""
        dt = time_boot_s - self._last_boot_s
        if dt <= 0.0 and self._started:
            self._repeats += 1
            if self._repeats > MAX_CLOCK_REPEATS:
                raise LinkTimeout(f"the vehicle clock has not advanced for {self._repeats} "
                                  f"samples (time_boot {time_boot_s:.3f} s): stopping")
            return None
        self._started = True
        self._repeats = 0
        self._last_boot_s = time_boot_s
        return min(max(dt, 1e-4), self.max_dt_s)

    def mission_time(self, time_boot_s: float, height_m: float,
                     climb_m_s: float = 0.0) -> float:
        """Mission time at this vehicle instant, the vehicle ``height_m`` above the arming point
        and climbing at ``climb_m_s`` (the takeoff leash; it never runs backwards)."""
        t = time_boot_s - self._t0_s - self.held_s
        if t > self._t_m and self.in_takeoff and self._leads(t, height_m):
            lo, hi = self._t_m, t  # the last instant within the leash: reference monotone here
            for _ in range(_BISECT_STEPS):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if self._leads(mid, height_m) else (mid, hi)
            self.held_s += t - lo
            if height_m < LIFTOFF_HEIGHT_M:
                self.held_on_ground_s += t - lo
            if height_m < LIFTOFF_HEIGHT_M or climb_m_s < STALL_CLIMB_M_S:
                self.held_stalled_s += t - lo
            t = lo
        self._t_m = max(t, self._t_m)
        return self._t_m

    @property
    def in_takeoff(self) -> bool:
        """The mission's last instant is in a takeoff segment (the leash holds from there on,
        whatever segment the vehicle's clock alone would have reached)."""
        ref = self.mission.reference(self._t_m)
        return self.mission.segments[ref.segment_index].kind is SegmentKind.TAKEOFF

    def _leads(self, t_m: float, height_m: float) -> bool:
        return self.mission.reference(t_m).pos_enu_m[2] - height_m > TAKEOFF_LEASH_M

    @property
    def waited_too_long(self) -> bool:
        """The takeoff waited more than TAKEOFF_WAIT_MAX_S for a vehicle on the ground or not
        climbing (slower than STALL_CLIMB_M_S). A vehicle that climbs, however much slower than
        the reference (PX4's own controller with a 30 % payload), is waited for."""
        return self.held_stalled_s > TAKEOFF_WAIT_MAX_S
