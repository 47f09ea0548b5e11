"""One experiment: its model, and reading it from a file with overrides and readable errors."""

from __future__ import annotations

import difflib
import hashlib
import math
import pickle
from pathlib import Path
from typing import Any, get_args

import yaml
from pydantic import BaseModel, Field, PrivateAttr, ValidationError, model_validator

from .. import rawdata
from ..rawdata import clip, key_text, parse_key, set_path, short_repr
from .sections import (
    DISTURBANCE_TYPES,
    Controller,
    Disturbance,
    Ensemble,
    Expectation,
    Gait,
    Ground,
    Metrics,
    RobotParameters,
    Simulation,
)
from .types import MAX_MESSAGE_LINES, ConfigError, FieldError, Name, Section, Text


class Experiment(Section):
    """One experiment file."""

    name: Name = Field(description="names the run's files and rows; default the file's name")
    description: Text = Field("", description="free text")
    robot: RobotParameters = Field(default_factory=RobotParameters, description="the biped (Table 1, E2)")
    gait: Gait = Field(default_factory=Gait, description="the reference gait and its speed schedule")
    controller: Controller = Field(default_factory=Controller, description="the MLFLC")
    simulation: Simulation = Field(default_factory=Simulation, description="integration, timing, events")
    ground: Ground = Field(default_factory=Ground, description="a slope and uneven steps (flat and level by default)")
    metrics: Metrics = Field(default_factory=Metrics, description="weights and tolerances of the indices")
    disturbances: list[Disturbance] = Field(default_factory=list, description="forces, torques and payloads")
    ensemble: Ensemble = Field(default_factory=Ensemble, description="several runs from perturbed starts (E14)")
    expect: list[Expectation] = Field(default_factory=list, description="what the runs must show")
    # The data it was validated from (pickled) and what that gave (see as_written).
    _written: tuple | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _across_sections(self):
        self._check_across_sections()
        return self

    def _check_across_sections(self) -> None:
        # Run by validation, and by derive_experiment after it validated only the changed fields.
        self._steps_are_controlled()
        self._one_train_of_random_pushes()
        self._heights_last_the_walk()
        self._variations_are_of_numbers()

    def _steps_are_controlled(self) -> None:
        # A step shorter than a control period is never controlled, and the kernel's touchdown
        # buffer grows as 1 / T_m.
        period = self.simulation.control_period
        for i, segment in enumerate(self.gait.schedule):
            if segment.T_m < period:
                raise FieldError(
                    f"gait.schedule[{i}].T_m",
                    f"{segment.T_m:g} s is shorter than simulation.control_period ({period:g} s): "
                    "the controller must act at least once per step",
                )

    def _one_train_of_random_pushes(self) -> None:
        trains = [i for i, d in enumerate(self.disturbances) if d.type == "random_pushes"]
        if len(trains) > 1:
            raise FieldError(f"disturbances[{trains[1]}]", "one random_pushes at most (give its impulse_std)")

    def _heights_last_the_walk(self) -> None:
        heights = self.ground.heights
        if heights is not None and len(heights) < self.planned_touchdowns:
            raise FieldError(
                "ground.heights",
                f"{len(heights)} heights, but {self.simulation.duration:g} s of the schedule's steps "
                f"make {self.planned_touchdowns} touchdowns",
            )

    @property
    def planned_touchdowns(self) -> int:
        """Touchdowns of the reference gait within the duration: each segment's time over its T_m."""
        # 10 s of 0.5 s steps are 20, whatever the rounding of the quotient.
        return math.ceil(self.gait.steps_by(self.simulation.duration) - 1e-9)

    def _variations_are_of_numbers(self) -> None:
        if not self.ensemble.vary:
            return
        data = self.to_dict()
        for key, variation in self.ensemble.vary.items():
            where = f"ensemble.vary.{key}"
            if key.split(".")[0].split("[")[0] in ("ensemble", "expect", "name", "description"):
                raise FieldError(
                    where, "only the robot, gait, controller, simulation, ground, metrics and disturbances vary"
                )
            try:
                nominal = numeric_value(data, key)
            except ValueError as exc:
                raise FieldError(where, str(exc)) from None
            if variation.is_relative and nominal == 0:
                raise FieldError(where, f"a {variation.law} spread is relative to the nominal value, which is 0")

    def as_written(self) -> dict:
        """The experiment's data with the values its file leaves to be computed left out.

        :meth:`to_dict`, but for the fields whose default is None and whose value the checks
        compute from the others (a torso's inertia from its mass and length, E2; the default
        design's poles), which are None where the data the experiment was validated from
        (its file with the overrides applied) does not give them. A variant that changes a value
        of this data gets what follows from it, as the file with that value written would;
        every other value is there to change (``controller.gains[0]`` of a file that leaves the
        gains out). :meth:`to_dict` itself where the experiment was not made from data
        (:func:`experiment_from_data`) or has been changed since.

        Returns
        -------
        dict
            A new dict, the caller's to change.
        """
        resolved = self.to_dict()
        if self._written is None or self._written[1] != resolved:
            return resolved
        return _computed_left_out(self, resolved, pickle.loads(self._written[0]))

    def to_dict(self) -> dict:
        """The resolved experiment, every default filled in, as plain YAML-able data."""
        return self.model_dump(mode="json", by_alias=True)

    def to_yaml(self) -> str:
        """The resolved experiment as YAML (what ``config.yaml`` in a run directory holds)."""
        # libyaml's emitter writes the same text as PyYAML's own, faster (a run writes
        # and hashes its config several times); PyYAML falls back to its own where libyaml is missing.
        # Except where a string holds a character beyond the BMP, escaped as \U........: libyaml
        # counts it as one column when it folds a line, PyYAML as ten, so PyYAML's own writes those.
        data = self.to_dict()
        text = yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)
        return yaml.dump(data, Dumper=yaml.SafeDumper, sort_keys=False) if "\\U" in text else text

    def sha256(self) -> str:
        """Hash of the resolved experiment: two files that mean the same run hash the same."""
        return hashlib.sha256(self.to_yaml().encode()).hexdigest()


