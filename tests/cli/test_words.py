"""What the commands say (issue 21, item 7): plain numbers, sentences naming the file, one-line
YAML errors with line and column, no `nan` where there is nothing to measure, and flags that do
not apply refused. Each runs the command as a user does, in a subprocess."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.e2e


def run_cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "asmc_offboard", *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def _error(proc) -> str:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("asmc-offboard: error: ")
    return line.removeprefix("asmc-offboard: error: ")


def test_that_check_prints_the_fence_as_plain_numbers():
    proc = run_cli("check", "hover", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    (safety,) = [ln for ln in proc.stdout.splitlines() if ln.startswith("safety:")]
    assert safety.startswith("safety: fence x [-2, 2] y [-2, 2] z [-0.5, 3] m")
    assert "np." not in proc.stdout


def test_that_a_mission_leaving_the_fence_names_it_in_plain_numbers(tmp_path):
    mission = tmp_path / "fence.yaml"
    mission.write_text("name: x\nsafety: {geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}}\n"
                       "segments:\n  - {kind: takeoff, altitude_m: 1.0}\n"
                       "  - {kind: goto, position_enu_m: [5, 0, 1], speed_m_s: 1}\n"
                       "  - {kind: land}\n")
    proc = run_cli("check", str(mission), "--no-plot")
    assert proc.returncode == 2
    line = _error(proc)
    assert "the reference leaves the geofence on x" in line and "fence x: [-2.0, 2.0])" in line
    assert "np." not in proc.stderr


def test_that_a_missing_config_file_is_a_sentence_naming_it(tmp_path):
    missing = tmp_path / "nope.yaml"
    line = _error(run_cli("simulate", "--scenario", "A", "--config", str(missing),
                          "--out", str(tmp_path / "o")))
    assert line == f"{missing}: cannot be read: No such file or directory"


def test_that_bad_yaml_is_one_line_with_file_line_and_column(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsegments:\n  - kind: hold\n   duration_s: [1\n")
    for argv in (["check", str(bad)], ["simulate", "--scenario", "A", "--config", str(bad),
                                       "--out", str(tmp_path / "o")]):
        line = _error(run_cli(*argv))
        assert line.startswith(f"{bad}:4:4: is not valid YAML: ")
        assert "<unicode string>" not in line


def test_that_report_on_a_mission_without_trajectory_says_so_instead_of_nan(tmp_path):
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent.parent / "flight"))
    from test_log import synthetic_rows, write_log

    rows = [r for r in synthetic_rows() if r[1] < 2.0]  # the hold segment only
    log = write_log(tmp_path / "log", rows)
    proc = run_cli("report", str(log), "--no-plots")
    assert proc.returncode == 0, proc.stderr
    assert "RMSE: nan" not in proc.stdout
    assert "none, this mission has no trajectory segment" in proc.stdout


@pytest.mark.parametrize("flags, expected", [
    (["--connect-timeout", "-1"], "--connect-timeout -1: must be a positive number of seconds"),
    (["--connect", "udpin:127.0.0.1:9", "--speedup", "3"],
     "--speedup applies to the embedded mock only"),
    (["--connect", "udpin:127.0.0.1:9", "--scenario", "C"],
     "--scenario applies to the embedded mock only"),
    (["--speedup", "0"], "--speedup: key 'speedup': = 0 is out of range; allowed 0.01 .. 1000"),
    (["--scenario", "D"], "--scenario: key 'scenario': = 'D' is not a scenario of the bundled"),
])
def test_that_fly_flags_that_cannot_apply_are_refused_before_anything_starts(tmp_path, flags,
                                                                            expected):
    line = _error(run_cli("fly", "hover", "--quiet", "--log", str(tmp_path / "log"), *flags))
    assert expected in line
    assert not (tmp_path / "log").exists()


def test_that_check_lists_a_missions_actions():
    proc = run_cli("check", "motor_loss_ardupilot", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    i = lines.index("actions: 2, on_refused hold, restore_params true")
    assert lines[i + 1].split() == ["0", "set_param", "17.00", "SIM_ENGINE_MUL=0.8", "(at_s)"]
    assert lines[i + 2].split() == ["1", "set_param", "18.00", "SIM_ENGINE_FAIL=1", "(at_s)"]
    assert lines[-1] == "OK"


def test_that_check_refuses_a_bad_action_naming_the_file_the_action_and_the_key(tmp_path):
    mission = tmp_path / "act.yaml"
    mission.write_text("name: x\nsegments:\n  - {kind: takeoff, altitude_m: 1.0}\n"
                       "  - {kind: hold, duration_s: 5}\n  - {kind: land}\n"
                       "actions:\n  - {at_segment: 1, set_param: {name: SIH_MASS, value: 1.3}}\n"
                       "  - {at_s: 4, gripper: open}\n")
    line = _error(run_cli("check", str(mission), "--no-plot"))
    assert line == f"{mission}: action 1 (gripper): key 'gripper': 'open': allowed release or grab"
