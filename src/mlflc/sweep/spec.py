"""Sweep specs: the base experiment, the swept axes and the named designs of a sweep.

The MLFLC is designed by choosing the five poles of its switching surface (Tu & Lee 2004,
Sections V–VI; E4 in ``docs/paper-notes.md``): the paper compares four designs by hand
(Table 2, Figs. 7–10). A sweep runs a whole family of designs and records the metrics of
``mlflc run`` for each.

Sweep spec
----------
A YAML file, validated like experiment files (every error names the file and the field)::

    name: poles_grid                        # names the output file (default: the spec's stem)
    description: around the Fig. 9 design
    base: ../paper/fig09_small_error.yaml   # an experiment file (relative to this spec) or a mapping
    overrides: {simulation.duration: 5}     # optional fixed changes to the base, KEY: VALUE
    grid:                                   # the product of the axes (the last one varies fastest)
      poles.pairs[0].re: linspace(-9, -1, 9)   # n values from a to b, both included
      poles.pairs[1].re: range(1, 10, 1)       # a, a + step, ... with b excluded, as in Python
      poles.real: [-1.0, -0.5, -0.1794]        # a list; a single value is an axis of one value
    designs: [table2_pole_0.2, table2_pole_1.0, fig07_large_error, fig09_small_error]

or, instead of ``grid``, n random samples (the same seed gives the same designs)::

    random:
      n: 500
      seed: 1                               # default 0
      axes:
        poles.real: uniform(-1.5, -0.05)
        controller.gains[0]: loguniform(500, 5000)
        simulation.impact: [none, rigid]    # a list: one of its values at random

Axes. The base's poles are its real poles and its conjugate pairs, in their order of
appearance; for Fig. 9's ``[-0.1794, -6+5j, -6-5j, 6+5j, 6-5j]`` that is ``poles.real``
(−0.1794), ``poles.pairs[0]`` (−6 ± 5j) and ``poles.pairs[1]`` (6 ± 5j). ``poles.real[k]``,
``poles.pairs[k].re`` and ``poles.pairs[k].im`` set one of them; changing a pair's real or
imaginary part moves both members, so a pair stays a pair. Any other dotted key of an
experiment file is an axis too (``controller.gains[0]``, ``simulation.control_period``,
``disturbances[0].mass_kg``, ``gait.schedule[0].T_m``); values are numbers or strings.
``mlflc sweep-poles SPEC --set KEY=VALUES`` adds or replaces an axis (``VALUES`` in any of
the forms above). Named designs (a name of :data:`mlflc.paper.DESIGNS`, or a mapping
``{name, poles, set: {KEY: VALUE}}``) are the base with their own poles and settings; the
swept axes do not apply to them. They are always included, as the first rows.

Each axis value is validated against the base before anything runs (a bad spec is refused,
exit 2); a combination that is invalid only together is recorded with status ``invalid``.

Limits: at most :data:`~mlflc.sweep.axes.MAX_DESIGNS` designs in all (the grid's size is the
product of its axes' lengths, computed before any value is checked), ``random.n`` as many,
``random.seed`` a whole number in [0, 2**63) (the sweep file stores it as int64), and the
limits of experiment files (:mod:`mlflc.config`, :mod:`mlflc.rawdata`) for the spec itself.

"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError

from ..config import (
    NAME_PATTERN,
    Count,
    Experiment,
    Integer,
    Name,
    Section,
    Text,
    experiment_from_data,
    format_validation_error,
    read_yaml,
)
from ..design import pole_text
from ..paper import DESIGNS as PAPER_DESIGNS
from ..rawdata import key_text, parse_key, set_path, short_repr
from .axes import (
    MAX_DESIGNS,
    Axis,
    SweepError,
    apply_assignment,
    check_axes,
    parse_axis,
    parse_set,
    value_at,
)

__all__ = ["Axis", "SweepError", "SweepPlan", "apply_assignment", "load_spec", "plan_from_data"]


#: Seeds are stored as int64 in the sweep file.
SEED_LIMIT = 2**63


class _Random(Section):
    n: Annotated[Count, Field(le=MAX_DESIGNS)]
    seed: Annotated[Integer, Field(ge=0, lt=SEED_LIMIT)] = 0
    axes: dict[str, Any] = Field(min_length=1)


class _Spec(Section):
    name: Annotated[Name, Field(max_length=80)] | None = None
    description: Text = ""
    base: Any
    overrides: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, Any] | None = None
    random: _Random | None = None
    designs: list[Any] = Field(default_factory=list)


class _NamedDesign(Section):
    name: Name
    poles: list[Any] | None = Field(None, min_length=5, max_length=5)
    settings: dict[str, Any] = Field(default_factory=dict, alias="set")


@dataclass
class SweepPlan:
    """A validated sweep: the base, its axes, the named designs and every row's values.

    Rows ``0 … len(named) − 1`` are the named designs, the others the grid points (C order,
    the last axis fastest) or the random samples. Build one with :func:`load_spec`.

    Attributes
    ----------
    name : str
        The sweep's name (its file's).
    description : str
        Free text of the spec.
    source : str
        The spec file, for messages.
    mode : str
        ``grid``, ``random`` or ``designs`` (named designs only).
    axes : list of Axis
        The swept settings.
    named : list of dict
        The named designs, each with its ``name``.
    base : mlflc.config.Experiment
        The validated base experiment.
    base_data : dict
        Its raw data, that each row's experiment starts from.
    spec : dict
        The normalized spec, as the sweep file stores it.
    spec_sha256 : str
        Its hash.
    grid_shape : tuple of int
        Values per axis of a grid.
    seed : int or None
        Seed of a random sweep.
    axis_values : dict of str to ndarray
        Each axis's value per row.
    """

    name: str
    description: str
    source: str
    mode: str
    axes: list
    named: list
    base: Experiment
    base_data: dict
    spec: dict
    spec_sha256: str
    grid_shape: tuple
    seed: int | None
    axis_values: dict = field(repr=False)

    @property
    def n_rows(self) -> int:
        """Rows of the sweep: the named designs, then the grid's points or the random samples."""
        return len(self.named) + (
            int(np.prod(self.grid_shape))
            if self.mode == "grid"
            else self.spec["random"]["n"]
            if self.mode == "random"
            else 0
        )

    def assignment(self, row: int) -> list:
        """``[(key, value), ...]`` that turn the base into the design of ``row``.

        Parameters
        ----------
        row : int
            The row.

        Returns
        -------
        list of (str, object)
            Axis keys and values, or a named design's settings.
        """
        if row < len(self.named):
            return _named_assignment(self.named[row])
        return [(a.key, a.python(self.axis_values[a.key][row])) for a in self.axes]

    def design_name(self, row: int) -> str:
        """The name of the design of ``row``: a named design's own, else ``<sweep>-row<row>``.

        Parameters
        ----------
        row : int
            The row.

        Returns
        -------
        str
            The name.
        """
        return self.named[row]["name"] if row < len(self.named) else f"{self.name}-row{row}"

    def variant(self, row: int):
        """The design of ``row`` as a variant of the base (:mod:`mlflc.batch.variants`).

        Parameters
        ----------
        row : int
            The row.

        Returns
        -------
        mlflc.batch.variants.Variant
            Its assignment as the changes (applied by :func:`mlflc.sweep.axes.apply_assignment`),
            labelled with the row and the design's name.
        """
        from ..batch.variants import Variant

        return Variant(changes=tuple(self.assignment(row)), label=f"row {row} ({self.design_name(row)})")

    def experiment(self, row: int, assignment=None) -> Experiment:
        """The validated experiment of one row (``assignment`` replaces the planned values).

        Parameters
        ----------
        row : int
            The row.
        assignment : sequence of (str, object), optional
            Keys and values to apply instead of the row's.

        Returns
        -------
        mlflc.config.Experiment
            The experiment, named :meth:`design_name`.
        """
        data = copy.deepcopy(self.base_data)
        name = self.design_name(row)
        data["name"] = name
        data["description"] = f"row {row} of sweep {self.name}"
        where = f"{self.source}: row {row} ({name})"
        apply_assignment(data, self.assignment(row) if assignment is None else assignment, where)
        return experiment_from_data(data, where, name)


