# the same disturbance missions on the bundled mock (the differential check: mock vs real SITL)
runs: 1
controllers: [asmc, pid, benchmark, autopilot]
output: out/mockdiff
targets:
  - name: mock-px4
    autopilot: px4
    speedup: 2
    missions: [payload_step_px4]
  - name: mock-ardupilot
    autopilot: ardupilot
    speedup: 2
    fly_args: [--set-guid-options]
    missions: [wind10_ardupilot]
