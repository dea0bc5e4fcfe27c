"""Lockstep: the mock's clock waits for the companion's answer instead of running free.

A free-running mock at speed-up S turns every stall of the companion (a busy machine, a garbage
collection, a compile job beside the tests) into S times as much simulated time of held
setpoints: a 50 ms stall at 4x is 200 ms of a stale attitude, which a real autopilot at real
time never sees. PX4's lockstep SITL solves the same problem between its simulator and its
controllers; this is the same idea between the mock and the offboard companion.

The rule, checked before every autopilot tick while a companion streams setpoints (one came in
the last ``STREAM_WINDOW_S`` of sim time: in flight, and in the stream before arming, whose rate
PX4 and `fly` both check):

- every position sample sent (LOCAL_POSITION_NED: the product's control cycle runs on it) opens
  a question; the next setpoint received (SET_ATTITUDE_TARGET or SET_POSITION_TARGET_*) answers
  it;
- the clock may run ``lead_s`` of sim time past an unanswered sample (the latency a real link
  has), then it holds, reading the links, until the answer arrives;
- a hold that lasts ``timeout_s`` of wall time suspends lockstep until the next setpoint: a
  companion that died, or one that stopped streaming on purpose, meets the autopilot's own
  offboard-loss failsafe in sim time as before, only ``timeout_s`` later in wall time. A held
  clock sends nothing, so the cap must stay well below the companion's stale-telemetry limit
  (`fly` skips a sample its plausibility gate rejects: that unanswered sample must not become
  a silence as long as that limit).

After a hold the clock re-anchors (it does not catch up the wall time it waited): the speed-up
is a ceiling, never a debt. The physics never depends on wall time, only on which tick a
setpoint lands in, so a lockstep flight on a loaded machine is the flight of an idle one.

Pure bookkeeping: the caller gives sim and wall times; no sockets, no clock of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

STREAM_WINDOW_S = 0.5  # sim s: a companion that sent a setpoint this recently is streaming


@dataclass
class LockstepStats:
    holds: int = 0           # times the clock held for an answer
    held_wall_s: float = 0.0  # wall time spent holding
    timeouts: int = 0        # holds that ran out (lockstep suspended until the next setpoint)

    def as_dict(self) -> dict[str, float]:
        return {"lockstep_holds": self.holds, "lockstep_held_wall_s": round(self.held_wall_s, 3),
                "lockstep_timeouts": self.timeouts}


class Lockstep:
    """Decides, tick by tick, whether the mock's clock may advance (see the module docstring)."""

    def __init__(self, lead_s: float, timeout_s: float) -> None:
        self.lead_s = float(lead_s)
        self.timeout_s = float(timeout_s)
        self.stats = LockstepStats()
        self._question_s: float | None = None  # sim time of the unanswered sample
        self._last_setpoint_s: float | None = None  # sim time of the last setpoint
        self._suspended = False
        self._hold_since: float | None = None  # wall time the current hold began

    def sample_sent(self, t_s: float) -> None:
        """A position sample went out at sim time ``t_s``; an open question stays the older."""
        if self._question_s is None:
            self._question_s = t_s

    def setpoint_received(self, t_s: float) -> None:
        """A setpoint arrived at sim time ``t_s``: it answers the open question and ends a
        suspension."""
        self._last_setpoint_s = t_s
        self._question_s = None
        self._suspended = False

    def streaming(self, t_s: float) -> bool:
        return (self._last_setpoint_s is not None
                and t_s - self._last_setpoint_s <= STREAM_WINDOW_S)

    def may_advance(self, t_next_s: float, wall_s: float) -> bool:
        """Whether the tick that ends at sim time ``t_next_s`` may run now (wall time
        ``wall_s``); never holds while no companion streams."""
        q = self._question_s
        if (self._suspended or q is None or not self.streaming(q)
                or t_next_s <= q + self.lead_s + 1e-9):
            return True
        if self._hold_since is None:
            self._hold_since = wall_s
            self.stats.holds += 1
        if wall_s - self._hold_since >= self.timeout_s:
            self.stats.timeouts += 1
            self._suspended = True
            self._question_s = None
            return True
        return False

    def release(self, wall_s: float) -> bool:
        """Call when `may_advance` said yes: True if a hold just ended (re-anchor the clock)."""
        if self._hold_since is None:
            return False
        self.stats.held_wall_s += wall_s - self._hold_since
        self._hold_since = None
        return True

    @property
    def holding(self) -> bool:
        return self._hold_since is not None
