# Reproduces Table 2 / Fig. 6 (solid line) of Tu & Lee (2004): the first pole moved to -1.0
# as the text and Table 2 say (the coefficients printed in Eq. 31 belong to -1.2, E4), one
# single-support step (θm = 30°, T_m = 0.5 s) from a 2° initial offset on every joint.
# The paper reports PI = 0.0024 and rise times 0.575, 0.115, 0.13 s.
name: table2_pole_1.0
description: Table 2 - first pole at -1.0, one step from a 2 deg offset
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-1.0, "-5+5j", "-5-5j", "4.8+5j", "4.8-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 0.5
  initial_offset_deg: [2, 2, 2]
expect:                     # what the table shows, for CI (mlflc run exits 5 when one fails)
  - {status: completed}
  - {metric: "rms_error_deg[0]", max: 2.0}
