"""Axes of a sweep: what a key may address, how values are written, and how a design is built.

An axis is a pole axis (``poles.real``, ``poles.real[k]``, ``poles.pairs[k].re|im``: a
conjugate pair moves as one), the ``paper_design`` axis (names of the paper's designs,
:data:`mlflc.paper.DESIGNS`: each sets ``controller.poles``, before any pole axis moves them)
or any dotted key of an experiment file; its values are a list,
``linspace(a, b, n)`` or ``range(a, b, step)`` in a grid, ``uniform(a, b)``,
``loguniform(a, b)`` or a list to choose from in a random sweep (:mod:`mlflc.sweep.spec`).

Every number is a finite float (``1e400`` and ``nan`` are refused); a form's size is known
before anything is allocated, and a ``linspace`` or ``range`` has at most :data:`MAX_DESIGNS`
values.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from decimal import Decimal, DecimalException
from typing import Any

import numpy as np

from .. import rawdata
from ..config import ConfigError, Experiment
from ..design import conjugate_layout, parse_pole, pole_text
from ..paper import DESIGNS
from ..rawdata import clip, parse_key, set_path, short_repr

#: Experiment sections an axis key may address.
SECTIONS = ("robot", "gait", "controller", "simulation", "metrics", "disturbances")
MAX_DESIGNS = 2_000_000
#: The axis over the paper's designs by name.
DESIGN_AXIS = "paper_design"


class SweepError(ConfigError, ValueError):
    """An invalid sweep spec, option or sweep file; the message is meant for the user as is.

    A :class:`~mlflc.config.ConfigError`, like the errors of experiment files, and a
    ``ValueError``, which ``mlflc plot`` reports as invalid input.
    """


_FORM = re.compile(r"^\s*(linspace|range|uniform|loguniform)\s*\((.*)\)\s*$", re.DOTALL)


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
        """Whether the axis moves a pole (its key starts with ``poles.``)."""
        return self.key.startswith("poles.")

    @property
    def is_design(self) -> bool:
        """Whether the axis is :data:`DESIGN_AXIS`, the paper's designs by name."""
        return self.key == DESIGN_AXIS

    def python(self, value):
        """A stored value as the Python value an experiment file would hold.

        Parameters
        ----------
        value : object
            A value as the sweep file stores it.

        Returns
        -------
        str, int or float
            Text for a text axis, an int for an integer one, else a float.
        """
        if self.text:
            return str(value)
        return round(float(value)) if self.integer else float(value)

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
    """Apply ``[(key, value), ...]`` to raw experiment data; pole keys move real poles or whole pairs.

    A ``paper_design`` value (a name of :data:`mlflc.paper.DESIGNS`) sets the poles first, whatever
    the order of the keys.

    Parameters
    ----------
    data : dict
        Raw experiment data, changed in place.
    assignment : sequence of (str, object)
        Axis keys and their values.
    where : str
        The row, for the messages.

    Raises
    ------
    SweepError
        A key that cannot be set, or a pole axis on a base without that pole.
    """
    layout = None
    assignment = sorted(assignment, key=lambda item: item[0] != DESIGN_AXIS)
    for key, value in assignment:
        if key == DESIGN_AXIS:
            controller = data.setdefault("controller", {})
            controller.pop("scaling_factors", None)
            controller["poles"] = [pole_text(p) for p in DESIGNS[value]]
            continue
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
                raise SweepError(
                    f"{where}: {key}: the design has {len(reals)} real pole(s) ({_layout_text(poles, reals, pairs)})"
                )
            poles[reals[target[1]]] = complex(float(value), 0.0)
        else:
            if target[1] >= len(pairs):
                raise SweepError(
                    f"{where}: {key}: the design has {len(pairs)} conjugate pair(s) "
                    f"({_layout_text(poles, reals, pairs)})"
                )
            positive, negative = pairs[target[1]]
            z = poles[positive]
            z = complex(float(value), z.imag) if target[2] == "re" else complex(z.real, float(value))
            poles[positive], poles[negative] = z, z.conjugate()


