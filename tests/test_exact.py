"""Exact regression of the shipped configs, built without fast-math, on this CPU and two emulated ones.

``tests/data/exact_runs.json`` holds, for every shipped config, the status, the touchdown
times and a SHA-256 of every stored series, step column and metric, as
``benchmarks/record_exact.py`` records them with ``MLFLC_FASTMATH=0``. Everything that decides
a walk is then computed from correctly rounded operations alone (paper-notes E23: mlflc's own
sin, cos, exp and log, no BLAS sums), so the fingerprints are the same on every x86-64 CPU:
this test records them here and under two emulated CPUs, and compares each with the file. A
change that keeps these fingerprints has not changed a single bit of what the shipped
experiments compute; a change that means to change the arithmetic records them again, and
says so. The runs use the speed-change rules of the build they were recorded from
(``LEGACY``): the varying-speed configs then take exactly the touchdowns they took before the
transition step existed.

Each recording runs in a subprocess, all at once (each compiles the kernel without the
on-disk cache, about a minute); with fast-math on, rounding depends on the CPU and on how LLVM
arranges the code, and the statistical checks of ``tests/test_statistics.py`` take over.
"""

import json
import os
import platform
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

RECORDED = ROOT / "tests" / "data" / "exact_runs.json"


#: The speed-change rules these fingerprints were recorded under, before the transition step
#: and the nearest-touchdown rule existed (E17): with them, the new code paths are not taken.
LEGACY = ["gait.switching=step_start", "gait.transition=jump"]


try:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
except ImportError:  # NumPy 1
    from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__

#: NumPy's SIMD dispatch, all of it off: its baseline code everywhere.
NUMPY_BASELINE = " ".join(__cpu_dispatch__)

#: The CPUs the recording runs on: this one, and (on x86-64) two emulated by the libraries' own
#: switches: LLVM's target (``NUMBA_CPU_NAME``), NumPy's SIMD dispatch, glibc's choice of function
#: variants (``glibc.cpu.hwcaps``) and OpenBLAS's kernels. An emulated CPU has no feature this one
#: lacks (code for it would not run here), so the AVX one only where this CPU has AVX.
CPUS: dict[str, dict[str, str]] = {"this machine": {}}
if platform.machine() in ("x86_64", "AMD64"):
    CPUS["x86-64 baseline (SSE2)"] = {
        "NUMBA_CPU_NAME": "generic",
        "NPY_DISABLE_CPU_FEATURES": NUMPY_BASELINE,
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX2,-FMA,-FMA4,-AVX",
        "OPENBLAS_CORETYPE": "Prescott",
    }
    if __cpu_features__.get("AVX"):
        CPUS["AVX without FMA (Sandy Bridge)"] = {
            "NUMBA_CPU_NAME": "sandybridge",
            "NPY_DISABLE_CPU_FEATURES": NUMPY_BASELINE,
            "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX2,-FMA,-FMA4",
            "OPENBLAS_CORETYPE": "Sandybridge",
        }


@pytest.fixture(scope="module")
def fingerprints(tmp_path_factory):
    """The recording on each of :data:`CPUS`, made by concurrent subprocesses."""
    folder = tmp_path_factory.mktemp("exact")
    script = str(ROOT / "benchmarks" / "record_exact.py")
    processes = {}
    for number, (cpu, variables) in enumerate(CPUS.items()):
        out = folder / f"runs-{number}.json"
        env = {**os.environ, "MLFLC_FASTMATH": "0", **variables}
        processes[cpu] = (out, subprocess.Popen([sys.executable, script, str(out), *LEGACY], env=env))
    for process in (process for _, process in processes.values()):
        process.wait()
    failed = [cpu for cpu, (_, process) in processes.items() if process.returncode != 0]
    assert not failed, f"the recording failed on {failed}"
    return {cpu: json.loads(out.read_text()) for cpu, (out, _) in processes.items()}


@pytest.mark.parametrize("cpu", list(CPUS))
@pytest.mark.parametrize("config", sorted(json.loads(RECORDED.read_text())))
def test_shipped_config_is_bit_identical_to_the_recorded_build(fingerprints, config, cpu):
    recorded = json.loads(RECORDED.read_text())[config]
    got = fingerprints[cpu][config]
    assert got["touchdowns"] == recorded["touchdowns"]
    changed = [key for key in recorded if got.get(key) != recorded[key]]
    assert not changed, f"{config} on {cpu}: changed {changed}"
