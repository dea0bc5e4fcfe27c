"""The plausibility gate against a sender's clock: claimed time (time_boot_ms) vs arrival time.

The streams here are what the pymavlink backend feeds the gate: vehicle time t (s) and local
arrival time rx (s; time.monotonic()), rx = t / rate + latency, with a seeded latency of
2-7 ms. Issue 23's numbers, before this gate: a sample dated +20 s and 50 m away was accepted;
one dated +10 s with a 1.5 rad roll was accepted; a forger 1 ms after each genuine sample,
+0.29 rad, +0.14 m, +0.74 m/s, was accepted 500 of 500; a real PX4 roll of 52° in 120 ms
was rejected.
"""

from __future__ import annotations

import csv
import gzip
import math
import random
import re
from pathlib import Path

from asmc_offboard.link.plausibility import PlausibilityGate, PlausibilityLimits

SPEED_M_S = 2.5  # east, level flight


def _roll(rad: float) -> tuple[float, float, float, float]:
    return (math.cos(rad / 2), math.sin(rad / 2), 0.0, 0.0)


class Stream:
    """A genuine 50 Hz stream of position + attitude, with the link's latency."""

    def __init__(self, gate: PlausibilityGate, rate: float = 1.0, seed: int = 7) -> None:
        self.gate, self.rate = gate, rate
        self.rng = random.Random(seed)
        self.t = 100.0  # vehicle clock, s
        self.offset = 5000.0  # local clock minus vehicle clock / rate, s
        self.rejected: list[str] = []

    def rx(self, t: float) -> float:
        return t / self.rate + self.offset + 0.002 + 0.005 * self.rng.random()

    def pos(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        return (SPEED_M_S * (t - 100.0), 0.0, 10.0), (SPEED_M_S, 0.0, 0.0)

    def step(self, dt: float = 0.02) -> float:
        """One genuine sample of each kind; returns its arrival time."""
        self.t += dt
        rx = self.rx(self.t)
        pos, vel = self.pos(self.t)
        for why in (self.gate.check_position(self.t, pos, vel, rx),
                    self.gate.check_attitude(self.t, _roll(0.0), (0.0, 0.0, 0.0), rx)):
            if why is not None:
                self.rejected.append(why)
        return rx

    def fly(self, seconds: float) -> None:
        for _ in range(round(seconds / 0.02)):
            self.step()


def _armed(rate: float = 1.0) -> Stream:
    """3 s (local) on the ground: the clocks get related; then armed."""
    s = Stream(PlausibilityGate(), rate)
    s.fly(3.0 * rate)
    s.gate.active = True
    s.fly(1.0 * rate)
    assert s.rejected == []
    assert s.gate.clock.rate is not None and abs(s.gate.clock.rate - rate) < 3e-3 * rate  # < clock_drift
    return s


def test_that_a_sample_dated_20_s_ahead_and_50_m_away_is_rejected_and_the_stream_goes_on():
    s = _armed()
    rx = s.step()
    pos, vel = s.pos(s.t + 20.0)  # where the vehicle would be 20 s on: 50 m east
    why = s.gate.check_position(s.t + 20.0, pos, vel, rx + 0.001)
    assert why is not None and re.search(r"dated (19\.9|20\.0)\d* s \(our clock\) ahead", why)
    s.fly(2.0)
    assert s.rejected == []  # no "clock went back" lock-out after it
    assert s.gate.dated_ahead == 1


def test_that_a_sample_dated_10_s_ahead_with_a_roll_of_1_5_rad_is_rejected():
    s = _armed()
    rx = s.step()
    why = s.gate.check_attitude(s.t + 10.0, _roll(1.5), (0.0, 0.0, 0.0), rx + 0.001)
    assert why is not None and re.search(r"dated (9\.9|10\.0)\d* s \(our clock\) ahead", why)
    s.fly(2.0)
    assert s.rejected == []


def test_that_a_sample_dated_just_inside_the_tolerance_buys_no_allowance_and_no_lockout():
    """Dated 25 ms ahead (inside clock_lead_s) and 1.5 rad rolled: the attitude is judged over
    the local time since the genuine sample (1 ms + the tolerance), not the claimed gap."""
    s = _armed()
    rx = s.step()
    why = s.gate.check_attitude(s.t + 0.025, _roll(1.5), (0.0, 0.0, 0.0), rx + 0.001)
    assert why is not None and "attitude 86°" in why
    pos, vel = s.pos(s.t + 0.025)
    assert s.gate.check_position(s.t + 0.025, pos, vel, rx + 0.001) is None  # consistent: taken
    s.fly(2.0)
    assert s.rejected == []  # the genuine stream, 5 ms "behind" it, is not locked out


def test_that_a_forger_1_ms_after_each_genuine_sample_is_rejected_500_of_500():
    s = _armed()
    accepted = 0
    for _ in range(500):
        rx = s.step()
        t = s.t + 0.001
        pos, vel = s.pos(t)
        forged_pos = (pos[0] + 0.14, pos[1], pos[2])
        forged_vel = (vel[0] + 0.74, vel[1], vel[2])
        ok_pos = s.gate.check_position(t, forged_pos, forged_vel, rx + 0.001) is None
        ok_att = s.gate.check_attitude(t, _roll(0.29), (0.0, 0.0, 0.0), rx + 0.001) is None
        accepted += ok_pos + ok_att
    assert accepted == 0
    assert s.rejected == []  # 500 of 500 genuine samples of each kind accepted


def test_that_a_forger_inside_the_margins_cannot_walk_the_position_away():
    """What the gate cannot tell from noise (the margin) is all a forger gets: trying to walk
    0.09 m further with every sample, its accepted offset never exceeds pos_margin_m."""
    s = _armed()
    worst = 0.0
    for k in range(1, 200):
        rx = s.step()
        pos, vel = s.pos(s.t + 0.001)
        offset = 0.09 * k
        forged = (pos[0] + offset, pos[1], pos[2])
        if s.gate.check_position(s.t + 0.001, forged, vel, rx + 0.001) is None:
            worst = max(worst, offset)
    assert 0.0 < worst <= PlausibilityLimits().pos_margin_m


def _brisk_roll(gate: PlausibilityGate, hz: float, rx0: float, t0: float) -> list[str]:
    """Roll at 200 rad/s² to 8 rad/s (40 ms), hold, and back: 52° in the 120 ms around the
    peak, as the real PX4 flight of issue 23. Attitude and rates as an estimator reports
    them (the attitude integrates the rates; 4 ms between rate and attitude stamps)."""
    rejected = []
    dt = 1.0 / hz
    roll, rate, t = 0.0, 0.0, 0.0
    while t < 0.4:
        accel = 200.0 if t < 0.04 else (-200.0 if 0.2 <= t < 0.24 else 0.0)
        rate_next = rate + accel * dt
        roll += 0.5 * (rate + rate_next) * dt
        rate, t = rate_next, t + dt
        skew = 0.004 * accel  # rates stamped 4 ms away from the attitude
        why = gate.check_attitude(t0 + t, _roll(roll), (rate + skew, 0.0, 0.0), rx0 + t + 0.003)
        if why is not None:
            rejected.append(why)
    assert math.degrees(roll) > 90  # the manoeuvre did happen
    return rejected


def test_that_a_brisk_real_roll_at_8_rad_s_passes_at_50_and_250_hz():
    for hz in (50.0, 250.0):
        s = _armed()
        rx = s.step()
        assert _brisk_roll(s.gate, hz, rx, s.t) == [], hz


def test_that_a_learned_speedup_3_clock_rejects_a_sample_dated_ahead_in_its_own_time():
    s = _armed(rate=3.0)
    s.fly(10.0)
    assert s.rejected == []
    rx = s.step()
    pos, vel = s.pos(s.t + 0.3)  # 0.3 vehicle s = 0.1 local s ahead
    why = s.gate.check_position(s.t + 0.3, pos, vel, rx + 0.001)
    assert why is not None and re.search(r"dated 0\.(09|10)\d* s \(our clock\) ahead", why)


def test_that_late_and_bunched_genuine_samples_pass():
    """A 150 ms stall of the link, then the held samples all at once, then on time again."""
    s = _armed()
    held = []
    for _ in range(8):
        s.t += 0.02
        held.append(s.t)
    burst_rx = s.rx(s.t) + 0.01
    for t in held:
        pos, vel = s.pos(t)
        assert s.gate.check_position(t, pos, vel, burst_rx) is None
        assert s.gate.check_attitude(t, _roll(0.0), (0.0, 0.0, 0.0), burst_rx) is None
    s.fly(1.0)
    assert s.rejected == []


def test_that_a_vehicle_clock_that_lags_and_catches_up_passes():
    """A busy machine: the mock's clock stops 0.2 s (its samples come late), then catches up
    (its next samples come fast, back on schedule), several times while armed."""
    s = _armed(rate=3.0)
    for _ in range(5):
        for _ in range(10):  # 10 samples arriving 0.2 s late in total, spread out
            s.offset += 0.02
            s.step()
        s.offset -= 0.2  # back on schedule
        s.fly(0.5)
    assert s.rejected == []


def test_that_on_the_ground_a_rebooted_vehicle_clock_is_followed():
    s = Stream(PlausibilityGate())
    s.fly(3.0)
    s.t = 1.0  # rebooted: time_boot_ms starts again
    s.offset += 105.0
    s.fly(3.0)
    assert s.gate.resets >= 1
    tail = len(s.rejected)
    s.fly(1.0)
    assert len(s.rejected) == tail  # followed: nothing rejected any more


def test_that_a_roll_of_52_deg_in_120_ms_across_lost_samples_passes():
    """7.6 rad/s for 0.4 s at 50 Hz with 5 samples lost in a row: 52° between two samples
    120 ms apart. Before the body rates were used: 6 of these 15 genuine samples rejected."""
    s = _armed()
    rx0, t0 = s.step(), s.t
    rejected = []
    for k in range(1, 21):
        if 10 <= k < 15:
            continue  # lost
        t = 0.02 * k
        why = s.gate.check_attitude(t0 + t, _roll(7.6 * t), (7.6, 0.0, 0.0), rx0 + t)
        if why is not None:
            rejected.append(why)
    assert rejected == []


class UnevenClock(Stream):
    """A 10x simulator on a busy machine: its clock runs at 5.5x to 10x of ours, changing
    every 0.3-0.8 s (as measured on a 10x mock here: 8.9, 11.3 (catching up), 5.5-9.0), never
    ahead of its 10x schedule. Samples every 20 ms of its time, arriving 2-7 ms later."""

    def __init__(self, gate: PlausibilityGate, seed: int = 11) -> None:
        super().__init__(gate, rate=10.0, seed=seed)
        self.local = 5000.0
        self.speed = 10.0
        self.next_change = self.local

    def step(self, dt: float = 0.02) -> float:
        if self.local >= self.next_change:
            self.speed = self.rng.uniform(5.5, 10.0)
            self.next_change = self.local + self.rng.uniform(0.3, 0.8)
        self.local += dt / self.speed
        self.offset = self.local - (self.t + dt) / self.rate  # so rx() follows the local clock
        return super().step(dt)


def test_that_an_uneven_10x_simulator_clock_passes_when_its_speedup_is_known():
    """The flake this fixes: fly's embedded 10x mock on a busy machine, its rate measured on the
    ground as 9.46, then armed it ran faster than that and 257 of 293 samples were rejected."""
    s = UnevenClock(PlausibilityGate(PlausibilityLimits(clock_rate=10.0)))
    s.fly(3.0 * 10)
    s.gate.active = True
    s.fly(20.0 * 10)
    assert s.rejected == []
    assert s.gate.clock.rate == 10.0  # known, never measured


def test_that_a_known_rate_still_rejects_a_sample_dated_ahead():
    """A clock that falls behind its schedule is never held against it (late is allowed), so
    armed the check is as loose as the clock fell behind (here ~1 s of ours over 30 s of its
    own): issue 23's sample dated 20 s ahead (2 s of ours at 10x) is still rejected."""
    s = UnevenClock(PlausibilityGate(PlausibilityLimits(clock_rate=10.0)))
    s.fly(30.0)
    s.gate.active = True
    s.fly(30.0)
    rx = s.step()
    pos, vel = s.pos(s.t + 20.0)
    why = s.gate.check_position(s.t + 20.0, pos, vel, rx + 0.001)
    assert why is not None and "ahead of what its arrival allows" in why
    s.fly(5.0)
    assert s.rejected == []  # and no lockout of the genuine stream after it


def test_that_a_measured_rate_widens_the_drift_allowance_by_the_clocks_unevenness():
    even = _armed()
    assert even.gate.clock.unevenness < 0.01  # a steady clock: the measuring noise only
    uneven = UnevenClock(PlausibilityGate())
    uneven.fly(30.0)
    assert uneven.gate.clock.unevenness > 0.1
    assert uneven.gate.clock.drift == uneven.gate.limits.clock_drift + uneven.gate.clock.unevenness


def _yaw(rad: float) -> tuple[float, float, float, float]:
    return (math.cos(rad / 2), 0.0, 0.0, math.sin(rad / 2))


def _fly_jumped(s: Stream, seconds: float, yaw: float = 0.0, north: float = 0.0) -> list[str]:
    """Genuine samples, the estimate reporting yaw (rad) and an offset `north` (m); the
    gate's rejections."""
    rejected = []
    for _ in range(round(seconds / 0.02)):
        s.t += 0.02
        rx = s.rx(s.t)
        pos, vel = s.pos(s.t)
        for why in (s.gate.check_position(s.t, (pos[0], pos[1] + north, pos[2]), vel, rx),
                    s.gate.check_attitude(s.t, _yaw(yaw), (0.0, 0.0, 0.0), rx)):
            if why is not None:
                rejected.append(why)
    return rejected


def test_that_a_reported_estimator_reset_lets_its_one_jump_through():
    """Real PX4 SIH reset its yaw by 7.7° 13 s after arming (EKF2's in-flight alignment; its
    ODOMETRY.reset_counter counts it); a GPS reset moves the position. A 1 m jump is never
    plausible (0.26 m at most after the 0.25 s cap) and would hold the flight."""
    s = _armed()
    s.gate.note_estimator_reset(s.t + 0.01)  # the counter changed with the sample stamped then
    assert _fly_jumped(s, 1.0, yaw=0.3, north=1.0) == []
    assert s.gate.reset_jumps == 2  # one position, one attitude
    # one jump per reported reset: the next one is rejected again
    assert len([w for w in _fly_jumped(s, 0.5, yaw=0.3, north=2.0) if "position" in w]) == 25


def test_that_a_reset_reported_after_its_jump_explains_the_samples_rejected_before_it():
    """Real PX4 (2026-12-20, brisk sign(s)): EKF2's yaw reset came in ATTITUDE_QUATERNION 48 ms
    before the 10 Hz ODOMETRY that counted it; the samples in between were rejected as jumps."""
    # Arrange: a 0.5 rad yaw jump, reported 3 samples (60 ms) after it began
    s = _armed()
    before = _fly_jumped(s, 0.06, yaw=0.5)
    assert len(before) == 3 and all("attitude" in w for w in before)
    # Act
    explained = s.gate.note_estimator_reset(s.t - 0.05)  # stamped at the jump
    after = _fly_jumped(s, 0.5, yaw=0.5)
    # Assert: those three are explained (all armed), the reset's jump is consumed and the
    # stream flows on the new yaw; the explained ones are no longer a rejected run
    assert explained == (3, 3)
    assert after == [] and s.gate.reset_jumps == 1 and s.gate.reset_explained == 3
    assert not s.gate.unexplained_rejections()


def test_that_a_late_reset_report_explains_a_jump_that_already_passed_on_its_own():
    # Arrange: 0.3 rad passes after 2 rejections (the allowance grows); then the report
    s = _armed()
    assert len(_fly_jumped(s, 0.2, yaw=0.3)) == 2
    # Act
    explained = s.gate.note_estimator_reset(s.t - 0.15)
    # Assert: the 2 are explained; the reference (already on the new yaw) is kept
    assert explained == (2, 2) and _fly_jumped(s, 0.2, yaw=0.3) == []
    # ...and the reset's one jump is spent on them: a further jump is rejected
    assert len(_fly_jumped(s, 0.06, yaw=0.9)) >= 2


def test_that_a_reset_report_explains_only_rejections_within_its_window():
    s = _armed()
    assert len(_fly_jumped(s, 0.06, yaw=0.5)) == 3
    s.t += 1.0                                 # the report comes a second later (vehicle time)
    assert s.gate.note_estimator_reset(s.t) == (0, 0)
    assert s.gate.unexplained_rejections() is False  # the run was looked at, and is gone
    assert s.gate.reset_explained == 0


def test_that_without_a_reported_reset_the_same_jumps_are_rejected():
    s = _armed()
    rejected = _fly_jumped(s, 0.5, yaw=0.3, north=1.0)
    assert len([w for w in rejected if "position" in w]) == 25  # for good: the flight holds
    # the attitude allowance grows while nothing is accepted (α dt²/8): 0.3 rad passes 60 ms on
    assert len([w for w in rejected if "attitude" in w]) == 2
    assert s.gate.reset_jumps == 0


def test_that_a_reported_reset_covers_only_its_window():
    s = _armed()
    s.gate.note_estimator_reset(s.t)
    assert _fly_jumped(s, 1.0) == []  # no jump came with it
    assert len([w for w in _fly_jumped(s, 0.2, north=1.0) if "position" in w]) == 10
    assert s.gate.reset_jumps == 0


def test_that_on_the_ground_a_clock_that_speeds_up_is_followed_not_locked_out():
    """A mock compiling its kernels in a fresh cache runs at 2x of its 3x for its first 3 s,
    then at 3x: the rate measured on the slow start dates every later sample ahead. Before,
    rejected samples never re-measured the clock and nothing was accepted again (CI: 'no
    telemetry to stream setpoints against within 63.6 s')."""
    s = Stream(PlausibilityGate(), rate=2.0)
    s.fly(3.0 * 2.0)
    assert abs(s.gate.clock.rate - 2.0) < 0.01
    t_switch, local_switch = s.t, s.rx(s.t)
    s.rate, s.offset = 3.0, local_switch - t_switch / 3.0  # same moment, now 3x
    s.rejected.clear()
    s.fly(3.0 * 3.0)  # 3 s of ours
    late = s.rejected[:]
    s.rejected.clear()
    s.fly(1.0 * 3.0)
    assert s.rejected == [], late[-3:]
    assert abs(s.gate.clock.rate - 3.0) < 0.03


def _replay_real_px4_clock() -> tuple[PlausibilityGate, list[str], int]:
    """Real PX4 v1.16 SIH's clock as `fly` saw it (tests/fixtures/README.md): every position
    and attitude sample's time_boot_ms against its arrival, the gate armed when PX4 said so.
    Only the clock is replayed: the vehicle is put at rest, so any rejection is the clock's."""
    path = Path(__file__).parent.parent / "fixtures" / "px4-1.16-sih-clock.csv.gz"
    with gzip.open(path, "rt") as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))][1:]
    gate = PlausibilityGate()
    rejected = []
    for rx_s, t_ms, kind, armed in rows:
        gate.active = armed == "1"
        t, rx = int(t_ms) / 1000.0, 1000.0 + float(rx_s)
        why = (gate.check_position(t, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), rx) if kind == "p"
               else gate.check_attitude(t, _roll(0.0), (0.0, 0.0, 0.0), rx))
        if why is not None:
            rejected.append(why)
    return gate, rejected, len(rows)


