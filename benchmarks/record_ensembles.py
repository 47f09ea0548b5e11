"""Metrics of every shipped config over 16 starts perturbed by up to 1e-6 deg (tests/test_statistics.py).

    python benchmarks/record_ensembles.py OUT.json

For each config of ``configs/paper/`` and ``configs/varying_speed.yaml``: 16 runs whose
initial offsets are the config's own plus a uniform perturbation of up to ±1e-6° on each
joint (numpy ``default_rng(2026)``, three draws per member, in order), and every metric of
each run (timing metrics excepted). ``tests/data/first_version_ensembles.json`` holds them as
recorded from the first version of mlflc (commit 68b6336, fast-math on): the closed loop is
chaotic at the rounding scale, so a new build is compared with it statistically, not bit for bit.
"""

import json
import sys
from pathlib import Path

import numpy as np

from mlflc import simulate
from mlflc.config import load_config
from mlflc.metrics import TIMING_METRICS
from shipped import CONFIGS, ROOT

MEMBERS, SCALE_DEG, SEED = 16, 1e-6, 2026


def offsets(base, members=MEMBERS, seed=SEED, scale=SCALE_DEG):
    rng = np.random.default_rng(seed)
    return [[float(b + x) for b, x in zip(base, rng.uniform(-scale, scale, 3))] for _ in range(members)]


def record(path: Path, overrides=()) -> list[dict]:
    base = load_config(path, list(overrides)).simulation.initial_offset_deg
    rows = []
    for offset in offsets(base):
        result = simulate(load_config(path, [*overrides, f"simulation.initial_offset_deg={offset}"]), record=False)
        row = {"status": result.status}
        row.update(
            {k: np.asarray(v, dtype=float).tolist() for k, v in result.metrics.items() if k not in TIMING_METRICS}
        )
        rows.append(row)
    return rows


if __name__ == "__main__":
    data = {
        "members": MEMBERS,
        "perturbation_deg": SCALE_DEG,
        "seed": SEED,
        "configs": {p.relative_to(ROOT).as_posix(): record(p) for p in CONFIGS},
    }
    Path(sys.argv[1]).write_text(json.dumps(data, indent=1) + "\n")
