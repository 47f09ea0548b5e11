"""``mlflc robustness``: MFPT on rough ground, from long walks and the metastable chain.

The estimators themselves are tested against closed forms and synthetic chains in
``tests/test_mfpt.py``; here, the command: what it walks, what it stores, what it refuses.
"""

import json

import numpy as np
import pytest
import xarray as xr

from conftest import FIG09, VARYING, invoke
from mlflc.config import load_config
from mlflc.ensemble import member_offsets, member_variants
from mlflc.robustness.walks import budget_duration

pytestmark = pytest.mark.end_to_end  # simulates whole walks


@pytest.mark.parametrize("config, steps", [(FIG09, 37), (VARYING, 25), (VARYING, 3)])
def test_the_budget_is_half_a_step_past_the_last_planned_touchdown(config, steps):
    experiment = load_config(config)
    duration = budget_duration(experiment, steps)
    # The reference's touchdown times: each segment's steps, the last one going on.
    times, t = [], 0.0
    schedule = experiment.gait.schedule
    while len(times) < steps + 1:
        period = [s.T_m for s in schedule if s.start <= t + 1e-12][-1]
        t += period
        times.append(t)
    assert times[steps - 1] < duration < times[steps]
    assert duration - times[steps - 1] == pytest.approx(0.5 * (times[steps] - times[steps - 1]))


def test_robustness_writes_a_netcdf_file_and_its_figure(tmp_path):
    out = tmp_path / "rb"
    result = invoke(
        "robustness", FIG09, "--terrain-std", "0,0.04", "--members", "6", "--steps", "30", "--workers", "1",
        "--out", out, "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    output = json.loads(result.stdout)
    (report,) = output["designs"]
    path = report["file"]
    assert (out / path.split("/")[-1]).exists() and path.endswith(".nc")
    assert (
        output["figure"] == path[: -len(".nc")] + ".png"
        and (out / output["figure"].split("/")[-1]).stat().st_size > 1000
    )
    ds = xr.open_dataset(path)
    assert ds.attrs["kind"] == "mlflc-robustness"
    assert list(ds["terrain_std"].values) == [0.0, 0.04] and ds["steps"].shape == (2, 6)
    for i, point in enumerate(report["points"]):
        assert point["falls"] == int(ds["fell"][i].sum())
    # On flat ground the Fig. 9 design walks the whole budget every time: a lower bound only,
    # that of no fall in the steps made (the one-sided Clopper-Pearson bound).
    flat = report["points"][0]
    assert flat["falls"] == 0 and not flat["long_walks"]["bounded"] and flat["long_walks"]["value"] is None
    assert np.all(ds["steps"][0].values == 30)  # the budget
    made = int(ds["steps"][0].sum())
    p_high = 1 - 0.05 ** (1 / made)
    assert flat["long_walks"]["low"] == pytest.approx((1 - p_high) / p_high, rel=1e-9)
    # On 4 cm terrain (an MFPT of about 13 steps) walks fail: the estimate is bounded, and each
    # walk is on a terrain of its own.
    rough = report["points"][1]
    assert rough["falls"] > 0 and rough["long_walks"]["bounded"]
    assert rough["long_walks"]["low"] <= rough["long_walks"]["value"] <= rough["long_walks"]["high"]
    assert len(set(ds["steps"][1].values.tolist())) > 1
    # What the long-walk estimate is: steps completed over failures.
    steps_made, failed = ds["steps"][1].values, ds["fell"][1].values
    assert rough["long_walks"]["value"] == pytest.approx(steps_made.sum() / failed.sum())


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--terrain-std", "-0.01"], "--terrain-std: every size must be a finite number >= 0 m"),
        (["--terrain-std", "0.02,0.01"], "in increasing order"),
        (["--terrain-std", "a"], "expected numbers in m"),
        (["ground.heights=[0.0]"], "ground.heights"),
        (["ground.terrain_std=-1"], "ground.terrain_std"),
    ],
)
def test_bad_input_is_refused_with_exit_2_and_nothing_written(args, expected, tmp_path):
    out = tmp_path / "rb"
    result = invoke("robustness", FIG09, *args, "--out", out, "--steps", "4", "--members", "2")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and expected in result.stderr, result.stderr
    assert not out.exists() or not any(out.iterdir())


