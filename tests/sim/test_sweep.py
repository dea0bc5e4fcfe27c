"""Robustness sweep and tuning: one kernel for batch and single flights, statistics, CLIs."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_scenario, bundled_sweep, bundled_vehicle

from asmc_offboard.config import load_controller, read_yaml
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_TUNE
from asmc_offboard.core import layout as L
from asmc_offboard.errors import ConfigError
from asmc_offboard.sim import sweep as S
from asmc_offboard.sim import tune as T
from asmc_offboard.sim.simulate import run_scenario

V = bundled_vehicle()
C = bundled_controller()
SC = bundled_scenario("C")
R = bundled_sweep()


@pytest.mark.parametrize("kind", ["asmc", "benchmark", "pid"])
def test_that_batch_and_single_paths_fly_identical_trajectories(kind):
    flights = S.sample_flights(R, SC, V, 6, seed=11)
    summary, logs = S.fly_batch(kind, flights, C, V, SC, log_every=1, duration_s=3.0)
    for i in (0, 3, 5):
        s1, l1 = S.fly_batch(kind, flights.subset([i]), C, V, SC, log_every=1, duration_s=3.0)
        np.testing.assert_allclose(l1[0], logs[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(s1[0], summary[i], rtol=0, atol=1e-9)
    # flights differ from each other (the randomisation is real)
    assert np.max(np.abs(logs[0, :, L.L_X] - logs[1, :, L.L_X])) > 1e-3


def test_that_a_zero_range_sweep_flight_equals_the_scenario_path():
    zero = replace(R, **{f: (0.0, 0.0) for f in ("payload_fraction", "dist_amp_m_s2",
                                                   "dist_omega_rad_s", "dist_step_z_m_s2",
                                                   "dist_amp_rot_rad_s2", "init_pos_m", "init_att_rad",
                                                   "noise_pos_m", "noise_vel_m_s", "noise_att_rad",
                                                   "noise_rate_rad_s", "control_jitter")},
                   inertia_scale=(1.0, 1.0), control_period_s=(0.001, 0.001))
    scen_b = bundled_scenario("B")
    flights = S.sample_flights(zero, scen_b, V, 1, seed=0)
    flights.pr[0, L.PR_M0] = V.mass_kg
    _, logs = S.fly_batch("asmc", flights, C, V, scen_b, log_every=1, duration_s=5.0)
    ref = run_scenario(replace(scen_b, duration_s=5.0), "asmc", V, C)
    np.testing.assert_allclose(logs[0, :, L.L_X:L.L_X + 12], ref.state, rtol=0, atol=1e-9)


def test_that_sampling_is_seeded_and_within_ranges():
    a = S.sample_flights(R, SC, V, 50, seed=3)
    b = S.sample_flights(R, SC, V, 50, seed=3)
    np.testing.assert_array_equal(a.pr, b.pr)
    np.testing.assert_array_equal(a.so, b.so)
    assert np.all((a.payload_fraction >= 0.0) & (a.payload_fraction <= 0.4))
    scale = a.vp[:, L.VP_IX] / V.ixx_kg_m2
    assert np.all((scale >= 0.8) & (scale <= 1.2))
    assert not np.array_equal(a.pr, S.sample_flights(R, SC, V, 50, seed=4).pr)


def test_that_divergent_flights_are_counted_as_failures():
    flights = S.sample_flights(R, SC, V, 4, seed=1)
    flights.pr[1, L.PR_DIST] = 60.0                  # 60 m/s² sinusoid on x: no controller holds it
    flights.pr[1, L.PR_DIST + 1] = 1.0
    summary, _ = S.fly_batch("asmc", flights, C, V, SC, duration_s=12.0)
    st = S.statistics(summary)
    assert summary[1, L.S_FAILED] != 0 and st.failure_rate == pytest.approx(0.25)
    assert sum(st.failures.values()) == 1


def test_that_bad_ranges_are_rejected(tmp_path):
    text = (DEFAULT_CONTROLLER.parent / "sweep.yaml").read_text().replace(
        "payload_fraction: [0.0, 0.4]", "payload_fraction: [0.5, 0.4]")
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"sweep\.payload_fraction.*lo must not exceed hi"):
        S.load_sweep_config(p)


def test_that_tuning_never_worsens_the_training_objective_and_writes_a_valid_config(tmp_path):
    base = read_yaml(DEFAULT_CONTROLLER)
    tune = T.load_tune_config(DEFAULT_TUNE, base)
    flights = S.sample_flights(R, SC, V, 4, seed=5)
    before = T.score(C, tune, flights, V, SC, 12.0).objective
    x, j, used = T.optimise(base, tune, flights, V, SC, budget=40, seed=0, duration_s=12.0)
    assert used == 40
    for p, v in zip(tune.params, x):
        assert p.lo <= v <= p.hi
    out = tmp_path / "tuned.yaml"
    T.write_config(T.apply(base, tune, x), out, "# test\n")
    tuned = load_controller(out)
    assert tuned.asmc.channel("y").k1 == pytest.approx(x[0])     # y tied to x
    # the objective reported is the one the written config actually scores (not just the
    # optimiser's bookkeeping), and the search found better gains than the start: measured on
    # 2026-12-15 (seeded, deterministic) 0.06053 -> 0.04747 from today's defaults (from the proposed
    # x/y gains: 0.1637 -> 0.04747, the same optimum); the start is 1.28x the optimum, so the
    # bound on the result is the measured value + 10 %, below the start
    assert T.score(tuned, tune, flights, V, SC, 12.0).objective == pytest.approx(j, rel=1e-9)
    assert before == pytest.approx(0.06053, rel=1e-3)
    assert j <= 1.1 * 0.04747 < before


@pytest.mark.e2e   # the CLI in its own process
def test_that_sweep_cli_writes_json_figures_and_table(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "sweep", "--n", "20",
                           "--duration", "12", "--seed", "2", "--out", str(tmp_path), "--json"],
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert set(doc["controllers"]) == {"asmc", "benchmark", "pid"} and doc["seed"] == 2
    # the CLI reports what the library computes for the same seeded flights
    flights = S.sample_flights(R, SC, V, 20, seed=2)
    for kind in ("asmc", "pid"):
        summary, _ = S.fly_batch(kind, flights, C, V, SC, duration_s=12.0)
        st = S.statistics(summary)
        c = doc["controllers"][kind]
        assert c["n"] == 20 and c["failure_rate"] == st.failure_rate == 0.0
        assert c["failures"] == st.failures
        for key in ("p50", "p95", "max"):
            assert c["ss_rmse_m"][key] == pytest.approx(getattr(st.ss_rmse_m, key), rel=1e-9)
        assert c["thrust_tv_n"]["p50"] == pytest.approx(st.thrust_tv_n.p50, rel=1e-9)
    assert (tmp_path / "sweep_cdf.png").exists() and (tmp_path / "sweep_hist.png").exists()
