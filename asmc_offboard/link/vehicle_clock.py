"""The vehicle's clock against ours: how far a sample's claimed time may run ahead of its arrival.

Every telemetry sample claims a time (``time_boot_ms``, the vehicle's clock); it also arrives at
a time we measure (``time.monotonic()``). A genuine sample was sent at its claimed time and
arrived one link latency later, so ``o = t / rate - rx`` (local seconds; ``rate`` = vehicle
seconds per local second: 1 on a real vehicle, the mock's ``--speedup``) is ``C - latency``:
never above ``C - min latency``. A sample whose ``o`` lies above the best ``o`` of the genuine
stream claims a time its arrival does not allow: it was dated into the future (a forger trying
to buy a large allowance, or a clock gone wrong) and is rejected.

How the two clocks are related is known or measured, never guessed:
- ``rate`` is known when the caller knows it (``nominal_rate``: the bundled mock's
  ``--speedup``, whose clock never runs ahead of its schedule, only behind it when the machine
  is too busy). Otherwise it is the median, over the last few windows of `WINDOW_S`, of the
  slope between the least-delayed sample of a window and that of the window `SLOPE_WINDOWS`
  before it (~1 s apart). A slope's error is the change in the least delay over its baseline:
  over one 0.25 s window, 4 ms of change (a machine getting busier) is 1.6 %, which armed
  looks like a clock gaining 16 ms a second (a speed-up 3 mock was measured at 2.971 on a
  loaded machine and its genuine samples were rejected as dated ahead); over 1 s it is 0.4 %,
  and among the `SLOPES_FOR_RATE` slopes the unbiased ones show it as unevenness (below).
  The first slopes are shorter (one window, two, ...): from two of them a provisional rate is
  used (~0.75 s of telemetry), so that the clock is judged early; it is replaced as the full
  slopes come. A machine too busy to keep a mock on schedule makes single windows late; the
  median ignores them. Once `SLOPES_FOR_RATE` full slopes are in, the rate is re-measured
  only while disarmed: armed, a forger inside the tolerance could otherwise bend it. Armed
  before that (a fast mock is armed ~0.7 s after its first sample), it is measured on from the
  samples the gate accepts, and the least-delayed offset follows them as on the ground, until
  it is.
- A measured rate is only as good as the clock is even. The slopes' spread above their median
  (the fastest the vehicle's clock was seen to run, relative to the median) is added to the
  armed drift allowance: on a real vehicle's quartz clock it is the measuring noise, ~1e-3; on
  a simulator that cannot keep its speed-up (it runs unevenly, 5.5x to 9x for a 10x mock on a
  busy 2-core machine) it is large, and the check is as weak as that clock is uneven.
- A measured clock slower than ours is a simulator falling behind real time (PX4 SIH ran at
  0.972 of ours on the ground and for the first 30 s of a flight on this 2-core machine, then
  at 0.987). Such a clock may speed up again, but never past real time: by at most
  ``1 / rate - 1`` relative to its measured rate. That head-room is the least unevenness
  counted for it (a quartz clock measures 1.000 and gets none).
- ``o_ref``, the least-delayed offset, is re-measured every window. On the ground it is the
  highest of the last `HIGH_WATER_WINDOWS` windows' best (it follows a reboot or a new stream
  within a second, and one late window, a mock lagging then catching up, does not lower it).
  Armed it may rise by at most the drift allowance in seconds per second (clock drift and the
  rate's measuring error; what a forger inside the tolerance can gain) and fall by at most
  `FALL_S_PER_S` (a vehicle clock running slow; slowly, so that a mock catching up after a lag
  never looks dated ahead).

Pure bookkeeping on numbers it is given; no clock of its own.
"""

from __future__ import annotations

import math
import statistics
from collections import deque

WINDOW_S = 0.25  # local seconds per measuring window
SLOPE_WINDOWS = 4  # a slope spans this many windows (~1 s)
SLOPES_FOR_PROVISIONAL = 2  # slopes (the first ones short) before a rate is used (~0.75 s)
SLOPES_FOR_RATE = 4  # full-baseline slopes before the rate is kept once armed (~2 s)
SLOPES_KEPT = 7
FALL_S_PER_S = 0.01  # armed: how fast o_ref may follow a vehicle clock that runs slow
HIGH_WATER_WINDOWS = 4  # on the ground, o_ref is the best of this many windows (~1 s)
MAX_UNEVENNESS = 1.0  # the measured unevenness added to the drift allowance is capped here


