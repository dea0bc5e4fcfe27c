"""configs/offboard.yaml's per-level settings: the rates level's own telemetry rate and its optional
outer-gain overrides (flight/settings.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from asmc_offboard.config import load_controller
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_OFFBOARD
from asmc_offboard.errors import ConfigError
from asmc_offboard.flight.settings import load_offboard, outer_controller
from asmc_offboard.flight.types import CommandLevel

OFFBOARD = DEFAULT_OFFBOARD
CONTROLLER = DEFAULT_CONTROLLER


def _edited(tmp_path: Path, edit) -> Path:
    doc = yaml.safe_load(OFFBOARD.read_text())
    edit(doc["offboard"])
    path = tmp_path / "offboard.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_that_each_level_streams_at_its_own_configured_rate(tmp_path):
    off = load_offboard(OFFBOARD)
    # configs/offboard.yaml: the attitude level at 50 Hz, the rates level at 100 Hz (docs/results/real-autopilots.md
    # "Loop timing": the rates level's own attitude loop needs the shorter sample period)
    assert off.telemetry_rate_hz(CommandLevel.ATTITUDE) == 50.0
    assert off.telemetry_rate_hz(CommandLevel.RATES) == 100.0
    # without rates.telemetry_rate_hz both levels fly the session's rate
    same = load_offboard(_edited(tmp_path, lambda o: o["rates"].pop("telemetry_rate_hz")))
    assert same.telemetry_rate_hz(CommandLevel.RATES) == 50.0


def test_that_a_rates_level_rate_out_of_range_names_the_file_and_key(tmp_path):
    path = _edited(tmp_path, lambda o: o["rates"].update(telemetry_rate_hz=2000.0))
    with pytest.raises(ConfigError, match=r"offboard\.rates\.telemetry_rate_hz") as err:
        load_offboard(path)
    assert str(path) in str(err.value)


def test_that_outer_gain_overrides_apply_at_the_rates_level_only(tmp_path):
    ctrl = load_controller(CONTROLLER)
    # no override in the shipped config: the rates level flies the controller's own x/y gains
    off = load_offboard(OFFBOARD)
    assert outer_controller(ctrl, CommandLevel.RATES, off) is ctrl
    over = {"x": {"k1": 2.0, "k2": 1.0}, "y": {"gamma": 0.5}}
    off = load_offboard(_edited(tmp_path, lambda o: o["rates"].update(outer_gains=over)))
    rates = outer_controller(ctrl, CommandLevel.RATES, off)
    x, y, z = (rates.asmc.channel(a) for a in "xyz")
    assert (x.k1, x.k2, x.c2) == (2.0, 1.0, ctrl.asmc.channel("x").c2)
    assert y.gamma == 0.5 and y.k1 == ctrl.asmc.channel("y").k1
    assert z == ctrl.asmc.channel("z")
    assert outer_controller(ctrl, CommandLevel.ATTITUDE, off) is ctrl


def test_that_an_unknown_outer_gain_key_is_refused(tmp_path):
    bad = {"x": {"k9": 1.0}}
    with pytest.raises(ConfigError, match=r"k9"):
        load_offboard(_edited(tmp_path, lambda o: o["rates"].update(outer_gains=bad)))


def test_that_the_session_and_link_timings_come_from_offboard_yaml():
    off = load_offboard(DEFAULT_OFFBOARD)
    raw = yaml.safe_load(Path(DEFAULT_OFFBOARD).read_text())["offboard"]
    assert off.session.lost_link_mode_timeout_s == raw["lost_link_mode_timeout_s"] == 0.5
    assert off.session.arm_retry_period_s == raw["arm_retry_period_s"] == 0.2
    assert off.session.stale_resend_period_s == raw["stale_resend_period_s"] == 0.02
    assert (off.connect_timeout_s, off.mock_connect_timeout_s) == (15.0, 90.0)
    assert off.mavsdk_stall_timeout_s == raw["mavsdk_stall_timeout_s"] == 0.3


@pytest.mark.parametrize(("key", "value"), [("mavsdk_stall_timeout_s", 0.0),
                                            ("stale_resend_period_s", 1.0),
                                            ("lost_link_mode_timeout_s", float("inf"))])
def test_that_a_timing_out_of_range_is_refused_naming_its_key(tmp_path, key, value):
    path = _edited(tmp_path, lambda d: d.__setitem__(key, value))
    with pytest.raises(ConfigError, match=f"offboard.{key}"):
        load_offboard(path)


async def test_that_a_mavsdk_link_opened_without_a_stall_timeout_refuses_offboard():
    pytest.importorskip("mavsdk")
    from asmc_offboard.errors import CommandRejected
    from asmc_offboard.link.mavsdk_backend import MavsdkLink
    from asmc_offboard.link.modes import AutopilotKind, FlightMode, encode_mode

    link = MavsdkLink.__new__(MavsdkLink)  # as open_link makes it for inspect / signing
    link.autopilot, link.stall_timeout_s = AutopilotKind.PX4, None
    with pytest.raises(CommandRejected, match="mavsdk_stall_timeout_s"):
        await link._request_mode(FlightMode.OFFBOARD,
                                 encode_mode(AutopilotKind.PX4, FlightMode.OFFBOARD), 1.0)
