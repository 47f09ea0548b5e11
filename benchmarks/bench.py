"""`make bench`: the kernel, a run's fixed and marginal cost, memory and writing on long walks,
a sweep design's cost outside the kernel and sweep throughput, measured against a checkout of the
first version (or another commit) in the same run.

Every comparison with the baseline is interleaved (baseline, current, baseline, current, ...)
in fresh processes, and reported as medians with the range: the machine is shared and noisy,
so ratios measured side by side mean more than absolute values. Nothing here is asserted.

    python benchmarks/bench.py                 # everything but the 10^5 s walk (a few minutes)
    python benchmarks/bench.py --long          # also the 10^5 s walk (several minutes more)
    python benchmarks/bench.py --baseline REF  # compare with another commit
    python benchmarks/bench.py --json out.json # the figures as JSON too

The baseline is extracted with ``git archive`` into a temporary folder and run with this
environment's Python and packages, with a numba cache of its own (its first use compiles it,
about a minute). Each version sees only the optional packages its own ``pyproject.toml``
declares, as a user's installation would: this environment has scipy for the tests, the
first version depended on it, the current one does not, and numba imports it at start-up
when it is there (about 0.2–0.4 s). Each version also keeps its bytecode cache in the scratch
folder, as a user's runs do, whatever ``PYTHONDONTWRITEBYTECODE`` says.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIG09 = ROOT / "configs" / "paper" / "fig09_small_error.yaml"
#: The first version (main before the redesign, the kernel work and the new features).
BASELINE = "68b6336"
#: The CLI entry of either version, run as ``python -c`` so that PYTHONPATH picks the version.
CLI = "import sys; from mlflc.cli import main; sys.argv[0] = 'mlflc'; main()"

#: Run in a fresh process of either version: RK4 steps/s of ``repeats`` kernel calls, no series kept.
KERNEL_PROBE = r"""
import json, sys
from mlflc import simulation
from mlflc.config import load_config
inputs = simulation.kernel_inputs(load_config(sys.argv[1], sys.argv[3:]))
if hasattr(simulation, "run_arrays"):  # the first version
    run = lambda: simulation.run_arrays(inputs, record=False)
else:
    run = lambda: simulation.run_kernel(inputs)
run()
rates = []
for _ in range(int(sys.argv[2])):
    raw = run()
    rates.append(raw["n_integrated"] / raw["wall_time"])
print(json.dumps(rates))
"""


def floor_probe(*statements: str, call: bool = True) -> str:
    """A process that imports numba (and runs ``statements``), calls a cached 4-line function on a
    NumPy array (unless not ``call``), and ends as ``mlflc`` commands do: with the garbage collector
    set as they set it (:data:`mlflc.cli.YOUNG_COLLECTION_THRESHOLD`), and without tearing the
    interpreter down (:func:`mlflc.cli.leave`; the teardown after numba has run takes about a
    quarter of a second, which no command pays)."""
    from mlflc.cli import YOUNG_COLLECTION_THRESHOLD

    lines = "\n".join(("import numba", "import numpy", *statements))
    first_call = "first_plus_one(numpy.zeros(1))" if call else ""
    return f"""import gc
import os
gc.set_threshold({YOUNG_COLLECTION_THRESHOLD}, *gc.get_threshold()[1:])
{lines}

@numba.njit(cache=True)
def first_plus_one(x):
    return x[0] + 1.0

