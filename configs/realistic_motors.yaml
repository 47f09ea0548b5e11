# The Fig. 9 design of Tu & Lee (2004) with motors and sensors of a human-size biped instead of
# the paper's ideal ones (E21). The paper's robot weighs 73.4 kg with 0.933 m legs; a human of that
# size produces at most about 150-200 N·m of ankle plantarflexion and 200-300 N·m at the hip
# (peak voluntary torques, Anderson, Madigan & Nussbaum 2007, "Maximum voluntary joint torque as
# a function of joint angle and angular velocity", J. Biomech. 40(14):3105-3113). The motors get
# those limits, a 10 ms torque lag and one control period of delay; the sensors a 14-bit encoder
# (0.022 deg) and a little noise on the rates. The paper's decoupled actuation asks up to about
# 4,000 N·m of the ankle, so this is where the design meets real motors:
#
#   mlflc run configs/realistic_motors.yaml
#   mlflc sweep-poles configs/sweeps/torque_limits.yaml   # where each paper design stops walking
name: realistic_motors
description: Fig. 9 design with human-size joint torque limits, motor lag and delay, encoder and rate noise
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
robot:
  motors:
    torque_limit: [180, 250, 250]    # ankle, hip-torso, hip-swing, N·m
    time_constant: 0.01              # s
    delay_periods: 1                 # one 1 ms control period
  sensors:
    angle_resolution_deg: 0.02197265625   # 360 / 2^14
    rate_noise_deg_s: 0.5
    seed: 1
simulation:
  duration: 10.0
