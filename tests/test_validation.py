"""Validation that knows its limits: every bad experiment file, override or sweep spec is refused
with one short message naming the file and the field, exit 2, no traceback, nothing written.

The cases are the findings of an adversarial pass: non-finite and absurd numbers, booleans and
strings taken as numbers, sizes that would allocate or run without bound, YAML parser edge cases
(alias bombs, duplicate keys, FIFOs and devices, huge texts), overrides that changed more than
their own value, and NaN tokens in JSON output.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import FIG09, invoke
from mlflc.config import MAX_MESSAGE_LINES, ConfigError, apply_overrides, load_config
from mlflc.metrics import as_json, json_value

#: A refusal is a few lines; none of them is a screenful.
MAX_LINE_LENGTH = 400


def assert_refused(result, source, expected: str, out: Path | None = None) -> None:
    """Exit 2, one short message on stderr naming ``source`` and saying ``expected``, nothing written."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert 1 <= len(lines) <= MAX_MESSAGE_LINES, result.stderr[:2000]
    assert all(len(line) <= MAX_LINE_LENGTH for line in lines), result.stderr[:2000]
    assert str(source) in lines[0], result.stderr
    assert expected in result.stderr, result.stderr
    if out is not None:
        assert not out.exists()


def refused_file(text: str, tmp_path: Path, expected: str, *overrides: str) -> None:
    """``text`` as an experiment file is refused by ``mlflc run`` (nothing written) and ``mlflc validate``."""
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "runs"
    assert_refused(invoke("run", path, *overrides, "--out", out), path, expected, out)
    assert_refused(invoke("validate", path, *overrides), path, expected)


# ----------------------------------------------------------------------------- 1. finite numbers

NON_FINITE = {
    "gain": ("controller: {gains: [.nan, 1000, 1500]}", "controller.gains[0]: must be a finite number, got nan"),
    "pole": (
        'controller: {poles: [.nan, "-6+5j", "-6-5j", "6+5j", "6-5j"]}',
        "controller.poles[0]: a pole must be finite, got nan",
    ),
    "pole text": (
        'controller: {poles: [-1, "-6+1e400j", "-6-1e400j", "6+5j", "6-5j"]}',
        "controller.poles[1]: a pole must be finite",
    ),
    "offset": ("simulation: {initial_offset_deg: [0, .inf, 0]}", "simulation.initial_offset_deg[1]: must be a finite"),
    "rate offset": (
        "simulation: {initial_rate_offset_deg_s: [0, 0, -.inf]}",
        "simulation.initial_rate_offset_deg_s[2]: must be a finite",
    ),
    "output level": (
        "controller: {output_levels: [-1, -0.6, -0.3, 0, .nan, 0.6, 1]}",
        "controller.output_levels[4]: must be a finite number",
    ),
    "scaling factor": (
        "controller: {poles: null, scaling_factors: [[1, 1, 1, 1, 1, 1], [1, .inf, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0]]}",
        "controller.scaling_factors[1][1]: must be a finite number",
    ),
    "push force": (
        "disturbances: [{type: push, start: 1, duration: 0.1, force: .nan}]",
        "disturbances[0].force: must be a finite number",
    ),
    "torque": (
        "disturbances: [{type: torque_pulse, joint: ankle, start: 1, duration: 0.1, torque: .inf}]",
        "disturbances[0].torque: must be a finite number",
    ),
    "force direction": (
        "disturbances: [{type: touchdown_force, mass_kg: 3, direction: [.nan, 1]}]",
        "disturbances[0].direction[0]: must be a finite number",
    ),
    "mass": ("robot: {m1: .inf}", "robot.m1: must be a finite number, got inf"),
    "state weight": ("metrics: {state_weights: [1, .nan, 1, 1, 1, 1]}", "metrics.state_weights[1]: must be a finite"),
    "torque weight": ("metrics: {torque_weights: [1, 1, .inf]}", "metrics.torque_weights[2]: must be a finite"),
    "negative weight": ("metrics: {torque_weights: [1, -1, 1]}", "metrics.torque_weights[1]: must be >= 0"),
    "fall height": ("simulation: {fall_hip_height: .nan}", "simulation.fall_hip_height: must be a finite number"),
    "overflowing inertia": ("robot: {l1: 1.0e+200}", "robot.I1: the default inertia of a rod (m·l²/12) overflows"),
    "overflowing design": (
        'controller: {poles: [-1.0e+300, "-1e300+5j", "-1e300-5j", "6+5j", "6-5j"]}',
        "controller.poles: the scaling factors (characteristic coefficients / normalization) overflow",
    ),
}


