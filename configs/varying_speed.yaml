# Reproduces Fig. 13 (joint trajectories) and Fig. 14 (stick diagram) of Tu & Lee (2004):
# the Fig. 9 design walking at θm = 35°, T_m = 1.0 s, switched to θm = 15°, T_m = 0.5 s
# between 4 s and 6 s. A change takes effect at the touchdown nearest its time, and the first
# step of a new gait is a transition step (E17).
name: varying_speed
description: Fig. 13/14 - speed change from (35 deg, 1.0 s) to (15 deg, 0.5 s) during 4-6 s, Fig. 9 design
gait:
  omega: 3.094
  schedule:
    - {from: 0.0, theta_m_deg: 35, T_m: 1.0}
    - {from: 4.0, theta_m_deg: 15, T_m: 0.5}
    - {from: 6.0, theta_m_deg: 35, T_m: 1.0}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  normalization: 62.8
  gains: [1500, 1000, 1500]
  actuation: decoupled
simulation:
  duration: 10.0
  dt: 1.0e-4
  control_period: 1.0e-3
  impact: none
expect:                     # what the figure shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: "max_error_deg[0]", max: 8.0}   # no jolt at the speed changes (E17)
