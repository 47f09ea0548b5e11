"""The variants engine: variants derived by validating what they change, run here or on workers.

A derived variant is checked against the experiment validated whole from the same data (the
reference), and a variant's run against ``simulate`` of that experiment: same build, same
inputs, same CPU, so exactly equal. The engine's batches on a pool of two processes give what
they give in this process.
"""

import copy

import numpy as np
import pytest

from conftest import FIG09
from mlflc import simulate
from mlflc.batch import make_executor
from mlflc.batch.variants import Variant, VariantRunner, apply_changes, run_batch, run_variants
from mlflc.config import ConfigError, derive_experiment, experiment_from_data, load_config
from mlflc.metrics import METRICS
from mlflc.status import RunStatus

CHANGES = [
    (("controller.gains", [400.0, 300.0, 400.0]),),
    (("controller.poles", ["-1", "-6+5j", "-6-5j", "6+5j", "6-5j"]),),
    (("simulation.initial_offset_deg", [0.5, -0.25, 0.0]), ("robot.sensors.seed", 7)),
    (("robot.motors.torque_limit", 250.0), ("robot.motors.time_constant", 0.01)),
    (("disturbances", [{"type": "push", "start": 0.1, "duration": 0.05, "force": 80.0}]),),
    (("gait.schedule", [{"from": 0.0, "theta_m_deg": 30.0, "T_m": 0.5}]),),
]


@pytest.fixture(scope="module")
def base():
    return load_config(FIG09, ["simulation.duration=0.3"])


@pytest.mark.parametrize("changes", CHANGES, ids=lambda c: c[0][0])
def test_a_derived_variant_is_the_experiment_validated_whole(base, changes):
    data = base.to_dict()
    apply_changes(data, changes, "test")
    derived = derive_experiment(base, base.to_dict(), data, "test")
    whole = experiment_from_data(copy.deepcopy(data), "test", base.name)
    assert derived.to_dict() == whole.to_dict() and derived.sha256() == whole.sha256()
    touched = {key.split(".")[0] for key, _ in changes}
    for section in ("robot", "gait", "controller", "simulation", "metrics"):
        if section not in touched:  # what the changes leave is the base's own object, not validated again
            assert getattr(derived, section) is getattr(base, section)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ((("controller.gains", [1.0, 2.0]),), "controller.gains: must have 3 items"),
        ((("simulation.control_period", 2.5e-4),), "must be a whole multiple of dt"),
        # The experiment's own check across sections: the step is shorter than a control period.
        ((("simulation.control_period", 0.6), ("simulation.dt", 1e-3)), "gait.schedule[0].T_m"),
        ((("controller.nonsense", 1),), "controller.nonsense"),
    ],
)
def test_a_variant_validation_refuses_is_refused_as_whole_validation_refuses_it(base, changes, message):
    data = base.to_dict()
    apply_changes(data, changes, "row 3")
    with pytest.raises(ConfigError) as whole:
        experiment_from_data(copy.deepcopy(data), "row 3", base.name)
    with pytest.raises(ConfigError) as derived:
        derive_experiment(base, base.to_dict(), data, "row 3")
    assert message in str(whole.value) and message in str(derived.value)


def test_unchanged_data_is_the_base_itself(base):
    assert derive_experiment(base, base.to_dict(), base.to_dict(), "test") is base


def test_a_variants_result_is_that_of_simulate_on_its_experiment(base):
    variants = [Variant(changes) for changes in CHANGES]
    out = run_variants(base, variants, source="test")
    for row, changes in enumerate(CHANGES):
        data = base.to_dict()
        apply_changes(data, changes, "test")
        run = simulate(experiment_from_data(data, "test", base.name), record=False)
        assert RunStatus(int(out["status"][row])).label == run.status, changes
        for metric in METRICS:
            if metric.name in ("wall_time", "steps_per_second"):
                continue  # the clock's, not the run's
            np.testing.assert_array_equal(out["columns"][metric.name][row], run.metrics[metric.name], metric.name)
        poles = np.array(run.experiment.controller.poles, dtype=complex)
        np.testing.assert_array_equal(out["columns"]["poles_re"][row], poles.real)


def test_a_variant_that_validation_refuses_is_recorded_invalid_and_the_others_run(base):
    bad = Variant((("controller.gains", [1.0, 2.0]),), label="row 1 (two gains)")
    out = run_variants(base, [Variant(), bad, Variant()])
    assert [RunStatus(int(s)) for s in out["status"]] == [RunStatus.COMPLETED, RunStatus.INVALID, RunStatus.COMPLETED]
    assert out["message"][1].startswith("row 1 (two gains): controller.gains")
    assert np.isnan(out["columns"]["performance_index"][1]) and np.isfinite(out["columns"]["performance_index"][2])


