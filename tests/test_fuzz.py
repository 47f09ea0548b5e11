"""Fuzzing what users write: experiment files, overrides, raw YAML text and sweep forms.

The property: an input is accepted, or refused with a :class:`~mlflc.config.ConfigError` whose
message is a few short lines, each naming the file; never any other exception. Accepted
experiments have finite numbers and their resolved ``config.yaml`` validates to the same hash.
"""

import json
import math

import pytest
import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from mlflc import simulation
from mlflc.config import (
    MAX_MESSAGE_LINES,
    ConfigError,
    Controller,
    Experiment,
    Gait,
    Metrics,
    RobotParameters,
    ScheduleSegment,
    Simulation,
    experiment_from_data,
    load_config,
)
from mlflc.metrics import as_json
from mlflc.status import RunStatus
from mlflc.sweep import SweepError
from mlflc.sweep.axes import MAX_DESIGNS, parse_axis

# Hypothesis draws hundreds of experiments and files, and the kernel runs each accepted one.
pytestmark = pytest.mark.end_to_end

#: Characters of one message line, at most (a file path, a field path, a quoted value).
MAX_LINE_LENGTH = 400
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def keys_of(model) -> list[str]:
    return [field.alias or name for name, field in model.model_fields.items()]


SECTIONS = {"robot": RobotParameters, "gait": Gait, "controller": Controller, "simulation": Simulation}
SECTIONS["metrics"] = Metrics
DISTURBANCE_KEYS = ["type", "mass_kg", "duration", "direction", "joint", "start", "torque", "force", "position"]
DISTURBANCE_TYPES = ["touchdown_force", "torque_pulse", "push", "payload", "earthquake"]

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, 3, 7, 10, 0.5, 1e-4, 1e-3, 1e-6, 1e-300, 1e300, -1.0, 1e10, 2**63]),
    st.sampled_from(["model", "rigid", "none", "paper", "-6+5j", "-6-5j", "nan", "1e400", "ankle", "1e-4"]),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda children: st.lists(children, max_size=7) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=8,
)


def section(keys: list[str]):
    return st.dictionaries(st.sampled_from([*keys, "bogus"]), values, max_size=5)


disturbance = st.dictionaries(st.sampled_from(DISTURBANCE_KEYS), values, max_size=5).flatmap(
    lambda d: st.sampled_from(DISTURBANCE_TYPES).map(lambda t: {**d, "type": t})
)
segment = st.dictionaries(st.sampled_from(keys_of(ScheduleSegment)), values, max_size=3)
experiments = st.fixed_dictionaries(
    {},
    optional={
        **{name: section(keys_of(model)) for name, model in SECTIONS.items()},
        "schedule": st.lists(segment, min_size=1, max_size=3),
        "disturbances": st.lists(disturbance, max_size=2),
        "name": st.text(max_size=12) | st.sampled_from(["walk", "a.b-c_1"]),
        "description": st.text(max_size=30),
    },
)


def as_experiment(data: dict) -> dict:
    """Generated sections as an experiment file (the schedule lives under gait)."""
    data = dict(data)
    if "schedule" in data:
        data["gait"] = {**data.get("gait", {}), "schedule": data.pop("schedule")}
    return data


override_keys = st.one_of(
    st.sampled_from(
        [f"{name}.{key}" for name, model in SECTIONS.items() for key in keys_of(model)]
        + ["controller.gains[0]", "gait.schedule[0].T_m", "disturbances[0].mass_kg", "simulation.initial_offset_deg[5]"]
    ),
    st.text(max_size=15),
)
override_values = st.one_of(
    st.text(max_size=20),
    values.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()),
)
overrides = st.lists(st.tuples(override_keys, override_values).map("=".join), max_size=3)


def check_refusal(message: str, source) -> None:
    lines = message.splitlines()
    assert 1 <= len(lines) <= MAX_MESSAGE_LINES, message[:2000]
    assert all(line.startswith(str(source)) for line in lines), message[:2000]
    assert all(len(line) <= MAX_LINE_LENGTH for line in lines), message[:2000]