def _named_assignment(named: dict) -> list:
    out = []
    if named["poles"] is not None:
        # A named design is designed by its poles even when the base gives scaling factors.
        out += [("controller.scaling_factors", None), ("controller.poles", list(named["poles"]))]
    return out + list(named["set"].items())


def _named_designs(items, source: str) -> list:
    out: list[dict] = []
    for i, item in enumerate(items):
        where = f"{source}: designs[{i}]"
        if isinstance(item, str):
            if item not in PAPER_DESIGNS:
                raise SweepError(
                    f"{where}: unknown design {short_repr(item)}; the paper's designs are "
                    f"{', '.join(PAPER_DESIGNS)} (or give a mapping with name and poles)"
                )
            entry: dict[str, Any] = {"name": item, "poles": [pole_text(z) for z in PAPER_DESIGNS[item]], "set": {}}
        elif isinstance(item, dict):
            try:
                model = _NamedDesign.model_validate(item)
            except ValidationError as exc:
                raise SweepError(format_validation_error(where, exc)) from None
            settings = {}
            for key, value in model.settings.items():
                axis = parse_axis(key, value, "grid", f"{where}.set.{key_text(key)}")
                if axis.key.startswith("controller.poles"):
                    raise SweepError(f"{where}.set: give the design's poles as poles: [...], not {axis.key}")
                settings[axis.key] = value
            entry = {"name": model.name, "poles": model.poles, "set": settings}
        else:
            raise SweepError(
                f"{where}: a design is a name ({', '.join(PAPER_DESIGNS)}) or a mapping with name, poles and set"
            )
        if any(e["name"] == entry["name"] for e in out):
            raise SweepError(f"{where}: design {entry['name']!r} is listed twice")
        out.append(entry)
    return out


