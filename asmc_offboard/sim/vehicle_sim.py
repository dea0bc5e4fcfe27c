"""A simulated quadcopter with its own inner loops: the physics behind the mock vehicle.

`VehicleSim` flies the Eq. 8 model (the same compiled kernels as the scenario simulator) at a
fixed physics step, holding the last command: an attitude + thrust target (tracked by the paper's
inner ASMC or a PX4-like attitude/rate PID), a body-rate + thrust target, or a position target for
the vehicle's own PX4-style position cascade (the autopilot's takeoff, hold, land and return).
ENU world, FLU body, SI units. No clocks or sockets: the caller decides how time advances.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from asmc_offboard.config import ControllerConfig, VehicleParams
from asmc_offboard.config.packing import pack_channels, pack_controller, pack_vehicle
from asmc_offboard.core import layout as L
from asmc_offboard.core import vehicle_kernel as K
from asmc_offboard.core.kinematics import euler_to_body_rates
from asmc_offboard.sim.profiles import PlantProfile

_POSITION_GAIN_SLOTS = (L.CP_PXY, L.CP_PZ, L.CP_VPXY, L.CP_VIXY, L.CP_VDXY, L.CP_VPZ,
                        L.CP_VIZ, L.CP_VDZ)


class InnerLoopKind(enum.Enum):
    """The vehicle's own attitude loop."""

    ASMC = "asmc"
    PID = "pid"


@dataclass(frozen=True)
class VehicleState:
    """A snapshot of the simulated vehicle (true state, plus noise if configured)."""

    t_s: float
    pos_enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    acc_enu_m_s2: np.ndarray
    euler_rad: np.ndarray            # roll, pitch, yaw (ENU/FLU, Z-Y-X)
    euler_rates_rad_s: np.ndarray
    body_rates_flu_rad_s: np.ndarray
    rotor_speed_rad_s: np.ndarray    # (4,)
    thrust_n: float
    mass_kg: float
    on_ground: bool


@dataclass(frozen=True)
class PositionGains:
    """The position cascade's gains (position P -> velocity PID -> acceleration), per axis
    group: what `VehicleSim.set_position_gains` installs in place of the controller config's
    ``pid`` block (the mock's autopilots fly a companion's position target with their own
    parameters: PX4 MPC_*, ArduPilot PSC_*)."""

    pos_p_xy: float  # 1/s
    pos_p_z: float  # 1/s
    vel_p_xy: float  # 1/s
    vel_i_xy: float  # 1/s^2
    vel_d_xy: float  # -
    vel_p_z: float
    vel_i_z: float
    vel_d_z: float


