"""How close genuine telemetry came to the plausibility gate's limits, from flight tlogs.

    .venv/bin/python scripts/gate_residuals.py logs/<flight>/flight.tlog [...]

For every consecutive pair of the autopilot's position (LOCAL_POSITION_NED) and attitude
(ATTITUDE_QUATERNION, else ATTITUDE) samples it prints the residual each check of
`asmc_offboard/link/plausibility.py` measures, as a fraction of what the gate allows for that
pair (1.0 = at the limit): position innovation, velocity step, body-rate step and attitude
residual after the body-rate prediction, plus the claimed-time lead over the least-delayed
sample. The tlog's timestamps are the link's receive times. Only the armed part of the flight
is judged (the gate is what holds a flight). Used to fit the margins (docs/security.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict

from pymavlink import mavutil

from asmc_offboard.link.plausibility import PlausibilityLimits, quat_angle_rad, rotate_by_body_rates


def _norm(a, b):  # noqa: ANN001, ANN202
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def residuals(path: str, lim: PlausibilityLimits) -> dict[str, list[tuple[float, float, float]]]:
    """kind -> [(residual, allowed, time_boot_s)] over the armed flight."""
    conn = mavutil.mavlink_connection(path)
    out: dict[str, list] = defaultdict(list)
    armed, sysid = False, None
    prev_pos = prev_att = None
    use_quat = False
    while (msg := conn.recv_match()) is not None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.type not in (6, 18):  # not a GCS or a companion
            sysid = sysid or msg.get_srcSystem()
            if msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & 128)
                if not armed:
                    prev_pos = prev_att = None
            continue
        if sysid is None or msg.get_srcSystem() != sysid or not armed:
            continue
        t = msg.time_boot_ms / 1000.0 if hasattr(msg, "time_boot_ms") else None
        if kind == "LOCAL_POSITION_NED":
            cur = (t, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz))
            if prev_pos is not None and cur[0] > prev_pos[0]:
                dt = cur[0] - prev_pos[0]
                dt_c = min(dt, lim.max_gap_s)
                pred = tuple(p + 0.5 * (v0 + v1) * dt
                             for p, v0, v1 in zip(prev_pos[1], prev_pos[2], cur[2]))
                out["position m"].append((_norm(cur[1], pred),
                                          lim.pos_margin_m + lim.max_accel_m_s2 * dt_c ** 2 / 8,
                                          t))
                out["velocity m/s"].append((_norm(cur[2], prev_pos[2]),
                                            lim.vel_margin_m_s + lim.max_accel_m_s2 * dt_c, t))
            prev_pos = cur
        elif kind in ("ATTITUDE_QUATERNION", "ATTITUDE"):
            if kind == "ATTITUDE_QUATERNION":
                use_quat = True
                q = (msg.q1, msg.q2, msg.q3, msg.q4)
            elif use_quat:
                continue
            else:
                cr, sr = math.cos(msg.roll / 2), math.sin(msg.roll / 2)
                cp, sp = math.cos(msg.pitch / 2), math.sin(msg.pitch / 2)
                cy, sy = math.cos(msg.yaw / 2), math.sin(msg.yaw / 2)
                q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
            cur = (t, q, (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
            if prev_att is not None and cur[0] > prev_att[0]:
                dt = cur[0] - prev_att[0]
                dt_c = min(dt, lim.max_gap_s)
                out["body rates rad/s"].append(
                    (_norm(cur[2], prev_att[2]),
                     lim.rate_margin_rad_s + lim.max_ang_accel_rad_s2 * dt_c, t))
                mean = tuple(0.5 * (a + b) for a, b in zip(cur[2], prev_att[2]))
                angle = quat_angle_rad(cur[1], rotate_by_body_rates(prev_att[1], mean, dt))
                out["attitude rad"].append(
                    (angle, lim.att_margin_rad + lim.rate_margin_rad_s * dt_c
                     + lim.max_ang_accel_rad_s2 * dt_c ** 2 / 8, t))
            prev_att = cur
    return out


def _quantile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tlogs", nargs="+")
    args = ap.parse_args(argv)
    lim = PlausibilityLimits()
    print(f"{'flight':40s} {'check':18s} {'n':>6s} {'max':>8s} {'p99':>8s} "
          f"{'max/allowed':>11s} {'at t_boot':>9s}")
    for path in args.tlogs:
        for kind, rows in residuals(path, lim).items():
            if not rows:
                continue
            worst = max(rows, key=lambda r: r[0] / r[1])
            print(f"{path[-40:]:40s} {kind:18s} {len(rows):6d} {max(r[0] for r in rows):8.4f} "
                  f"{_quantile([r[0] for r in rows], 0.99):8.4f} {worst[0] / worst[1]:11.3f} "
                  f"{worst[2]:9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
