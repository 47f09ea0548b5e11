"""`make bench`: throughput of the compiled kernel against the plain-NumPy reference, CLI start-up,
and the sweep benchmark (benchmarks/bench_sweep.py) when present.

Figures are measured in one run on this machine (shared and noisy): ratios matter more than
absolute values. Nothing here is asserted.
"""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mlflc import reference, simulation
from mlflc.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def kernel_steps_per_second(repeats=5):
    """Best of ``repeats`` 10 s walks of the Fig. 9 design (dt 1e-4, 1 ms ZOH), one core."""
    inputs = simulation.kernel_inputs(load_config(ROOT / "configs/paper/fig09_small_error.yaml"))
    simulation.run_arrays(inputs)  # load the compiled code from the cache (or compile) first
    best = 0.0
    for _ in range(repeats):
        raw = simulation.run_arrays(inputs)
        best = max(best, raw["n_integrated"] / raw["wall_time"])
    return best, raw["status"]


def reference_steps_per_second(n_steps=2000):
    """The same closed loop with the NumPy reference: RK4 of the matrix dynamics, full fuzzy inference."""
    exp = load_config(ROOT / "configs/paper/fig09_small_error.yaml")
    inputs = simulation.kernel_inputs(exp)
    levels = np.linspace(-1, 1, 7)
    theta_m, period = inputs.schedule[0, 1], inputs.schedule[0, 2]
    y, dt = inputs.y0.copy(), inputs.dt
    start = time.perf_counter()
    for k in range(n_steps):
        if k % inputs.control_every == 0:
            _, force, _ = reference.controller_update(
                k * dt, y, theta_m, period, inputs.omega, inputs.scaling, inputs.gains, levels
            )
        k1 = reference.derivative(y, force, inputs.plant)
        k2 = reference.derivative(y + dt / 2 * k1, force, inputs.plant)
        k3 = reference.derivative(y + dt / 2 * k2, force, inputs.plant)
        k4 = reference.derivative(y + dt * k3, force, inputs.plant)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return n_steps / (time.perf_counter() - start)


def help_seconds(repeats=5):
    exe = Path(sys.executable).with_name("mlflc")
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([str(exe), "--help"], capture_output=True, check=True)
        best = min(best, time.perf_counter() - start)
    return best


def main():
    kernel, status = kernel_steps_per_second()
    ref = reference_steps_per_second()
    print(f"kernel (compiled):     {kernel:12,.0f} RK4 steps/s   (10 s Fig. 9 walk, {status}; target >= 1,000,000)")
    print(f"reference (NumPy):     {ref:12,.0f} RK4 steps/s")
    print(f"ratio kernel/reference {kernel / ref:12,.0f} x")
    print(f"mlflc --help:          {help_seconds():12.3f} s   (target < 0.3 s)")
    sweep = ROOT / "benchmarks" / "bench_sweep.py"
    if sweep.exists():
        sys.stdout.flush()
        subprocess.run([sys.executable, str(sweep), "--kernel-steps-per-second", f"{kernel:.0f}"], check=True)


if __name__ == "__main__":
    main()
