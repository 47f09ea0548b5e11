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
what was expected, e.g. ``varying.yaml: gait.schedule[1].T_m: must be > 0``.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    ValidationError,
    field_validator,
    model_validator,
)

from . import design, paper
from .status import MOTORS


class ConfigError(Exception):
    """An invalid experiment file or override; the message is meant for the user as is."""


# Full precision on output, so that a resolved config.yaml reproduces the run exactly.
Pole = Annotated[complex, BeforeValidator(design.parse_pole), PlainSerializer(design.pole_text)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True, validate_default=True)


class Motors(_Model):
    """The motors between the controller and the joints (all ideal by default, E21)."""

    torque_limit: float | list[float] | None = Field(
        None, description="|T| limit of each motor [ankle, hip_torso, hip_swing], N·m; one number for all"
    )
    time_constant: float = Field(0.0, ge=0, description="first-order lag of the motors' torque, s (0: none)")
    delay_periods: int = Field(
        0, ge=0, le=1000, description="control periods between a controller update and the motors acting on it"
    )

    @field_validator("torque_limit")
    @classmethod
    def _limits(cls, v):
        values = [v] * 3 if isinstance(v, (int, float)) else v
        if values is not None and (len(values) != 3 or not all(x > 0 for x in values)):
            raise ValueError("must be a number > 0 or three numbers > 0 (N·m per motor)")
        return v

    def limits(self) -> list[float]:
        """The three torque limits, N·m (inf for none)."""
        if self.torque_limit is None:
            return [math.inf] * 3
        if isinstance(self.torque_limit, (int, float)):
            return [float(self.torque_limit)] * 3
        return [float(x) for x in self.torque_limit]

    @property
    def ideal(self) -> bool:
        return self.torque_limit is None and self.time_constant == 0 and self.delay_periods == 0


class Sensors(_Model):
    """What the controller measures of the state (exact by default, E21)."""

    angle_noise_deg: float = Field(0.0, ge=0, description="std of Gaussian noise on the measured angles, deg")
    rate_noise_deg_s: float = Field(0.0, ge=0, description="std of Gaussian noise on the measured rates, deg/s")
    angle_resolution_deg: float = Field(0.0, ge=0, description="encoder quantization of the angles, deg (0: none)")
    rate_resolution_deg_s: float = Field(0.0, ge=0, description="quantization of the rates, deg/s (0: none)")
    seed: int = Field(0, ge=0, lt=2**63, description="seed of the noise")

    @property
    def ideal(self) -> bool:
        return not (
            self.angle_noise_deg or self.rate_noise_deg_s or self.angle_resolution_deg or self.rate_resolution_deg_s
        )


class RobotParameters(_Model):
    """Three-link biped (Table 1; E2 for what the paper leaves out). Lengths m, masses kg."""

    l1: float = Field(paper.ROBOT["l1"], gt=0, description="stance leg length, m")
    l2: float = Field(paper.ROBOT["l2"], gt=0, description="hip to torso centre of mass, m")
    l3: float = Field(paper.ROBOT["l3"], gt=0, description="swing leg length, m")
    m1: float = Field(paper.ROBOT["m1"], gt=0)
    m2: float = Field(paper.ROBOT["m2"], gt=0)
    m3: float = Field(paper.ROBOT["m3"], gt=0)
    la1: float | None = Field(None, gt=0, description="hip to stance-leg CoM, m (default l1/2)")
    la3: float | None = Field(None, gt=0, description="hip to swing-leg CoM, m (default l3/2)")
    I1: float | None = Field(None, gt=0, description="stance-leg inertia about its CoM, kg m² (rod)")
    I2: float | None = Field(None, gt=0, description="torso inertia about its CoM, kg m² (rod of 2 l2)")
    I3: float | None = Field(None, gt=0, description="swing-leg inertia about its CoM, kg m² (rod)")
    g: float = Field(9.81, gt=0, description="gravity, m/s²")
    motors: Motors = Field(default_factory=Motors)
    sensors: Sensors = Field(default_factory=Sensors)

    @model_validator(mode="after")
    def _defaults(self):
        # E2: uniform rods; the torso is a rod of length 2 l2 centred at l2.
        if self.la1 is None:
            self.la1 = self.l1 / 2
        if self.la3 is None:
            self.la3 = self.l3 / 2
        if self.I1 is None:
            self.I1 = self.m1 * self.l1**2 / 12
        if self.I2 is None:
            self.I2 = self.m2 * (2 * self.l2) ** 2 / 12
        if self.I3 is None:
            self.I3 = self.m3 * self.l3**2 / 12
        if self.la1 > self.l1:
            raise ValueError("la1 must not exceed l1")
        if self.la3 > self.l3:
            raise ValueError("la3 must not exceed l3")
        return self

    def to_array(self):
        """The flat ``plant`` array of :mod:`mlflc.model`."""
        import numpy as np

        return np.array(
            [
                self.m1,
                self.m2,
                self.m3,
                self.l1,
                self.l2,
                self.l3,
                self.la1,
                self.la3,
                self.I1,
                self.I2,
                self.I3,
                self.g,
            ]
        )