@pytest.mark.parametrize("case", sorted(NON_FINITE))
def test_non_finite_numbers_are_refused(case, tmp_path):
    text, expected = NON_FINITE[case]
    refused_file(text + "\n", tmp_path, expected)


@pytest.mark.parametrize(
    "override, expected",
    [
        ("robot.m1=.inf", "robot.m1: must be a finite number, got inf"),
        ("controller.gains[1]=.nan", "controller.gains[1]: must be a finite number, got nan"),
        ("gait.omega=.nan", "gait.omega: must be a finite number > 0 or 'model', got nan"),
        ("simulation.fall_hip_height=-.inf", "simulation.fall_hip_height: must be a finite number, got -inf"),
    ],
)
def test_non_finite_overrides_are_refused_and_blamed(override, expected, tmp_path):
    out = tmp_path / "runs"
    result = invoke("run", FIG09, override, "--out", out)
    assert_refused(result, FIG09, f"override {override!r}: {expected}", out)


# ----------------------------------------------------------------------------- 2. numbers are numbers

NOT_NUMBERS = {
    "duration true": ("simulation: {duration: true}", "simulation.duration: must be a number, got True"),
    "gain false": ("controller: {gains: [false, 1000, 1500]}", "controller.gains[0]: must be a number, got False"),
    "labels true": ("controller: {labels: true}", "controller.labels: must be a whole number, got True"),
    "omega true": ("gait: {omega: true}", "gait.omega: must be a finite number > 0 or 'model', got True"),
    "pole true": (
        'controller: {poles: [true, "-6+5j", "-6-5j", "6+5j", "6-5j"]}',
        "controller.poles[0]: a pole must be a number",
    ),
    "quoted number": ("simulation: {duration: '2'}", "simulation.duration: must be a number, got '2'"),
    "whole number as float": ("simulation: {record_every: 10.0}", "simulation.record_every: must be a whole number"),
    "weight text": ("metrics: {torque_weights: [1, '1', 1]}", "metrics.torque_weights[1]: must be a number, got '1'"),
}


@pytest.mark.parametrize("case", sorted(NOT_NUMBERS))
def test_booleans_and_strings_are_not_numbers(case, tmp_path):
    text, expected = NOT_NUMBERS[case]
    refused_file(text + "\n", tmp_path, expected)


def test_numbers_written_as_yaml_writes_them_still_read(tmp_path):
    """Exponents without a decimal point (YAML 1.2) are floats, and poles may still be text."""
    path = tmp_path / "ok.yaml"
    path.write_text(
        "simulation: {duration: 1e-1, dt: 1E-4, control_period: 1e-3}\n"
        'controller: {poles: [-0.1794, "-6+5j", "-6-5j", [6, 5], "6-5i"], gains: [1.5e3, 1e3, 15e2]}\n'
    )
    experiment = load_config(path, ["simulation.record_every=5", "robot.m1=1.22e1"])
    assert (experiment.simulation.duration, experiment.simulation.dt, experiment.simulation.control_period) == (
        0.1,
        1e-4,
        1e-3,
    )
    assert experiment.controller.gains == [1500.0, 1000.0, 1500.0]
    assert experiment.controller.poles == [-0.1794, -6 + 5j, -6 - 5j, 6 + 5j, 6 - 5j]
    assert experiment.simulation.record_every == 5 and experiment.robot.m1 == 12.2


# ----------------------------------------------------------------------------- 3. limits before allocating