def _computed_left_out(model: BaseModel, resolved: dict, written) -> dict:
    """``resolved`` (a model's data) with its None-by-default fields that ``written`` leaves out set to None."""
    written = written if isinstance(written, dict) else {}
    for name, info in type(model).model_fields.items():
        key, value = info.alias or name, getattr(model, name)
        if written.get(key) is None and info.default is None:
            resolved[key] = None
        elif isinstance(value, BaseModel):
            _computed_left_out(value, resolved[key], written.get(key))
        elif isinstance(value, list) and any(isinstance(item, BaseModel) for item in value):
            items = written.get(key)
            items = items if isinstance(items, list) and len(items) == len(value) else [{}] * len(value)
            for item, data, given in zip(value, resolved[key], items):
                if isinstance(item, BaseModel):
                    _computed_left_out(item, data, given)
    return resolved


def numeric_value(data: dict, key: str) -> int | float:
    """The number at a dotted key (``robot.m2``, ``controller.gains[0]``) of an experiment's data.

    Parameters
    ----------
    data : dict
        An experiment's data (:meth:`Experiment.to_dict`).
    key : str
        A dotted key with optional list indices.

    Returns
    -------
    int or float
        The value there.

    Raises
    ------
    ValueError
        A malformed key, one that names nothing, or a value that is not a number (a list,
        text, a boolean, nothing); the message does not repeat the key.

    Examples
    --------
    >>> numeric_value({"controller": {"gains": [1500.0, 1000.0, 1500.0]}}, "controller.gains[1]")
    1000.0
    """
    node: Any = data
    for part in parse_key(key):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise ValueError(f"index [{part}] does not exist")
        elif not isinstance(node, dict) or part not in node:
            raise ValueError(f"no such key ({short_repr(part)} is not there)")
        node = node[part]
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        kind = "nothing" if node is None else f"a {type(node).__name__}"
        raise ValueError(f"not a number (it is {kind}: {short_repr(node)})")
    return node


# ----------------------------------------------------------------------------- errors

_TAGS = set(DISTURBANCE_TYPES)


def _data_path(loc) -> list:
    """The keys and indices of a pydantic error location as a file writes them: no disturbance
    type tags, and ``from`` for a schedule segment's start."""
    path: list = []
    previous_index = False
    for part in loc:
        if isinstance(part, int):
            path.append(part)
            previous_index = True
            continue
        if previous_index and part in _TAGS:
            previous_index = False
            continue
        previous_index = False
        if part == "start" and "schedule" in path and isinstance(path[-1], int):
            part = "from"
        path.append(part)
    return path


