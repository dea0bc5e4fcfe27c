"""Judge hover flights (benchmarks/missions/hover_300s.yaml) by the real-autopilot acceptance:
no breach, every outer channel's Ĉ ends below half its cap, max |e| over the hold at most 0.3 m.

    .venv/bin/python scripts/hover_report.py LOG_DIR [LOG_DIR ...] [--config configs/controller.yaml]

One markdown row per flight log (`fly --log DIR`): outcome, hold duration, max and RMS of the 3-D
position error over the hold segment, per-axis RMS, Ĉ max / end per channel against its cap.
Exit code 1 if any flight misses a criterion.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from asmc_offboard.config import load_controller
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER
from asmc_offboard.flight.log import SEGMENT_KIND_CODES, read_flight_log
from asmc_offboard.mission import SegmentKind

MAX_ERROR_M = 0.3
C_HAT_END_FRACTION = 0.5


def judge(log_dir: Path, caps: dict[str, float]) -> tuple[str, bool]:
    data, meta = read_flight_log(log_dir)
    hold = data["segment_kind"] == SEGMENT_KIND_CODES[SegmentKind.HOLD]
    if not hold.any():
        return f"| {log_dir.name} | {meta.get('exit_reason')} | no hold segment flown | | | | |", False
    e = np.stack([data[f"err_{a}_m"][hold] for a in "xyz"], axis=1)
    norm = np.linalg.norm(e, axis=1)
    t = data["t_mission_s"][hold]
    c_end = {a: float(data[f"c_hat_{a}"][-1]) for a in "xyz"}
    c_max = {a: float(np.nanmax(data[f"c_hat_{a}"])) for a in "xyz"}
    finished = meta.get("exit_reason") == "finished"
    ok_c = all(c_end[a] < C_HAT_END_FRACTION * caps[a] for a in "xyz")
    ok_e = float(norm.max()) <= MAX_ERROR_M
    rms_axes = " / ".join(f"{v:.3f}" for v in np.sqrt(np.mean(e ** 2, axis=0)))
    chat = " / ".join(f"{c_max[a]:.2f}, {c_end[a]:.2f} (cap {caps[a]:g})" for a in "xyz")
    ok = finished and ok_c and ok_e
    return (f"| {log_dir.name} | {meta.get('exit_reason')} | {t[-1] - t[0]:.0f} s | "
            f"{norm.max():.3f} | {np.sqrt(np.mean(norm ** 2)):.3f} | {rms_axes} | {chat} | "
            f"{'met' if ok else 'NOT met'} |"), ok


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("logs", nargs="+", type=Path)
    p.add_argument("--config", type=Path, default=DEFAULT_CONTROLLER,
                   help="controller config flown (default: the bundled controller.yaml)")
    args = p.parse_args(argv)
    ctrl = load_controller(args.config)
    caps = {a: ctrl.asmc.channel(a).c_hat_max for a in "xyz"}
    print("| flight | outcome | hold | max \\|e\\| [m] | RMS \\|e\\| [m] | RMS x / y / z [m] | "
          "Ĉ max, end: x / y / z | criteria |")
    print("|---|---|---|---|---|---|---|---|")
    all_ok = True
    for d in args.logs:
        line, ok = judge(d, caps)
        print(line)
        all_ok &= ok
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
