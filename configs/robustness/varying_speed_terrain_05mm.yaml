# The varying-speed walk (configs/varying_speed.yaml, Figs. 13-14) on uneven ground: each
# touchdown point's height drawn from a normal distribution of 0.5 cm spread, flat between
# touchdown points (E24); 16 members, each on its own terrain from a perturbed start.
name: varying_speed_terrain_05mm
description: varying-speed schedule on 0.5 cm terrain (16 walks, each on its own terrain)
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
ground:
  terrain_std: 0.005
  terrain_seed: 0
ensemble:
  members: 16
  seed: 0
