"""Metrics of runs taken together: each row what the run alone gives, and the gain percentile.

The percentile Lemma 3's histograms give is checked against its definition on the updates
themselves: the histogram expanded into one bin index per update, sorted, and read at the
fraction's rank. Metrics computed for a batch of runs are checked, row by row and bit for bit,
against the same runs' metrics computed one at a time; the batch holds runs that walk and
runs that fall, under differing tolerances.
"""

import math

import numpy as np
import pytest

from conftest import FIG09
from mlflc import lemma3, metrics, simulation
from mlflc.config import load_config
from mlflc.lemma3 import GAIN_BINS, GAIN_LOG_HIGH, GAIN_LOG_LOW


def percentile_of_the_updates(counts: np.ndarray, fraction: float) -> float:
    """The definition: the bin of the update at rank ⌈fraction·N⌉ among the N sorted ones."""
    updates = np.repeat(np.arange(counts.size), counts.astype(int))
    if updates.size == 0:
        return math.nan
    k = int(updates[max(math.ceil(fraction * updates.size) - 1, 0)])
    if k == 0:
        return 10.0**GAIN_LOG_LOW
    if k == GAIN_BINS + 1:
        return math.inf
    return 10.0 ** (GAIN_LOG_LOW + (k - 0.5) * (GAIN_LOG_HIGH - GAIN_LOG_LOW) / GAIN_BINS)


def test_the_needed_gain_percentile_is_the_bin_of_the_update_at_that_rank():
    rng = np.random.default_rng(5)
    for _ in range(400):
        counts = np.zeros((3, GAIN_BINS + 2))
        for row in counts:
            occupied = rng.integers(0, GAIN_BINS + 2, rng.integers(0, 12))
            np.add.at(row, occupied, rng.integers(1, 20, occupied.size))
            if rng.random() < 0.2:  # the under- and overflow bins
                row[[0, -1]] += rng.integers(0, 5, 2)
        fraction = float(rng.choice([0.0, 0.5, 0.95, 1.0, rng.random()]))
        expected = [percentile_of_the_updates(row, fraction) for row in counts]
        np.testing.assert_array_equal(lemma3.gain_percentiles(counts, fraction), expected)


@pytest.mark.end_to_end
def test_the_metrics_of_runs_together_are_those_of_each_run_alone():
    rng = np.random.default_rng(11)
    runs = []
    for k in range(12):
        overrides = [
            "simulation.duration=0.4",
            "simulation.initial_offset_deg=[{:.6f},{:.6f},{:.6f}]".format(*rng.normal(0, 3, 3)),
            "controller.gains=[{:.3f},{:.3f},{:.3f}]".format(*rng.uniform(100, 1500, 3)),
        ]
        if k % 3 == 0:
            overrides.append("metrics.torque_tolerance=[{:.3f},{:.3f},{:.3f}]".format(*rng.uniform(1, 100, 3)))
        if k % 2 == 0:
            overrides.append("robot.motors.torque_limit=[60,60,60]")  # these fall
        experiment = load_config(FIG09, overrides)
        inputs = simulation.kernel_inputs(experiment)
        runs.append((simulation.run_kernel(inputs), experiment, inputs))
    assert {raw["status"] for raw, _, _ in runs} == {"completed", "fell"}
    raws, experiments, inputs = zip(*runs)
    columns = metrics.compute_columns(raws, experiments, [i.gains for i in inputs], [i.plant for i in inputs])
    for row, (raw, experiment, run_inputs) in enumerate(runs):
        alone = metrics.compute(raw, experiment, run_inputs.gains, run_inputs.plant)
        for metric in metrics.METRICS:
            together = columns[metric.name][row]
            assert np.asarray(together, dtype=float).tobytes() == np.asarray(alone[metric.name], dtype=float).tobytes()


def test_a_variant_of_the_controller_alone_takes_the_rest_of_its_inputs_from_its_base():
    base = load_config(FIG09)
    base_inputs = simulation.kernel_inputs(base)
    for overrides in (
        ["controller.gains=[400,300,400]", "controller.actuation=paper"],
        ["robot.m2=20"],
        ["simulation.dt=2e-4", "simulation.control_period=1e-3"],
    ):
        variant = load_config(FIG09, overrides)
        # ``load_config`` validates afresh: make the untouched sections the base's own objects,
        # as a derived variant has them.
        shared = {s: getattr(base, s) for s in simulation.PLANT_SECTIONS if getattr(variant, s) == getattr(base, s)}
        variant = variant.model_copy(update=shared)
        alone = simulation.kernel_inputs(variant)
        from_base = simulation.kernel_inputs(variant, (base, base_inputs))
        for name in ("plant", "scaling", "gains", "table", "schedule", "y0"):
            np.testing.assert_array_equal(getattr(from_base, name), getattr(alone, name), err_msg=name)
        assert from_base.options == alone.options and from_base.omega == alone.omega
        for ours, theirs in zip(from_base.disturbances, alone.disturbances):
            np.testing.assert_array_equal(ours, theirs)
