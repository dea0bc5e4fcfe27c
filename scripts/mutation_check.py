#!/usr/bin/env python3
"""Mutation check of the safety code: does a test fail when a safety decision is broken?

Each mutation flips one comparison (or drops one call) in asmc_offboard/flight/safety.py, the pilot's use
of it (flight/pilot.py) or the session's stale-telemetry / link-loss decisions (session.py), its
hand-back (handback.py, the table in types.py), its setpoint streams (stream.py), and who flies the
vehicle (the takeover watch in ownership.py, its use in session.py, the link's relinquish latch in
link/shared.py), one at a time, and runs the tests that cover that code. A mutation is *killed* when
at least one of them fails (or times out). Every mutation must be killed.

The mutations are applied to a private copy of the repository (by default the committed HEAD,
exported with ``git archive``; ``--source worktree`` copies the working tree instead), never to
the checkout itself, so other people's test runs in the checkout are not disturbed. The copy is
restored after each mutation (try/finally, Ctrl-C included) and deleted at the end unless
``--keep``.

    .venv/bin/python scripts/mutation_check.py            # all mutations, markdown table
    .venv/bin/python scripts/mutation_check.py -k stale   # only mutations whose id contains 'stale'
    .venv/bin/python scripts/mutation_check.py --list     # the mutations, nothing run

Exit status: 0 every mutation killed, 1 a mutation survived, 2 the unmutated tests fail or a
mutation's source text is not found (the code moved on: update MUTATIONS).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

SAFETY_TESTS = ("tests/flight/test_safety.py", "tests/flight/test_session_closed_loop.py",
                "tests/cli/test_fly_exit_codes.py")
SESSION_TESTS = ("tests/flight/test_session.py", "tests/cli/test_fly_exit_codes.py",
                 "tests/flight/test_session_closed_loop.py", "tests/flight/test_safety.py")
PILOT_TESTS = ("tests/flight/test_safety.py", "tests/flight/test_session_closed_loop.py",
               "tests/cli/test_fly_exit_codes.py")
# who flies the vehicle: the watch, the session's use of it, and the link's relinquish latch
OWNERSHIP_TESTS = ("tests/flight/test_ownership.py", "tests/flight/test_takeover_e2e.py")
RELINQUISH_TESTS = ("tests/link/test_relinquish_latch.py",)


@dataclass(frozen=True)
class Mutation:
    id: str
    file: str
    find: str          # exact source text (must occur exactly once)
    replace: str
    what: str
    tests: tuple[str, ...]


def _m(id_, file, find, replace, what, tests=None):
    default = {"asmc_offboard/flight/safety.py": SAFETY_TESTS,
               "asmc_offboard/flight/session.py": SESSION_TESTS,
               "asmc_offboard/flight/types.py": SESSION_TESTS,  # the hand-back table
               "asmc_offboard/flight/handback.py": SESSION_TESTS,
               "asmc_offboard/flight/stream.py": SESSION_TESTS,
               "asmc_offboard/flight/pilot.py": PILOT_TESTS,
               "asmc_offboard/flight/ownership.py": OWNERSHIP_TESTS,
               "asmc_offboard/link/shared.py": RELINQUISH_TESTS}[file]
    return Mutation(id_, file, find, replace, what, tuple(tests or default))


S, SE, OB = "asmc_offboard/flight/safety.py", "asmc_offboard/flight/session.py", "asmc_offboard/flight/pilot.py"
TY = "asmc_offboard/flight/types.py"
HB, ST = "asmc_offboard/flight/handback.py", "asmc_offboard/flight/stream.py"
OW, LS = "asmc_offboard/flight/ownership.py", "asmc_offboard/link/shared.py"
MUTATIONS: list[Mutation] = [
    # ---- safety.py: the limits themselves
    _m("fence-lo-inclusive", S, "if p < lo or p > hi:", "if p <= lo or p > hi:",
       "geofence lower bound: < becomes <="),
    _m("fence-hi-inclusive", S, "if p < lo or p > hi:", "if p < lo or p >= hi:",
       "geofence upper bound: > becomes >="),
    _m("fence-no-lo", S, "if p < lo or p > hi:", "if p > hi:", "geofence lower bound dropped"),
    _m("fence-no-hi", S, "if p < lo or p > hi:", "if p < lo:", "geofence upper bound dropped"),
    _m("fence-no-z", S,
       'fence = ((limits.geofence_x_m, "x"), (limits.geofence_y_m, "y"), (limits.geofence_z_m, "z"))',
       'fence = ((limits.geofence_x_m, "x"), (limits.geofence_y_m, "y"))',
       "geofence z axis not checked"),
    _m("fence-limit-swapped", S, "limit = lo if p < lo else hi", "limit = hi if p < lo else lo",
       "geofence breach reports the wrong bound"),
    _m("tilt-inclusive", S, "if tilt > limits.max_tilt_rad:", "if tilt >= limits.max_tilt_rad:",
       "tilt: > becomes >="),
    _m("tilt-flipped", S, "if tilt > limits.max_tilt_rad:", "if tilt < limits.max_tilt_rad:",
       "tilt: > becomes <"),
    _m("tilt-roll-only", S, "math.cos(roll_rad) * math.cos(pitch_rad)", "math.cos(roll_rad)",
       "tilt ignores pitch"),
    _m("speed-inclusive", S, "if speed > limits.max_speed_m_s:",
       "if speed >= limits.max_speed_m_s:", "speed: > becomes >="),
    _m("speed-flipped", S, "if speed > limits.max_speed_m_s:", "if speed < limits.max_speed_m_s:",
       "speed: > becomes <"),
    _m("speed-max-component", S, "speed = float(np.linalg.norm(vel_enu_m_s))",
       "speed = float(np.max(np.abs(vel_enu_m_s)))", "speed is the largest component, not the norm"),
    _m("minalt-always", S, "if airborne and z < limits.min_altitude_m:",
       "if z < limits.min_altitude_m:", "minimum altitude also during takeoff and land"),
    _m("minalt-not-airborne", S, "if airborne and z < limits.min_altitude_m:",
       "if not airborne and z < limits.min_altitude_m:", "minimum altitude only on the ground"),
    _m("minalt-inclusive", S, "if airborne and z < limits.min_altitude_m:",
       "if airborne and z <= limits.min_altitude_m:", "minimum altitude: < becomes <="),
    _m("minalt-flipped", S, "if airborne and z < limits.min_altitude_m:",
       "if airborne and z > limits.min_altitude_m:", "minimum altitude: < becomes >"),
    # ---- flight/pilot.py: how the pilot feeds the limits
    _m("pilot-airborne-always", OB,
       "airborne = seg.kind not in (SegmentKind.TAKEOFF, SegmentKind.LAND)", "airborne = True",
       "min-altitude applied in takeoff and land too"),
    _m("pilot-airborne-in-land", OB,
       "airborne = seg.kind not in (SegmentKind.TAKEOFF, SegmentKind.LAND)",
       "airborne = seg.kind not in (SegmentKind.TAKEOFF,)", "min-altitude applied in land"),
    _m("pilot-fence-absolute", OB,
       "breach = check_limits(self.mission.safety, pos - self.origin_enu_m, vel",
       "breach = check_limits(self.mission.safety, pos, vel",
       "limits checked in the autopilot's frame, not relative to the arming origin"),
    _m("pilot-origin-zero", OB, "self.origin_enu_m = np.array(tel.pos_enu_m, dtype=float)",
       "self.origin_enu_m = np.zeros(3)", "mission origin not where the vehicle armed"),
    _m("pilot-no-thrust-antiwindup", OB,
       "self.outer.hold_integrators()  # anti-windup: hold ∫e and Γ̂ while thrust saturates",
       "pass", "thrust saturation does not hold the outer integrators"),
    # ---- session.py, handback.py, stream.py: decisions and hand-back
    _m("session-breach-ignored", SE, "if out.breach is not None:", "if False:",
       "a breach reported by the pilot does not end the flight"),
    _m("session-stale-not-detected", SE, "self._stale()\n                break",
       "break", "a telemetry timeout is not classified (no LINK_LOST / STALE reason)"),
    _m("stale-hb-flipped", SE, "if hb > self.options.stale_after_s:",
       "if hb < self.options.stale_after_s:", "heartbeat age test inverted"),
    _m("stale-always-link-lost", SE, "if hb > self.options.stale_after_s:", "if True:",
       "stale telemetry with a live heartbeat treated as link loss"),
    _m("stale-never-link-lost", SE, "if hb > self.options.stale_after_s:", "if False:",
       "a dead heartbeat treated as stale telemetry"),
    _m("handback-breach-land", TY, "ExitReason.SAFETY_BREACH: FlightMode.HOLD,",
       "ExitReason.SAFETY_BREACH: FlightMode.LAND,", "breach hands back into LAND"),
    _m("handback-stale-land", TY, "ExitReason.STALE_TELEMETRY: FlightMode.HOLD,",
       "ExitReason.STALE_TELEMETRY: FlightMode.LAND,", "stale telemetry hands back into LAND"),
    _m("handback-lost-hold", TY, "ExitReason.LINK_LOST: FlightMode.LAND,",
       "ExitReason.LINK_LOST: FlightMode.HOLD,", "link loss hands back into HOLD"),
    _m("handback-finished-hold", TY, "ExitReason.FINISHED: FlightMode.LAND,",
       "ExitReason.FINISHED: FlightMode.HOLD,", "a finished mission hands back into HOLD"),
    _m("handback-interrupted-hold", TY, "ExitReason.INTERRUPTED: FlightMode.LAND,",
       "ExitReason.INTERRUPTED: FlightMode.HOLD,", "Ctrl-C hands back into HOLD"),
    _m("handback-error-hold", TY, "ExitReason.ERROR: FlightMode.LAND,",
       "ExitReason.ERROR: FlightMode.HOLD,", "an exception hands back into HOLD"),
    _m("handback-skipped", HB, "if not armed_by_us and not (armed and arm_requested):",
       "if True:", "no hand-back at all"),
    _m("handback-someone-elses", HB, "if not armed_by_us and not (armed and arm_requested):",
       "if not armed_by_us and not armed:",
       "a vehicle armed by someone else is handed back (LAND over the pilot)", tests=OWNERSHIP_TESTS),
    _m("lost-excludes-stale", HB,
       "lost = reason in (ExitReason.LINK_LOST, ExitReason.STALE_TELEMETRY)",
       "lost = reason in (ExitReason.LINK_LOST,)", "stale telemetry handled as a live link"),
    _m("lost-never", HB, "lost = reason in (ExitReason.LINK_LOST, ExitReason.STALE_TELEMETRY)",
       "lost = False", "a lost link handled as a live one"),
    _m("lost-healthy-kept", HB, "link.set_healthy(False)", "pass",
       "companion heartbeat not stopped after a link loss"),
    _m("handback-no-hover-stream", HB,
       "if not lost:\n            stream = SetpointStream(",
       "if False:\n            stream = SetpointStream(",
       "no hover setpoints while the hand-back mode is confirmed"),
    _m("handback-set-mode-dropped", HB,
       "await link.set_mode(mode, timeout_s=timeout_s, confirm=not lost)", "pass",
       "the hand-back mode is never requested"),
    _m("handback-confirm-always", HB, "confirm=not lost)", "confirm=True)",
       "after a link loss the hand-back waits for a confirmation"),
    _m("handback-long-timeout", HB, "timeout_s = opt.lost_link_mode_timeout_s if lost else opt.command_timeout_s",
       "timeout_s = opt.command_timeout_s", "after a link loss the hand-back waits the full timeout"),
    _m("hover-idle-thrust", ST,
       "return AttitudeTarget(sp.level, thrust if armed else idle_thrust_norm, sp.q_enu_flu)",
       "return AttitudeTarget(sp.level, idle_thrust_norm, sp.q_enu_flu)",
       "hand-back stream sends idle instead of hover thrust"),
    _m("land-wait-dropped", HB, "await self._wait_disarmed(opt.land_timeout_s)", "pass",
       "no wait for the disarm after LAND"),
    _m("land-wait-every-reason", HB,
       "and reason in (ExitReason.FINISHED, ExitReason.INTERRUPTED)):", "):",
       "waits for the disarm after an error or link loss too"),
    _m("land-wait-disarm-unseen", HB,
       "if tel is not None and not tel.armed:\n                return",
       "if False:\n                return", "the land wait never sees the disarm"),
    _m("ctrlc-first-aborts-wait", SE, "if self.phase is Phase.HANDING_BACK:\n"
       "            self._handback.abort_wait()", "if True:\n            self._handback.abort_wait()",
       "the first Ctrl-C already aborts the land wait"),
    _m("ctrlc-second-ignored", HB,
       "while time.monotonic() < deadline and not self._abort_wait:",
       "while time.monotonic() < deadline:", "a second Ctrl-C does not cut the land wait"),
    _m("engage-ctrlc-ignored", SE, "if self._stop_reason is not None:\n"
       "            self.result.reason = self._stop_reason",
       "if False:\n            self.result.reason = self._stop_reason",
       "Ctrl-C while engaging does not stop the arming"),
    _m("engage-stale-ignored", ST,
       "tel = await self._last_known(stale_check=self.phase() in ENGAGING_PHASES)",
       "tel = await self._last_known(stale_check=False)",
       "stale telemetry while engaging does not abort"),
    # ---- ownership.py, session.py, handback.py, link/shared.py: the operator always wins
    _m("own-armed-ignored", OW, "if self.armed is not None and state.armed is not self.armed:",
       "if False:", "an unrequested disarm (or arm) is not a takeover"),
    _m("own-mode-ignored", OW, "elif self.mode is not None and state.mode is not self.mode:",
       "elif False:", "another mode is not a takeover"),
    _m("own-disarm-as-mode", OW,
       "kind = TakeoverKind.DISARMED if self.armed else TakeoverKind.ARMED",
       "kind = TakeoverKind.MODE_CHANGED", "a disarm reported as a mode change"),
    _m("own-checks-after-stop", OW, "if not self.active or self.takeover is not None:",
       "if self.takeover is not None:", "the hand-back's own mode request counted as a takeover"),
    _m("own-reports-every-heartbeat", OW, "if not self.active or self.takeover is not None:",
       "if not self.active:", "a takeover reported again at every heartbeat"),
    _m("session-no-relinquish", SE, "self.link.relinquish(takeover.describe())  # first",
       "pass  # first", "the link keeps sending after a takeover", tests=OWNERSHIP_TESTS),
    _m("session-no-flying-watch", SE,
       "self._watch.expect(Phase.FLYING.value, offboard_mode(link.autopilot), True)", "pass",
       "no takeover check while flying", tests=OWNERSHIP_TESTS),
    _m("session-no-arming-watch", SE,
       "self._watch.expect(Phase.ARMING.value, offboard, True if self._found_armed else None)",
       "self._watch.stop()", "no takeover check while arming", tests=OWNERSHIP_TESTS),
    _m("session-armed-accepted", SE, "if self._found_armed and not opt.take_over_armed:",
       "if False:", "an armed vehicle is grabbed without --take-over-armed", tests=OWNERSHIP_TESTS),
    _m("session-takeover-overwritten", SE,
       "if self.taken_over:  # whatever the last cycle said", "if False:",
       "a takeover's reason overwritten by the cycle that was in flight", tests=OWNERSHIP_TESTS),
    _m("session-takeover-handed-back", HB,
       "if reason in TAKEN_OVER or link.relinquished is not None:", "if False:",
       "the vehicle is handed back (LAND/HOLD) over the operator's mode", tests=OWNERSHIP_TESTS),
    _m("link-setpoints-not-withheld", LS,
       "if self._relinquished is None:\n            return False\n        self._setpoints_withheld",
       "if True:\n            return False\n        self._setpoints_withheld",
       "a relinquished link still sends setpoints"),
    _m("link-commands-not-guarded", LS,
       "if self._relinquished is not None:\n            raise ControlRelinquished",
       "if False:\n            raise ControlRelinquished",
       "a relinquished link still sends commands"),
    _m("hover-range-inclusive", SE, "if not 0.0 < self.hover_thrust_norm < 1.0:",
       "if not 0.0 <= self.hover_thrust_norm <= 1.0:", "hover thrust 0 or 1 accepted"),
    _m("hover-range-unchecked", SE, "if not 0.0 < self.hover_thrust_norm < 1.0:", "if False:",
       "hover thrust outside (0, 1) accepted"),
]


def export_copy(dest: Path, source: str) -> None:
    """The repository's product and tests at `dest`: HEAD via git archive, or the working tree."""
    if source == "head":
        archive = subprocess.run(["git", "-C", str(REPO), "archive", "HEAD"], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    else:
        for name in ("asmc_offboard", "sitl_mock", "tests", "configs", "pyproject.toml"):
            src = REPO / name
            if src.is_dir():
                shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns(
                    "__pycache__", "*.pyc", ".pytest_cache"))
            else:
                shutil.copy2(src, dest / name)