class ScheduleSegment(_Model):
    """One gait-speed segment: from time ``from`` (s) on, steps use θm and T_m."""

    start: float = Field(0.0, alias="from", ge=0, description="s")
    theta_m_deg: float = Field(gt=0, lt=90)
    T_m: float = Field(gt=0, description="single-support period, s")


class Gait(_Model):
    """Reference gait, Eqs. (5)–(7) with E3."""

    omega: float | Literal["model"] = Field(paper.OMEGA, description="gait constant, 1/s, or 'model' (E2)")
    schedule: list[ScheduleSegment] = Field(
        default_factory=lambda: [ScheduleSegment(start=0.0, theta_m_deg=paper.THETA_M_DEG, T_m=paper.STEP_PERIOD)],
        min_length=1,
    )
    switching: Literal["nearest_touchdown", "step_start"] = Field(
        "nearest_touchdown",
        description="when a segment takes effect: at the touchdown nearest its 'from' (E17), or at the first "
        "step that starts after it",
    )
    transition: Literal["blend", "jump"] = Field(
        "blend", description="the first step of a new segment: a transition step (E17), or the new gait at once"
    )

    @field_validator("omega")
    @classmethod
    def _omega_positive(cls, v):
        if v != "model" and not v > 0:
            raise ValueError("must be > 0 or 'model'")
        return v

    @field_validator("schedule")
    @classmethod
    def _ordered(cls, v):
        if v[0].start != 0:
            raise ValueError("the first segment must start at from: 0")
        for a, b in itertools.pairwise(v):
            if not b.start > a.start:
                raise ValueError("segments must be in increasing 'from' order")
        return v


class Controller(_Model):
    """The MLFLC: normalized scaling factors (from poles), gains G_u, FSC shape, actuation."""

    poles: list[Pole] | None = Field(None, description="five poles of the switching surface")
    normalization: float = paper.NORMALIZATION
    scaling_factors: list[list[float]] | None = Field(None, description="explicit 3 x 6; overrides poles")
    gains: list[float] = Field(list(paper.GAINS), min_length=3, max_length=3, description="G_u, N·m")
    labels: int = Field(7, ge=3, description="fuzzy sets per FSC input (odd)")
    output_levels: list[float] | None = None
    actuation: Literal["decoupled", "paper"] = "decoupled"

    @field_validator("normalization")
    @classmethod
    def _nonzero(cls, v):
        if v == 0 or not math.isfinite(v):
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
        return self

    def design_matrix(self):
        """Normalized scaling factors, shape (3, 6)."""
        import numpy as np

        if self.scaling_factors is not None:
            return np.array(self.scaling_factors, dtype=float)
        return design.scaling_factors(self.poles, self.normalization)


class Simulation(_Model):
    """Integration, control timing (E9), events (E8) and the end of a run."""

    duration: float = Field(10.0, gt=0, description="s")
    dt: float = Field(1e-4, gt=0, description="RK4 step, s")
    control_period: float = Field(1e-3, gt=0, description="zero-order-hold controller period, s")
    record_every: int = Field(10, ge=1, description="integration steps per stored sample")
    initial_offset_deg: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3)
    initial_rate_offset_deg_s: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3)
    impact: Literal["none", "rigid"] = "none"
    touchdown_fraction: float = Field(0.5, ge=0, le=1, description="of θm the stance leg must pass (E8)")
    fall_hip_height: float = Field(0.4, description="m; a hip lower than this is a fall")
    fall_angle_deg: float = Field(90.0, gt=0, le=180)

    @model_validator(mode="after")
    def _grid(self):
        ratio = self.control_period / self.dt
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(
                f"control_period ({self.control_period:g} s) must be a whole multiple of dt ({self.dt:g} s)"
            )
        if self.duration / self.dt > 2e9:
            raise ValueError("duration / dt is too large")
        return self

    @property
    def control_every(self) -> int:
        return round(self.control_period / self.dt)

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.dt)


