"""Pole sweeps: many controller designs of one experiment, run in parallel, into one HDF5 file.

The MLFLC is designed by choosing the five poles of its switching surface (Tu & Lee 2004,
Sections V–VI; ERRATA E4): the paper compares four designs by hand (Table 2, Figs. 7–10). A
sweep runs a whole family of designs and records the metrics of ``mlflc run`` for each.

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
the forms above). Named designs (a name of :data:`mlflc.design.PAPER_DESIGNS`, or a mapping
``{name, poles, set: {KEY: VALUE}}``) are the base with their own poles and settings; the
swept axes do not apply to them. They are always included, as the first rows.

Each axis value is validated against the base before anything runs (a bad spec is refused,
exit 2); a combination that is invalid only together is recorded with status ``invalid``.

Sweep file
----------
``<out>/<name>.h5``, written as ``<name>.h5.partial`` and renamed when every design is done;
one row per design, ``design`` (0 … n−1) being a dimension scale, so that
``xarray.open_dataset(path, engine="h5netcdf")`` gives a Dataset indexed by design::

    /                       attrs: kind = "mlflc-sweep", format_version, name, mode (grid |
                            random | designs), axes (JSON), grid_shape, n_named, seed,
                            spec_yaml, spec_sha256, base_config_yaml, base_config_sha256,
                            mlflc_version, versions (JSON), git_commit, created_utc,
                            finished_utc, sessions (JSON: one entry per invocation)
    /design /pole /link /motor     dimension scales: rows; 0–4; stance, torso, swing;
                                   ankle, hip_torso, hip_swing
    /name                   (n,)   the named design's name, "" for swept rows
    /<axis key>             (n,)   every swept value, e.g. /poles.real, /controller.gains[0]
                                   (for named designs: their own value of that setting)
    /poles_re /poles_im     (n, 5) 1/s, the design's poles
    /performance_index /steps /distance /mean_speed /energy /wall_time /steps_per_second
                            (n,)   the scalar metrics of ``mlflc run`` (:mod:`mlflc.metrics`)
    /rms_error_deg /max_error_deg /rise_time   (n, 3) per link;  /peak_torque (n, 3) per motor
    /rk4_steps /t_end       (n,)   integration steps taken; simulated time reached, s
    /status                 (n,)   int8: −1 pending, 0 completed, 1 fell, 2 diverged,
                                   3 error (the design raised), 4 invalid (attributes
                                   ``legend``, and CF ``flag_values`` / ``flag_meanings``)
    /message                (n,)   why a design fell, diverged, raised or is invalid

All metric columns are float64 (``steps`` too), NaN for pending, ``error`` and ``invalid``
rows; a design that fell or diverged has the metrics of its run up to that moment. No time
series are stored (``simulation.record_every`` does not apply); :func:`experiment_from_row`
rebuilds one design for ``mlflc run --from-sweep`` to re-run with its series.

Running
-------
:func:`run_sweep` sends batches of designs to a local pool of worker processes (one per core,
started once with the kernel loaded, single-threaded numerics; see :func:`_start_method`) or
to a Dask cluster (``scheduler`` = ``tcp://HOST:PORT``, or ``local-dask`` for a LocalCluster on
127.0.0.1). Workers return arrays; only the client writes the file, and at most two batches
per worker are in flight.
Finished rows are flushed to the ``.partial`` file batch by batch, the status last, so a
sweep stopped in any way (Ctrl-C, a killed client, a lost worker) continues with
``resume=True`` without redoing them; resuming is refused when the spec or the base changed.
A local worker that dies takes its pool with it: the pool is restarted (five times at most)
and the unfinished batches are retried (twice at most, then recorded as ``error``); Dask
reschedules the batches of a lost worker itself. A design that raises, diverges or is invalid is recorded and the
sweep goes on, unless ``fail_fast``. ``fell`` is a result of a design, not a failure.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import re
import signal
import time
import warnings
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from . import __version__
from .config import (ConfigError, Experiment, experiment_from_data, format_validation_error, parse_key, read_yaml,
                     set_path)
from .design import PAPER_DESIGNS, format_pole, parse_pole
from .metrics import SCALAR_METRICS, VECTOR_METRICS
from .results import METRIC_UNITS, git_commit, package_versions, utc_now
from .simulation import JOINTS

KIND = "mlflc-sweep"
FORMAT_VERSION = 1

PENDING, COMPLETED, FELL, DIVERGED, ERROR, INVALID = -1, 0, 1, 2, 3, 4
STATUS_NAMES = {PENDING: "pending", COMPLETED: "completed", FELL: "fell", DIVERGED: "diverged", ERROR: "error",
                INVALID: "invalid"}
#: Statuses that count as failed designs (exit code 4, ``fail_fast``). A fall is a result.
FAILED_STATUSES = (DIVERGED, ERROR, INVALID)
STATUS_LEGEND = ("-1 pending (not run yet), 0 completed, 1 fell, 2 diverged (non-finite state), "
                 "3 error (the design raised), 4 invalid (its settings do not validate together)")

LINKS = ("stance", "torso", "swing")
#: Experiment sections an axis key may address.
SECTIONS = ("robot", "gait", "controller", "simulation", "metrics", "disturbances")
#: Metrics for which a larger value is better (all others: smaller is better).
HIGHER_IS_BETTER = frozenset({"steps", "distance", "mean_speed", "steps_per_second"})
MAX_DESIGNS = 2_000_000
#: How often a batch is retried after its local worker process died, and the pool restarted.
MAX_RETRIES = 2
MAX_RESTARTS = 5


class SweepError(ConfigError, ValueError):
    """An invalid sweep spec, option or sweep file; the message is meant for the user as is.

    A :class:`~mlflc.config.ConfigError`, like the errors of experiment files, and a
    ``ValueError``, which ``mlflc plot`` reports as invalid input.
    """


class WorkersLost(RuntimeError):
    """The local worker processes kept dying; the finished designs stay in the partial file."""


_FORM = re.compile(r"^\s*(linspace|range|uniform|loguniform)\s*\((.*)\)\s*$", re.DOTALL)
_THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ----------------------------------------------------------------------------- spec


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


def _pole_layout(poles):
    """Indices of the real poles and (positive, negative) member indices of each conjugate pair."""
    reals, pairs, used = [], [], set()
    for i, z in enumerate(poles):
        if i in used:
            continue
        if z.imag == 0:
            reals.append(i)
            continue
        partner = next((j for j in range(i + 1, len(poles)) if j not in used
                        and abs(poles[j] - z.conjugate()) <= 1e-9 * max(1.0, abs(z))), None)
        if partner is None:
            raise ValueError(f"complex pole {format_pole(z)} has no conjugate")
        used.add(partner)
        pairs.append((i, partner) if z.imag > 0 else (partner, i))
    return reals, pairs


def _layout_text(poles, reals, pairs) -> str:
    parts = [f"poles.real[{k}] = {poles[i].real:g}" for k, i in enumerate(reals)]
    parts += [f"poles.pairs[{k}] = {poles[p].real:g}±{abs(poles[p].imag):g}j" for k, (p, _) in enumerate(pairs)]
    return ", ".join(parts)


def _apply(data: dict, assignment, where: str) -> None:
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
                layout = _pole_layout(poles)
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


def _exact_pole(z):
    """A pole as YAML-able text that reads back exactly (``format_pole`` rounds to 6 digits)."""
    z = complex(z)
    return z.real if z.imag == 0 else f"{z.real!r}{z.imag:+}j"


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
        reals, pairs = _pole_layout([complex(p) for p in poles])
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
        _apply(data, self.assignment(row) if assignment is None else assignment, where)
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
            entry = {"name": item, "poles": [_exact_pole(z) for z in PAPER_DESIGNS[item]], "set": {}}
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
        controller["poles"] = [_exact_pole(z) for z in base.controller.poles]
        base_data["controller"] = controller

    mode = "grid" if spec.grid is not None else "random" if spec.random is not None else "designs"
    definitions = spec.grid if mode == "grid" else spec.random.axes if mode == "random" else {}
    axes = [_parse_axis(k, v, mode, f"{source}: {mode}.{k}") for k, v in definitions.items()]
    _check_axes(axes, base, source)
    for axis in axes:
        for value in axis.probes():
            probe = copy.deepcopy(base_data)
            where = f"{source}: {mode}.{axis.key} = {value!r}"
            _apply(probe, [(axis.key, axis.python(value))], where)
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


# ----------------------------------------------------------------------------- workers


def _warm() -> str:
    """Load the compiled kernel (from numba's cache) with a two-step run; returns the mlflc version."""
    from . import simulation

    simulation.run_experiment(Experiment(name="warmup", simulation={"duration": 2e-4}), record=False)
    return __version__


def _init_local_worker() -> None:
    # Ctrl-C belongs to the client: it stops the sweep cleanly and the file stays resumable.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _warm()


def _worker_version() -> str:
    return __version__


def run_batch(work: dict, tasks: list) -> dict:
    """Run designs without time series and return their results as arrays (runs in a worker).

    Parameters
    ----------
    work : dict
        ``base_data``: the raw base experiment.
    tasks : list of (row, name, assignment)
        The designs, as :meth:`SweepPlan.assignment` gives them.

    Returns
    -------
    dict
        ``rows``, ``status`` (int8), ``message`` (list of str) and ``columns``: one array per
        dataset of the sweep file (metrics, ``rk4_steps``, ``t_end``, ``poles_re``, ``poles_im``).
    """
    from . import simulation

    n = len(tasks)
    columns = {name: np.full(n, np.nan) for name in SCALAR_METRICS + ("t_end",)}
    columns.update({name: np.full((n, 3), np.nan) for name in VECTOR_METRICS})
    columns.update(rk4_steps=np.zeros(n, dtype=np.int64), poles_re=np.full((n, 5), np.nan),
                   poles_im=np.full((n, 5), np.nan))
    status = np.full(n, ERROR, dtype=np.int8)
    messages = [""] * n
    for i, (row, name, assignment) in enumerate(tasks):
        where = f"row {row} ({name})"
        data = copy.deepcopy(work["base_data"])
        data["name"] = name
        try:
            _apply(data, assignment, where)
            experiment = experiment_from_data(data, where, name)
        except ConfigError as exc:
            status[i], messages[i] = INVALID, str(exc)
            continue
        if experiment.controller.poles is not None:
            poles = np.array(experiment.controller.poles, dtype=complex)
            columns["poles_re"][i], columns["poles_im"][i] = poles.real, poles.imag
        try:
            # Diverging designs overflow by nature; their status says so, warnings would only
            # scroll over the progress bar.
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                _, raw, _, values = simulation.run_experiment(experiment, record=False)
        except Exception as exc:  # a design that raises is a result of the sweep, not its end
            status[i], messages[i] = ERROR, f"{type(exc).__name__}: {exc}"
            continue
        for key in SCALAR_METRICS + VECTOR_METRICS:
            columns[key][i] = values[key]
        columns["rk4_steps"][i] = raw["n_integrated"]
        columns["t_end"][i] = raw["t_end"]
        status[i] = {"completed": COMPLETED, "fell": FELL, "diverged": DIVERGED}[raw["status"]]
        if raw["status"] == "fell":
            messages[i] = f"fell at t = {raw['t_end']:.4g} s"
        elif raw["status"] == "diverged":
            messages[i] = f"diverged (non-finite state) at t = {raw['t_end']:.4g} s"
    return {"rows": np.array([t[0] for t in tasks], dtype=np.int64), "status": status, "message": messages,
            "columns": columns}


def available_cores() -> int:
    """Cores this process may use (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextmanager
def _single_threaded_environment():
    """Environment for new workers: one numeric thread each, since the pool already uses every core."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    os.environ.update({k: "1" for k in _THREAD_VARIABLES})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _start_method():
    """``fork`` from a client without threads, after loading the kernel once; else ``spawn``.

    Forked workers start at once with the kernel loaded (a spawned one imports mlflc and loads
    the kernel from numba's cache, about a second). Forking is only safe while the client runs
    no other thread; a progress bar's, a Dask client's or a notebook's rule it out, and then
    workers are spawned.
    """
    import multiprocessing
    import threading

    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        _warm()
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


class _LocalExecutor:
    """A pool of worker processes, warmed up once (see :func:`_start_method`)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.slots = 2 * workers
        self.label = f"{workers} local process{'es' if workers > 1 else ''}"
        self.generation = 0
        self._pool = self._start()

    def _start(self):
        from concurrent.futures import ProcessPoolExecutor

        with _single_threaded_environment():
            pool = ProcessPoolExecutor(self.workers, mp_context=_start_method(), initializer=_init_local_worker)
            # One task per worker starts them all now: spawned ones warm up while the client writes the file.
            for _ in range(self.workers):
                pool.submit(_worker_version)
        return pool

    def prepare(self, work: dict) -> None:
        self._work = work

    def submit(self, tasks):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._pool.submit(run_batch, self._work, tasks)
        except BrokenProcessPool:
            # A worker died since the last look; the batches it took down are retried as they report.
            self.recover()
            return self._pool.submit(run_batch, self._work, tasks)

    def wait(self, futures, timeout: float):
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)[0]

    def lost(self, exc) -> str | None:
        """``retry`` if the batch was lost with its worker, else None."""
        from concurrent.futures.process import BrokenProcessPool

        return "retry" if isinstance(exc, BrokenProcessPool) else None

    def recover(self) -> None:
        if self.generation >= MAX_RESTARTS:
            raise WorkersLost(f"the worker processes died {self.generation + 1} times; giving up "
                               "(the finished designs stay in the .partial file: --resume continues)")
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._start()
        self.generation += 1

    def close(self, cancel: bool) -> None:
        self._pool.shutdown(wait=True, cancel_futures=cancel)


class _DaskExecutor:
    """An existing Dask distributed cluster, or a LocalCluster on 127.0.0.1 (``local-dask``)."""

    def __init__(self, scheduler: str, workers: int):
        try:
            import distributed
        except ImportError:
            raise SweepError("--scheduler needs Dask distributed: pip install 'mlflc[dask]'") from None
        self._distributed = distributed
        self._cluster = None
        self.generation = 0
        try:
            if scheduler == "local-dask":
                with _single_threaded_environment():
                    self._cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                             host="127.0.0.1", dashboard_address=None)
                self._client = distributed.Client(self._cluster)
                self.label = f"local Dask cluster of {workers} worker{'s' if workers > 1 else ''}"
            else:
                self._client = distributed.Client(scheduler, timeout="15s")
                self.label = f"Dask cluster at {scheduler}"
            self._client.wait_for_workers(1, timeout=60)
        except (OSError, TimeoutError) as exc:
            self.close(cancel=True)
            raise SweepError(f"--scheduler {scheduler}: cannot use the Dask cluster ({exc})") from None
        versions = self._client.run(_warm)
        wrong = {address: v for address, v in versions.items() if v != __version__}
        if wrong:
            self.close(cancel=True)
            address, version = next(iter(wrong.items()))
            raise SweepError(f"--scheduler {scheduler}: worker {address} runs mlflc {version}, this client "
                             f"{__version__}; install the same mlflc on every worker")
        self.workers = sum(self._client.nthreads().values())
        self.slots = 2 * self.workers

    def prepare(self, work: dict) -> None:
        self._work = self._client.scatter(work, broadcast=True, hash=False)

    def submit(self, tasks):
        return self._client.submit(run_batch, self._work, tasks, pure=False)

    def wait(self, futures, timeout: float):
        try:
            self._distributed.wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        return [f for f in futures if f.done()]

    def lost(self, exc) -> str | None:
        # The scheduler already re-ran the batch on other workers; KilledWorker means it lost
        # every worker it tried, so the batch is recorded as failed rather than tried again.
        return "record" if isinstance(exc, self._distributed.KilledWorker) else None

    def recover(self) -> None:
        """Nothing to do: the scheduler replaces lost workers' tasks itself."""

    def close(self, cancel: bool) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """A local process pool (``scheduler`` None) or a Dask executor (``tcp://HOST:PORT`` or ``local-dask``)."""
    workers = workers or available_cores()
    if scheduler is None:
        return _LocalExecutor(workers)
    if scheduler != "local-dask" and not re.match(r"^(tcp|tls|inproc|ucx|ws|wss)://\S+$", scheduler):
        raise SweepError(f"--scheduler: expected tcp://HOST:PORT or local-dask, got {scheduler!r}")
    return _DaskExecutor(scheduler, workers)


# ----------------------------------------------------------------------------- the file


def output_paths(plan: SweepPlan, out_dir) -> tuple[Path, Path]:
    """``(<out>/<name>.h5, <out>/<name>.h5.partial)``."""
    final = Path(out_dir) / f"{plan.name}.h5"
    return final, final.with_name(final.name + ".partial")


def _open_sweep(path):
    """Open a sweep file (finished or partial) for reading, or raise ConfigError with a clear message."""
    import h5py

    path = Path(path)
    if not path.exists():
        partial = path.with_name(path.name + ".partial")
        if partial.exists():
            raise SweepError(f"{path}: not finished, only {partial.name} exists "
                             "(continue it with mlflc sweep-poles SPEC --resume)")
        raise SweepError(f"{path}: no such sweep file")
    if path.is_dir() or not h5py.is_hdf5(path):
        raise SweepError(f"{path}: not an HDF5 sweep file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SweepError(f"{path}: cannot be opened ({exc}); is a sweep still writing it?") from None
    if f.attrs.get("kind") != KIND:
        f.close()
        raise SweepError(f"{path}: not an mlflc sweep file (no kind = {KIND!r} attribute)")
    return f


def _create_file(path: Path, plan: SweepPlan, started) -> None:
    import h5py

    n = plan.n_rows
    text = h5py.string_dtype()
    with h5py.File(path, "w") as f:
        f.attrs.update({
            "kind": KIND, "format_version": FORMAT_VERSION, "name": plan.name, "description": plan.description,
            "mode": plan.mode, "axes": json.dumps([a.key for a in plan.axes]),
            "grid_shape": np.array(plan.grid_shape, dtype=np.int64), "n_named": len(plan.named),
            "seed": -1 if plan.seed is None else plan.seed,
            "spec_yaml": yaml.safe_dump(plan.spec, sort_keys=False), "spec_sha256": plan.spec_sha256,
            "base_config_yaml": plan.base.to_yaml(), "base_config_sha256": plan.base.sha256(),
            "mlflc_version": __version__, "versions": json.dumps(package_versions()),
            "git_commit": git_commit() or "", "created_utc": started.isoformat(), "finished_utc": "",
            "sessions": "[]",
        })
        scales = {}
        for dim, labels in (("design", np.arange(n, dtype=np.int64)), ("pole", np.arange(5, dtype=np.int64)),
                            ("link", np.array(LINKS, dtype=object)), ("motor", np.array(JOINTS, dtype=object))):
            ds = f.create_dataset(dim, data=labels, dtype=text if labels.dtype == object else labels.dtype)
            ds.make_scale(dim)
            scales[dim] = ds

        def column(name, data, dims=("design",), **attrs):
            data = np.asarray(data)
            ds = f.create_dataset(name, data=data, dtype=text if data.dtype == object else data.dtype)
            for axis, dim in enumerate(dims):
                ds.dims[axis].attach_scale(scales[dim])
            ds.attrs.update(attrs)

        column("name", np.array([d["name"] for d in plan.named] + [""] * (n - len(plan.named)), dtype=object))
        for axis in plan.axes:
            column(axis.key, plan.axis_values[axis.key], long_name=axis.key,
                   units="1/s" if axis.is_pole else "", axis_definition=str(axis.definition))
        for name in ("poles_re", "poles_im"):
            column(name, np.full((n, 5), np.nan), ("design", "pole"), units="1/s")
        for name in SCALAR_METRICS:
            column(name, np.full(n, np.nan), units=METRIC_UNITS[name])
        for name in VECTOR_METRICS:
            column(name, np.full((n, 3), np.nan), ("design", "motor" if name == "peak_torque" else "link"),
                   units=METRIC_UNITS[name])
        column("rk4_steps", np.zeros(n, dtype=np.int64), units="1")
        column("t_end", np.full(n, np.nan), units="s")
        column("status", np.full(n, PENDING, dtype=np.int8), legend=STATUS_LEGEND,
               flag_values=np.array(sorted(STATUS_NAMES), dtype=np.int8),
               flag_meanings=" ".join(STATUS_NAMES[k] for k in sorted(STATUS_NAMES)))
        column("message", np.array([""] * n, dtype=object))


class _Writer:
    """Writes batches into an open sweep file; the status goes last, so a row counts as done only when complete."""

    def __init__(self, f):
        import h5py

        self._file = f
        self._datasets = {name: f[name] for name in f if isinstance(f[name], h5py.Dataset)}

    def write(self, result: dict) -> None:
        rows = result["rows"]
        order = np.argsort(rows)
        rows = rows[order]
        contiguous = rows[-1] - rows[0] + 1 == len(rows)
        where = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows
        for name, values in result["columns"].items():
            self._datasets[name][where] = values[order]
        for k in order:
            if result["message"][k]:
                self._datasets["message"][int(result["rows"][k])] = result["message"][k]
        self._datasets["status"][where] = result["status"][order]
        self._file.flush()


def _check_resumable(partial: Path, plan: SweepPlan) -> np.ndarray:
    """The status column of an interrupted sweep, after checking it is this plan's."""
    try:
        f = _open_sweep(partial)
    except ConfigError as exc:
        raise SweepError(f"{exc}; if it was damaged when the sweep was stopped, delete it to start over") from None
    with f:
        if f.attrs["base_config_sha256"] != plan.base.sha256():
            raise SweepError(f"{partial}: --resume refused: the base experiment changed since the sweep started "
                             f"(hash {f.attrs['base_config_sha256'][:12]}, now {plan.base.sha256()[:12]}); "
                             "delete the file or use another --out to start a new sweep")
        if f.attrs["spec_sha256"] != plan.spec_sha256:
            raise SweepError(f"{partial}: --resume refused: the sweep spec changed since the sweep started "
                             "(axes, designs, overrides, --set or the base file's text); "
                             "delete the file or use another --out to start a new sweep")
        return f["status"][:]


def _lost_result(tasks, message: str) -> dict:
    n = len(tasks)
    return {"rows": np.array([t[0] for t in tasks], dtype=np.int64), "status": np.full(n, ERROR, dtype=np.int8),
            "message": [message] * n, "columns": {}}


def _batches(rows: np.ndarray, size: int) -> deque:
    return deque(rows[k:k + size] for k in range(0, len(rows), size))


# ----------------------------------------------------------------------------- progress


class BarProgress:
    """A rich progress bar with ETA (for a terminal)."""

    def __init__(self, name: str, stream):
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self._name = name
        self._bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.percentage:>3.0f}%"), TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            console=Console(file=stream), refresh_per_second=4)

    def start(self, total: int, done: int, failed: int, label: str) -> None:
        self._bar.start()
        self._bar.console.print(f"{self._name}: {total} designs ({done} done before) on {label}")
        self._task = self._bar.add_task(self._name, total=total, completed=done, failed=failed)

    def advance(self, done: int, failed: int) -> None:
        self._bar.update(self._task, advance=done, failed=failed)

    def close(self) -> None:
        self._bar.stop()


class LineProgress:
    """Plain progress lines every ``interval`` seconds (for logs and pipes)."""

    def __init__(self, name: str, stream, interval: float = 10.0):
        self._name, self._stream, self._interval = name, stream, interval

    def start(self, total: int, done: int, failed: int, label: str) -> None:
        self._total, self._done, self._failed, self._first = total, done, failed, done
        self._started = self._last = time.monotonic()
        self._print(f"{self._name}: {total} designs ({done} done before) on {label}")

    def advance(self, done: int, failed: int) -> None:
        self._done += done
        self._failed = failed
        now = time.monotonic()
        if now - self._last >= self._interval:
            self._last = now
            self._print(self._line(now))

    def close(self) -> None:
        self._print(self._line(time.monotonic()))

    def _line(self, now: float) -> str:
        elapsed = now - self._started
        rate = (self._done - self._first) / elapsed if elapsed > 0 else 0.0
        eta = f"{(self._total - self._done) / rate:.0f} s" if rate > 0 else "?"
        return (f"{self._name}: {self._done}/{self._total} designs ({100 * self._done / max(self._total, 1):.0f}%), "
                f"{self._failed} failed, {rate:.1f} designs/s, ETA {eta}")

    def _print(self, line: str) -> None:
        print(line, file=self._stream, flush=True)


def progress_for(name: str, stream):
    """A :class:`BarProgress` when ``stream`` is a terminal, else :class:`LineProgress`."""
    return BarProgress(name, stream) if stream.isatty() else LineProgress(name, stream)


# ----------------------------------------------------------------------------- running


@dataclass
class SweepSummary:
    """What one :func:`run_sweep` call did.

    Attributes
    ----------
    path : Path
        The finished file, or the ``.partial`` one when the sweep stopped early.
    complete : bool
        Every design has a result (the file was renamed).
    counts : dict
        Designs per status name, over the whole file.
    ran : int
        Designs run by this call (a resumed sweep skips the finished ones).
    rk4_steps : int
        Integration steps of the designs run by this call.
    elapsed : float
        Wall time of this call, s.
    stopped : str or None
        Why ``fail_fast`` stopped the sweep.
    best : dict or None
        Row, name, performance index and poles of the completed design with the smallest
        performance index.
    """

    path: Path
    name: str
    n_designs: int
    complete: bool
    counts: dict
    ran: int
    rk4_steps: int
    elapsed: float
    executor: str
    workers: int
    stopped: str | None = None
    best: dict | None = None

    @property
    def failed(self) -> int:
        return sum(self.counts.get(STATUS_NAMES[s], 0) for s in FAILED_STATUSES)

    def as_json(self) -> dict:
        return {"file": str(self.path), "name": self.name, "n_designs": self.n_designs, "complete": self.complete,
                "counts": self.counts, "failed": self.failed, "ran": self.ran, "rk4_steps": self.rk4_steps,
                "elapsed_s": round(self.elapsed, 3), "executor": self.executor, "workers": self.workers,
                "stopped": self.stopped, "best": self.best}


def _summarize(path: Path, complete: bool, ran: int, rk4_steps: int, elapsed: float, executor: str, workers: int,
               stopped=None) -> SweepSummary:
    with _open_sweep(path) as f:
        status = f["status"][:]
        index = f["performance_index"][:]
        ok = np.flatnonzero((status == COMPLETED) & np.isfinite(index))
        best = None
        if ok.size:
            row = int(ok[np.argmin(index[ok])])
            best = {"row": row, "name": _text(f["name"][row]),
                    "performance_index": float(index[row]),
                    "poles": _poles_text(f["poles_re"][row], f["poles_im"][row])}
        counts = {STATUS_NAMES[s]: int(np.count_nonzero(status == s)) for s in sorted(STATUS_NAMES)
                  if np.any(status == s)}
        name = f.attrs["name"]
    return SweepSummary(path=path, name=name, n_designs=int(status.size), complete=complete, counts=counts, ran=ran,
                        rk4_steps=rk4_steps, elapsed=elapsed, executor=executor, workers=workers, stopped=stopped,
                        best=best)


def _poles_text(re_parts, im_parts) -> str:
    if not np.all(np.isfinite(re_parts)):
        return ""
    poles = [complex(r, i) for r, i in zip(re_parts, im_parts)]
    shown = [p for p in poles if p.imag >= 0]
    return ", ".join(f"{p.real:.4g}" if p.imag == 0 else f"{p.real:.4g}±{p.imag:.4g}j" for p in shown)


def run_sweep(plan: SweepPlan, out_dir, *, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, fail_fast: bool = False, progress=None, batch_size: int | None = None,
              executor=None) -> SweepSummary:
    """Run every pending design of a sweep into ``<out_dir>/<name>.h5``.

    Parameters
    ----------
    plan : SweepPlan
        From :func:`load_spec`.
    out_dir : str or Path
        Folder of the sweep file (created if needed).
    workers : int, optional
        Local worker processes (default: one per core), or the workers of ``local-dask``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler, or ``local-dask``; None for the process pool.
    resume : bool, optional
        Continue ``<name>.h5.partial``; refused if the spec or the base changed.
    fail_fast : bool, optional
        Stop at the first design that diverges, raises or is invalid (the file stays partial).
    progress : object, optional
        :class:`BarProgress`, :class:`LineProgress` or anything with ``start``, ``advance``
        and ``close``; None for no progress output.
    batch_size : int, optional
        Designs per task (default: about 32 tasks per worker, at most 32 designs each).
    executor : optional
        An executor from :func:`make_executor`, if the caller manages its lifetime.

    Returns
    -------
    SweepSummary

    Raises
    ------
    ConfigError
        The output exists (a sweep never overwrites a file: use ``resume``, another
        ``out_dir`` or delete it), the partial file belongs to another spec, or the executor
        cannot start.
    WorkersLost
        The local pool had to be restarted more than five times.
    KeyboardInterrupt
        After closing the partial file: ``resume=True`` continues it.
    """
    started_clock = time.perf_counter()
    started = utc_now()
    final, partial = output_paths(plan, out_dir)
    if final.exists():
        if not resume:
            raise SweepError(f"{final} already exists; a sweep never overwrites one: use another --out, "
                             "rename or delete it")
        _check_resumable(final, plan)
        return _summarize(final, True, 0, 0, time.perf_counter() - started_clock, "none (already complete)", 0)
    if partial.exists() and not resume:
        raise SweepError(f"{partial}: an interrupted sweep is there; continue it with --resume, "
                         "or delete it to start over")
    status = _check_resumable(partial, plan) if partial.exists() else None

    own_executor = executor is None
    executor = executor or make_executor(workers, scheduler)
    counters = {"ran": 0, "rk4_steps": 0, "stopped": None}
    showing = False
    try:
        if status is None:
            partial.parent.mkdir(parents=True, exist_ok=True)
            _create_file(partial, plan, started)
            status = np.full(plan.n_rows, PENDING, dtype=np.int8)
        pending = np.flatnonzero(status == PENDING)
        size = batch_size or int(min(32, max(1, math.ceil(len(pending) / (32 * executor.workers)))))
        executor.prepare({"base_data": plan.base_data})
        if progress is not None:
            progress.start(plan.n_rows, plan.n_rows - len(pending), int(np.isin(status, FAILED_STATUSES).sum()),
                           executor.label)
            showing = True
        import h5py

        with h5py.File(partial, "r+") as f:
            try:
                _run_batches(f, plan, executor, _batches(pending, size), status, fail_fast, progress, counters)
            finally:
                _record_session(f, started, executor.label, counters["ran"])
            complete = not np.any(status == PENDING)
            if complete:
                f.attrs["finished_utc"] = utc_now().isoformat()
    finally:
        if showing:
            progress.close()
        if own_executor:
            executor.close(cancel=True)
    if complete:
        os.replace(partial, final)
    return _summarize(final if complete else partial, complete, counters["ran"], counters["rk4_steps"],
                      time.perf_counter() - started_clock, executor.label, executor.workers, counters["stopped"])


def _run_batches(f, plan: SweepPlan, executor, batches: deque, status: np.ndarray, fail_fast: bool, progress,
                 counters: dict) -> None:
    """Keep ``executor.slots`` batches in flight and write each result as it arrives."""
    writer = _Writer(f)
    in_flight: dict = {}
    losses: dict = {}
    while batches or in_flight:
        while batches and len(in_flight) < executor.slots:
            rows = batches.popleft()
            tasks = [(int(r), plan.design_name(int(r)), plan.assignment(int(r))) for r in rows]
            in_flight[executor.submit(tasks)] = (tasks, executor.generation)
        for future in executor.wait(list(in_flight), timeout=1.0):
            tasks, generation = in_flight.pop(future)
            try:
                result = future.result()
            except Exception as exc:
                action = executor.lost(exc)
                if action is None:
                    raise
                key = tasks[0][0]
                losses[key] = losses.get(key, 0) + 1
                if action == "retry" and losses[key] <= MAX_RETRIES:
                    if generation == executor.generation:  # the first loss of this pool restarts it
                        executor.recover()
                    batches.appendleft(np.array([t[0] for t in tasks]))
                    continue
                result = _lost_result(tasks, f"the worker running this design was lost {losses[key]} time(s) "
                                             f"({type(exc).__name__}): killed, or out of memory?")
            writer.write(result)
            status[result["rows"]] = result["status"]
            counters["ran"] += len(tasks)
            if "rk4_steps" in result["columns"]:
                counters["rk4_steps"] += int(result["columns"]["rk4_steps"].sum())
            if progress is not None:
                progress.advance(len(tasks), int(np.isin(status, FAILED_STATUSES).sum()))
            bad = np.flatnonzero(np.isin(result["status"], FAILED_STATUSES))
            if fail_fast and bad.size:
                k = int(bad[0])
                counters["stopped"] = (f"row {int(result['rows'][k])}: {STATUS_NAMES[int(result['status'][k])]}: "
                                       f"{result['message'][k]}")
                return


def _record_session(f, started, label: str, ran: int) -> None:
    sessions = json.loads(f.attrs["sessions"])
    sessions.append({"started_utc": started.isoformat(), "ended_utc": utc_now().isoformat(), "executor": label,
                     "designs_run": ran, "mlflc_version": __version__})
    f.attrs["sessions"] = json.dumps(sessions)


# ----------------------------------------------------------------------------- using the results


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def metric_column(f, metric: str, source) -> tuple[np.ndarray, str, bool, str]:
    """``(values, label, lower_is_better, units)`` of a metric in an open sweep file.

    ``metric`` is a scalar metric, ``NAME[i]`` for one joint of a vector metric, or a vector
    metric's ``NAME`` for its worst joint (the largest value).
    """
    match = re.fullmatch(r"([a-z_]+)(?:\[(\d)\])?", metric.strip())
    name, index = (match.group(1), match.group(2)) if match else (metric, None)
    choices = ", ".join(SCALAR_METRICS + tuple(f"{v}[0-2]" for v in VECTOR_METRICS))
    if name in SCALAR_METRICS and index is None:
        values, label = f[name][:].astype(float), name
    elif name in VECTOR_METRICS and (index is None or int(index) < 3):
        data = f[name][:]
        if index is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                values = np.nanmax(data, axis=1)
            label = f"{name} (worst joint)"
        else:
            labels = JOINTS if name == "peak_torque" else LINKS
            values, label = data[:, int(index)], f"{name}[{index}] ({labels[int(index)]})"
    else:
        raise SweepError(f"{source}: unknown metric {metric!r}; choose one of {choices}")
    return values, label, name not in HIGHER_IS_BETTER, METRIC_UNITS[name]


def top_designs(path, k: int, by: str = "performance_index") -> list[dict]:
    """The best ``k`` completed designs of a sweep file by a metric (see :func:`metric_column`).

    Returns
    -------
    list of dict
        ``rank``, ``row``, ``name``, ``status``, ``value`` (of ``by``), ``axes`` (key → value)
        and ``poles`` (text), best first.
    """
    with _open_sweep(path) as f:
        values, label, lower, _ = metric_column(f, by, path)
        status = f["status"][:]
        ok = np.flatnonzero((status == COMPLETED) & np.isfinite(values))
        order = ok[np.argsort(values[ok] if lower else -values[ok], kind="stable")][:k]
        axes = json.loads(f.attrs["axes"])
        columns = {key: f[key][:] for key in axes}
        names = f["name"][:]
        poles_re, poles_im = f["poles_re"][:], f["poles_im"][:]
        return [{"rank": rank, "row": int(row), "name": _text(names[row]), "status": STATUS_NAMES[int(status[row])],
                 "value": float(values[row]), "metric": label,
                 "axes": {key: (_text(columns[key][row]) if columns[key].dtype.kind in "OS"
                                else float(columns[key][row])) for key in axes},
                 "poles": _poles_text(poles_re[row], poles_im[row])}
                for rank, row in enumerate(order, start=1)]


def format_top(rows: list[dict]) -> str:
    """The rows of :func:`top_designs` as a text table."""
    if not rows:
        return "no completed designs"
    axes = list(rows[0]["axes"])
    metric = rows[0]["metric"]

    def cell(v):
        return f"{v:.5g}" if isinstance(v, float) else str(v)

    header = ["rank", "row", "name"] + axes + ["poles", metric]
    table = [[str(r["rank"]), str(r["row"]), r["name"] or "-"] + [cell(r["axes"][a]) for a in axes]
             + [r["poles"], f"{r['value']:.6g}"] for r in rows]
    widths = [max(len(h), *(len(line[i]) for line in table)) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.rjust(w) if i != 2 and i != len(header) - 2 else c.ljust(w)
                        for i, (c, w) in enumerate(zip(line, widths))) for line in table]
    return "\n".join(lines)


