"""The mean first-passage time of a design over the size of a disturbance (``mlflc robustness``).

For each size (a terrain spread σ, or the spread of random pushes' impulses) the experiment
walks ``members`` times, each walk meeting a world of its own (drawn terrain of seed
``terrain_seed + m``, pushes of seed ``seed + m``) from a perturbed start as in any ensemble,
for at most ``steps`` steps. Two estimates of the MFPT come from those walks
(:mod:`mlflc.robustness.mfpt`, steps completed before the failure):

- *long walks*: the censored geometric estimate from the steps each walk made and whether it
  failed: fell, diverged or stalled (stopped stepping, :data:`STALL_PERIODS`);
- *chain*: Byl & Tedrake's metastable chain, on a mesh of the states the walks visited (the
  post-touchdown state and the height of the touchdown point, standardised, k-means cells),
  with the transitions the walks made between cells and into the failure. It extrapolates past
  the budget from per-cell failure rates; it is built from the same walks, not from a sampling
  of the whole mesh, so cells the walks never reached are not in it.

Where no walk failed, both are lower bounds only (``bounded`` False).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans2

from ..stability.intervals import CONFIDENCE
from ..status import RunStatus
from .mfpt import MFPTEstimate, chain_estimate, long_walk_estimate, transition_counts

#: A walk that made no touchdown for this many of the schedule's longest periods before its end
#: has stopped walking (a foot that cannot reach the next step's height): a failure, as a fall.
STALL_PERIODS = 2.0
#: Walks per mesh cell aimed at: cells of about this many visited states.
STATES_PER_CELL = 40
#: Mesh cells at most.
MAX_CELLS = 64


def budget_duration(experiment, steps: int) -> float:
    """The duration of a walk of ``steps`` steps, s: the schedule's ``steps``-th touchdown and half a period more.

    The last segment of the schedule goes on; a walk at the reference's pace makes ``steps``
    touchdowns in that time, one that falls behind by half a step one fewer.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    steps : int
        Touchdowns of the budget.
    """
    at, period = experiment.gait.time_of_step(steps)
    return at + 0.5 * period


@dataclass(frozen=True)
class Axis:
    """A disturbance whose size the MFPT is measured over.

    Attributes
    ----------
    name, units, long_name : str
        Its coordinate in the file.
    plot_scale : float
        Its figure's unit per file unit.
    plot_label : str
        Its figure's axis label.
    """

    name: str
    units: str
    long_name: str
    plot_scale: float
    plot_label: str


#: Uneven ground: ``ground.terrain_std``, m.
TERRAIN = Axis("terrain_std", "m", "std of the touchdown points' heights", 1000.0, "terrain std (mm)")
#: Random pushes at the hip, one in each reference step of the first segment: their impulses' std, N·s.
PUSH = Axis(
    "push_impulse_std", "N*s", "std of the random pushes' impulses, one per step", 1.0, "push impulse std (N·s)"
)
#: Duration of each random push, s (at most half a step).
PUSH_DURATION = 0.1


@dataclass
class MFPTPoint:
    """The walks at one size of the disturbance and their MFPT estimates.

    Attributes
    ----------
    size : float
        The disturbance's size, in its axis' units.
    steps : ndarray of int, shape (members,)
        Steps each walk completed.
    fell : ndarray of bool, shape (members,)
        Whether each walk failed before the budget: fell, diverged or stalled.
    stalled : ndarray of bool, shape (members,)
        Those of them that stalled: the duration ended, the walk standing.
    long_walks, chain : MFPTEstimate
        The two estimates (module docstring).
    cells : int
        Mesh cells of the chain.
    wall_time : float
        Seconds the walks took.
    """

    size: float
    steps: np.ndarray
    fell: np.ndarray
    stalled: np.ndarray
    long_walks: MFPTEstimate
    chain: MFPTEstimate
    cells: int
    wall_time: float


def mesh_states(walks: list[dict], slope: float) -> list[np.ndarray]:
    """Each walk's post-touchdown states with the height of its touchdown point: (n, 7) per walk.

    Parameters
    ----------
    walks : list of dict
        Touchdown rows of each walk (``state_after``, ``rise``, ``length``).
    slope : float
        tan of the ground's slope: a point's height above the slope's line is what the next step depends on.
    """
    states = []
    for rows in walks:
        height = np.cumsum(np.asarray(rows["rise"]) - slope * np.asarray(rows["length"]))
        states.append(np.column_stack([np.asarray(rows["state_after"]).reshape(-1, 6), height]))
    return states


def chain_from_walks(states: list[np.ndarray], fell: np.ndarray, seed: int) -> tuple[MFPTEstimate, int]:
    """The metastable chain's MFPT from the walks' visited states and transitions.

    Parameters
    ----------
    states : list of ndarray, shape (n, 7)
        :func:`mesh_states` of each walk.
    fell : ndarray of bool
        Whether each walk fell after its last state.
    seed : int
        Seed of the k-means mesh and of the posterior draws.

    Returns
    -------
    estimate : MFPTEstimate
    cells : int
        Mesh cells.
    """
    visited = np.concatenate([s for s in states if len(s)]) if any(len(s) for s in states) else np.zeros((0, 7))
    if len(visited) < 2:  # no walk made two steps: there is no chain to estimate
        nothing = math.nan
        return MFPTEstimate(nothing, nothing, nothing, CONFIDENCE, "chain", False, int(fell.sum()), 0), 0
    spread = visited.std(axis=0)
    scale = np.where(spread > 0, spread, 1.0)
    cells = int(min(MAX_CELLS, max(1, len(visited) // STATES_PER_CELL)))
    _, labels = kmeans2((visited - visited.mean(axis=0)) / scale, cells, seed=seed, minit="++")
    origin, destination = [], []
    at = 0
    for walk, fallen in zip(states, fell):
        cell = labels[at : at + len(walk)]
        at += len(walk)
        origin.extend(cell[:-1])
        destination.extend(cell[1:])
        if fallen and len(walk):
            origin.append(cell[-1])
            destination.append(cells)
    counts = transition_counts(np.array(origin, dtype=int), np.array(destination, dtype=int), cells)
    return chain_estimate(counts, seed=seed), cells


def with_size(experiment, axis: Axis, size: float, members: int, steps: int, seed: int):
    """The experiment as the ensemble of long walks at one size of the disturbance.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    axis : Axis
        :data:`TERRAIN` (the ground's drawn terrain replaced) or :data:`PUSH` (any random pushes
        replaced by one per reference step of the first segment, of :data:`PUSH_DURATION`).
    size : float
        In the axis' units.
    members, steps, seed : int
        Walks, the budget in steps, the seed of the starts, the terrains or pushes.
    """
    from ..batch.variants import experiment_with

    changes: list[tuple[str, object]] = [
        ("ensemble.members", int(members)),
        ("ensemble.seed", int(seed)),
        ("simulation.duration", budget_duration(experiment, steps)),
    ]
    if axis is TERRAIN:
        changes += [("ground.terrain_std", float(size)), ("ground.terrain_seed", int(seed))]
    else:
        period = experiment.gait.schedule[0].T_m
        pushes = {
            "type": "random_pushes",
            "impulse_std": float(size),
            "interval": period,
            "duration": min(PUSH_DURATION, period / 2),
            "seed": int(seed),
        }
        kept = [d for d in experiment.as_written().get("disturbances", []) if d.get("type") != "random_pushes"]
        changes.append(("disturbances", [*kept, pushes]))
    return experiment_with(experiment, changes, f"robustness of {experiment.name}")


def mfpt_over(
    experiment, axis: Axis, sizes, members: int, steps: int, seed: int = 0, executor=None, progress=None
) -> list[MFPTPoint]:
    """Walk the experiment at each size of the disturbance and estimate its MFPT (module docstring).

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        The design; everything but the disturbance under test is kept (a slope, other disturbances).
    axis : Axis
        :data:`TERRAIN` or :data:`PUSH`.
    sizes : sequence of float
        The disturbance's sizes, in the axis' units.
    members : int
        Walks per size.
    steps : int
        The budget of each walk, in steps (its duration: :func:`budget_duration`).
    seed : int, optional
        Seed of the starts' perturbations (``ensemble.seed``), the terrains or pushes, the mesh and
        the posterior draws.
    executor : optional
        From :func:`mlflc.batch.make_executor`.
    progress : callable, optional
        Called with a line of text after each size.

    Returns
    -------
    list of MFPTPoint

    Raises
    ------
    mlflc.config.ConfigError
        A variant the experiment's validation refuses.

    References
    ----------
    K. Byl and R. Tedrake, "Metastable walking machines", IJRR 28(8), 2009.
    """
    from ..ensemble import run_ensemble

    slope = math.tan(math.radians(experiment.ground.slope_deg))
    stall_after = STALL_PERIODS * max(s.T_m for s in experiment.gait.schedule)
    points = []
    for size in sizes:
        variant = with_size(experiment, axis, size, members, steps, seed)
        started = time.perf_counter()
        _, _, ensemble = run_ensemble(variant, executor=executor)
        failed = np.flatnonzero(np.isin(ensemble.status, (RunStatus.ERROR, RunStatus.INVALID)))
        if failed.size:  # a walk that raised is a fault, not a fall
            raise RuntimeError(f"walk {int(failed[0])}: {ensemble.reasons[int(failed[0])]}")
        made = np.array([len(rows["time"]) for rows in ensemble.steps], dtype=int)
        last = np.array([rows["time"][-1] if len(rows["time"]) else 0.0 for rows in ensemble.steps])
        stalled = (ensemble.status == RunStatus.COMPLETED) & (variant.simulation.duration - last > stall_after)
        fell = (ensemble.status != RunStatus.COMPLETED) | stalled
        chain, cells = chain_from_walks(mesh_states(ensemble.steps, slope), fell, seed)
        point = MFPTPoint(
            float(size),
            made,
            fell,
            stalled,
            long_walk_estimate(made, fell),
            chain,
            cells,
            time.perf_counter() - started,
        )
        points.append(point)
        if progress is not None:
            progress(
                f"{axis.plot_label} {axis.plot_scale * size:g}: {int(fell.sum())} of {members} walks fell or "
                f"stalled ({int(stalled.sum())}); MFPT {describe(point.long_walks)} (long walks), "
                f"{describe(point.chain)} (chain)"
            )
    return points


def describe(estimate: MFPTEstimate) -> str:
    """An estimate as text: ``value [low, high]`` steps, or ``> low`` where it is a lower bound.

    Parameters
    ----------
    estimate : MFPTEstimate
    """
    if not estimate.bounded:
        return "none" if math.isnan(estimate.low) else f"> {estimate.low:.4g} steps"
    return f"{estimate.value:.4g} [{estimate.low:.4g}, {estimate.high:.4g}] steps"