def _location(loc, error=None) -> str:
    out = ""
    for part in _data_path(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{key_text(part)}" if out else key_text(part)
    if isinstance(error, FieldError):
        out += f".{error.path}" if out else error.path
    return out or "(top level)"


def _section_models(annotation) -> list[type[BaseModel]]:
    """The section models a field's annotation holds, through lists, unions and ``Annotated``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [model for arg in get_args(annotation) for model in _section_models(arg)]


def _known_keys(loc) -> list[str]:
    """The keys the mapping that holds the last key of ``loc`` takes, as files write them."""
    models: list[type[BaseModel]] = [Experiment]
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        tagged = [
            m for m in models if "type" in m.model_fields and get_args(m.model_fields["type"].annotation) == (part,)
        ]
        if tagged:  # the disturbance type pydantic chose
            models = tagged
            continue
        models = [
            sub
            for m in models
            for name, f in m.model_fields.items()
            if part in (name, f.alias)
            for sub in _section_models(f.annotation)
        ]
    return list(dict.fromkeys(f.alias or name for m in models for name, f in m.model_fields.items()))


def _unknown_key(loc) -> str:
    """``unknown key``, with the known key it is most like, if one is."""
    close = difflib.get_close_matches(str(loc[-1]), _known_keys(loc), n=1)
    return f"unknown key (did you mean {close[0]!r}?)" if close else "unknown key"


def _expectation(err) -> str:
    kind = err["type"]
    ctx = err.get("ctx", {})
    given = short_repr(err.get("input"))
    bounds = {
        "greater_than": (">", "gt"),
        "greater_than_equal": (">=", "ge"),
        "less_than": ("<", "lt"),
        "less_than_equal": ("<=", "le"),
    }
    if kind in bounds:
        sign, key = bounds[kind]
        return f"must be {sign} {ctx[key]:g}" if isinstance(ctx[key], float) else f"must be {sign} {ctx[key]}"
    if kind == "extra_forbidden":
        return _unknown_key(err["loc"])
    if kind == "missing":
        return "required"
    if kind in ("float_parsing", "float_type", "int_parsing", "int_type", "int_from_float"):
        return f"must be a {'whole ' if kind.startswith('int') else ''}number, got {given}"
    if kind == "finite_number":
        return f"must be a finite number, got {given}"
    if kind in ("too_short", "too_long"):
        return f"must have {ctx.get('min_length', ctx.get('max_length'))} items, got {ctx.get('actual_length')}"
    if kind == "string_too_long":
        return f"must be at most {ctx['max_length']} characters, got {len(err['input'])}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {given}"
    if kind == "union_tag_invalid":
        return f"type must be one of {', '.join(DISTURBANCE_TYPES)}, got {short_repr(ctx.get('tag'))}"
    if kind == "union_tag_not_found":
        return f"needs a 'type' ({', '.join(DISTURBANCE_TYPES)})"
    if kind == "string_pattern_mismatch":
        return "must start with a letter or digit and use only letters, digits, '.', '_' and '-'"
    if kind in ("list_type", "dict_type", "model_type"):
        return f"must be a {'list' if kind == 'list_type' else 'mapping'}, got {type(err.get('input')).__name__}"
    if kind == "value_error":
        return clip(str(ctx.get("error", err["msg"])))
    return clip(err["msg"])


def format_validation_error(source: str, exc: ValidationError, overrides=(), text: str | None = None) -> str:
    """One message naming the file (and override, if one is to blame), field paths and expectations.

    ``text`` is the file's YAML: an unknown key it writes is named with its line. At most
    :data:`MAX_MESSAGE_LINES` lines: the first errors, then how many more there are.

    Parameters
    ----------
    source : str
        The file's name, at the start of each line.
    exc : pydantic.ValidationError
        The errors of validating it.
    overrides : sequence of str, optional
        The ``KEY=VALUE`` overrides applied to it: an error in a key one of them sets names that
        override.
    text : str, optional
        The file's YAML.

    Returns
    -------
    str
        The message, one error per line.
    """
    keys = [(o, o.split("=", 1)[0].strip()) for o in overrides]
    lines: dict[str, None] = {}
    for err in exc.errors():
        where = _location(err["loc"], err.get("ctx", {}).get("error"))
        blame = next((o for o, key in keys if where == key or where.startswith((key + ".", key + "["))), None)
        line = None
        if err["type"] == "extra_forbidden" and text is not None and not blame:
            line = rawdata.key_line(text, _data_path(err["loc"]))
        prefix = f"{source}: override {short_repr(blame)}: " if blame else f"{source}: "
        prefix += f"line {line}: " if line else ""
        lines[f"{prefix}{where}: {_expectation(err)}"] = None
    shown = list(lines)
    if len(shown) > MAX_MESSAGE_LINES:
        shown[MAX_MESSAGE_LINES - 1 :] = [f"{source}: ... and {len(shown) - MAX_MESSAGE_LINES + 1} more errors"]
    return "\n".join(shown)


# ----------------------------------------------------------------------------- overrides


def apply_overrides(data: dict, overrides, source: str) -> dict:
    """Apply ``KEY=VALUE`` strings (values parsed as YAML, within :mod:`mlflc.rawdata`'s limits) to raw data.

    Parameters
    ----------
    data : dict
        The file's parsed data, changed in place.
    overrides : sequence of str
        ``KEY=VALUE`` items, in order.
    source : str
        The file's name, for the messages.

    Returns
    -------
    dict
        ``data``.

    Raises
    ------
    ConfigError
        An item without ``=``, a value that is not valid YAML, or a key that cannot be set.
    """
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{source}: override {short_repr(item)}: expected KEY=VALUE, e.g. simulation.duration=2")
        key, text = (s.strip() for s in item.split("=", 1))
        try:
            value = rawdata.parse(text) if text else None
        except rawdata.YAMLInputError as exc:
            raise ConfigError(f"{source}: override {short_repr(item)}: value is not valid YAML ({exc})") from None
        try:
            set_path(data, parse_key(key), value, key)
        except ValueError as exc:
            raise ConfigError(f"{source}: override {short_repr(item)}: {exc}") from None
    return data


def read_yaml(path: Path) -> Any:
    """Parse a YAML file within :mod:`mlflc.rawdata`'s limits; every failure is a :class:`ConfigError` naming it.

    Parameters
    ----------
    path : pathlib.Path
        The YAML file.

    Returns
    -------
    object
        Its parsed data.

    Raises
    ------
    ConfigError
        The file cannot be read or parsed; the message starts with its path.
    """
    try:
        text = rawdata.read_text(path)
    except rawdata.YAMLInputError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return _parse_yaml(text, path)


def _parse_yaml(text: str, path: Path) -> Any:
    """Parse the YAML ``text`` of the file ``path``; a failure is a :class:`ConfigError` naming it."""
    try:
        return rawdata.parse(text)
    except rawdata.YAMLInputError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def experiment_from_data(
    data: Any, source: str, default_name: str, overrides=(), text: str | None = None
) -> Experiment:
    """Validate raw data (after overrides) into an :class:`Experiment`; ``text``, the YAML the data
    was read from, gives errors their lines.

    Parameters
    ----------
    data : object
        The parsed file (a mapping; None for an empty file).
    source : str
        The file's name, for the messages.
    default_name : str
        The experiment's name where the data gives none.
    overrides : sequence of str, optional
        ``KEY=VALUE`` items applied first (:func:`apply_overrides`).
    text : str, optional
        The YAML the data was read from.

    Returns
    -------
    Experiment
        The validated experiment.

    Raises
    ------
    ConfigError
        Data that is not a mapping, a bad override, or what validation refuses
        (:func:`format_validation_error`).
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the file must be a mapping of sections (robot, gait, controller, ...)")
    apply_overrides(data, overrides, source)
    data.setdefault("name", default_name)
    written = pickle.dumps(data)
    try:
        experiment = Experiment.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, overrides, text)) from None
    experiment._written = (written, experiment.to_dict())
    return experiment


