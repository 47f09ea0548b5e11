# Where the paper's four designs of Tu & Lee (2004) still walk as the motors' torque limits
# tighten (E21): each design, with the same limit on all three motors, from the unlimited
# motors' range (the decoupled actuation asks up to about 4,000 N·m of the ankle) down to a
# human-size biped's 150-300 N·m (configs/realistic_motors.yaml), 10 s walks of the Fig. 9 gait
# (θm = 30°, T_m = 0.5 s). One start per cell: the edge between walking and falling is ragged
# (the closed loop is chaotic), so read it with ensembles, e.g.
#   mlflc run configs/paper/fig09_small_error.yaml robot.motors.torque_limit=500 --members 16
# A few seconds on two cores:
#
#   mlflc sweep-poles configs/sweeps/torque_limits.yaml
#   mlflc sweep-poles --top 10 sweeps/torque_limits.h5
#   mlflc plot sweeps/torque_limits.h5      # heat map: paper_design x torque limit (x: fell)
name: torque_limits
description: the paper's designs under a torque limit on every motor, 100 to 5000 N·m
base: ../paper/fig09_small_error.yaml
grid:
  paper_design: [table2_pole_0.2, table2_pole_1.0, fig07_large_error, fig09_small_error]
  robot.motors.torque_limit: [100, 150, 200, 250, 300, 400, 500, 700, 1000, 1500, 2000, 3000, 5000]