LIMITS = {
    "record_every": (
        "simulation: {record_every: 100000000000000000000}",
        "simulation.record_every: must be <= 10000000000",
    ),
    "record_every float": ("simulation: {record_every: 1.0e+20}", "simulation.record_every: must be a whole number"),
    "labels": (
        "controller: {labels: 100001}",
        "controller.labels: 100001 labels make a 100001 x 100001 rule table of 74.5 GiB; at most 1001",
    ),
    "T_m below the control period": (
        "gait: {schedule: [{from: 0, theta_m_deg: 30, T_m: 1.0e-300}]}",
        "gait.schedule[0].T_m: 1e-300 s is shorter than simulation.control_period (0.001 s)",
    ),
    "steps": (
        "simulation: {duration: 1.0e+5, dt: 1.0e-6, control_period: 1.0e-6}",
        "simulation.duration: 100000 s / dt 1e-06 s is 1e+11 RK4 steps, more than the 1e+10",
    ),
    "duration shorter than dt": (
        "simulation: {duration: 5.0e-5, dt: 1.0e-4}",
        "simulation.duration: 5e-05 s is shorter than dt (0.0001 s): the run would have no integration step",
    ),
    "dt": ("simulation: {dt: 1.0e-9, control_period: 1.0e-9, duration: 1.0e-6}", "simulation.dt: must be >= 1e-06"),
    "stored samples": (
        "simulation: {duration: 1.0e+5, record_every: 1}",
        "simulation.record_every: 1000000000 steps / record_every 1 store 1e+09 samples, more than 1e+08",
    ),
}


@pytest.mark.parametrize("case", sorted(LIMITS))
def test_sizes_are_refused_with_their_numbers_before_anything_is_allocated(case, tmp_path):
    text, expected = LIMITS[case]
    refused_file(text + "\n", tmp_path, expected)


def test_a_limit_an_override_breaks_is_blamed_on_it(tmp_path):
    result = invoke("run", FIG09, "simulation.record_every=100000000000", "--out", tmp_path / "runs")
    assert_refused(result, FIG09, "override 'simulation.record_every=100000000000': simulation.record_every")


# ----------------------------------------------------------------------------- 4. sweep specs


def sweep_spec(tmp_path: Path, **sections) -> Path:
    spec = {"name": "bad", "base": str(FIG09), "overrides": {"simulation.duration": 0.2}, **sections}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def random_axes(**axes) -> dict:
    return {"random": {"n": 3, "axes": axes}}


SWEEPS = {
    "linspace 1e8": (
        {"grid": {"poles.real": "linspace(-1, 0, 1e8)"}},
        "grid.poles.real: linspace(...) has 100000000 values, more than 2000000",
    ),
    "linspace 1e12": (
        {"grid": {"poles.real": "linspace(-1, 0, 1e12)"}},
        "linspace(...) has 1000000000000 values, more than 2000000",
    ),
    "linspace overflow": (
        {"grid": {"controller.gains[0]": "linspace(-1.7e308, 1.7e308, 3)"}},
        "linspace(a, b, n) needs b - a within the float range",
    ),
    "uniform 1e400": (random_axes(**{"poles.real": "uniform(-1e400, 0)"}), "'-1e400' is not a finite number"),
    "uniform overflow": (
        random_axes(**{"controller.gains[0]": "uniform(-1.7e308, 1.7e308)"}),
        "uniform(low, high) needs high - low within the float range",
    ),
    "loguniform 1e-400": (
        random_axes(**{"controller.gains[0]": "loguniform(1e-400, 1)"}),
        "random.controller.gains[0]: loguniform needs low > 0 (as a float: 1E-400 is 0)",
    ),
    "nan text": ({"grid": {"controller.gains[0]": ["nan"]}}, "grid.controller.gains[0]: 'nan' is not a finite number"),
    "huge int": ({"grid": {"poles.real": [10**400]}}, "grid.poles.real: 1000000"),
    "seed 2**70": (
        {"random": {"n": 3, "seed": 2**70, "axes": {"poles.real": "uniform(-1, 0)"}}},
        "random.seed: must be < 9223372036854775808",
    ),
    "n true": (
        {"random": {"n": True, "axes": {"poles.real": "uniform(-1, 0)"}}},
        "random.n: must be a whole number, got True",
    ),
    "grid 2e6 x 2e6": (
        {"grid": {"poles.real": "linspace(-1, -0.1, 2e6)", "poles.pairs[0].re": "linspace(-9, -1, 2e6)"}},
        "a grid of 2000000 x 2000000 = 4000000000000 designs is more than 2000000",
    ),
}


