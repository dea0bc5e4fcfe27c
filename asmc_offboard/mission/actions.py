"""Timed mission actions: what a mission asks of the vehicle at a mission time (docs/missions.md).

    actions:
      - at_s: 20                              # mission time [s] (flight.csv t_mission_s)
        set_param: {name: SIH_MASS, value: 1.3}
      - at_segment: 3                         # when segment 3 starts (its index)
        gripper: release                      # MAV_CMD_DO_GRIPPER, instance 1: release / grab
      - at_s: 35
        servo: {channel: 9, pwm: 1900}        # MAV_CMD_DO_SET_SERVO
    on_refused: continue                      # or hold: hold where it is, end the flight
    restore_params: true                      # parameters set back after the flight (default)

`parse_actions` validates the document's ``actions``, ``on_refused`` and ``restore_params`` into
`MissionActions`; every error names the file, the action (index and kind), the key and what is
allowed. Pure data: the flight side (flight/actions.py) sends them.
"""

from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass
from typing import Any, Protocol

from asmc_offboard.errors import MissionError

GRIPPER_INSTANCE = 1
GRIPPER_ACTIONS = {"release": 0, "grab": 1}   # GRIPPER_ACTIONS: param2 of MAV_CMD_DO_GRIPPER
SERVO_CHANNELS = (1, 32)                     # MAV_CMD_DO_SET_SERVO param1, inclusive
SERVO_PWM_US = (500, 2500)                   # param2, inclusive
PARAM_NAME = re.compile(r"^[A-Za-z0-9_]{1,16}$")  # MAVLink param_id: up to 16 characters


class ActionKind(enum.Enum):
    SET_PARAM = "set_param"
    GRIPPER = "gripper"
    SERVO = "servo"


class OnRefused(enum.Enum):
    """What a refused (or unanswered) action does to the flight."""

    CONTINUE = "continue"   # logged, the mission goes on
    HOLD = "hold"           # the vehicle holds where it is and the flight ends (action_refused)


@dataclass(frozen=True)
class MissionAction:
    """One action: ``due_s`` on the mission clock (from ``at_s``, or the start of segment
    ``at_segment``) and its kind's fields."""

    index: int
    kind: ActionKind
    due_s: float
    at_segment: int | None = None
    param_name: str = ""
    param_value: int | float = 0
    gripper: str = ""
    servo_channel: int = 0
    servo_pwm_us: int = 0

    @property
    def what(self) -> str:
        """As meta.json's ``what``: 'SIH_MASS=1.3', 'gripper release', 'servo 9 pwm 1900'."""
        if self.kind is ActionKind.SET_PARAM:
            return f"{self.param_name}={self.param_value:g}"
        if self.kind is ActionKind.GRIPPER:
            return f"gripper {self.gripper}"
        return f"servo {self.servo_channel} pwm {self.servo_pwm_us}"


@dataclass(frozen=True)
class MissionActions:
    """A mission's actions (in file order), what a refusal does, and whether the parameters the
    actions set are put back after the flight."""

    actions: tuple[MissionAction, ...] = ()
    on_refused: OnRefused = OnRefused.CONTINUE
    restore_params: bool = True

    @property
    def param_names(self) -> tuple[str, ...]:
        """The parameters the actions set, each once, in order of first appearance."""
        seen: dict[str, None] = {}
        for a in self.actions:
            if a.kind is ActionKind.SET_PARAM:
                seen.setdefault(a.param_name)
        return tuple(seen)


class _Fail(Protocol):
    def fail(self, where: str, key: str, problem: str) -> MissionError: ...


ACTION_KEYS: dict[str, str] = {
    "at_s": "number in [0, mission duration], mission time in s (give at_s or at_segment)",
    "at_segment": "segment index (integer from 0), the action fires when it starts",
    "set_param": "{name: PARAM_NAME (1-16 letters, digits, _), value: number}",
    "gripper": "release or grab (MAV_CMD_DO_GRIPPER, instance 1)",
    "servo": f"{{channel: integer in [{SERVO_CHANNELS[0]}, {SERVO_CHANNELS[1]}], pwm: integer "
             f"in [{SERVO_PWM_US[0]}, {SERVO_PWM_US[1]}] us}} (MAV_CMD_DO_SET_SERVO)",
}
_KINDS = tuple(k.value for k in ActionKind)