{first_call}
os._exit(0)
"""


#: The floor of any process that runs numba code from its cache on arrays (numba's first call on
#: an array also imports ``numpy.ma``).
NUMBA_FLOOR_PROBE = floor_probe()

#: The numba floor and the other packages a run imports (the config's pydantic models and PyYAML,
#: the command line's typer and rich, h5py for ``result.h5``): the least fixed cost that a run on
#: numba's JIT with these dependencies can have, whatever mlflc's own code does. It defines one
#: pydantic model, as any use of pydantic does: the first model class loads pydantic's schema
#: machinery (about 20 ms), which importing ``BaseModel`` does not.
DEPENDENCIES = (
    "import h5py",
    "import rich.console",
    "import rich.table",
    "import typer",
    "import yaml",
    "from pydantic import BaseModel",
    "class Probe(BaseModel):\n    value: float = 0.0",
)
DEPENDENCIES_FLOOR_PROBE = floor_probe(*DEPENDENCIES)

#: The dependencies floor without the call: the least fixed cost that a run on the kernel built
#: ahead of time (mlflc/aot.py), which calls no numba function, can have.
IMPORTS_FLOOR_PROBE = floor_probe(*DEPENDENCIES, call=False)

#: The floors a run's fixed cost is compared with, by name.
FLOORS = {
    "numba floor": NUMBA_FLOOR_PROBE,
    "dependencies floor": DEPENDENCIES_FLOOR_PROBE,
    "imports floor": IMPORTS_FLOOR_PROBE,
}


#: Packages of this environment that a version may not declare; hidden from it if it does not.
OPTIONAL_PACKAGES = ("scipy",)


def declared(pyproject_text: str) -> set:
    """The package names of the main ``dependencies`` of a pyproject.toml."""
    import re
    import tomllib

    names = tomllib.loads(pyproject_text)["project"]["dependencies"]
    return {re.split(r"[<>=!~\[ ;]", name, maxsplit=1)[0].lower() for name in names}


def hiding(packages, folder: Path) -> Path:
    """A folder that, first on PYTHONPATH, makes ``import <package>`` fail as if it were not installed."""
    for package in packages:
        (folder / package).mkdir(parents=True, exist_ok=True)
        (folder / package / "__init__.py").write_text(f"raise ImportError('{package} is not installed')\n")
    return folder


class Version:
    """A version of mlflc to run in subprocesses: its ``src`` on PYTHONPATH, its own numba cache,
    its own bytecode cache, and only the optional packages it declares."""

    def __init__(self, name: str, src: Path, cache: Path | None, pyproject: str, scratch: Path):
        self.name, self.src, self.cache = name, src, cache
        slug = name.replace(" ", "-")
        hidden = [p for p in OPTIONAL_PACKAGES if p not in declared(pyproject)]
        self.path = [str(hiding(hidden, scratch / f"hidden-{slug}"))] if hidden else []
        self.path.append(str(src))
        self.hidden = hidden
        self.bytecode = scratch / f"bytecode-{slug}"

    def env(self) -> dict:
        # Bytecode is cached (in the scratch folder, not the source tree) even where the caller
        # sets PYTHONDONTWRITEBYTECODE: a user's runs import mlflc from its .pyc files, and
        # compiling its sources again in every process would add about 50 ms to each.
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(self.path), PYTHONPYCACHEPREFIX=str(self.bytecode))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        if self.cache is not None:
            env["NUMBA_CACHE_DIR"] = str(self.cache)
        return env

    def python(self, *args) -> subprocess.CompletedProcess:
        done = subprocess.run([sys.executable, *args], env=self.env(), capture_output=True, text=True)
        if done.returncode != 0:
            last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"
            raise RuntimeError(f"{self.name}: {last}")
        return done

    def timed(self, *args) -> tuple[float, float]:
        """Wall time (s) and peak RSS (MiB) of one process, which must succeed: a failed run is not a measurement."""
        with tempfile.TemporaryFile() as stderr:
            start = time.perf_counter()
            proc = subprocess.Popen([sys.executable, *args], env=self.env(), stdout=subprocess.DEVNULL, stderr=stderr)
            _, status, usage = os.wait4(proc.pid, 0)
            seconds = time.perf_counter() - start
            if status != 0:
                stderr.seek(0)
                lines = stderr.read().decode(errors="replace").strip().splitlines() or ["(no message)"]
                command = " ".join(str(arg) for arg in args if arg not in ("-c", CLI))
                raise RuntimeError(f"{self.name}: {command} exited {os.waitstatus_to_exitcode(status)}: {lines[-1]}")
        return seconds, usage.ru_maxrss / 1024


def write_walk(folder: Path) -> Path:
    """Fig. 9's experiment without what the first version cannot read (its CI expectations)."""
    import yaml

    data = yaml.safe_load(FIG09.read_text())
    data.pop("expect", None)
    path = folder / "fig09_small_error.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def extract_baseline(ref: str, folder: Path, walk: Path) -> Version:
    """``git archive`` of ``ref``'s ``src`` into ``folder``; compile its kernel once."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "src"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    pyproject = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{ref}:pyproject.toml"], capture_output=True, text=True, check=True
    ).stdout
    version = Version(f"baseline {ref}", folder / "src", folder / "numba-cache", pyproject, folder)
    version.python("-c", KERNEL_PROBE, str(walk), "1")
    return version


def interleaved(versions, measure, rounds: int) -> dict:
    """``measure(version)`` for each version in turn, ``rounds`` times: name → list of values."""
    values: dict = {v.name: [] for v in versions}
    for _ in range(rounds):
        for version in versions:
            values[version.name].append(measure(version))
    return values


def summary(values) -> str:
    return f"median {statistics.median(values):,.4g} (range {min(values):,.4g}–{max(values):,.4g}, n = {len(values)})"


def kernel_rates(versions, rounds: int, walk: Path, calls: int = 10) -> dict:
    """RK4 steps/s of the Fig. 9 walk (10 s, dt 1e-4, 1 ms ZOH): ``calls`` kernel calls in each
    fresh process, interleaved over ``rounds`` processes per version.

    Returns ``{"median": {version: [per-process median]}, "best": {version: [per-process best]}}``.
    Another tenant of the host can only slow a call down, so the best call of a process is the
    steadier estimate of what the code achieves; both are reported.
    """

    def measure(version):
        return json.loads(version.python("-c", KERNEL_PROBE, str(walk), str(calls)).stdout)

    per_process = interleaved(versions, measure, rounds)
    return {
        "median": {name: [statistics.median(r) for r in runs] for name, runs in per_process.items()},
        "best": {name: [max(r) for r in runs] for name, runs in per_process.items()},
    }


def reference_rate(n_steps: int = 2000) -> float:
    """The same closed loop with the plain-NumPy reference (this process, the current version)."""
    import reference
    from mlflc import simulation
    from mlflc.config import load_config

    inputs = simulation.kernel_inputs(load_config(FIG09))
    levels = np.linspace(-1, 1, 7)
    theta_m, period = inputs.schedule[0, 1], inputs.schedule[0, 2]
    y, dt = inputs.y0.copy(), inputs.options.dt
    control_every = inputs.options.control_every
    force = np.zeros(3)
    start = time.perf_counter()
    for k in range(n_steps):
        if k % control_every == 0:
            _, force, _ = reference.controller_update(
                k * dt, y, theta_m, period, inputs.omega, inputs.scaling, inputs.gains, levels
            )
        k1 = reference.derivative(y, force, inputs.plant)
        k2 = reference.derivative(y + dt / 2 * k1, force, inputs.plant)
        k3 = reference.derivative(y + dt / 2 * k2, force, inputs.plant)
        k4 = reference.derivative(y + dt * k3, force, inputs.plant)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return n_steps / (time.perf_counter() - start)


def run_costs(versions, rounds: int, out: Path, walk: Path) -> tuple[dict, dict]:
    """Whole-process wall time of ``mlflc run`` on a 0.01 s and a 10 s Fig. 9 walk; the 0.01 s rounds
    also time the numba floor (:data:`NUMBA_FLOOR_PROBE`), the part of the fixed cost that is numba's,
    that floor with the other dependencies' imports (:data:`DEPENDENCIES_FLOOR_PROBE`), and those
    imports without numba's first call (:data:`IMPORTS_FLOOR_PROBE`)."""

    def measure(duration):
        def one(version):
            seconds, _ = version.timed(
                "-c", CLI, "run", str(walk), f"simulation.duration={duration}", "--out", str(out)
            )
            return seconds

        return one

    floors = []
    for name, source in FLOORS.items():
        folder = out.parent / name.replace(" ", "-")
        folder.mkdir(exist_ok=True)
        (folder / "probe.py").write_text(source)
        floor = Version(name, folder, folder / "cache", "[project]\ndependencies = []", folder)
        floor.timed(str(folder / "probe.py"))  # compile once: then each round loads it from the cache, as a run does
        floors.append(floor)

    def measure_short(version):
        return version.timed(str(version.src / "probe.py"))[0] if version in floors else measure(0.01)(version)

    short = interleaved([*versions, *floors], measure_short, rounds)
    long = interleaved(versions, measure(10.0), rounds)
    return short, long


