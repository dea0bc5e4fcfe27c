"""A flight refused because the vehicle is still armed from the last one is flown again.

Real ArduPilot SITL, 2026-12-25: after a finished flight in a 10 m/s wind handed back in LAND,
the next flight found the vehicle still armed in LAND 10 s later (between_flights_s) and fly
refused it, touching nothing (exit 2, VehicleAlreadyArmed), so the cell had no result. The
campaign must wait and fly it again; any other refusal is a result and is not retried.

`fly_one` (the fly subprocess) is replaced by a stand-in that writes what fly writes, so the
runner's loop is tested without a vehicle; the real flights are in test_campaign_mock.py."""

from __future__ import annotations

import json

import pytest

from asmc_offboard.campaign import runner
from asmc_offboard.campaign.config import load_campaign


def _campaign(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("runs: 1\ncontrollers: [asmc]\noutput: out\ntargets:\n"
                    "  - name: ap\n    autopilot: ardupilot\n    connect: tcp:127.0.0.1:5760\n"
                    "    missions: [hover]\n")
    return load_campaign(path)


def _stand_in(details):
    calls = []

    def fly_one(spec, campaign_dir, say):
        detail = details[min(len(calls), len(details) - 1)]
        calls.append(spec.folder)
        spec.folder.mkdir(parents=True, exist_ok=True)
        reason = "finished" if detail is None else "error"
        (spec.folder / "meta.json").write_text(json.dumps(
            {"exit_reason": reason, "exit_detail": detail or "", "rows": 10}))
        return {"exit_code": 0 if detail is None else 2, "wall_s": 1.0, "timed_out": False,
                "interrupted": False, "output_tail": []}
    return fly_one, calls


@pytest.mark.parametrize("details, flights, waits", [
    (["VehicleAlreadyArmed: the vehicle ... is already armed, in LAND", None], 2, 1),
    (["VehicleAlreadyArmed: ..."] * 9, 1 + runner.ARMED_RETRIES, runner.ARMED_RETRIES),
    (["GuidOptionsError: GUID_OPTIONS bit 3 is clear"], 1, 0),
    ([None], 1, 0),
])
def test_that_only_an_armed_refusal_is_flown_again_and_not_forever(
        tmp_path, monkeypatch, details, flights, waits):
    fly_one, calls = _stand_in(details)
    monkeypatch.setattr(runner, "fly_one", fly_one)
    slept = []
    runner.fly_campaign(_campaign(tmp_path), tmp_path / "out", say=lambda _: None,
                        sleep=slept.append)
    assert len(calls) == flights
    assert slept == [runner.ARMED_RETRY_S] * waits


def test_that_a_vehicle_armed_for_good_gets_a_fresh_autopilot_instance(tmp_path, monkeypatch):
    """Real ArduPilot SITL stayed armed in LAND on the ground for over a minute after a flight
    in a 10 m/s wind (landed_state LANDING, motors at 1150-1275 us): a target's shared instance
    is then restarted and the flight flown once more."""
    path = tmp_path / "c.yaml"
    path.write_text("runs: 1\ncontrollers: [asmc]\noutput: out\ntargets:\n"
                    "  - name: ap\n    autopilot: ardupilot\n    connect: tcp:127.0.0.1:5760\n"
                    "    launch: {command: [sleep, '60'], ready_after_s: 0, per: target}\n"
                    "    missions: [hover]\n")
    armed = ["VehicleAlreadyArmed: ..."] * (1 + runner.ARMED_RETRIES)
    fly_one, calls = _stand_in([*armed, None])
    monkeypatch.setattr(runner, "fly_one", fly_one)
    said = []
    runner.fly_campaign(load_campaign(path), tmp_path / "out", say=said.append,
                        sleep=lambda _s: None)
    assert len(calls) == len(armed) + 1
    assert sum("starting the autopilot of ap" in line for line in said) == 2
    assert len(list((tmp_path / "out" / "ap" / "sitl").glob("*.log"))) == 2
    assert json.loads((calls[-1] / "meta.json").read_text())["exit_reason"] == "finished"
