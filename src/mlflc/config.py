"""Experiment files: pydantic models, loading, dotted overrides and readable errors.

An experiment is one YAML file::

    name: fig09_small_error
    robot: {m2: 49.0}                       # Table 1 and the E2 defaults
    gait:
      omega: 3.094                          # or "model" for the value of E2
      schedule:                             # each step uses the segment in force when it starts
        - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
    controller:
      poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]   # or scaling_factors: 3 x 6
      normalization: 62.8
      gains: [1500, 1000, 1500]             # de-normalized scaling factors G_u, N·m
      actuation: decoupled                  # or paper (E5)
    simulation: {duration: 10, dt: 1.0e-4, control_period: 1.0e-3, impact: none}
    disturbances:
      - {type: touchdown_force, mass_kg: 3}

Every error becomes one :class:`ConfigError` whose text names the file, the field path and
what was expected, e.g. ``varying.yaml: gait.schedule[1].T_m: must be > 0``; a message has at
most :data:`MAX_MESSAGE_LINES` lines and quotes at most 80 characters of a bad value
(:func:`mlflc.rawdata.short_repr`).

Validation rules every section follows (new sections: subclass :class:`Section`, use the
annotated types below, raise :class:`FieldError` from a model validator):

* every float is finite (:data:`Finite` and its variants) unless its field says otherwise;
* a boolean or a string is never a number (pydantic's strict mode); whole numbers are ints
  (:data:`Integer`, :data:`Count`); poles may be text such as ``"-6+5j"`` (:data:`Pole`);
* what would allocate or run without bound is refused with the numbers (:data:`MAX_STEPS`,
  :data:`MAX_STORED_SAMPLES`, :data:`MAX_LABELS`, :data:`MIN_DT`, :data:`MAX_TEXT_LENGTH`);
* files and override values are read by :mod:`mlflc.rawdata` (:func:`read_yaml`):
  regular files of bounded size, no duplicate keys, bounded alias expansion and nesting,
  and YAML 1.2 floats such as ``1e-4`` (YAML 1.1 reads them as text).
"""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)

from . import design, paper, rawdata
from .rawdata import clip, key_text, parse_key, set_path, short_repr
from .status import MOTORS

# ----------------------------------------------------------------------------- limits

#: Most RK4 steps of one run (duration / dt): hours of kernel time at the measured speed.
MAX_STEPS = 10**10
#: Most stored samples of one run (duration / dt / record_every + 1), each a row of every series.
MAX_STORED_SAMPLES = 10**8
#: Smallest RK4 step, s: the kernel's buffers hold about one simulated second of samples and
#: touchdowns, 1 / dt rows at record_every 1.
MIN_DT = 1e-6
#: Most fuzzy sets per FSC input: the rule table is labels² float64, 8 MB at 1001.
MAX_LABELS = 1001
#: Longest free text (a description), characters.
MAX_TEXT_LENGTH = 10_000
#: Most lines of one error message.
MAX_MESSAGE_LINES = 5


class ConfigError(Exception):
    """An invalid experiment file or override; the message is meant for the user as is."""


class FieldError(ValueError):
    """An error a model validator finds in one field: ``path`` is relative to the model (``schedule[1].T_m``)."""

    def __init__(self, path: str, message: str):
        super().__init__(message)
        self.path = path


# ----------------------------------------------------------------------------- field types

#: A finite float; NaN, ±inf, booleans and strings are refused.
Finite = Annotated[float, Strict(), AllowInfNan(False)]
PositiveFinite = Annotated[Finite, Field(gt=0)]
NonNegativeFinite = Annotated[Finite, Field(ge=0)]
#: A whole number given as an int (not a bool, a float such as 7.0, or a string).
Integer = Annotated[int, Strict()]
Count = Annotated[Integer, Field(ge=1)]
#: Free text of at most :data:`MAX_TEXT_LENGTH` characters.
Text = Annotated[str, Field(max_length=MAX_TEXT_LENGTH)]
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
#: A name for files and rows: letters, digits, '.', '_', '-'.
Name = Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]


