"""The operator always wins, on REAL PX4 and ArduPilot SITL at real time (marked `sitl`).

The product flies the rising circle with the real CLI in its own process; an operator on the
autopilot's second link (PX4: its GCS port, udp 14550; ArduPilot: SERIAL1, tcp 5762) switches the
mode 12 s after arming, as a ground station would, or triggers the autopilot's own failsafe
(PX4: a geofence ceiling with GF_ACTION Return; ArduPilot: a sagging battery with BATT_FS_LOW_ACT
RTL). The product must exit 5 with the takeover, send nothing after the HEARTBEAT that showed it
(from its tlog), and the operator's mode must hold until the vehicle is on the ground or the
test ends. Also: a vehicle a pilot has armed and flown is refused (exit 2) and keeps flying.

    .venv/bin/python -m pytest -m sitl -v -s tests/sitl/test_takeover.py
"""

from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest_mock import Client
from sitl_autopilots import ArduPilotSitl, Autopilot, Px4Sitl, fly_argv

from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.link.base import COMPANION_COMPONENT_ID
from asmc_offboard.link.modes import (
    AutopilotKind,
    FlightMode,
    decode_mode,
    encode_mode,
    mode_label,
    offboard_mode,
)
from asmc_offboard.link.params import encode_param_value

pytestmark = [pytest.mark.sitl, pytest.mark.e2e, pytest.mark.timeout(600)]

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "configs" / "missions" / "rising_circle.yaml"
OPERATOR_URL = {"px4": "udpin:127.0.0.1:14550", "ardupilot": "tcp:127.0.0.1:5762"}
KIND = {"px4": AutopilotKind.PX4, "ardupilot": AutopilotKind.ARDUPILOT}
DO_SET_MODE, ARM_DISARM, NAV_TAKEOFF = 176, 400, 22
TAKE_OVER_AFTER_S = 12.0     # after arming, as the measurements did
HOLD_WATCH_S = 15.0          # how long after fly exits the operator's mode is watched
REACTION_BOUND_S = 0.3       # the HEARTBEAT that showed the change -> our last setpoint


def _need(cls: type[Autopilot]) -> None:
    why = cls.missing()
    if why:
        pytest.skip(why)


def connect_operator(name: str, timeout_s: float = 60.0) -> Client:
    """A GCS on the autopilot's second link; ArduPilot's SERIAL1 refuses clients until SERIAL0
    (the product's) has one, so this retries."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            c = Client(OPERATOR_URL[name])
            c.hello(timeout_s=10.0)
            return c
        except (OSError, AssertionError):
            if time.monotonic() > deadline:
                raise
            time.sleep(1.0)


def set_param(c: Client, kind: AutopilotKind, name: str, value: float, ptype: int) -> None:
    c.param_set(name, encode_param_value(value, ptype, kind), ptype, timeout_s=5.0)


@dataclass
class Watch:
    """What the operator saw of the vehicle's HEARTBEATs (component 1)."""

    kind: AutopilotKind
    armed_at: float | None = None
    modes: list[tuple[float, int, bool]] = field(default_factory=list)  # (wall, custom, armed)

    def see(self, c: Client, duration_s: float) -> None:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            m = c.recv(0.05)
            if m is None or m.get_type() != "HEARTBEAT" or m.get_srcComponent() != 1:
                continue
            armed = bool(m.base_mode & 128)
            self.modes.append((time.monotonic(), int(m.custom_mode), armed))
            if armed and self.armed_at is None:
                self.armed_at = time.monotonic()