def long_walk(version: Version, walk: Path, duration: float, record_every: int, out: Path) -> dict:
    """Wall time, peak RSS and (current version) the kernel and write times of one long walk."""
    before = set(out.iterdir()) if out.exists() else set()
    seconds, rss = version.timed(
        "-c",
        CLI,
        "run",
        str(walk),
        f"simulation.duration={duration:g}",
        f"simulation.record_every={record_every}",
        "--out",
        str(out),
    )
    result = {"wall_s": seconds, "peak_rss_mib": rss}
    for run_dir in set(out.iterdir()) - before:
        meta = json.loads((run_dir / "meta.json").read_text())
        timings = meta.get("timings_s", {})
        if "kernel" in timings and "write" in timings:
            result.update(kernel_s=timings["kernel"], write_s=timings["write"])
    return result


def walk_summary(walk: dict) -> str:
    """One line of a long walk: wall time, peak RSS and, when the run file says, kernel and write times."""
    line = f"{walk['wall_s']:.1f} s, peak RSS {walk['peak_rss_mib']:.0f} MiB"
    if "write_s" in walk:
        share = walk["write_s"] / walk["kernel_s"]
        line += f", kernel {walk['kernel_s']:.2f} s, write {walk['write_s']:.2f} s ({share:.0%} of kernel time)"
    return line