def _finite_pole(z: complex) -> complex:
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ValueError(f"a pole must be finite, got {clip(design.format_pole(z))}")
    return z


#: A pole: a number, text such as ``"-6+5j"`` or an [re, im] pair; written back at full precision.
Pole = Annotated[
    complex, BeforeValidator(design.parse_pole), AfterValidator(_finite_pole), PlainSerializer(design.pole_text)
]


class Section(BaseModel):
    """Base of every section of an experiment file: unknown keys are errors, defaults are validated."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, validate_default=True)


# ----------------------------------------------------------------------------- sections


class RobotParameters(Section):
    """Three-link biped (Table 1; E2 for what the paper leaves out). Lengths m, masses kg."""

    l1: PositiveFinite = Field(paper.ROBOT["l1"], description="stance leg length, m")
    l2: PositiveFinite = Field(paper.ROBOT["l2"], description="hip to torso centre of mass, m")
    l3: PositiveFinite = Field(paper.ROBOT["l3"], description="swing leg length, m")
    m1: PositiveFinite = paper.ROBOT["m1"]
    m2: PositiveFinite = paper.ROBOT["m2"]
    m3: PositiveFinite = paper.ROBOT["m3"]
    la1: PositiveFinite | None = Field(None, description="hip to stance-leg CoM, m (default l1/2)")
    la3: PositiveFinite | None = Field(None, description="hip to swing-leg CoM, m (default l3/2)")
    I1: PositiveFinite | None = Field(None, description="stance-leg inertia about its CoM, kg m² (rod)")
    I2: PositiveFinite | None = Field(None, description="torso inertia about its CoM, kg m² (rod of 2 l2)")
    I3: PositiveFinite | None = Field(None, description="swing-leg inertia about its CoM, kg m² (rod)")
    g: PositiveFinite = Field(9.81, description="gravity, m/s²")

    @model_validator(mode="after")
    def _defaults(self):
        # E2: uniform rods; the torso is a rod of length 2 l2 centred at l2.
        if self.la1 is None:
            self.la1 = self.l1 / 2
        if self.la3 is None:
            self.la3 = self.l3 / 2
        # Products, not powers: a float power raises OverflowError where a product gives inf.
        if self.I1 is None:
            self.I1 = self.m1 * self.l1 * self.l1 / 12
        if self.I2 is None:
            self.I2 = self.m2 * (2 * self.l2) * (2 * self.l2) / 12
        if self.I3 is None:
            self.I3 = self.m3 * self.l3 * self.l3 / 12
        if self.la1 > self.l1:
            raise ValueError("la1 must not exceed l1")
        if self.la3 > self.l3:
            raise ValueError("la3 must not exceed l3")
        for key in ("I1", "I2", "I3"):
            if not math.isfinite(getattr(self, key)):
                raise FieldError(key, "the default inertia of a rod (m·l²/12) overflows; give it explicitly")
        return self

    def to_array(self):
        """The flat ``plant`` array of :mod:`mlflc.model`."""
        import numpy as np

        names = ("m1", "m2", "m3", "l1", "l2", "l3", "la1", "la3", "I1", "I2", "I3", "g")
        return np.array([getattr(self, name) for name in names])


class ScheduleSegment(Section):
    """One gait-speed segment: from time ``from`` (s) on, steps use θm and T_m."""

    start: NonNegativeFinite = Field(0.0, alias="from", description="s")
    theta_m_deg: Annotated[Finite, Field(gt=0, lt=90)]
    T_m: PositiveFinite = Field(description="single-support period, s; at least simulation.control_period")


class Gait(Section):
    """Reference gait, Eqs. (5)–(7) with E3."""

    omega: float | Literal["model"] = Field(paper.OMEGA, description="gait constant, 1/s, or 'model' (E2)")
    schedule: list[ScheduleSegment] = Field(
        default_factory=lambda: [ScheduleSegment(start=0.0, theta_m_deg=paper.THETA_M_DEG, T_m=paper.STEP_PERIOD)],
        min_length=1,
    )

    @field_validator("omega", mode="plain")
    @classmethod
    def _omega(cls, v):
        if isinstance(v, str) and v == "model":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be a finite number > 0 or 'model', got {short_repr(v)}")
        return float(v)

    @field_validator("schedule")
    @classmethod
    def _ordered(cls, v):
        if v[0].start != 0:
            raise ValueError("the first segment must start at from: 0")
        for a, b in itertools.pairwise(v):
            if not b.start > a.start:
                raise ValueError("segments must be in increasing 'from' order")
        return v


class Controller(Section):
    """The MLFLC: normalized scaling factors (from poles), gains G_u, FSC shape, actuation."""

    poles: list[Pole] | None = Field(None, description="five poles of the switching surface")
    normalization: Finite = paper.NORMALIZATION
    scaling_factors: list[list[Finite]] | None = Field(None, description="explicit 3 x 6; overrides poles")
    gains: list[Finite] = Field(list(paper.GAINS), min_length=3, max_length=3, description="G_u, N·m")
    labels: Annotated[Integer, Field(ge=3)] = Field(
        7, description=f"fuzzy sets per FSC input (odd, at most {MAX_LABELS}: the rule table is labels² floats)"
    )
    output_levels: list[Finite] | None = None
    actuation: Literal["decoupled", "paper"] = "decoupled"

    @field_validator("normalization")
    @classmethod
    def _nonzero(cls, v):
        if v == 0:
            raise ValueError("must be a non-zero number")
        return v

    @field_validator("poles")
    @classmethod
    def _pole_pairs(cls, v):
        if v is None:
            return v
        if len(v) != 5:
            raise ValueError(f"five poles are needed (one surface of degree 5), got {len(v)}")
        design.check_conjugate_pairs(v)
        return v

    @field_validator("scaling_factors")
    @classmethod
    def _shape(cls, v):
        if v is not None and (len(v) != 3 or any(len(row) != 6 for row in v)):
            raise ValueError("must be a 3 x 6 matrix (one row per joint, over [x1, ẋ1, x2, ẋ2, x3, ẋ3])")
        return v

    @field_validator("labels")
    @classmethod
    def _odd(cls, v):
        if v % 2 == 0:
            raise ValueError("must be odd (the rule table needs a zero label)")
        if v > MAX_LABELS:
            raise ValueError(
                f"{v} labels make a {v} x {v} rule table of {8 * v * v / 2**30:.3g} GiB; at most {MAX_LABELS} "
                f"({8 * MAX_LABELS**2 / 2**20:.3g} MiB)"
            )
        return v

    @model_validator(mode="after")
    def _levels(self):
        if self.poles is not None and self.scaling_factors is not None:
            raise ValueError("give either poles or scaling_factors, not both")
        if self.poles is None and self.scaling_factors is None:
            self.poles = list(paper.DESIGNS["fig09_small_error"])
        if self.output_levels is not None:
            lv = self.output_levels
            if len(lv) != self.labels:
                raise ValueError(f"output_levels must have {self.labels} values (one per label)")
            if any(b < a for a, b in itertools.pairwise(lv)):
                raise ValueError("output_levels must be non-decreasing")
        if not all(math.isfinite(x) for x in self.design_matrix().flat):
            raise FieldError("poles", "the scaling factors (characteristic coefficients / normalization) overflow")
        return self

    def design_matrix(self):
        """Normalized scaling factors, shape (3, 6)."""
        import numpy as np

        if self.scaling_factors is not None:
            return np.array(self.scaling_factors, dtype=float)
        return design.scaling_factors(self.poles, self.normalization)


class Simulation(Section):
    """Integration, control timing (E9), events (E8) and the end of a run."""

    duration: PositiveFinite = Field(
        10.0, description=f"s; at least dt, and at most {MAX_STEPS:.0e} RK4 steps (duration / dt)"
    )
    dt: Annotated[Finite, Field(ge=MIN_DT)] = Field(1e-4, description=f"RK4 step, s (at least {MIN_DT:g})")
    control_period: PositiveFinite = Field(
        1e-3, description=f"zero-order-hold controller period, s; a multiple of dt, at most {MAX_STEPS:.0e} of them"
    )
    record_every: Annotated[Count, Field(le=MAX_STEPS)] = Field(
        10, description=f"integration steps per stored sample; at most {MAX_STORED_SAMPLES:.0e} samples per run"
    )
    initial_offset_deg: list[Finite] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3)
    initial_rate_offset_deg_s: list[Finite] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3)
    impact: Literal["none", "rigid"] = "none"
    touchdown_fraction: Annotated[Finite, Field(ge=0, le=1)] = Field(
        0.5, description="of θm the stance leg must pass (E8)"
    )
    fall_hip_height: Finite = Field(0.4, description="m; a hip lower than this is a fall")
    fall_angle_deg: Annotated[Finite, Field(gt=0, le=180)] = 90.0

    @model_validator(mode="after")
    def _grid(self):
        ratio = self.control_period / self.dt
        if ratio > MAX_STEPS:
            raise FieldError(
                "control_period", f"{self.control_period:g} s is {ratio:.3g} steps of dt, more than {MAX_STEPS:.0e}"
            )
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise FieldError(
                "control_period", f"{self.control_period:g} s must be a whole multiple of dt ({self.dt:g} s)"
            )
        steps = self.duration / self.dt
        if steps < 1:
            raise FieldError(
                "duration",
                f"{self.duration:g} s is shorter than dt ({self.dt:g} s): the run would have no integration step",
            )
        if steps > MAX_STEPS:
            raise FieldError(
                "duration",
                f"{self.duration:g} s / dt {self.dt:g} s is {steps:.3g} RK4 steps, more than the {MAX_STEPS:.0e} "
                "a run may take",
            )
        samples = self.n_steps // self.record_every + 1
        if samples > MAX_STORED_SAMPLES:
            raise FieldError(
                "record_every",
                f"{self.n_steps} steps / record_every {self.record_every} store {samples:.3g} samples, more than "
                f"{MAX_STORED_SAMPLES:.0e}; raise record_every",
            )
        return self

    @property
    def control_every(self) -> int:
        return round(self.control_period / self.dt)

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.dt)


class Metrics(Section):
    """Weights of the performance index, Eq. (4): Q and R are diagonal (E6: Q = I6, R = I3)."""

    state_weights: list[NonNegativeFinite] = Field([1.0] * 6, min_length=6, max_length=6)
    torque_weights: list[NonNegativeFinite] = Field([1.0] * 3, min_length=3, max_length=3)


class TouchdownForce(Section):
    """Ground reaction mass_kg·g on the trailing foot for ``duration`` after each touchdown (Figs. 11–12)."""

    type: Literal["touchdown_force"]
    mass_kg: PositiveFinite
    duration: PositiveFinite = Field(0.1, description="s")
    direction: list[Finite] | None = Field(None, min_length=2, max_length=2, description="[x, y]; default up")

    @field_validator("direction")
    @classmethod
    def _unit(cls, v):
        if v is not None and not 0 < math.hypot(*v) < math.inf:
            raise ValueError("must be a non-zero vector of finite length")
        return v


class TorquePulse(Section):
    """Extra motor torque (N·m) on one joint from ``start`` for ``duration`` s."""

    type: Literal["torque_pulse"]
    joint: Literal[MOTORS]  # type: ignore[valid-type]
    start: NonNegativeFinite
    duration: PositiveFinite
    torque: Finite


class Push(Section):
    """Horizontal force (N, + forward) at the hip from ``start`` for ``duration`` s."""

    type: Literal["push"]
    start: NonNegativeFinite
    duration: PositiveFinite
    force: Finite


class Payload(Section):
    """Extra torso mass the controller was not designed for, at ``position`` m from the hip."""

    type: Literal["payload"]
    mass_kg: PositiveFinite
    position: NonNegativeFinite | None = Field(None, description="m from the hip along the torso; default its CoM")


Disturbance = Annotated[TouchdownForce | TorquePulse | Push | Payload, Field(discriminator="type")]
DISTURBANCE_TYPES = ("touchdown_force", "torque_pulse", "push", "payload")


class Experiment(Section):
    """One experiment file."""

    name: Name
    description: Text = ""
    robot: RobotParameters = Field(default_factory=RobotParameters)
    gait: Gait = Field(default_factory=Gait)
    controller: Controller = Field(default_factory=Controller)
    simulation: Simulation = Field(default_factory=Simulation)
    metrics: Metrics = Field(default_factory=Metrics)
    disturbances: list[Disturbance] = Field(default_factory=list)

    @model_validator(mode="after")
    def _steps_are_controlled(self):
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
        return self

    def to_dict(self) -> dict:
        """The resolved experiment, every default filled in, as plain YAML-able data."""
        return self.model_dump(mode="json", by_alias=True)

    def to_yaml(self) -> str:
        """The resolved experiment as YAML (what ``config.yaml`` in a run directory holds)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def sha256(self) -> str:
        """Hash of the resolved experiment: two files that mean the same run hash the same."""
        return hashlib.sha256(self.to_yaml().encode()).hexdigest()


