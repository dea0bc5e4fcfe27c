"""`asmc-offboard simulate` end to end, as a user runs it (a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from bundled_configs import bundled_controller, bundled_scenario, bundled_vehicle

pytestmark = pytest.mark.e2e   # each test runs the CLI in its own process


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "asmc_offboard", *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def test_that_simulate_prints_json_and_writes_metrics_and_figures(tmp_path):
    proc = run_cli("simulate", "--scenario", "A", "--controller", "asmc", "benchmark", "--out",
                   str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    a = doc["controllers"]["asmc"]
    # docs/results/scenarios.md, scenario A asmc: overshoot 0.0 %, settling 3.94 / 3.94 / 2.89 s
    assert a["axes"]["z"]["overshoot_pct"] <= 0.5
    assert a["axes"]["x"]["settling_time_s"] == pytest.approx(3.94, rel=0.1)
    assert a["axes"]["z"]["settling_time_s"] == pytest.approx(2.889, rel=0.1)
    assert json.loads((tmp_path / "metrics.json").read_text()) == doc
    for fig in ("path_3d", "position", "attitude", "errors", "controls", "gains"):
        assert (tmp_path / f"{fig}.png").stat().st_size > 10_000


def test_that_simulate_table_prints_the_values_the_library_computes(tmp_path):
    from asmc_offboard.sim.report_data import flight_metrics
    from asmc_offboard.sim.simulate import run_scenario
    proc = run_cli("simulate", "--scenario", "C", "--controller", "asmc", "pid", "--out",
                   str(tmp_path), "--no-plots")
    assert proc.returncode == 0, proc.stderr
    rows = {}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] in ("asmc", "pid") and parts[1] in ("x", "y", "z", "3d"):
            rows[parts[0], parts[1]] = parts[2:]
    assert set(rows) == {(c, a) for c in ("asmc", "pid") for a in ("x", "y", "z", "3d")}
    scen, vehicle, ctrl = bundled_scenario("C"), bundled_vehicle(), bundled_controller()
    for name in ("asmc", "pid"):
        m = flight_metrics(run_scenario(scen, name, vehicle, ctrl), scen.steady_state_from_s)
        # the 3-D row: full-flight RMSE, then the steady-state RMSE (4 decimals as printed)
        assert float(rows[name, "3d"][0]) == pytest.approx(m.rmse_3d_m, abs=5e-5)
        assert float(rows[name, "3d"][1]) == pytest.approx(m.ss_rmse_3d_m, abs=5e-5)
        for axis in "xyz":
            assert float(rows[name, axis][0]) == pytest.approx(m.axes[axis].rmse_m, abs=5e-5)
    # the values themselves, as measured on 2026-12-15 (docs/results/scenarios.md): ss RMSE 3-D
    # asmc 0.0078 m, pid 0.2982 m
    assert rows["asmc", "3d"][1] == "0.0078" and rows["pid", "3d"][1] == "0.2982"
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["controllers"]["asmc"]["ss_rmse_3d_m"] == pytest.approx(0.0078, abs=5e-5)


def test_that_a_bad_config_is_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "v.yaml"
    bad.write_text("vehicle:\n  mass_kg: -2\n")
    proc = run_cli("simulate", "--scenario", "A", "--vehicle", str(bad), "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "vehicle.mass_kg" in proc.stderr and "Traceback" not in proc.stderr