def test_that_real_px4_sih_whose_clock_catches_up_mid_flight_is_never_rejected():
    """Campaign 2026-12-25, PX4 payload step, its own controller: PX4 SIH's clock ran at 0.972
    of ours for 30 s, then at 0.987. Against the rate measured on the ground every later sample
    looked dated ahead: 88 genuine samples rejected, the flight ended as implausible telemetry.
    A clock behind real time may catch up by 1 / rate - 1; that is now allowed for."""
    gate, rejected, n = _replay_real_px4_clock()
    assert n > 2000
    assert abs(gate.clock.rate - 0.972) < 0.004
    assert rejected == [], rejected[:3]
    assert gate.clock.unevenness >= 1.0 / gate.clock.rate - 1.0


def test_that_a_clock_behind_real_time_may_catch_up_to_it_but_not_run_past_it():
    """Rate 0.97 measured, then 1.0 (real time, its fastest) passes; then 1.06 of ours, past
    real time, is a clock no simulator runs: it is caught as dated ahead."""
    s = _armed(rate=0.97)
    t_switch, local_switch = s.t, s.rx(s.t)
    s.rate, s.offset = 1.0, local_switch - t_switch
    s.fly(20.0)
    assert s.rejected == []
    t_switch, local_switch = s.t, s.rx(s.t)
    s.rate, s.offset = 1.06, local_switch - t_switch / 1.06
    s.fly(10.0)
    assert any("ahead of what its arrival allows" in w for w in s.rejected)