# ----------------------------------------------------------------------------- errors

_TAGS = set(DISTURBANCE_TYPES)


def _location(loc, error=None) -> str:
    out = ""
    previous_index = False
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            previous_index = True
            continue
        if previous_index and part in _TAGS:
            previous_index = False
            continue
        previous_index = False
        if part == "start" and "schedule" in out and out.endswith("]"):
            part = "from"
        part = key_text(part)
        out += f".{part}" if out else part
    if isinstance(error, FieldError):
        out += f".{error.path}" if out else error.path
    return out or "(top level)"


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
        return "unknown key"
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


def format_validation_error(source: str, exc: ValidationError, overrides=()) -> str:
    """One message naming the file (and override, if one is to blame), field paths and expectations.

    At most :data:`MAX_MESSAGE_LINES` lines: the first errors, then how many more there are.
    """
    keys = [(o, o.split("=", 1)[0].strip()) for o in overrides]
    lines: dict[str, None] = {}
    for err in exc.errors():
        where = _location(err["loc"], err.get("ctx", {}).get("error"))
        blame = next((o for o, key in keys if where == key or where.startswith((key + ".", key + "["))), None)
        prefix = f"{source}: override {short_repr(blame)}: " if blame else f"{source}: "
        lines[f"{prefix}{where}: {_expectation(err)}"] = None
    shown = list(lines)
    if len(shown) > MAX_MESSAGE_LINES:
        shown[MAX_MESSAGE_LINES - 1 :] = [f"{source}: ... and {len(shown) - MAX_MESSAGE_LINES + 1} more errors"]
    return "\n".join(shown)


# ----------------------------------------------------------------------------- overrides


def apply_overrides(data: dict, overrides, source: str) -> dict:
    """Apply ``KEY=VALUE`` strings (values parsed as YAML, within :mod:`mlflc.rawdata`'s limits) to raw data."""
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
    """Parse a YAML file within :mod:`mlflc.rawdata`'s limits; every failure is a :class:`ConfigError` naming it."""
    try:
        return rawdata.parse(rawdata.read_text(path))
    except rawdata.YAMLInputError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def experiment_from_data(data: Any, source: str, default_name: str, overrides=()) -> Experiment:
    """Validate raw data (after overrides) into an :class:`Experiment`."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the file must be a mapping of sections (robot, gait, controller, ...)")
    apply_overrides(data, overrides, source)
    data.setdefault("name", default_name)
    try:
        return Experiment.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, overrides)) from None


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
    return experiment_from_data(read_yaml(path), str(path), path.stem, list(overrides))