def test_a_variant_from_its_own_start_stops_after_its_exchanges(base):
    from mlflc.simulation import kernel_inputs

    y0 = tuple(float(v) for v in kernel_inputs(base).y0)
    nudged = (y0[0] + 0.01, *y0[1:])
    runner = VariantRunner(base, steps=True, metrics=False)
    runner.submit(
        [(0, Variant(exchanges=3)), (1, Variant(start=y0, exchanges=3)), (2, Variant(start=nudged, exchanges=3))]
    )
    out = {
        int(r["rows"][k]): (r["status"][k], r["steps"][k], r["columns"])
        for r in runner.results()
        for k in range(len(r["rows"]))
    }
    status, steps, columns = out[0]
    # Three exchanges, though the experiment's 0.3 s would end a walk of 0.5 s steps before its first.
    assert status == RunStatus.COMPLETED and len(steps["time"]) == 3 and steps["time"][-1] > 1.0
    assert np.isnan(columns["performance_index"]).all()  # metrics were not asked for
    # The experiment's own start, given, is the walk from it; another start is another walk.
    np.testing.assert_array_equal(out[1][1]["state_after"], steps["state_after"])
    assert not np.array_equal(out[2][1]["state_after"], steps["state_after"])


@pytest.mark.end_to_end  # starts worker processes
def test_variants_on_two_worker_processes_give_what_they_give_here(base):
    variants = [Variant(changes) for changes in CHANGES] * 3
    here = run_variants(base, variants)
    executor = make_executor(2)
    try:
        there = run_variants(base, variants, executor)
    finally:
        executor.close(cancel=True)
    np.testing.assert_array_equal(here["status"], there["status"])
    assert here["message"] == there["message"]
    for name, values in here["columns"].items():
        if name not in ("wall_time", "steps_per_second"):
            np.testing.assert_array_equal(values, there["columns"][name], name)


def test_a_batch_is_run_from_the_work_the_runner_sends(base):
    runner = VariantRunner(base, source="test")
    out = run_batch(runner.work, [(5, Variant()), (9, Variant(CHANGES[0]))])
    assert out["rows"].tolist() == [5, 9] and out["status"].tolist() == [RunStatus.COMPLETED] * 2
    assert out["columns"]["rk4_steps"][0] == round(0.3 / 1e-4)


def test_a_stability_walk_that_raises_stops_the_walks_with_its_reason(base, monkeypatch):
    """A walk that raises is a fault of the analysis, not a fall that an estimate could count."""
    from mlflc import simulation
    from mlflc.stability.gait_map import GaitMap

    gait = GaitMap(base)
    assert gait.survives([gait.start], 1).tolist() == [True]

    def explode(inputs, *args, **kwargs):
        raise ValueError("cannot allocate the step buffers")

    monkeypatch.setattr(simulation, "run_kernel", explode)
    with pytest.raises(RuntimeError, match=r"stability walk 0: ValueError: cannot allocate the step buffers"):
        gait.survives([gait.start], 1)


@pytest.mark.parametrize(
    "changes",
    [
        (("robot.m2", 30.0),),
        (("robot.l2", 0.2), ("robot.m2", 60.0)),
        (("robot.l1", 0.9), ("controller.gains", [1, 2, 3])),
    ],
    ids=lambda c: "+".join(k for k, _ in c),
)
def test_a_variant_changes_the_experiment_as_written_so_its_defaults_follow(changes):
    # Fig. 9's file leaves the inertias out: they follow the masses and lengths (E2), in a
    # variant as in the file with the changed values written in it.
    base = load_config(FIG09, ["simulation.duration=0.3"])
    data = base.as_written()
    apply_changes(data, changes, "test")
    derived = derive_experiment(base, base.as_written(), data, "test")
    written = load_config(FIG09, ["simulation.duration=0.3", *(f"{key}={value}" for key, value in changes)])
    assert derived.to_dict() == written.to_dict()
    assert derived.robot.I2 == written.robot.I2 != base.robot.I2 or derived.robot.I1 != base.robot.I1
    out = run_variants(base, [Variant(changes)])
    run = simulate(written, record=False)
    assert out["columns"]["performance_index"][0] == run.metrics["performance_index"]


def test_what_the_file_leaves_to_be_computed_is_left_out_unless_the_experiment_changed(base):
    written, resolved = base.as_written(), base.to_dict()
    # The file leaves the inertias and the legs' centres of mass to the rods of E2.
    left_out = {key for key, value in written["robot"].items() if value is None}
    assert left_out == {"la1", "la3", "I1", "I2", "I3"} and all(resolved["robot"][key] > 0 for key in left_out)
    for data in (written, resolved):
        for key in left_out:
            data["robot"].pop(key)
    assert written == resolved  # everything else, as the experiment resolves it
    heavier = base.model_copy(update={"robot": base.robot.model_copy(update={"m2": 60.0})})
    assert heavier.as_written() == heavier.to_dict()


def test_a_variant_sets_a_list_item_the_file_leaves_to_its_default(base):
    # Fig. 9's file leaves the motors' limits and the sensors out, but its gains are written;
    # a value inside a list the file does not write is there to change all the same.
    out = run_variants(base, [Variant((("metrics.state_weights[2]", 4.0),))])
    run = simulate(
        load_config(FIG09, ["simulation.duration=0.3", "metrics.state_weights=[1, 1, 4, 1, 1, 1]"]), record=False
    )
    assert out["columns"]["performance_index"][0] == run.metrics["performance_index"]