def _number(text: str, where: str) -> Decimal:
    """A form's argument, exact; it must also be a finite float (1e400 is not)."""
    try:
        value = Decimal(text.strip())
    except DecimalException:
        raise SweepError(f"{where}: {short_repr(text.strip())} is not a number") from None
    if not value.is_finite() or not math.isfinite(float(value)):
        raise SweepError(f"{where}: {short_repr(text.strip())} is not a finite number (a float is at most 1.8e308)")
    return value


def _count(n: Decimal) -> str:
    """A number of values for a message: exact up to 1e15, then in exponent notation."""
    return str(math.ceil(n)) if n < 10**15 else f"{n:.3e}"


def _form(law: str, args_text: str, mode: str, where: str) -> dict:
    allowed = ("linspace", "range") if mode == "grid" else ("uniform", "loguniform")
    if law not in allowed:
        other = "random" if mode == "grid" else "grid"
        raise SweepError(
            f"{where}: {law}(...) belongs in a {other} sweep; in {mode}: use "
            f"{' or '.join(a + '(...)' for a in allowed)} or a list of values"
        )
    texts = args_text.split(",")
    numbers = [_number(a, where) for a in texts]
    if law == "linspace":
        if len(numbers) != 3 or numbers[2] != numbers[2].to_integral_value() or numbers[2] < 1:
            raise SweepError(f"{where}: write linspace(a, b, n) with a whole n >= 1")
        if numbers[2] > MAX_DESIGNS:
            raise SweepError(f"{where}: linspace(...) has {_count(numbers[2])} values, more than {MAX_DESIGNS}")
        a, b = float(numbers[0]), float(numbers[1])
        if not math.isfinite(b - a):
            raise SweepError(f"{where}: linspace(a, b, n) needs b - a within the float range (1.8e308)")
        values = np.linspace(a, b, int(numbers[2]))
        return {"values": tuple(float(v) for v in values)}
    if law == "range":
        if len(numbers) not in (2, 3):
            raise SweepError(f"{where}: write range(a, b, step) (or range(a, b) for step 1)")
        start, stop = numbers[0], numbers[1]
        step = numbers[2] if len(numbers) == 3 else Decimal(1)
        if step == 0:
            raise SweepError(f"{where}: range step must not be 0")
        try:
            quotient = (stop - start) / step
        except DecimalException:  # beyond Decimal's exponent range
            raise SweepError(f"{where}: range(...) has more than {MAX_DESIGNS} values") from None
        if quotient > MAX_DESIGNS:
            raise SweepError(f"{where}: range(...) has {_count(quotient)} values, more than {MAX_DESIGNS}")
        count = max(0, math.ceil(quotient))
        if count == 0:
            arguments = clip(", ".join(t.strip() for t in texts))
            raise SweepError(f"{where}: range({arguments}) is empty (b is excluded)")
        # Decimal arithmetic: range(0.1, 0.4, 0.1) is 0.1, 0.2, 0.3, not 0.30000000000000004.
        integer = all(re.fullmatch(r"\s*[-+]?\d+\s*", t) for t in texts)
        exact = [start + k * step for k in range(count)]
        return {"values": tuple(int(v) if integer else float(v) for v in exact), "integer": integer}
    low, high = (float(x) for x in numbers) if len(numbers) == 2 else (math.nan, math.nan)
    if not low < high:
        raise SweepError(f"{where}: write {law}(low, high) with low < high (as floats)")
    if law == "loguniform" and low <= 0:
        raise SweepError(f"{where}: loguniform needs low > 0 (as a float: {numbers[0]} is {low:g})")
    if law == "uniform" and not math.isfinite(high - low):
        raise SweepError(f"{where}: uniform(low, high) needs high - low within the float range (1.8e308)")
    return {"law": law, "low": low, "high": high}


