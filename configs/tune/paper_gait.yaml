# Does a searched design beat the paper's Fig. 9 design on its own ground? The Fig. 9 scenario
# (35 deg / 1.0 s gait, ideal motors), objective the absolute index (E13), walking in at least 15 of
# 16 starts. The poles move as in sweep specs (a real pole, two conjugate pairs, each pair kept a
# pair); the de-normalized gains on a log scale.
#
#   mlflc tune configs/tune/paper_gait.yaml --trials 200
name: paper_gait
description: the Fig. 9 scenario with ideal motors; minimize the absolute index, held-out against Fig. 9
scenarios:
  - experiment: ../paper/fig09_small_error.yaml
    name: fig09
space:
  poles.real: {low: -10.0, high: -0.05}
  poles.pairs[0].re: {low: -10.0, high: 10.0}
  poles.pairs[0].im: {low: 0.1, high: 10.0}
  poles.pairs[1].re: {low: -10.0, high: 10.0}
  poles.pairs[1].im: {low: 0.1, high: 10.0}
  controller.gains[0]: {low: 100.0, high: 5000.0, scale: log}
  controller.gains[1]: {low: 100.0, high: 5000.0, scale: log}
  controller.gains[2]: {low: 100.0, high: 5000.0, scale: log}
objectives:
  - {metric: absolute_index, stat: median, direction: minimize}
constraints:
  - {metric: walk_fraction, min: 0.9375}
protocol: {members: 16, seed: 0, prune: true}
certify: {best: 5, members: 64, seed: 1, stability: true}
search: {sampler: tpe, seed: 0}