def spec_experiment(entry, overrides: dict, where: str, overrides_where: str, base_dir: Path | None, name: str):
    """The experiment a spec names (a sweep's base, a tune scenario), its poles written out.

    With explicit poles, pole keys (:func:`mlflc.sweep.axes.apply_assignment`) move what the
    experiment resolves to; changes are made to its data as written (``as_written``).

    Parameters
    ----------
    entry : str or dict
        An experiment file's path (relative to ``base_dir``) or an inline mapping.
    overrides : dict
        ``KEY: VALUE`` changes, applied to the data first.
    where, overrides_where : str
        The entry and its overrides, for the messages.
    base_dir : pathlib.Path or None
        The folder a relative path is read from.
    name : str
        An inline experiment's name, where it gives none.

    Returns
    -------
    experiment : mlflc.config.Experiment
    data : dict
        Its data, with its poles written.
    source : str
        The file, or ``where``.
    name : str
        Its name by default (the file's stem).

    Raises
    ------
    SweepError
        A missing path, a mapping that is not one, an override that cannot be set, an invalid experiment.
    """
    if not isinstance(entry, (str, dict)) or not entry:
        raise SweepError(f"{where}: give the path of an experiment file or an inline experiment mapping")
    if isinstance(entry, str):
        path = Path(entry)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        data, source, name = read_yaml(path), str(path), path.stem
    else:
        data, source = copy.deepcopy(entry), where
    if not isinstance(data, dict):
        raise SweepError(f"{source}: the experiment must be a mapping of sections")
    for key, value in overrides.items():
        try:
            set_path(data, parse_key(key), value, key)
        except ValueError as exc:
            raise SweepError(f"{overrides_where}: {exc}") from None
    data.setdefault("name", name)
    experiment = experiment_from_data(copy.deepcopy(data), source, name)
    if experiment.controller.poles is not None and experiment.controller.scaling_factors is None:
        controller = data.get("controller") or {}
        controller["poles"] = [pole_text(z) for z in experiment.controller.poles]
        data["controller"] = controller
        experiment = experiment_from_data(copy.deepcopy(data), source, name)
    return experiment, data, source, name


