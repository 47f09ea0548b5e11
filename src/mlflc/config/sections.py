"""The sections of an experiment file: robot (with its motors and sensors), gait, controller,
simulation, ground, metrics, disturbances, ensemble and expectations."""

from __future__ import annotations

import functools
import itertools
import math
from typing import Annotated, Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from .. import design, paper
from ..rawdata import short_repr
from ..status import MOTORS
from .types import (
    MAX_LABELS,
    MAX_MEMBERS,
    MAX_STEPS,
    MAX_STORED_SAMPLES,
    MIN_DT,
    Count,
    FieldError,
    Finite,
    Integer,
    NonNegativeFinite,
    Pole,
    PositiveFinite,
    Section,
    Text,
)

# ----------------------------------------------------------------------------- sections


class Motors(Section):
    """The motors between the controller and the joints (all ideal by default, E21)."""

    torque_limit: PositiveFinite | list[PositiveFinite] | None = Field(
        None, description="|T| limit of each motor [ankle, hip_torso, hip_swing], N·m; one number for all"
    )
    time_constant: NonNegativeFinite = Field(0.0, description="first-order lag of the motors' torque, s (0: none)")
    delay_periods: Integer = Field(
        0, ge=0, le=1000, description="control periods between a controller update and the motors acting on it"
    )

    @field_validator("torque_limit")
    @classmethod
    def _three_limits(cls, v):
        if isinstance(v, list) and len(v) != 3:
            raise ValueError("must be a number > 0 or three numbers > 0 (N·m per motor)")
        return v

    def limits(self) -> list[float]:
        """The three torque limits, N·m (inf for none)."""
        if self.torque_limit is None:
            return [math.inf] * 3
        if isinstance(self.torque_limit, list):
            return [float(x) for x in self.torque_limit]
        return [float(self.torque_limit)] * 3

    @property
    def ideal(self) -> bool:
        """Whether the motors are ideal: no torque limit, no lag, no delay."""
        return self.torque_limit is None and self.time_constant == 0 and self.delay_periods == 0


class Sensors(Section):
    """What the controller measures of the state (exact by default, E21)."""

    angle_noise_deg: NonNegativeFinite = Field(0.0, description="std of Gaussian noise on the measured angles, deg")
    rate_noise_deg_s: NonNegativeFinite = Field(0.0, description="std of Gaussian noise on the measured rates, deg/s")
    angle_resolution_deg: NonNegativeFinite = Field(
        0.0, description="encoder quantization of the angles, deg (0: none)"
    )
    rate_resolution_deg_s: NonNegativeFinite = Field(0.0, description="quantization of the rates, deg/s (0: none)")
    seed: Integer = Field(0, ge=0, lt=2**63, description="seed of the noise")

    @property
    def ideal(self) -> bool:
        """Whether the sensors are exact: no noise, no quantization."""
        return not (
            self.angle_noise_deg or self.rate_noise_deg_s or self.angle_resolution_deg or self.rate_resolution_deg_s
        )


class RobotParameters(Section):
    """Three-link biped (Table 1; E2 for what the paper leaves out). Lengths m, masses kg."""

    l1: PositiveFinite = Field(paper.ROBOT["l1"], description="stance leg length, m")
    l2: PositiveFinite = Field(paper.ROBOT["l2"], description="hip to torso centre of mass, m")
    l3: PositiveFinite = Field(paper.ROBOT["l3"], description="swing leg length, m")
    m1: PositiveFinite = Field(paper.ROBOT["m1"], description="stance leg mass, kg")
    m2: PositiveFinite = Field(paper.ROBOT["m2"], description="torso mass, kg")
    m3: PositiveFinite = Field(paper.ROBOT["m3"], description="swing leg mass, kg")
    la1: PositiveFinite | None = Field(None, description="hip to stance-leg CoM, m (default l1/2)")
    la3: PositiveFinite | None = Field(None, description="hip to swing-leg CoM, m (default l3/2)")
    I1: PositiveFinite | None = Field(None, description="stance-leg inertia about its CoM, kg m² (rod)")
    I2: PositiveFinite | None = Field(None, description="torso inertia about its CoM, kg m² (rod of 2 l2)")
    I3: PositiveFinite | None = Field(None, description="swing-leg inertia about its CoM, kg m² (rod)")
    g: PositiveFinite = Field(9.81, description="gravity, m/s²")
    motors: Motors = Field(default_factory=Motors, description="torque limits, lag and delay of the motors (E21)")
    sensors: Sensors = Field(default_factory=Sensors, description="noise and quantization of the measurements (E21)")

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
        """The flat ``plant`` array of :mod:`mlflc.model`, in the order of its ``PLANT_NAMES``."""
        import numpy as np

        from ..model import PLANT_NAMES

        return np.array([getattr(self, name) for name in PLANT_NAMES])


