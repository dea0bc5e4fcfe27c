"""`asmc-offboard simulate` end to end, as a user runs it (a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "asmc_offboard", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_that_simulate_prints_json_and_writes_metrics_and_figures(tmp_path):
    proc = run_cli("simulate", "--scenario", "A", "--controller", "asmc", "benchmark", "--out",
                   str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    a = doc["controllers"]["asmc"]
    assert a["axes"]["z"]["overshoot_pct"] <= 10.0 and a["axes"]["x"]["settling_time_s"] <= 8.0
    assert json.loads((tmp_path / "metrics.json").read_text()) == doc
    for fig in ("path_3d", "position", "attitude", "errors", "controls", "gains"):
        assert (tmp_path / f"{fig}.png").stat().st_size > 10_000


def test_that_simulate_table_names_every_controller(tmp_path):
    proc = run_cli("simulate", "--scenario", "C", "--controller", "asmc", "pid", "--out",
                   str(tmp_path), "--no-plots")
    assert proc.returncode == 0, proc.stderr
    assert "asmc" in proc.stdout and "pid" in proc.stdout and "ss RMSE" in proc.stdout


def test_that_a_bad_config_is_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "v.yaml"
    bad.write_text("vehicle:\n  mass_kg: -2\n")
    proc = run_cli("simulate", "--scenario", "A", "--vehicle", str(bad), "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "vehicle.mass_kg" in proc.stderr and "Traceback" not in proc.stderr
