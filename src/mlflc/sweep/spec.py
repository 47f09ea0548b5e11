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

"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config import (ConfigError, Experiment, experiment_from_data, format_validation_error, parse_key, read_yaml,
                      set_path)
from ..design import conjugate_layout, parse_pole, pole_text
from ..paper import DESIGNS as PAPER_DESIGNS

#: Experiment sections an axis key may address.
SECTIONS = ("robot", "gait", "controller", "simulation", "metrics", "disturbances")
MAX_DESIGNS = 2_000_000


class SweepError(ConfigError, ValueError):
    """An invalid sweep spec, option or sweep file; the message is meant for the user as is.

    A :class:`~mlflc.config.ConfigError`, like the errors of experiment files, and a
    ``ValueError``, which ``mlflc plot`` reports as invalid input.
    """


_FORM = re.compile(r"^\s*(linspace|range|uniform|loguniform)\s*\((.*)\)\s*$", re.DOTALL)

class _SpecModel(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class _Random(_SpecModel):
    n: int = Field(gt=0, le=MAX_DESIGNS)
    seed: int = Field(0, ge=0)
    axes: dict[str, Any] = Field(min_length=1)


class _Spec(_SpecModel):
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", max_length=80)
    description: str = ""
    base: Any
    overrides: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, Any] | None = None
    random: _Random | None = None
    designs: list[Any] = Field(default_factory=list)


class _NamedDesign(_SpecModel):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", max_length=100)
    poles: list[Any] | None = Field(None, min_length=5, max_length=5)
    settings: dict[str, Any] = Field(default_factory=dict, alias="set")


@dataclass(frozen=True)
class Axis:
    """One swept setting.

    Attributes
    ----------
    key : str
        ``poles.real``, ``poles.real[k]``, ``poles.pairs[k].re|im`` or a dotted experiment key.
    definition : object
        The value list or form as written (kept in the stored spec).
    values : tuple
        Grid values, or the choices of a random list axis.
    law : str
        ``values``, ``uniform`` or ``loguniform``.
    low, high : float
        Bounds of a uniform or log-uniform axis.
    text : bool
        The values are strings.
    integer : bool
        Every value is a whole number written without a decimal point (kept an ``int``).
    """

    key: str
    definition: Any
    values: tuple = ()
    law: str = "values"
    low: float = math.nan
    high: float = math.nan
    text: bool = False
    integer: bool = False

    @property
    def is_pole(self) -> bool:
        return self.key.startswith("poles.")

    def python(self, value):
        """A stored value as the Python value an experiment file would hold."""
        if self.text:
            return str(value)
        return int(round(float(value))) if self.integer else float(value)

    def probes(self):
        """The values checked against the base before the sweep runs."""
        return self.values if self.law == "values" else (self.low, self.high)


def _pole_target(parts):
    """``('real', k)`` or ``('pair', k, 're' | 'im')`` for a pole-axis key, else None."""
    if parts == ["poles", "real"]:
        return ("real", 0)
    if len(parts) == 3 and parts[:2] == ["poles", "real"] and isinstance(parts[2], int):
        return ("real", parts[2])
    if len(parts) == 4 and parts[:2] == ["poles", "pairs"] and isinstance(parts[2], int) and parts[3] in ("re", "im"):
        return ("pair", parts[2], parts[3])
    return None


def _layout_text(poles, reals, pairs) -> str:
    parts = [f"poles.real[{k}] = {poles[i].real:g}" for k, i in enumerate(reals)]
    parts += [f"poles.pairs[{k}] = {poles[p].real:g}±{abs(poles[p].imag):g}j" for k, (p, _) in enumerate(pairs)]
    return ", ".join(parts)