def _scalar(value, where: str):
    """An axis value: a number, or a string (numeric strings such as YAML's '1e-3' become numbers)."""
    if isinstance(value, bool) or value is None or not isinstance(value, (int, float, str)):
        raise SweepError(
            f"{where}: axis values must be numbers or strings, got {short_repr(value)} "
            "(to sweep a list, sweep its items, e.g. controller.gains[0])"
        )
    try:
        number = float(value)
    except ValueError:
        return value
    except OverflowError:  # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise SweepError(f"{where}: {short_repr(value)} is not a finite number")
    return number if isinstance(value, str) else value


def parse_axis(key, definition, mode: str, where: str) -> Axis:
    """One axis of a sweep spec from its key and its values or form (``linspace``, ``range``, ``uniform``…).

    Parameters
    ----------
    key : str
        A pole axis (``poles.real``, ``poles.real[k]``, ``poles.pairs[k].re|im``), ``paper_design``,
        or a dotted experiment key inside one of :data:`SECTIONS`.
    definition : object
        A value, a list of values, or a form as text.
    mode : str
        ``grid`` or ``random``: the forms allowed depend on it.
    where : str
        The place in the spec, for the messages.

    Returns
    -------
    Axis
        The axis.

    Raises
    ------
    SweepError
        A malformed or unknown key, a whole section, no values, values mixing numbers and text, or
        text on a pole axis.
    """
    key = str(key).strip()
    try:
        parts = parse_key(key)
    except ValueError:
        raise SweepError(
            f"{where}: malformed key {short_repr(key)}; write it like controller.gains[0] or poles.pairs[0].re"
        ) from None
    if parts == [DESIGN_AXIS]:
        names = definition if isinstance(definition, list) else [definition]
        unknown = [n for n in names if not isinstance(n, str) or n not in DESIGNS]
        if not names or unknown:
            raise SweepError(
                f"{where}: {DESIGN_AXIS} values are names of the paper's designs ({', '.join(DESIGNS)}), "
                f"got {short_repr(unknown or names)}"
            )
        return Axis(key=key, definition=definition, values=tuple(names), text=True)
    if parts[0] == "poles":
        if _pole_target(parts) is None:
            raise SweepError(
                f"{where}: unknown pole axis {short_repr(key)}; pole axes are poles.real, poles.real[k], "
                "poles.pairs[k].re and poles.pairs[k].im"
            )
    elif parts[0] not in SECTIONS:
        raise SweepError(
            f"{where}: {short_repr(key)} is not an axis: use a pole axis (poles.real, poles.pairs[k].re|im), "
            f"{DESIGN_AXIS} (the paper's designs by name) or a dotted experiment key under {', '.join(SECTIONS)}"
        )
    elif len(parts) == 1:
        raise SweepError(f"{where}: {key!r} is a whole section; sweep one of its values, e.g. {key}.<field>")
    if isinstance(definition, str) and (match := _FORM.match(definition)):
        fields = _form(match.group(1), match.group(2), mode, where)
        return Axis(
            key=key,
            definition=definition,
            law=fields.get("law", "values"),
            values=fields.get("values", ()),
            low=fields.get("low", math.nan),
            high=fields.get("high", math.nan),
            integer=fields.get("integer", False),
        )
    raw_values = definition if isinstance(definition, list) else [definition]
    if not raw_values:
        raise SweepError(f"{where}: no values")
    values = tuple(_scalar(v, where) for v in raw_values)
    text = any(isinstance(v, str) for v in values)
    if text and not all(isinstance(v, str) for v in values):
        raise SweepError(f"{where}: values mix numbers and text: {short_repr(list(values))}")
    if text and parts[0] == "poles":
        raise SweepError(
            f"{where}: pole axes take numbers (real or imaginary parts, 1/s), got {short_repr(list(values))}"
        )
    integer = not text and all(isinstance(v, int) for v in values)
    return Axis(key=key, definition=definition, values=values, text=text, integer=integer)