def derive_experiment(base: Experiment, base_data: dict, data: dict, source: str) -> Experiment:
    """The experiment ``data`` describes, where ``data`` is ``base``'s data with some values changed.

    Only the top-level fields whose data differ from ``base_data`` are validated again; the others
    are ``base``'s own, already validated, objects. The experiment's own checks across sections
    run as for any experiment, so the result is what :func:`experiment_from_data` would give for
    ``data``, at the cost of the sections changed.

    Parameters
    ----------
    base : Experiment
        A validated experiment.
    base_data : dict
        The data ``base`` was validated from (:meth:`Experiment.as_written`), or
        ``base.to_dict()``.
    data : dict
        A copy of ``base_data`` with some values changed (it is not changed here).
    source : str
        What the data is (a sweep's row, an ensemble's member), for the messages.

    Returns
    -------
    Experiment
        ``base`` itself when nothing differs.

    Raises
    ------
    ConfigError
        What validation refuses, the field named as :func:`experiment_from_data` names it.

    Examples
    --------
    >>> base = Experiment(name="walk")
    >>> data = base.to_dict()
    >>> data["controller"] = {**data["controller"], "gains": [400.0, 300.0, 400.0]}
    >>> variant = derive_experiment(base, base.to_dict(), data, "variant")
    >>> variant.controller.gains, variant.robot is base.robot
    ([400.0, 300.0, 400.0], True)
    """
    changed = {name: value for name, value in data.items() if name not in base_data or value != base_data[name]}
    if not changed and data.keys() == base_data.keys():
        return base
    if data.keys() >= base_data.keys():
        try:
            derived = _assigned(base, base_data, changed)
        except (ValidationError, ValueError):
            derived = None  # the whole sections' validation below gives the verdict, and its message
        if derived is not None:
            return derived
    kept = {name: getattr(base, name) for name in base_data if name in data and name not in changed}
    try:
        # Pydantic takes the kept sections, instances of their own models, as they are.
        return Experiment.model_validate({**kept, **changed})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from None


