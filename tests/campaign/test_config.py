"""The campaign file: what it accepts, and errors that name the file, the key and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from asmc_offboard.campaign.config import load_campaign
from asmc_offboard.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent.parent

GOOD = """\
runs: 3
controllers: [asmc, pid, benchmark, autopilot]
output: out/c
windows: {after_s: 8, hold_s: 0.5}
targets:
  - name: px4
    autopilot: px4
    connect: udpin:127.0.0.1:14540
    launch: {command: [px4, -d], cwd: /tmp, env: {PX4_SIM_MODEL: sihsim_quadx}, ready_after_s: 5}
    fly_args: [--take-over-armed]
    missions: [hover, rising_circle]
  - name: mock
    autopilot: ardupilot
    speedup: 4
    between_flights_s: 2
    missions: [mine.yaml]
"""


def _write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "mine.yaml").write_text("name: mine\nsegments:\n  - {kind: takeoff, altitude_m: 1}\n"
                                        "  - {kind: land}\n")
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


def test_that_a_full_campaign_file_reads_into_its_values(tmp_path):
    c = load_campaign(_write(tmp_path, GOOD))
    assert c.runs == 3 and c.controllers == ("asmc", "pid", "benchmark", "autopilot")
    assert c.output == Path("out/c") and c.windows.after_s == 8 and c.windows.hold_s == 0.5
    assert c.windows.before_s == 5.0   # the default
    px4, mock = c.targets
    assert px4.connect == "udpin:127.0.0.1:14540" and px4.launch.per == "flight"
    assert px4.launch.env == (("PX4_SIM_MODEL", "sihsim_quadx"),)
    assert px4.launch.ready_after_s == 5 and px4.fly_args == ("--take-over-armed",)
    assert mock.connect is None and mock.speedup == 4 and mock.launch is None
    assert mock.missions == ("mine.yaml",) and mock.between_flights_s == 2


@pytest.mark.parametrize("change, key, words", [
    (("runs: 3", "runs: 0"), "runs", "out of range"),
    (("runs: 3", "runs: 1.5"), "runs", "whole number"),
    (("[asmc, pid, benchmark, autopilot]", "[asmc, lqr]"), "controllers",
     "'lqr' is not allowed; allowed: asmc, pid, benchmark, autopilot"),
    (("autopilot: px4", "autopilot: inav"), "targets[0].autopilot", "allowed: 'px4', 'ardupilot'"),
    (("    connect: udpin:127.0.0.1:14540\n", ""), "targets[0].launch", "needs 'connect'"),
    (("speedup: 4", "speedup: 40"), "targets[1].speedup", "out of range"),
    (("missions: [mine.yaml]", "missions: [nope]"), "targets[1].missions[0]",
     "neither a mission file nor a bundled mission"),
    (("missions: [mine.yaml]", "missions: []"), "targets[1].missions", "at least 1"),
    (("fly_args: [--take-over-armed]", "fly_arg: []"), "targets[0].fly_arg", "not a known key"),
    (("ready_after_s: 5}", "ready_after_s: 5, per: run}"), "targets[0].launch.per",
     "allowed: 'flight', 'target'"),
    (("name: mock", "name: px4"), "targets", "two targets share a name"),
    (("name: mock", "name: a/b"), "targets[1].name", "it names a folder"),
])
def test_that_a_bad_value_names_the_file_the_key_and_what_is_allowed(tmp_path, change, key,
                                                                     words):
    path = _write(tmp_path, GOOD.replace(*change))
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.path == str(path) and err.value.key == key
    assert words in str(err.value)


def test_that_a_speedup_with_connect_is_refused(tmp_path):
    text = GOOD.replace("    connect: udpin:127.0.0.1:14540\n",
                        "    connect: udpin:127.0.0.1:14540\n    speedup: 2\n")
    with pytest.raises(ConfigError, match="embedded mock only"):
        load_campaign(_write(tmp_path, text))


def test_that_missions_not_yet_there_are_accepted_for_report_only(tmp_path):
    path = _write(tmp_path, GOOD.replace("missions: [mine.yaml]", "missions: [later_one]"))
    assert load_campaign(path, check_missions=False).targets[1].missions == ("later_one",)


def test_that_the_sample_campaign_for_the_real_sitls_reads():
    c = load_campaign(ROOT / "benchmarks" / "campaigns" / "sitl_disturbances.yaml",
                      check_missions=False)
    px4, ap = c.targets
    assert px4.launch.per == "flight" and px4.connect == "udpin:127.0.0.1:14540"
    assert ap.launch.per == "target" and ap.between_flights_s > 0
    assert ap.connect == "tcp:127.0.0.1:5760" and "--set-guid-options" in ap.fly_args
    assert set(px4.missions) == {"payload_step_px4", "payload_drop_px4", "thrust_loss_px4"}
    assert len(ap.missions) == 4 and c.controllers == ("asmc", "pid", "benchmark", "autopilot")


def test_that_the_command_refuses_a_bad_file_in_one_line_before_flying(tmp_path, capsys):
    from asmc_offboard.cli import main

    path = _write(tmp_path, GOOD.replace("runs: 3", "runs: -1"))
    assert main(["campaign", str(path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (f"asmc-offboard: error: {path}: key 'runs': = -1 is out of range; "
                    "allowed: [1, 1000]")
    assert not (tmp_path / "out").exists()