#: Run in a fresh process of either version: a sweep on every core, and the single-core kernel
#: on the base walk (repeated for two seconds of kernel time: a 0.5 s walk takes about a
#: millisecond, so a few calls would be at the mercy of one preemption on a shared machine).
SWEEP_PROBE = r"""
import json, os, statistics, sys, tempfile, time
from pathlib import Path
import yaml
from mlflc import simulation
from mlflc import sweep as sweeps
from mlflc.config import load_config
spec = json.loads(sys.argv[1])
workers = len(os.sched_getaffinity(0))
duration = spec["overrides"]["simulation.duration"]
inputs = simulation.kernel_inputs(load_config(spec["base"], [f"simulation.duration={duration}"]))
simulation.run_kernel(inputs)
rates, spent = [], 0.0
while spent < 2.0 or len(rates) < 5:
    raw = simulation.run_kernel(inputs)
    rates.append(raw["n_integrated"] / raw["wall_time"])
    spent += raw["wall_time"]
with tempfile.TemporaryDirectory() as folder:
    path = Path(folder) / "bench.yaml"
    path.write_text(yaml.safe_dump(spec))
    start = time.perf_counter()
    result = sweeps.run_sweep(sweeps.load_spec(path), Path(folder) / "out", workers=workers)
    wall = time.perf_counter() - start
print(json.dumps({"kernel": statistics.median(rates), "wall": wall, "workers": workers,
                  "rk4_steps": int(result.rk4_steps), "counts": dict(result.counts)}))
"""

#: Run in a fresh process of either version: what a worker spends on each of a sweep's designs
#: outside the kernel (deriving and validating it, its kernel inputs, the driver, its metrics),
#: as a batch's wall time minus the kernel's own, over every design of the batch.
DESIGN_PROBE = r"""
import json, sys, tempfile, time
from pathlib import Path
import yaml
from mlflc import simulation
from mlflc import sweep as sweeps
spec = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory() as folder:
    path = Path(folder) / "bench.yaml"
    path.write_text(yaml.safe_dump(spec))
    plan = sweeps.load_spec(path)
try:
    from mlflc.batch.variants import VariantRunner, run_batch
    from mlflc.sweep.axes import apply_assignment
    work = VariantRunner(plan.base, apply=apply_assignment).work
    tasks = [(r, plan.variant(r)) for r in range(plan.n_rows)]
    run = lambda: run_batch(work, tasks)
except ImportError:  # before the variants engine
    from mlflc.sweep import worker
    tasks = [(r, plan.design_name(r), plan.assignment(r)) for r in range(plan.n_rows)]
    run = lambda: worker.run_designs({"base_data": plan.base_data}, tasks)
kernel = [0.0]
original = simulation.run_kernel
def timed(*args, **kwargs):
    raw = original(*args, **kwargs)
    kernel[0] += raw["wall_time"]
    return raw
simulation.run_kernel = timed
run()  # the first batch warms the caches
kernel[0] = 0.0
start = time.perf_counter()
run()
total = time.perf_counter() - start
print(json.dumps({"outside_ms": (total - kernel[0]) / len(tasks) * 1e3, "kernel_ms": kernel[0] / len(tasks) * 1e3}))
"""