class ScheduleSegment(Section):
    """One gait-speed segment: from time ``from`` (s) on, steps use θm and T_m."""

    start: NonNegativeFinite = Field(0.0, alias="from", description="s")
    theta_m_deg: Annotated[Finite, Field(gt=0, lt=90)] = Field(description="θm, the legs' angle at touchdown, deg")
    T_m: PositiveFinite = Field(description="single-support period, s; at least simulation.control_period")


class Gait(Section):
    """Reference gait, Eqs. (5)–(7) with E3."""

    omega: float | Literal["model"] = Field(paper.OMEGA, description="gait constant, 1/s, or 'model' (E2)")
    schedule: list[ScheduleSegment] = Field(
        default_factory=lambda: [ScheduleSegment(start=0.0, theta_m_deg=paper.THETA_M_DEG, T_m=paper.STEP_PERIOD)],
        min_length=1,
        description="the gait's segments, the first from 0 s, in increasing order of 'from'",
    )
    switching: Literal["nearest_touchdown", "step_start"] = Field(
        "nearest_touchdown",
        description="when a segment takes effect: at the touchdown nearest its 'from' (E17), or at the first "
        "step that starts after it",
    )
    transition: Literal["blend", "jump"] = Field(
        "blend", description="the first step of a new segment: a transition step (E17), or the new gait at once"
    )

    @field_validator("omega", mode="plain")
    @classmethod
    def _omega(cls, v):
        if isinstance(v, str) and v == "model":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be a finite number > 0 or 'model', got {short_repr(v)}")
        return float(v)

    def steps_by(self, t: float) -> float:
        """Reference steps the schedule plans by time ``t``, s: each segment's time over its T_m (a fraction too).

        Parameters
        ----------
        t : float
        """
        ends = [s.start for s in self.schedule[1:]] + [math.inf]
        return sum(max(0.0, min(end, t) - s.start) / s.T_m for s, end in zip(self.schedule, ends))

    def time_of_step(self, steps: float) -> tuple[float, float]:
        """When the schedule has planned ``steps`` steps (:meth:`steps_by`'s inverse), s, and T_m then, s.

        Parameters
        ----------
        steps : float
        """
        planned = 0.0
        for segment, following in zip(self.schedule, [*self.schedule[1:], None]):
            span = math.inf if following is None else following.start - segment.start
            if planned + span / segment.T_m >= steps:
                return segment.start + (steps - planned) * segment.T_m, segment.T_m
            planned += span / segment.T_m
        raise AssertionError("the last segment goes on for ever")  # pragma: no cover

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
    normalization: Finite = Field(
        paper.NORMALIZATION, description="divisor of the characteristic coefficients (the paper's 62.8, Eq. 30)"
    )
    scaling_factors: list[list[Finite]] | None = Field(None, description="explicit 3 x 6; overrides poles")
    gains: list[Finite] = Field(list(paper.GAINS), min_length=3, max_length=3, description="G_u, N·m")
    labels: Annotated[Integer, Field(ge=3)] = Field(
        7, description=f"fuzzy sets per FSC input (odd, at most {MAX_LABELS}: the rule table is labels² floats)"
    )
    output_levels: list[Finite] | None = Field(
        None, description="the FSC's singleton outputs, one per label, non-decreasing; default linear in [-1, 1] (E10)"
    )
    actuation: Literal["decoupled", "paper"] = Field(
        "decoupled", description="output l as the force on link l (T = B⁻¹u), or T = u through B as printed (E5)"
    )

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
        """Normalized scaling factors, shape (3, 6) (a new array each call)."""
        import numpy as np

        if self.scaling_factors is not None:
            return np.array(self.scaling_factors, dtype=float)
        return _pole_design(tuple(self.poles or ()), self.normalization).copy()

    def rule_table(self):
        """The FSC rule table of the controller's labels and output levels, (labels, labels) (a new array each call)."""
        levels = None if self.output_levels is None else tuple(self.output_levels)
        return _rule_table(self.labels, levels).copy()


# Validation computes a controller's design, and its run takes it again: a sweep's design
# would pay for the pole placement twice.
@functools.lru_cache(maxsize=64)
def _pole_design(poles: tuple, normalization: float):
    return design.scaling_factors(poles, normalization)