class VehicleClock:
    """Relates claimed vehicle time (s) to local arrival time (s); see the module docstring."""

    def __init__(self, lead_s: float, drift: float, nominal_rate: float | None = None) -> None:
        self.lead_s = float(lead_s)  # a sample may lead the genuine stream's best by this much
        self._drift = float(drift)  # armed: o_ref's largest rise, s per s (before unevenness)
        self.frozen = False  # armed: the rate is kept, o_ref moves within bounds only
        self.nominal = None if nominal_rate is None else float(nominal_rate)
        # vehicle s per local s: known (nominal) or, once measured, the median slope
        self.rate: float | None = self.nominal
        self.unevenness = 0.0  # measured: (fastest slope - median) / median, on the ground
        self.o_ref: float | None = None
        # on the ground: the last windows' least-delayed samples (rx, t)
        self._bests: deque[tuple[float, float]] = deque(maxlen=HIGH_WATER_WINDOWS)
        self._o_ref_rx = 0.0  # local time o_ref was last set
        # (slope, spans SLOPE_WINDOWS): short ones (the first windows) until long ones come
        self._slopes: deque[tuple[float, bool]] = deque(maxlen=SLOPES_KEPT)
        self._win_start: float | None = None
        self._win_best: tuple[float, float] | None = None  # (rx, t), the least delayed
        # the last windows' least-delayed samples, oldest first: a slope's two ends
        self._recent: deque[tuple[float, float]] = deque(maxlen=SLOPE_WINDOWS + 1)

    @property
    def drift(self) -> float:
        """Armed: how fast (s per s) o_ref may rise: clock drift plus the clock's unevenness."""
        return self._drift + self.unevenness

    @property
    def settled(self) -> bool:
        """The rate rests on `SLOPES_FOR_RATE` slopes of the full baseline: kept once armed
        (before, armed or not, it is still measured)."""
        return self.nominal is not None or \
            sum(1 for _, k in self._slopes if k) >= SLOPES_FOR_RATE

    @property
    def ready(self) -> bool:
        return self.rate is not None and self.o_ref is not None

    def lead(self, t_s: float, rx_s: float) -> float:
        """Local seconds by which `t_s` is dated ahead of what arrival at `rx_s` allows
        (<= 0 for a genuine sample); 0 while the clocks are not yet related."""
        if self.rate is None or self.o_ref is None:
            return 0.0
        allowed = self.o_ref + self.lead_s
        if self.frozen:
            allowed += self.drift * max(0.0, rx_s - self._o_ref_rx)
        return (t_s / self.rate - rx_s) - allowed

    def send_time(self, t_s: float, rx_s: float) -> float:
        """The earliest local time a sample claiming `t_s` can have been sent (<= rx_s)."""
        if self.rate is None or self.o_ref is None:
            return rx_s
        return min(rx_s, t_s / self.rate - self.o_ref)

    def accepted(self, t_s: float, rx_s: float) -> None:
        """A sample to measure the clocks with: one the gate accepted, or on the ground any."""
        if self._win_start is None:
            self._win_start = rx_s
        if rx_s - self._win_start >= WINDOW_S:
            self._close_window(rx_s)
            self._win_start = rx_s
        best = self._win_best
        if best is None or self._offset(t_s, rx_s) > self._offset(*reversed(best)):
            self._win_best = (rx_s, t_s)

    def _offset(self, t_s: float, rx_s: float) -> float:
        return t_s / (self.rate or 1.0) - rx_s

    def _close_window(self, now_s: float) -> None:
        best = self._win_best
        self._win_best = None
        if best is None:
            return
        self._recent.append(best)
        first = self._recent[0]
        learning = not self.frozen or not self.settled
        baseline = best[0] - first[0]
        if self.nominal is None and learning and baseline >= 0.5 * WINDOW_S:
            slope = (best[1] - first[1]) / baseline
            long = baseline >= 0.75 * SLOPE_WINDOWS * WINDOW_S
            if math.isfinite(slope) and slope > 0:
                if long and not all(k for _, k in self._slopes):
                    self._slopes = deque(((v, k) for v, k in self._slopes if k),
                                         maxlen=SLOPES_KEPT)
                self._slopes.append((slope, long))
            if len(self._slopes) >= SLOPES_FOR_PROVISIONAL:
                slopes = [v for v, _ in self._slopes]
                self.rate = statistics.median(slopes)
                spread = max(slopes) / self.rate - 1.0
                headroom = 1.0 / self.rate - 1.0  # > 0: behind real time, may catch up
                self.unevenness = min(MAX_UNEVENNESS, max(0.0, spread, headroom))
        if self.rate is None:
            return
        o_best = best[1] / self.rate - best[0]
        if self.o_ref is None or learning:
            self._bests.append(best)
            self.o_ref = max(t / self.rate - rx for rx, t in self._bests)
        else:
            dt = max(0.0, now_s - self._o_ref_rx)
            self.o_ref = min(max(o_best, self.o_ref - FALL_S_PER_S * dt),
                             self.o_ref + self.drift * dt)
        self._o_ref_rx = now_s
