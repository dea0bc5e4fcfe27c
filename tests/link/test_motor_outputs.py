"""SERVO_OUTPUT_RAW -> `Telemetry.motor_out_mean` (flight.csv's motor_out_mean, for every
controller): the mean of the four motor channels, 1000..2000 us as 0..1, NaN without a fresh one."""

from __future__ import annotations

import math

import pytest

from asmc_offboard.link import AutopilotKind
from asmc_offboard.link.base import MOTOR_OUTPUT_STALE_S
from asmc_offboard.link.telemetry import TelemetryAssembler

POS = ((1.0, 2.0, -3.0), (0.1, 0.2, -0.3))
Q = (1.0, 0.0, 0.0, 0.0)
RATES = (0.0, 0.0, 0.0)


def sample(tel: TelemetryAssembler, t_ms: int, rx_s: float):
    tel.on_local_position_ned(t_ms, *POS, rx_monotonic_s=rx_s)
    tel.on_attitude_quaternion(t_ms, Q, RATES, rx_monotonic_s=rx_s)
    return tel.latest()


def assembler() -> TelemetryAssembler:
    tel = TelemetryAssembler()
    tel.autopilot = AutopilotKind.PX4
    return tel


def test_that_no_servo_message_means_nan():
    assert math.isnan(sample(assembler(), 1000, 10.0).motor_out_mean)


@pytest.mark.parametrize("us, mean", [((1000, 1000, 1000, 1000), 0.0),
                                      ((1500, 1500, 1500, 1500), 0.5),
                                      ((1400, 1600, 1450, 1550), 0.5),
                                      ((2000, 2100, 900, 1000), 0.5),   # clipped to 0..1 each
                                      ((1490, 1490, 1490, 1490, 1900), 0.49)])  # 4 motors
def test_that_the_mean_of_the_four_motor_channels_is_normalised(us, mean):
    tel = assembler()
    tel.on_servo_output_raw(us, rx_monotonic_s=10.0)
    assert sample(tel, 1000, 10.01).motor_out_mean == pytest.approx(mean)


def test_that_an_unused_channel_or_a_short_message_is_no_reading():
    tel = assembler()
    tel.on_servo_output_raw((1500, 1500, 1500, 0), rx_monotonic_s=10.0)
    assert math.isnan(sample(tel, 1000, 10.01).motor_out_mean)
    tel.on_servo_output_raw((1500, 1500), rx_monotonic_s=10.0)
    assert math.isnan(sample(tel, 1020, 10.02).motor_out_mean)


def test_that_a_stale_reading_is_not_reported():
    tel = assembler()
    tel.on_servo_output_raw((1600, 1600, 1600, 1600), rx_monotonic_s=10.0)
    assert sample(tel, 1000, 10.0 + MOTOR_OUTPUT_STALE_S - 0.01).motor_out_mean == \
        pytest.approx(0.6)
    assert math.isnan(sample(tel, 1020, 10.0 + MOTOR_OUTPUT_STALE_S + 0.01).motor_out_mean)