def apply_assignment(data: dict, assignment, where: str) -> None:
    """Apply ``[(key, value), ...]`` to raw experiment data; pole keys move real poles or whole pairs."""
    layout = None
    for key, value in assignment:
        parts = parse_key(key)
        target = _pole_target(parts) if parts[0] == "poles" else None
        if target is None:
            try:
                set_path(data, parts, value, key)
            except ValueError as exc:
                raise SweepError(f"{where}: {exc}") from None
            continue
        controller = data.get("controller") or {}
        if layout is None:
            try:
                poles = [parse_pole(p) for p in controller.get("poles") or []]
                layout = conjugate_layout(poles)
            except ValueError as exc:
                raise SweepError(f"{where}: controller.poles: {exc}") from None
            if not poles:
                raise SweepError(f"{where}: {key}: the design has no controller.poles to move")
            data["controller"]["poles"] = poles
        reals, pairs = layout
        if target[0] == "real":
            if target[1] >= len(reals):
                raise SweepError(f"{where}: {key}: the design has {len(reals)} real pole(s) "
                                 f"({_layout_text(poles, reals, pairs)})")
            poles[reals[target[1]]] = complex(float(value), 0.0)
        else:
            if target[1] >= len(pairs):
                raise SweepError(f"{where}: {key}: the design has {len(pairs)} conjugate pair(s) "
                                 f"({_layout_text(poles, reals, pairs)})")
            positive, negative = pairs[target[1]]
            z = poles[positive]
            z = complex(float(value), z.imag) if target[2] == "re" else complex(z.real, float(value))
            poles[positive], poles[negative] = z, z.conjugate()


def _number(text: str, where: str) -> Decimal:
    try:
        value = Decimal(text.strip())
    except InvalidOperation:
        raise SweepError(f"{where}: {text.strip()!r} is not a number") from None
    if not value.is_finite():
        raise SweepError(f"{where}: {text.strip()!r} is not a finite number")
    return value


def _form(law: str, args_text: str, mode: str, where: str) -> dict:
    allowed = ("linspace", "range") if mode == "grid" else ("uniform", "loguniform")
    if law not in allowed:
        other = "random" if mode == "grid" else "grid"
        raise SweepError(f"{where}: {law}(...) belongs in a {other} sweep; in {mode}: use "
                         f"{' or '.join(a + '(...)' for a in allowed)} or a list of values")
    texts = args_text.split(",")
    numbers = [_number(a, where) for a in texts]
    if law == "linspace":
        if len(numbers) != 3 or numbers[2] != numbers[2].to_integral_value() or numbers[2] < 1:
            raise SweepError(f"{where}: write linspace(a, b, n) with a whole n >= 1")
        values = np.linspace(float(numbers[0]), float(numbers[1]), int(numbers[2]))
        return {"values": tuple(float(v) for v in values)}
    if law == "range":
        if len(numbers) not in (2, 3):
            raise SweepError(f"{where}: write range(a, b, step) (or range(a, b) for step 1)")
        start, stop = numbers[0], numbers[1]
        step = numbers[2] if len(numbers) == 3 else Decimal(1)
        if step == 0:
            raise SweepError(f"{where}: range step must not be 0")
        count = max(0, math.ceil((stop - start) / step))
        if count == 0:
            raise SweepError(f"{where}: range({', '.join(t.strip() for t in texts)}) is empty (b is excluded)")
        if count > MAX_DESIGNS:
            raise SweepError(f"{where}: range(...) has {count} values, more than {MAX_DESIGNS}")
        # Decimal arithmetic: range(0.1, 0.4, 0.1) is 0.1, 0.2, 0.3, not 0.30000000000000004.
        integer = all(re.fullmatch(r"\s*[-+]?\d+\s*", t) for t in texts)
        values = [start + k * step for k in range(count)]
        return {"values": tuple(int(v) if integer else float(v) for v in values), "integer": integer}
    if len(numbers) != 2 or not numbers[0] < numbers[1]:
        raise SweepError(f"{where}: write {law}(low, high) with low < high")
    if law == "loguniform" and numbers[0] <= 0:
        raise SweepError(f"{where}: loguniform needs low > 0")
    return {"law": law, "low": float(numbers[0]), "high": float(numbers[1])}


