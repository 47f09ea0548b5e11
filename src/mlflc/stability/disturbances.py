"""How much the gait of one experiment withstands: push recovery, the largest loads, a basin slice.

Each search starts from the fixed point x* that :func:`mlflc.stability.analyze` found and
walks dithered starts on the biped's map (:class:`mlflc.stability.gait_map.GaitMap`): the
largest hip impulse forward and backward, payload and touchdown force the walk survives
(:func:`mlflc.stability.search.find_threshold`), and where starts in a 2-D slice of initial
offsets go.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fixed_point import MapFailure, dithered
from .gait_map import GaitMap
from .options import BasinOptions, PushOptions, StabilityOptions
from .search import Threshold, find_threshold

#: Basin outcomes, as stored (int8) and drawn.
CONVERGES, OFF_CYCLE, FALLS = 0, 1, 2
OUTCOMES = ("converges", "off_cycle", "falls")
#: A basin start converges when the RMS of (x − x*) / scatter over its last
#: :data:`CONVERGED_STEPS` post-exchange states and all six components is at most
#: :data:`CONVERGENCE_TOLERANCE`, the scatter being the walk's own (the standard deviation of
#: the settled states of continuous walks). On the gait that RMS is about 1; over 1,500
#: three-step windows of 200-step walks of each paper design it never exceeded 2.3. The
#: largest single |z| is a worse test: heavy tails put it above 4 in 2 % of the gait's own
#: windows of Fig. 9.
CONVERGED_STEPS = 3
CONVERGENCE_TOLERANCE = 3.0
#: First candidate and cap of the threshold searches: impulse N·s, payload kg, touchdown force kg.
SEARCH_START = {"push": 5.0, "payload": 5.0, "touchdown_force": 5.0}
SEARCH_CAP = {"push": 1000.0, "payload": 1000.0, "touchdown_force": 1000.0}


@dataclass
class PushResult:
    """Push recovery: thresholds forward (+x) and backward, and when the push acts.

    Attributes
    ----------
    options : PushOptions
        The push searched.
    start_time : float
        When the push starts, s from x*.
    step_duration : float
        Duration of the pushed step of the undisturbed walk, s.
    forward : Threshold
        The threshold impulse forward, N·s.
    backward : Threshold
        The threshold impulse backward, N·s.
    """

    options: PushOptions
    start_time: float
    step_duration: float
    forward: Threshold
    backward: Threshold


@dataclass
class BasinResult:
    """A basin slice: outcome per start (``y`` rows, ``x`` columns) and the distances behind it.

    ``distance`` is the RMS of (x − x*) / scatter over the last :data:`CONVERGED_STEPS` states
    and every component, scatter being the walk's own (``StabilityResult.scatter``); NaN where
    the walk fell or stalled. ``fixed_point_offset`` is where x* lies in the slice's offsets
    (deg, deg/s).

    Attributes
    ----------
    options : BasinOptions
        The slice.
    outcome : ndarray of int8, shape (y.count, x.count)
        Index into :data:`OUTCOMES` per start.
    distance : ndarray, shape (y.count, x.count)
        As above.
    exchanges : ndarray, shape (y.count, x.count)
        Exchanges each walk made.
    fixed_point_offset : tuple of 2 float
        As above.
    """

    options: BasinOptions
    outcome: np.ndarray
    distance: np.ndarray
    exchanges: np.ndarray
    fixed_point_offset: tuple[float, float]

    def counts(self) -> dict:
        """Starts per outcome, by the names of :data:`OUTCOMES`."""
        return {name: int(np.count_nonzero(self.outcome == k)) for k, name in enumerate(OUTCOMES)}


def check_undisturbed(gait: GaitMap, x, options: StabilityOptions, rng, dither: float) -> None:
    """The searches start from "nothing added survives": check it.

    Parameters
    ----------
    gait : GaitMap
        The experiment's map and walks.
    x : array_like, shape (6,)
        The fixed point x*, rad and rad/s.
    options : StabilityOptions
        ``survive_steps``, ``repeats`` and the push's step.
    rng : numpy.random.Generator
        Draws the dithers.
    dither : float
        Size of the dither of each start (0 for a smooth map).

    Raises
    ------
    MapFailure
        When a dithered start from x* falls without any disturbance.
    """
    steps = options.survive_steps + (options.push.step if options.push is not None else 0)
    if not gait.survives(dithered(x, options.repeats, rng, dither), steps).all():
        raise MapFailure(f"the undisturbed walk from the fixed point does not make {steps} steps: nothing to push")


def push_recovery(gait: GaitMap, x, push: PushOptions, options: StabilityOptions, rng, dither: float) -> PushResult:
    """The largest hip impulse (N·s) forward and backward the walk survives for ``survive_steps`` more steps.

    The push acts at ``phase`` of step ``step`` of the undisturbed walk from x* (its timing
    from one undisturbed run) for ``duration`` s with force impulse / duration.

    Parameters
    ----------
    gait : GaitMap
        The experiment's map and walks.
    x : array_like, shape (6,)
        The fixed point x*, rad and rad/s.
    push : PushOptions
        When and how long to push.
    options : StabilityOptions
        ``survive_steps``, ``repeats`` (dithered starts per impulse, all must survive).
    rng : numpy.random.Generator
        Draws the dithers.
    dither : float
        Size of the dither of each start (0 for a smooth map).

    Returns
    -------
    PushResult
        Both thresholds and the push's timing.

    Raises
    ------
    MapFailure
        When the undisturbed walk from x* does not reach the pushed step.
    """
    _, times, _, _ = gait.walks([x], push.step)
    if not np.isfinite(times[0, -1]):
        raise MapFailure(f"the undisturbed walk from the fixed point does not reach step {push.step}")
    step_start = 0.0 if push.step == 1 else float(times[0, push.step - 2])
    duration = float(times[0, push.step - 1]) - step_start
    start = step_start + push.phase * duration
    n_exchanges = push.step + options.survive_steps

    def survives(sign):
        def predicate(impulses):
            variants: list = []
            starts: list = []
            for impulse in impulses:
                variant = ("push", start, push.duration, sign * impulse / push.duration)
                variants += [variant] * options.repeats
                starts.extend(dithered(x, options.repeats, rng, dither))
            ok = gait.survives(starts, n_exchanges, variants).reshape(len(impulses), options.repeats)
            return ok.all(axis=1).tolist()

        return predicate

    thresholds = [
        find_threshold(survives(sign), push.tolerance, SEARCH_START["push"], SEARCH_CAP["push"]) for sign in (1, -1)
    ]
    return PushResult(push, start, duration, thresholds[0], thresholds[1])


def load_threshold(gait: GaitMap, x, options: StabilityOptions, kind: str, rng, dither: float) -> Threshold:
    """The largest extra ``payload`` or ``touchdown_force`` (kg) with which the walk from x* makes ``survive_steps``.

    Parameters
    ----------
    gait : GaitMap
        The experiment's map and walks.
    x : array_like, shape (6,)
        The fixed point x*, rad and rad/s.
    options : StabilityOptions
        ``survive_steps``, ``repeats`` and ``load_tolerance`` (kg).
    kind : str
        ``payload`` or ``touchdown_force``.
    rng : numpy.random.Generator
        Draws the dithers.
    dither : float
        Size of the dither of each start (0 for a smooth map).

    Returns
    -------
    Threshold
        The largest mass survived and the smallest that failed, kg.
    """

    def predicate(masses):
        variants: list = []
        starts: list = []
        for mass in masses:
            variants += [(kind, mass)] * options.repeats
            starts.extend(dithered(x, options.repeats, rng, dither))
        ok = gait.survives(starts, options.survive_steps, variants).reshape(len(masses), options.repeats)
        return ok.all(axis=1).tolist()

    return find_threshold(predicate, options.load_tolerance, SEARCH_START[kind], SEARCH_CAP[kind])


def basin_slice(gait: GaitMap, x, scatter, basin: BasinOptions) -> BasinResult:
    """Walk ``basin.steps`` steps from every start of the slice and classify it (see :data:`OUTCOMES`).

    A start is the experiment's own start with two of its initial offsets
    (``simulation.initial_offset_deg[i]``, ``initial_rate_offset_deg_s[i]``) set to the grid's
    values; the other four keep the experiment's values.

    Parameters
    ----------
    gait : GaitMap
        The experiment's map and walks.
    x : array_like, shape (6,)
        The fixed point x*, rad and rad/s.
    scatter : ndarray, shape (6,)
        The walk's own scatter about x*, the distances' unit.
    basin : BasinOptions
        The slice.

    Returns
    -------
    BasinResult
        The outcomes and distances.
    """
    sim = gait.experiment.simulation
    configured = np.radians(np.concatenate([sim.initial_offset_deg, sim.initial_rate_offset_deg_s]))
    reference_start = gait.start - configured
    xs, ys = basin.x.values, basin.y.values
    starts = []
    for yv in ys:
        for xv in xs:
            offsets = configured.copy()
            offsets[basin.x.index] = np.radians(xv)
            offsets[basin.y.index] = np.radians(yv)
            starts.append(reference_start + offsets)
    states, _, status, made = gait.walks(starts, basin.steps)
    last = states[:, -min(CONVERGED_STEPS, basin.steps) :]
    distance = np.sqrt(np.mean(((last - x) / scatter) ** 2, axis=(1, 2)))
    walked = (status == 0) & (made == basin.steps)
    distance[~walked] = np.nan
    outcome = np.where(status != 0, FALLS, np.where(walked & (distance <= CONVERGENCE_TOLERANCE), CONVERGES, OFF_CYCLE))
    shape = (ys.size, xs.size)
    offset = np.degrees(x - reference_start)
    return BasinResult(
        options=basin,
        outcome=outcome.astype(np.int8).reshape(shape),
        distance=distance.reshape(shape),
        exchanges=made.reshape(shape),
        fixed_point_offset=(float(offset[basin.x.index]), float(offset[basin.y.index])),
    )
