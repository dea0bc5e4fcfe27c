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
velocity step 0.37 m/s, the largest attitude step 0.23 rad. At 50 Hz the gate allows 0.15 m,
1.15 m/s and 0.40 rad: about 6x, 3x and 1.7x those.
A slow walk of a spoofed position (under the margin per sample) is not caught here: that is
what pinning and signing are for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlausibilityLimits:
    max_accel_m_s2: float = 20.0  # what a multirotor's estimate can do between samples
    pos_margin_m: float = 0.15  # allowed innovation beyond what the accelerations explain
    vel_margin_m_s: float = 0.75
    max_rate_rad_s: float = 5.0  # attitude change rate bound (rate loops clip near 3.8 rad/s)
    att_margin_rad: float = 0.3
    # The time over which the allowances grow is capped, so that a persistent offset never
    # becomes "plausible" merely because enough time has passed since the last good sample.
    max_gap_s: float = 0.25
    clock_back_s: float = 0.01  # a vehicle clock going back more than this is implausible
    hold_after_s: float = 0.2  # wall time with nothing plausible before the flight holds
    resync_after_s: float = 0.5  # on the ground: how long a jump must persist to be a reset

    def __post_init__(self) -> None:
        for name in ("max_accel_m_s2", "pos_margin_m", "vel_margin_m_s", "max_rate_rad_s",
                     "att_margin_rad", "max_gap_s", "clock_back_s", "hold_after_s",
                     "resync_after_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"plausibility {name} = {v!r}; allowed: a finite number > 0")


def _norm3(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def quat_angle_rad(q1: tuple[float, ...], q2: tuple[float, ...]) -> float:
    """Rotation angle between two unit quaternions (w, x, y, z), 0..π."""
    n1 = math.sqrt(sum(v * v for v in q1))
    n2 = math.sqrt(sum(v * v for v in q2))
    dot = abs(sum(a * b for a, b in zip(q1, q2))) / (n1 * n2)
    return 2.0 * math.acos(min(1.0, dot))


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
        self.active = False  # set from the vehicle's armed state
        self.resets = 0  # references replaced on the ground after a persistent jump
        self.conflict: str | None = None  # set (for good) when two streams were seen at once
        self._ref: dict[str, tuple] = {}  # kind -> (t, value...) of the last accepted sample
        self._candidate: dict[str, tuple] = {}  # kind -> (since_t, t, value...) on the ground

    def _dt(self, t_s: float, t_ref: float) -> tuple[float, float, str | None]:
        """(dt, dt capped at max_gap_s, why it is implausible or None)."""
        dt = t_s - t_ref
        if dt < -self.limits.clock_back_s:
            return 0.0, 0.0, f"vehicle clock went back {-dt:.3f} s"
        dt = max(dt, 0.0)
        return dt, min(dt, self.limits.max_gap_s), None

    def _position_why(self, ref: tuple, t_s: float, pos: tuple[float, ...],
                      vel: tuple[float, ...]) -> str | None:
        """The position must follow from the reference by the trapezoid of the two velocities
        (exact for constant acceleration); what varying acceleration adds is at most
        A·dt²/8, plus the estimate's own noise (the margin)."""
        lim = self.limits
        dt, dt_c, why = self._dt(t_s, ref[0])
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

    def _attitude_why(self, ref: tuple, t_s: float, q: tuple[float, ...]) -> str | None:
        lim = self.limits
        dt, dt_c, why = self._dt(t_s, ref[0])
        if why is not None:
            return why
        angle = quat_angle_rad(q, ref[1])
        allowed = lim.att_margin_rad + lim.max_rate_rad_s * dt_c
        if angle > allowed:
            return (f"attitude turned {math.degrees(angle):.0f}° in {dt * 1000:.0f} ms "
                    f"(allowed {math.degrees(allowed):.0f}°)")
        return None

    def _judge(self, kind: str, sample: tuple, why_of) -> str | None:  # noqa: ANN001
        ref = self._ref.get(kind)
        why = None if ref is None else why_of(ref, *sample)
        cand = self._candidate.get(kind)
        if why is None:
            self._ref[kind] = sample
            if cand is not None:  # a second stream may be running beside this one
                self._candidate[kind] = (*cand[:2], True, *cand[3:])
            return None
        if self.active:
            return why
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
                self._ref[kind] = sample  # a reset of the estimate, before take-off
                self.resets += 1
                return None
            self._candidate[kind] = (since, sample[0], interleaved, *sample[1:])
        else:
            self._candidate[kind] = (sample[0], sample[0], False, *sample[1:])
        return why

    def check_position(self, t_s: float, pos: tuple[float, ...], vel: tuple[float, ...]
                       ) -> str | None:
        """None if plausible (it becomes the reference), else why not."""
        return self._judge("pos", (t_s, tuple(pos), tuple(vel)), self._position_why)

    def check_attitude(self, t_s: float, q: tuple[float, ...]) -> str | None:
        return self._judge("att", (t_s, tuple(q)), self._attitude_why)