def tlog_after_takeover(kind: AutopilotKind, tlog: Path, taken: FlightMode | None):
    """(first vehicle HEARTBEAT out of the offboard mode after flying, our messages after it,
    our last SET_ATTITUDE_TARGET), times from the tlog."""
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(tlog))
    flying, hb, ours_after, last_sp = False, None, [], None
    while (m := conn.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        if m.get_srcComponent() == COMPANION_COMPONENT_ID:
            if m.get_type() == "SET_ATTITUDE_TARGET":
                last_sp = m._timestamp
            if hb is not None:
                ours_after.append(m)
        elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            mode = decode_mode(kind, m.custom_mode)
            if mode is offboard_mode(kind) and m.base_mode & 128:
                flying = True
            elif flying and hb is None and (taken is None or mode is taken):
                hb = m
    return hb, ours_after, last_sp


def fly_and_take_over(tmp_path: Path, ap: Autopilot, name: str, act, prepare=None):
    """Fly the rising circle; ``act(op)`` runs TAKE_OVER_AFTER_S after arming. Returns (exit
    code, meta, output, the operator's watch, wall time of the act)."""
    kind = KIND[name]
    log = tmp_path / "log"
    argv = fly_argv(type(ap), MISSION, log)
    op = None
    if name == "px4":          # PX4's GCS link is there from boot
        op = connect_operator(name)
        if prepare is not None:
            prepare(op)
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, text=True)
    try:
        if op is None:
            op = connect_operator(name)
            if prepare is not None:
                prepare(op)
        watch = Watch(kind)
        acted = None
        while proc.poll() is None:
            watch.see(op, 0.2)
            if acted is None and watch.armed_at is not None and \
                    time.monotonic() - watch.armed_at >= TAKE_OVER_AFTER_S:
                act(op)
                acted = time.monotonic()
        watch.see(op, HOLD_WATCH_S)   # the operator's mode must hold after fly has gone
        out = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        if op is not None:
            op.close()
    _, meta = read_flight_log(log)
    return proc.returncode, meta, out, watch, acted


def check_takeover(tmp_path: Path, name: str, rc: int, meta: dict, out: str, watch: Watch,
                   acted: float | None, taken: FlightMode, first: FlightMode | None = None) -> str:
    """``taken``: the mode that must hold to the end; ``first``: the one the product yields at
    (default the same; PX4's failsafes Hold first for COM_FAIL_ACT_T)."""
    kind = KIND[name]
    assert acted is not None, "the flight ended before the operator acted: " + out[-2000:]
    assert rc == 5, out[-3000:]
    assert meta["exit_reason"] == "operator_takeover" and meta["handback_mode"] is None
    hb, ours_after, last_sp = tlog_after_takeover(kind, tmp_path / "log" / TLOG_NAME,
                                                  first or taken)
    assert hb is not None, "no HEARTBEAT with the new mode in the tlog"
    commands = [m.get_type() for m in ours_after
                if m.get_type() in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PARAM_SET",
                                    "SET_ATTITUDE_TARGET")]
    assert commands == [], commands
    reaction = last_sp - hb._timestamp
    assert reaction <= REACTION_BOUND_S
    # the operator's mode (or, for the failsafe, the autopilot's) held to the end
    settle = 1.5 if first is None else 7.0   # PX4's failsafe: its Hold delay, then the action
    after = [(t, c, a) for t, c, a in watch.modes if t >= acted + settle]
    assert after, "no HEARTBEAT seen after the takeover"
    assert all(decode_mode(kind, c) is taken or not a for _, c, a in after), \
        [mode_label(kind, c) for _, c, _ in after]
    landed = not after[-1][2]
    return (f"{name} -> {mode_label(kind, hb.custom_mode)}: exit {rc}, last setpoint "
            f"{reaction * 1000:+.0f} ms after the HEARTBEAT, {len(ours_after)} messages from us "
            f"after it (companion heartbeats only), mode held {after[-1][0] - after[0][0]:.1f} s"
            f"{' until disarmed on the ground' if landed else ''}; detail: {meta['exit_detail']}")


OPERATOR_CASES = [(cls, mode, run) for cls in (Px4Sitl, ArduPilotSitl)
                  for mode in (FlightMode.RETURN, FlightMode.HOLD) for run in (1, 2, 3)]


