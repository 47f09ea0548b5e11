# The Fig. 9 design (configs/paper/fig09_small_error.yaml) on uneven ground: each touchdown
# point's height drawn from a normal distribution of 2 cm spread, flat between touchdown
# points (E24); 16 members, each on its own terrain (terrain_seed + m) from a perturbed start.
# mlflc robustness configs/robustness/fig09_terrain_20mm.yaml gives its MFPT over spreads.
name: fig09_terrain_20mm
description: Fig. 9 design on 2 cm terrain (16 walks, each on its own terrain)
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
controller:
  poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]
  gains: [1500, 1000, 1500]
simulation:
  duration: 10.0
ground:
  terrain_std: 0.02
  terrain_seed: 0
ensemble:
  members: 16
  seed: 0
