"""The paper's controller as stateful objects for a real-time loop (the offboard controller).

`OuterAsmc` is the position loop + converter: position/velocity and a reference in, collective
thrust and desired roll/pitch/yaw out. `InnerAsmc` is the attitude loop: desired angles in (through
the command filter), torques out. Both call the same compiled kernels as the simulator, with the
dt the caller measured, so a loop driven by vehicle timestamps behaves as the simulation does.
ENU world, FLU body, SI units.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numba import njit

from asmc_offboard.config import ControllerConfig, VehicleParams
from asmc_offboard.control.trajectories import RefSample
from asmc_offboard.core import layout as L
from asmc_offboard.core.converter import convert
from asmc_offboard.core.loops import asmc_outer, attitude_loop, finish_command, pid_outer


class ControllerKind(enum.Enum):
    """The three controllers of the project: the paper's ASMC, its constant-gain sign(s)
    benchmark and the PX4-style PID cascade (docs/control-law.md)."""

    ASMC = "asmc"
    BENCHMARK = "benchmark"
    PID = "pid"

    @property
    def code(self) -> int:
        return {"asmc": L.KIND_ASMC, "benchmark": L.KIND_BENCHMARK, "pid": L.KIND_PID}[self.value]


@dataclass(frozen=True)
class OuterCommand:
    """Output of one outer-loop update."""

    thrust_n: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    acc_cmd_enu_m_s2: np.ndarray     # (ux, uy, uz) after limits
    s: np.ndarray                    # sliding variables (x, y, z)
    gamma_hat: np.ndarray            # Γ̂ (x, y, z) [m/s²]
    c_hat: np.ndarray                # Ĉ (x, y, z)
    saturated: bool                  # a limit was active (integral and Γ̂ held next update)
    drag_1_s: np.ndarray | None = None  # adaptive drag estimate θ̂ (x, y, z) [1/s], 0 when off


@dataclass(frozen=True)
class InnerCommand:
    """Output of one inner-loop update."""

    torque_n_m: np.ndarray            # (u2, u3, u4) roll, pitch, yaw torques [N m]
    att_ref_rad: np.ndarray          # filtered (φd, θd, ψd)
    att_rate_ref_rad_s: np.ndarray   # their first derivatives
    att_acc_ref_rad_s2: np.ndarray   # their second derivatives
    s: np.ndarray                    # sliding variables (roll, pitch, yaw)
    gamma_hat: np.ndarray
    c_hat: np.ndarray


@njit(cache=True)
def _outer_update(cs, cp, chp, xm, ref, kind, dt, out):
    if kind == L.KIND_PID:
        ux, uy, uz = pid_outer(cs, cp, xm, ref, dt)
    else:
        ux, uy, uz = asmc_outer(cs, cp, chp, xm, ref, kind == L.KIND_BENCHMARK, dt)
    u1, phi_d, theta_d, tilt_sat = convert(ux, uy, uz, xm[8], cp[L.CP_M0], cp[L.CP_G],
                                           cp[L.CP_TILT])
    if tilt_sat:
        cs[L.CS_SAT] = 1.0
    cs[L.CS_INIT] = 1.0
    out[0], out[1], out[2], out[3] = u1, phi_d, theta_d, ux
    out[4], out[5] = uy, uz


@njit(cache=True)
def _inner_update(cs, cp, chp, xm, phi_d, theta_d, psi_d, thrust_n, kind, dt, att, w, u):
    first = cs[L.CS_INIT] < 0.5
    u2, u3, u4 = attitude_loop(cs, cp, chp, kind == L.KIND_PID, kind == L.KIND_BENCHMARK, xm,
                               phi_d, theta_d, psi_d, first, dt, att)
    finish_command(cs, cp, thrust_n, u2, u3, u4, w, u)


class _PackedLoop:
    """What both loops share: the controller packed for the compiled kernels, and its kind."""

    def __init__(self, controller: ControllerConfig, nominal: VehicleParams,
                 kind: ControllerKind = ControllerKind.ASMC) -> None:
        from asmc_offboard.config.packing import pack_channels, pack_controller
        self._cp = pack_controller(controller, nominal)
        self._chp = pack_channels(controller)
        self.kind = ControllerKind(kind)
        self._kind = self.kind.code


class OuterAsmc(_PackedLoop):
    """The position loop + converter: the ASMC by default, or the paper's sign(s) benchmark or the
    PID cascade's position/velocity loops (`kind`)."""

    def __init__(self, controller: ControllerConfig, nominal: VehicleParams,
                 kind: ControllerKind = ControllerKind.ASMC) -> None:
        super().__init__(controller, nominal, kind)
        self._xm = np.zeros(L.NX)
        self._out = np.zeros(6)
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next update re-initialises the integrals (s(0) = 0)."""
        self._cs = np.zeros(L.NCS)

    def hold_integrators(self) -> None:
        """Anti-windup from outside: a saturation downstream (e.g. thrust) holds ∫e and Γ̂ next update."""
        self._cs[L.CS_SAT] = 1.0

    def update(self, pos_enu_m, vel_enu_m_s, ref: RefSample | np.ndarray, yaw_rad: float,
               dt_s: float) -> OuterCommand:
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self._xm[0:3] = pos_enu_m
        self._xm[3:6] = vel_enu_m_s
        self._xm[8] = yaw_rad
        r = ref.as_vector() if isinstance(ref, RefSample) else np.asarray(ref, dtype=float)
        _outer_update(self._cs, self._cp, self._chp, self._xm, r, self._kind, float(dt_s),
                      self._out)
        ch = self._cs[L.CS_CH:L.CS_CH + 9].reshape(3, 3)
        return OuterCommand(
            thrust_n=float(self._out[0]), roll_rad=float(self._out[1]),
            pitch_rad=float(self._out[2]), yaw_rad=float(r[L.R_YAW]),
            acc_cmd_enu_m_s2=self._out[3:6].copy(), s=self._cs[L.CS_S:L.CS_S + 3].copy(),
            gamma_hat=ch[:, 1].copy(), c_hat=ch[:, 2].copy(),
            saturated=bool(self._cs[L.CS_SAT] > 0.5),
            drag_1_s=self._cs[L.CS_DRAG:L.CS_DRAG + 3].copy())


class InnerAsmc(_PackedLoop):
    """The attitude loop: command filter + three sliding channels → torques (docs/control-law.md, inner), or
    the benchmark's sign(s) channels, or the PID cascade's attitude P → rate PID (`kind`)."""

    def __init__(self, controller: ControllerConfig, nominal: VehicleParams,
                 kind: ControllerKind = ControllerKind.ASMC) -> None:
        super().__init__(controller, nominal, kind)
        self.inertia_kg_m2 = np.array([nominal.ixx_kg_m2, nominal.iyy_kg_m2, nominal.izz_kg_m2])
        self._xm = np.zeros(L.NX)
        self._att = np.zeros(9)
        self._w = np.zeros(4)
        self._u = np.zeros(4)
        self.reset()

    def reset(self) -> None:
        self._cs = np.zeros(L.NCS)

    def hold_integrators(self) -> None:
        """Anti-windup from outside: the command saturated downstream (the rates level's rate
        setpoint clipped), so the next update holds the inner channels' ∫e and Γ̂."""
        self._cs[L.CS_INNER_SAT] = 1.0

    def update(self, euler_rad, euler_rates_rad_s, roll_d_rad: float, pitch_d_rad: float,
               yaw_d_rad: float, thrust_n: float, dt_s: float) -> InnerCommand:
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self._xm[6:9] = euler_rad
        self._xm[9:12] = euler_rates_rad_s
        _inner_update(self._cs, self._cp, self._chp, self._xm, float(roll_d_rad),
                      float(pitch_d_rad), float(yaw_d_rad), float(thrust_n), self._kind, float(dt_s),
                      self._att, self._w, self._u)
        ch = self._cs[L.CS_CH + 9:L.CS_CH + 18].reshape(3, 3)
        return InnerCommand(
            torque_n_m=self._u[1:4].copy(), att_ref_rad=self._att[0:3].copy(),
            att_rate_ref_rad_s=self._att[3:6].copy(), att_acc_ref_rad_s2=self._att[6:9].copy(),
            s=self._cs[L.CS_S + 3:L.CS_S + 6].copy(), gamma_hat=ch[:, 1].copy(),
            c_hat=ch[:, 2].copy())
