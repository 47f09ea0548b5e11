"""What a stability analysis is asked to do, checked before anything runs.

Every check raises :class:`StabilityError` with one line naming the option (or the
experiment's field) and what was expected; ``mlflc stability`` prints it and exits 2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..config import MAX_MEMBERS, ConfigError
from ..schema import COORDINATES
from . import defaults

#: The six state components, in the kernel's order (as in ``/steps/state_after``).
COMPONENTS: tuple[str, ...] = tuple(str(c) for c in COORDINATES["state"])
#: Most steps of one walk: --decay-steps, --survive-steps (after --push-step), --basin-steps.
MAX_WALK_STEPS = 1000
#: Most steps walked by one estimate over all its walks (--members × --decay-steps, the basin's
#: starts × --basin-steps): every walk's states are kept, 48 bytes a step.
MAX_STEPS_WALKED = 2_000_000
#: Most dithered starts per candidate disturbance (--repeats).
MAX_REPEATS = 100
#: Finest bisection tolerance (--push-tol, N·s; --load-tol, kg): below it the bisection's rounds grow
#: without a bound (and stall where the bracket is narrower than a float's spacing).
MIN_TOLERANCE = 1e-3


class StabilityError(ConfigError):
    """An invalid stability option or an experiment it cannot analyse; the message is for the user."""


def component_unit(component: str) -> str:
    """Unit of a basin offset of ``component``: deg for angles, deg/s for rates.

    Parameters
    ----------
    component : str
        A state component of :data:`COMPONENTS`.

    Returns
    -------
    str
        ``deg/s`` for a ``_rate`` component, else ``deg``.
    """
    return "deg/s" if component.endswith("_rate") else "deg"


def component_offset_key(component: str) -> str:
    """The experiment key that the basin offset of ``component`` sets.

    Parameters
    ----------
    component : str
        A state component of :data:`COMPONENTS`.

    Returns
    -------
    str
        ``simulation.initial_offset_deg[i]`` for an angle,
        ``simulation.initial_rate_offset_deg_s[i]`` for a rate.
    """
    i = COMPONENTS.index(component)
    return f"simulation.initial_offset_deg[{i}]" if i < 3 else f"simulation.initial_rate_offset_deg_s[{i - 3}]"


@dataclass(frozen=True)
class Axis:
    """One axis of a basin slice: offsets of one state component, ``count`` values from ``low`` to ``high``.

    Attributes
    ----------
    component : str
        The state component offset (:data:`COMPONENTS`).
    low : float
        The first offset, deg or deg/s.
    high : float
        The last offset, deg or deg/s.
    count : int
        Number of offsets.
    """

    component: str
    low: float
    high: float
    count: int

    @property
    def index(self) -> int:
        """The component's index in the state (:data:`COMPONENTS`)."""
        return COMPONENTS.index(self.component)

    @property
    def unit(self) -> str:
        """The offsets' unit (:func:`component_unit`)."""
        return component_unit(self.component)

    @property
    def values(self) -> np.ndarray:
        """The ``count`` offsets, evenly spaced from ``low`` to ``high``."""
        return np.linspace(self.low, self.high, self.count)


@dataclass(frozen=True)
class BasinOptions:
    """A 2-D slice of initial offsets, each start walked ``steps`` steps.

    Attributes
    ----------
    x : Axis
        The slice's horizontal axis.
    y : Axis
        Its vertical axis.
    steps : int
        Steps each start must walk to count as recovered.
    """

    x: Axis
    y: Axis
    steps: int = defaults.BASIN_STEPS


@dataclass(frozen=True)
class PushOptions:
    """A horizontal push at the hip: during step ``step`` (1 = the first from x*), at ``phase`` of it.

    ``duration`` s (the force is impulse / duration); the bisection stops at ``tolerance`` N·s.

    Attributes
    ----------
    step : int
        The step pushed, from 1.
    phase : float
        When in that step the push starts, as a fraction of T_m.
    duration : float
        How long the push lasts, s.
    tolerance : float
        Width of the impulse bracket at which the bisection stops, N·s.
    """

    step: int = defaults.PUSH_STEP
    phase: float = defaults.PUSH_PHASE
    duration: float = defaults.PUSH_DURATION
    tolerance: float = defaults.PUSH_TOLERANCE


