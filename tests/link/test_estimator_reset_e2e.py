"""An estimator reset the autopilot reports (PX4's ODOMETRY.reset_counter) passes the gate.

Real PX4 v1.16 SIH reset its yaw by 7.7° 13 s after arming, in flight (EKF2's yaw alignment;
`vehicle_attitude.quat_reset_counter` 1 -> 2 at 34.148 s in the ULog of the r21 flight), and
the jump came within 0.03 rad of the gate's attitude allowance. The mock makes the same reset
(`--yaw-reset T:DEG`: the reported yaw is DEG off until T, then corrected and counted), larger,
so that without the counter the gate would reject it.
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from e2e_flight import CIRCLE, OFFBOARD, Mock, fly

from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.modes import AutopilotKind

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(180)]


def _offboard(rate_hz: float):
    """The bundled offboard settings, ODOMETRY asked for at rate_hz (0: stopped as well)."""
    session = dataclasses.replace(
        OFFBOARD.session, estimator_reset_rate_hz=rate_hz,
        streams_off=OFFBOARD.session.streams_off + (() if rate_hz > 0 else ("ODOMETRY",)))
    return dataclasses.replace(OFFBOARD, session=session)


async def _fly_with_reset(tmp_path, monkeypatch, rate_hz: float, reset: list[str]):  # noqa: ANN001
    import e2e_flight
    monkeypatch.setattr(e2e_flight, "OFFBOARD", _offboard(rate_hz))
    mock = Mock(AutopilotKind.PX4, tmp_path, ideal=True, extra=reset)
    try:
        result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log")
    finally:
        mock.stop()
    return result, json.loads((tmp_path / "log" / "meta.json").read_text())["link"]


async def test_that_a_reported_position_reset_in_flight_is_flown_through(tmp_path, monkeypatch):
    # Fixture: the PX4 mock's estimate jumps 0.6 m north at 9 s of its time (in the takeoff),
    # counted in ODOMETRY.reset_counter as EKF2 counts a GPS position reset
    result, link = await _fly_with_reset(tmp_path, monkeypatch, 10.0,
                                         ["--position-reset", "9:0.6"])
    assert result.reason is ExitReason.FINISHED, result.detail
    assert link["estimator_resets"] == 1
    # the jumped samples before the 10 Hz ODOMETRY told of the reset: < 0.2 s of them (hold),
    # dropped, then explained by the report: none left counted as implausible
    assert 1 <= link["rx_reset_explained"] <= 6
    assert link["rx_implausible_armed"] == 0


async def test_that_an_unreported_position_jump_holds_the_flight(tmp_path, monkeypatch):
    # the same jump with ODOMETRY stopped: nothing explains it, so it is never flown on
    result, link = await _fly_with_reset(tmp_path, monkeypatch, 0.0,
                                         ["--position-reset", "9:0.6"])
    assert result.reason is ExitReason.SAFETY_BREACH, result.detail
    assert "implausible" in result.detail
    assert link["estimator_resets"] == 0


async def test_that_a_reported_yaw_reset_costs_at_most_the_samples_before_its_report(
        tmp_path, monkeypatch):
    """As real PX4 SIH's 7.7° (here 25°): the attitude allowance grows while nothing is
    accepted, so an unreported yaw reset passes after ~60-100 ms anyway; reported, it is one
    reference change and the rejected samples are only those before the report arrived."""
    result, link = await _fly_with_reset(tmp_path, monkeypatch, 10.0, ["--yaw-reset", "9:25"])
    assert result.reason is ExitReason.FINISHED, result.detail
    assert link["estimator_resets"] == 1
    assert link["rx_reset_explained"] <= 6 and link["rx_implausible_armed"] == 0
