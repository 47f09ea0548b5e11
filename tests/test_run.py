"""The run object: what simulate() returns, what Run.load reads back, what the figures draw."""

from __future__ import annotations

import numpy as np
import pytest

import mlflc
from conftest import FIG09
from mlflc import plots, schema
from mlflc.config import load_config
from mlflc.ensemble import run_simulation_into
from mlflc.run import Run
from mlflc.storage import utc_now

pytestmark = pytest.mark.end_to_end  # simulates whole walks


@pytest.fixture(scope="module")
def made():
    """A 1.2 s Fig. 9 walk (two touchdowns), made in this process and never written."""
    return mlflc.simulate(load_config(FIG09, ["simulation.duration=1.2", "expect=[]"]))


def assert_same_run(a: Run, b: Run) -> None:
    assert a.status == b.status
    assert a.experiment.sha256() == b.experiment.sha256()
    for part in ("series", "steps", "design", "stability"):
        left, right = getattr(a, part), getattr(b, part)
        assert set(left) == set(right), part
        for name in left:
            np.testing.assert_array_equal(left[name], right[name], err_msg=f"{part}.{name}")
    assert set(a.metrics) == set(b.metrics)
    for name, value in a.metrics.items():
        np.testing.assert_array_equal(np.asarray(value), np.asarray(b.metrics[name]), err_msg=name)


def test_simulate_returns_the_run_object_with_every_registered_variable(made):
    assert isinstance(made, Run) and made.source is None and made.run_dir is None
    assert set(made.series) == {"time", *schema.SERIES}
    assert set(made.stability) == set(schema.STABILITY) and set(made.steps) == set(schema.STEPS)
    assert made.q is made.series["q"] and made.time is made.series["time"]
    with pytest.raises(AttributeError, match="no attribute or series 'not_a_series'"):
        _ = made.not_a_series
    assert made.label == made.name == "fig09_small_error"


def test_a_saved_run_loads_back_equal(made, tmp_path):
    run_dir = made.save(tmp_path)
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "meta.json", "result.h5"]
    loaded = Run.load(run_dir)
    assert loaded.source == run_dir / "result.h5" and loaded.run_dir == run_dir
    assert_same_run(made, loaded)
    # ... and the same as what `mlflc run` writes for the same experiment.
    written = Run.load(run_simulation_into(tmp_path / "cli", made.experiment, ["test"], utc_now())[0])
    for name in ("time", *schema.SERIES):
        np.testing.assert_array_equal(written.series[name], made.series[name], err_msg=name)


def test_saving_never_replaces_an_earlier_run(made, tmp_path):
    first, second = made.save(tmp_path), made.save(tmp_path)
    assert first != second and first.exists() and second.exists()


def test_a_run_without_its_series_is_not_saved(tmp_path):
    unrecorded = mlflc.simulate(load_config(FIG09, ["simulation.duration=0.3", "expect=[]"]), record=False)
    with pytest.raises(ValueError, match="only a run with all its stored series"):
        unrecorded.save(tmp_path)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", plots.RUN_KINDS)
def test_every_kind_is_drawn_from_a_run_never_written(made, kind, tmp_path):
    figure = plots.draw(kind, [made])
    assert figure.axes, kind
    assert not list(tmp_path.iterdir())


def test_compare_draws_runs_never_written(made):
    other = mlflc.simulate(load_config(FIG09, ["simulation.duration=0.6", "expect=[]"]))
    assert plots.draw("compare", [made, other]).axes


def test_a_run_only_in_memory_has_no_folder_for_figures(made):
    with pytest.raises(ValueError, match="only in memory"):
        plots.output_dir(made, None, 1)