@functools.lru_cache(maxsize=16)
def _rule_table(labels: int, levels: tuple | None):
    from .. import fuzzy

    return fuzzy.rule_table(fuzzy.output_levels(labels, None if levels is None else list(levels)))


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
    initial_offset_deg: list[Finite] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="start's angles minus the reference's, deg"
    )
    initial_rate_offset_deg_s: list[Finite] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="start's rates minus the reference's, deg/s"
    )
    impact: Literal["none", "rigid"] = Field(
        "none", description="velocities carry over the support exchange (the paper), or a rigid impact (E8)"
    )
    touchdown_fraction: Annotated[Finite, Field(ge=0, le=1)] = Field(
        0.5, description="of θm the stance leg must pass (E8)"
    )
    fall_hip_height: Finite = Field(0.4, description="m; a hip lower than this is a fall")
    fall_angle_deg: Annotated[Finite, Field(gt=0, le=180)] = Field(
        90.0, description="deg; a link further than this from the vertical is a fall"
    )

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
        samples = self.stored_samples
        if samples > MAX_STORED_SAMPLES:
            raise FieldError(
                "record_every",
                f"{self.n_steps} steps / record_every {self.record_every} store {samples:.3g} samples, more than "
                f"{MAX_STORED_SAMPLES:.0e}; raise record_every",
            )
        return self

    @property
    def control_every(self) -> int:
        """Integration steps per control period."""
        return round(self.control_period / self.dt)

    @property
    def n_steps(self) -> int:
        """Integration steps of the whole duration."""
        return round(self.duration / self.dt)

    @property
    def stored_samples(self) -> int:
        """Samples of the series a run stores unless it stops early: t = 0, every ``record_every``-th
        step, and the last step."""
        return self.n_steps // self.record_every + 1 + (self.n_steps % self.record_every != 0)


class Ground(Section):
    """The ground: a slope, and uneven steps flat between touchdown points (:mod:`mlflc.kernel`).

    Heights are measured vertically from the slope's line through the first stance foot; the
    n-th touchdown's foot lands at ``heights[n - 1]`` above that line, drawn or given.
    """

    slope_deg: Annotated[Finite, Field(gt=-30, lt=30)] = Field(0.0, description="deg, uphill positive")
    terrain_std: NonNegativeFinite = Field(
        0.0, description="m; std of each touchdown point's height, drawn from a normal distribution"
    )
    terrain_seed: Integer = Field(0, ge=0, lt=2**63, description="seed of the drawn heights")
    heights: list[Finite] | None = Field(
        None, min_length=1, description="m; each touchdown point's height in turn, instead of terrain_std"
    )

    @model_validator(mode="after")
    def _one_kind_of_terrain(self):
        if self.heights is not None and self.terrain_std > 0:
            raise FieldError("heights", "give either heights or terrain_std, not both")
        return self

    @property
    def is_flat(self) -> bool:
        """Whether the ground is the flat, level ground of the paper."""
        return self.slope_deg == 0 and self.terrain_std == 0 and self.heights is None


class Metrics(Section):
    """Weights of the paper's index, Eq. (4) (Q and R diagonal, E6: Q = I6, R = I3), and the
    tolerances of the absolute index (E13)."""

    state_weights: list[NonNegativeFinite] = Field(
        [1.0] * 6, min_length=6, max_length=6, description="diagonal of Q over [x1, ẋ1, x2, ẋ2, x3, ẋ3]"
    )
    torque_weights: list[NonNegativeFinite] = Field(
        [1.0] * 3, min_length=3, max_length=3, description="diagonal of R over the three motors"
    )
    angle_tolerance_deg: PositiveFinite = Field(1.0, description="angle error of one unit of the absolute index, deg")
    rate_tolerance_deg_s: PositiveFinite = Field(
        10.0, description="rate error of one unit of the absolute index, deg/s"
    )
    torque_tolerance: list[PositiveFinite] | None = Field(
        None, min_length=3, max_length=3, description="motor torque of one unit of the absolute index, N·m; default G_u"
    )


class Variation(Section):
    """How ``ensemble.vary`` draws one key's value for each member: exactly one of the fields.

    Draws outside the key's valid range are drawn again (:func:`mlflc.ensemble.member_draws`),
    so the distribution is truncated to it.
    """

    std: NonNegativeFinite | None = Field(
        None, description="normal about the nominal value, this std (the key's units)"
    )
    relative_std: NonNegativeFinite | None = Field(
        None, description="normal about the nominal value, this std as a fraction of it"
    )
    log_std: NonNegativeFinite | None = Field(
        None, description="log-normal: the nominal value times exp(σ·N(0, 1)), this σ"
    )
    uniform: list[Finite] | None = Field(None, min_length=2, max_length=2, description="uniform in [lo, hi]")
    relative: list[Finite] | None = Field(
        None, min_length=2, max_length=2, description="uniform in nominal·(1 + [lo, hi])"
    )

    @model_validator(mode="after")
    def _one_law(self):
        given = [name for name in type(self).model_fields if getattr(self, name) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(type(self).model_fields)} (got {len(given)})")
        bounds = self.uniform if self.uniform is not None else self.relative
        if bounds is not None and bounds[0] > bounds[1]:
            raise FieldError(given[0], f"the lower bound {bounds[0]:g} is above the upper one {bounds[1]:g}")
        return self

    @property
    def law(self) -> str:
        """The field given: ``std``, ``relative_std``, ``log_std``, ``uniform`` or ``relative``."""
        return next(name for name in type(self).model_fields if getattr(self, name) is not None)

    @property
    def is_relative(self) -> bool:
        """Whether the spread is relative to the nominal value (which must then not be 0)."""
        return self.law in ("relative_std", "log_std", "relative")


