# Reproduces Fig. 7 (joint trajectories) and Fig. 8 (stick diagram) of Tu & Lee (2004): poles
# -0.1794, -3±5i, 3±5i track with a large error (θm = 30°, T_m = 0.5 s).
name: fig07_large_error
description: Fig. 7/8 - poles -0.1794, -3+-5i, 3+-5i, large tracking error
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-3+5j", "-3-5j", "3+5j", "3-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
expect:                     # what the figure shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: "rms_error_deg[0]", min: 3.0}   # a large tracking error (Fig. 9's is about 1 deg)