def _int(ctx: _Fail, where: str, key: str, v: Any, lo: int, hi: int, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ctx.fail(where, key, f"{v!r}: allowed {what}")
    return int(v)


def _timing(ctx: _Fail, where: str, raw: dict, starts_s: tuple[float, ...],
            duration_s: float) -> tuple[float, int | None]:
    timing = [k for k in ("at_s", "at_segment") if k in raw]
    if len(timing) != 1:
        raise ctx.fail(where, "at_s", "give exactly one of at_s (mission time, s) or at_segment "
                                      f"(segment index){'; both given' if timing else ''}")
    if timing[0] == "at_segment":
        seg = _int(ctx, where, "at_segment", raw["at_segment"], 0, len(starts_s) - 1,
                   f"a segment index, an integer in [0, {len(starts_s) - 1}]")
        return starts_s[seg], seg
    t = raw["at_s"]
    if (isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t)
            or not 0.0 <= t <= duration_s):
        raise ctx.fail(where, "at_s", f"{t!r}: allowed a number in [0, {duration_s:g}] (the "
                                      "mission's duration, s)")
    return float(t), None


def _one(ctx: _Fail, i: int, raw: Any, starts_s: tuple[float, ...],
         duration_s: float) -> MissionAction:
    where = f"action {i}"
    if not isinstance(raw, dict):
        raise ctx.fail(where, "set_param", f"{raw!r}: each action must be a mapping with at_s or "
                                           "at_segment and one of " + ", ".join(_KINDS))
    for key in raw:
        if key not in ACTION_KEYS:
            raise ctx.fail(where, str(key), "unknown key; allowed: " + ", ".join(ACTION_KEYS))
    kinds = [k for k in _KINDS if k in raw]
    if len(kinds) != 1:
        raise ctx.fail(where, "set_param", "give exactly one of " + ", ".join(_KINDS)
                       + (f"; found {', '.join(kinds)}" if kinds else ""))
    kind = ActionKind(kinds[0])
    where = f"action {i} ({kind.value})"
    due, seg = _timing(ctx, where, raw, starts_s, duration_s)
    body = raw[kind.value]
    if kind is ActionKind.GRIPPER:
        if body not in GRIPPER_ACTIONS:
            raise ctx.fail(where, "gripper", f"{body!r}: allowed " + " or ".join(GRIPPER_ACTIONS))
        return MissionAction(i, kind, due, seg, gripper=str(body))
    fields = ("name", "value") if kind is ActionKind.SET_PARAM else ("channel", "pwm")
    if not isinstance(body, dict) or set(body) != set(fields):
        raise ctx.fail(where, kind.value, f"{body!r}: allowed {ACTION_KEYS[kind.value]}")
    if kind is ActionKind.SERVO:
        ch = _int(ctx, where, "servo.channel", body["channel"], *SERVO_CHANNELS,
                  f"an integer in [{SERVO_CHANNELS[0]}, {SERVO_CHANNELS[1]}]")
        pwm = _int(ctx, where, "servo.pwm", body["pwm"], *SERVO_PWM_US,
                   f"an integer in [{SERVO_PWM_US[0]}, {SERVO_PWM_US[1]}] (us)")
        return MissionAction(i, kind, due, seg, servo_channel=ch, servo_pwm_us=pwm)
    name, value = body["name"], body["value"]
    if not isinstance(name, str) or not PARAM_NAME.match(name):
        raise ctx.fail(where, "set_param.name", f"{name!r}: allowed a parameter name of 1-16 "
                                                "letters, digits or _")
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or not math.isfinite(value)):
        raise ctx.fail(where, "set_param.value", f"{value!r}: allowed a finite number (an "
                                                 "integer for an integer parameter)")
    return MissionAction(i, kind, due, seg, param_name=name, param_value=value)


def parse_actions(ctx: _Fail, raw: dict, starts_s: tuple[float, ...],
                  duration_s: float) -> MissionActions:
    """The mission document's ``actions`` / ``on_refused`` / ``restore_params`` (all optional),
    timed against the compiled segments' start times and the mission's duration."""
    items = raw.get("actions", [])
    if items is None:
        items = []
    if not isinstance(items, list):
        raise ctx.fail("top level", "actions", f"{items!r}: allowed a list of actions")
    actions = tuple(_one(ctx, i, a, starts_s, duration_s) for i, a in enumerate(items))
    refused = raw.get("on_refused", OnRefused.CONTINUE.value)
    try:
        on_refused = OnRefused(refused)
    except ValueError:
        raise ctx.fail("top level", "on_refused", f"{refused!r}: allowed "
                       + " or ".join(o.value for o in OnRefused)) from None
    restore = raw.get("restore_params", True)
    if not isinstance(restore, bool):
        raise ctx.fail("top level", "restore_params", f"{restore!r}: allowed true or false")
    return MissionActions(actions, on_refused, restore)
