"""Fly a scenario in simulation with one controller: packs configs, runs the compiled simulator.

The single-vehicle path is the batch simulator with N = 1 and a full-rate log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asmc_offboard.config import ControllerConfig, VehicleParams
from asmc_offboard.config.packing import pack_channels, pack_controller, pack_vehicle
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.core import layout as L
from asmc_offboard.core.closed_loop import empty_outputs, simulate_batch
from asmc_offboard.sim.scenarios import Scenario


@dataclass(frozen=True)
class SimResult:
    """A flown scenario: full-rate time series (ENU/FLU, SI) and the kernel's summary."""

    scenario: str
    controller: ControllerKind
    dt_s: float
    steady_state_from_s: float
    t_s: np.ndarray            # (n,)
    state: np.ndarray          # (n, 12)
    ref: np.ndarray            # (n, 12)
    u: np.ndarray              # (n, 4) applied u1 [N], u2..u4 [N m]
    u_acc: np.ndarray          # (n, 3) outer acceleration command [m/s²]
    s: np.ndarray              # (n, 6) sliding variables
    gamma_hat: np.ndarray      # (n, 6)
    c_hat: np.ndarray          # (n, 6)
    att_d: np.ndarray          # (n, 3) desired attitude [rad]
    failed: int                # layout.FAIL_* code
    c1: np.ndarray             # (6,) the benchmark's constant gains, for the gain figure

    @property
    def error(self) -> np.ndarray:
        """Position error e = p − p_d, (n, 3) [m]."""
        return self.state[:, 0:3] - self.ref[:, 0:3]


@dataclass(frozen=True)
class SimOptions:
    """Per-flight options of the simulator (noise std devs, control period and its jitter)."""

    noise_pos_m: float = 0.0
    noise_vel_m_s: float = 0.0
    noise_att_rad: float = 0.0
    noise_rate_rad_s: float = 0.0
    control_period_s: float = 0.0      # 0: every physics step
    control_jitter: float = 0.0        # fraction of the period, uniform ±
    seed: int = 0
    ground: bool = False

    def pack(self, dt_s: float) -> np.ndarray:
        so = np.zeros(L.NSO)
        so[L.SO_NPOS], so[L.SO_NVEL] = self.noise_pos_m, self.noise_vel_m_s
        so[L.SO_NATT], so[L.SO_NRATE] = self.noise_att_rad, self.noise_rate_rad_s
        so[L.SO_TCTRL] = max(self.control_period_s, dt_s)
        so[L.SO_JITTER] = self.control_jitter
        so[L.SO_SEED] = self.seed
        so[L.SO_GROUND] = 1.0 if self.ground else 0.0
        return so


def run_scenario(scenario: Scenario, controller: ControllerKind | str, vehicle: VehicleParams,
                 ctrl: ControllerConfig, plant: VehicleParams | None = None,
                 options: SimOptions | None = None, x0: np.ndarray | None = None) -> SimResult:
    """Fly `scenario` with one controller. `plant` defaults to the nominal `vehicle`."""
    kind = ControllerKind(controller)
    plant = plant or vehicle
    n_steps = int(round(scenario.duration_s / scenario.dt_s))
    ss_step = int(round(scenario.steady_state_from_s / scenario.dt_s))
    logs, summary = empty_outputs(1, n_steps, 1)
    x = np.zeros((1, L.NX)) if x0 is None else np.asarray(x0, dtype=float).reshape(1, L.NX)
    simulate_batch(kind.code, x, np.zeros((1, L.NCS)), pack_controller(ctrl, vehicle)[None],
                   pack_channels(ctrl)[None], pack_vehicle(plant)[None],
                   scenario.profile.pack()[None], (options or SimOptions()).pack(scenario.dt_s)[None],
                   scenario.reference.params[None], n_steps, scenario.dt_s, ss_step, 1, logs,
                   summary)
    log = logs[0]
    failed = int(summary[0, L.S_FAILED])
    if failed:
        n_ok = int(round(summary[0, L.S_FAIL_T] / scenario.dt_s)) + 1
        log = log[:n_ok]
    return SimResult(
        scenario=scenario.name, controller=kind, dt_s=scenario.dt_s,
        steady_state_from_s=scenario.steady_state_from_s, t_s=log[:, L.L_T],
        state=log[:, L.L_X:L.L_X + 12], ref=log[:, L.L_REF:L.L_REF + 12],
        u=log[:, L.L_U:L.L_U + 4], u_acc=log[:, L.L_UACC:L.L_UACC + 3],
        s=log[:, L.L_S:L.L_S + 6], gamma_hat=log[:, L.L_GH:L.L_GH + 6],
        c_hat=log[:, L.L_CH:L.L_CH + 6], att_d=log[:, L.L_ATTD:L.L_ATTD + 3], failed=failed,
        c1=pack_channels(ctrl)[:, L.CH_C1].copy())
