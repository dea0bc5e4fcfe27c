# Disturbance campaign on the two real SITLs of this machine (docs/campaign.md):
#   asmc-offboard campaign benchmarks/campaigns/sitl_disturbances.yaml
# 7 missions x 4 controllers x 3 runs = 84 flights, at real time: several hours. Run it on an
# otherwise idle machine; it resumes where it stopped (a flown flight is not flown again).
# Results: out/campaign-sitl/results.md, results.json and <target>/<mission>/compare.png.
runs: 3
controllers: [asmc, pid, benchmark, autopilot]
output: out/campaign-sitl
targets:
  # PX4 v1.16 SIH: a fresh instance per flight (it boots in a few seconds). The parameter file
  # and dataman left by the last one are removed first, so every flight starts from PX4's
  # defaults whatever a mission set (SIH_MASS ...) and whether or not its restore got through.
  - name: px4
    autopilot: px4
    connect: udpin:127.0.0.1:14540
    launch:
      command: [sh, -c, "rm -rf log dataman parameters*.bson eeprom/* && PX4_SIM_MODEL=sihsim_quadx PX4_SIMULATOR=sihsim exec ../bin/px4 -d"]
      cwd: /opt/sitl/PX4-Autopilot/build/px4_sitl_offboard/rootfs
      ready_after_s: 5
      per: flight
    missions: [payload_step_px4, payload_drop_px4, thrust_loss_px4]
  # ArduPilot Copter SITL: its EKF has a position ~40 s after it starts, so one instance serves
  # every flight of the target (started afresh only after a flight that did not finish, when the
  # vehicle may still be in the air); each flight lands and disarms, then 10 s to settle.
  # No cwd: it runs in a fresh empty folder under out/campaign-sitl/ardupilot/sitl/.
  - name: ardupilot
    autopilot: ardupilot
    connect: tcp:127.0.0.1:5760
    launch:
      command: [/opt/sitl/ardupilot/build/sitl/bin/arducopter, --model, +, --speedup, "1", -I0,
                --wipe, --defaults,
                "/opt/sitl/ardupilot/Tools/autotest/default_params/copter.parm,{campaign_dir}/ardupilot_guid.parm",
                --home, "-35.363261,149.165230,584,353"]
      ready_after_s: 5
      per: target
    between_flights_s: 10
    fly_args: [--set-guid-options]
    missions: [wind5_ardupilot, wind10_ardupilot, shove_ardupilot, motor_loss_ardupilot]