def test_a_spread_is_refused_when_the_file_gives_heights(tmp_path):
    config = tmp_path / "stairs.yaml"
    config.write_text(FIG09.read_text() + "\nground: {heights: [" + ", ".join(["0.01"] * 40) + "]}\n")
    result = invoke("robustness", config, "--out", tmp_path / "rb")
    assert result.exit_code == 2, result.output
    assert "ground.heights: the terrain is drawn here" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not np.any([p.suffix == ".nc" for p in tmp_path.rglob("*")])


@pytest.mark.parametrize("crossing", [0.0137, 0.21, 0.4999])
def test_the_margin_bisection_brackets_where_walking_stops(crossing, monkeypatch):
    from mlflc.robustness import margins

    errors = []

    def fraction(experiment, executor=None):
        error = max((v.relative[1] for v in experiment.ensemble.vary.values()), default=0.0)
        errors.append(error)
        return 1.0 if error <= crossing else 0.5

    monkeypatch.setattr(margins, "walk_fraction", fraction)
    (found,) = margins.parameter_margins(load_config(FIG09), ["robot.m2"], members=2, tolerance=0.001)
    assert found.holds <= crossing < found.fails and found.fails - found.holds <= 0.001
    assert [e for e, _ in found.probes] == errors and len(errors) <= 12


