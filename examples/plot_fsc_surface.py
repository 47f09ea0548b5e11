"""
The Fuzzy Suction Controller's surface
======================================

One FSC node (Fig. 3 of Tu & Lee 2004, E10 of the paper notes) maps the normalized inputs
E_e and E_c to a normalized output through its rule table. :func:`mlflc.fuzzy.fsc` evaluates it
on arrays; by Lemma 1 the output vanishes on the switching line E_e + E_c = 0, drawn dashed.
"""

import matplotlib.pyplot as plt
import numpy as np

from mlflc import fuzzy

# %%
# Seven fuzzy sets per input, as in the paper; inputs beyond ±1 saturate.
inputs = np.linspace(-1.2, 1.2, 241)
e, ec = np.meshgrid(inputs, inputs)
output = fuzzy.fsc(e, ec, labels=7)
print("largest |output| on the switching line:", float(np.abs(fuzzy.fsc(inputs, -inputs)).max()))

# %%
fig, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
mesh = ax.contourf(e, ec, output, levels=21, cmap="RdBu_r")
ax.plot(inputs, -inputs, color="k", linestyle="--", label="$E_e + E_c = 0$")
ax.set_xlabel("$E_e$")
ax.set_ylabel("$E_c$")
ax.set_title("FSC output, 7 labels")
ax.legend(loc="upper right")
fig.colorbar(mesh, ax=ax, label="normalized output")
plt.show()
