"""Ensembles of perturbed starts and the expectations a CI job puts on them."""

import json
import xml.etree.ElementTree as ElementTree

import h5py
import numpy as np
import pytest

from conftest import FIG09, invoke
from mlflc import ensemble
from mlflc.config import load_config
from mlflc.metrics import METRICS
from mlflc.schema import STATISTICS

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def sixteen(tmp_path_factory):
    out = tmp_path_factory.mktemp("ensemble")
    result = invoke("run", FIG09, "simulation.duration=2", "--members", 16, "--out", out, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_an_ensemble_of_sixteen_stores_every_members_metrics_and_the_summary(sixteen):
    with h5py.File(f"{sixteen['run_dir']}/result.h5") as f:
        group = f["ensemble"]
        assert group["member"].shape == (16,) and group.attrs["members"] == 16
        for metric in METRICS:
            assert group[metric.name].shape == ((16, 3) if metric.is_vector else (16,))
            assert group[metric.name].dims[0][0] == group["member"]
        rms = group["rms_error_deg"][()]
        summary = group["summary/rms_error_deg"][()]
        np.testing.assert_allclose(summary[list(STATISTICS).index("median")], np.median(rms, axis=0))
        np.testing.assert_allclose(summary[list(STATISTICS).index("q75")], np.quantile(rms, 0.75, axis=0))
        np.testing.assert_allclose(summary[list(STATISTICS).index("min")], rms.min(axis=0))
        # Member 0 is the experiment as written: its metrics are the run's, its series the stored ones.
        np.testing.assert_allclose(rms[0], f["metrics/rms_error_deg"][()])
        offsets = group["initial_offset_deg"][()]
        assert np.all(offsets[0] == 0) and np.all(offsets[1:] != 0)
        assert len(set(map(tuple, offsets))) == 16
        assert group.attrs["walked"] == 16
    assert sixteen["ensemble"]["members"] == 16 and sixteen["ensemble"]["walked_fraction"] == 1.0


def test_members_are_the_seeded_perturbations_and_runs_of_their_own(sixteen):
    experiment = load_config(FIG09, ["simulation.duration=2", "ensemble.members=16"])
    angles, _ = ensemble.member_offsets(experiment)
    rng = np.random.default_rng(experiment.ensemble.seed)
    expected = [np.zeros(3)] + [rng.normal(0, 1, 3) * 1e-6 + 0 * rng.normal(0, 1, 3) for _ in range(15)]
    np.testing.assert_allclose(angles, np.array(expected), rtol=0, atol=1e-15)
    # A member rerun on its own as a single run gives the metrics stored for it.
    with h5py.File(f"{sixteen['run_dir']}/result.h5") as f:
        stored = f["ensemble/absolute_index"][5]
    from mlflc import simulate

    offset = [float(v) for v in angles[5]]
    single = simulate(load_config(FIG09, ["simulation.duration=2", f"simulation.initial_offset_deg={offset}"]))
    assert single.metrics["absolute_index"] == stored


def test_a_failing_expectation_exits_5_and_names_it(tmp_path):
    junit = tmp_path / "report.xml"
    result = invoke(
        "run",
        FIG09,
        "simulation.duration=1",
        "--members",
        4,
        "--out",
        tmp_path / "runs",
        "--junit",
        junit,
        'expect=[{status: completed}, {metric: "rms_error_deg[0]", max: 0.01}, {metric: steps, min: 1}]',
    )
    assert result.exit_code == 5, result.output
    assert "expectation failed: rms_error_deg[0] <= 0.01: 0 of 4 members" in result.stderr
    cases = ElementTree.parse(junit).getroot().findall(".//testcase")
    assert [c.get("name") for c in cases] == ["run", "status = completed", "rms_error_deg[0] <= 0.01", "steps >= 1"]
    assert [c.find("failure") is not None for c in cases] == [False, False, True, False]


def test_a_fraction_of_members_may_suffice(tmp_path):
    ok = invoke(
        "run",
        FIG09,
        "simulation.duration=1",
        "--members",
        4,
        "--out",
        tmp_path,
        "expect=[{metric: rms_error_deg, max: 100, fraction: 0.5}]",
    )
    assert ok.exit_code == 0, ok.output


@pytest.mark.parametrize(
    "bad, message",
    [
        ("expect=[{metric: nonsense, max: 1}]", "unknown metric"),
        ("expect=[{metric: steps}]", "give min, max or both"),
        ("expect=[{status: completed, metric: steps, min: 1}]", "either a status or a metric"),
        ("expect=[{status: flying}]", "expect[0].status"),
        ("ensemble.members=0", "ensemble.members: must be >= 1"),
    ],
)
def test_bad_expectations_and_ensembles_exit_2(tmp_path, bad, message):
    result = invoke("run", FIG09, bad, "--out", tmp_path / "runs")
    assert result.exit_code == 2 and message in result.stderr, result.stderr
    assert not (tmp_path / "runs").exists()


def test_the_shipped_paper_configs_meet_their_own_expectations(tmp_path):
    """Each shipped paper config states what it shows as expectations, and shows it."""
    from conftest import PAPER
    from shipped import CONFIGS

    for path in [p for p in CONFIGS if p.parent == PAPER]:
        experiment = load_config(path)
        assert experiment.expect, f"{path.name} has no expectations"
    result = invoke("run", PAPER / "table2_pole_1.0.yaml", PAPER / "fig09_small_error.yaml", "--out", tmp_path)
    assert result.exit_code == 0, result.output