#: Run in a fresh process of the current version: a search of ``trials`` trials of 16 members of
#: 10 s walks on every core, and the single-core kernel on one member's walk. The share outside the
#: simulations is what the workers' cores did not spend in the kernel over the search's wall time
#: (after two trials that start the workers).
TUNE_PROBE = r"""
import json, os, statistics, sys, tempfile, time
from pathlib import Path
import optuna
from mlflc import simulation
from mlflc.batch import make_executor
from mlflc.tune import load_spec
from mlflc.tune.runner import run_trials
from mlflc.tune.search import Search, open_storage, open_study, outcome
spec_path, trials = sys.argv[1], int(sys.argv[2])
spec = load_spec(spec_path)
workers = len(os.sched_getaffinity(0))
inputs = simulation.kernel_inputs(spec.scenarios[0].experiment)
rates = [(raw := simulation.run_kernel(inputs))["n_integrated"] / raw["wall_time"] for _ in range(4)][1:]
with tempfile.TemporaryDirectory() as folder:
    executor = make_executor(workers)
    # The workers' start-up and a first trial apart: a search of hundreds of trials pays them once.
    warm = open_study(spec, open_storage(f"sqlite:///{folder}/warm.db"))
    run_trials(spec, Search(warm, spec.space, 2, spec.sampler, spec.search_seed, spec.checks), executor)
    study = open_study(spec, open_storage(f"sqlite:///{folder}/study.db"))
    try:
        start = time.perf_counter()
        run_trials(spec, Search(study, spec.space, trials, spec.sampler, spec.search_seed, spec.checks), executor)
        wall = time.perf_counter() - start
    finally:
        executor.close(cancel=True)
    steps = sum(outcome(t)["rk4_steps"] for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE)
kernel_seconds = steps / statistics.median(rates)
print(json.dumps({"wall": wall, "workers": workers, "kernel_seconds": kernel_seconds,
                  "outside_share": 1.0 - kernel_seconds / (wall * workers), "trials": trials}))
"""


def tune_spec(walk: Path, folder: Path) -> Path:
    """A tune spec around Fig. 9 (``walk``, 10 s): 16 members per trial, designs that all walk."""
    spec = {
        "name": "bench",
        "scenarios": [{"experiment": str(walk), "overrides": {"simulation.duration": 10.0}}],
        "space": {"poles.real": {"low": -0.5, "high": -0.1}, "controller.gains[0]": {"low": 1400.0, "high": 1600.0}},
        "objectives": [{"metric": "absolute_index"}],
        "constraints": [{"metric": "walk_fraction", "min": 0.9375}],
        "protocol": {"members": 16},
    }
    path = folder / "tune.yaml"
    path.write_text(json.dumps(spec))
    return path


def sweep_spec(walk: Path, duration: float, n: int) -> str:
    """A sweep spec of ``n`` random designs around Fig. 9 (``walk``) of ``duration`` s, as JSON for a probe."""
    axes = {
        "poles.real": "uniform(-1.2, -0.05)",
        "poles.pairs[0].re": "uniform(-9, -2)",
        "poles.pairs[1].re": "uniform(2, 9)",
    }
    return json.dumps(
        {
            "name": "bench",
            "base": str(walk),
            "overrides": {"simulation.duration": duration},
            "random": {"n": n, "seed": 0, "axes": axes},
        }
    )


def design_costs(versions, rounds: int, walk: Path, designs: int = 400) -> dict:
    """Per design of a sweep of 0.5 s walks, ms outside the kernel and in it (:data:`DESIGN_PROBE`),
    interleaved: version → list of (outside, kernel)."""

    def measure(version):
        done = version.python("-c", DESIGN_PROBE, sweep_spec(walk, 0.5, designs))
        row = json.loads(done.stdout)
        return (row["outside_ms"], row["kernel_ms"])

    return interleaved(versions, measure, rounds)