def _scalar(value, where: str):
    """An axis value: a number, or a string (numeric strings such as YAML's '1e-3' become numbers)."""
    if isinstance(value, bool) or value is None or not isinstance(value, (int, float, str)):
        raise SweepError(f"{where}: axis values must be numbers or strings, got {value!r} "
                         "(to sweep a list, sweep its items, e.g. controller.gains[0])")
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    if isinstance(value, float) and not math.isfinite(value):
        raise SweepError(f"{where}: {value!r} is not a finite number")
    return value


def _parse_axis(key, definition, mode: str, where: str) -> Axis:
    key = str(key).strip()
    try:
        parts = parse_key(key)
    except ValueError:
        raise SweepError(f"{where}: malformed key {key!r}; write it like controller.gains[0] "
                         "or poles.pairs[0].re") from None
    if parts[0] == "poles":
        if _pole_target(parts) is None:
            raise SweepError(f"{where}: unknown pole axis {key!r}; pole axes are poles.real, poles.real[k], "
                             "poles.pairs[k].re and poles.pairs[k].im")
    elif parts[0] not in SECTIONS:
        raise SweepError(f"{where}: {key!r} is not an axis: use a pole axis (poles.real, poles.pairs[k].re|im) "
                         f"or a dotted experiment key under {', '.join(SECTIONS)}")
    elif len(parts) == 1:
        raise SweepError(f"{where}: {key!r} is a whole section; sweep one of its values, e.g. {key}.<field>")
    if isinstance(definition, str) and (match := _FORM.match(definition)):
        fields = _form(match.group(1), match.group(2), mode, where)
        return Axis(key=key, definition=definition, law=fields.get("law", "values"), values=fields.get("values", ()),
                    low=fields.get("low", math.nan), high=fields.get("high", math.nan),
                    integer=fields.get("integer", False))
    raw_values = definition if isinstance(definition, list) else [definition]
    if not raw_values:
        raise SweepError(f"{where}: no values")
    values = tuple(_scalar(v, where) for v in raw_values)
    text = any(isinstance(v, str) for v in values)
    if text and not all(isinstance(v, str) for v in values):
        raise SweepError(f"{where}: values mix numbers and text: {list(values)}")
    if text and parts[0] == "poles":
        raise SweepError(f"{where}: pole axes take numbers (real or imaginary parts, 1/s), got {list(values)}")
    integer = not text and all(isinstance(v, int) for v in values)
    return Axis(key=key, definition=definition, values=values, text=text, integer=integer)


def _check_axes(axes, base: Experiment, where: str) -> None:
    pole_axes = [a for a in axes if a.is_pole]
    if not pole_axes:
        return
    if base.controller.poles is None:
        raise SweepError(f"{where}: pole axes need a base designed by controller.poles (it gives scaling_factors)")
    seen = {}
    for axis in pole_axes:
        target = _pole_target(parse_key(axis.key))
        if target in seen:
            raise SweepError(f"{where}: {axis.key} and {seen[target]} are the same axis")
        seen[target] = axis.key
    clash = [a.key for a in axes if a.key.startswith(("controller.poles", "controller.scaling_factors"))]
    if clash:
        raise SweepError(f"{where}: {clash[0]} cannot be swept together with pole axes; "
                         "use poles.real[k] and poles.pairs[k].re|im")


def _value_at(experiment: Experiment, axis: Axis):
    """The value a resolved experiment has for an axis (NaN or '' when it has none)."""
    missing = "" if axis.text else math.nan
    parts = parse_key(axis.key)
    if axis.is_pole:
        poles = experiment.controller.poles
        if poles is None:
            return missing
        reals, pairs = conjugate_layout([complex(p) for p in poles])
        target = _pole_target(parts)
        if target[0] == "real":
            return poles[reals[target[1]]].real if target[1] < len(reals) else missing
        if target[1] >= len(pairs):
            return missing
        z = poles[pairs[target[1]][0]]
        return z.real if target[2] == "re" else z.imag
    node: Any = experiment.to_dict()
    for part in parts:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return missing
    if axis.text:
        return node if isinstance(node, str) else missing
    return float(node) if isinstance(node, (int, float)) and not isinstance(node, bool) else missing


