"""Tune specs: the scenarios a design must pass, the space searched, the objectives and constraints.

A YAML file, validated as strictly as experiment files; every error names the file, the line
and the field::

    name: human_torque                     # names the study (default: the spec's stem)
    description: walks on human-size motors
    scenarios:                             # every one of them is run for every trial
      - experiment: ../realistic_motors.yaml      # a file (relative to this spec) or a mapping
        name: varying_speed                       # default: the file's stem
        overrides: {simulation.duration: 10}      # KEY: VALUE, as on the command line
    space:                                 # dotted keys (pole keys as in sweep specs)
      poles.real: {low: -10, high: -0.5}
      poles.pairs[0].re: {low: -10, high: 10}
      poles.pairs[0].im: {low: 0.5, high: 10}
      controller.gains[0]: {low: 100, high: 3000, scale: log}
      controller.labels: {low: 3, high: 11, type: int}
    objectives:                            # one, or several for a Pareto front
      - {metric: absolute_index, stat: median, direction: minimize}
    constraints:                           # every one must hold in every scenario (or its own)
      - {metric: walk_fraction, min: 0.9375}
      - {metric: peak_torque[0], stat: max, max: 180, scenario: varying_speed}
    protocol: {members: 16, seed: 0, prune: true}
    certify: {best: 5, members: 64, seed: 1, stability: true}
    search: {sampler: tpe, seed: 0}

Keys of ``space`` are those of sweep specs (:mod:`mlflc.sweep.axes`): ``poles.real[k]`` moves a
real pole, ``poles.pairs[k].re`` and ``.im`` move a conjugate pair (both members), so every
sample is a valid set of poles; any other numeric key of an experiment file is a parameter
too. A metric is one of :data:`mlflc.metrics.METRICS` (a vector one with ``[k]``, or alone for
its worst component) or ``walk_fraction``; its ``stat`` (``median``, ``q25``, ``q75``, ``min``,
``max``) is taken over the members that walked the whole duration. An objective over several
scenarios is its worst scenario's value.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError

from ..config import (
    ConfigError,
    Count,
    Experiment,
    Finite,
    Integer,
    Name,
    Section,
    Text,
    experiment_from_data,
    read_yaml,
)
from ..config.types import MAX_MEMBERS
from ..metrics import parse_metric_key
from ..rawdata import key_line, key_text, read_text, short_repr
from ..schema import STATISTICS
from ..sweep.axes import Axis, apply_assignment, check_axes
from ..sweep.spec import spec_experiment

#: The metric every constraint on walking uses: the fraction of members that walk the whole duration.
WALK_FRACTION = "walk_fraction"
#: Samplers by name, and the default for one objective and for several.
SAMPLERS = ("tpe", "nsga2", "cmaes")
#: Seeds are stored as int64.
SEED_LIMIT = 2**63


class TuneError(ConfigError):
    """An invalid tune spec, option or study; the message is meant for the user as is."""


class _Scenario(Section):
    experiment: Any
    name: Name | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)


class _Parameter(Section):
    low: Finite
    high: Finite
    scale: Literal["linear", "log"] = "linear"
    type: Literal["float", "int"] = "float"


class _Objective(Section):
    metric: str
    stat: Literal[STATISTICS] = "median"  # type: ignore[valid-type]
    direction: Literal["minimize", "maximize"] | None = None
    scenario: Name | None = None


class _Constraint(Section):
    metric: str
    stat: Literal[STATISTICS] = "median"  # type: ignore[valid-type]
    min: Finite | None = None
    max: Finite | None = None
    scenario: Name | None = None


class _Protocol(Section):
    members: Annotated[Count, Field(ge=2, le=MAX_MEMBERS)] = 16
    seed: Annotated[Integer, Field(ge=0, lt=SEED_LIMIT)] = 0
    prune: bool = True


class _Certify(Section):
    best: Annotated[Count, Field(le=100)] = 5
    members: Annotated[Count, Field(ge=64, le=MAX_MEMBERS)] = 64
    seed: Annotated[Integer, Field(ge=0, lt=SEED_LIMIT)] = 1
    stability: bool = True


class _Search(Section):
    sampler: Literal[SAMPLERS] | None = None  # type: ignore[valid-type]
    seed: Annotated[Integer, Field(ge=0, lt=SEED_LIMIT)] = 0


class _Spec(Section):
    name: Annotated[Name, Field(max_length=80)] | None = None
    description: Text = ""
    scenarios: list[_Scenario] = Field(min_length=1, max_length=32)
    space: dict[str, _Parameter] = Field(min_length=1, max_length=64)
    objectives: list[_Objective] = Field(min_length=1, max_length=4)
    constraints: list[_Constraint] = Field(default_factory=list, max_length=64)
    protocol: _Protocol = Field(default_factory=_Protocol)
    certify: _Certify = Field(default_factory=_Certify)
    search: _Search = Field(default_factory=_Search)


@dataclass(frozen=True)
class Parameter:
    """One searched setting.

    Attributes
    ----------
    key : str
        A dotted experiment key, or a pole key of :mod:`mlflc.sweep.axes`.
    low, high : float
        Its range, both included.
    log : bool
        Sampled on a log scale.
    integer : bool
        A whole number.
    """

    key: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def value(self, sampled):
        """A sampled value as an experiment file holds it (an int for an integer parameter).

        Parameters
        ----------
        sampled : float
        """
        return round(sampled) if self.integer else float(sampled)


@dataclass(frozen=True)
class Measure:
    """A statistic of a metric over an ensemble's members, in one scenario or the worst of all.

    Attributes
    ----------
    metric : str
        :data:`WALK_FRACTION` or a metric key (``peak_torque[0]``).
    stat : str
        A statistic of :data:`mlflc.schema.STATISTICS` (not used by the walk fraction).
    scenario : str or None
        The scenario it is measured in; None for every scenario.
    """

    metric: str
    stat: str = "median"
    scenario: str | None = None

    @property
    def label(self) -> str:
        """How tables and the study name it: ``median absolute_index``, ``walk_fraction @ fast``."""
        text = self.metric if self.metric == WALK_FRACTION else f"{self.stat} {self.metric}"
        return text if self.scenario is None else f"{text} @ {self.scenario}"


@dataclass(frozen=True)
class Objective(Measure):
    """A measure to minimize or maximize; over several scenarios, its worst one counts.

    Attributes
    ----------
    metric, stat, scenario : str
        As :class:`Measure`'s.
    direction : str
        ``minimize`` or ``maximize``.
    """

    direction: str = "minimize"


@dataclass(frozen=True)
class Constraint(Measure):
    """Bounds a measure must keep in its scenario (or in each one).

    Attributes
    ----------
    metric, stat, scenario : str
        As :class:`Measure`'s.
    low, high : float or None
        The bounds (at least one).
    """

    low: float | None = None
    high: float | None = None


@dataclass(frozen=True)
class Scenario:
    """An experiment every design must pass.

    Attributes
    ----------
    name : str
        Names it in tables and files.
    experiment : mlflc.config.Experiment
        Validated, with its poles written out (as a sweep's base, so that pole keys move them).
    source : str
        Where it came from, for messages.
    """

    name: str
    experiment: Experiment
    source: str


@dataclass
class TuneSpec:
    """A validated tune spec; build one with :func:`load_spec`.

    Attributes
    ----------
    name, description, source : str
        The study's name, the free text, the spec file.
    scenarios : list of Scenario
    space : list of Parameter
    objectives : list of Objective
    constraints : list of Constraint
    members, seed : int
        Members per scenario in a trial, and the seed of their starts.
    prune : bool
        Stop a trial at the member that makes a constraint impossible.
    certify_best, certify_members, certify_seed : int
        Designs certified, members per scenario and the seed of their held-out starts.
    certify_stability : bool
        Measure the certified designs' Floquet multipliers and push recovery where a scenario is periodic.
    sampler : str
        ``tpe``, ``nsga2`` or ``cmaes``.
    search_seed : int
        The sampler's seed.
    fingerprint : dict
        What a resumed study must share with this spec (the scenarios as validated, the space,
        objectives, constraints, protocol and sampler).
    """

    name: str
    description: str
    source: str
    scenarios: list
    space: list
    objectives: list
    constraints: list
    members: int
    seed: int
    prune: bool
    certify_best: int
    certify_members: int
    certify_seed: int
    certify_stability: bool
    sampler: str
    search_seed: int
    fingerprint: dict = field(repr=False)

    @property
    def fingerprint_sha256(self) -> str:
        """The hash of :attr:`fingerprint`."""
        return hashlib.sha256(json.dumps(self.fingerprint, sort_keys=True).encode()).hexdigest()

    @property
    def checks(self) -> list[str]:
        """Each constraint in each of its scenarios, as the study names its constraint values."""
        return [
            f"{c.label} @ {s.name}" if c.scenario is None else c.label
            for c in self.constraints
            for s in (self.scenarios if c.scenario is None else [self.scenario(c.scenario)])
        ]

    def scenario(self, name: str) -> Scenario:
        """The scenario of that name.

        Parameters
        ----------
        name : str
        """
        return next(s for s in self.scenarios if s.name == name)


def load_spec(path) -> TuneSpec:
    """Load and validate a tune spec (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The YAML spec.

    Returns
    -------
    TuneSpec

    Raises
    ------
    TuneError
        With one readable message naming the file, the line and the field.
    """
    path = Path(path)
    data = read_yaml(path)
    return spec_from_data(data, str(path), path.parent, path.stem, read_text(path))


def _where(source: str, text: str | None, loc: list, what: str) -> str:
    line = key_line(text, loc) if text is not None else None
    return f"{source}: " + (f"line {line}: " if line else "") + what


def spec_from_data(data, source: str, base_dir: Path | None, default_name: str, text: str | None = None) -> TuneSpec:
    """Validate raw spec data into a :class:`TuneSpec`.

    Parameters
    ----------
    data : dict
        The spec as parsed from YAML.
    source : str
        The spec file, for the messages.
    base_dir : pathlib.Path or None
        The folder relative scenario paths are read from.
    default_name : str
        The study's name where the spec gives none.
    text : str, optional
        The spec's YAML, so that messages give lines.

    Returns
    -------
    TuneSpec

    Raises
    ------
    TuneError
        What the validation refuses.
    """
    if not isinstance(data, dict):
        raise TuneError(f"{source}: a tune spec is a mapping with scenarios, space and objectives")
    try:
        spec = _Spec.model_validate(copy.deepcopy(data))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = [part for part in err["loc"] if not (isinstance(part, str) and part.startswith("function-"))]
        where = key_text(".".join(str(p) if isinstance(p, str) else f"[{p}]" for p in loc).replace(".[", "["))
        more = f" (and {len(exc.errors()) - 1} more errors)" if len(exc.errors()) > 1 else ""
        raise TuneError(_where(source, text, loc, f"{where or 'spec'}: {err['msg']}{more}")) from None

    try:
        scenarios = [_scenario(s, i, source, base_dir) for i, s in enumerate(spec.scenarios)]
    except ConfigError as exc:
        raise TuneError(str(exc)) from None
    names = [s.name for s in scenarios]
    if len(set(names)) < len(names):
        raise TuneError(f"{source}: scenarios: two scenarios are named {max(names, key=names.count)!r}; name them")
    space = [_parameter(key, p, source, text, scenarios) for key, p in spec.space.items()]
    objectives = []
    for i, o in enumerate(spec.objectives):
        metric, better = _metric(o.metric, source, text, ["objectives", i, "metric"])
        _known_scenario(o.scenario, names, source, text, ["objectives", i, "scenario"])
        direction = o.direction or ("maximize" if better == "higher" else "minimize")
        objectives.append(Objective(metric, o.stat, o.scenario, direction))
    constraints = []
    for i, c in enumerate(spec.constraints):
        metric, _ = _metric(c.metric, source, text, ["constraints", i, "metric"])
        _known_scenario(c.scenario, names, source, text, ["constraints", i, "scenario"])
        if c.min is None and c.max is None:
            raise TuneError(_where(source, text, ["constraints", i], f"constraints[{i}]: give min, max or both"))
        if c.min is not None and c.max is not None and c.min > c.max:
            raise TuneError(_where(source, text, ["constraints", i, "min"], f"constraints[{i}]: min is above max"))
        constraints.append(Constraint(metric, c.stat, c.scenario, low=c.min, high=c.max))
    sampler = spec.search.sampler or ("tpe" if len(objectives) == 1 else "nsga2")
    if sampler == "cmaes" and len(objectives) > 1:
        raise TuneError(_where(source, text, ["search", "sampler"], "search.sampler: cmaes takes one objective"))
    if spec.certify.seed == spec.protocol.seed:
        raise TuneError(
            _where(source, text, ["certify", "seed"], "certify.seed: the held-out starts need a seed of their own")
        )
    fingerprint = {
        "scenarios": [{"name": s.name, "experiment": s.experiment.as_written()} for s in scenarios],
        "space": [vars(p) for p in space],
        "objectives": [vars(o) for o in objectives],
        "constraints": [vars(c) for c in constraints],
        "protocol": spec.protocol.model_dump(),
        "sampler": sampler,
        "search_seed": spec.search.seed,
    }
    return TuneSpec(
        name=spec.name or default_name,
        description=spec.description,
        source=source,
        scenarios=scenarios,
        space=space,
        objectives=objectives,
        constraints=constraints,
        members=spec.protocol.members,
        seed=spec.protocol.seed,
        prune=spec.protocol.prune,
        certify_best=spec.certify.best,
        certify_members=spec.certify.members,
        certify_seed=spec.certify.seed,
        certify_stability=spec.certify.stability,
        sampler=sampler,
        search_seed=spec.search.seed,
        fingerprint=json.loads(json.dumps(fingerprint, default=str)),
    )


def _scenario(item: _Scenario, i: int, source: str, base_dir: Path | None) -> Scenario:
    """A scenario validated as an experiment file is, its poles written out."""
    where = f"{source}: scenarios[{i}]"
    if isinstance(item.experiment, str) and item.experiment:
        path = Path(item.experiment)
        path = path if path.is_absolute() or base_dir is None else base_dir / path
        if not path.is_file():
            raise TuneError(f"{where}.experiment: no file {str(path)!r}")
    experiment, _, scenario_source, name = spec_experiment(
        item.experiment,
        item.overrides,
        f"{where}.experiment",
        f"{where}.overrides",
        base_dir,
        item.name or f"scenario-{i}",
    )
    return Scenario(name=item.name or name, experiment=experiment, source=scenario_source)


def _parameter(key: str, p: _Parameter, source: str, text: str | None, scenarios: list) -> Parameter:
    """A parameter whose range is valid and whose bounds every scenario accepts."""
    loc = ["space", key]
    where = f"space.{key_text(key)}"
    if not p.low < p.high:
        problem = "the range is empty (low equals high)" if p.low == p.high else "low is above high"
        raise TuneError(_where(source, text, loc, f"{where}: {problem}"))
    if p.scale == "log" and p.low <= 0:
        raise TuneError(_where(source, text, loc, f"{where}: a log scale needs low > 0, got {p.low:g}"))
    integer = p.type == "int"
    if integer and (p.low != round(p.low) or p.high != round(p.high)):
        raise TuneError(_where(source, text, loc, f"{where}: an integer parameter needs whole bounds"))
    parameter = Parameter(key, float(p.low), float(p.high), p.scale == "log", integer)
    axis = Axis(key=key, definition=None, law="uniform", low=p.low, high=p.high, integer=integer)
    for scenario in scenarios:
        try:
            check_axes([axis], scenario.experiment, f"{source}: {where}")
        except ConfigError as exc:
            raise TuneError(_where(source, text, loc, str(exc).removeprefix(f"{source}: "))) from None
        for bound in (p.low, p.high):
            data = scenario.experiment.as_written()
            probe = f"{where} = {short_repr(parameter.value(bound))} in scenario {scenario.name}"
            try:
                apply_assignment(data, [(key, parameter.value(bound))], probe)
                experiment_from_data(data, probe, scenario.name)
            except ConfigError as exc:
                message = str(exc)
                raise TuneError(_where(source, text, loc, message)) from None
    return parameter


def _metric(key: str, source: str, text: str | None, loc: list) -> tuple[str, str | None]:
    """The metric key as given and whether higher or lower is better."""
    if key.strip() == WALK_FRACTION:
        return WALK_FRACTION, "higher"
    try:
        metric, _ = parse_metric_key(key)
    except ValueError as exc:
        field_name = f"{loc[0]}[{loc[1]}].metric"
        raise TuneError(_where(source, text, loc, f"{field_name}: {exc} or {WALK_FRACTION}")) from None
    return key.strip(), metric.better


def _known_scenario(name: str | None, names: list, source: str, text: str | None, loc: list) -> None:
    if name is not None and name not in names:
        raise TuneError(
            _where(
                source,
                text,
                loc,
                f"{loc[0]}[{loc[1]}].scenario: no scenario {name!r}; the scenarios are {', '.join(names)}",
            )
        )