@pytest.mark.parametrize("ap_cls, taken, run", OPERATOR_CASES,
                         ids=[f"{c.name}-{m.value}-{r}" for c, m, r in OPERATOR_CASES])
def test_that_an_operators_mode_ends_the_flight_on_a_real_autopilot(tmp_path, ap_cls, taken,
                                                                      run):
    _need(ap_cls)
    kind = KIND[ap_cls.name]
    cmd = encode_mode(kind, taken)

    def switch(op: Client) -> None:
        op.mav.command_long_send(1, 1, DO_SET_MODE, 0, cmd.param1_base_mode,
                                 cmd.param2_custom_mode, cmd.param3_custom_sub_mode, 0, 0, 0, 0)

    with ap_cls(log_path=tmp_path / f"{ap_cls.name}.log") as ap:
        rc, meta, out, watch, acted = fly_and_take_over(tmp_path, ap, ap_cls.name, switch)
    print("\n" + check_takeover(tmp_path, ap_cls.name, rc, meta, out, watch, acted, taken))


def test_that_px4s_geofence_failsafe_is_yielded_to(tmp_path):
    _need(Px4Sitl)
    kind = AutopilotKind.PX4

    def fence(op: Client) -> None:   # 12 s in: a ceiling below the vehicle, Return on breach
        set_param(op, kind, "GF_ACTION", 3, 6)
        set_param(op, kind, "GF_MAX_VER_DIST", 1.2, 9)

    with Px4Sitl(log_path=tmp_path / "px4.log") as ap:
        rc, meta, out, watch, acted = fly_and_take_over(tmp_path, ap, "px4", fence)
    # PX4 1.16 holds for COM_FAIL_ACT_T (5 s) before its Return: the product yields at the Hold
    print("\n" + check_takeover(tmp_path, "px4", rc, meta, out, watch, acted, FlightMode.RETURN,
                                first=FlightMode.HOLD))


def test_that_ardupilots_battery_failsafe_is_yielded_to(tmp_path):
    _need(ArduPilotSitl)
    kind = AutopilotKind.ARDUPILOT

    def sag(op: Client) -> None:     # the battery sags below BATT_LOW_VOLT (10.5 V)
        set_param(op, kind, "SIM_BATT_VOLTAGE", 10.0, 9)

    ap = ArduPilotSitl(log_path=tmp_path / "ardupilot.log",
                       extra_params={"BATT_FS_LOW_ACT": 2, "BATT_LOW_TIMER": 1})
    with ap:
        rc, meta, out, watch, acted = fly_and_take_over(tmp_path, ap, "ardupilot", sag)
    line = check_takeover(tmp_path, "ardupilot", rc, meta, out, watch, acted, FlightMode.RETURN)
    print("\n" + line)
    assert "Battery" in meta["exit_detail"]


def test_that_a_vehicle_a_pilot_flies_is_refused_on_real_px4(tmp_path):
    _need(Px4Sitl)
    with Px4Sitl(log_path=tmp_path / "px4.log"):
        op = connect_operator("px4")
        try:   # the pilot takes off (AUTO.TAKEOFF) and holds there
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline:
                if op.ack(ARM_DISARM, 1.0, timeout_s=3.0) == 0:
                    break
                time.sleep(1.0)
            op.ack(NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan"))
            time.sleep(8.0)
            argv = fly_argv(Px4Sitl, MISSION, tmp_path / "log")
            proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=120,
                                  stdin=subprocess.DEVNULL)
            watch = Watch(AutopilotKind.PX4)
            watch.see(op, 3.0)
        finally:
            op.close()
    out = proc.stdout + proc.stderr
    print(f"\npx4 armed by a pilot: exit {proc.returncode}; {out.strip().splitlines()[-1]}")
    assert proc.returncode == 2 and "already armed" in out, out[-2000:]
    assert watch.modes and all(a for _, _, a in watch.modes)          # still flying
    assert all(decode_mode(AutopilotKind.PX4, c) is not FlightMode.OFFBOARD
               for _, c, _ in watch.modes)