def _parse_set(item: str, spec_data: dict) -> None:
    """Apply one ``--set KEY=VALUES`` to the raw spec (a grid axis, or a random one in a random sweep)."""
    where = f"--set {item!r}"
    if "=" not in item:
        raise SweepError(f"{where}: expected KEY=VALUES, e.g. 'poles.real=linspace(-1,-0.1,10)'")
    key, text = (s.strip() for s in item.split("=", 1))
    if not key or not text:
        raise SweepError(f"{where}: expected KEY=VALUES, e.g. 'poles.real=linspace(-1,-0.1,10)'")
    if _FORM.match(text):
        value = text
    else:
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise SweepError(f"{where}: VALUES must be a form such as linspace(a, b, n) or YAML, "
                             "e.g. [1000, 1500]") from None
    if isinstance(spec_data.get("random"), dict):
        axes = spec_data["random"].setdefault("axes", {})
    else:
        if spec_data.get("grid") is None:
            spec_data["grid"] = {}
        axes = spec_data["grid"]
    if not isinstance(axes, dict):
        raise SweepError(f"{where}: the spec's axes are not a mapping")
    axes[key] = value


@dataclass
class SweepPlan:
    """A validated sweep: the base, its axes, the named designs and every row's values.

    Rows ``0 … len(named) − 1`` are the named designs, the others the grid points (C order,
    the last axis fastest) or the random samples. Build one with :func:`load_spec`.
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
        return len(self.named) + (int(np.prod(self.grid_shape)) if self.mode == "grid" else
                                  self.spec["random"]["n"] if self.mode == "random" else 0)

    def assignment(self, row: int) -> list:
        """``[(key, value), ...]`` that turn the base into the design of ``row``."""
        if row < len(self.named):
            return _named_assignment(self.named[row])
        return [(a.key, a.python(self.axis_values[a.key][row])) for a in self.axes]

    def design_name(self, row: int) -> str:
        return self.named[row]["name"] if row < len(self.named) else f"{self.name}-row{row}"

    def experiment(self, row: int, assignment=None) -> Experiment:
        """The validated experiment of one row (``assignment`` replaces the planned values)."""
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
    out = []
    for i, item in enumerate(items):
        where = f"{source}: designs[{i}]"
        if isinstance(item, str):
            if item not in PAPER_DESIGNS:
                raise SweepError(f"{where}: unknown design {item!r}; the paper's designs are "
                                 f"{', '.join(PAPER_DESIGNS)} (or give a mapping with name and poles)")
            entry = {"name": item, "poles": [pole_text(z) for z in PAPER_DESIGNS[item]], "set": {}}
        elif isinstance(item, dict):
            try:
                model = _NamedDesign.model_validate(item)
            except ValidationError as exc:
                raise SweepError(format_validation_error(where, exc)) from None
            settings = {}
            for key, value in model.settings.items():
                axis = _parse_axis(key, value, "grid", f"{where}.set.{key}")
                if axis.key.startswith("controller.poles"):
                    raise SweepError(f"{where}.set: give the design's poles as poles: [...], not {axis.key}")
                settings[axis.key] = value
            entry = {"name": model.name, "poles": model.poles, "set": settings}
        else:
            raise SweepError(f"{where}: a design is a name ({', '.join(PAPER_DESIGNS)}) or a mapping "
                             "with name, poles and set")
        if any(e["name"] == entry["name"] for e in out):
            raise SweepError(f"{where}: design {entry['name']!r} is listed twice")
        out.append(entry)
    return out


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
    """Validate raw spec data into a :class:`SweepPlan` (``base_dir`` resolves a relative base path)."""
    if not isinstance(data, dict):
        raise SweepError(f"{source}: a sweep spec is a mapping with base and grid or random")
    data = copy.deepcopy(data)
    for item in sets:
        _parse_set(item, data)
    try:
        spec = _Spec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(format_validation_error(source, exc)) from None
    if spec.grid is not None and spec.random is not None:
        raise SweepError(f"{source}: give grid or random, not both")
    name = spec.name or default_name
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name or ""):
        raise SweepError(f"{source}: name: the sweep needs a name of letters, digits, '.', '_' and '-'")
    name = name[:80]

    if not isinstance(spec.base, (str, dict)) or not spec.base:
        raise SweepError(f"{source}: base: give the path of an experiment file or an inline experiment mapping")
    if isinstance(spec.base, str):
        base_path = Path(spec.base)
        if not base_path.is_absolute() and base_dir is not None:
            base_path = base_dir / base_path
        base_data = read_yaml(base_path)
        base_source, base_name = str(base_path), base_path.stem
    else:
        base_data, base_source, base_name = copy.deepcopy(spec.base), f"{source}: base", name
    if not isinstance(base_data, dict):
        raise SweepError(f"{base_source}: the base experiment must be a mapping of sections")
    for key, value in spec.overrides.items():
        try:
            set_path(base_data, parse_key(key), value, key)
        except ValueError as exc:
            raise SweepError(f"{source}: overrides.{key}: {exc}") from None
    base_data.setdefault("name", base_name)
    base = experiment_from_data(copy.deepcopy(base_data), base_source, base_name)
    if base.controller.poles is not None and base.controller.scaling_factors is None:
        # Explicit poles, so that pole axes and named designs start from what the base resolves to.
        controller = base_data.get("controller") or {}
        controller["poles"] = [pole_text(z) for z in base.controller.poles]
        base_data["controller"] = controller

    mode = "grid" if spec.grid is not None else "random" if spec.random is not None else "designs"
    definitions = spec.grid if mode == "grid" else spec.random.axes if mode == "random" else {}
    axes = [_parse_axis(k, v, mode, f"{source}: {mode}.{k}") for k, v in definitions.items()]
    _check_axes(axes, base, source)
    for axis in axes:
        for value in axis.probes():
            probe = copy.deepcopy(base_data)
            where = f"{source}: {mode}.{axis.key} = {value!r}"
            apply_assignment(probe, [(axis.key, axis.python(value))], where)
            experiment_from_data(probe, where, base_name)
    named = _named_designs(spec.designs, source)
    if mode == "designs" and not named:
        raise SweepError(f"{source}: nothing to run: give grid, random or designs")

    normalized = {"name": name, "description": spec.description, "base": base_data}
    if mode == "grid":
        normalized["grid"] = {a.key: a.definition for a in axes}
    elif mode == "random":
        normalized["random"] = {"n": spec.random.n, "seed": spec.random.seed,
                                "axes": {a.key: a.definition for a in axes}}
    normalized["designs"] = named
    grid_shape = tuple(len(a.values) for a in axes) if mode == "grid" else ()
    n_swept = int(np.prod(grid_shape, dtype=object)) if mode == "grid" else spec.random.n if mode == "random" else 0
    if n_swept + len(named) > MAX_DESIGNS:
        raise SweepError(f"{source}: {n_swept + len(named)} designs is more than {MAX_DESIGNS}")
    plan = SweepPlan(
        name=name, description=spec.description, source=source, mode=mode, axes=axes, named=named, base=base,
        base_data=base_data, spec=normalized,
        spec_sha256=_sha256({k: v for k, v in normalized.items() if k != "description"}),
        grid_shape=grid_shape, seed=spec.random.seed if mode == "random" else None, axis_values={},
    )
    plan.axis_values = _expand(plan)
    return plan


def _expand(plan: SweepPlan) -> dict:
    """Every row's value of every axis: named designs first, then the grid or the samples."""
    m = len(plan.named)
    named_experiments = [plan.experiment(row) for row in range(m)]
    n_swept = plan.n_rows - m
    rng = np.random.default_rng(plan.seed) if plan.mode == "random" else None
    columns = {}
    for i, axis in enumerate(plan.axes):
        column = np.empty(plan.n_rows, dtype=object if axis.text else float)
        column[:m] = [_value_at(e, axis) for e in named_experiments]
        if plan.mode == "grid":
            inner = int(np.prod(plan.grid_shape[i + 1:]))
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


