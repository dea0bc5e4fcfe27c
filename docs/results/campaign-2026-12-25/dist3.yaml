runs: 3
controllers:
- asmc
- pid
- benchmark
- autopilot
output: /work/sitl-runs/r25/dist1
targets:
- name: px4
  autopilot: px4
  connect: udpin:127.0.0.1:14540
  launch:
    command:
    - sh
    - -c
    - rm -rf log dataman parameters*.bson eeprom/* && PX4_SIM_MODEL=sihsim_quadx PX4_SIMULATOR=sihsim
      exec ../bin/px4 -d
    cwd: /opt/sitl/PX4-Autopilot/build/px4_sitl_offboard/rootfs
    ready_after_s: 5
    per: flight
  missions:
  - payload_step_px4
  - payload_drop_px4
  - thrust_loss_px4
- name: ardupilot
  autopilot: ardupilot
  connect: tcp:127.0.0.1:5760
  launch:
    command:
    - /opt/sitl/ardupilot/build/sitl/bin/arducopter
    - --model
    - +
    - --speedup
    - '1'
    - -I0
    - --wipe
    - --defaults
    - /opt/sitl/ardupilot/Tools/autotest/default_params/copter.parm,{campaign_dir}/ardupilot_guid.parm
    - --home
    - -35.363261,149.165230,584,353
    ready_after_s: 5
    per: target
  between_flights_s: 10
  fly_args:
  - --set-guid-options
  missions:
  - wind5_ardupilot
  - wind10_ardupilot
  - shove_ardupilot
  - motor_loss_ardupilot
