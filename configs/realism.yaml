# The mock vehicle's realism model (sitl_mock/realism.py; `sitl-mock --ideal` turns it off).
# Each number says where it came from:
#   "source"     the autopilot's simulator source under /opt/sitl (PX4 v1.16.0, ArduPilot 90700977);
#   "identified" scripts/identify_realism.py on real-SITL flight logs of the rising circle at 50 Hz
#                (PX4 v1.16.0 SIH sihsim_quadx, ArduPilot Copter 4.7-dev 90700977 SITL --model +):
#                /tmp/camp_base, /tmp/camp4, /tmp/camp_rates (2026-12-14) and flights with the
#                simulator's ground truth recorded beside them (scripts/sitl_probe.py --fly,
#                2026-12-15; ArduPilot's from its own dataflash log);
#   "replay"     `identify_realism.py --replay realistic FLIGHT` replays the real flight's setpoints
#                through the mock and fits the same response: the numbers below are what the mock
#                ADDS to its own inner loop (the ASMC attitude loop / rate loop at 1 kHz, alone a
#                ~0.05 s first-order lag) so that the replayed fit matches the real one.
#
# attitude / rates: the companion's setpoint -> the mock's inner loop, per axis (roll, pitch, yaw):
#   delay_s [s], then a first-order lag time_constant_s [s], then rate_limit (attitude: the
#   setpoint's rate [rad/s]; rates: its rate of change [rad/s^2]; 0 = none).
# thrust: hover_norm is the normalised thrust that really carries the vehicle (the autopilot's
#   hover parameter stays what the autopilot reports); motor_time_constant_s lags the collective.
# drag_1_s: linear drag, acceleration -drag_1_s * v (1/s), a term of the core's dynamics.
# estimate: the error of what the autopilot reports (estimate - truth), per axis a first-order
#   Gauss-Markov process (sigma, tau_s) low-passed by smooth_s, plus white noise (std per sample
#   of the 500 Hz autopilot tick); position and velocity on the heading axes (forward, left, up),
#   attitude on (roll, pitch, yaw) [rad]. Position only, the part that follows the true motion:
#   - lag_s [s] * true velocity + accel_s2 [s^2] * true acceleration (0 if absent).
# telemetry.quantum_s: streams leave only on this grid of sim time (0: on any 2 ms tick).
px4:
  source: PX4 v1.16.0 SIH (src/modules/simulation/simulator_sih/sih.cpp, sih_params.c)
  attitude:
    # identified, 3 flights (camp_base 230812, camp4 234842, 2026-12-15 truth flight): roll/pitch
    # setpoint -> estimate = 0.144-0.160 s delay + 0.040-0.052 s lag. Replay of camp4 234842 with
    # these: 0.152-0.160 s + 0.032-0.040 s. Yaw: the setpoint is constant on the missions (no fit);
    # lag 1 / MC_YAW_P (2.8) = 0.36 s, rounded down for the mock's own yaw loop.
    # CLOSED-LOOP CORRECTION (2026-12-15): with 0.15 s the mock breached on tilt with today's
    # faster x/y gains (seeds 0, 1) where real PX4 finished 3 of 3 (0.089-0.097 m); 0.12 s flies
    # them at 0.099-0.101 m. The fit is setpoint -> estimate, and the mock's own attitude loop
    # after the delay loses phase faster near 1 Hz than PX4's, so the delay is shortened by that.
    delay_s: [0.12, 0.12, 0.15]
    time_constant_s: [0.0, 0.0, 0.30]
    # source: MC_ROLLRATE_MAX = MC_PITCHRATE_MAX 220 deg/s, MC_YAWRATE_MAX 200 deg/s
    rate_limit: [3.84, 3.84, 3.49]
  rates:
    # identified (camp_rates 225503, 225615): body-rate setpoint -> estimate, roll/pitch 0.072 s +
    # 0.032 s (pitch 0.040 + 0.028), yaw 0.00-0.14 s + 0.35-0.40 s. PROJECT CHOICE below the fit:
    # the fit's 0.07 s added (replay 0.056 + 0.056 s) made today's rates-level defaults limit-cycle
    # on the mock, and 0.05 s (replay 0.032 + 0.060 s) did so with 4-8 ms of client latency, where
    # real PX4 flew them 3 of 3 times (RMSE 0.156-0.206 m): the mock's own rate loop is not PX4's
    # and loses phase faster. 0.04 s (replay 0.032 + 0.052 s) flies with up to 16 ms of latency
    # and still diverges with the rates constants of before f6e626f (tilt breach at 3.2 s).
    delay_s: [0.04, 0.04, 0.0]
    time_constant_s: [0.0, 0.0, 0.35]
    rate_limit: [0.0, 0.0, 0.0]
  thrust:
    # source: SIH thrust is linear in the motor command, 4 x SIH_T_MAX 5 N on SIH_MASS 1 kg:
    # hover at 9.80665 / 20 = 0.4903 (MPC_THR_HOVER reports 0.5). Identified 0.4916-0.4935 from
    # a + g e3 = (T / hover) g b3 - k v (4 flights).
    hover_norm: 0.4903
    # source: SIH_T_TAU 0.05 s (first-order motor lag)
    motor_time_constant_s: 0.05
  # source: SIH_KDV 1.0 N s/m / SIH_MASS 1 kg. Identified 0.74-0.79 1/s from the estimate (a
  # regression on a noisy velocity is biased low); the thrust-0.75 climb of the transcript
  # (tests/fixtures/px4-1.16-offboard-loss-land.tlog: 10.1 m in 3 s) needs 1.0 (mock: 10.0 m).
  drag_1_s: 1.0
  estimate:
    # identified: the rising circle on real SIH, 2026-12-15, with SIH's HIL_STATE_QUATERNION truth
    # beside it (the run ended in a tilt breach at t = 51.6 s, RMSE 0.188 m); identify_realism.py
    # "psd" fit (Welch PSD 0.05-5 Hz, std held at the measured one). The left (body y) axis is the
    # noisy one as SIH's accelerometer noise is (0.5 / 1.7 / 1.4 m/s^2 on x / y / z).
    pos_m:   {sigma: [0.159, 0.154, 0.410], tau_s: [4.2, 4.6, 18.4], smooth_s: [1.0, 0.59, 0.76], white: [0.0019, 0.0031, 0.0]}
    vel_m_s: {sigma: [0.201, 0.270, 0.222], tau_s: [9.5, 7.6, 10.5], smooth_s: [0.24, 0.076, 0.055], white: [0.008, 0.019, 0.015]}
    att_rad: {sigma: [0.021, 0.0102, 0.115], tau_s: [5.5, 5.8, 10.9], smooth_s: [0.054, 0.038, 0.95], white: [0.0015, 0.0, 0.0005]}
  telemetry:
    # identified: at 50 Hz PX4 delivered samples 16 and 24 ms apart, alternating (its estimator
    # publishes every 8 ms): 1270 / 1269 intervals in camp4 234842, 1288 / 1289 on 2026-12-15
    quantum_s: 0.008
