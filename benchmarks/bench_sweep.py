"""Sweep benchmark: 1,000 designs of 2 s walks (dt 1e-4, 1 ms controller) on the default executor.

Prints the sweep's wall time, end to end (plan, worker start-up, file; target < 20 s on a
2-core machine), and its throughput per core — RK4 steps of all designs / wall time / workers
— against the single-run kernel's on the same 2 s walk without stored series (target >= 80 %).
Designs that fall stop early; the throughput counts the steps they took. The workers' CPU time
gives a third figure, which the load of other users does not distort. Run it on its own or
from ``make bench`` (benchmarks/bench.py passes its kernel figure with
``--kernel-steps-per-second``, printed as a second ratio). Nothing is asserted: the machine is
shared and noisy.
"""

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import yaml

from mlflc import simulation, sweeps
from mlflc.config import load_config

ROOT = Path(__file__).resolve().parents[1]
FIG09 = ROOT / "configs" / "paper" / "fig09_small_error.yaml"
WALK = ["simulation.duration=2", "simulation.dt=1e-4", "simulation.control_period=1e-3"]


def kernel_steps_per_second(repeats=5) -> float:
    """Best of ``repeats`` single runs of the Fig. 9 design: the same 2 s walk a sweep runs, no series kept."""
    inputs = simulation.kernel_inputs(load_config(FIG09, WALK))
    simulation.run_arrays(inputs, record=False)  # load the compiled code first
    best = 0.0
    for _ in range(repeats):
        raw = simulation.run_arrays(inputs, record=False)
        best = max(best, raw["n_integrated"] / raw["wall_time"])
    return best


def bench_sweep(n_designs=1000, workers=None, kernel=None, given_kernel=None) -> dict:
    """Run the benchmark sweep, print its figures and return them.

    Parameters
    ----------
    n_designs : int
        Random designs around the Fig. 9 poles (seed 0).
    workers : int, optional
        Default: one per core (the default executor).
    kernel : float, optional
        Single-run RK4 steps/s to compare with; measured here when not given.
    given_kernel : float, optional
        A second kernel figure (from bench.py) to print a ratio against.
    """
    workers = workers or sweeps.available_cores()
    kernel = kernel or kernel_steps_per_second()
    spec = {
        "name": "bench",
        "base": str(FIG09),
        "overrides": dict(item.split("=") for item in WALK),
        "random": {
            "n": n_designs,
            "seed": 0,
            "axes": {
                "poles.real": "uniform(-1.2, -0.05)",
                "poles.pairs[0].re": "uniform(-9, -2)",
                "poles.pairs[1].re": "uniform(2, 9)",
            },
        },
    }
    spec["overrides"] = {k: float(v) for k, v in spec["overrides"].items()}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.yaml"
        path.write_text(yaml.safe_dump(spec))
        children_before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        summary = sweeps.run_sweep(sweeps.load_spec(path), Path(folder) / "out", workers=workers)
        wall = time.perf_counter() - start
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
    # run_sweep closed its pool, so the workers' CPU time is in RUSAGE_CHILDREN: a figure that
    # other users of the machine do not distort.
    worker_cpu = (children.ru_utime + children.ru_stime) - (children_before.ru_utime + children_before.ru_stime)
    per_core = summary.rk4_steps / wall / workers
    counts = ", ".join(f"{n} {name}" for name, n in summary.counts.items())
    print(f"sweep, {n_designs} designs:  {wall:12.2f} s       ({counts}; {workers} local processes; target < 20 s)")
    print(f"sweep per core:        {per_core:12,.0f} RK4 steps/s   ({summary.rk4_steps:,} steps)")
    print(f"single-run kernel:     {kernel:12,.0f} RK4 steps/s   (2 s walk, no series)")
    print(f"per core / kernel:     {per_core / kernel:12.0%}         (target >= 80 %)")
    print(
        f"per worker CPU second: {summary.rk4_steps / worker_cpu:12,.0f} RK4 steps/s   "
        f"({summary.rk4_steps / worker_cpu / kernel:.0%} of the kernel; start-up and per-design work "
        "included, other users' load not)"
    )
    if given_kernel:
        print(f"per core / bench.py's kernel figure: {per_core / given_kernel:.0%}")
    return {
        "wall_s": wall,
        "designs": n_designs,
        "workers": workers,
        "rk4_steps": summary.rk4_steps,
        "per_core_steps_per_second": per_core,
        "kernel_steps_per_second": kernel,
        "ratio": per_core / kernel,
        "worker_cpu_s": worker_cpu,
        "counts": summary.counts,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--kernel-steps-per-second",
        type=float,
        default=None,
        help="the kernel figure measured by bench.py (printed as a second ratio)",
    )
    args = parser.parse_args(argv)
    bench_sweep(args.designs, args.workers, given_kernel=args.kernel_steps_per_second)


if __name__ == "__main__":
    sys.exit(main())
