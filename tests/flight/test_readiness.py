"""The offboard parameter verdicts of `asmc-offboard inspect` (flight/readiness.py) and the tlog
reader it reads AUTOPILOT_VERSION / SYS_STATUS back with (flight/inspect.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from asmc_offboard.flight.inspect import read_tlog, version_text
from asmc_offboard.flight.readiness import Verdict, check_params
from asmc_offboard.link.modes import AutopilotKind

FIXTURES = Path(__file__).parent.parent / "fixtures"
PX4, AP = AutopilotKind.PX4, AutopilotKind.ARDUPILOT


def _verdicts(kind, values):
    return {c.name: c.verdict for c in check_params(kind, values)}


@pytest.mark.parametrize("kind, values, name, verdict", [
    (AP, {"GUID_OPTIONS": 0}, "GUID_OPTIONS", Verdict.FIX),
    (AP, {"GUID_OPTIONS": 8}, "GUID_OPTIONS", Verdict.OK),
    (AP, {"GUID_OPTIONS": 9}, "GUID_OPTIONS", Verdict.OK),
    (AP, {"GUID_OPTIONS": 7}, "GUID_OPTIONS", Verdict.FIX),
    (AP, {"MOT_THST_HOVER": 0.39}, "MOT_THST_HOVER", Verdict.OK),
    (AP, {"MOT_THST_HOVER": 0.0}, "MOT_THST_HOVER", Verdict.FIX),
    (AP, {"ARMING_CHECK": 0}, "ARMING_CHECK", Verdict.WARN),
    (PX4, {"COM_OF_LOSS_T": 1.0}, "COM_OF_LOSS_T", Verdict.OK),
    (PX4, {"COM_OF_LOSS_T": 0.1}, "COM_OF_LOSS_T", Verdict.WARN),
    (PX4, {"COM_OF_LOSS_T": 5.0}, "COM_OF_LOSS_T", Verdict.WARN),
    (PX4, {"COM_OBL_RC_ACT": 4}, "COM_OBL_RC_ACT", Verdict.OK),
    (PX4, {"COM_OBL_RC_ACT": 6}, "COM_OBL_RC_ACT", Verdict.WARN),
    (PX4, {"COM_RC_IN_MODE": 0, "COM_RCL_EXCEPT": 0}, "COM_RCL_EXCEPT", Verdict.WARN),
    (PX4, {"COM_RC_IN_MODE": 0, "COM_RCL_EXCEPT": 4}, "COM_RCL_EXCEPT", Verdict.OK),
    (PX4, {"COM_RC_IN_MODE": 4, "COM_RCL_EXCEPT": 0}, "COM_RCL_EXCEPT", Verdict.OK),
    (PX4, {"COM_DISARM_PRFLT": 1.0}, "COM_DISARM_PRFLT", Verdict.WARN),
    (PX4, {"COM_DISARM_PRFLT": -1.0}, "COM_DISARM_PRFLT", Verdict.OK),
    (PX4, {}, "MPC_THR_HOVER", Verdict.ABSENT),
])
def test_that_each_parameter_gets_the_verdict_its_value_means(kind, values, name, verdict):
    assert _verdicts(kind, values)[name] is verdict


def test_that_the_guid_options_fix_names_the_value_to_set():
    (check,) = [c for c in check_params(AP, {"GUID_OPTIONS": 3}) if c.name == "GUID_OPTIONS"]
    assert "set 11" in check.note and "--set-guid-options" in check.note


def test_that_the_tlog_reader_reads_a_real_signed_ardupilot_recording():
    records = list(read_tlog(FIXTURES / "ardupilot-4.7-signed.tlog"))
    assert len(records) == 600  # the fixture's message count (tests/fixtures/README.md)
    assert all(r.signed for r in records)
    beats = [r for r in records if r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcComponent() == 1]
    assert beats and beats[0].msg.autopilot == 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert records[-1].wall_s >= records[0].wall_s > 1.7e9


def test_that_an_unsigned_px4_recording_reads_as_unsigned():
    records = list(read_tlog(FIXTURES / "px4-1.16-offboard-loss-land.tlog"))
    assert len(records) > 5000 and not any(r.signed for r in records)


class _Version:
    def __init__(self, sw, custom):
        self.flight_sw_version, self.flight_custom_version = sw, custom


def test_that_the_version_reads_major_minor_patch_type_and_git_hash():
    assert version_text(_Version((1 << 24) | (16 << 16) | 255, [0] * 8)) == "1.16.0"
    assert version_text(_Version((4 << 24) | (7 << 16), list(b"90700977"))) == \
        "4.7.0-dev (90700977)"
    assert version_text(None).startswith("unknown")
