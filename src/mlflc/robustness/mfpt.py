"""The mean first-passage time (MFPT) of a metastable walker: the expected number of steps before it falls.

On rough ground a walker that does not fall at once falls eventually; Byl & Tedrake (2009) call such a gait
metastable and measure it by its MFPT. Two estimators, each with an interval at a given level:

- :func:`long_walk_estimate`, from walks that either fell or stopped unfallen at a step budget: a constant
  per-step fall probability p (steps before the fall geometric), its maximum-likelihood estimate under right
  censoring and the exact (Clopper–Pearson) interval of p, mapped to the MFPT;
- :func:`chain_estimate`, from the step-to-step map discretised to a Markov chain over N mesh states and one
  absorbing "fallen" state (:func:`transition_counts` tallies observed steps): the metastable MFPT from the
  chain's quasi-stationary distribution, that of any given start, the chain's largest eigenvalue λ, and a
  Bayesian (Dirichlet posterior) interval of each.

One convention throughout: an MFPT counts the steps *completed* before the fall. The step during which the
walker falls is not counted, so a walker falling with probability p on every step has an MFPT of (1 − p)/p,
and one that falls on its first step has an MFPT of 0. Add 1 to any figure (value and interval ends alike) for
the other convention, the number of steps taken including the falling one (1/p).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

from ..stability.intervals import CONFIDENCE

#: Elements of the posterior draws held in memory at once (each a transition matrix of the kept states).
CHUNK_ELEMENTS = 2**20


@dataclass(frozen=True)
class MFPTEstimate:
    """A mean first-passage time, in steps completed before the fall, with its interval.

    Attributes
    ----------
    value : float
        The MFPT estimate, in steps completed before the fall (module docstring); NaN when ``bounded`` is False.
    low, high : float
        The interval's ends, in the same steps; ``high`` is ``math.inf`` when ``bounded`` is False, and ``low``
        is then a one-sided lower bound at ``level``.
    level : float
        The interval's level (probability), e.g. 0.95.
    method : {"long_walks", "chain"}
        The estimator: :func:`long_walk_estimate` or :func:`chain_estimate`.
    bounded : bool
        Whether the data bound the MFPT from above: False when no fall was seen (long walks), or when some
        state of the chain cannot reach a fall through the observed transitions.
    falls : int
        The falls observed (walks that fell; transitions into the fallen state).
    steps : int
        The steps completed, over all walks (transitions between mesh states).
    eigenvalue, eigenvalue_low, eigenvalue_high : float
        The chain's largest eigenvalue λ of the transient block (1 − λ is the quasi-stationary per-step fall
        probability) and its interval; NaN for long walks.
    from_start, from_start_low, from_start_high : float
        The MFPT from the chain's ``start`` distribution, in steps completed before the fall, and its interval;
        equal to ``value`` and its interval when no start was given (the quasi-stationary start); NaN for long
        walks.

    References
    ----------
    K. Byl and R. Tedrake, "Metastable walking machines", The International Journal of Robotics Research
    28(8), 1040–1064, 2009.
    """

    value: float
    low: float
    high: float
    level: float
    method: Literal["long_walks", "chain"]
    bounded: bool
    falls: int
    steps: int
    eigenvalue: float = math.nan
    eigenvalue_low: float = math.nan
    eigenvalue_high: float = math.nan
    from_start: float = math.nan
    from_start_low: float = math.nan
    from_start_high: float = math.nan


def long_walk_estimate(steps: npt.ArrayLike, fell: npt.ArrayLike, level: float = CONFIDENCE) -> MFPTEstimate:
    """The MFPT from long walks, some censored at a step budget: maximum likelihood and an exact interval.

    Model: the walker falls with the same probability p on every step, whatever happened before (a metastable
    gait). A walk that completed k steps and then fell contributes (1 − p)^k · p to the likelihood (k "no fall"
    Bernoulli trials and one "fall" trial); a walk stopped unfallen after k steps contributes (1 − p)^k (right
    censored). With F falls and S steps completed in all, the likelihood is

        L(p) = (1 − p)^S · p^F,

    the binomial likelihood of F falls in S + F trials, maximal at p̂ = F / (S + F). The MFPT, the expected
    steps completed before the fall, is Σ_k k (1 − p)^k p = (1 − p)/p, whose maximum-likelihood estimate is
    S / F. Its interval is the Clopper–Pearson interval of p from F falls in S + F trials (equal tails,
    scipy.stats.beta), mapped through the decreasing (1 − p)/p. The interval is exact for a fixed number of
    trials; a step budget makes the number data-dependent, which the likelihood ignores but the coverage may
    not exactly (``tests/test_mfpt.py`` measures it).

    With no fall (F = 0) the data bound p from above only: the one-sided Clopper–Pearson bound
    1 − (1 − level)^(1/S) gives a lower bound on the MFPT at ``level``; ``value`` is then NaN, ``high`` is
    ``math.inf`` and ``bounded`` is False.

    Parameters
    ----------
    steps : array_like of int, shape (W,)
        Steps each of W walks completed (≥ 0): before its fall if it fell, or the budget it stopped at.
    fell : array_like of bool, shape (W,)
        Whether each walk fell (during step ``steps[i] + 1``); False for a walk stopped unfallen.
    level : float, optional
        The interval's level, in (0, 1).

    Returns
    -------
    MFPTEstimate
        ``method="long_walks"``; ``value``, ``low`` and ``high`` in steps completed before the fall; ``falls``
        F and ``steps`` S; the chain's fields NaN.

    Raises
    ------
    ValueError
        If ``steps`` or ``fell`` is not one-dimensional, empty, or of another length than the other, if
        ``steps`` holds a negative or non-integer entry, ``fell`` an entry other than True/False (1/0), or
        ``level`` is not in (0, 1).

    References
    ----------
    K. Byl and R. Tedrake, "Metastable walking machines", The International Journal of Robotics Research
    28(8), 1040–1064, 2009.

    C. J. Clopper and E. S. Pearson, "The use of confidence or fiducial limits illustrated in the case of the
    binomial", Biometrika 26(4), 404–413, 1934.

    Examples
    --------
    Three walks fell after 40, 95 and 10 steps; two reached the budget of 200 steps:

    >>> estimate = long_walk_estimate([40, 95, 10, 200, 200], [True, True, True, False, False])
    >>> estimate.value, estimate.falls, estimate.steps
    (181.66666666666666, 3, 545)
    >>> round(estimate.low, 1), round(estimate.high, 1)
    (61.8, 883.7)
    """
    completed = _integers(steps, "steps")
    fallen = _flags(fell, "fell")
    if fallen.shape != completed.shape:
        raise ValueError(f"fell must have one entry per walk of steps ({completed.size}), got {fallen.size}")
    if completed.size == 0:
        raise ValueError("steps must hold at least one walk")
    level = _level(level)
    falls, total = int(fallen.sum()), int(completed.sum())
    trials = total + falls
    if falls == 0:
        # Walks of no step at all say nothing of p: the bound on it stays 1, that on the MFPT 0.
        p_high = 1.0 if trials == 0 else float(stats.beta.ppf(level, 1, trials))
        return MFPTEstimate(
            value=math.nan,
            low=_steps_before_fall(p_high),
            high=math.inf,
            level=level,
            method="long_walks",
            bounded=False,
            falls=0,
            steps=total,
        )
    tail = (1 - level) / 2
    p_low = float(stats.beta.ppf(tail, falls, trials - falls + 1))
    p_high = 1.0 if falls == trials else float(stats.beta.ppf(1 - tail, falls + 1, trials - falls))
    return MFPTEstimate(
        value=total / falls,
        low=_steps_before_fall(p_high),
        high=_steps_before_fall(p_low),
        level=level,
        method="long_walks",
        bounded=True,
        falls=falls,
        steps=total,
    )


def transition_counts(origin: npt.ArrayLike, destination: npt.ArrayLike, n_states: int) -> npt.NDArray[np.int64]:
    """Tally observed steps into the transition counts of a chain with N mesh states and a fallen state.

    Parameters
    ----------
    origin : array_like of int, shape (K,)
        The mesh state (in [0, N)) each of K observed steps started from.
    destination : array_like of int, shape (K,)
        The mesh state each step ended in, or N where the walker fell during it (the absorbing state).
    n_states : int
        N, the number of mesh states (≥ 1).

    Returns
    -------
    ndarray of int64, shape (N, N + 1)
        Entry [x, y] counts the steps from state x to state y; column N counts the falls from x.

    Raises
    ------
    ValueError
        If ``n_states`` is not a positive integer, ``origin`` or ``destination`` is not one-dimensional, of
        another length than the other, or holds an entry that is not an integer in its range.

    References
    ----------
    K. Byl and R. Tedrake, "Metastable walking machines", The International Journal of Robotics Research
    28(8), 1040–1064, 2009 (the mesh and its transition matrix).

    Examples
    --------
    >>> transition_counts([0, 0, 1, 1, 1], [1, 2, 0, 1, 1], n_states=2)
    array([[0, 1, 1],
           [1, 2, 0]])
    """
    if isinstance(n_states, bool) or not isinstance(n_states, int | np.integer) or n_states < 1:
        raise ValueError(f"n_states must be a positive integer, got {n_states!r}")
    starts = _integers(origin, "origin")
    ends = _integers(destination, "destination")
    if ends.shape != starts.shape:
        raise ValueError(f"destination must have one entry per step of origin ({starts.size}), got {ends.size}")
    if starts.size and starts.max() >= n_states:
        raise ValueError(f"origin must hold mesh states in [0, {n_states}), got {starts.max()}")
    if ends.size and ends.max() > n_states:
        raise ValueError(f"destination must hold states in [0, {n_states}] ({n_states}: fell), got {ends.max()}")
    width = n_states + 1
    return np.bincount(starts * width + ends, minlength=n_states * width).reshape(n_states, width)


def chain_estimate(
    counts: npt.ArrayLike,
    start: npt.ArrayLike | None = None,
    level: float = CONFIDENCE,
    draws: int = 2000,
    seed: int | None = 0,
) -> MFPTEstimate:
    """The MFPT of the metastable chain of a step-to-step map, from its transition counts, with posterior intervals.

    The rows of ``counts``, normalised, are the transition matrix T (N × (N + 1)) of the mesh states and the
    fallen state N; Q = T[:, :N] is its transient block and f = T[:, N] the per-step fall probabilities. Let
    λ be Q's largest eigenvalue (the second largest of the whole chain's, after the fallen state's 1) and π
    its left eigenvector, normalised to sum to 1: the quasi-stationary distribution, that of a walker which
    has not fallen yet after enough steps, whatever it started from (Byl & Tedrake's metastable distribution;
    for an irreducible, aperiodic Q). From π the walker falls with probability 1 − λ = π·f on every
    step and stays in π if it does not, so the steps it completes before the fall are geometric:

        value = λ / (1 − λ) = (1 − π·f) / (π·f)   (1 − λ computed as π·f, without cancellation near λ = 1),

    the (1 − p)/p of :func:`long_walk_estimate` with p = 1 − λ, so the two estimate the same figure for walks
    started from π. From a start distribution s the expected steps completed before the fall are s·t − 1,
    where (I − Q) t = 1: t counts the steps taken including the falling one (the fundamental matrix's row
    sums), and the falling step is not completed. From s = π this is λ / (1 − λ) again.

    Mesh states that never occur as an origin (all-zero rows) are dropped, and so are the observed steps into
    them, which end where the data do (what follows them was not observed, as for a walk stopped at its
    budget); dropping a row may empty another, so this repeats until every kept row has a step. The kept rows
    are renormalised. ``start`` must put no mass on a dropped state.

    Interval: each kept row is drawn ``draws`` times from its posterior, Dirichlet(counts + 1/(M + 1)) over the
    M kept states and the fallen state, independently of the others; the figures of each drawn matrix give
    equal-tailed intervals at ``level`` (percentiles). The prior (Perks') weighs one observed step per row,
    whatever M: on a fine mesh with few steps from each state, Jeffreys' 1/2 per category would outweigh the
    data and pull the fall probabilities up (on a 5-state chain with 50 steps from each state, over 1000 seeds,
    its 95 % intervals covered the MFPT 89 % of the time, these 95 %).

    When some kept state cannot reach a fall through the observed steps, T holds a closed class without falls
    and λ = 1: ``value`` and ``from_start`` are then NaN, their ``high`` is ``math.inf``, their ``low`` the
    one-sided lower percentile at ``level``, ``eigenvalue`` and ``eigenvalue_high`` 1 and ``bounded`` False.

    Each draw costs an eigendecomposition and a linear solve of the kept states' matrix (dense), O(N³): a mesh
    of a few thousand states wants fewer ``draws``.

    Parameters
    ----------
    counts : array_like of int, shape (N, N + 1)
        Transition counts, as :func:`transition_counts` tallies them: entry [x, y] counts the steps from mesh
        state x to state y, column N the falls.
    start : array_like of float, shape (N,), optional
        The distribution of the first state, for ``from_start`` (normalised here; non-negative with a positive
        sum); the quasi-stationary distribution π when None.
    level : float, optional
        The intervals' level, in (0, 1).
    draws : int, optional
        Posterior draws of the transition matrix (≥ 1).
    seed : int or None, optional
        Seed of ``numpy.random.default_rng`` for the draws.

    Returns
    -------
    MFPTEstimate
        ``method="chain"``; ``value`` (from π) and ``from_start`` (from ``start``) in steps completed before the
        fall, each with its interval; ``eigenvalue`` λ with its interval; ``falls`` and ``steps`` the kept
        observed steps into the fallen state and between mesh states.

    Raises
    ------
    ValueError
        If ``counts`` is not of shape (N, N + 1) with N ≥ 1, holds a negative or non-integer entry or no step,
        if ``start`` is not of shape (N,), holds a negative or non-finite entry, sums to 0 or puts mass on a
        dropped state, if ``level`` is not in (0, 1) or ``draws`` is not a positive integer.

    References
    ----------
    K. Byl and R. Tedrake, "Metastable walking machines", The International Journal of Robotics Research
    28(8), 1040–1064, 2009 (the discretised return map, its eigenvalue and the MFPT 1/(1 − λ) in steps taken).

    Examples
    --------
    A two-state chain whose states fall with probability 0.01 and 0.03 (1000 steps observed from each):

    >>> counts = [[690, 300, 10], [470, 500, 30]]
    >>> estimate = chain_estimate(counts, draws=500)
    >>> round(estimate.value, 1), round(estimate.eigenvalue, 4)
    (55.6, 0.9823)
    >>> bool(estimate.low < estimate.value < estimate.high), estimate.falls, estimate.steps
    (True, 40, 1960)
    >>> round(chain_estimate(counts, start=[0, 1], draws=500).from_start, 1)
    54.7
    """
    table = _count_table(counts)
    n = table.shape[0]
    level = _level(level)
    if isinstance(draws, bool) or not isinstance(draws, int | np.integer) or draws < 1:
        raise ValueError(f"draws must be a positive integer, got {draws!r}")
    kept = _kept_states(table)
    weights = None if start is None else _start_weights(start, n, kept)
    observed = table[np.ix_(kept, np.append(kept, True))]
    falls, steps = int(observed[:, -1].sum()), int(observed[:, :-1].sum())
    bounded = bool(_reaches_fall(observed).all())

    rng = np.random.default_rng(seed)
    alpha = observed + 1 / observed.shape[1]  # Perks' prior: one step's weight per row
    chunk = max(1, CHUNK_ELEMENTS // alpha.size)
    drawn = []
    for begin in range(0, draws, chunk):
        gammas = rng.standard_gamma(alpha, size=(min(chunk, draws - begin), *alpha.shape))
        drawn.append(_figures(gammas / gammas.sum(axis=-1, keepdims=True), weights))
    eigenvalues, metastable, from_start = (np.concatenate(parts) for parts in zip(*drawn))

    if not bounded:
        lower = 1 - level  # λ = 1: the draws bound the figures from one side only
        return MFPTEstimate(
            value=math.nan,
            low=float(np.quantile(metastable, lower)),
            high=math.inf,
            level=level,
            method="chain",
            bounded=False,
            falls=falls,
            steps=steps,
            eigenvalue=1.0,
            eigenvalue_low=float(np.quantile(eigenvalues, lower)),
            eigenvalue_high=1.0,
            from_start=math.nan,
            from_start_low=float(np.quantile(from_start, lower)),
            from_start_high=math.inf,
        )
    eigenvalue, value, value_from_start = _figures(
        (observed / observed.sum(axis=1, keepdims=True))[np.newaxis], weights
    )
    tails = ((1 - level) / 2, (1 + level) / 2)
    low, high = np.quantile(metastable, tails)
    eigenvalue_low, eigenvalue_high = np.quantile(eigenvalues, tails)
    from_start_low, from_start_high = np.quantile(from_start, tails)
    return MFPTEstimate(
        value=float(value[0]),
        low=float(low),
        high=float(high),
        level=level,
        method="chain",
        bounded=True,
        falls=falls,
        steps=steps,
        eigenvalue=float(eigenvalue[0]),
        eigenvalue_low=float(eigenvalue_low),
        eigenvalue_high=float(eigenvalue_high),
        from_start=float(value_from_start[0]),
        from_start_low=float(from_start_low),
        from_start_high=float(from_start_high),
    )


def _steps_before_fall(p: float) -> float:
    """Expected steps completed before the fall, (1 − p)/p, at a per-step fall probability p in (0, 1]."""
    return (1 - p) / p


def _figures(
    rows: npt.NDArray[np.float64], weights: npt.NDArray[np.float64] | None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """λ, the metastable MFPT and the MFPT from ``weights`` (π when None) of a stack of transition matrices.

    Parameters
    ----------
    rows : ndarray, shape (D, M, M + 1)
        D transition matrices of M transient states, each row summing to 1, the last column the falls.
    weights : ndarray, shape (M,), or None
        The start distribution; the quasi-stationary distribution of each matrix when None.

    Returns
    -------
    eigenvalue, metastable, from_start : ndarray, shape (D,)
        Q's largest eigenvalue λ, λ / (1 − λ) and the steps completed before the fall from the start.
    """
    transient, fall = rows[..., :-1], rows[..., -1]
    values, vectors = np.linalg.eig(np.swapaxes(transient, -1, -2))  # Q's left eigenvectors
    top = values.real.argmax(axis=-1)
    # The Perron vector of a non-negative matrix is real and of one sign; eig may return it negated.
    perron = np.abs(np.take_along_axis(vectors.real, top[:, np.newaxis, np.newaxis], axis=-1)[..., 0])
    quasi_stationary = perron / perron.sum(axis=-1, keepdims=True)
    escape = (quasi_stationary * fall).sum(axis=-1)  # 1 − λ without cancellation
    metastable = (1 - escape) / escape
    if weights is None:
        return 1 - escape, metastable, metastable
    size = transient.shape[-1]
    taken = np.linalg.solve(np.eye(size) - transient, np.ones((*transient.shape[:-1], 1)))[..., 0]
    return 1 - escape, metastable, taken @ weights - 1


def _kept_states(table: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """The mesh states with a step observed from them into a kept state or a fall, dropping until none changes."""
    n = table.shape[0]
    kept = np.ones(n, dtype=bool)
    while True:
        seen = kept & (table[:, :n][:, kept].sum(axis=1) + table[:, n] > 0)
        if np.array_equal(seen, kept):
            break
        kept = seen
    if not kept.any():
        raise ValueError("counts must hold at least one step")
    return kept


def _reaches_fall(observed: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """Which states of a (M, M + 1) count table reach a fall through observed steps (backward search)."""
    reach = observed[:, -1] > 0
    moves = observed[:, :-1] > 0
    while True:
        grown = reach | moves[:, reach].any(axis=1)
        if np.array_equal(grown, reach):
            return reach
        reach = grown


def _count_table(counts: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """``counts`` as an (N, N + 1) array of non-negative integers, or a ValueError naming it."""
    array = np.asarray(counts)
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] != array.shape[0] + 1:
        raise ValueError(f"counts must have shape (N, N + 1) with N ≥ 1, got {array.shape}")
    return _integers(array.ravel(), "counts").reshape(array.shape)


def _start_weights(start: npt.ArrayLike, n: int, kept: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
    """``start`` normalised and restricted to the kept states, or a ValueError naming it."""
    weights = np.asarray(start, dtype=np.float64)
    if weights.shape != (n,):
        raise ValueError(f"start must have shape ({n},), one entry per mesh state, got {weights.shape}")
    if not np.isfinite(weights).all() or (weights < 0).any() or weights.sum() <= 0:
        raise ValueError("start must be finite and non-negative with a positive sum")
    if (weights[~kept] > 0).any():
        dropped = np.flatnonzero(~kept & (weights > 0)).tolist()
        raise ValueError(f"start puts mass on mesh states never observed as an origin: {dropped}")
    return weights[kept] / float(weights.sum())


def _integers(values: npt.ArrayLike, name: str) -> npt.NDArray[np.int64]:
    """``values`` as a one-dimensional array of non-negative integers, or a ValueError naming it."""
    array = np.asarray(values)
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    if array.size == 0:
        return array.astype(np.int64)
    if array.dtype.kind == "b" or array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold integers, got dtype {array.dtype}")
    if not np.isfinite(array).all() or (array != np.round(array)).any():
        raise ValueError(f"{name} must hold integers")
    if (array < 0).any():
        raise ValueError(f"{name} must be non-negative, got {array.min()}")
    return array.astype(np.int64)


def _flags(values: npt.ArrayLike, name: str) -> npt.NDArray[np.bool_]:
    """``values`` as a one-dimensional boolean array (True/False or 1/0), or a ValueError naming it."""
    array = np.asarray(values)
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    if array.size and (array.dtype.kind not in "biuf" or not np.isin(array, (0, 1)).all()):
        raise ValueError(f"{name} must hold True or False (1 or 0)")
    return array.astype(bool)


def _level(level: float) -> float:
    """``level`` as a float, or a ValueError naming it unless it is a probability strictly between 0 and 1."""
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    return float(level)
