"""Parameter margins: the largest relative error of a parameter a design still walks with.

For a config key k with nominal value v and a relative error e, an ensemble's members draw
k uniformly from v·[1 − e, 1 + e] (``ensemble.vary: {k: {relative: [-e, e]}}``, each member its
own value and perturbed start, member 0 the nominal design). The margin is the largest e at
which the fraction of members that walk the whole duration stays at or above a threshold,
found by bisection between 0 and ``max_error``. Walking need not be monotone in e (a larger
spread can draw luckier members), so the margin is the bracket the bisection ends on: the
largest e found to hold below the smallest found to fail, with every probe kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Defaults: the walk fraction that must hold, the largest relative error searched, the bracket's width.
THRESHOLD = 0.9
MAX_ERROR = 0.5
TOLERANCE = 0.01


@dataclass
class Margin:
    """One parameter's margin.

    Attributes
    ----------
    key : str
        The dotted config key.
    holds : float
        The largest relative error found to keep the walk fraction at or above the threshold (0 if
        even the nominal spread of starts does not).
    fails : float
        The smallest relative error above ``holds`` found not to; NaN where ``max_error`` held.
    threshold : float
        The walk fraction that had to hold.
    probes : list of tuple of float
        Every (relative error, walk fraction) measured, in the order measured.
    """

    key: str
    holds: float
    fails: float
    threshold: float
    probes: list = field(default_factory=list)


def with_spread(experiment, key: str, error: float, members: int, seed: int, source: str = "margins"):
    """The experiment as an ensemble whose members draw ``key`` within ±``error`` of its nominal value.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    key : str
        A numeric config key.
    error : float
        The relative error, ≥ 0 (0: the nominal value for every member).
    members : int
        Members of the ensemble.
    seed : int
        ``ensemble.seed``: the starts' perturbations and the draws.
    source : str, optional
        What the experiment is, for the messages.

    Raises
    ------
    mlflc.config.ConfigError
        ``key`` is not a numeric key, or its nominal value is 0 (``ensemble.vary``'s checks).
    """
    from ..batch.variants import experiment_with

    vary = {key: {"relative": [-error, error]}} if error > 0 else {}
    return experiment_with(
        experiment, (("ensemble.members", members), ("ensemble.seed", seed), ("ensemble.vary", vary)), source
    )


def walk_fraction(experiment, executor=None) -> float:
    """The fraction of the experiment's ensemble that walks the whole duration.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        :func:`with_spread`'s.
    executor : optional
        From :func:`mlflc.batch.make_executor`.
    """
    from ..ensemble import run_ensemble

    _, _, ensemble = run_ensemble(experiment, executor=executor)
    return ensemble.walked / ensemble.members


def parameter_margins(
    experiment,
    keys,
    threshold: float = THRESHOLD,
    members: int = 16,
    max_error: float = MAX_ERROR,
    tolerance: float = TOLERANCE,
    seed: int = 0,
    executor=None,
    progress=None,
    source: str = "margins",
) -> list[Margin]:
    """Each key's margin (module docstring), by bisection on ensembles.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    keys : sequence of str
        Numeric config keys, e.g. ``robot.m2``, ``robot.l1``.
    threshold : float, optional
        The walk fraction that must hold, in (0, 1].
    members : int, optional
        Members of each ensemble.
    max_error : float, optional
        The largest relative error searched.
    tolerance : float, optional
        The bisection stops when the bracket is this narrow (relative error).
    seed : int, optional
    executor : optional
    progress : callable, optional
        Called with a line of text after each key.
    source : str, optional
        What the experiment is, for the messages.

    Returns
    -------
    list of Margin

    Raises
    ------
    mlflc.config.ConfigError
        A key that is not numeric or whose nominal value is 0, before anything is walked.
    """
    for key in keys:  # every key refused before any walk
        with_spread(experiment, key, max_error, members, seed, source)
    margins = []
    for key in keys:
        probes: list[tuple[float, float]] = []

        def holds(error: float, key=key, probes=probes) -> bool:
            fraction = walk_fraction(with_spread(experiment, key, error, members, seed, source), executor)
            probes.append((error, fraction))
            return fraction >= threshold

        if not holds(0.0):
            margin = Margin(key, 0.0, 0.0, threshold, probes)
        elif holds(max_error):
            margin = Margin(key, max_error, float("nan"), threshold, probes)
        else:
            low, high = 0.0, max_error
            while high - low > tolerance:
                middle = 0.5 * (low + high)
                low, high = (middle, high) if holds(middle) else (low, middle)
            margin = Margin(key, low, high, threshold, probes)
        margins.append(margin)
        if progress is not None:
            progress(f"{key}: walks with {100 * margin.holds:.3g} % error ({len(probes)} ensembles)")
    return margins