def sweep_throughput(
    versions, rounds: int, walk: Path, durations=(0.5, 2.0, 10.0), steps_per_sweep: float = 4e7
) -> list:
    """Sweeps of random designs around Fig. 9 on every core (:data:`SWEEP_PROBE`), interleaved: RK4 steps/s
    per core against the single-core kernel on the same walk, no series kept (designs that fall
    count the steps they took)."""
    rows = []
    for duration in durations:
        n = max(8, round(steps_per_sweep / (duration / 1e-4)))

        def measure(version, spec=sweep_spec(walk, duration, n)):
            done = version.python("-c", SWEEP_PROBE, spec)
            row = json.loads(done.stdout)
            row["share"] = row["rk4_steps"] / row["wall"] / row["workers"] / row["kernel"]
            return row

        rows.append({"walk_s": duration, "designs": n, "runs": interleaved(versions, measure, rounds)})
    return rows


def help_seconds(versions, rounds: int) -> dict:
    return interleaved(versions, lambda v: v.timed("-c", CLI, "--help")[0], rounds)


PARTS = ("kernel", "run", "walk", "help", "designs", "sweeps", "tune")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=BASELINE, help="git ref to compare with (default: the first version)")
    parser.add_argument("--no-baseline", action="store_true", help="measure the current version only")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds of each comparison")
    parser.add_argument("--long", action="store_true", help="also the 10^5 s walk with record_every = 1000")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    parser.add_argument(
        "--only", nargs="+", choices=PARTS, default=list(PARTS), help="measure only these parts (default: all)"
    )
    args = parser.parse_args(argv)
    parts = set(args.only)

    figures: dict = {"machine": {"cores": os.cpu_count(), "python": sys.version.split()[0]}}
    with tempfile.TemporaryDirectory(prefix="mlflc-bench-") as scratch:
        scratch_dir = Path(scratch)
        walk = write_walk(scratch_dir)
        current = Version("current", ROOT / "src", None, (ROOT / "pyproject.toml").read_text(), scratch_dir)
        current.python("-c", KERNEL_PROBE, str(walk), "1")  # compile now if the sources changed: no round pays it
        versions = [current]
        if not args.no_baseline and parts & {"kernel", "run", "walk", "help", "designs", "sweeps"}:
            print(f"extracting and compiling the baseline {args.baseline} …", flush=True)
            base_dir = scratch_dir / "baseline"
            base_dir.mkdir()
            versions = [extract_baseline(args.baseline, base_dir, walk), current]
        for version in versions:
            if version.hidden:
                print(f"{version.name}: {', '.join(version.hidden)} hidden (not among its dependencies)")
        baseline = versions[0] if len(versions) > 1 else None
        out = scratch_dir / "runs"
        if parts & {"run", "walk", "help"}:
            for version in versions:  # the command line's modules into the bytecode cache: no round pays it
                version.timed("-c", CLI, "run", str(walk), "simulation.duration=0.01", "--out", str(out))

        def ratio(values: dict) -> str:
            if baseline is None:
                return ""
            r = statistics.median(values["current"]) / statistics.median(values[baseline.name])
            # each round measured the two versions one after the other: their ratio cancels slow drifts
            paired = [c / b for b, c in zip(values[baseline.name], values["current"], strict=True)]
            return (
                f"  current / baseline = {r:.2f} (of the medians); per round "
                f"{statistics.median(paired):.2f} (range {min(paired):.2f}–{max(paired):.2f})"
            )

        if "kernel" in parts:
            kernel = kernel_rates(versions, args.rounds, walk)
            figures["kernel_steps_per_second"] = kernel
            print("\nkernel, RK4 steps/s (Fig. 9, 10 s, one core; 10 calls in each process):")
            for estimate, values in kernel.items():
                print(f"  {estimate} call of each process:")
                for name, v in values.items():
                    print(f"    {name:<20} {summary(v)}")
                print(f"  {ratio(values)}")
            numpy_rate = reference_rate()
            figures["reference_steps_per_second"] = numpy_rate
            print(
                f"plain-NumPy reference: {numpy_rate:,.0f} RK4 steps/s; "
                f"kernel / reference = {statistics.median(kernel['median']['current']) / numpy_rate:,.0f}"
            )

        if "run" in parts:
            short, long = run_costs(versions, args.rounds, out, walk)
            figures["run_0_01_s"], figures["run_10_s"] = short, long
            print("\nmlflc run, whole process, s:")
            for label, values in (("0.01 s walk (fixed cost)", short), ("10 s walk", long)):
                print(f"  {label}:")
                for name, v in values.items():
                    print(f"    {name:<20} {summary(v)}")
                print(f"  {ratio(values)}")
            for floor in FLOORS:
                above = {name: statistics.median(short[name]) - statistics.median(short[floor]) for name in long}
                figures[f"run_above_{floor.replace(' ', '_')}_s"] = above
                print(f"  fixed cost above the {floor}, s:")
                for name, value in above.items():
                    print(f"    {name:<20} {value:.3f}")
            if baseline is not None:
                least = statistics.median(short["dependencies floor"]) / statistics.median(short[baseline.name])
                figures["dependencies_floor_over_baseline"] = least
                print(f"  the dependencies floor alone is {least:.2f} of the baseline's fixed cost")
            print("  marginal cost per simulated second, (10 s walk − 0.01 s walk) / 9.99:")
            for name in long:
                marginal = (statistics.median(long[name]) - statistics.median(short[name])) / 9.99
                figures.setdefault("marginal_s_per_simulated_s", {})[name] = marginal
                print(f"    {name:<20} {marginal * 1000:.1f} ms")

        if "walk" in parts:
            print("\n1000 s walk (record_every 10: 10^5 stored samples):")
            figures["walk_1000_s"] = {}
            for version in versions:
                measured = long_walk(version, walk, 1000.0, 10, out)
                figures["walk_1000_s"][version.name] = measured
                print(f"  {version.name:<20} {walk_summary(measured)}")
            if args.long:
                measured = long_walk(current, walk, 1e5, 1000, out)
                figures["walk_1e5_s"] = measured
                print(f"10^5 s walk (record_every 1000): {walk_summary(measured)}")

        if "help" in parts:
            helps = help_seconds(versions, args.rounds)
            figures["help_s"] = helps
            print("\nmlflc --help, s:")
            for name, values in helps.items():
                print(f"  {name:<20} {summary(values)}")
            print(ratio(helps))

        if "designs" in parts:
            costs = design_costs(versions, args.rounds, walk)
            figures["design_outside_kernel_ms"] = {name: [o for o, _ in v] for name, v in costs.items()}
            print("\nsweep of 0.5 s walks, per design in a worker, ms (outside the kernel / in it):")
            for name, values in costs.items():
                outside = [o for o, _ in values]
                kernel_ms = statistics.median(k for _, k in values)
                print(f"  {name:<20} outside {summary(outside)}; kernel median {kernel_ms:.3f}")
            print(ratio(figures["design_outside_kernel_ms"]))

        if "sweeps" in parts:
            print("\nsweeps on every core (random designs around Fig. 9), per core against the single-core kernel:")
            figures["sweeps"] = sweep_throughput(versions, max(1, args.rounds // 2), walk)
            for row in figures["sweeps"]:
                print(f"  {row['walk_s']:>4g} s walks, {row['designs']} designs:")
                for name, runs in row["runs"].items():
                    shares = [r["share"] for r in runs]
                    print(f"    {name:<20} share of the kernel times the cores: {summary(shares)}")
        if "tune" in parts:
            spec = tune_spec(walk, scratch_dir)
            runs = [json.loads(current.python("-c", TUNE_PROBE, str(spec), "24").stdout) for _ in range(args.rounds)]
            figures["tune_outside_share"] = [r["outside_share"] for r in runs]
            print(
                f"\nmlflc tune, 24 trials of 16 members x 10 s walks on {runs[0]['workers']} cores (current version):"
            )
            print(f"  time outside the simulations, share of the search: {summary(figures['tune_outside_share'])}")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