@pytest.mark.parametrize("case", sorted(SWEEPS))
def test_bad_sweep_specs_are_refused_before_anything_is_expanded(case, tmp_path):
    sections, expected = SWEEPS[case]
    spec = sweep_spec(tmp_path, **sections)
    out = tmp_path / "out"
    assert_refused(invoke("sweep-poles", spec, "--out", out), spec, expected, out)


def test_a_sweep_seed_just_below_the_limit_is_accepted(tmp_path):
    from mlflc import sweep as sweeps

    spec = sweep_spec(tmp_path, random={"n": 2, "seed": 2**63 - 1, "axes": {"poles.real": "uniform(-1, 0)"}})
    plan = sweeps.load_spec(spec)
    expected = np.random.default_rng(2**63 - 1).uniform(-1, 0, 2)
    np.testing.assert_array_equal(plan.axis_values["poles.real"], expected)


# ----------------------------------------------------------------------------- 5. the parser


def alias_bomb(levels: int, width: int = 9) -> str:
    """Flow YAML in which each anchored list holds ``width`` aliases of the one before: width**levels values."""
    lists = [f"&l0 [{', '.join(['0'] * width)}]"]
    lists += [f"&l{k} [{', '.join([f'*l{k - 1}'] * width)}]" for k in range(1, levels)]
    return f"[{', '.join(lists)}]"


def test_an_alias_bomb_in_a_number_field_gets_a_short_message(tmp_path):
    text = f"simulation:\n  duration: {alias_bomb(6)}\n"
    assert len(text) < 400
    refused_file(text, tmp_path, "line 2, column ")
    refused_file(text, tmp_path, "expands (through aliases) to more than 200000 values")


def test_a_deeper_alias_bomb_in_an_override_is_refused_at_once(tmp_path):
    override = f"simulation.duration={alias_bomb(9)}"
    result = invoke("validate", FIG09, override)
    assert_refused(result, FIG09, "value is not valid YAML (line 1, column ")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("simulation: {duration: 1}\nsimulation: {duration: 2}\n", "line 2, column 1: duplicate key 'simulation'"),
        ("gait:\n  omega: 3\n  omega: 4\n", "line 3, column 3: duplicate key 'omega' (first given on line 2)"),
        ("controller: {gains: [1, 2, 3], gains: [4, 5, 6]}\n", "duplicate key 'gains' (first given on line 1)"),
        ("simulation: " + "[" * 40 + "]" * 40 + "\n", "nested more than 32 levels deep"),
        ("simulation: &s {duration: [*s]}\n", "an alias inside its own anchor (a recursive value)"),
    ],
)
def test_yaml_structure_is_bounded_and_keys_are_unique(text, expected, tmp_path):
    refused_file(text, tmp_path, expected)


def test_merge_keys_may_still_override_what_they_merge(tmp_path):
    """``<<`` merges a mapping whose keys the explicit ones replace: that is not a duplicate."""
    path = tmp_path / "merge.yaml"
    path.write_text("simulation:\n  <<: &short {duration: 0.5, dt: 2.0e-4}\n  duration: 0.2\n")
    simulation = load_config(path).simulation
    assert (simulation.duration, simulation.dt) == (0.2, 2e-4)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    assert_refused(invoke("validate", fifo), fifo, "is not a regular file (a FIFO, a device or a socket)")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_a_device_is_refused_before_reading():
    assert_refused(invoke("validate", "/dev/zero"), "/dev/zero", "is not a regular file")


def test_a_folder_as_a_base_is_refused(tmp_path):
    spec = sweep_spec(tmp_path, grid={"poles.real": [-1]})
    spec.write_text(spec.read_text().replace(str(FIG09), str(tmp_path)))
    assert_refused(invoke("sweep-poles", spec, "--out", tmp_path / "out"), tmp_path, "is a folder")


def test_a_huge_file_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("description: " + "x" * 2_000_000 + "\n")
    assert_refused(invoke("validate", path), path, "is 2000014 bytes, more than the 1000000 a YAML file may have")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("description: " + "x" * 20_000 + "\n", "description: must be at most 10000 characters, got 20000"),
        ("name: " + "n" * 500 + "\n", "name: must be at most 100 characters, got 500"),
    ],
)
def test_texts_have_a_length_limit(text, expected, tmp_path):
    refused_file(text, tmp_path, expected)


