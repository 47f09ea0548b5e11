"""How fast Ctrl-C (SIGINT) and SIGTERM end a command, in each phase of its work.

Phases: the simulation of ``mlflc run`` (a 2000 s walk storing one sample a second), the
writing of its ``result.h5`` (a 20 s walk with every step stored and deflated at level 9,
where writing is about 20 times the kernel's time), the drawing of ``mlflc plot --kind all``,
and a sweep (``mlflc sweep-poles``, 2 workers, 20 s walks). For each phase and signal, the
command is started ``--repeats`` times, the signal sent once the phase is under way, and the
time from the signal to the end of the process measured. Prints min / median / max with the
exit codes; nothing is asserted (the machine is shared and noisy).

    .venv/bin/python benchmarks/stop_latency.py [--repeats 5]
"""

import argparse
import json
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
FIG09 = str(ROOT / "configs" / "paper" / "fig09_small_error.yaml")
MLFLC = str(Path(sys.executable).with_name("mlflc"))


def wait_for(condition, timeout=60.0) -> None:
    until = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > until:
            raise RuntimeError("the phase never began")
        time.sleep(0.01)


def partial_size(out: Path) -> int:
    files = list(out.glob("*/result.h5.partial"))
    return files[0].stat().st_size if files else -1


def start(phase: str, tmp: Path, run_dir: Path, spec: Path) -> subprocess.Popen:
    """Start the command of ``phase`` and return once that phase is under way."""
    out = tmp / "out"
    shutil.rmtree(out, ignore_errors=True)
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    if phase == "simulation":
        args = ["run", FIG09, "simulation.duration=2000", "simulation.record_every=10000", "--out", str(out)]
        process = subprocess.Popen([MLFLC, *args], **quiet)
        wait_for(lambda: partial_size(out) >= 0)
        time.sleep(1.5)  # past loading the compiled kernel
    elif phase == "writing":
        args = ["run", FIG09, "simulation.duration=20", "simulation.record_every=1", "--compress", "9"]
        process = subprocess.Popen([MLFLC, *args, "--out", str(out)], **quiet)
        wait_for(lambda: partial_size(out) > 1 << 20)
    elif phase == "plotting":
        shutil.rmtree(run_dir / "plots", ignore_errors=True)
        process = subprocess.Popen([MLFLC, "plot", str(run_dir), "--kind", "all"], **quiet)
        wait_for((run_dir / "plots").exists)
    else:
        process = subprocess.Popen(
            [MLFLC, "sweep-poles", str(spec), "--workers", "2", "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        process.stderr.readline()  # "<name>: N designs (0 done before) on 2 local processes"
        time.sleep(0.5)
    return process


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        made = subprocess.run(
            [MLFLC, "run", FIG09, "simulation.duration=2", "--out", str(tmp / "runs"), "--json"],
            capture_output=True,
            text=True,
            check=True,
        )
        run_dir = Path(json.loads(made.stdout)["run_dir"])
        spec = tmp / "sweep.yaml"
        grid = {"poles.real": np.linspace(-1, -0.1, 200).tolist()}
        spec.write_text(
            yaml.safe_dump({"name": "stop", "base": FIG09, "overrides": {"simulation.duration": 20}, "grid": grid})
        )
        print(f"{'phase':<11} {'signal':<8} {'exit':<6} {'seconds from the signal to the end: min / median / max'}")
        for phase in ("simulation", "writing", "plotting", "sweep"):
            for signum in (signal.SIGINT, signal.SIGTERM):
                times, codes = [], set()
                for _ in range(args.repeats):
                    process = start(phase, tmp, run_dir, spec)
                    sent = time.perf_counter()
                    process.send_signal(signum)
                    codes.add(process.wait(timeout=60))
                    times.append(time.perf_counter() - sent)
                    if process.stderr:
                        process.stderr.close()
                print(
                    f"{phase:<11} {signum.name:<8} {','.join(map(str, sorted(codes))):<6} "
                    f"{min(times):.3f} / {statistics.median(times):.3f} / {max(times):.3f}",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
