"""The noise-robust switching-gain law and the adaptive drag term (docs/control-law.md).

Known answers are worked out from the equations in docs/control-law.md, not from the code; the
behaviours (no ratchet under noise, still rising under a persistent error) are the reasons for
the law and are checked on seeded noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_vehicle
from proposed_gains import proposed_xy

from asmc_offboard.config import load_controller
from asmc_offboard.config.packing import pack_channels
from asmc_offboard.control.asmc import OuterAsmc
from asmc_offboard.control.trajectories import RefSample
from asmc_offboard.core import layout as L
from asmc_offboard.core.sliding import adapt_c_hat, adapt_c_hat_robust, channel_step

ROOT_CFG = proposed_xy(bundled_controller())  # the measured values below were taken with them
PAPER = pack_channels(load_controller("configs/controller_paper.yaml"))[L.CH_X]
ROBUST = pack_channels(ROOT_CFG)[L.CH_X]


def test_that_the_shipped_configs_are_the_paper_law_and_the_robust_law():
    assert PAPER[L.CH_SFTAU] == PAPER[L.CH_NOISEK] == PAPER[L.CH_LEAK] == 0.0
    assert (ROBUST[L.CH_SFTAU], ROBUST[L.CH_NOISEK], ROBUST[L.CH_LEAK]) == (0.3, 2.0, 0.02)


def test_that_one_robust_step_matches_the_hand_computed_value():
    # s = 0.4 constant from rest, first step: s_f = dt/(τ+dt) s, v = dt/(2+dt) (s - s_f)^2,
    # ε' = max(0.05, 2 sqrt(v)); rate = ϕ (s_f)^δ δ − λ (Ĉ − Ĉ0) with δ = tanh(|s_f| − ε')
    dt, s, c_hat = 0.02, 0.4, 1.0
    s_f = dt / (0.3 + dt) * s                      # 0.025
    v = dt / (2.0 + dt) * (s - s_f) ** 2            # 0.0013923
    eps = max(0.05, 2.0 * math.sqrt(v))             # 0.074627
    delta = math.tanh(abs(s_f) - eps)               # < 0: inside the dead zone
    phi = 1.0                                       # ϕdown
    rate = phi * max(abs(s_f), 1e-3) ** delta * delta - 0.02 * (c_hat - 0.1)
    st = np.zeros(L.NCS)
    out = adapt_c_hat_robust(st, 0, s, c_hat, ROBUST, 1.0, dt)
    assert out == pytest.approx(c_hat + dt * rate, rel=1e-12)
    assert st[L.CS_ADAPT] == pytest.approx(s_f) and st[L.CS_ADAPT + 1] == pytest.approx(v)


def _run(g, s_of_k, n, dt=0.02):
    st = np.zeros(L.NCS)
    c = g[L.CH_C0]
    for k in range(n):
        c = (adapt_c_hat_robust(st, 0, s_of_k(k), c, g, 1.0, dt) if g[L.CH_SFTAU] > 0
             else adapt_c_hat(s_of_k(k), c, g, 1.0, dt))
    return c


def test_that_noise_alone_ratchets_the_paper_law_but_not_the_robust_one():
    # |s| noise of 0.2 rms around zero (what real PX4 gave at hover), 120 s at 50 Hz
    rng = np.random.default_rng(7)
    noise = rng.normal(0.0, 0.2, 6000)
    paper = _run(PAPER, lambda k: noise[k], 6000)
    robust = _run(ROBUST, lambda k: noise[k], 6000)
    assert paper > 0.99 * PAPER[L.CH_CMAX]                # the paper's law rides at its cap
    assert robust < 0.5 * ROBUST[L.CH_CMAX]
    assert robust < 0.3


def test_that_a_persistent_error_still_raises_the_robust_gain():
    # a steady s = 0.5 with the same noise on top: the persistent part must still adapt Ĉ up
    rng = np.random.default_rng(8)
    noise = rng.normal(0.0, 0.05, 1500)
    robust = _run(ROBUST, lambda k: 0.5 + noise[k], 1500)
    assert robust > 1.5                                   # from Ĉ(0) = 0.1 in 30 s


def test_that_leakage_pulls_the_gain_back_to_its_initial_value():
    g = ROBUST.copy()
    g[L.CH_PHIUP] = g[L.CH_PHIDN] = 0.0                   # the law itself silent: leakage only
    st = np.zeros(L.NCS)
    c = 2.0
    for _ in range(5000):                                  # 100 s, λ = 0.02 /s
        c = adapt_c_hat_robust(st, 0, 0.0, c, g, 1.0, 0.02)
    expected = 0.1 + (2.0 - 0.1) * (1 - 0.02 * 0.02) ** 5000    # discrete decay to Ĉ0
    assert c == pytest.approx(expected, rel=1e-9)


def test_that_the_channel_uses_the_paper_law_when_the_robust_terms_are_zero():
    rng = np.random.default_rng(3)
    st_a, st_b = np.zeros(L.NCS), np.zeros(L.NCS)
    c = st_a[2] = PAPER[L.CH_C0]
    for e, ed in rng.normal(0, 0.3, (500, 2)):
        channel_step(st_a, 0, e, ed, PAPER, 1.0, False, False, 0.01)
        s = ed + PAPER[L.CH_K1] * e + PAPER[L.CH_K2] * st_b[0]
        st_b[0] += e * 0.01
        c = adapt_c_hat(s, c, PAPER, 1.0, 0.01)
    assert st_a[2] == pytest.approx(c, rel=1e-12)


def test_that_the_adaptive_drag_term_learns_a_linear_drag():
    # point mass ẍ = a_cmd − k v (k = 1 /s, PX4 SIH's drag per unit mass) on a 1 m circle at
    # 0.5 rad/s, 120 s at 50 Hz: θ̂ must approach −k on x and y
    import dataclasses

    cfg = ROOT_CFG
    chans = dict(cfg.asmc.channels)
    for a in ("x", "y"):
        chans[a] = dataclasses.replace(chans[a], drag_gamma=0.5, drag_max_1_s=3.0)
    cfg = dataclasses.replace(cfg, asmc=dataclasses.replace(cfg.asmc, channels=chans))
    veh = bundled_vehicle()
    errs = {}
    for name, c in (("off", ROOT_CFG), ("on", cfg)):
        outer = OuterAsmc(c, veh)
        p, v, dt = np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 0.0]), 0.02
        e = []
        for k in range(6000):
            t = k * dt
            ref = RefSample(np.array([math.sin(0.5 * t), 1 - math.cos(0.5 * t), 1.0]),
                            np.array([0.5 * math.cos(0.5 * t), 0.5 * math.sin(0.5 * t), 0.0]),
                            np.array([-0.25 * math.sin(0.5 * t), 0.25 * math.cos(0.5 * t), 0.0]),
                            0.0)
            cmd = outer.update(p, v, ref, 0.0, dt)
            acc = cmd.acc_cmd_enu_m_s2 - np.array([1.0, 1.0, 0.0]) * v
            v = v + acc * dt
            p = p + v * dt
            if t > 60:
                e.append(np.linalg.norm(p - ref.pos_enu_m))
        errs[name] = float(np.sqrt(np.mean(np.square(e))))
        if name == "on":
            assert cmd.drag_1_s[0] == pytest.approx(-1.0, abs=0.2)
            assert cmd.drag_1_s[1] == pytest.approx(-1.0, abs=0.2)
    assert errs["on"] < 0.5 * errs["off"]