def run_tests(copy: Path, tests: tuple[str, ...], timeout_s: float) -> tuple[bool, str, float]:
    """(all passed, the first failing test id or a reason, wall seconds)."""
    env = dict(os.environ, PYTHONPATH=str(copy), HYPOTHESIS_PROFILE="ci")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "-m", "not e2e and not sitl", "-o", "timeout=120", "--rootdir", str(copy), *tests]
    t0 = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return False, f"(timed out after {timeout_s:.0f} s)", time.monotonic() - t0
    wall = time.monotonic() - t0
    if proc.returncode == 0:
        return True, "", wall
    if proc.returncode == 5:   # pytest ran no test: nothing could kill it, so it survives
        return True, "(no test ran: the mutation's tests are all e2e or deselected)", wall
    m = re.search(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, re.MULTILINE)
    if m:
        return False, m.group(1), wall
    if "Timeout" in proc.stdout:
        return False, "(test timeout)", wall
    return False, f"(pytest exit {proc.returncode})", wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", default="", help="only mutations whose id contains this")
    ap.add_argument("--source", choices=["head", "worktree"], default="head",
                    help="what to mutate: the committed HEAD (default) or the working tree")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copy")
    ap.add_argument("--timeout", type=float, default=600.0, help="per mutation, seconds")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if args.k in m.id]
    if args.list:
        for m in chosen:
            print(f"{m.id:<28} {m.file:<26} {m.what}")
        return 0
    copy = Path(tempfile.mkdtemp(prefix="asmc-mutation-"))
    rows: list[tuple[Mutation, bool, str, float]] = []
    try:
        export_copy(copy, args.source)
        missing = []
        for m in chosen:
            n = (copy / m.file).read_text(encoding="utf-8").count(m.find)
            if n != 1:
                missing.append(f"{m.id}: source text found {n} times in {m.file}")
        if missing:
            print("mutation sources out of date:\n  " + "\n  ".join(missing), file=sys.stderr)
            return 2
        # compile the numba kernels for the copy once, then the unmutated tests must pass
        subprocess.run([sys.executable, "-m", "asmc_offboard.warmup"], cwd=copy, check=True,
                       env=dict(os.environ, PYTHONPATH=str(copy)), capture_output=True)
        union = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
        ok, first, wall = run_tests(copy, union, args.timeout)
        print(f"unmutated: {'pass' if ok else 'FAIL ' + first} ({wall:.0f} s)", file=sys.stderr)
        if not ok:
            return 2
        for i, m in enumerate(chosen, 1):
            path = copy / m.file
            original = path.read_text(encoding="utf-8")
            try:
                path.write_text(original.replace(m.find, m.replace), encoding="utf-8")
                ok, first, wall = run_tests(copy, m.tests, args.timeout)
            finally:
                path.write_text(original, encoding="utf-8")
            rows.append((m, not ok, first, wall))
            print(f"[{i}/{len(chosen)}] {m.id}: {'killed by ' + first if not ok else 'SURVIVED'}"
                  f" ({wall:.0f} s)", file=sys.stderr)
    finally:
        if args.keep:
            print(f"copy kept at {copy}", file=sys.stderr)
        else:
            shutil.rmtree(copy, ignore_errors=True)
    print("| # | mutation | file | what | killed | killing test |")
    print("|---|---|---|---|---|---|")
    for i, (m, killed, first, _) in enumerate(rows, 1):
        print(f"| {i} | `{m.id}` | {m.file} | {m.what} | {'yes' if killed else '**no**'} | "
              f"{first.replace('|', '/') if killed else '—'} |")
    survived = [m.id for m, killed, _, _ in rows if not killed]
    print(f"\n{len(rows) - len(survived)}/{len(rows)} mutations killed"
          + (f"; survived: {', '.join(survived)}" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