def _assigned(base: Experiment, base_data: dict, changed: dict) -> Experiment | None:
    """``base`` with the changed fields of its ``changed`` sections validated one at a time.

    Pydantic's ``validate_assignment`` validates one field and runs its model's own checks, which
    costs a fraction of a whole section's validation. A field whose default is None and which
    the section's data leaves out or gives as None is computed from the others (a rod's
    inertia): it is set back to None first, so that the section's checks compute it again from
    the changed values. None where a change is not a field of a section (a list such as
    ``disturbances``, a key taken away).
    """
    experiment = base.model_copy()
    for name, value in changed.items():
        section, old = getattr(base, name), base_data.get(name, {})
        if not isinstance(section, BaseModel) or not isinstance(value, dict) or not isinstance(old, dict):
            return None
        if not value.keys() >= old.keys():
            return None
        fields = type(section).model_fields
        by_key = {info.alias or field: field for field, info in fields.items()}
        if not value.keys() <= by_key.keys():
            return None
        computed = {
            field: None
            for key, field in by_key.items()
            if value.get(key) is None and fields[field].default is None and getattr(section, field) is not None
        }
        assigned = section
        for key, field_value in value.items():
            if key not in old or field_value != old[key]:
                # Computed again after each field: the section's checks compute them from the last.
                assigned = assigned.model_copy(update=computed)
                type(section).__pydantic_validator__.validate_assignment(assigned, by_key[key], field_value)
        experiment.__dict__[name] = assigned  # valid: an assignment through pydantic validates it again
    experiment._check_across_sections()
    return experiment


def load_config(path, overrides=()) -> Experiment:
    """Load and validate an experiment file.

    Parameters
    ----------
    path : str or Path
        The YAML file (see :mod:`mlflc.rawdata` for what is refused before validation).
    overrides : sequence of str, optional
        Dotted ``KEY=VALUE`` items, values parsed as YAML (``controller.gains=[0,0,0]``,
        ``controller.poles=[-1,-6+5j,-6-5j,6+5j,6-5j]``, ``disturbances[0].mass_kg=5``).

    Returns
    -------
    Experiment

    Raises
    ------
    ConfigError
        With one readable message naming the file, the field path and what was expected.
    """
    path = Path(path)
    try:
        text = rawdata.read_text(path)
    except rawdata.YAMLInputError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return experiment_from_data(_parse_yaml(text, path), str(path), path.stem, list(overrides), text)