def test_that_a_real_time_clock_gets_no_catch_up_allowance():
    s = _armed(rate=1.0)
    assert s.gate.clock.unevenness < 0.01
    assert s.gate.clock.drift < s.gate.limits.clock_drift + 0.01



class RisingDelay(Stream):
    """A machine getting busier while the clocks are being related: every sample's delay rises
    by `rise_s` over local [0.25, 0.75) s after the first sample, then stays."""

    def __init__(self, gate: PlausibilityGate, rate: float, rise_s: float, seed: int) -> None:
        super().__init__(gate, rate, seed)
        self.t0, self.rise_s = self.t, rise_s

    def rx(self, t: float) -> float:
        since = (t - self.t0) / self.rate
        return super().rx(t) + self.rise_s * min(1.0, max(0.0, (since - 0.25) / 0.5))


def test_that_a_speedup_3_mock_armed_while_the_machine_gets_busier_is_never_rejected():
    """Loaded run 6 (2026-12-25): a speed-up 3 mock, armed 0.73 s after its first sample, was
    measured at 2.971 and 136 genuine samples were rejected as dated ahead. Here: rises of 4,
    8 and 12 ms, 3 seeds each, armed at 0.75 s, flown 30 s. Frozen at arming from two
    one-window slopes, the rate was 2.92-2.97 and 7 of the 9 flights were locked out (every
    later sample rejected); measured on over ~1 s slopes until 4 are in, 2.974-3.001 and none."""
    for rise_s in (0.004, 0.008, 0.012):
        for seed in (7, 8, 9):
            s = RisingDelay(PlausibilityGate(), rate=3.0, rise_s=rise_s, seed=seed)
            s.fly(0.75 * 3.0)
            s.gate.active = True
            s.fly(30.0 * 3.0)
            assert s.rejected == [], (rise_s, seed, len(s.rejected), s.rejected[:1])
            assert abs(s.gate.clock.rate - 3.0) < 0.03, (rise_s, seed)
            assert s.gate.clock.settled