def check_accepted(experiment: Experiment, folder) -> None:
    """Finite numbers everywhere, and the resolved file reads back to the same experiment."""

    def numbers(node):
        if isinstance(node, dict):
            return [x for value in node.values() for x in numbers(value)]
        if isinstance(node, list):
            return [x for value in node for x in numbers(value)]
        return [node] if isinstance(node, float) else []

    assert all(math.isfinite(x) for x in numbers(experiment.to_dict()))
    resolved = folder / "resolved.yaml"
    resolved.write_text(experiment.to_yaml())
    assert load_config(resolved).sha256() == experiment.sha256()
    # The hash must not depend on the emitter: libyaml's (when installed) writes what PyYAML's own does.
    assert experiment.to_yaml() == yaml.dump(experiment.to_dict(), Dumper=yaml.SafeDumper, sort_keys=False)
    # The kernel takes it: its first few dozen steps run, and their metrics are valid JSON.
    data = experiment.to_dict()
    data["simulation"]["duration"] = min(data["simulation"]["duration"], 40 * data["simulation"]["dt"])
    raw, values = simulation.run_experiment(experiment_from_data(data, "short", experiment.name))
    assert raw["status"] in {s.label for s in RunStatus}
    json.dumps(as_json(values), allow_nan=False)


def check_load(path, items=()) -> None:
    try:
        experiment = load_config(path, items)
    except ConfigError as exc:
        event("refused")
        check_refusal(str(exc), path)
    else:
        event("accepted")
        check_accepted(experiment, path.parent)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


#: Found by the test below: libyaml folded this line elsewhere than PyYAML (it counted an escaped
#: character beyond the BMP as one column).
BEYOND_THE_BMP = '00""\x1f\x1f\x1f\x1f\x06\x06\x7f\x7f\U00010000\U00010000\U000100000'


@settings(FUZZ, max_examples=80)
@given(data=experiments, items=overrides)
@example(data={"robot": {}, "description": BEYOND_THE_BMP}, items=[])
def test_generated_experiments_and_overrides_are_accepted_or_refused_briefly(folder, data, items):
    path = folder / "generated.yaml"
    path.write_text(yaml.safe_dump(as_experiment(data), sort_keys=False))
    check_load(path, items)


yaml_fragments = st.sampled_from(
    [
        "simulation", "duration", "dt", "controller", "gains", "poles", "name", "description", "gait",
        "schedule", "disturbances", "type", ": ", "\n", "  ", "- ", "[", "]", "{", "}", ", ", "&a ", "*a",
        "&b ", "*b", "<<: ", "!!str ", "!!binary ", "!!python/object:os.system ", "'", '"', "#", "---\n",
        ".nan", ".inf", "1e400", "1e-4", "true", "~", "0x1F", "1_000", "12:30", "2001-01-01", "\t", "\x00",
    ]
)  # fmt: skip
yaml_texts = st.one_of(
    st.lists(yaml_fragments, max_size=30).map("".join),
    st.text(max_size=200),
    st.binary(max_size=200),
)


@FUZZ
@given(text=yaml_texts)
def test_raw_yaml_text_is_accepted_or_refused_briefly(folder, text):
    path = folder / "raw.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
    check_load(path)


form_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.integers(min_value=-3, max_value=50).map(str),
    st.sampled_from(["1e400", "-1e400", "1e-400", "nan", "inf", "1e999999999", "1e-999999999", "2e6", "1e12"]),
    st.text(max_size=6),
)


@FUZZ
@given(
    law=st.sampled_from(["linspace", "range", "uniform", "loguniform"]),
    numbers=st.lists(form_numbers, max_size=4),
    mode=st.sampled_from(["grid", "random"]),
)
def test_sweep_forms_are_accepted_or_refused_briefly(law, numbers, mode):
    definition = f"{law}({', '.join(numbers)})"
    try:
        axis = parse_axis("controller.gains[0]", definition, mode, f"spec.yaml: {mode}.controller.gains[0]")
    except SweepError as exc:
        check_refusal(str(exc), "spec.yaml")
        return
    if axis.law == "values":
        assert 1 <= len(axis.values) <= MAX_DESIGNS
        assert all(math.isfinite(v) for v in axis.values)
    else:
        assert math.isfinite(axis.low) and math.isfinite(axis.high) and axis.low < axis.high
        assert math.isfinite(axis.high - axis.low) and (axis.law == "uniform" or axis.low > 0)
