"""The step map's roughness and its fixed point: how it answers tiny dithers, and x* = P(x*).

Every function takes the map as ``step(X) -> Y`` on a batch of states (one per row; a row of
NaN where the map failed, e.g. the walk fell), so the same code runs on the biped's kernel
(:mod:`mlflc.stability.gait_map`) and on synthetic maps with known answers (the tests).

The map may be *rough*: the closed loop of this project is chaotic at the scale of rounding
(E14), so that a 1e-9 change of the start moves the next post-exchange state by as much as
the walk's own step-to-step scatter. Such a map is treated as a random map
``x_{k+1} = m(x_k) + w_k``: its Jacobian is that of the mean map ``m``, estimated by
averaging over independent realizations of ``w``, which a tiny dither (:data:`DITHER`) of
each start draws. The unit of every perturbation is then the map's *roughness* ρ (the
spread of ``P(x + dither)`` per component), so that the estimators of
:mod:`mlflc.stability.estimators` work in units of the scatter they must average out
(:func:`scale_matrix`); a smooth map gets small steps and plain Newton instead (:func:`probe`
decides). The fixed point of a rough map is the mean of settled steps over :data:`CHAINS`
independent dithered chains (:func:`find_fixed_point`), each chain's own mean the centre of
one sub-ensemble of the Jacobian estimates. See ``docs/paper-notes.md`` E22.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Size of the dither added to each start of a rough map (rad or rad/s): far below any
#: physical scale, far above the rounding of a state (1e-16·|x|), and enough to draw an
#: independent realization of the chattering of a near bang-bang loop.
DITHER = 1e-9
#: A map whose response to :data:`DITHER` stays below this (relative to 1 + |x|) in every
#: component — an amplification of at most 1000 — is smooth: Newton and small steps apply.
SMOOTH_LIMIT = 1e-6
#: Perturbation unit of a smooth map, relative to 1 + |x|: central differences then err by
#: about 1e-16/1e-6 from rounding and h² from curvature, both well below 1e-6.
SMOOTH_STEP = 1e-6
#: Dithered evaluations that measure the roughness.
PROBES = 64
#: Chains, dropped and kept steps of the mean-of-settled-steps fixed point. Each chain's own
#: mean is the centre of one sub-ensemble of the Jacobian estimates, so there are as many
#: chains as sub-ensembles (:data:`mlflc.stability.estimators.SUBENSEMBLES` is this number).
CHAINS = 24
SETTLE_STEPS = 5
KEPT_STEPS = 25
#: Newton on P(x) − x (smooth maps): tolerance on |P(x) − x| / (1 + |x|), iterations.
NEWTON_TOLERANCE = 1e-11
NEWTON_ITERATIONS = 20

StepMap = Callable[[np.ndarray], np.ndarray]


class MapFailure(RuntimeError):
    """The map failed (returned NaN) where the estimate cannot do without it; the message is for the user."""


@dataclass
class Roughness:
    """How a map answers tiny dithers of one start.

    Attributes
    ----------
    spread : ndarray (n,)
        Standard deviation of P(x + dither) per component (the map's units).
    mean_step : ndarray (n,)
        Mean of P(x + dither) − x.
    smooth : bool
        Every component's spread is below :data:`SMOOTH_LIMIT`·(1 + |x|).
    """

    spread: np.ndarray
    mean_step: np.ndarray
    smooth: bool


@dataclass
class FixedPoint:
    """A fixed point of the map and how it was found.

    Attributes
    ----------
    x : ndarray (n,)
    method : str
        ``newton`` (a smooth map) or ``mean`` (the mean of settled steps of a rough one).
    reason : str
        Why that method, in words.
    standard_error : ndarray (n,)
        Of the mean over independent chains (zero for Newton).
    samples : int
        Settled steps averaged, or Newton iterations.
    settled_spread : ndarray (n,)
        Standard deviation of the settled steps (zero for Newton).
    chain_means : ndarray (chains, n)
        Each chain's own estimate of x* (Newton: x once): the centres of the sub-ensembles.
    """

    x: np.ndarray
    method: str
    reason: str
    standard_error: np.ndarray
    samples: int
    settled_spread: np.ndarray
    chain_means: np.ndarray


def dithered(x: np.ndarray, count: int, rng, size: float) -> np.ndarray:
    """``count`` copies of x, each moved by up to ±size in every component (none for size 0).

    Parameters
    ----------
    x : ndarray, shape (n,)
        The state.
    count : int
        Number of copies.
    rng : numpy.random.Generator
        Draws the moves, uniform in [−size, size].
    size : float
        The largest move per component.

    Returns
    -------
    ndarray, shape (count, n)
        The dithered copies.
    """
    x = np.asarray(x, dtype=float)
    return x + (rng.uniform(-size, size, (count, x.size)) if size else np.zeros((count, x.size)))


def probe(step: StepMap, x, rng, probes: int = PROBES) -> Roughness:
    """The map's answer to :data:`DITHER`-sized changes of x: its roughness (see the module docstring).

    Parameters
    ----------
    step : callable
        The map P on a batch of states.
    x : array_like, shape (n,)
        Where to probe it.
    rng : numpy.random.Generator
        Draws the dithers.
    probes : int, optional
        Number of dithered starts.

    Returns
    -------
    Roughness
        The spread of P over the dithers, its mean step P − x, and whether the map is smooth there.

    Raises
    ------
    MapFailure
        When fewer than two dithered starts give a finite answer.

    References
    ----------
    docs/paper-notes.md E22.
    """
    x = np.asarray(x, dtype=float)
    y = step(dithered(x, probes, rng, DITHER))
    ok = np.isfinite(y).all(axis=1)
    if ok.sum() < 2:
        raise MapFailure("the map fails from this state: nothing to measure")
    spread = y[ok].std(axis=0)
    return Roughness(spread, y[ok].mean(axis=0) - x, bool(np.all(spread <= SMOOTH_LIMIT * (1 + np.abs(x)))))


def smooth_unit(x) -> np.ndarray:
    """The perturbation unit of a smooth map at x: :data:`SMOOTH_STEP`·(1 + |x|).

    Parameters
    ----------
    x : array_like, shape (n,)
        The state.

    Returns
    -------
    ndarray, shape (n,)
        The unit, per component.
    """
    return SMOOTH_STEP * (1 + np.abs(np.asarray(x, dtype=float)))


def newton(step: StepMap, x0, iterations: int = NEWTON_ITERATIONS, tolerance: float = NEWTON_TOLERANCE):
    """Newton on P(x) − x with a central-difference Jacobian; returns (x, iterations, converged).

    Parameters
    ----------
    step : callable
        The map P on a batch of states.
    x0 : array_like, shape (n,)
        The first guess.
    iterations : int, optional
        Most Newton steps.
    tolerance : float, optional
        Converged when max |P(x) − x| / (1 + |x|) is below it.

    Returns
    -------
    x : ndarray, shape (n,)
        The last iterate.
    iterations : int
        Newton steps taken.
    converged : bool
        False also when P fails or the linear solve is singular.
    """
    x = np.asarray(x0, dtype=float).copy()
    n = x.size
    for k in range(iterations + 1):
        residual = step(x[None])[0] - x
        if not np.all(np.isfinite(residual)):
            return x, k, False
        if np.max(np.abs(residual) / (1 + np.abs(x))) < tolerance:
            return x, k, True
        if k == iterations:
            break
        h = smooth_unit(x)
        shifts = np.concatenate([x + np.diag(h), x - np.diag(h)])
        y = step(shifts)
        jacobian = ((y[:n] - y[n:]) / (2 * h[:, None])).T
        try:
            x = x - np.linalg.solve(jacobian - np.eye(n), residual)
        except np.linalg.LinAlgError:
            return x, k, False
    return x, iterations, False


def iterate(step: StepMap, starts, n_steps: int) -> np.ndarray:
    """States after each of ``n_steps`` steps from every start: (members, n_steps, n).

    Parameters
    ----------
    step : callable
        The map P on a batch of states.
    starts : array_like, shape (members, n)
        The first states.
    n_steps : int
        Steps to take.

    Returns
    -------
    ndarray, shape (members, n_steps, n)
        The state after each step.
    """
    x = np.asarray(starts, dtype=float)
    out = np.empty((x.shape[0], n_steps, x.shape[1]))
    for k in range(n_steps):
        x = step(x)
        out[:, k] = x
    return out


def find_fixed_point(
    step: StepMap,
    x0,
    rng,
    walk=None,
    chains: int = CHAINS,
    settle: int = SETTLE_STEPS,
    keep: int = KEPT_STEPS,
) -> FixedPoint:
    """The fixed point x* = P(x*): Newton where the map is smooth, else the mean of settled steps.

    Newton's linear solve needs a Jacobian that a rough map cannot give at small steps (its
    answer to a 1e-9 change is as large as its scatter), so it is tried only when
    :func:`probe` finds the map smooth at x0. Otherwise ``chains`` dithered chains walk
    ``settle + keep`` steps from x0 and x* is the mean of the last ``keep`` states of each
    (the centre of the attractor), with the standard error over chains (chains are
    independent; the steps within one need not be). Each chain's own mean is kept: it is the
    centre of one sub-ensemble (:func:`mlflc.stability.estimators.subensembles`), so that x*'s
    error is part of the spread the intervals see.

    Parameters
    ----------
    step : callable
        The map on a batch of states.
    x0 : array_like (n,)
        Where the chains start (for the walk: the experiment's own start).
    rng : numpy.random.Generator
        Draws the dithers of the probe and of the chains' starts.
    walk : callable, optional
        ``walk(starts, n_steps) -> (members, n_steps, n)`` (for the biped: continuous walks,
        so that x* and the settled spread are those of the walk itself); default
        :func:`iterate` on ``step``.
    chains : int, optional
        Number of dithered chains.
    settle : int, optional
        Steps of each chain dropped before the mean.
    keep : int, optional
        Steps of each chain averaged.

    Returns
    -------
    FixedPoint
        x*, how it was found and why, its standard error, and each chain's mean.

    References
    ----------
    docs/paper-notes.md E22.
    """
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    rough = probe(step, x0, rng)
    reason = (
        f"the map is rough at x0: a {DITHER:g} dither moves P(x) by up to {np.max(rough.spread):.3g} "
        "(as much as its scatter), so Newton steps would be noise; the mean of settled steps is used"
    )
    if rough.smooth:
        x, iterations, converged = newton(step, x0)
        if converged:
            zeros = np.zeros(n)
            reason = f"the map is smooth at x0; Newton on P(x) - x converged in {iterations} iterations"
            return FixedPoint(x, "newton", reason, zeros, iterations, zeros, x[None])
        reason = f"Newton on P(x) - x did not converge in {iterations} iterations; the mean of settled steps is used"
    walker = walk or (lambda starts, k: iterate(step, starts, k))
    states = walker(dithered(x0, chains, rng, DITHER if not rough.smooth else 0.0), settle + keep)[:, settle:]
    failed = ~np.isfinite(states).all(axis=(1, 2))
    if failed.any():
        raise MapFailure(
            f"{int(failed.sum())} of {chains} chains from the start failed (fell) within {settle + keep} steps: "
            "there is no settled gait to analyse"
        )
    chain_means = states.mean(axis=1)
    return FixedPoint(
        x=states.reshape(-1, n).mean(axis=0),
        method="mean",
        reason=reason,
        standard_error=chain_means.std(axis=0, ddof=1) / np.sqrt(chains),
        samples=states.shape[0] * states.shape[1],
        settled_spread=states.reshape(-1, n).std(axis=0),
        chain_means=chain_means,
    )


def scale_matrix(matrix: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """D⁻¹ J D with D = diag(unit): the Jacobian in units of ``unit`` on both sides.

    Parameters
    ----------
    matrix : ndarray, shape (n, n)
        A Jacobian J in the state's own units.
    unit : ndarray, shape (n,)
        The unit of each component.

    Returns
    -------
    ndarray, shape (n, n)
        D⁻¹ J D.
    """
    return matrix * unit[None, :] / unit[:, None]


def unscale_matrix(scaled: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """The inverse of :func:`scale_matrix`.

    Parameters
    ----------
    scaled : ndarray, shape (n, n)
        A Jacobian in units of ``unit``.
    unit : ndarray, shape (n,)
        The unit of each component.

    Returns
    -------
    ndarray, shape (n, n)
        D scaled D⁻¹.
    """
    return scaled * unit[:, None] / unit[None, :]
