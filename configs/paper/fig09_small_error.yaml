# Reproduces Fig. 9 (joint trajectories) and Fig. 10 (stick diagram) of Tu & Lee (2004): poles
# -0.1794, -6±5i, 6±5i track with a small error and keep the hip height (θm = 30°, T_m = 0.5 s).
name: fig09_small_error
description: Fig. 9/10 - poles -0.1794, -6+-5i, 6+-5i, small tracking error
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
expect:                     # what the figure shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: mean_speed, min: 1.5}           # about 1.85 m/s: 0.5 s steps of about 0.93 m
  - {metric: "rms_error_deg[0]", max: 2.0}