class VehicleSim:
    """The Eq. 8 vehicle with a held command, advanced in fixed physics steps (default 1 kHz).

    ``controller`` holds the gains and limits the vehicle's own loops fly (its inner ASMC or
    PID, its position cascade); ``vehicle`` is the true plant's nominal model.
    """

    def __init__(self, vehicle: VehicleParams, controller: ControllerConfig,
                 inner: InnerLoopKind = InnerLoopKind.ASMC,
                 profile: PlantProfile | None = None, dt_s: float = 1e-3, seed: int = 0,
                 noise_std: dict[str, float] | None = None, drag_1_s: float = 0.0) -> None:
        if not 1e-5 <= dt_s <= 0.01:
            raise ValueError(f"dt_s = {dt_s} s is out of range; allowed: [1e-5, 0.01]")
        if not 0.0 <= drag_1_s <= 10.0:
            raise ValueError(f"drag_1_s = {drag_1_s} 1/s is out of range; allowed: [0, 10]")
        self.vehicle = vehicle
        self.inner = InnerLoopKind(inner)
        self.profile = profile or PlantProfile.nominal(vehicle.mass_kg)
        self.dt_s = float(dt_s)
        cfg = controller
        self._vp = pack_vehicle(vehicle)
        self._vp[L.VP_KDV] = float(drag_1_s)  # linear drag -drag_1_s * v on the true plant
        self._pr = self.profile.pack()
        self._pr_base = self._pr.copy()  # the profile before `set_disturbance`
        self._mass_scale = 1.0
        self._cp = pack_controller(cfg, vehicle)
        self._cp_config = self._cp.copy()
        self._position_gains: PositionGains | None = None
        self._chp = pack_channels(cfg)
        self._noise = dict(noise_std or {})
        unknown = set(self._noise) - {"pos_m", "vel_m_s", "att_rad", "rate_rad_s"}
        if unknown:
            raise ValueError(f"noise_std keys {sorted(unknown)} unknown; allowed: pos_m, vel_m_s, "
                             "att_rad, rate_rad_s")
        self._seed = seed
        self._work = np.zeros((6, 12))
        self._scratch = np.zeros((4, 12))
        self._out = np.zeros(10)
        self.reset()

    def reset(self, pos_enu_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> None:
        """Put the vehicle at rest at pos_enu_m with the given yaw, motors off, t = 0."""
        self._x = np.zeros(L.NX)
        self._x[L.X_POS:L.X_POS + 3] = pos_enu_m
        self._x[L.X_EUL + 2] = yaw_rad
        self._cs = np.zeros(L.NCS)
        self._cmd_kind = K.CMD_OFF
        self._cmd = np.zeros(10)
        self._out[:] = 0.0
        self._out[9] = 1.0 if self._x[L.X_POS + 2] <= 0.0 else 0.0
        self._steps = 0
        self._rng = np.random.default_rng(self._seed)

    @property
    def noise_std(self) -> dict[str, float]:
        """The white measurement noise `state()` adds (a copy; empty: none)."""
        return dict(self._noise)

    @property
    def t_s(self) -> float:
        """Simulated time [s] (an integer number of physics steps)."""
        return self._steps * self.dt_s

    # ---- commands (held until the next one) -----------------------------------------------
    def command_attitude(self, roll_rad: float, pitch_rad: float, yaw_rad: float,
                         thrust_n: float) -> None:
        self._set(K.CMD_ATTITUDE, (roll_rad, pitch_rad, yaw_rad, max(0.0, thrust_n)))

    def command_body_rates(self, rates_flu_rad_s, thrust_n: float) -> None:
        p, q, r = (float(v) for v in rates_flu_rad_s)
        self._set(K.CMD_RATES, (p, q, r, max(0.0, thrust_n)))

    def command_position(self, pos_enu_m, vel_enu_m_s=(0.0, 0.0, 0.0),
                         acc_enu_m_s2=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> None:
        self._set(K.CMD_POSITION, (*pos_enu_m, *vel_enu_m_s, *acc_enu_m_s2, yaw_rad))

    def set_position_gains(self, gains: PositionGains | None) -> None:
        """The position cascade's gains from now on; None: the controller config's again."""
        if gains == self._position_gains:
            return
        self._position_gains = gains
        src = self._cp_config
        for index, value in zip(_POSITION_GAIN_SLOTS, (
                (src[i] for i in _POSITION_GAIN_SLOTS) if gains is None else (
                    gains.pos_p_xy, gains.pos_p_z, gains.vel_p_xy, gains.vel_i_xy,
                    gains.vel_d_xy, gains.vel_p_z, gains.vel_i_z, gains.vel_d_z)), strict=True):
            self._cp[index] = float(value)

    def command_torques(self, thrust_n: float, torque_n_m) -> None:
        """Apply u1 [N] and torques (u2, u3, u4) [N m] directly (an external attitude loop)."""
        self._set(K.CMD_TORQUE, (max(0.0, thrust_n), *(float(v) for v in torque_n_m)))

    def command_motors_off(self) -> None:
        self._set(K.CMD_OFF, ())

    def _set(self, kind: int, values) -> None:
        vals = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"command has non-finite values: {vals}")
        if kind != self._cmd_kind:
            self._cs[L.CS_INIT] = 0.0   # a new loop structure starts from a clean state
        self._cmd_kind = kind
        self._cmd[:] = 0.0
        self._cmd[: vals.size] = vals

    # ---- what the plant's owner changes in flight (the mock's disturbance parameters) -------
    def set_disturbance(self, mass_scale: float = 1.0, acc_enu_m_s2=(0.0, 0.0, 0.0),
                        ang_acc_rad_s2=(0.0, 0.0, 0.0)) -> None:
        """Scale the true mass (the profile's schedule times ``mass_scale``) and add the
        accelerations ``acc_enu_m_s2`` [m/s², ENU] and ``ang_acc_rad_s2`` [rad/s², added to the
        Euler-angle accelerations as Eq. 8's μ] to the profile's disturbance, held until the next
        call. The controller's nominal model is not touched: this is what it does not know."""
        vals = np.array([mass_scale, *acc_enu_m_s2, *ang_acc_rad_s2], dtype=float)
        if vals.shape != (7,) or not np.all(np.isfinite(vals)) or not vals[0] > 0.0:
            raise ValueError(f"set_disturbance: mass_scale > 0 and 3 + 3 finite accelerations, "
                             f"got {vals.tolist()}")
        self._mass_scale = float(vals[0])
        self._pr[:] = self._pr_base
        self._pr[L.PR_M0] *= self._mass_scale
        self._pr[L.PR_M1] *= self._mass_scale
        for j in range(6):
            self._pr[L.PR_DIST + 6 * j + 3] += vals[1 + j]  # the offset of axis j's μ

    # ---- time --------------------------------------------------------------------------------
    def advance(self, duration_s: float) -> None:
        """Step the physics for round(duration_s / dt_s) steps with the held command."""
        n = int(round(duration_s / self.dt_s))
        if n <= 0:
            return
        t0 = self.t_s
        K.vehicle_advance(self._x, self._cs, self._cp, self._chp, self._vp, self._pr,
                          self._cmd_kind, self._cmd, self.inner is InnerLoopKind.PID, t0,
                          self.dt_s, n, True, self._work, self._scratch, self._out)
        self._steps += n

    # ---- observation -------------------------------------------------------------------------
    def acceleration_enu_m_s2(self) -> np.ndarray:
        """The true linear acceleration [m/s², ENU] under the held command; zero on the ground.

        The part of `state` a per-tick consumer needs, without building the whole state."""
        if self._out[9] > 0.5:
            return np.zeros(3)
        dx = np.zeros(12)
        mu = np.zeros(6)
        K.acceleration(self._x.copy(), self._out[0:4].copy(), float(self._out[8]), self._vp,
                       self._pr, self.t_s, dx, mu)
        return dx[L.X_VEL:L.X_VEL + 3].copy()

    def state(self, noisy: bool = True) -> VehicleState:
        """The vehicle's state; with noise_std configured, `noisy=False` gives the true state."""
        x = self._x.copy()
        t = self.t_s
        on_ground = bool(self._out[9] > 0.5)
        acc = self.acceleration_enu_m_s2()
        if noisy:
            x = self._noisy(x)
        rates = x[L.X_EUL_RATE:L.X_EUL_RATE + 3]
        body = np.array(euler_to_body_rates(x[L.X_EUL:L.X_EUL + 3], rates[0], rates[1], rates[2]))
        return VehicleState(
            t_s=t, pos_enu_m=x[L.X_POS:L.X_POS + 3], vel_enu_m_s=x[L.X_VEL:L.X_VEL + 3],
            acc_enu_m_s2=acc, euler_rad=x[L.X_EUL:L.X_EUL + 3], euler_rates_rad_s=rates,
            body_rates_flu_rad_s=body,
            rotor_speed_rad_s=self._out[4:8].copy(), thrust_n=float(self._out[0]),
            mass_kg=self.profile.mass_kg(t) * self._mass_scale, on_ground=on_ground)

    def _noisy(self, x: np.ndarray) -> np.ndarray:
        if not self._noise:
            return x
        for key, sl in (("pos_m", slice(0, 3)), ("vel_m_s", slice(3, 6)),
                        ("att_rad", slice(6, 9)), ("rate_rad_s", slice(9, 12))):
            std = self._noise.get(key, 0.0)
            if std > 0.0:
                x[sl] += self._rng.normal(0.0, std, 3)
        return x
