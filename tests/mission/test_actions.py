"""Mission actions: the YAML form, its validation messages (file, action, key, allowed) and the
bundled disturbance missions."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from asmc_offboard.errors import MissionError
from asmc_offboard.mission import ActionKind, OnRefused, compile_mission, load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "configs" / "missions"
SEGMENTS = [{"kind": "takeoff", "altitude_m": 1.0},     # 0 - 3.75 s
            {"kind": "hold", "duration_s": 10.0},       # 3.75 - 13.75 s
            {"kind": "land"}]                           # 13.75 - 17.5 s


def doc(actions, **top) -> dict:
    return {"name": "t", "segments": [dict(s) for s in SEGMENTS], "actions": actions, **top}


def test_that_the_three_kinds_compile_with_their_times_and_names():
    m = compile_mission(doc([
        {"at_s": 5, "set_param": {"name": "SIH_MASS", "value": 1.3}},
        {"at_segment": 2, "gripper": "release"},
        {"at_s": 6.5, "servo": {"channel": 9, "pwm": 1900}},
        {"at_s": 7, "set_param": {"name": "SIM_ENGINE_FAIL", "value": 1}},
    ], on_refused="hold", restore_params=False), "m.yaml")
    a = m.actions.actions
    assert [x.kind for x in a] == [ActionKind.SET_PARAM, ActionKind.GRIPPER, ActionKind.SERVO,
                                   ActionKind.SET_PARAM]
    assert a[0].due_s == 5.0 and a[0].param_value == 1.3 and a[0].at_segment is None
    assert a[1].due_s == pytest.approx(m.segments[2].t0_s) and a[1].at_segment == 2
    assert [x.what for x in a] == ["SIH_MASS=1.3", "gripper release", "servo 9 pwm 1900",
                                   "SIM_ENGINE_FAIL=1"]
    assert isinstance(a[3].param_value, int)   # the YAML integer stays one
    assert m.actions.on_refused is OnRefused.HOLD and m.actions.restore_params is False
    assert m.actions.param_names == ("SIH_MASS", "SIM_ENGINE_FAIL")


def test_that_a_mission_without_actions_has_none_and_the_defaults():
    m = compile_mission({"segments": [dict(s) for s in SEGMENTS]}, "m.yaml")
    assert m.actions.actions == ()
    assert m.actions.on_refused is OnRefused.CONTINUE and m.actions.restore_params is True


ERROR_CASES = [
    ({"set_param": {"name": "SIH_MASS", "value": 1}},
     ["m.yaml", "action 0 (set_param)", "key 'at_s'", "give exactly one of at_s"]),
    ({"at_s": 1, "at_segment": 1, "gripper": "grab"},
     ["action 0 (gripper)", "key 'at_s'", "both given"]),
    ({"at_s": 99, "gripper": "grab"},
     ["action 0 (gripper)", "key 'at_s'", "99", "allowed a number in [0, 17.5]", "duration"]),
    ({"at_s": -1, "gripper": "grab"}, ["key 'at_s'", "-1"]),
    ({"at_segment": 3, "gripper": "grab"},
     ["action 0 (gripper)", "key 'at_segment'", "integer in [0, 2]"]),
    ({"at_segment": True, "gripper": "grab"}, ["key 'at_segment'", "True"]),
    ({"at_s": 1}, ["action 0", "key 'set_param'", "give exactly one of set_param, gripper, servo"]),
    ({"at_s": 1, "gripper": "grab", "servo": {"channel": 9, "pwm": 1500}},
     ["action 0", "found gripper, servo"]),
    ({"at_s": 1, "when": 3, "gripper": "grab"},
     ["action 0", "key 'when'", "unknown key; allowed: at_s, at_segment, set_param"]),
    ({"at_s": 1, "gripper": "open"},
     ["action 0 (gripper)", "key 'gripper'", "'open'", "allowed release or grab"]),
    ({"at_s": 1, "servo": {"channel": 0, "pwm": 1500}},
     ["action 0 (servo)", "key 'servo.channel'", "integer in [1, 32]"]),
    ({"at_s": 1, "servo": {"channel": 9, "pwm": 3000}},
     ["action 0 (servo)", "key 'servo.pwm'", "[500, 2500] (us)"]),
    ({"at_s": 1, "servo": {"channel": 9}}, ["action 0 (servo)", "key 'servo'", "pwm: integer"]),
    ({"at_s": 1, "set_param": {"name": "SIH_MASS"}},
     ["action 0 (set_param)", "key 'set_param'", "{name: PARAM_NAME"]),
    ({"at_s": 1, "set_param": {"name": "A_NAME_LONGER_THAN_16", "value": 1}},
     ["key 'set_param.name'", "1-16 letters"]),
    ({"at_s": 1, "set_param": {"name": "SIH_MASS", "value": "heavy"}},
     ["key 'set_param.value'", "'heavy'", "a finite number"]),
    ({"at_s": 1, "set_param": {"name": "SIH_MASS", "value": float("nan")}},
     ["key 'set_param.value'", "finite number"]),
    ("SIH_MASS=1.3", ["action 0", "each action must be a mapping"]),
]


@pytest.mark.parametrize("action, fragments", ERROR_CASES)
def test_that_a_bad_action_names_the_file_the_action_the_key_and_what_is_allowed(action,
                                                                                  fragments):
    with pytest.raises(MissionError) as err:
        compile_mission(doc([action]), "m.yaml")
    for f in fragments:
        assert f in str(err.value), (f, str(err.value))


@pytest.mark.parametrize("top, fragments", [
    ({"on_refused": "land"}, ["top level", "key 'on_refused'", "'land'", "continue or hold"]),
    ({"restore_params": "yes"}, ["top level", "key 'restore_params'", "true or false"]),
])
def test_that_bad_top_level_action_keys_say_what_is_allowed(top, fragments):
    with pytest.raises(MissionError) as err:
        compile_mission(doc([], **top), "m.yaml")
    for f in fragments:
        assert f in str(err.value)


def test_that_actions_that_is_not_a_list_is_refused(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc({"at_s": 1, "gripper": "grab"})))
    with pytest.raises(MissionError, match=r"bad\.yaml: top level: key 'actions'.*a list"):
        load_mission(p)


# (bundled mission, the (parameter, value) it sets mid-flight, the mission time it does)
BUNDLED = [
    ("payload_step_px4", [("SIH_MASS", 1.3)], 18.0),
    ("payload_drop_px4", [("SIH_MASS", 1.3), ("SIH_MASS", 1.0)], 18.0),
    ("thrust_loss_px4", [("SIH_T_MAX", 4.0)], 18.0),
    ("wind5_ardupilot", [("SIM_WIND_T", 1), ("SIM_WIND_SPD", 5.0)], 15.0),
    ("wind10_ardupilot", [("SIM_WIND_T", 1), ("SIM_WIND_TURB", 2.0), ("SIM_WIND_SPD", 10.0)],
     15.0),
    ("shove_ardupilot", [("SIM_SHOVE_Y", 5.0), ("SIM_SHOVE_TIME", 200)], 18.0),
    ("motor_loss_ardupilot", [("SIM_ENGINE_MUL", 0.8), ("SIM_ENGINE_FAIL", 1)], 18.0),
]


@pytest.mark.parametrize("name, sets, t_disturb_s", BUNDLED)
def test_that_the_bundled_disturbance_missions_set_their_disturbance_mid_hover(name, sets,
                                                                               t_disturb_s):
    m = load_mission(MISSIONS / f"{name}.yaml")
    got = [(a.param_name, a.param_value) for a in m.actions.actions]
    assert got == sets
    assert m.actions.restore_params is True and m.actions.on_refused is OnRefused.HOLD
    last = m.actions.actions[-1]
    assert last.due_s == t_disturb_s
    seg = m.segment_at(last.due_s)
    assert seg.kind.value == "hold"                       # in a hover...
    assert seg.t1_s - last.due_s >= 15.0                  # ...with time to recover
    assert 38.0 <= m.duration_s <= 46.0