def _sha256(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()


def load_spec(path, sets=()) -> SweepPlan:
    """Load and validate a sweep spec.

    Parameters
    ----------
    path : str or Path
        The YAML spec (see the module docstring).
    sets : sequence of str, optional
        ``KEY=VALUES`` items that add or replace axes (``--set``).

    Returns
    -------
    SweepPlan

    Raises
    ------
    ConfigError
        With one readable message naming the file, the field and what was expected.
    """
    path = Path(path)
    return plan_from_data(read_yaml(path), str(path), path.parent, path.stem, sets)


def plan_from_data(data, source: str, base_dir: Path | None, default_name: str, sets=()) -> SweepPlan:
    """Validate raw spec data into a :class:`SweepPlan` (``base_dir`` resolves a relative base path).

    Parameters
    ----------
    data : dict
        The spec as parsed from YAML.
    source : str
        The spec file, for the messages.
    base_dir : pathlib.Path or None
        The folder a relative ``base`` path is read from.
    default_name : str
        The sweep's name where the spec gives none.
    sets : sequence of str, optional
        ``--set KEY=VALUES`` items applied to the spec first (:func:`mlflc.sweep.axes.parse_set`).

    Returns
    -------
    SweepPlan
        The plan.

    Raises
    ------
    SweepError
        What the spec's validation refuses.
    """
    if not isinstance(data, dict):
        raise SweepError(f"{source}: a sweep spec is a mapping with base and grid or random")
    data = copy.deepcopy(data)
    for item in sets:
        try:
            parse_set(item, data)
        except SweepError as exc:
            raise SweepError(f"{source}: {exc}") from None
    try:
        spec = _Spec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(format_validation_error(source, exc)) from None
    if spec.grid is not None and spec.random is not None:
        raise SweepError(f"{source}: give grid or random, not both")
    name = spec.name or default_name
    if not re.fullmatch(NAME_PATTERN, name or ""):
        raise SweepError(f"{source}: name: the sweep needs a name of letters, digits, '.', '_' and '-'")
    name = name[:80]

    base, base_data, _, base_name = spec_experiment(
        spec.base, spec.overrides, f"{source}: base", f"{source}: overrides", base_dir, name
    )

    random = spec.random
    if spec.grid is not None:
        mode, definitions = "grid", spec.grid
    elif random is not None:
        mode, definitions = "random", random.axes
    else:
        mode, definitions = "designs", {}
    axes = [parse_axis(k, v, mode, f"{source}: {mode}.{key_text(k)}") for k, v in definitions.items()]
    # The size first: checking every value of a grid too large to run would take minutes.
    grid_shape = tuple(len(a.values) for a in axes) if mode == "grid" else ()
    n_swept = math.prod(grid_shape) if mode == "grid" else random.n if random is not None else 0
    if n_swept + len(spec.designs) > MAX_DESIGNS:
        shape = f"a grid of {' x '.join(map(str, grid_shape))} = " if mode == "grid" else ""
        named_count = f" + {len(spec.designs)} named" if spec.designs else ""
        raise SweepError(f"{source}: {shape}{n_swept} designs{named_count} is more than {MAX_DESIGNS}")
    check_axes(axes, base, source)
    for axis in axes:
        for value in axis.probes():
            probe = copy.deepcopy(base_data)
            where = f"{source}: {mode}.{key_text(axis.key)} = {short_repr(value)}"
            apply_assignment(probe, [(axis.key, axis.python(value))], where)
            experiment_from_data(probe, where, base_name)
    named = _named_designs(spec.designs, source)
    if mode == "designs" and not named:
        raise SweepError(f"{source}: nothing to run: give grid, random or designs")

    normalized = {"name": name, "description": spec.description, "base": base_data}
    if mode == "grid":
        normalized["grid"] = {a.key: a.definition for a in axes}
    elif random is not None:
        normalized["random"] = {
            "n": random.n,
            "seed": random.seed,
            "axes": {a.key: a.definition for a in axes},
        }
    normalized["designs"] = named
    plan = SweepPlan(
        name=name,
        description=spec.description,
        source=source,
        mode=mode,
        axes=axes,
        named=named,
        base=base,
        base_data=base_data,
        spec=normalized,
        spec_sha256=_sha256({k: v for k, v in normalized.items() if k != "description"}),
        grid_shape=grid_shape,
        seed=random.seed if random is not None else None,
        axis_values={},
    )
    plan.axis_values = _expand(plan)
    return plan


def _expand(plan: SweepPlan) -> dict:
    """Every row's value of every axis: named designs first, then the grid or the samples."""
    m = len(plan.named)
    named_experiments = [plan.experiment(row) for row in range(m)]
    n_swept = plan.n_rows - m
    rng = np.random.default_rng(plan.seed)
    columns = {}
    for i, axis in enumerate(plan.axes):
        column = np.empty(plan.n_rows, dtype=object if axis.text else float)
        column[:m] = [value_at(e, axis) for e in named_experiments]
        if plan.mode == "grid":
            inner = int(np.prod(plan.grid_shape[i + 1 :]))
            outer = int(np.prod(plan.grid_shape[:i]))
            column[m:] = np.tile(np.repeat(np.array(axis.values, dtype=column.dtype), inner), outer)
        elif axis.law == "uniform":
            column[m:] = rng.uniform(axis.low, axis.high, n_swept)
        elif axis.law == "loguniform":
            column[m:] = np.exp(rng.uniform(math.log(axis.low), math.log(axis.high), n_swept))
        else:
            column[m:] = np.array(axis.values, dtype=column.dtype)[rng.integers(0, len(axis.values), n_swept)]
        columns[axis.key] = column
    return columns
