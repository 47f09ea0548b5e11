# Reproduces Fig. 13 (joint trajectories) and Fig. 14 (stick diagram) of Tu & Lee (2004): the
# Fig. 9 design at θm = 35°, T_m = 1.0 s, changed to θm = 15°, T_m = 0.5 s between 4 s and 6 s.
# (Same experiment as configs/varying_speed.yaml.)
name: fig13_varying_speed
description: Fig. 13/14 - speed change from (35 deg, 1.0 s) to (15 deg, 0.5 s) during 4-6 s
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 35, T_m: 1.0}
    - {from: 4.0, theta_m_deg: 15, T_m: 0.5}
    - {from: 6.0, theta_m_deg: 35, T_m: 1.0}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
expect:                     # what the figure shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: "max_error_deg[0]", max: 8.0}   # no jolt at the speed changes (E17)