ardupilot:
  source: ArduPilot Copter 4.7-dev 90700977 (libraries/SITL/SIM_Frame.cpp, SIM_Motor.cpp, ArduCopter/mode_guided.cpp)
  attitude:
    # identified (camp_base 231137): roll 0.048 s + 0.128 s, pitch 0.056 s + 0.120 s; replay with
    # these: 0.064 s + 0.104-0.108 s (total 0.17 s against 0.175 s). Yaw constant on the missions.
    delay_s: [0.03, 0.03, 0.03]
    time_constant_s: [0.1, 0.1, 0.3]
    rate_limit: [0.0, 0.0, 0.0]
  rates:
    # identified (camp_rates 230027): roll/pitch 0.040 s + 0.004 s, which the mock's own rate loop
    # (0.044 s first order) already is; yaw 0.16 s + 0.04 s, replay with these 0.208 s + 0.004 s.
    delay_s: [0.0, 0.0, 0.03]
    time_constant_s: [0.0, 0.0, 0.02]
    rate_limit: [0.0, 0.0, 0.0]
  thrust:
    # identified 0.3688 (camp_base 231137, camp_rates 230027); MOT_THST_HOVER starts at 0.39
    # (SIM_Frame.cpp hoverThrOut 0.39) and the real Copter learns 0.374
    hover_norm: 0.369
    # source: SIM_Motor.cpp slews the command at most 150 /s (0 -> 1 in 7 ms): no lag modelled
    motor_time_constant_s: 0.0
    # identified: landed in GUIDED with a positive thrust target, Copter keeps zero throttle until
    # its motors have spooled up (mode_guided.cpp angle_control_run); 3 real flights lifted off
    # 2.45-2.50 s after the first thrust target (camp100 231959, camp3 233630 / 233812)
    spool_up_s: 2.4
  # identified 0.260-0.261 1/s (camp_base 231137, camp_rates 230027): the frame's momentum drag
  # (SIM_Frame.cpp mdrag_coef 0.2) seen as linear at these speeds
  drag_1_s: 0.26
  estimate:
    # identified 2026-12-15 from 2 rising circles with today's defaults (RMSE 0.0045 / 0.0043 m)
    # against SITL's own truth in ArduPilot's dataflash log: SIM2 position / velocity and SIM
    # attitude on the autopilot's clock (scripts/sitl_probe.py --fly keeps the log;
    # identify_realism.py FLIGHT --truth dataflash/00000001.BIN, "psd_std" fit up to 3 Hz; the
    # mean of the two flights, which agree within 20 %). Against that truth the EKF's error is
    # smooth (sample to sample < 0.1 mm: no white part), 0.8-1.3 cm horizontally and all below
    # ~0.5 Hz (its PSD at 0.5 Hz is 1e-3 of that at 0.05 Hz), < 1 cm up, and not random: lag_s /
    # accel_s2 are the part that follows the true motion (least squares, error = -lag_s v +
    # accel_s2 a: 16-21 ms, 0.014-0.034 s^2 in both flights), and the rest still correlates
    # 0.98-0.99 between the two flights; sigma / tau_s / smooth_s fit that rest's spectrum (sigma
    # is the Gauss-Markov std before the low-pass, so the low-passed error has the measured std). The numbers before 2026-12-15
    # came from SITL's SIMSTATE message recorded on a second link: its 1e-7 deg (1.1 cm) steps
    # and arrival jitter read as 4-6 mm of white error per sample (and the up axis borrowed the
    # forward numbers), which gave the mock a floor of 0.012 m where real ArduPilot flew today's
    # gains to 0.0044 m. The velocity error is mostly a slowly varying bias (-1.4 / -1.7 cm/s N / E
    # during the circle in both flights).
    # accel_smooth_s: that error is smooth sample to sample, but SITL's turbulence (SIM_WIND_TURB)
    # draws a new gust every 1200 Hz step: accel_s2 times the raw true acceleration made the
    # mock's position jump 0.11-0.13 m in 40 ms against its own velocity in 10 m/s wind with
    # 2 m/s turbulence, and fly's gate rejected 5-14 samples a flight where real ArduPilot's EKF
    # gave none (2026-12-25). The term follows the true acceleration low-passed (0.1 s: a corner
    # at 1.6 Hz, above the 0.5 Hz the error lives below; a calm flight's acceleration is slower).
    pos_m:   {sigma: [0.0158, 0.0088, 0.0076], tau_s: [2.3, 1.58, 48.0], smooth_s: [2.3, 1.58, 1.03], white: [0.0, 0.0, 0.00001], lag_s: [0.0168, 0.0202, 0.0], accel_s2: [0.0335, 0.0156, 0.0], accel_smooth_s: 0.1}
    vel_m_s: {sigma: [0.0218, 0.0120, 0.0056], tau_s: [4.0, 2.57, 60.0], smooth_s: [4.0, 2.57, 1.57], white: [0.0, 0.00002, 0.00005]}
    att_rad: {sigma: [0.00061, 0.00091, 0.0149], tau_s: [8.4, 23.2, 13.3], smooth_s: [0.19, 0.25, 0.037], white: [0.00002, 0.00003, 0.0011]}
  telemetry:
    # identified: 50 Hz delivered 20 ms apart (2577 of 2627 intervals; 25 each at 19 / 21 ms)
    quantum_s: 0.0
