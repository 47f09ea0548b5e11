# A design for a real robot: the motors and sensors of configs/realistic_motors.yaml (180 / 250 /
# 250 N·m, 10 ms lag, one period of delay, 14-bit encoders, rate noise) on two gaits: that file's
# 30 deg / 0.5 s gait, and the varying-speed schedule of Figs. 13-14. A design must walk both in at
# least 15 of 16 starts during the search (the goal: 62 of 64 held-out); among those, the lowest absolute
# index of the worse scenario wins.
#
#   mlflc tune configs/tune/human_torque.yaml --trials 500
name: human_torque
description: walks the 30 deg / 0.5 s gait and the varying-speed schedule on human-size motors and sensors
scenarios:
  - experiment: ../realistic_motors.yaml
    name: fast_gait
  - experiment: ../varying_speed.yaml
    name: varying_speed
    overrides:
      robot.motors.torque_limit: [180, 250, 250]
      robot.motors.time_constant: 0.01
      robot.motors.delay_periods: 1
      robot.sensors.angle_resolution_deg: 0.02197265625
      robot.sensors.rate_noise_deg_s: 0.5
      robot.sensors.seed: 1
space:
  poles.real: {low: -10.0, high: -0.05}
  poles.pairs[0].re: {low: -10.0, high: 10.0}
  poles.pairs[0].im: {low: 0.1, high: 10.0}
  poles.pairs[1].re: {low: -10.0, high: 10.0}
  poles.pairs[1].im: {low: 0.1, high: 10.0}
  controller.gains[0]: {low: 50.0, high: 3000.0, scale: log}
  controller.gains[1]: {low: 50.0, high: 3000.0, scale: log}
  controller.gains[2]: {low: 50.0, high: 3000.0, scale: log}
objectives:
  - {metric: absolute_index, stat: median, direction: minimize}
constraints:
  - {metric: walk_fraction, min: 0.9375}
protocol: {members: 16, seed: 0, prune: true}
certify: {best: 5, members: 64, seed: 1, stability: true}
search: {sampler: tpe, seed: 0}
