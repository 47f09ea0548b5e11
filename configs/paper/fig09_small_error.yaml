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