def test_many_errors_fold_into_a_few_lines(tmp_path):
    text = "disturbances: [" + ", ".join(["{type: push}"] * 20) + "]\n"
    refused_file(text, tmp_path, "... and 56 more errors")


def test_a_long_bad_value_is_quoted_short(tmp_path):
    refused_file("simulation: {duration: '" + "9" * 5000 + "'}\n", tmp_path, "must be a number, got '9999")


def flat(data, prefix=""):
    """Dotted path -> scalar of a parsed YAML tree, every alias expanded."""
    if isinstance(data, dict):
        return {k: v for key, value in data.items() for k, v in flat(value, f"{prefix}{key}.").items()}
    if isinstance(data, list):
        return {k: v for i, value in enumerate(data) for k, v in flat(value, f"{prefix[:-1]}[{i}].").items()}
    return {prefix[:-1]: data}


SHARED = """\
x: &v {b: 0, c: {d: 1}}
a: *v
e: &l [1, 2, [3, 4]]
f: *l
"""


@pytest.mark.parametrize("override, path", [("a.b=1", "a.b"), ("a.c.d=5", "a.c.d"), ("f[2][0]=7", "f[2][0]")])
def test_an_override_changes_exactly_its_own_value(override, path):
    data = yaml.safe_load(SHARED)
    before = flat(data)
    apply_overrides(data, [override], "shared.yaml")
    after = flat(data)
    assert after.pop(path) == yaml.safe_load(override.split("=", 1)[1])
    before.pop(path)
    assert after == before


def test_an_override_of_an_aliased_list_leaves_its_other_use(tmp_path):
    path = tmp_path / "alias.yaml"
    path.write_text("simulation:\n  initial_offset_deg: &o [0, 0, 0]\n  initial_rate_offset_deg_s: *o\n")
    experiment = load_config(path, ["simulation.initial_offset_deg[0]=5"])
    assert experiment.simulation.initial_offset_deg == [5.0, 0.0, 0.0]
    assert experiment.simulation.initial_rate_offset_deg_s == [0.0, 0.0, 0.0]


# ----------------------------------------------------------------------------- 6. JSON output


def refuse_constant(token):
    raise AssertionError(f"JSON has a {token} token")


@pytest.mark.parametrize(
    "value, expected",
    [
        (np.array(np.nan), None),
        (np.array([np.inf, 1.0, -np.inf]), [None, 1.0, None]),
        (np.array([[np.nan, 2.0]]), [[None, 2.0]]),
        (np.float32("inf"), None),
        (float("-inf"), None),
        (np.int64(3), 3),
        (np.bool_(True), True),
        ((np.float64("nan"), 2), [None, 2]),
    ],
)
def test_json_value_has_no_nan_or_infinity(value, expected):
    converted = json_value(value)
    assert converted == expected
    json.dumps(converted, allow_nan=False)


@pytest.mark.parametrize(
    "overrides, status",
    [
        (["controller.gains=[0,0,0]", "simulation.duration=1"], "fell"),
        (["simulation.initial_rate_offset_deg_s=[1e300,0,0]", "simulation.duration=0.05"], "diverged"),
    ],
)
def test_json_of_runs_that_fell_or_diverged_is_valid_json(overrides, status, tmp_path):
    from mlflc import simulate

    result = simulate(load_config(FIG09, overrides), record=False)
    assert result.status == status
    assert any(not np.all(np.isfinite(v)) for v in result.metrics.values())  # there is something to convert
    json.dumps(as_json(result.metrics), allow_nan=False)
    # Without the file's expectations, which a fall fails (exit 5), the exit code is the fall's.
    cli = invoke("run", FIG09, *overrides, "expect=[]", "--out", tmp_path, "--json")
    assert cli.exit_code == 3
    summary = json.loads(cli.stdout, parse_constant=refuse_constant)
    assert summary["status"] == status and set(summary["metrics"]) == set(result.metrics)


# ----------------------------------------------------------------------------- the error type


def test_load_config_raises_config_error_naming_the_file(tmp_path):
    path = tmp_path / "nan.yaml"
    path.write_text("simulation: {duration: .nan}\n")
    with pytest.raises(ConfigError, match=r"nan\.yaml: simulation\.duration: must be a finite number"):
        load_config(path)