def check_axes(axes, base: Experiment, where: str) -> None:
    """Check that a spec's axes go together and with its base.

    Parameters
    ----------
    axes : sequence of Axis
        The spec's axes.
    base : mlflc.config.Experiment
        The base experiment.
    where : str
        The spec, for the messages.

    Raises
    ------
    SweepError
        Pole axes on a base without ``controller.poles``, two axes on the same pole, or
        ``controller.poles`` or ``controller.scaling_factors`` swept together with pole axes or
        ``paper_design``.
    """
    pole_axes = [a for a in axes if a.is_pole]
    if not pole_axes and not any(a.is_design for a in axes):
        return
    if base.controller.poles is None and not any(a.is_design for a in axes):
        raise SweepError(f"{where}: pole axes need a base designed by controller.poles (it gives scaling_factors)")
    seen: dict = {}
    for axis in pole_axes:
        target = _pole_target(parse_key(axis.key))
        if target in seen:
            raise SweepError(f"{where}: {axis.key} and {seen[target]} are the same axis")
        seen[target] = axis.key
    designs = [a for a in axes if a.is_design]
    clash = [a.key for a in axes if a.key.startswith(("controller.poles", "controller.scaling_factors"))]
    if designs and clash:
        raise SweepError(f"{where}: {clash[0]} cannot be swept together with {DESIGN_AXIS}, which sets the poles")
    if not pole_axes:
        return
    if clash:
        raise SweepError(
            f"{where}: {clash[0]} cannot be swept together with pole axes; use poles.real[k] and poles.pairs[k].re|im"
        )


def value_at(experiment: Experiment, axis: Axis):
    """The value a resolved experiment has for an axis (NaN or '' when it has none).

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        A resolved experiment.
    axis : Axis
        The axis.

    Returns
    -------
    object
        For ``paper_design`` the design's name, for a pole axis the pole's part, else the value at
        the key.
    """
    missing = "" if axis.text else math.nan
    if axis.is_design:
        poles = experiment.controller.poles
        found = [name for name, design in DESIGNS.items() if poles is not None and list(design) == list(poles)]
        return found[0] if found else missing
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


def parse_set(item: str, spec_data: dict) -> None:
    """Apply one ``--set KEY=VALUES`` to the raw spec (a grid axis, or a random one in a random sweep).

    Parameters
    ----------
    item : str
        ``KEY=VALUES``: a list, a value or a form such as ``linspace(-1,-0.1,10)``.
    spec_data : dict
        The raw spec, changed in place.

    Raises
    ------
    SweepError
        An item without a key or values, or values that are not valid YAML.
    """
    where = f"--set {short_repr(item)}"
    if "=" not in item:
        raise SweepError(f"{where}: expected KEY=VALUES, e.g. 'poles.real=linspace(-1,-0.1,10)'")
    key, text = (s.strip() for s in item.split("=", 1))
    if not key or not text:
        raise SweepError(f"{where}: expected KEY=VALUES, e.g. 'poles.real=linspace(-1,-0.1,10)'")
    if _FORM.match(text):
        value = text
    else:
        try:
            value = rawdata.parse(text)
        except rawdata.YAMLInputError as exc:
            raise SweepError(
                f"{where}: VALUES must be a form such as linspace(a, b, n) or YAML, e.g. [1000, 1500] ({exc})"
            ) from None
    if isinstance(spec_data.get("random"), dict):
        axes = spec_data["random"].setdefault("axes", {})
    else:
        if spec_data.get("grid") is None:
            spec_data["grid"] = {}
        axes = spec_data["grid"]
    if not isinstance(axes, dict):
        raise SweepError(f"{where}: the spec's axes are not a mapping")
    axes[key] = value
