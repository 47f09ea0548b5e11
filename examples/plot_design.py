"""
From poles to scaling factors
=============================

A design of the MLFLC is five poles of the switching surface (Sections V–VI of Tu & Lee
2004). :func:`mlflc.design.scaling_factors` turns them into the characteristic polynomial's
coefficients over the normalization 62.8 (Eq. 30, E4), one row per MISO controller Γ_l, and
:func:`mlflc.design.sliding_motion` says what the design really places: the decay rate of each
joint's error on the switching manifold (E19).
"""

import matplotlib.pyplot as plt
import numpy as np

from mlflc import design, paper

# %%
# The paper's designs, by name.
names = ["table2_pole_0.2", "table2_pole_1.0", "fig07_large_error", "fig09_small_error"]
for name in names:
    poles = paper.DESIGNS[name]
    factors = design.scaling_factors(poles, normalization=paper.NORMALIZATION)
    rates_per_s = design.sliding_motion(factors)["joint_rates"]
    print(f"{name:18} poles {design.format_poles(poles)}; joint decay rates (1/s) {np.round(rates_per_s, 4)}")

# %%
# The Fig. 9 design's 3 × 6 matrix, times the normalization: each row is the same
# coefficients rotated by one joint.
factors = design.scaling_factors(paper.DESIGNS["fig09_small_error"], normalization=paper.NORMALIZATION)
fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
image = ax.imshow(np.log10(np.abs(factors * paper.NORMALIZATION)), cmap="viridis")
for (row, column), value in np.ndenumerate(factors * paper.NORMALIZATION):
    ax.text(column, row, f"{value:.4g}", ha="center", va="center", color="w", fontsize=8)
ax.set_xticks(range(6), ["$x_1$", r"$\dot x_1$", "$x_2$", r"$\dot x_2$", "$x_3$", r"$\dot x_3$"])
ax.set_yticks(range(3), [r"$\Gamma_1$", r"$\Gamma_2$", r"$\Gamma_3$"])
ax.set_title("Fig. 9 design: scaling factors × 62.8")
fig.colorbar(image, ax=ax, label="log10 |G × 62.8|")
plt.show()
