"""Lockstep (sitl_mock/lockstep.py): the mock's clock holds for the companion's answer.

The rule is tested as bookkeeping on given times, then on a real mock process over UDP with a
client that answers late: the sim clock must not run past lead_s beyond an unanswered sample,
and a client that goes silent must meet the failsafe after the timeout."""

from __future__ import annotations

import time

import pytest
from conftest_mock import Client, free_port, mock_process, px4_mode, quat_from_euler_ned
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock.lockstep import Lockstep


def _streaming(t_s: float = 0.99) -> Lockstep:
    ls = Lockstep(lead_s=0.02, timeout_s=0.5)
    ls.setpoint_received(t_s)
    return ls


def test_that_the_clock_runs_free_when_no_companion_streams():
    ls = Lockstep(lead_s=0.02, timeout_s=0.5)
    ls.sample_sent(1.0)
    assert ls.may_advance(1.5, wall_s=0.0)  # never a setpoint
    ls.setpoint_received(0.2)
    ls.sample_sent(1.0)
    assert ls.may_advance(1.5, wall_s=0.0)  # the last one 0.8 s before the sample
    assert ls.stats.holds == 0


def test_that_an_unanswered_sample_holds_the_clock_past_the_lead_only():
    ls = _streaming()
    ls.sample_sent(1.0)
    assert ls.may_advance(1.02, wall_s=0.0)       # within the lead
    assert not ls.may_advance(1.022, wall_s=0.0)  # past it: hold
    assert not ls.may_advance(1.022, wall_s=0.3)
    assert ls.holding and ls.stats.holds == 1
    ls.setpoint_received(1.022)
    assert ls.may_advance(1.022, wall_s=0.31)
    assert ls.release(0.31)
    assert ls.stats.held_wall_s == pytest.approx(0.31)
    assert not ls.release(0.32)  # only once


def test_that_the_oldest_unanswered_sample_is_the_one_that_counts():
    ls = _streaming()
    ls.sample_sent(1.0)
    ls.sample_sent(1.01)
    assert not ls.may_advance(1.022, wall_s=0.0)


def test_that_a_hold_times_out_and_lockstep_waits_for_the_next_setpoint():
    ls = _streaming()
    ls.sample_sent(1.0)
    assert not ls.may_advance(1.03, wall_s=10.0)
    assert ls.may_advance(1.03, wall_s=10.5)  # timed out: runs free
    assert ls.release(10.5)
    assert ls.stats.timeouts == 1
    ls.sample_sent(1.04)
    assert ls.may_advance(5.0, wall_s=10.6)   # suspended: no hold
    ls.setpoint_received(4.99)                              # a setpoint: lockstep again
    ls.sample_sent(5.0)
    assert not ls.may_advance(5.1, wall_s=10.7)


# --- on the wire: a real mock process, a client that answers late -------------------------------

SLOW_ANSWER_S = 0.06  # wall: at speed-up 4 a free clock runs 0.24 s meanwhile
LEAD_S = 0.02
SAMPLE_PERIOD_S = 0.02  # LOCAL_POSITION_NED at 50 Hz


def _arm_offboard(c: Client) -> None:
    q = quat_from_euler_ned(0.0, 0.0, 0.0)
    c.trim_px4_streams(attitude_hz=50.0)
    assert c.set_rate(ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50.0) == 0
    c.command(ml.MAV_CMD_DO_SET_MODE, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(6))
    t0 = c.sim_time_s()
    while c.last_boot_ms / 1000.0 - t0 < 1.2:  # PX4 arms in OFFBOARD after ~1 s of stream
        c.attitude_target(q, 0.0, type_mask=7)
        c.drain(0.01)
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
    c.attitude_target(q, 0.5, type_mask=7)


def _leads_of_late_answers(c: Client, n: int) -> list[float]:
    """For n position samples: how far (sim s) the clock ran past the sample while the answer
    took SLOW_ANSWER_S of wall time."""
    q = quat_from_euler_ned(0.0, 0.0, 0.0)
    leads = []
    for _ in range(n):
        sample = c.wait("LOCAL_POSITION_NED", timeout_s=3.0)
        time.sleep(SLOW_ANSWER_S)
        seen = [m.time_boot_ms for m in c.drain(0.02) if hasattr(m, "time_boot_ms")]
        leads.append((max(seen, default=sample.time_boot_ms) - sample.time_boot_ms) / 1000.0)
        c.attitude_target(q, 0.5, type_mask=7)
    return leads


@pytest.mark.e2e
@pytest.mark.parametrize("lockstep", [True, False])
def test_that_with_lockstep_a_late_answer_holds_the_clock_and_silence_meets_the_failsafe(
        lockstep):
    port = free_port()
    args = ["--autopilot", "px4", "--ideal", "--connect", f"udpout:127.0.0.1:{port}",
            "--speedup", "4", "--ready-after", "0.5"]
    # a hold may last 2 wall seconds: a busy machine's scheduling of this client must not
    # look like a client gone silent
    args += ["--lockstep", "--lockstep-timeout", "2"] if lockstep else []
    with mock_process(args) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            c.hello()
            c.wait_sim(0.6)
            _arm_offboard(c)
            leads = _leads_of_late_answers(c, 12)
            if not lockstep:  # the fault lockstep removes: the clock runs on
                assert max(leads) > 0.15, leads
                return
            # the clock never ran more than the lead (+ one 2 ms tick) past an unanswered
            # sample. The sample waited for may be one period older than the question: sent
            # while the previous answer was on the wire, so that answer closed it (a busy
            # machine showed 0.04 once, loaded run 6). A free clock runs 0.24 s.
            assert max(leads) <= LEAD_S + SAMPLE_PERIOD_S + 0.0025, leads
            assert sorted(leads)[len(leads) // 2] <= LEAD_S + 0.0025, leads
            # silence: the hold times out, the clock runs free, PX4's offboard-loss failsafe
            # leaves OFFBOARD (COM_OF_LOSS_T of sim time later)
            t_quiet = time.monotonic()
            c.wait("HEARTBEAT", lambda m: m.custom_mode != px4_mode(6), timeout_s=8.0)
            assert time.monotonic() - t_quiet < 2.0 + 3.0
        finally:
            c.close()
        summary = mp.stop()
    assert summary["lockstep_holds"] >= 10
    assert summary["lockstep_timeouts"] >= 1
