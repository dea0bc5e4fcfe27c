"""Disturbance metrics on synthetic signals whose answers are known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asmc_offboard.sim import disturbance_metrics as D

DT = 0.02


def _t(t_end: float = 30.0) -> np.ndarray:
    return np.arange(0.0, t_end + 1e-9, DT)


def _step_error(t: np.ndarray) -> np.ndarray:
    """1 cm before t = 10 s; a jump to 0.5 m at 10 s, decaying linearly to 1 cm at 12 s."""
    e = np.full(t.shape, 0.01)
    ramp = (t >= 10.0) & (t <= 12.0)
    e[ramp] = 0.5 - 0.49 * (t[ramp] - 10.0) / 2.0
    return e


EVENT = D.Event(0, "set_param", "SIH_MASS=1.3", 10.0)


def test_that_a_step_and_linear_recovery_give_the_hand_computed_numbers():
    t = _t()
    m = D.event_metrics(D.Series(t, _step_error(t)), EVENT, None, None)
    assert m.peak_m == pytest.approx(0.5)
    assert m.rmse_before_m == pytest.approx(0.01)
    assert m.band_m == pytest.approx(0.05)   # max(0.05, 2 × 0.01)
    # |e| = 0.05 at 10 + 2 × 0.45 / 0.49 = 11.8367 s; the next sample at or below the band
    assert m.recovery_s == pytest.approx(2 * 0.45 / 0.49, abs=DT)
    assert m.window_s == (10.0, 20.0) and m.window_end == "after_s"
    # after-window: 2 s of the ramp then 8 s at 1 cm (sample-exact on the 0.02 s grid)
    after = _step_error(t)[(t >= 10.0) & (t <= 20.0)]
    assert m.rmse_after_m == pytest.approx(math.sqrt(np.mean(after**2)))
    assert m.thrust is None and m.motors is None
    assert all(math.isnan(v) for v in m.gamma_hat_before + m.c_hat_after)


def test_that_the_band_grows_with_a_noisy_hover_before_the_event():
    t = _t()
    e = _step_error(t)
    e[t < 10.0] = 0.1     # 10 cm before: band 0.2 m, reached at 10 + 2 × 0.3 / 0.49 s
    m = D.event_metrics(D.Series(t, e), EVENT, None, None)
    assert m.band_m == pytest.approx(0.2)
    assert m.recovery_s == pytest.approx(2 * 0.3 / 0.49, abs=DT)


def test_that_an_error_that_never_comes_back_is_not_recovered():
    t = _t()
    e = np.where(t < 10.0, 0.01, 0.3)
    m = D.event_metrics(D.Series(t, e), EVENT, None, None)
    assert m.recovery_s is None and not m.recovered
    assert m.to_dict()["recovered"] is False and m.to_dict()["recovery_s"] is None


def test_that_recovery_needs_one_second_inside_the_band():
    t = _t()
    e = np.where(t < 10.0, 0.01, 0.3)
    e[(t >= 11.0) & (t < 11.5)] = 0.01     # 0.5 s inside: not enough
    e[t >= 15.0] = 0.01                    # back for good at 15 s
    m = D.event_metrics(D.Series(t, e), EVENT, None, None)
    assert m.recovery_s == pytest.approx(5.0)


def test_that_an_error_that_never_leaves_the_band_recovers_at_once():
    t = _t()
    m = D.event_metrics(D.Series(t, np.full(t.shape, 0.02)), EVENT, None, None)
    assert m.recovery_s == 0.0 and m.peak_m == pytest.approx(0.02)


def test_that_the_window_ends_at_the_next_event_or_the_segment_end():
    t = _t()
    e = _step_error(t)
    m = D.event_metrics(D.Series(t, e), EVENT, None, 15.0)
    assert m.window_end == "next_event" and m.window_s[1] == pytest.approx(15.0 - DT)
    seg = np.where(t < 13.0, 1, 2)
    m = D.event_metrics(D.Series(t, e, segment=seg), EVENT, None, None)
    assert m.window_end == "segment_end" and m.window_s[1] == pytest.approx(12.98)
    # the before-window stops at the previous event
    e2 = e.copy()
    e2[t < 8.0] = 1.0
    m = D.event_metrics(D.Series(t, e2), EVENT, 8.0, None)
    assert m.rmse_before_m == pytest.approx(0.01)


def test_that_a_ramp_has_the_total_variation_of_its_rise_per_second():
    t = _t()
    thrust = 0.4 + 0.01 * t     # 0.01 per second
    m = D.event_metrics(D.Series(t, _step_error(t), thrust_norm=thrust), EVENT, None, None)
    assert m.thrust.signal == "thrust_norm"
    assert m.thrust.tv_per_s == pytest.approx(0.01)
    assert m.thrust.hf_fraction < 1e-3   # a trend is removed, not counted as power


@pytest.mark.parametrize("freq_hz, expected", [(10.0, 1.0), (1.0, 0.0), (20.0, 1.0)])
def test_that_the_hf_fraction_of_a_sinusoid_is_one_above_5_hz_and_zero_below(freq_hz, expected):
    t = np.arange(0.0, 10.0, 0.005)
    y = 0.5 + 0.05 * np.sin(2 * np.pi * freq_hz * t)
    assert D.hf_fraction(t, y) == pytest.approx(expected, abs=0.01)


def test_that_two_equal_tones_either_side_of_5_hz_split_the_power_in_half():
    t = np.arange(0.0, 10.0, 0.005)
    y = np.sin(2 * np.pi * 1.0 * t) + np.sin(2 * np.pi * 10.0 * t)
    assert D.hf_fraction(t, y) == pytest.approx(0.5, abs=0.02)


def test_that_uneven_sample_times_are_resampled_before_the_spectrum():
    rng = np.random.default_rng(3)
    # telemetry at ~100 Hz with ±3 ms jitter; a 10 Hz chatter on a 1 Hz sway, power 1:4
    t = np.cumsum(0.01 + rng.uniform(-0.003, 0.003, 1000))
    y = 2.0 * np.sin(2 * np.pi * 1.0 * t) + np.sin(2 * np.pi * 10.0 * t)
    assert D.hf_fraction(t, y) == pytest.approx(0.2, abs=0.02)
    grid, dt = D.resample(t, y)
    assert dt == pytest.approx(np.median(np.diff(t)))
    assert grid.size == pytest.approx((t[-1] - t[0]) / dt, abs=1.5)


def test_that_a_sinusoid_has_tv_per_second_of_four_amplitude_frequency():
    t = np.arange(0.0, 10.0, 0.001)
    y = 0.05 * np.sin(2 * np.pi * 2.0 * t)
    assert D.tv_per_s(t, y) == pytest.approx(4 * 0.05 * 2.0, rel=1e-3)


def test_that_motor_outputs_stand_in_for_thrust_when_we_command_none():
    t = _t()
    motors = 0.5 + 0.02 * np.sin(2 * np.pi * 10.0 * t)
    s = D.Series(t, _step_error(t), thrust_norm=np.full(t.shape, np.nan), motor_out_mean=motors)
    m = D.event_metrics(s, EVENT, None, None)
    assert m.thrust.signal == "motor_out_mean" and m.motors.signal == "motor_out_mean"
    assert m.thrust.hf_fraction == pytest.approx(1.0, abs=0.01)
    # 5 samples a period (phases 0°, 72°, ...): the sampled variation is 4 sin 72° a period
    assert m.thrust.tv_per_s == pytest.approx(0.02 * 10.0 * 4 * math.sin(math.radians(72)),
                                              rel=1e-3)


def test_that_the_gains_are_averaged_2_s_before_and_over_the_last_2_s():
    t = _t()
    g = np.zeros((t.size, 3))
    g[:, 2] = np.where(t < 10.0, 1.0, np.where(t < 18.0, 5.0, 3.0))
    c = np.ones((t.size, 3)) * 0.5
    m = D.event_metrics(D.Series(t, _step_error(t), gamma_hat=g, c_hat=c), EVENT, None, None)
    assert m.gamma_hat_before == (0.0, 0.0, 1.0)
    assert m.gamma_hat_after[2] == pytest.approx(3.0)
    assert m.c_hat_before == (0.5, 0.5, 0.5) and m.c_hat_after == (0.5, 0.5, 0.5)


def test_that_only_accepted_actions_with_a_time_are_events_at_their_ack():
    actions = [
        {"index": 0, "kind": "set_param", "what": "SIH_MASS=1.3", "due_s": 10.0, "sent_s": 10.01,
         "ack_s": 10.05, "result": "accepted", "detail": ""},
        {"index": 1, "kind": "set_param", "what": "SIH_X=1", "due_s": 12.0, "sent_s": 12.0,
         "ack_s": None, "result": "refused", "detail": "no such parameter"},
        {"index": 2, "kind": "gripper", "what": "gripper release", "due_s": 5.0, "sent_s": 5.02,
         "ack_s": None, "result": "accepted", "detail": "no ack expected"},
        {"index": 3, "kind": "servo", "what": "servo 9 pwm 1900", "due_s": 20.0, "sent_s": None,
         "ack_s": None, "result": "not_sent", "detail": ""},
    ]
    evs = D.events_from_actions(actions)
    assert [(e.index, e.t_s) for e in evs] == [(2, 5.02), (0, 10.05)]


def test_that_a_log_of_pid_has_no_gains_and_the_error_comes_from_ref_minus_pos():
    t = _t(12.0)
    data = {"t_mission_s": t, "ref_x_m": np.ones_like(t), "pos_x_m": np.ones_like(t) - 0.03,
            "ref_y_m": np.zeros_like(t), "pos_y_m": np.zeros_like(t) + 0.04,
            "ref_z_m": np.ones_like(t), "pos_z_m": np.ones_like(t),
            "gamma_hat_x": t, "gamma_hat_y": t, "gamma_hat_z": t,
            "c_hat_x": t, "c_hat_y": t, "c_hat_z": t}
    s = D.series_from_log(data, "pid")
    assert s.gamma_hat is None and s.c_hat is None
    assert s.err_m == pytest.approx(np.full(t.size, 0.05))
    assert D.series_from_log(data, "asmc").gamma_hat[:, 2] == pytest.approx(t)
    meta = {"controller": "pid", "actions": [{"index": 0, "kind": "set_param", "what": "A=1",
                                              "sent_s": 6.0, "ack_s": 6.1, "result": "accepted"}]}
    (m,) = D.flight_events(data, meta)
    assert m.peak_m == pytest.approx(0.05) and m.window_end == "log_end"
    assert math.isnan(m.gamma_hat_after[2])
    assert D.flight_events(data, {"controller": "pid"}) == []


def test_that_events_outside_the_log_are_skipped_and_the_table_names_every_event():
    t = _t()
    s = D.Series(t, _step_error(t))
    evs = [EVENT, D.Event(1, "set_param", "SIH_MASS=1.0", 20.0), D.Event(2, "x", "late", 99.0)]
    ms = D.all_events(s, evs)
    assert [m.event.index for m in ms] == [0, 1]
    assert ms[0].window_end == "next_event" and ms[0].window_s[1] == pytest.approx(20.0 - DT)
    text = D.table(ms)
    assert "SIH_MASS=1.3" in text and "SIH_MASS=1.0" in text
    assert "1.84" in text   # the first event's recovery


def test_that_bad_windows_are_refused():
    with pytest.raises(ValueError, match="after_s"):
        D.Windows(after_s=0.0)
