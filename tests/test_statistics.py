"""The shipped configs with this build against the first version, over 16 perturbed starts each.

With fast-math the rounding, and so a single trajectory, depends on how LLVM arranges the code
(E14); what must not change is the distribution. ``tests/data/first_version_ensembles.json``
holds every metric of 16 starts per config perturbed by up to 1e-6° (``benchmarks/
record_ensembles.py``), from the first version of mlflc. Here the same starts run with this
build, with the first version's rules for speed changes: the fraction that walks must agree
(95 % Wilson intervals overlap), and each metric's median over the members must lie within the
larger of the two ensembles' ranges.
"""

import json
import math

import numpy as np
import pytest

from conftest import ROOT

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

RECORDED = json.loads((ROOT / "tests" / "data" / "first_version_ensembles.json").read_text())


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial fraction."""
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


#: The speed-change rules of the first version (E17), so that like is compared with like.
LEGACY = ["gait.switching=step_start", "gait.transition=jump"]


@pytest.fixture(scope="module")
def ensembles():
    from record_ensembles import record

    return {config: record(ROOT / config, LEGACY) for config in RECORDED["configs"]}


def columns(rows, metric):
    values = np.array([np.atleast_1d(np.asarray(r[metric], dtype=float)) for r in rows])
    return values.reshape(len(rows), -1)


@pytest.mark.parametrize("config", sorted(RECORDED["configs"]))
def test_the_distribution_of_each_metric_is_unchanged(ensembles, config):
    before, now = RECORDED["configs"][config], ensembles[config]
    walked_before = sum(r["status"] == "completed" for r in before)
    walked_now = sum(r["status"] == "completed" for r in now)
    low_b, high_b = wilson(walked_before, len(before))
    low_n, high_n = wilson(walked_now, len(now))
    assert low_n <= high_b and low_b <= high_n, f"walked {walked_now}/{len(now)}, before {walked_before}/{len(before)}"
    checked = 0
    for metric in before[0]:
        if metric == "status":
            continue
        old, new = columns(before, metric), columns(now, metric)
        for c in range(old.shape[1]):
            a, b = old[:, c][np.isfinite(old[:, c])], new[:, c][np.isfinite(new[:, c])]
            if len(a) < len(old) / 2 or len(b) < len(new) / 2:
                continue  # e.g. a rise time where the start is on the reference: not defined (E7)
            spread = max(np.ptp(a), np.ptp(b))
            assert abs(np.median(b) - np.median(a)) <= spread + 1e-12 * max(1.0, abs(np.median(a))), (
                f"{metric}[{c}]: median {np.median(b):.6g}, before {np.median(a):.6g}, spread {spread:.3g}"
            )
            checked += 1
    assert checked >= 14  # every metric but the rise times of walks that start on the reference
