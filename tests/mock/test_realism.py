"""The mock's realism model (sitl_mock/realism.py, configs/realism.yaml) and the behaviours it was
matched to, each against what the real autopilot did in a transcript in tests/fixtures/.

Personality objects on the realistic physics, driven tick by tick in simulated time (no sockets):
`sitl_mock.vehicle.build_autopilot` is what `MockVehicle` runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import transcripts as T
from bundled_configs import bundled_mock_options, bundled_realism
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.errors import ConfigError
from asmc_offboard.link.modes import px4_custom_mode
from sitl_mock.ardupilot import BOOT_READY_S, CopterMode
from sitl_mock.realism import Channel, EstimateError, Response, _Shaper, load_realism
from sitl_mock.streams import PX4_DEFAULT_RATES_HZ, StreamScheduler
from sitl_mock.telemetry import SUPPORTED, TelemetryBuilder
from sitl_mock.vehicle import build_autopilot

pytestmark = pytest.mark.fast
TICK = 0.002


class _AttTarget:
    def __init__(self, thrust: float, q=(1.0, 0.0, 0.0, 0.0)) -> None:
        self.q, self.thrust, self.type_mask = list(q), thrust, 7
        self.body_roll_rate = self.body_pitch_rate = self.body_yaw_rate = 0.0
        self.thrust_body = [0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def px4_real() -> dict:
    """The PX4 v1.16 SIH transcript's numbers: thrust 0.75 for 3 s from the ground in OFFBOARD,
    0.5 for 2 s, the stream stops, AUTO.LAND right after the failsafe."""
    tr = T.read(T.PX4_LOSS_LAND)
    sp = tr.of("SET_ATTITUDE_TARGET", ours=True)
    t_up = next(t for t, m in sp if abs(m.thrust - 0.75) < 1e-6)
    t_last = sp[-1][0]
    first_pt = next(t for t, m in tr.of("POSITION_TARGET_LOCAL_NED", ours=False) if t > t_last)
    t_land = next(t for t, m in tr.of("COMMAND_LONG", ours=True)
                  if m.command == ml.MAV_CMD_DO_SET_MODE and m.param2 == 4 and m.param3 == 6)
    t_disarm = next(t for t, m in tr.of("HEARTBEAT", ours=False) if t > t_land and not T.armed(m))
    lp = [(t, -m.z, -m.vz) for t, m in tr.of("LOCAL_POSITION_NED", ours=False)]
    z_max = max(z for t, z, _ in lp if t > t_last)
    fast = [vz for t, z, vz in lp if t > t_land and 11.0 < z < 14.5]
    counts = {k: sum(1 for t, w, m in tr.rows if m.get_type() == k and w - tr.rows[0][1] < 20.0)
              for k in ("ALTITUDE", "HIGHRES_IMU")}
    return {"t_up": t_up, "climb_m": tr.z_up_at(t_up + 3.0) - tr.z_up_at(t_up),
            "loss_window_s": (first_pt - 0.1 - t_last, first_pt - t_last),
            "disarm_after_land_s": t_disarm - t_land, "z_max_m": z_max,
            "descent_above_11m_m_s": -float(np.median(fast)),
            "unasked_hz": {k: v / 20.0 for k, v in counts.items()}, "transcript": tr}


def _px4_flight(realism: bool) -> dict:
    """The transcript's sequence on the mock: 1.5 s of level setpoints, OFFBOARD, arm, thrust
    0.75 for 3 s, 0.5 for 2 s, stream stops, AUTO.LAND at the failsafe, until disarmed."""
    ap, sim, _ = build_autopilot(bundled_mock_options(autopilot="px4", realism=realism,
                                                      ready_after_s=0.0))
    out: dict = {}
    k = 0
    while sim.t_s < 80.0:
        t = sim.t_s
        if k % 10 == 0 and t < 6.5 + 1e-9:  # 50 Hz
            thrust = 0.0 if t < 1.5 else (0.75 if t < 4.5 - 1e-9 else 0.5)
            ap.handle_attitude_target(_AttTarget(thrust), t)
            out["t_last"] = t
        if k == 750:
            assert ap.set_mode(px4_custom_mode(6, 0)) == ml.MAV_RESULT_ACCEPTED
            assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
            out["z0"] = float(ap.st.pos_enu_m[2])
        if k == 750 + 1500:
            out["climb_m"] = float(ap.st.pos_enu_m[2]) - out["z0"]
        ap.tick(TICK)
        k += 1
        if "t_fs" not in out and t > 6.5 and ap.mode_name() != "OFFBOARD":
            out["t_fs"] = sim.t_s
            assert ap.set_mode(px4_custom_mode(4, 6)) == ml.MAV_RESULT_ACCEPTED  # AUTO.LAND at once
        if "t_fs" in out:
            out["z_max"] = max(out.get("z_max", 0.0), float(ap.st.pos_enu_m[2]))
            if 11.0 < ap.st.pos_enu_m[2] < 14.5:
                out.setdefault("descent", []).append(-float(ap.st.vel_enu_m_s[2]))
            if not ap.armed:
                out["t_disarm"] = sim.t_s
                break
    return out


@pytest.fixture(scope="module")
def px4_mock() -> dict:
    return _px4_flight(realism=True)


def test_that_px4_thrust_075_for_3_s_from_the_ground_climbs_as_far_as_real_sih(px4_real,
                                                                             px4_mock):
    # real SIH 10.1 m (transcript), SIH_KDV drag and SIH_T_TAU lag; the ideal mock climbed 21.8 m
    assert px4_mock["climb_m"] == pytest.approx(px4_real["climb_m"], rel=0.10)
    assert _px4_flight(realism=False)["climb_m"] > 2.0 * px4_real["climb_m"]


def test_that_px4_leaves_offboard_when_real_px4_did_after_the_stream_stops(px4_real, px4_mock):
    # real: the failsafe's first POSITION_TARGET (10 Hz) came 1.056 s after the last setpoint,
    # so it switched 0.956-1.056 s after it (COM_OF_LOSS_T = 1 s)
    lo, hi = px4_real["loss_window_s"]
    assert lo - TICK <= px4_mock["t_fs"] - px4_mock["t_last"] <= hi + TICK


def test_that_px4_lands_and_disarms_after_the_failsafe_as_real_px4(px4_real, px4_mock):
    # real: highest point 15.9 m, AUTO.LAND at MPC_Z_V_AUTO_DN 1.5 m/s above MPC_LAND_ALT1,
    # disarmed 25.0 s after the LAND command; the ideal mock rose to 80 m and was still at 24 m
    assert px4_mock["z_max"] == pytest.approx(px4_real["z_max_m"], abs=1.5)
    assert np.median(px4_mock["descent"]) == pytest.approx(px4_real["descent_above_11m_m_s"],
                                                           abs=0.2)
    # the mock's land detector is quicker (0.2 s debounce against PX4's ~4.7 s to ON_GROUND;
    # docs/mock.md): it disarms earlier, never later
    after_land = px4_mock["t_disarm"] - px4_mock["t_fs"]
    assert 0.6 * px4_real["disarm_after_land_s"] <= after_land <= px4_real["disarm_after_land_s"]


def test_that_px4_streams_altitude_and_highres_imu_without_being_asked(px4_real):
    sched = StreamScheduler(PX4_DEFAULT_RATES_HZ, SUPPORTED, quantum_s=0.008)
    counts = {ml.MAVLINK_MSG_ID_ALTITUDE: 0, ml.MAVLINK_MSG_ID_HIGHRES_IMU: 0}
    for k in range(10_000):  # 20 s of 2 ms ticks
        for mid in sched.due(k * TICK):
            if mid in counts:
                counts[mid] += 1
    real = px4_real["unasked_hz"]
    assert counts[ml.MAVLINK_MSG_ID_ALTITUDE] / 20.0 == pytest.approx(real["ALTITUDE"], rel=0.15)
    assert counts[ml.MAVLINK_MSG_ID_HIGHRES_IMU] / 20.0 == pytest.approx(real["HIGHRES_IMU"],
                                                                         rel=0.15)
    ap = build_autopilot(bundled_mock_options(autopilot="px4"))[0]
    tb = TelemetryBuilder(ap, bundled_mock_options().resolved_home)
    alt = tb.build(ml.MAVLINK_MSG_ID_ALTITUDE)
    assert alt.get_type() == "ALTITUDE" and abs(alt.altitude_relative) < 0.5


def test_that_px4_samples_come_16_and_24_ms_apart_at_50_hz_as_real_px4(px4_real):
    tr = px4_real["transcript"]
    t = np.array([m.time_boot_ms for _, m in tr.of("LOCAL_POSITION_NED", ours=False)])
    real_dt = np.diff(t[(t > 21000) & (t < 25000)])  # after the 50 Hz request
    sched = StreamScheduler({ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0}, SUPPORTED,
                            quantum_s=bundled_realism("px4").telemetry_quantum_s)
    sent = [k * 2 for k in range(2000) if sched.due(k * TICK)]
    mock_dt = np.diff(sent)
    assert set(np.unique(real_dt)) == {16, 24} == set(np.unique(mock_dt))
    assert np.mean(mock_dt) == pytest.approx(20.0, abs=0.1)


# --- ArduPilot --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ardupilot_real() -> dict:
    tr = T.read(T.ARDUPILOT_BOOT)
    modes = []
    for t, m in tr.of("HEARTBEAT", ours=False):
        if not modes or modes[-1][1] != m.custom_mode:
            modes.append((t, m.custom_mode))  # the mode changes
    acks = [(t, m.command, m.result) for t, m in tr.of("COMMAND_ACK", ours=False)]
    first_lp = tr.of("LOCAL_POSITION_NED", ours=False)[0][1].time_boot_ms / 1e3
    ready = next(t for t, m in tr.of("STATUSTEXT", ours=False) if "Ready" in m.text)
    return {"modes": modes, "acks": acks, "first_lp_s": first_lp, "ready_s": ready}


def test_that_a_copter_mode_set_before_ardupilot_ready_gives_way_to_stabilize(ardupilot_real):
    real = ardupilot_real
    set_mode = [(t, r) for t, c, r in real["acks"] if c == ml.MAV_CMD_DO_SET_MODE]
    assert [r for _, r in set_mode[:2]] == [0, 0]  # both GUIDED requests accepted...
    assert [m for _, m in real["modes"]][:3] == [0, 4, 0]  # ...the first one lost at boot
    assert real["modes"][3][1] == CopterMode.GUIDED and real["modes"][3][0] > BOOT_READY_S
    assert real["ready_s"] == pytest.approx(BOOT_READY_S, abs=0.11)  # 10 Hz ATTITUDE clock
    ap, sim, _ = build_autopilot(bundled_mock_options(autopilot="ardupilot"))
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    while sim.t_s < BOOT_READY_S + 0.1:
        ap.tick(TICK)
    assert ap.mode is CopterMode.STABILIZE and any("Ready" in s for _, s in ap.statustexts)
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    for _ in range(500):
        ap.tick(TICK)
    assert ap.mode is CopterMode.GUIDED


def test_that_copter_arms_in_guided_and_takes_off_once_it_has_a_position(ardupilot_real):
    real = ardupilot_real
    arm = [r for _, c, r in real["acks"] if c == ml.MAV_CMD_COMPONENT_ARM_DISARM]
    takeoff = [r for _, c, r in real["acks"] if c == ml.MAV_CMD_NAV_TAKEOFF]
    assert arm[-1] == takeoff[-1] == ml.MAV_RESULT_ACCEPTED
    # the mock's default boot-to-position is 5 s (docs/mock.md; the real 41.6 s takes
    # --ready-after 41.6): flown here with the real one
    ap, sim, _ = build_autopilot(bundled_mock_options(autopilot="ardupilot",
                                                      ready_after_s=real["first_lp_s"]))
    tb = TelemetryBuilder(ap, bundled_mock_options(autopilot="ardupilot").resolved_home)
    while sim.t_s < 3.0:
        ap.tick(TICK)
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    first_lp = None
    while first_lp is None and sim.t_s < 60.0:
        ap.tick(TICK)
        if tb.build(ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED) is not None:
            first_lp = sim.t_s
    assert first_lp == pytest.approx(real["first_lp_s"], abs=2 * TICK)
    assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
    assert ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 5.0), 584.0) == [0]
    for _ in range(round(12.0 / TICK)):
        ap.tick(TICK)
    assert ap.st.pos_enu_m[2] == pytest.approx(5.0, abs=0.3)


# --- the model's pieces -----------------------------------------------------------------------


def test_that_the_estimate_error_has_the_configured_std_and_correlation_time():
    ch = Channel(sigma=(0.1, 0.2, 0.05), tau_s=(0.5, 0.5, 2.0), white=(0.0, 0.0, 0.0))
    zero = Channel(sigma=(0.0,) * 3, tau_s=(1.0,) * 3, white=(0.0,) * 3)
    err = EstimateError({"pos_m": ch, "vel_m_s": zero, "att_rad": zero}, TICK, seed=3)
    e = np.array([err.step()[0:3] for _ in range(200_000)])  # 400 s
    assert np.std(e, axis=0) == pytest.approx([0.1, 0.2, 0.05], rel=0.12)
    lag = round(0.5 / TICK)
    rho = np.corrcoef(e[:-lag, 0], e[lag:, 0])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)
    def seq(seed: int) -> np.ndarray:
        e = EstimateError({"pos_m": ch, "vel_m_s": zero, "att_rad": zero}, TICK, seed)
        return np.array([e.step().copy() for _ in range(10)])

    assert np.array_equal(seq(3), seq(3)) and not np.allclose(seq(3), seq(4))


def test_that_the_reported_position_follows_the_true_motion_as_configured():
    # ArduPilot's EKF position trailed SITL's truth by 16-21 ms and followed its acceleration
    # (configs/realism.yaml): the mock reports truth - lag_s * v + accel_s2 * a (true v and a),
    # on the heading axes (forward, left, up)
    from dataclasses import replace

    from bundled_configs import bundled_controller, bundled_vehicle

    from asmc_offboard.sim.vehicle_sim import VehicleSim
    from sitl_mock.realism import RealisticSim

    zero = Channel(sigma=(0.0,) * 3, tau_s=(1.0,) * 3, white=(0.0,) * 3)
    moving = replace(zero, lag_s=(0.02, 0.05, 0.0), accel_s2=(0.03, -0.01, 0.0))
    model = replace(bundled_realism("ardupilot"),
                    estimate={"pos_m": moving, "vel_m_s": zero, "att_rad": zero})
    vehicle = bundled_vehicle()
    sim = RealisticSim(VehicleSim(vehicle, bundled_controller()), model, TICK, seed=0)
    yaw = math.radians(30.0)
    sim.reset(pos_enu_m=(0.0, 0.0, 20.0), yaw_rad=yaw)
    hover_n = vehicle.mass_kg * 9.80665
    for _ in range(500):  # 1 s tilted: the vehicle moves forward and sideways
        sim.command_attitude(0.1, -0.15, yaw, hover_n / math.cos(0.15))
        sim.advance(TICK)
    true, est = sim.state(noisy=False), sim.state()
    c, s = math.cos(true.euler_rad[2]), math.sin(true.euler_rad[2])

    def heading(w) -> np.ndarray:
        return np.array((c * w[0] + s * w[1], -s * w[0] + c * w[1]))

    v, a = heading(true.vel_enu_m_s), heading(true.acc_enu_m_s2)
    assert np.all(np.abs(v) > 0.1) and np.all(np.abs(a) > 0.1)
    expected = -np.array((0.02, 0.05)) * v + np.array((0.03, -0.01)) * a
    assert heading(est.pos_enu_m - true.pos_enu_m) == pytest.approx(expected, abs=1e-9)
    assert est.pos_enu_m[2] == true.pos_enu_m[2]
    assert np.array_equal(est.vel_enu_m_s, true.vel_enu_m_s)


def _turbulent_innovations(accel_smooth_s: float | None) -> np.ndarray:
    """ArduPilot's realism in 10 m/s wind with 2 m/s turbulence (SITL's per-step gusts), the
    plant held level at hover thrust: per 50 Hz sample of the reported estimate, the gate's
    position innovation |p_k - p_k-1 - (v_k-1 + v_k) dt / 2| [m]. ``accel_smooth_s`` replaces
    the configured low-pass of the accel_s2 term (None: as configured)."""
    from dataclasses import replace

    from bundled_configs import bundled_controller, bundled_vehicle

    from asmc_offboard.sim.vehicle_sim import VehicleSim
    from sitl_mock.ardupilot import CopterAutopilot
    from sitl_mock.disturbances import CopterSimDisturbances
    from sitl_mock.realism import RealisticSim

    model = bundled_realism("ardupilot")
    if accel_smooth_s is not None:
        pos = replace(model.estimate["pos_m"], accel_smooth_s=accel_smooth_s)
        model = replace(model, estimate={**model.estimate, "pos_m": pos})
    vehicle = bundled_vehicle()
    sim = RealisticSim(VehicleSim(vehicle, bundled_controller()), model, TICK, seed=0)
    params = CopterAutopilot.make_params()
    for name, value in (("SIM_WIND_SPD", 10.0), ("SIM_WIND_TURB", 2.0), ("SIM_WIND_T", 1)):
        params.set(name, value)
    wind = CopterSimDisturbances(params, vehicle, 3)
    sim.reset(pos_enu_m=(0.0, 0.0, 10.0))
    hover_n = vehicle.mass_kg * 9.80665
    samples = []
    for i in range(int(round(8.0 / TICK))):  # the wind starts at 5 s (SITL's calibration)
        plant = wind.update(sim.t_s, TICK, lambda: sim.state(noisy=False))
        sim.set_disturbance(plant.mass_scale, plant.acc_enu_m_s2, plant.ang_acc_rad_s2)
        sim.command_attitude(0.0, 0.0, 0.0, hover_n)
        sim.advance(TICK)
        if i % 10 == 9 and sim.t_s > 5.5:
            est = sim.state()
            samples.append((np.array(est.pos_enu_m), np.array(est.vel_enu_m_s)))
    return np.array([np.linalg.norm(p1 - p0 - (v0 + v1) * 0.01)
                     for (p0, v0), (p1, v1) in zip(samples, samples[1:])])


def test_that_the_estimate_stays_consistent_with_its_velocity_in_sitl_turbulence():
    # Real ArduPilot in 10 m/s wind with 2 m/s turbulence: fly's gate (0.10 m allowed at
    # 50 Hz) rejected no sample; the mock with the raw true acceleration in its accel_s2 term
    # jumped 0.11-0.13 m in 40 ms and 5-14 samples a flight were rejected (2026-12-25)
    raw = _turbulent_innovations(0.0)
    smooth = _turbulent_innovations(None)
    assert raw.max() > 0.10            # past the gate: measured 0.153 m (0.1 s low-pass: 0.006)
    assert smooth.max() < 0.02         # 5x inside the gate's position margin
    assert smooth.max() < raw.max() / 4


def test_that_the_same_seed_flies_the_same_realistic_flight():
    def fly(seed: int) -> np.ndarray:
        ap = build_autopilot(bundled_mock_options(autopilot="px4", seed=seed,
                                                  ready_after_s=0.0))[0]
        ap.start_takeoff(2.0)
        ap.armed = True
        zs = []
        for _ in range(1500):
            ap.tick(TICK)
            zs.append((*ap.st.pos_enu_m, *ap.st.euler_rad))
        return np.array(zs)

    a, b, c = fly(7), fly(7), fly(8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_that_a_setpoint_step_comes_through_delayed_then_lagged_and_rate_limited():
    sh = _Shaper(Response(delay_s=(0.1, 0.0, 0.0), time_constant_s=(0.05, 0.0, 0.0),
                          rate_limit=(0.0, 0.0, 1.0)), TICK, wrap_last=True)
    sh.reset((0.0, 0.0, 0.0))
    ys = np.array([sh.step((0.2, 0.0, 1.0)).copy() for _ in range(200)])
    assert np.all(ys[:49, 0] == 0.0) and ys[50, 0] > 0.0        # 0.1 s of pure delay
    i63 = int(np.argmax(ys[:, 0] >= 0.2 * (1 - math.exp(-1.0))))
    assert (i63 + 1) * TICK == pytest.approx(0.1 + 0.05, abs=2 * TICK)
    assert np.max(np.diff(ys[:, 2])) == pytest.approx(1.0 * TICK)  # yaw rate limit 1 rad/s


def test_that_a_realism_file_with_a_bad_value_is_refused_with_file_and_key(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text((T.FIXTURES.parent.parent / "configs" / "realism.yaml").read_text()
                 .replace("drag_1_s: 1.0", "drag_1_s: -3", 1))
    with pytest.raises(ConfigError, match=r"r.yaml: key 'px4.drag_1_s': = -3 is out of range; "
                                          r"allowed: \[0, 10\]"):
        load_realism("px4", p)
    with pytest.raises(ConfigError, match="key '<personality>': 'inav' is not allowed"):
        bundled_realism("inav")
    p.write_text((T.FIXTURES.parent.parent / "configs" / "realism.yaml").read_text()
                 .replace("vel_m_s: {sigma", "vel_m_s: {lag_s: 0.1, sigma", 1))
    with pytest.raises(ConfigError, match=r"key 'px4.estimate.vel_m_s.lag_s': = 0.1 is not "
                                          r"allowed; allowed: only under pos_m"):
        load_realism("px4", p)
    for who in ("px4", "ardupilot"):
        m = bundled_realism(who)
        assert 0.3 < m.hover_norm < 0.6 and m.source


def test_that_sitl_mock_is_realistic_by_default_and_ideal_on_request(tmp_path, capsys):
    from sitl_mock.cli import build_parser, main, options_from_args

    assert options_from_args(build_parser().parse_args([])).realism is True
    assert options_from_args(build_parser().parse_args(["--ideal"])).realism is False
    bad = tmp_path / "r.yaml"
    bad.write_text("px4: {}\n")
    assert main(["--realism", str(bad), "--connect", "udpout:127.0.0.1:9"]) == 2
    assert f"{bad}: key 'px4.thrust': is missing" in capsys.readouterr().err


def test_that_the_identification_recovers_a_known_delay_lag_and_gauss_markov_process():
    import sys

    sys.path.insert(0, str(T.FIXTURES.parent.parent / "scripts"))
    import realism_fit as ir

    rng = np.random.default_rng(5)
    dt = 0.004
    t = np.arange(0.0, 40.0, dt)
    u = np.repeat(rng.normal(0.0, 0.05, len(t) // 50 + 1), 50)[: len(t)]  # 5 Hz steps
    y = np.concatenate([np.zeros(30), ir.first_order(u, 0.06, dt)[:-30]])  # 0.12 s + 0.06 s
    fit = ir.fit_delay_lag(t, u, y)
    assert fit["delay_s"] == pytest.approx(0.12, abs=0.009)
    assert fit["time_constant_s"] == pytest.approx(0.06, abs=0.009)
    zero = Channel(sigma=(0.0,) * 3, tau_s=(1.0,) * 3, white=(0.0,) * 3)
    ch = Channel(sigma=(0.2, 0.2, 0.2), tau_s=(2.0, 2.0, 2.0), white=(0.0,) * 3)
    err = EstimateError({"pos_m": ch, "vel_m_s": zero, "att_rad": zero}, 0.02, seed=1)
    e = np.array([err.step()[0] for _ in range(60_000)])  # 1200 s at 50 Hz
    gm = ir.gm_psd_fit(e, 0.02)
    assert gm["sigma"] == pytest.approx(0.2, rel=0.15)
    assert gm["tau_s"] == pytest.approx(2.0, rel=0.3)
    # a low-passed process (what configs/realism.yaml's ArduPilot numbers are): "psd_std" gives
    # back the std before the low-pass, so the mock's process has the measured std
    smooth = Channel(sigma=(0.2,) * 3, tau_s=(2.0,) * 3, white=(0.0,) * 3, smooth_s=(1.0,) * 3)
    err = EstimateError({"pos_m": smooth, "vel_m_s": zero, "att_rad": zero}, 0.02, seed=2)
    e = np.array([err.step()[0] for _ in range(60_000)])
    assert np.std(e) == pytest.approx(0.2 * math.sqrt(2.0 / 3.0), rel=0.15)
    gm = ir.gm_psd_fit(e, 0.02, f_hi=3.0, realised_std=True, smooth_max_s=5.0)
    assert gm["sigma"] == pytest.approx(0.2, rel=0.2)
    assert gm["smooth_s"] == pytest.approx(1.0, rel=0.5)
    # a position that trails a moving truth by 18 ms and follows its acceleration, plus a slow error
    t = np.arange(0.0, 60.0, 0.02)
    truth_v = 0.5 * np.cos(0.5 * t) + 0.1 * np.sin(2.1 * t)
    truth_a = -0.25 * np.sin(0.5 * t) + 0.21 * np.cos(2.1 * t)
    est_err = -0.018 * truth_v + 0.03 * truth_a + 0.005 * np.sin(0.05 * t + 1.0)
    lag, acc = ir.position_motion_terms(est_err, truth_v, truth_a)
    assert lag == pytest.approx(0.018, abs=0.001) and acc == pytest.approx(0.03, abs=0.002)