class Ensemble(Section):
    """Several runs of the experiment from perturbed starts (E14, :mod:`mlflc.ensemble`)."""

    members: Integer = Field(1, ge=1, le=MAX_MEMBERS, description="runs; 1 is a single run")
    initial_offset_std_deg: list[NonNegativeFinite] = Field(
        [1e-6, 1e-6, 1e-6], min_length=3, max_length=3, description="std of the start's angle perturbation, deg"
    )
    initial_rate_offset_std_deg_s: list[NonNegativeFinite] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="std of the start's rate perturbation, deg/s"
    )
    seed: Integer = Field(0, ge=0, lt=2**63, description="seed of the perturbations")
    vary: dict[Text, Variation] = Field(
        {}, description="numeric config keys drawn anew for members 1 … N−1, e.g. robot.m2: {relative_std: 0.2}"
    )


class Expectation(Section):
    """What a run (or each member of an ensemble) must show: a status, or a metric within bounds.

    ``fraction`` of the members must satisfy it (1 by default; for a single run, the run).
    """

    status: Literal["completed", "fell", "diverged"] | None = Field(None, description="the status each run must have")
    metric: Text | None = Field(None, description="a metric, NAME[i] for one component, or a vector NAME (worst)")
    min: Finite | None = Field(None, description="smallest value the metric may take")
    max: Finite | None = Field(None, description="largest value the metric may take")
    fraction: Finite = Field(1.0, gt=0, le=1, description="of the members that must satisfy the expectation")

    @model_validator(mode="after")
    def _one_thing(self):
        from ..metrics import parse_metric_key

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


class TouchdownForce(Section):
    """Ground reaction mass_kg·g on the trailing foot for ``duration`` after each touchdown (Figs. 11–12)."""

    type: Literal["touchdown_force"] = Field(description="the kind of disturbance")
    mass_kg: PositiveFinite = Field(description="kg; the force is this mass times g")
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

    type: Literal["torque_pulse"] = Field(description="the kind of disturbance")
    joint: Literal[MOTORS] = Field(description="the motor it adds to")  # type: ignore[valid-type]
    start: NonNegativeFinite = Field(description="s")
    duration: PositiveFinite = Field(description="s")
    torque: Finite = Field(description="N·m")


class Push(Section):
    """Horizontal force (N, + forward) at the hip from ``start`` for ``duration`` s."""

    type: Literal["push"] = Field(description="the kind of disturbance")
    start: NonNegativeFinite = Field(description="s")
    duration: PositiveFinite = Field(description="s")
    force: Finite = Field(description="N, positive forward")


class RandomPushes(Section):
    """A push at the hip at a random time in every ``interval``, of a random impulse (N·s, + forward).

    Push k starts at k·interval plus a uniform draw within the interval (so that it ends
    inside it), lasts ``duration`` s, and its impulse is normal of spread ``impulse_std``
    (``numpy.random.default_rng(seed)``; member m of an ensemble: ``seed + m``).
    """

    type: Literal["random_pushes"] = Field(description="the kind of disturbance")
    impulse_std: NonNegativeFinite = Field(description="N·s, std of each push's impulse")
    interval: PositiveFinite = Field(1.0, description="s; one push in each")
    duration: PositiveFinite = Field(0.1, description="s; shorter than interval")
    seed: Integer = Field(0, ge=0, lt=2**63, description="seed of the times and impulses")

    @model_validator(mode="after")
    def _inside_the_interval(self):
        if not self.duration < self.interval:
            raise FieldError("duration", f"{self.duration:g} s must be shorter than interval ({self.interval:g} s)")
        return self


class Payload(Section):
    """Extra torso mass the controller was not designed for, at ``position`` m from the hip."""

    type: Literal["payload"] = Field(description="the kind of disturbance")
    mass_kg: PositiveFinite = Field(description="kg")
    position: NonNegativeFinite | None = Field(None, description="m from the hip along the torso; default its CoM")


Disturbance = Annotated[TouchdownForce | TorquePulse | Push | RandomPushes | Payload, Field(discriminator="type")]
DISTURBANCE_TYPES = ("touchdown_force", "torque_pulse", "push", "random_pushes", "payload")
