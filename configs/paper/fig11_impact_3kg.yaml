# Reproduces Fig. 11 (joint trajectories) and Fig. 12 (stick diagram) of Tu & Lee (2004): the
# Fig. 9 design bearing a 3 kg "impact" - a ground reaction of 3 kg·g on the trailing foot for
# 0.1 s after each touchdown (the paper gives neither direction nor duration: vertical, 0.1 s).
name: fig11_impact_3kg
description: Fig. 11/12 - Fig. 9 design with a 3 kg touchdown reaction on the trailing foot
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
disturbances:
  - {type: touchdown_force, mass_kg: 3.0, duration: 0.1}
expect:                     # what the figure shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: mean_speed, min: 1.5}           # about 1.85 m/s: 0.5 s steps of about 0.93 m
  - {metric: "rms_error_deg[0]", max: 2.0}
