# Pole grid around the Fig. 9 design of Tu & Lee (2004): poles -0.1794, -6±5i, 6±5i, 10 s walks
# (θm = 30°, T_m = 0.5 s, 1 ms controller, E9). The paper compares four designs by hand; this
# sweep moves the real parts of both conjugate pairs (Fig. 7 -> Fig. 9 is -3±5i, 3±5i ->
# -6±5i, 6±5i) and the real pole (Table 2: -0.2 -> -1.0), and always runs the paper's four
# designs as rows 0-3. About a minute on two cores:
#
#   mlflc sweep-poles configs/sweeps/poles_grid.yaml
#   mlflc sweep-poles --top 10 sweeps/poles_grid.h5
#   mlflc plot sweeps/poles_grid.h5          # heat map: pairs[0].re x pairs[1].re, best over poles.real
name: poles_grid
description: real parts of both conjugate pairs and the real pole around the Fig. 9 design
base: ../paper/fig09_small_error.yaml
grid:
  poles.pairs[0].re: linspace(-10, -1, 19)   # step 0.5: -6 (Fig. 9), -5 (Table 2), -3 (Fig. 7)
  poles.pairs[1].re: linspace(1, 10, 19)     # 6 (Fig. 9), 3 (Fig. 7); Table 2's 4.8 is a named design
  poles.real: [-1.0, -0.5, -0.2, -0.1794]    # Table 2 (-0.2, -1.0), Fig. 9 (-0.1794)
designs: [table2_pole_0.2, table2_pole_1.0, fig07_large_error, fig09_small_error]