class Metrics(_Model):
    """Weights of the paper's index, Eq. (4) (Q and R diagonal, E6: Q = I6, R = I3), and the
    tolerances of the absolute index (E13)."""

    state_weights: list[float] = Field([1.0] * 6, min_length=6, max_length=6)
    torque_weights: list[float] = Field([1.0] * 3, min_length=3, max_length=3)
    angle_tolerance_deg: float = Field(1.0, gt=0, description="angle error of one unit of the absolute index, deg")
    rate_tolerance_deg_s: float = Field(10.0, gt=0, description="rate error of one unit of the absolute index, deg/s")
    torque_tolerance: list[float] | None = Field(
        None, min_length=3, max_length=3, description="motor torque of one unit of the absolute index, N·m; default G_u"
    )


class Ensemble(_Model):
    """Several runs of the experiment from perturbed starts (E14, :mod:`mlflc.ensemble`)."""

    members: int = Field(1, ge=1, le=100_000, description="runs; 1 is a single run")
    initial_offset_std_deg: list[float] = Field(
        [1e-6, 1e-6, 1e-6], min_length=3, max_length=3, description="std of the start's angle perturbation, deg"
    )
    initial_rate_offset_std_deg_s: list[float] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="std of the start's rate perturbation, deg/s"
    )
    seed: int = Field(0, ge=0, lt=2**63)

    @field_validator("initial_offset_std_deg", "initial_rate_offset_std_deg_s")
    @classmethod
    def _non_negative(cls, v):
        if not all(x >= 0 for x in v):
            raise ValueError("standard deviations must be >= 0")
        return v


class Expectation(_Model):
    """What a run (or each member of an ensemble) must show: a status, or a metric within bounds.

    ``fraction`` of the members must satisfy it (1 by default; for a single run, the run).
    """

    status: Literal["completed", "fell", "diverged"] | None = None
    metric: str | None = Field(None, description="a metric, NAME[i] for one component, or a vector NAME (worst)")
    min: float | None = None
    max: float | None = None
    fraction: float = Field(1.0, gt=0, le=1)

    @model_validator(mode="after")
    def _one_thing(self):
        from .metrics import parse_metric_key

        if (self.status is None) == (self.metric is None):
            raise ValueError("an expectation names either a status or a metric")
        if self.metric is not None:
            parse_metric_key(self.metric)
            if self.min is None and self.max is None:
                raise ValueError(f"expectation on {self.metric}: give min, max or both")
        elif self.min is not None or self.max is not None:
            raise ValueError("min and max go with a metric, not a status")
        return self

    def text(self) -> str:
        """The expectation as one line, e.g. ``rms_error_deg[0] <= 2`` or ``status = completed``."""
        if self.status is not None:
            what = f"status = {self.status}"
        elif self.min is not None and self.max is not None:
            what = f"{self.min:g} <= {self.metric} <= {self.max:g}"
        elif self.min is not None:
            what = f"{self.metric} >= {self.min:g}"
        else:
            what = f"{self.metric} <= {self.max:g}"
        return what if self.fraction == 1 else f"{what} (in {self.fraction:.0%} of members)"


class TouchdownForce(_Model):
    """Ground reaction mass_kg·g on the trailing foot for ``duration`` after each touchdown (Figs. 11–12)."""

    type: Literal["touchdown_force"]
    mass_kg: float = Field(gt=0)
    duration: float = Field(0.1, gt=0, description="s")
    direction: list[float] | None = Field(None, min_length=2, max_length=2, description="[x, y]; default up")

    @field_validator("direction")
    @classmethod
    def _unit(cls, v):
        if v is not None and math.hypot(*v) == 0:
            raise ValueError("must not be the zero vector")
        return v


class TorquePulse(_Model):
    """Extra motor torque (N·m) on one joint from ``start`` for ``duration`` s."""

    type: Literal["torque_pulse"]
    joint: Literal[MOTORS]  # type: ignore[valid-type]
    start: float = Field(ge=0)
    duration: float = Field(gt=0)
    torque: float


class Push(_Model):
    """Horizontal force (N, + forward) at the hip from ``start`` for ``duration`` s."""

    type: Literal["push"]
    start: float = Field(ge=0)
    duration: float = Field(gt=0)
    force: float


class Payload(_Model):
    """Extra torso mass the controller was not designed for, at ``position`` m from the hip."""

    type: Literal["payload"]
    mass_kg: float = Field(gt=0)
    position: float | None = Field(None, ge=0, description="m from the hip along the torso; default its CoM")


Disturbance = Annotated[TouchdownForce | TorquePulse | Push | Payload, Field(discriminator="type")]
DISTURBANCE_TYPES = ("touchdown_force", "torque_pulse", "push", "payload")


