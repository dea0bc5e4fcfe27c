"""A physical-plausibility gate on incoming telemetry (pure math; see docs/security.md).

Without signing anyone who can reach the companion's port can claim the autopilot's ids. Address
pinning (in the pymavlink backend) drops such packets from anywhere but the autopilot's address;
this gate catches what still gets through, or an estimator that jumps: a position, velocity or
attitude sample the vehicle cannot have reached from the last accepted one within the time
between them. Such a sample is dropped and counted, never flown on; if nothing plausible has
arrived for `PlausibilityLimits.hold_after_s` the link raises `ImplausibleTelemetry` and the
session ends the flight into HOLD.

On the ground a jump that persists (samples that agree with each other, and nothing plausible
in between, for `PlausibilityLimits.resync_after_s`) is taken as an estimator reset and becomes
the new reference, so a reset before take-off (GPS fusion starting, an EKF origin being set)
does not stop a flight that has not begun. Forged samples interleaved with the real ones never
qualify: two self-consistent streams that disagree for that long set ``conflict``, and the
session refuses to arm (whichever of them is real, the mission origin cannot be trusted).

Defaults come from real SITL logs (docs/security.md, 13 flights of 2026-12-14): the largest
innovation |p_k − p_{k−1} − (v_{k−1} + v_k)·dt/2| seen was 0.024 m (PX4 SIH, 50 Hz), the largest
velocity step 0.37 m/s. At 50 Hz the gate allows 0.10 m and 0.9 m/s: about 4x and 2.4x those.
The attitude is predicted by the body rates the vehicle reports, so a brisk manoeuvre (a real
quad rolls at 5-10 rad/s) passes while a forged attitude must stay within 0.1 rad of it.

Every sample's claimed time (time_boot_ms) is checked against its arrival time
(link/vehicle_clock.py): a sample dated ahead of what its arrival allows is rejected, and the
time over which the allowances grow is never more than our own clock allows, so a forger
cannot buy allowance by dating its samples into the future.
A slow walk of a spoofed position (under the margin per sample) is not caught here: that is
what pinning and signing are for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from asmc_offboard.link.vehicle_clock import VehicleClock


class _RejectedRun(NamedTuple):
    """The last run of rejections of one kind, for a reset reported after it."""

    newest: tuple  # the newest rejected sample (t, value..., rx)
    count: int  # rejections in the run
    active: int  # of them while active (armed)
    open: bool  # nothing of this kind accepted since


@dataclass(frozen=True)
class PlausibilityLimits:
    max_accel_m_s2: float = 20.0  # what a multirotor's estimate can do between samples
    pos_margin_m: float = 0.10  # allowed innovation beyond what the accelerations explain
    vel_margin_m_s: float = 0.5
    # attitude: predicted from the last one by the body rates the vehicle reports
    att_margin_rad: float = 0.1  # residual beyond what the rates explain
    max_ang_accel_rad_s2: float = 400.0  # how fast the body rates can change
    rate_margin_rad_s: float = 2.0  # body-rate noise (vibration) beyond that
    max_rate_rad_s: float = 10.0  # attitude change rate bound for a sample without rates
    # The time over which the allowances grow is capped, so that a persistent offset never
    # becomes "plausible" merely because enough time has passed since the last good sample.
    max_gap_s: float = 0.25
    # a vehicle clock going back more than this (our seconds: x the rate in vehicle seconds)
    # is implausible
    clock_back_s: float = 0.05
    # claimed time vs arrival (link/vehicle_clock.py): how far ahead of the genuine stream's
    # least-delayed sample a claim may be (local s), and how fast that may drift armed (s/s)
    clock_lead_s: float = 0.03
    clock_drift: float = 0.005
    hold_after_s: float = 0.2  # wall time with nothing plausible before the flight holds
    # after the autopilot reports an estimator reset (PX4's ODOMETRY.reset_counter), one jumped
    # sample of each kind within this much vehicle time becomes the new reference
    reset_window_s: float = 0.5
    # vehicle seconds per local second when known (the bundled mock's --speedup; a simulator
    # that may fall behind it but never runs ahead); None: measured on the ground
    clock_rate: float | None = None
    resync_after_s: float = 0.5  # on the ground: how long a jump must persist to be a reset

    def __post_init__(self) -> None:
        for name in ("max_accel_m_s2", "pos_margin_m", "vel_margin_m_s", "att_margin_rad",
                     "max_ang_accel_rad_s2", "rate_margin_rad_s", "max_rate_rad_s",
                     "max_gap_s", "clock_back_s", "clock_lead_s", "clock_drift",
                     "hold_after_s", "resync_after_s", "reset_window_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"plausibility {name} = {v!r}; allowed: a finite number > 0")
        if self.clock_rate is not None and not (math.isfinite(self.clock_rate)
                                                and self.clock_rate > 0):
            raise ValueError(f"plausibility clock_rate = {self.clock_rate!r}; allowed: None "
                             "(measured) or a finite number > 0")
        if self.clock_back_s < self.clock_lead_s:
            raise ValueError(f"plausibility clock_back_s = {self.clock_back_s!r} must be >= "
                             f"clock_lead_s = {self.clock_lead_s!r}: a sample accepted while "
                             "dated ahead would otherwise lock the genuine stream out")


def _norm3(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def quat_angle_rad(q1: tuple[float, ...], q2: tuple[float, ...]) -> float:
    """Rotation angle between two unit quaternions (w, x, y, z), 0..π."""
    n1 = math.sqrt(sum(v * v for v in q1))
    n2 = math.sqrt(sum(v * v for v in q2))
    dot = abs(sum(a * b for a, b in zip(q1, q2))) / (n1 * n2)
    return 2.0 * math.acos(min(1.0, dot))


def _quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def rotate_by_body_rates(q: tuple[float, ...], rates_rad_s: tuple[float, ...],
                         dt_s: float) -> tuple[float, ...]:
    """q (w, x, y, z; body to world) turned by constant body rates (rad/s) for dt_s (s)."""
    rx, ry, rz = (r * dt_s for r in rates_rad_s)
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        return tuple(q)
    s = math.sin(0.5 * angle) / angle
    return _quat_mul(q, (math.cos(0.5 * angle), rx * s, ry * s, rz * s))


_KIND_NAMES = {"pos": "position", "att": "attitude"}


class PlausibilityGate:
    """Accept or reject position and attitude samples against the last accepted ones.

    Every sample is judged, armed or not. The difference is what a jump leads to:
    - armed (``active``): it stays rejected; the assembler then holds the flight;
    - on the ground: it is accepted as an estimator reset once samples that agree with each
      other (and not with the old reference) have kept coming for ``resync_after_s`` of vehicle
      time with no plausible sample in between. If plausible samples did come in between, two
      streams claim to be the autopilot (one forged, as from the autopilot's own address):
      ``conflict`` says so, and the flight must not begin.
    """

    def __init__(self, limits: PlausibilityLimits | None = None) -> None:
        self.limits = limits or PlausibilityLimits()
        self.clock = VehicleClock(self.limits.clock_lead_s, self.limits.clock_drift,
                                  self.limits.clock_rate)
        self._active = False
        self.resets = 0  # references replaced on the ground after a persistent jump
        self.dated_ahead = 0  # samples rejected for claiming a time their arrival disallows
        self.reset_jumps = 0  # jumps accepted because the autopilot reported an estimator reset
        self._reset_until: dict[str, float] = {}  # kind -> vehicle time a reported reset covers
        # kind -> (newest rejected sample, rejections, of them while active, still open) of the
        # last run of rejections; open: nothing accepted after it. A reset reported after its
        # jumped samples arrived explains them, even once the stream has passed on its own
        self._rejected_run: dict[str, _RejectedRun] = {}
        self.reset_explained = 0  # rejections a later-reported reset explained (not forged)
        self.conflict: str | None = None  # set (for good) when two streams were seen at once
        # kind -> (t, value..., rx) of the last accepted sample
        self._ref: dict[str, tuple] = {}
        self._candidate: dict[str, tuple] = {}  # kind -> (since_t, t, value..., rx) on the ground

    @property
    def active(self) -> bool:
        """Set from the vehicle's armed state; armed, the clocks' relation is kept."""
        return self._active

    @active.setter
    def active(self, armed: bool) -> None:
        self._active = bool(armed)
        self.clock.frozen = self._active

    def _dt(self, t_s: float, rx_s: float | None, ref: tuple) -> tuple[float, float, str | None]:
        """(dt for the prediction, dt for the allowances (capped), why implausible or None).

        dt is the vehicle-clock time since the reference, but never more than the local time
        since the reference was sent allows: a sample dated far ahead buys no allowance."""
        t_ref, rx_ref = ref[0], ref[-1]
        dt = t_s - t_ref
        clock = self.clock
        if dt < -self.limits.clock_back_s * max(1.0, clock.rate or 1.0):
            return 0.0, 0.0, f"vehicle clock went back {-dt:.3f} s"
        if rx_s is not None and rx_ref is not None and clock.ready:
            rate = clock.rate or 1.0
            local = rx_s - clock.send_time(t_ref, rx_ref)
            dt = min(dt, rate * (max(0.0, local) + self.limits.clock_lead_s))
        else:  # nothing to check the claimed gap against: it buys no more than the cap
            dt = min(dt, self.limits.max_gap_s)
        return dt, min(abs(dt), self.limits.max_gap_s), None

    def _position_why(self, ref: tuple, t_s: float, pos: tuple[float, ...],
                      vel: tuple[float, ...], rx_s: float | None) -> str | None:
        """The position must follow from the reference by the trapezoid of the two velocities
        (exact for constant acceleration); what varying acceleration adds is at most
        A·dt²/8, plus the estimate's own noise (the margin)."""
        lim = self.limits
        dt, dt_c, why = self._dt(t_s, rx_s, ref)
        if why is not None:
            return why
        pred = tuple(p + 0.5 * (v0 + v1) * dt for p, v0, v1 in zip(ref[1], ref[2], vel))
        jump = _norm3(pos, pred)
        allowed = lim.pos_margin_m + lim.max_accel_m_s2 * dt_c * dt_c / 8.0
        if jump > allowed:
            return (f"position {jump:.2f} m away from where the vehicle could be after "
                    f"{dt * 1000:.0f} ms (allowed {allowed:.2f} m)")
        dv = _norm3(vel, ref[2])
        allowed_v = lim.vel_margin_m_s + lim.max_accel_m_s2 * dt_c
        if dv > allowed_v:
            return (f"velocity changed {dv:.2f} m/s in {dt * 1000:.0f} ms "
                    f"(allowed {allowed_v:.2f} m/s)")
        return None

    def _attitude_why(self, ref: tuple, t_s: float, q: tuple[float, ...],
                      rates: tuple[float, ...] | None, rx_s: float | None) -> str | None:
        """With body rates: the attitude must follow from the reference turned by the mean of
        the two samples' rates (what varying rates add is at most α·dt²/8, plus the rate noise
        over dt and the margin), and the rates may change by at most α·dt plus their noise.
        Without: it may turn by at most max_rate·dt plus the margin."""
        lim = self.limits
        dt, dt_c, why = self._dt(t_s, rx_s, ref)
        if why is not None:
            return why
        ref_rates = ref[2]
        if rates is None or ref_rates is None:
            angle = quat_angle_rad(q, ref[1])
            allowed = lim.att_margin_rad + lim.max_rate_rad_s * dt_c
            if angle > allowed:
                return (f"attitude turned {math.degrees(angle):.0f}° in {dt * 1000:.0f} ms "
                        f"(allowed {math.degrees(allowed):.0f}°)")
            return None
        else:
            dw = _norm3(rates, ref_rates)
            allowed_w = lim.rate_margin_rad_s + lim.max_ang_accel_rad_s2 * dt_c
            if dw > allowed_w:
                return (f"body rates changed {dw:.1f} rad/s in {dt * 1000:.0f} ms "
                        f"(allowed {allowed_w:.1f} rad/s)")
            mean = tuple(0.5 * (a + b) for a, b in zip(rates, ref_rates))
            angle = quat_angle_rad(q, rotate_by_body_rates(ref[1], mean, dt))
            allowed = (lim.att_margin_rad + lim.rate_margin_rad_s * dt_c
                       + lim.max_ang_accel_rad_s2 * dt_c * dt_c / 8.0)
        if angle > allowed:
            return (f"attitude {math.degrees(angle):.0f}° away from where the body rates "
                    f"turn it in {dt * 1000:.0f} ms (allowed {math.degrees(allowed):.0f}°)")
        return None

    def _clock_why(self, t_s: float, rx_s: float | None) -> str | None:
        if rx_s is None:
            return None
        lead = self.clock.lead(t_s, rx_s)
        if lead <= 0.0:
            return None
        self.dated_ahead += 1
        return (f"sample dated {lead + self.limits.clock_lead_s:.3f} s (our clock) ahead of what "
                f"its arrival allows (allowed {self.limits.clock_lead_s:.3f} s; vehicle clock "
                f"rate {self.clock.rate:.3f} of ours)")

    def note_estimator_reset(self, t_s: float) -> tuple[int, int]:
        """The autopilot says its estimate was reset at vehicle time ``t_s`` (a yaw alignment
        in flight, a GPS position reset): the next jumped sample of each kind within
        ``reset_window_s`` becomes the new reference instead of being rejected.

        The report may come after the jump itself (real PX4: EKF2's yaw reset arrived in
        ATTITUDE_QUATERNION 48 ms before the 10 Hz ODOMETRY that counted it): a kind whose
        samples have been rejected since its last accepted one, the newest of them within
        ``reset_window_s`` of ``t_s``, takes that newest one as its reference now, and those
        rejections count as explained. Returns (explained, of them while active), for the
        link's counters; the samples themselves were not flown on and stay dropped."""
        explained = explained_active = 0
        window = self.limits.reset_window_s
        for kind in _KIND_NAMES:
            run = self._rejected_run.pop(kind, None)
            if run is not None and abs(run.newest[0] - float(t_s)) <= window:
                if run.open:  # the stream is still held at the old reference: move it
                    self._ref[kind] = run.newest
                    if run.newest[-1] is not None:
                        self.clock.accepted(run.newest[0], run.newest[-1])
                    self._candidate.pop(kind, None)
                self._reset_until.pop(kind, None)
                self.reset_jumps += 1
                explained += run.count
                explained_active += run.active
            else:
                self._reset_until[kind] = float(t_s) + window
        self.reset_explained += explained
        return explained, explained_active

    def unexplained_rejections(self) -> bool:
        """True while some kind has had samples rejected since its last accepted one."""
        return any(run.open for run in self._rejected_run.values())

    def _rejected(self, kind: str, sample: tuple, why: str) -> str:
        """Remember a rejection for a reset reported after it (`note_estimator_reset`)."""
        run = self._rejected_run.get(kind)
        count, active = (run.count, run.active) if run is not None and run.open else (0, 0)
        self._rejected_run[kind] = _RejectedRun(sample, count + 1, active + int(self._active), True)
        return why

    def _accepted(self, kind: str, sample: tuple) -> None:
        """``sample`` is the new reference: a run of rejections before it is closed (kept for a
        late reset report)."""
        self._ref[kind] = sample
        run = self._rejected_run.get(kind)
        if run is not None and run.open:
            self._rejected_run[kind] = run._replace(open=False)
        if sample[-1] is not None:
            self.clock.accepted(sample[0], sample[-1])

    def _judge(self, kind: str, sample: tuple, why_of) -> str | None:  # noqa: ANN001
        why = self._clock_why(sample[0], sample[-1])
        if why is not None:
            if not self._active and sample[-1] is not None:
                # on the ground the clocks follow the vehicle whatever it claims: a mock that
                # started slowly (compiling its kernels) and then ran at its speed-up otherwise
                # had every later sample "dated ahead" and never re-measured (CI: no telemetry
                # accepted for 60 s)
                self.clock.accepted(sample[0], sample[-1])
            return why  # never a reference, nor a candidate reset
        ref = self._ref.get(kind)
        why = None if ref is None else why_of(ref, *sample)
        cand = self._candidate.get(kind)
        if why is not None and sample[0] <= self._reset_until.get(kind, -math.inf) and \
                not why.startswith("vehicle clock went back"):
            self._reset_until.pop(kind)  # one jump per reported reset
            self.reset_jumps += 1
            why = None
        if why is None:
            self._accepted(kind, sample)
            if cand is not None:  # a second stream may be running beside this one
                self._candidate[kind] = (*cand[:2], True, *cand[3:])
            return None
        if self.active:
            return self._rejected(kind, sample, why)
        # (since_t, last_t, plausible samples seen meanwhile, last sample...)
        if cand is not None and sample[0] - cand[1] <= self.limits.max_gap_s and \
                why_of((cand[1], *cand[3:]), *sample) is None:
            since, interleaved = cand[0], cand[2]
            if sample[0] - since >= self.limits.resync_after_s:
                self._candidate.pop(kind, None)
                if interleaved:  # two self-consistent streams: one of them is forged
                    self.conflict = (f"two {_KIND_NAMES[kind]} streams claim the autopilot's "
                                     f"ids and disagree ({why})")
                    return why
                self._accepted(kind, sample)  # a reset of the estimate, before take-off
                self.resets += 1
                return None
            self._candidate[kind] = (since, sample[0], interleaved, *sample[1:])
        else:
            self._candidate[kind] = (sample[0], sample[0], False, *sample[1:])
        return self._rejected(kind, sample, why)

    def check_position(self, t_s: float, pos: tuple[float, ...], vel: tuple[float, ...],
                       rx_s: float | None = None) -> str | None:
        """None if plausible (it becomes the reference), else why not.

        ``t_s``: the vehicle's clock (time_boot_ms / 1000); ``rx_s``: when it arrived
        (time.monotonic()); without it the claimed time alone is used (no clock check)."""
        return self._judge("pos", (t_s, tuple(pos), tuple(vel), rx_s), self._position_why)

    def check_attitude(self, t_s: float, q: tuple[float, ...],
                       rates_rad_s: tuple[float, ...] | None = None,
                       rx_s: float | None = None) -> str | None:
        """As `check_position`, for a unit quaternion (w, x, y, z; body to world) and the body
        rates (rad/s, body axes of the same convention) reported with it."""
        rates = None if rates_rad_s is None else tuple(float(v) for v in rates_rad_s)
        return self._judge("att", (t_s, tuple(q), rates, rx_s), self._attitude_why)
