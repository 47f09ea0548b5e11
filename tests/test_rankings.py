"""Rankings put walks before falls: ``--top``, the sweep summary's best design and the sweep figures.

The sweep is the Fig. 9 design under tightening torque limits, 2 s walks: at 50 and 100 N·m it
falls within the first step, and a walk cut short has a small paper's PI (the integral stops),
so by that index a fall would look best if it were ranked.
"""

import json

import numpy as np
import pytest
import yaml

from conftest import FIG09, invoke
from mlflc import plots
from mlflc import sweep as sweeps
from mlflc.metrics import RANKING_METRIC
from mlflc.status import RunStatus

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

LIMITS = [50, 100, 200, 400, 800, 1600]


@pytest.fixture(scope="module")
def limits_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("limits")
    spec = {
        "name": "limits",
        "base": str(FIG09),
        "overrides": {"simulation.duration": 2.0},
        "grid": {"robot.motors.torque_limit": LIMITS},
    }
    path = folder / "limits.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    result = invoke("sweep-poles", path, "--workers", 1, "--out", folder, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    import h5py

    with h5py.File(folder / "limits.h5", "r") as f:
        columns = {k: f[k][:] for k in ("status", "performance_index", RANKING_METRIC)}
    walked = columns["status"] == RunStatus.COMPLETED
    # The premise: some designs fell, and by the paper's PI they would rank first.
    assert walked.any() and (~walked).any()
    assert columns["performance_index"][~walked].min() < columns["performance_index"][walked].min()
    return folder / "limits.h5", summary, columns, walked


@pytest.mark.parametrize("metric", ["performance_index", RANKING_METRIC])
def test_top_lists_only_walks_best_first(limits_sweep, metric):
    path, _, columns, walked = limits_sweep
    rows = sweeps.top_designs(path, len(LIMITS), metric)
    assert [r["row"] for r in rows] == sorted(np.flatnonzero(walked), key=lambda r: columns[metric][r])
    assert all(r["status"] == "completed" for r in rows)


def test_the_default_ranking_is_the_absolute_index(limits_sweep):
    path, summary, columns, walked = limits_sweep
    result = invoke("sweep-poles", "--top", 2, path, "--json")
    rows = json.loads(result.stdout)
    best = np.flatnonzero(walked)[np.argmin(columns[RANKING_METRIC][walked])]
    assert rows[0]["row"] == best and rows[0]["metric"] == RANKING_METRIC
    assert summary["best"]["row"] == best and summary["best"]["metric"] == RANKING_METRIC


def test_a_line_plot_draws_falls_in_a_strip_not_at_their_values(limits_sweep):
    path, _, columns, walked = limits_sweep
    data = plots.read_sweep(path, "performance_index")
    fig = plots.sweep_figure(data)
    ax = fig.axes[0]
    (line,) = [a for a in ax.get_lines() if a.get_label() == "completed"]
    assert sorted(line.get_ydata()) == sorted(columns["performance_index"][walked])
    (fell,) = [c for c in ax.collections if str(c.get_label()).startswith("fell")]
    # The falls sit at the top of the axes (lower is better), in axes coordinates.
    assert np.asarray(fell.get_offsets())[:, 1].tolist() == pytest.approx([0.97] * int((~walked).sum()))
    assert fell.get_transform() != ax.transData


def test_ranked_rows_put_every_walk_before_anything_else():
    values = np.array([0.1, 5.0, 0.2, np.nan, 3.0])
    walked = np.array([False, True, False, False, True])
    assert sweeps.ranked_rows(values, walked, lower=True).tolist() == [4, 1, 0, 2, 3]
    assert sweeps.ranked_rows(values, walked, lower=False).tolist() == [1, 4, 0, 2, 3]


def test_a_geometric_axis_is_drawn_on_a_log_scale(limits_sweep):
    path, _, _, _ = limits_sweep
    ax = plots.sweep_figure(plots.read_sweep(path)).axes[0]
    assert ax.get_xscale() == "log"  # 50 … 1600 N·m, each about twice the one before
    from mlflc.plots.sweep import is_geometric

    assert not is_geometric(np.linspace(1, 100, 12)) and is_geometric(np.geomspace(1, 100, 12))
