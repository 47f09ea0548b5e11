# The Fig. 9 design on robots whose link masses are not what the design assumed: each member
# draws m1, m2 and m3 uniformly within ±10 % of Table 1's (ensemble.vary; member 0 is the
# nominal robot). The inertias follow the drawn masses (rods, E2). The controller has no model
# of the robot, so nothing else changes.
name: fig09_masses_10pct
description: Fig. 9 design, link masses within +-10 % of nominal (16 walks)
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
ensemble:
  members: 16
  seed: 0
  vary:
    robot.m1: {relative: [-0.1, 0.1]}
    robot.m2: {relative: [-0.1, 0.1]}
    robot.m3: {relative: [-0.1, 0.1]}
