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
        ("ensemble.vary={controller.actuation: {std: 1}}", "ensemble.vary.controller.actuation: not a number"),
        ("ensemble.vary={robot.m2: {std: -1}}", "ensemble.vary.robot.m2.std: must be >= 0"),
        (
            'ensemble.vary={"simulation.initial_offset_deg[0]": {relative_std: 0.1}}',
            "ensemble.vary.simulation.initial_offset_deg[0]: a relative_std spread is relative to the nominal value",
        ),
        ("ensemble.vary={robot.m9: {std: 1}}", "ensemble.vary.robot.m9: no such key"),
        ("ensemble.vary={robot.m2: {std: 1, uniform: [1, 2]}}", "give exactly one of std"),
        ("ensemble.vary={robot.m2: {uniform: [3, 2]}}", "ensemble.vary.robot.m2.uniform: the lower bound"),
        # Every draw negative: validation refuses them all, and nothing runs.
        ("ensemble.vary={robot.m2: {relative: [-3, -2]}}", "robot.m2: must be > 0 (ensemble.vary: all 1000 draws"),
    ],
)
def test_bad_expectations_and_ensembles_exit_2(tmp_path, bad, message):
    result = invoke("run", FIG09, "ensemble.members=3", bad, "--out", tmp_path / "runs")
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


VARIED = (
    '{robot.m2: {relative_std: 0.2}, "controller.gains[0]": {uniform: [1000, 2000]},'
    " robot.sensors.seed: {uniform: [0, 50]}}"
)


def test_drawn_values_repeat_with_the_seed_are_stored_and_are_what_each_member_ran(tmp_path):
    experiment = load_config(FIG09, ["simulation.duration=0.3", "ensemble.members=4", f"ensemble.vary={VARIED}"])
    draws = ensemble.member_draws(experiment)
    again = ensemble.member_draws(experiment)
    other = ensemble.member_draws(
        experiment.model_copy(update={"ensemble": experiment.ensemble.model_copy(update={"seed": 1})})
    )
    assert list(draws) == ["robot.m2", "controller.gains[0]", "robot.sensors.seed"]
    for key in draws:
        np.testing.assert_array_equal(draws[key], again[key])
        assert not np.array_equal(draws[key][1:], other[key][1:])
    assert [draws[key][0] for key in draws] == [49.0, 1500.0, 0.0]  # member 0 is the experiment as written
    assert all(v == round(v) for v in draws["robot.sensors.seed"])  # an integer key draws integers
    # The starts' perturbations come from a stream of their own: the same with or without draws.
    plain = load_config(FIG09, ["simulation.duration=0.3", "ensemble.members=4"])
    for ours, theirs in zip(ensemble.member_offsets(experiment), ensemble.member_offsets(plain)):
        np.testing.assert_array_equal(ours, theirs)

    result = invoke(
        "run", FIG09, "simulation.duration=0.3", "ensemble.members=4", f"ensemble.vary={VARIED}", "--out", tmp_path
    )
    assert result.exit_code == 0, result.output
    (run,) = [path for path in tmp_path.iterdir() if not path.is_symlink()]
    with h5py.File(run / "result.h5") as f:
        keys = list(f["ensemble/varied"])
        stored = np.column_stack([f["ensemble/varied"][key][()] for key in draws])
        performance = f["ensemble/performance_index"][()]
        angles, rates = f["ensemble/initial_offset_deg"][()], f["ensemble/initial_rate_offset_deg_s"][()]
    assert sorted(keys) == sorted(draws)
    np.testing.assert_array_equal(stored, np.column_stack(list(draws.values())))
    # Member 2, run alone with its drawn values given on the command line: the same walk.
    from mlflc import simulate

    member = load_config(
        FIG09,
        [
            "simulation.duration=0.3",
            "simulation.initial_offset_deg=[{:.17g},{:.17g},{:.17g}]".format(*angles[2]),
            "simulation.initial_rate_offset_deg_s=[{:.17g},{:.17g},{:.17g}]".format(*rates[2]),
            f"robot.m2={stored[2, 0]:.17g}",
            f"controller.gains[0]={stored[2, 1]:.17g}",
            f"robot.sensors.seed={int(stored[2, 2])}",
        ],
    )
    assert simulate(member, record=False).metrics["performance_index"] == performance[2]


def test_draws_outside_a_keys_range_are_drawn_again():
    # A standard deviation near the nominal mass: about one draw in ten would be negative.
    experiment = load_config(FIG09, ["ensemble.members=200", "ensemble.vary={robot.m2: {std: 38}}"])
    masses = ensemble.member_draws(experiment)["robot.m2"][1:]
    assert masses.min() > 0
    # Truncation cuts the lower tail only: the mean rises above the nominal 49 kg, and the
    # spread of what is left is that of a normal truncated at 0 (about 33 kg for σ = 38).
    assert 49 < masses.mean() < 49 + 5 * 38 / np.sqrt(199) + 6
    assert 28 < masses.std() < 38


@pytest.mark.parametrize(
    "law, expected_mean, expected_std",
    [
        ("{std: 2}", 49.0, 2.0),
        ("{relative_std: 0.1}", 49.0, 4.9),
        ("{uniform: [40, 60]}", 50.0, 20 / np.sqrt(12)),
        ("{relative: [-0.1, 0.3]}", 49.0 * 1.1, 49.0 * 0.4 / np.sqrt(12)),
        ("{log_std: 0.1}", 49.0 * np.exp(0.005), 49.0 * np.sqrt((np.exp(0.01) - 1) * np.exp(0.01))),
    ],
)
def test_each_law_draws_its_distribution(law, expected_mean, expected_std):
    n = 4000
    experiment = load_config(FIG09, [f"ensemble.members={n + 1}", f"ensemble.vary={{robot.m2: {law}}}"])
    values = ensemble.member_draws(experiment)["robot.m2"][1:]
    # Within five standard errors of the mean, and of the standard deviation (≈ σ/√(2n) for these laws).
    assert abs(values.mean() - expected_mean) < 5 * expected_std / np.sqrt(n)
    assert abs(values.std() - expected_std) < 5 * expected_std / np.sqrt(2 * n) * 1.5
