"""Mission actions flown end to end: the offboard controller against the mock vehicle in its own
process, over real sockets (tests/e2e_flight.py). A parameter set mid-flight and its effect on
the flight (PX4 SIH_MASS +30 %: the ASMC's Γ̂z moves by Δm·g / m_nominal and the thrust by
Δm·g), refusals with on_refused continue and hold (exit code 6), the gripper and servo acks, a
parameter the vehicle does not have (refused before arming, exit 2) and the parameters read back
from the mock after restore_params."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from e2e_flight import CONTROLLER, OFFBOARD, VEHICLE, Mock

from asmc_offboard.cli import main
from asmc_offboard.cli.fly_cmd import connect_with_retry
from asmc_offboard.errors import MissionError
from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.modes import AutopilotKind, FlightMode
from asmc_offboard.mission import compile_mission

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(150)]

G = 9.81
HOVER = [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},   # 0 - 3.75 s
         {"kind": "hold", "duration_s": 12.0},                        # 3.75 - 15.75 s
         {"kind": "land", "speed_m_s": 0.5}]
SAFETY = {"geofence_enu_m": {"x": [-2, 2], "y": [-2, 2], "z": [-0.5, 3]}, "max_tilt_deg": 30}


def _doc(name: str, actions: list, **top) -> dict:
    return {"name": name, "safety": SAFETY, "segments": HOVER, "actions": actions, **top}


async def _fly_and_read(mock: Mock, doc: dict, log_dir, read: tuple[str, ...]):
    """Fly ``doc``, then read ``read`` back from the vehicle over the same link."""
    mission = compile_mission(doc, f"{doc['name']}.yaml")
    link = await connect_with_retry(mock.url, 60.0, None, str(log_dir / TLOG_NAME))
    try:
        result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD, log_dir,
                                      handle_signals=False, controller=CONTROLLER,
                                      vehicle=VEHICLE)
        after = {name: await link.get_param(name, 3.0) for name in read}
    finally:
        await link.close()
    return result, after


def _window_mean(d: dict, key: str, t0: float, t1: float) -> float:
    t = d["t_mission_s"]
    return float(np.mean(d[key][(t >= t0) & (t < t1)]))


async def test_that_a_30_percent_payload_moves_gamma_hat_z_by_its_weight_and_is_restored(
        tmp_path):
    # the ideal vehicle: the estimate's change can be compared with the physics exactly
    mock = Mock(AutopilotKind.PX4, tmp_path, ideal=True)
    try:
        doc = _doc("payload", [{"at_s": 6.0, "set_param": {"name": "SIH_MASS", "value": 1.3}}])
        result, after = await _fly_and_read(mock, doc, tmp_path, ("SIH_MASS",))
    finally:
        mock.stop()
    assert result.reason is ExitReason.FINISHED, result.detail
    d, meta = read_flight_log(tmp_path)
    (rec,) = meta["actions"]
    assert rec["kind"] == "set_param" and rec["what"] == "SIH_MASS=1.3"
    assert rec["result"] == "accepted" and rec["detail"] == "PARAM_VALUE SIH_MASS = 1.3"
    assert rec["due_s"] == 6.0 and rec["sent_s"] <= rec["ack_s"]
    # sent in the first cycle at or after it is due (a wall bound would be the machine's: at
    # speed-up 3 a 33 ms stall of the loop is 0.1 s of mission time)
    first_due = float(d["t_mission_s"][d["t_mission_s"] >= 6.0][0])
    assert rec["sent_s"] == pytest.approx(first_due, abs=1e-6), (rec["sent_s"], first_due)
    # measured 2026-12-25 (speed-up 3): ΔΓ̂z = -2.9430 m/s², Δthrust = 1.9129 N; physics
    # Δm g / m0 = 0.3 g = 2.943 m/s², Δm g = 0.195 kg x 9.81 = 1.913 N
    d_gamma = _window_mean(d, "gamma_hat_z", 12.0, 15.0) - _window_mean(d, "gamma_hat_z", 4.5, 6.0)
    d_thrust = _window_mean(d, "thrust_n", 12.0, 15.0) - _window_mean(d, "thrust_n", 4.5, 6.0)
    assert d_gamma == pytest.approx(-0.3 * G, rel=0.02)
    assert d_thrust == pytest.approx(0.3 * VEHICLE.mass_kg * G, rel=0.02)
    ez = d["pos_z_m"] - d["ref_z_m"]
    t = d["t_mission_s"]
    dip = float(np.min(ez[(t > 6.0) & (t < 10.0)]))
    assert -0.2 < dip < -0.05   # it sags (measured -0.11 m) and recovers:
    assert np.max(np.abs(ez[(t > 12.0) & (t < 15.0)])) < 0.01
    # restore_params: the value read before the flight, set back and read back from the mock
    assert meta["params_restored"] == [{"name": "SIH_MASS", "value": 1.0, "result": "accepted",
                                        "detail": ""}]
    assert after == {"SIH_MASS": 1.0}
    events = mock.events()
    assert any("param SIH_MASS = 1.3" in e for e in events)
    assert any("disturbance: true mass 1.3 x nominal" in e for e in events)


async def test_that_refused_actions_with_on_refused_continue_are_logged_and_the_flight_goes_on(
        tmp_path):
    mock = Mock(AutopilotKind.PX4, tmp_path, ideal=True)
    try:
        doc = _doc("refused", [
            {"at_s": 5.0, "gripper": "release"},                 # PX4: no gripper enabled
            {"at_segment": 2, "servo": {"channel": 9, "pwm": 1900}},   # PX4 has no DO_SET_SERVO
            {"at_s": 7.0, "set_param": {"name": "SIH_MASS", "value": 200.0}},  # out of range
        ], on_refused="continue")
        result, after = await _fly_and_read(mock, doc, tmp_path, ("SIH_MASS",))
    finally:
        mock.stop()
    assert result.reason is ExitReason.FINISHED
    _, meta = read_flight_log(tmp_path)
    got = [(a["what"], a["result"]) for a in meta["actions"]]
    assert got == [("gripper release", "refused"), ("servo 9 pwm 1900", "refused"),
                   ("SIH_MASS=200", "refused")]
    assert "MAV_RESULT_UNSUPPORTED" in meta["actions"][0]["detail"]
    assert meta["actions"][1]["due_s"] == pytest.approx(15.75, abs=1e-3)  # segment 2's start
    assert "vehicle kept 1.0" in meta["actions"][2]["detail"]
    assert after == {"SIH_MASS": 1.0}


def test_that_a_refused_action_with_on_refused_hold_holds_and_exits_6_restoring_what_was_set(
        tmp_path, capsys):
    mock = Mock(AutopilotKind.PX4, tmp_path, ideal=True)
    mission = tmp_path / "hold.yaml"
    mission.write_text(yaml.safe_dump(_doc("hold", [
        {"at_s": 5.0, "set_param": {"name": "SIH_T_MAX", "value": 4.5}},
        {"at_s": 6.0, "gripper": "grab"},
    ], on_refused="hold")))
    try:
        code = main(["fly", str(mission), "--connect", mock.url, "--quiet",
                     "--log", str(tmp_path / "log")])
        out = capsys.readouterr()
    finally:
        mock.stop()
    assert code == 6, out.out + out.err
    meta = json.loads((tmp_path / "log" / "meta.json").read_text())
    assert meta["exit_reason"] == ExitReason.ACTION_REFUSED.value == "action_refused"
    assert meta["exit_detail"].startswith("action 1 gripper grab refused")
    assert meta["handback_mode"] == FlightMode.HOLD.value
    assert [a["result"] for a in meta["actions"]] == ["accepted", "refused"]
    assert meta["params_restored"][0]["name"] == "SIH_T_MAX"
    assert meta["params_restored"][0]["result"] == "accepted"
    assert "exit: action_refused" in out.out
    assert "-- action 1 gripper grab: refused" in out.err
    rows = mock.rows()
    assert rows[-1]["mode"] == "AUTO.LOITER"            # held where it was
    assert any("param SIH_T_MAX = 5" in e for e in mock.events())   # restored in the air


async def test_that_gripper_and_servo_commands_are_acknowledged(tmp_path):
    mock = Mock(AutopilotKind.ARDUPILOT, tmp_path, ideal=True)
    try:
        doc = _doc("payload-release", [
            {"at_s": 0.0, "set_param": {"name": "GRIP_ENABLE", "value": 1}},
            {"at_segment": 1, "gripper": "release"},
            {"at_s": 8.0, "servo": {"channel": 9, "pwm": 1900}},
        ])
        result, after = await _fly_and_read(mock, doc, tmp_path, ("GRIP_ENABLE",))
    finally:
        mock.stop()
    assert result.reason is ExitReason.FINISHED
    _, meta = read_flight_log(tmp_path)
    assert [a["result"] for a in meta["actions"]] == ["accepted"] * 3
    assert meta["actions"][1]["detail"] == "COMMAND_ACK MAV_RESULT_ACCEPTED"
    assert meta["actions"][1]["due_s"] == pytest.approx(3.75, abs=1e-3)
    events = mock.events()
    assert any(e.endswith("gripper 1 release") for e in events)
    assert any(e.endswith("servo 9 pwm 1900") for e in events)
    assert after == {"GRIP_ENABLE": 0}     # restored: an integer parameter, sent as one


async def test_that_a_parameter_the_vehicle_lacks_refuses_the_mission_before_arming(tmp_path):
    mock = Mock(AutopilotKind.PX4, tmp_path, ideal=True)
    try:
        doc = _doc("wrong-autopilot", [{"at_s": 5.0, "set_param": {"name": "SIM_WIND_SPD",
                                                                   "value": 5.0}}])
        with pytest.raises(MissionError) as err:
            await _fly_and_read(mock, doc, tmp_path, ())
    finally:
        mock.stop()
    text = str(err.value)
    assert text.startswith("wrong-autopilot.yaml: action 0 (set_param): key 'set_param.name'")
    assert "has no parameter SIM_WIND_SPD" in text
    assert not any("armed" in e for e in mock.events())


async def test_that_an_integer_parameter_refuses_a_fraction_before_arming(tmp_path):
    mock = Mock(AutopilotKind.ARDUPILOT, tmp_path, ideal=True)
    try:
        doc = _doc("fraction", [{"at_s": 5.0, "set_param": {"name": "SIM_ENGINE_FAIL",
                                                            "value": 1.5}}])
        with pytest.raises(MissionError, match=r"key 'set_param.value'.*integer parameter"):
            await _fly_and_read(mock, doc, tmp_path, ())
    finally:
        mock.stop()
