"""Fingerprints of every shipped config's run, for the exact regression test (tests/test_exact.py).

    cd benchmarks && MLFLC_FASTMATH=0 python record_exact.py ../tests/data/exact_runs.json \
        gait.switching=step_start gait.transition=jump

Runs each config of ``configs/paper/`` and ``configs/varying_speed.yaml`` with the given
overrides (tests/test_exact.py's ``LEGACY`` rules, as above) and writes, per config, its status,
touchdown times and the SHA-256 of every stored series, step column and metric (the timing
metrics excepted). Without fast-math the compiled code rounds as IEEE arithmetic says, and it
calls no library function whose rounding depends on the CPU (paper-notes E23), so the
fingerprints are the same on every x86-64 machine.
"""

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from mlflc import simulate
from mlflc.config import load_config
from mlflc.metrics import TIMING_METRICS
from mlflc.schema import SERIES, STABILITY, STEPS
from shipped import CONFIGS, ROOT


def fingerprint(values) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(values, dtype=float)).tobytes()).hexdigest()


def record(overrides=()) -> dict:
    out = {}
    for path in CONFIGS:
        result = simulate(load_config(path, list(overrides)))
        entry = {"status": result.status, "touchdowns": [float(t) for t in result.steps["time"]]}
        for name in ("time", *SERIES):
            entry[name] = fingerprint(getattr(result, name))
        for name in STABILITY:
            entry[f"stability.{name}"] = fingerprint(result.stability[name])
        for name in STEPS:
            entry[f"steps.{name}"] = fingerprint(result.steps[name])
        for name, value in result.metrics.items():
            if name not in TIMING_METRICS:
                entry[f"metrics.{name}"] = fingerprint(value)
        out[path.relative_to(ROOT).as_posix()] = entry
    return out


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(json.dumps(record(sys.argv[2:]), indent=1) + "\n")
