"""Verdicts on the autopilot parameters that decide how an offboard flight goes: pure rules, no I/O.

`asmc-offboard inspect` reads the parameters named in `PARAM_RULES` and shows one line per
parameter. A rule maps (value, every value read) to a `Verdict` and a short sentence saying what
the value means for a flight by this program:

* ``ok``: nothing to do; ``info``: worth knowing, no effect on `fly`;
* ``warn``: `fly` works but the vehicle may behave unexpectedly (a failsafe that terminates, an
  RC-loss failsafe waiting in SITL);
* ``fix``: `fly` refuses, or the flight would be wrong, until it is changed (ArduPilot's
  GUID_OPTIONS without bit 3, a hover thrust outside (0, 1));
* ``absent``: the vehicle did not answer for this parameter (another firmware version).
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from asmc_offboard.link.modes import AutopilotKind

GUID_OPTIONS_THRUST_BIT = 8  # ArduPilot GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust
PX4_RCL_EXCEPT_OFFBOARD_BIT = 4  # PX4 COM_RCL_EXCEPT bit 2: no RC-loss failsafe in OFFBOARD


class Verdict(enum.Enum):
    """How one parameter value bears on an offboard flight (module docstring)."""

    OK = "ok"
    INFO = "info"
    WARN = "warn"
    FIX = "fix"
    ABSENT = "absent"


@dataclass(frozen=True)
class ParamCheck:
    """One parameter as read from the vehicle and what it means for `fly`."""

    name: str
    value: float | None  # None: not answered
    verdict: Verdict
    note: str


Rule = Callable[[float, Mapping[str, float]], tuple[Verdict, str]]

# PX4 COM_OBL_RC_ACT (px4 1.14+): the mode after an offboard loss
PX4_OFFBOARD_LOSS_ACTIONS = {0: "Position", 1: "Altitude", 2: "Manual", 3: "Return", 4: "Land",
                             5: "Hold", 6: "Terminate", 7: "Disarm"}


def _hover(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if 0.0 < value < 1.0:
        return Verdict.OK, "hover thrust; fly maps thrust around it"
    return Verdict.FIX, "must be in (0, 1): fly refuses this hover thrust"


def _px4_of_loss(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if value < 0.2:
        return Verdict.WARN, f"failsafe {value:g} s after a setpoint: one late one trips it"
    if value > 2.0:
        return Verdict.WARN, f"keeps the last setpoint {value:g} s after fly stops"
    return Verdict.OK, f"failsafe {value:g} s after the last setpoint"


def _px4_obl_action(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    name = PX4_OFFBOARD_LOSS_ACTIONS.get(int(value), f"unknown ({int(value)})")
    if int(value) in (6, 7):
        return Verdict.WARN, f"offboard loss: {name}, the vehicle falls; prefer 4 Land / 5 Hold"
    if int(value) == 2:
        return Verdict.WARN, "offboard loss: Manual, needs a pilot on an RC"
    return Verdict.OK, f"offboard loss: {name}"


def _px4_rc_in_mode(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if int(value) == 4:
        return Verdict.OK, "4: no manual control needed"
    return Verdict.INFO, f"{int(value)}: PX4 expects an RC or joystick (see COM_RCL_EXCEPT)"


def _px4_rcl_except(value: float, p: Mapping[str, float]) -> tuple[Verdict, str]:
    if int(value) & PX4_RCL_EXCEPT_OFFBOARD_BIT:
        return Verdict.OK, "bit 2 set: no RC-loss failsafe in OFFBOARD"
    if int(p.get("COM_RC_IN_MODE", 4)) == 4:
        return Verdict.OK, "bit 2 clear, not needed (COM_RC_IN_MODE 4)"
    return Verdict.WARN, f"bit 2 clear: RC loss ends OFFBOARD (set {int(value) | 4})"


def _px4_disarm_preflight(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if value <= 0:
        return Verdict.OK, "off"
    if value < 2.0:
        return Verdict.WARN, f"disarms {value:g} s after arming without a takeoff"
    return Verdict.OK, f"disarms {value:g} s after arming without takeoff"


def _px4_dll_act(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if int(value) == 0:
        return Verdict.INFO, "GCS link loss: no action"
    return Verdict.INFO, f"GCS link loss action {int(value)} (acts on the GCS link, not on ours)"


def _ap_guid_options(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    v = int(value)
    if v & GUID_OPTIONS_THRUST_BIT:
        return Verdict.OK, "bit 3 set: the thrust field is thrust"
    return Verdict.FIX, (f"bit 3 clear: thrust read as climb rate; set {v | 8} "
                         "(or fly --set-guid-options)")


def _ap_guid_timeout(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    return Verdict.OK, f"holds level {value:g} s after the last setpoint"


def _ap_fs_gcs(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if int(value) == 0:
        return Verdict.INFO, "GCS failsafe off"
    return Verdict.INFO, f"GCS failsafe {int(value)}: watches the GCS, not this link"


def _ap_arming_check(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if int(value) == 0:
        return Verdict.WARN, "pre-arm checks off: arms without a position estimate"
    return Verdict.OK, "pre-arm checks on"


def _ap_disarm_delay(value: float, _p: Mapping[str, float]) -> tuple[Verdict, str]:
    if value <= 0:
        return Verdict.OK, "off"
    return Verdict.OK, f"disarms {value:g} s after arming without takeoff"


PARAM_RULES: dict[AutopilotKind, tuple[tuple[str, Rule], ...]] = {
    AutopilotKind.PX4: (
        ("MPC_THR_HOVER", _hover),
        ("COM_OF_LOSS_T", _px4_of_loss),
        ("COM_OBL_RC_ACT", _px4_obl_action),
        ("COM_RC_IN_MODE", _px4_rc_in_mode),
        ("COM_RCL_EXCEPT", _px4_rcl_except),
        ("COM_DISARM_PRFLT", _px4_disarm_preflight),
        ("NAV_DLL_ACT", _px4_dll_act),
    ),
    AutopilotKind.ARDUPILOT: (
        ("MOT_THST_HOVER", _hover),
        ("GUID_OPTIONS", _ap_guid_options),
        ("GUID_TIMEOUT", _ap_guid_timeout),
        ("FS_GCS_ENABLE", _ap_fs_gcs),
        ("ARMING_CHECK", _ap_arming_check),
        ("DISARM_DELAY", _ap_disarm_delay),
    ),
}
HOVER_PARAM = {AutopilotKind.PX4: "MPC_THR_HOVER", AutopilotKind.ARDUPILOT: "MOT_THST_HOVER"}


def check_params(autopilot: AutopilotKind, values: Mapping[str, float]) -> list[ParamCheck]:
    """One `ParamCheck` per rule of this autopilot, in the table's order; a name missing from
    `values` (not answered) is ``absent``."""
    out = []
    for name, rule in PARAM_RULES[autopilot]:
        if name not in values:
            out.append(ParamCheck(name, None, Verdict.ABSENT, "not answered by this vehicle"))
            continue
        verdict, note = rule(float(values[name]), values)
        out.append(ParamCheck(name, float(values[name]), verdict, note))
    return out