def test_margins_are_stored_with_every_probe(tmp_path):
    out = tmp_path / "rb"
    result = invoke(
        "robustness", FIG09, "--margins", "robot.l1", "--members", "6", "--workers", "1", "--out", out, "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    output = json.loads(result.stdout)
    (report,) = output["designs"]
    assert report["points"] == [] and output["figure"] is None
    (margin,) = report["margins"]
    ds = xr.open_dataset(report["file"])
    probes = dict(zip(ds["probe_error"][0].values, ds["probe_walked"][0].values))
    # What the file says holds and fails is what its ensembles measured.
    assert probes[margin["holds"]] >= 0.9
    if margin["fails"] is not None:
        assert probes[margin["fails"]] < 0.9 and margin["fails"] - margin["holds"] <= 0.01 + 1e-12
    assert float(ds["margin_holds"][0]) == margin["holds"]


@pytest.mark.parametrize(
    "key, expected",
    [
        ("gait.switching", "ensemble.vary.gait.switching: not a number"),
        ("simulation.initial_offset_deg[0]", "relative to the nominal value, which is 0"),
        ("robot.m9", "robot.m9"),
    ],
)
def test_a_margin_of_a_key_that_cannot_vary_is_refused(key, expected, tmp_path):
    result = invoke("robustness", FIG09, "--margins", key, "--out", tmp_path / "rb")
    assert result.exit_code == 2, result.output
    assert str(FIG09) in result.stderr and expected in result.stderr, result.stderr
    assert not (tmp_path / "rb").exists() or not any((tmp_path / "rb").iterdir())


def test_several_designs_get_a_file_each_and_one_figure(tmp_path):
    from mlflc.plots.mfpt import mfpt_figure

    out = tmp_path / "rb"
    result = invoke(
        "robustness", FIG09, VARYING, "--terrain-std", "0.01,0.02", "--members", "3", "--steps", "6",
        "--workers", "1", "--out", out, "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    output = json.loads(result.stdout)
    files = [d["file"] for d in output["designs"]]
    assert [xr.open_dataset(f).attrs["name"] for f in files] == ["fig09_small_error", "varying_speed"]
    assert output["figure"].split("/")[-1].startswith("robustness-")
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [*(f.split("/")[-1] for f in files), output["figure"].split("/")[-1]]
    )
    # The figure draws each design's estimates where the files have them.
    fig = mfpt_figure([xr.open_dataset(f) for f in files])
    for k, f in enumerate(files):
        ds = xr.open_dataset(f)
        for name in ("long_walks", "chain"):
            bounded = ds[f"bounded_{name}"].values.astype(bool)
            drawn = [line for line in fig.axes[0].lines if line.get_gid() == f"bound-{k}-{name}"]
            expected = ds[f"mfpt_{name}_low"].values[~bounded]
            if expected.size:
                np.testing.assert_allclose(drawn[0].get_ydata(), expected)
            else:
                assert not drawn
    # mlflc plot draws the files the same way.
    plotted = invoke("plot", *files, "--out", tmp_path / "figures")
    assert plotted.exit_code == 0, plotted.output
    assert (tmp_path / "figures" / "mfpt.png").stat().st_size > 1000


def random_pushes_experiment(*overrides: str, **pushes):
    from mlflc.config import experiment_from_data

    experiment = load_config(FIG09, ["simulation.record_every=1", *overrides])
    data = experiment.as_written()
    data["disturbances"] = [{"type": "random_pushes", **pushes}]
    return experiment_from_data(data, "random pushes", "random_pushes")


def test_random_pushes_are_the_pushes_they_draw():
    # The kernel finds the acting random push by bisection; the same pushes given one by one
    # take the loop over every push: the walks are the same to the bit.
    from mlflc import simulate
    from mlflc.config import experiment_from_data
    from mlflc.simulation import random_pushes

    train = random_pushes_experiment("simulation.duration=4", impulse_std=150.0, interval=0.7, duration=0.1, seed=3)
    rows = random_pushes(train.disturbances[0], 4.0)
    data = train.as_written()
    data["disturbances"] = [{"type": "push", "start": r[0], "duration": r[1], "force": r[2]} for r in rows.tolist()]
    explicit = experiment_from_data(data, "pushes", "pushes")
    ours, theirs = simulate(train), simulate(explicit)
    for name in ("q", "qd", "torque"):
        np.testing.assert_array_equal(ours.series[name], theirs.series[name], err_msg=name)
    assert not np.array_equal(
        ours.series["q"],
        simulate(load_config(FIG09, ["simulation.duration=4", "simulation.record_every=1"])).series["q"],
    )


def test_random_pushes_come_one_in_each_interval_with_their_spread():
    from mlflc.simulation import random_pushes

    experiment = random_pushes_experiment(impulse_std=20.0, interval=0.4, duration=0.1, seed=5)
    rows = random_pushes(experiment.disturbances[0], 2000.0)
    slot = np.floor(rows[:, 0] / 0.4)
    np.testing.assert_array_equal(slot, np.arange(len(rows)))
    assert np.all(rows[:, 0] + rows[:, 1] <= 0.4 * (slot + 1) + 1e-12)
    impulses = rows[:, 2] * rows[:, 1]
    assert len(rows) == 5000 and abs(np.std(impulses) / 20.0 - 1) < 0.05 and abs(np.mean(impulses)) < 1.0
    np.testing.assert_array_equal(rows, random_pushes(experiment.disturbances[0], 2000.0))
    members = random_pushes_experiment("ensemble.members=3", impulse_std=20.0, seed=5)
    seeds = [dict(v.changes)["disturbances[0].seed"] for v in member_variants(members, *member_offsets(members))]
    assert seeds == [6, 7]


def test_robustness_over_push_sizes(tmp_path):
    out = tmp_path / "rb"
    result = invoke(
        "robustness", FIG09, "--push", "0,600", "--members", "6", "--steps", "20", "--workers", "1",
        "--out", out, "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    (report,) = json.loads(result.stdout)["designs"]
    ds = xr.open_dataset(report["file"])
    assert ds.attrs["axis"] == "push_impulse_std" and ds["push_impulse_std"].attrs["units"] == "N*s"
    still, pushed = report["points"]
    assert still["falls"] == 0 and not still["long_walks"]["bounded"]
    # Pushes of 600 N*s spread: the design survives about 250 N*s (docs/stability.md).
    assert pushed["falls"] == 6 and pushed["long_walks"]["bounded"]


@pytest.mark.parametrize(
    "disturbances, expected",
    [
        ([{"type": "random_pushes", "impulse_std": 10, "interval": 0.1, "duration": 0.1}], "disturbances[0].duration"),
        ([{"type": "random_pushes", "impulse_std": -1}], "disturbances[0].impulse_std"),
        (
            [{"type": "random_pushes", "impulse_std": 1}, {"type": "random_pushes", "impulse_std": 2}],
            "one random_pushes",
        ),
    ],
)
def test_bad_random_pushes_are_refused(disturbances, expected, tmp_path):
    config = tmp_path / "pushed.yaml"
    config.write_text(FIG09.read_text() + "\ndisturbances: " + json.dumps(disturbances) + "\n")
    result = invoke("validate", config)
    assert result.exit_code == 2 and expected in result.stderr, result.stderr


def test_terrain_and_pushes_at_once_are_refused(tmp_path):
    result = invoke("robustness", FIG09, "--terrain-std", "0.01", "--push", "10", "--out", tmp_path / "rb")
    assert result.exit_code == 2 and "give --terrain-std or --push, not both" in result.stderr