class Experiment(_Model):
    """One experiment file."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", max_length=100)
    description: str = ""
    robot: RobotParameters = Field(default_factory=RobotParameters)
    gait: Gait = Field(default_factory=Gait)
    controller: Controller = Field(default_factory=Controller)
    simulation: Simulation = Field(default_factory=Simulation)
    metrics: Metrics = Field(default_factory=Metrics)
    disturbances: list[Disturbance] = Field(default_factory=list)
    ensemble: Ensemble = Field(default_factory=Ensemble)
    expect: list[Expectation] = Field(default_factory=list)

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


def _location(loc) -> str:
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
        out += f".{part}" if out else str(part)
    return out or "(top level)"


def _expectation(err) -> str:
    kind = err["type"]
    ctx = err.get("ctx", {})
    bounds = {
        "greater_than": (">", "gt"),
        "greater_than_equal": (">=", "ge"),
        "less_than": ("<", "lt"),
        "less_than_equal": ("<=", "le"),
    }
    if kind in bounds:
        sign, key = bounds[kind]
        return f"must be {sign} {ctx[key]:g}"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required"
    if kind in ("float_parsing", "float_type", "int_parsing", "int_type", "int_from_float"):
        return f"must be a {'whole ' if kind.startswith('int') else ''}number, got {err.get('input')!r}"
    if kind in ("too_short", "too_long"):
        return f"must have {ctx.get('min_length', ctx.get('max_length'))} items, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {err.get('input')!r}"
    if kind == "union_tag_invalid":
        return f"type must be one of {', '.join(DISTURBANCE_TYPES)}, got {ctx.get('tag')!r}"
    if kind == "union_tag_not_found":
        return f"needs a 'type' ({', '.join(DISTURBANCE_TYPES)})"
    if kind == "string_pattern_mismatch":
        return "must start with a letter or digit and use only letters, digits, '.', '_' and '-'"
    if kind in ("list_type", "dict_type", "model_type"):
        return f"must be a {'list' if kind == 'list_type' else 'mapping'}, got {type(err.get('input')).__name__}"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"]


def format_validation_error(source: str, exc: ValidationError, overrides=()) -> str:
    """One message naming the file (and override, if one is to blame), field paths and expectations."""
    keys = [(o, o.split("=", 1)[0].strip()) for o in overrides]
    lines = []
    for err in exc.errors():
        where = _location(err["loc"])
        blame = next((o for o, key in keys if where == key or where.startswith((key + ".", key + "["))), None)
        prefix = f"{source}: override {blame!r}: " if blame else f"{source}: "
        lines.append(f"{prefix}{where}: {_expectation(err)}")
    return "\n".join(dict.fromkeys(lines))


# ----------------------------------------------------------------------------- overrides

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_key(key: str) -> list:
    """``controller.gains[0]`` → ``['controller', 'gains', 0]``; raises ``ValueError`` if malformed."""
    parts: list = []
    for chunk in key.split("."):
        pos = 0
        if not chunk:
            raise ValueError(f"malformed key {key!r}")
        while pos < len(chunk):
            m = _TOKEN.match(chunk, pos)
            if not m or (m.group(1) and pos != 0):
                raise ValueError(f"malformed key {key!r}")
            parts.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
    return parts


def set_path(data: dict, parts: list, value, key: str) -> None:
    """Set ``data[parts...] = value``, creating mappings; list indices must exist."""
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise ValueError(f"{key}: index [{part}] does not exist")
            if last:
                node[part] = value
            else:
                node = node[part]
            continue
        if not isinstance(node, dict):
            raise ValueError(f"{key}: {part!r} is not inside a mapping")
        if last:
            node[part] = value
        else:
            if node.get(part) is None:
                node[part] = {}
            node = node[part]


def apply_overrides(data: dict, overrides, source: str) -> dict:
    """Apply ``KEY=VALUE`` strings (values parsed as YAML) to raw experiment data."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{source}: override {item!r}: expected KEY=VALUE, e.g. simulation.duration=2")
        key, text = (s.strip() for s in item.split("=", 1))
        try:
            value = yaml.safe_load(text) if text else None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{source}: override {item!r}: value is not valid YAML ({_yaml_problem(exc)})") from None
        try:
            set_path(data, parse_key(key), value, key)
        except ValueError as exc:
            raise ConfigError(f"{source}: override {item!r}: {exc}") from None
    return data


def _yaml_problem(exc) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is not None:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return problem


def read_yaml(path: Path) -> Any:
    """Parse a YAML file, turning every failure into a :class:`ConfigError` naming the file."""
    if not path.exists():
        raise ConfigError(f"{path}: no such file")
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not an experiment file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: YAML syntax error at {_yaml_problem(exc)}") from None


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
        The YAML file.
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