def experiment_from_row(path, row: int) -> Experiment:
    """The full experiment of one design of a sweep file, to re-run it with its time series.

    The design is rebuilt from the file alone (its stored spec, with the base inline, and the
    row's stored values), so it needs neither the spec nor the base file.

    Parameters
    ----------
    path : str or Path
        A sweep file (``.h5``, or a ``.partial`` one).
    row : int
        0-based row (the ``design`` coordinate).

    Returns
    -------
    mlflc.config.Experiment
        Named ``<sweep>-row<I>`` (or the named design's name).

    Raises
    ------
    ConfigError
        Not a sweep file, no such row, or the row's settings do not validate.
    """
    path = Path(path)
    with _open_sweep(path) as f:
        n = int(f["design"].shape[0])
        if isinstance(row, bool) or not isinstance(row, (int, np.integer)) or not 0 <= row < n:
            raise SweepError(f"{path}: row {row} does not exist (the sweep has rows 0-{n - 1})")
        spec = yaml.safe_load(f.attrs["spec_yaml"])
        stored_base = f.attrs["base_config_sha256"]
        values = {key: f[key][row] for key in json.loads(f.attrs["axes"])}
    plan = plan_from_data(spec, str(path), None, spec["name"])
    if plan.base.sha256() != stored_base:
        raise SweepError(f"{path}: the sweep's base experiment resolves differently in mlflc {__version__}; "
                         "its designs cannot be rebuilt exactly")
    row = int(row)
    if row < len(plan.named):
        return plan.experiment(row)
    return plan.experiment(row, [(a.key, a.python(_text(values[a.key]) if a.text else values[a.key]))
                                 for a in plan.axes])


def plot_sweep(path: Path, out_dir: Path | None = None, metric: str | None = None, fmt: str = "png",
               dpi: int = 150) -> list[Path]:
    """Draw a metric of a sweep over its first two varying axes.

    A heat map for grids (the best value over any further axes, in the title), a scatter for
    random sweeps, a line for one varying axis, bars for a sweep of named designs only.
    Fallen designs are marked ×, failed ones (diverged, error, invalid) ◇, named designs
    labelled.

    Parameters
    ----------
    path : Path
        The sweep file.
    out_dir : Path, optional
        Default ``<sweep>.plots/`` next to the file.
    metric : str, optional
        Default ``performance_index``; see :func:`metric_column`.
    fmt : str
        Any format matplotlib writes (png, pdf, svg, ...).
    dpi : int
        Resolution of raster formats.

    Returns
    -------
    list of Path
        ``[<out_dir>/<metric>.<fmt>]`` (an earlier plot of the same metric is replaced).

    Raises
    ------
    ConfigError
        Not a sweep file, an unknown metric or format.
    """
    from .sweep_plots import draw_sweep

    return draw_sweep(Path(path), out_dir, metric or "performance_index", fmt, dpi)