@dataclass(frozen=True)
class StabilityOptions:
    """Options of :func:`mlflc.stability.analyze`.

    Attributes
    ----------
    members : int
        Perturbed starts of the least-squares fit; the finite differences use as many runs
        (members / 12 pairs per component) and the decay check as many walks. Each of the
        sub-ensembles gets at least 9 starts and 2 pairs per component
        (:func:`mlflc.stability.estimators.jacobians`).
    fd_scale, fit_scale : float
        Finite-difference step and standard deviation of the fit's perturbations, in units of
        the map's roughness (E22).
    decay_steps : int
        Steps of the decay check.
    survive_steps : int
        Steps a disturbed walk must make after the disturbance began to count as surviving.
    repeats : int
        Dithered starts per candidate disturbance; it survives only if every one does.
    push : PushOptions or None
    payload, touchdown_force : bool
        Also find the largest extra torso payload (kg) and touchdown force (kg·g on the
        trailing foot for 0.1 s after each touchdown) the walk survives.
    load_tolerance : float
        Bisection tolerance of those two, kg.
    basin : BasinOptions or None
    seed : int
        Of every random draw (perturbations, dithers, bootstrap).
    """

    members: int = defaults.MEMBERS
    fd_scale: float = defaults.FD_SCALE
    fit_scale: float = defaults.FIT_SCALE
    decay_steps: int = defaults.DECAY_STEPS
    survive_steps: int = defaults.SURVIVE_STEPS
    repeats: int = defaults.REPEATS
    push: PushOptions | None = None
    payload: bool = False
    touchdown_force: bool = False
    load_tolerance: float = defaults.LOAD_TOLERANCE
    basin: BasinOptions | None = None
    seed: int = defaults.SEED

    def check(self) -> StabilityOptions:
        """Raise :class:`StabilityError` for a value out of range or work beyond the limits; returns self."""
        # option: (value, least, most, what the most bounds)
        counts = {
            "--members": (self.members, 24, MAX_MEMBERS, "each member is a walk"),
            "--decay-steps": (self.decay_steps, 1, MAX_WALK_STEPS, "steps of one walk"),
            "--survive-steps": (self.survive_steps, 1, MAX_WALK_STEPS, "steps of one walk"),
            "--repeats": (self.repeats, 1, MAX_REPEATS, "walks per candidate disturbance"),
        }
        if self.push is not None:
            counts["--push-step"] = (self.push.step, 1, MAX_WALK_STEPS, "steps of one walk")
        if self.basin is not None:
            counts["--basin-steps"] = (self.basin.steps, 1, MAX_WALK_STEPS, "steps of one walk")
        for name, (count, least, most, what) in counts.items():
            if int(count) != count or count < least:
                raise StabilityError(f"stability: {name} must be a whole number >= {least}, got {count}")
            if count > most:
                raise StabilityError(f"stability: {name} must be at most {most:,} ({what}), got {count:,}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise StabilityError(f"stability: --seed must be a whole number >= 0, got {self.seed}")
        positives = [("--fd-scale", self.fd_scale), ("--fit-scale", self.fit_scale)]
        tolerances = [("--load-tol", self.load_tolerance)]
        if self.push is not None:
            positives.append(("--push-duration", self.push.duration))
            tolerances.append(("--push-tol", self.push.tolerance))
        for name, number in positives + tolerances:
            if not (math.isfinite(number) and number > 0):
                raise StabilityError(f"stability: {name} must be > 0, got {number:g}")
        for name, number in tolerances:
            if number < MIN_TOLERANCE:
                raise StabilityError(f"stability: {name} must be >= {MIN_TOLERANCE:g}, got {number:g}")
        # what: (steps, most)
        walked = {"--members × --decay-steps": (self.members * self.decay_steps, MAX_STEPS_WALKED)}
        if self.push is not None:
            walked["--push-step + --survive-steps"] = (self.push.step + self.survive_steps, MAX_WALK_STEPS)
            if not 0 <= self.push.phase < 1:
                raise StabilityError(
                    f"stability: --push-phase must be in [0, 1) (a fraction of the step), got {self.push.phase:g}"
                )
        if self.basin is not None:
            starts = self.basin.x.count * self.basin.y.count
            walked["the basin's starts × --basin-steps"] = (starts * self.basin.steps, MAX_STEPS_WALKED)
        for what, (steps, most) in walked.items():
            if steps > most:
                raise StabilityError(f"stability: {what} is {steps:,} steps, more than {most:,}")
        return self

    def as_dict(self) -> dict:
        """The options as plain data, nested options as dicts (what a stability file stores)."""
        return asdict(self)


def parse_basin(components: str, ranges: str | None = None, steps: int | None = None) -> BasinOptions:
    """``"theta1,theta1_rate"`` and ``"-10:10:21,-120:120:21"`` (LO:HI:COUNT per axis) → BasinOptions.

    Offsets are in deg (angles) and deg/s (rates). Without ``ranges``: ±10 deg, ±120 deg/s,
    21 values each; without ``steps``, the default of :class:`BasinOptions`.

    Parameters
    ----------
    components : str
        Two different state components, comma-separated (``--basin``).
    ranges : str, optional
        ``LO:HI:COUNT`` per axis, comma-separated (``--basin-range``); COUNT ≥ 2, LO < HI.
    steps : int, optional
        Steps each start walks.

    Returns
    -------
    BasinOptions
        The slice.

    Raises
    ------
    StabilityError
        Unknown or equal components, or a malformed range.
    """
    names = [c.strip() for c in components.split(",")]
    if len(names) != 2 or not all(names):
        raise StabilityError(f"stability: --basin needs two state components X,Y, got {components!r}")
    for name in names:
        if name not in COMPONENTS:
            raise StabilityError(
                f"stability: --basin: unknown component {name!r} (choose from {', '.join(COMPONENTS)})"
            )
    if names[0] == names[1]:
        raise StabilityError(f"stability: --basin needs two different components, got {components!r}")
    if ranges is None:
        parts = [
            (*(defaults.BASIN_RATE_RANGE if n.endswith("_rate") else defaults.BASIN_ANGLE_RANGE), defaults.BASIN_COUNT)
            for n in names
        ]
    else:
        texts = [t.strip() for t in ranges.split(",")]
        if len(texts) != 2:
            raise StabilityError(f"stability: --basin-range needs LO:HI:COUNT for each of the two axes, got {ranges!r}")
        parts = [_parse_range(t, n) for t, n in zip(texts, names)]
    axes = [Axis(n, float(lo), float(hi), int(count)) for n, (lo, hi, count) in zip(names, parts)]
    return BasinOptions(axes[0], axes[1]) if steps is None else BasinOptions(axes[0], axes[1], steps)


def _parse_range(text: str, component: str) -> tuple[float, float, int]:
    fields = text.split(":")
    where = f"stability: --basin-range for {component}"
    if len(fields) != 3:
        raise StabilityError(f"{where}: expected LO:HI:COUNT, got {text!r}")
    try:
        low, high = float(fields[0]), float(fields[1])
        count = int(fields[2])
    except ValueError:
        raise StabilityError(f"{where}: expected numbers LO:HI:COUNT (COUNT whole), got {text!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise StabilityError(f"{where}: LO must be below HI (an empty or reversed range), got {text!r}")
    if count < 2:
        raise StabilityError(f"{where}: COUNT must be >= 2, got {count}")
    return low, high, count


def check_experiment(experiment, source: str) -> None:
    """The analysis needs one periodic gait: one schedule segment, no disturbance at a fixed time.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        The experiment to analyse.
    source : str
        Its file, for the message.

    Raises
    ------
    StabilityError
        Several schedule segments, uneven ground, or pushes or torque pulses (at fixed or random times).
    """
    segments = len(experiment.gait.schedule)
    if segments != 1:
        raise StabilityError(
            f"{source}: gait.schedule has {segments} segments; a stability analysis needs one periodic gait "
            "(one theta_m_deg/T_m segment)"
        )
    ground = experiment.ground
    if ground.heights is not None or ground.terrain_std > 0:
        field = "ground.heights" if ground.heights is not None else "ground.terrain_std"
        raise StabilityError(
            f"{source}: {field}: uneven ground makes the gait non-periodic; a stability analysis needs even "
            "ground (a slope is allowed)"
        )
    for i, d in enumerate(experiment.disturbances):
        if d.type in ("push", "torque_pulse", "random_pushes"):
            raise StabilityError(
                f"{source}: disturbances[{i}]: a {d.type} at fixed or random times makes the gait non-periodic; "
                "remove it (push recovery is --push)"
            )
