# Gain search of `asmc-offboard tune`: which gains, their bounds, and the objective.
# Objective J = p{rmse_percentile}(steady-state RMSE [m]) + chattering_weight * median thrust TV rate
# [N/s] + failure_penalty * failure fraction, over the sweep's randomised flights (configs/sweep.yaml).
tune:
  objective:
    rmse_percentile: 95
    chattering_weight: 0.001    # m per (N/s): 30 N/s of thrust TV costs as much as 3 cm of RMSE
    failure_penalty: 10.0
  tie_xy: true                  # the y channel takes the x channel's gains (the vehicle is symmetric)
  parameters:                   # dotted keys into the controller config, with search bounds
    - {key: asmc.channels.x.k1, bounds: [0.5, 6.0]}
    - {key: asmc.channels.x.k2, bounds: [0.1, 6.0]}
    - {key: asmc.channels.x.c2, bounds: [0.5, 8.0]}
    - {key: asmc.channels.x.gamma, bounds: [0.05, 2.0]}
    - {key: asmc.channels.z.k1, bounds: [1.0, 10.0]}
    - {key: asmc.channels.z.k2, bounds: [0.5, 10.0]}
    - {key: asmc.channels.z.c2, bounds: [0.5, 10.0]}
    - {key: asmc.channels.z.gamma, bounds: [0.05, 2.0]}
