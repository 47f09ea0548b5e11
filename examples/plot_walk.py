"""
A walk of the Fig. 9 design
===========================

Load the paper's Fig. 9 experiment with a shorter duration, simulate it with the compiled
closed loop and draw the three joint angles against their reference gait, as Fig. 9 of Tu &
Lee (2004) does. The angles are in the current support frame: θ1 and θ3 swap at each
touchdown (dashed lines).
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import mlflc

# The repository's configs/, from the repository root or from examples/ (where the gallery runs it).
ROOT = next(folder for folder in (Path.cwd(), *Path.cwd().parents) if (folder / "configs" / "paper").is_dir())
CONFIG = ROOT / "configs" / "paper" / "fig09_small_error.yaml"

# %%
# The dotted override shortens the walk to two seconds (four steps of the 0.5 s gait).
experiment = mlflc.load_config(CONFIG, ["simulation.duration=2"])
result = mlflc.simulate(experiment)
print(result.status, f"{len(result.steps['time'])} touchdowns")
print("RMS tracking error per joint (deg):", np.round(result.metrics["rms_error_deg"], 3))

# %%
# Desired dotted, actual solid, one colour per joint as in ``mlflc plot``.
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
for joint, (name, colour) in enumerate(zip(("θ1 stance", "θ2 torso", "θ3 swing"), ("C0", "C1", "C2"))):
    ax.plot(result.time, np.degrees(result.q[:, joint]), color=colour, label=name)
    ax.plot(result.time, np.degrees(result.q_ref[:, joint]), color=colour, linestyle=":")
for touchdown_time_s in result.steps["time"]:
    ax.axvline(touchdown_time_s, color="0.6", linestyle="--", linewidth=0.8)
ax.set_xlabel("time (s)")
ax.set_ylabel("joint angle (deg)")
ax.set_title("Fig. 9 design: desired (dotted) and actual (solid)")
ax.legend(loc="upper right")
plt.show()
