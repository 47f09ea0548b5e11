"""Estimators of a step-to-step (Poincaré) map: the Jacobian by finite differences and by least squares.

The map is ``step(X) -> Y`` on a batch of states, as in :mod:`mlflc.stability.fixed_point`,
which finds the fixed point x* the estimates are probed around and measures the map's
roughness ρ, the unit of every perturbation here (see there why the map may be rough).

An estimate varies from seed to seed for more reasons than the scatter of its own runs: the
fixed point it is probed around has an error of its own, the unit ρ is itself measured, and the
mean map is not smooth on the scale of ρ, so the answer depends on the step. Both Jacobian
estimators therefore run on :data:`SUBENSEMBLES` independent *sub-ensembles*, each with its own
fixed-point chain, its own roughness, a perturbation scale drawn from a band around the nominal
one, and its own dithers (:func:`subensembles`). The point estimate pools every run; the
interval is a delete-one-sub-ensemble jackknife with Student's t
(:func:`mlflc.stability.intervals.jackknife_interval`): the sub-ensembles are independent and
identically drawn, so their spread holds every one of those sources of variation, and with K of
them t of K − 1 degrees of freedom gives the interval its level; a bootstrap of single runs, or
of few clusters, does not (it saw one fixed point, one unit and one step, and covered 85 % of
seeds on the tests' rough maps). The largest modulus of a noisy matrix is biased up, so the
interval also holds the jackknife's bias correction and reaches down by the radius of the
noise's own eigenvalues. Where the sub-ensembles disagree far more than their own scatter
explains, the linearisation depends on where and how far the map is probed: the multiplier is
*undetermined* there (:func:`mlflc.stability.spectrum.multipliers`, which also gives the
multipliers and their interval). See ``docs/paper-notes.md`` E22.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import defaults
from .fixed_point import (
    CHAINS,
    DITHER,
    FixedPoint,
    MapFailure,
    Roughness,
    StepMap,
    dithered,
    probe,
    smooth_unit,
    unscale_matrix,
)
from .intervals import jackknife_variance

#: Default finite-difference step and least-squares perturbation size, in units of ρ. The
#: response to a perturbation of one ρ is smaller than the scatter (the multipliers are
#: small), so both estimates average, their error falling as 1/(scale·√runs). The walk's mean
#: map is not smooth on the scale of ρ: secants along single components at ±1ρ and ±2ρ depend
#: on its fine structure near x* (Fig. 9's largest multiplier is 1.1 at ±1ρ, 0.18 at ±2ρ),
#: at ±4ρ they are steady and agree with the fit for both paper designs. The fit uses 2ρ:
#: there its residual stays near the scatter and its prediction of the decay over three
#: steps holds; at 4ρ Fig. 9's residual grows up to tenfold and the prediction fails for
#: Fig. 7 (the guide's "Gait stability"). The values are in :mod:`mlflc.stability.defaults`.
FD_SCALE = defaults.FD_SCALE
FIT_SCALE = defaults.FIT_SCALE
#: Independent sub-ensembles of every Jacobian estimate, each with its own fixed-point chain:
#: the jackknife leaves out one at a time, with K − 1 degrees of freedom; 24 keep t within 6 %
#: of the normal quantile, and one chain of 30 steps each costs a tenth of the fit's runs.
SUBENSEMBLES = CHAINS
#: Dithered evaluations that measure each sub-ensemble's own roughness (its step unit).
SUBENSEMBLE_PROBES = 16
#: Each sub-ensemble's perturbation scale is the nominal one times a factor drawn
#: log-uniformly from [1/SCALE_BAND, SCALE_BAND], so that the interval includes how much the
#: answer depends on the step (the mean map is not linear on the scale of ρ).
SCALE_BAND = math.sqrt(2)
#: A multiplier is undetermined when the jackknife variance of the Jacobian over sub-ensembles
#: exceeds this many times the variance the runs' own scatter gives it: the sub-ensembles
#: (other centres within x*'s error, other steps within the band) then see different
#: linearisations. Sub-ensembles of one linear map with noise give about 1.
EXCESS_LIMIT = 4.0


@dataclass
class JacobianEstimate:
    """One estimate of the step-to-step Jacobian (row: output component, column: input).

    Attributes
    ----------
    matrix : ndarray (n, n)
        In the map's units (∂x_{k+1,i} / ∂x_{k,j}).
    scaled : ndarray (n, n)
        In units of ``unit`` on both sides: D⁻¹ J D with D = diag(unit).
    replicates : ndarray (K, n, n)
        Scaled leave-one-out replicates: the estimate without each of its K sub-ensembles in
        turn (:func:`jackknife_variance`).
    runs : int
        Map evaluations used (failed ones excluded).
    failed : int
        Evaluations that returned NaN.
    step : ndarray (n,)
        Finite-difference step, or standard deviation of the least-squares perturbations.
    residual : ndarray (n,)
        The scatter of one evaluation about the estimated linear map, RMS per output
        component, in ``unit`` (least squares: the fit's residual; finite differences: the
        spread of the pairs' differences about their mean, over √2).
    explained : float
        Least squares: the fraction of the outputs' variance the fit explains (R²); NaN for
        finite differences.
    intercept : ndarray (n,)
        Least squares: the fit's constant term, in ``unit`` (the mean map's offset at x*).
    noise_trace : float
        Sum of the variances of the scaled matrix's entries that the runs' own scatter gives
        (as if every run were independent of every other).
    excess_spread : float
        The jackknife's variance of the scaled entries (summed) over ``noise_trace``: about 1
        when the sub-ensembles differ only by that scatter, large when they see different
        linearisations (see :data:`EXCESS_LIMIT`).
    """

    matrix: np.ndarray
    scaled: np.ndarray
    replicates: np.ndarray
    runs: int
    failed: int
    step: np.ndarray
    residual: np.ndarray
    explained: float = float("nan")
    intercept: np.ndarray = field(default_factory=lambda: np.zeros(0))
    noise_trace: float = 0.0
    excess_spread: float = 0.0


@dataclass
class SubEnsemble:
    """One independent set of probes of the map (see the module docstring).

    Attributes
    ----------
    centre : ndarray (n,)
        Its own estimate of x* (one chain's mean of settled steps; x* itself for a smooth map).
    unit : ndarray (n,)
        Its own roughness at ``centre`` (at least :func:`smooth_unit`), map units.
    factor : float
        Its draw of the perturbation scale, relative to the nominal one (:data:`SCALE_BAND`).
    """

    centre: np.ndarray
    unit: np.ndarray
    factor: float


def subensembles(step: StepMap, fixed: FixedPoint, rng, rough: bool, probes: int = SUBENSEMBLE_PROBES):
    """The sub-ensembles of a Jacobian estimate: one per chain of ``fixed`` (a rough map) or
    :data:`SUBENSEMBLES` around x* with the smooth unit and the nominal scale (a smooth map,
    where nothing varies but the draw).

    Parameters
    ----------
    step : callable
        The map P on a batch of states, (m, 6) → (m, 6), NaN rows where a step fell.
    fixed : FixedPoint
        The fixed point, with its chains' means.
    rng : numpy.random.Generator
        Draws the dithers and the scale factors.
    rough : bool
        Whether the map is rough at x*.
    probes : int, optional
        Dithered runs per chain that measure its roughness.

    Returns
    -------
    list of SubEnsemble
        Centre, unit and scale factor of each.

    Raises
    ------
    MapFailure
        When fewer than two runs of a chain's probe are finite.

    References
    ----------
    docs/paper-notes.md E22 (sub-ensembles).
    """
    if not rough:
        unit = smooth_unit(fixed.x)
        return [SubEnsemble(fixed.x, unit, 1.0) for _ in range(SUBENSEMBLES)]
    centres = fixed.chain_means
    count, n = centres.shape
    y = step(np.concatenate([dithered(c, probes, rng, DITHER) for c in centres])).reshape(count, probes, n)
    out = []
    for centre, answers in zip(centres, y):
        ok = answers[np.isfinite(answers).all(axis=1)]
        if len(ok) < 2:
            raise MapFailure("the map fails from a chain's fixed point: nothing to measure")
        factor = float(SCALE_BAND ** rng.uniform(-1, 1))
        out.append(SubEnsemble(centre, np.maximum(ok.std(axis=0), smooth_unit(centre)), factor))
    return out


def _excess(replicates: np.ndarray, noise_trace: float) -> float:
    """Summed jackknife variance of the entries over their variance from the runs' scatter."""
    between = float(np.sum(jackknife_variance(replicates)))
    # A noiseless map: both are rounding; call them equal.
    floor = 1e-18 * replicates.shape[1] ** 2
    if not noise_trace > floor:
        return 1.0 if between <= floor else math.inf
    return between / noise_trace


def fd_jacobian(
    step: StepMap, ensembles, unit, rng, scale: float = FD_SCALE, repeats: int = 1, dither: float = DITHER
) -> JacobianEstimate:
    """Central differences, ``repeats`` dithered pairs per component in each sub-ensemble, pooled.

    In sub-ensemble k the step is h = ``scale``·factor_k·unit_k around its own centre; column j
    of the estimate is the mean over every pair r of every sub-ensemble of
    (P(c_k + h_j e_j + η_r) − P(c_k − h_j e_j + η'_r)) / (2 h_j), in units of ``unit`` (the
    roughness at x*). With a rough map each pair is an independent draw of its scatter, so the
    mean's error falls as ρ / (h √(2·pairs)). The replicates leave out one sub-ensemble each.

    Parameters
    ----------
    step : callable
        The map P on a batch of states, (m, 6) → (m, 6), NaN rows where a step fell.
    ensembles : list of SubEnsemble
        The sub-ensembles (:func:`subensembles`).
    unit : array_like, shape (n,)
        The unit of both sides of the estimate (the roughness at x*).
    rng : numpy.random.Generator
        Draws the dithers.
    scale : float, optional
        The step h in units of each sub-ensemble's own unit, before its factor.
    repeats : int, optional
        Dithered pairs per component in each sub-ensemble.
    dither : float, optional
        Size of the dither of each start (0 for a smooth map).

    Returns
    -------
    JacobianEstimate
        The pooled estimate and its leave-one-out replicates.

    References
    ----------
    docs/paper-notes.md E22 (finite differences).
    """
    unit = np.asarray(unit, dtype=float)
    n = unit.size
    count = len(ensembles)
    blocks, steps = [], []
    for e in ensembles:
        h = scale * e.factor * e.unit
        blocks += [np.repeat(e.centre + np.diag(h), repeats, axis=0), np.repeat(e.centre - np.diag(h), repeats, axis=0)]
        steps.append(h)
    starts = np.concatenate(blocks)
    starts += dithered(np.zeros(n), starts.shape[0], rng, dither)
    y = step(starts).reshape(count, 2, n, repeats, n)  # [sub-ensemble, sign, column j, pair, row i]
    h = np.array(steps)  # [sub-ensemble, column j]
    quotients = (y[:, 0] - y[:, 1]) / (2 * h[:, :, None, None])
    scaled_quotients = quotients * unit[None, :, None, None] / unit[None, None, None, :]
    ok = np.isfinite(scaled_quotients).all(axis=3)  # [sub-ensemble, column, pair]
    counts = ok.sum(axis=2).astype(float)
    sums = np.where(ok[..., None], scaled_quotients, 0.0).sum(axis=2)  # [sub-ensemble, column j, row i]
    if not (counts.sum(axis=0) > 0).all():
        raise MapFailure("finite differences: every perturbed start of some component failed (fell)")
    pooled = sums.sum(axis=0) / counts.sum(axis=0)[:, None]
    scaled = pooled.T
    with np.errstate(invalid="ignore", divide="ignore"):
        replicates = (sums.sum(axis=0)[None] - sums) / (counts.sum(axis=0)[None] - counts)[..., None]
    # Leaving out the one sub-ensemble with a column's only pairs keeps the pooled column.
    replicates = np.where(np.isfinite(replicates), replicates, pooled[None]).transpose(0, 2, 1)
    deviations = np.where(ok[..., None], scaled_quotients - pooled[None, :, None, :], np.nan)
    # The runs' own scatter: about each sub-ensemble's own mean, so that sub-ensembles that
    # see different secants do not count as scatter.
    with np.errstate(invalid="ignore", divide="ignore"):
        own_means = sums / counts[..., None]
    within = np.where(ok[..., None], scaled_quotients - own_means[:, :, None, :], 0.0)
    dof = (counts - 1).clip(min=0).sum(axis=0)  # [column]
    pairs = counts.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        variance = (within**2).sum(axis=(0, 2)) / dof[:, None]  # [column, row]
    noise = float(np.sum(variance / pairs[:, None])) if dof.min() > 0 else math.nan
    relative_step = h / unit[None, :]  # the step in units of ``unit``
    displacement = deviations * relative_step[:, :, None, None] * np.sqrt(2)
    residual = np.sqrt(np.nanmean(displacement.transpose(3, 0, 1, 2).reshape(n, -1) ** 2, axis=1))
    return JacobianEstimate(
        matrix=unscale_matrix(scaled, unit),
        scaled=scaled,
        replicates=replicates,
        runs=int(2 * ok.sum()),
        failed=int(2 * (~ok).sum()),
        step=scale * unit,
        residual=residual,
        noise_trace=noise,
        excess_spread=_excess(replicates, noise),
    )


@dataclass
class Regression:
    """W ≈ Z Aᵀ + c over rows, Z and W scaled (see :func:`regress`).

    Attributes
    ----------
    slope : ndarray, shape (n_out, n)
        A.
    intercept : ndarray, shape (n_out,)
        c.
    residual : ndarray, shape (n_out,)
        RMS residual per output.
    explained : float
        Fraction of the variance of w explained (R²).
    noise_trace : float
        Σ var(A entries), from the residuals.
    """

    slope: np.ndarray
    intercept: np.ndarray
    residual: np.ndarray
    explained: float
    noise_trace: float


def regress(z: np.ndarray, w: np.ndarray) -> Regression:
    """Least squares w ≈ A z + c (one row per member): A, c, RMS residual per output, R², Σ var(A entries).

    Parameters
    ----------
    z : ndarray, shape (m, n)
        The inputs, one row per member.
    w : ndarray, shape (m, n_out)
        The outputs.

    Returns
    -------
    Regression
        The fit.
    """
    m, n = z.shape
    design = np.hstack([z, np.ones((m, 1))])
    # Normal equations: the design (Gaussian offsets of a few units and a constant) is well
    # conditioned, and the decay check's bootstrap solves this many times.
    inverse = np.linalg.inv(design.T @ design)
    coefficients = inverse @ (design.T @ w)
    residual = w - design @ coefficients
    dof = max(m - n - 1, 1)
    variance = np.sum(residual**2, axis=0) / dof
    total = np.sum((w - w.mean(axis=0)) ** 2)
    return Regression(
        slope=coefficients[:n].T,
        intercept=coefficients[n],
        residual=np.sqrt(np.mean(residual**2, axis=0)),
        explained=float(1 - np.sum(residual**2) / total) if total > 0 else float("nan"),
        noise_trace=float(np.sum(variance) * np.trace(inverse[:n, :n])),
    )


def fit_starts_each(members: int, count: int, n: int) -> int:
    """Starts of each of ``count`` sub-ensembles of a fit over ``members``: at least n + 3, so that
    each leaves n + 2 degrees of freedom for its own scatter.

    Parameters
    ----------
    members : int
        Starts of the fit in all.
    count : int
        Number of sub-ensembles.
    n : int
        Dimension of the state.

    Returns
    -------
    int
        max(n + 3, ⌈members / count⌉).
    """
    return max(n + 3, math.ceil(members / count))


def fit_jacobian(
    step: StepMap, ensembles, unit, rng, scale: float = FIT_SCALE, members: int = 400, dither: float = DITHER
) -> JacobianEstimate:
    """Least squares x_{k+1} − c_k ≈ A (x_k − c_k) + b_k over ``members`` starts, pooled over sub-ensembles.

    Sub-ensemble k draws ⌈members / count⌉ starts c_k + δ, δ ~ N(0, (``scale``·factor_k·unit_k)²)
    around its own centre c_k; the regression runs in units of ``unit`` (the roughness at x*)
    on both sides, with a constant b_k per sub-ensemble that absorbs the error of its centre,
    and one slope A for all. The inputs are the exact starts, so the map's scatter biases
    nothing (it is noise on the outputs only). The replicates leave out one sub-ensemble each.

    Parameters
    ----------
    step : callable
        The map P on a batch of states, (m, 6) → (m, 6), NaN rows where a step fell.
    ensembles : list of SubEnsemble
        The sub-ensembles (:func:`subensembles`).
    unit : array_like, shape (n,)
        The unit of both sides of the regression (the roughness at x*).
    rng : numpy.random.Generator
        Draws the starts and the dithers.
    scale : float, optional
        Standard deviation of δ in units of each sub-ensemble's own unit, before its factor.
    members : int, optional
        Starts in all (at least n + 3 per sub-ensemble).
    dither : float, optional
        Size of the dither of each start (0 for a smooth map).

    Returns
    -------
    JacobianEstimate
        The pooled slope A, its leave-one-out replicates and the fit's residuals.

    References
    ----------
    docs/paper-notes.md E22 (least squares).
    """
    unit = np.asarray(unit, dtype=float)
    n = unit.size
    per = fit_starts_each(members, len(ensembles), n)
    offsets = [rng.standard_normal((per, n)) * (scale * e.factor * e.unit) for e in ensembles]
    starts = np.concatenate([e.centre + d for e, d in zip(ensembles, offsets)])
    y = step(starts + dithered(np.zeros(n), starts.shape[0], rng, dither)).reshape(len(ensembles), per, n)
    zz, zw, rows, means, own_residuals = [], [], [], [], []
    for e, d, answers in zip(ensembles, offsets, y):
        ok = np.isfinite(answers).all(axis=1)
        if ok.sum() < 2:
            continue
        z, w = d[ok] / unit, (answers[ok] - e.centre) / unit
        zc, wc = z - z.mean(axis=0), w - w.mean(axis=0)
        zz.append(zc.T @ zc)
        zw.append(zc.T @ wc)
        rows.append((zc, wc))
        if len(z) > n + 1:  # its own slope: what is left is the runs' scatter alone
            own = wc - zc @ np.linalg.lstsq(zc, wc, rcond=None)[0]
            own_residuals.append((np.sum(own**2, axis=0), len(z) - 1 - n))
        means.append((z.mean(axis=0), w.mean(axis=0), len(z)))
    walked = sum(len(zc) for zc, _ in rows)
    if walked - len(rows) < 2 * n:
        raise MapFailure(f"least squares: only {walked} of {per * len(ensembles)} perturbed starts walked a step")
    zz_all, zw_all = np.array(zz), np.array(zw)
    inverse = np.linalg.inv(zz_all.sum(axis=0))
    coefficients = inverse @ zw_all.sum(axis=0)
    slope = coefficients.T
    residual = np.concatenate([wc - zc @ coefficients for zc, wc in rows])
    total = float(sum(np.sum(wc**2) for _, wc in rows))
    own_dof = sum(dof for _, dof in own_residuals)
    variance = sum(squares for squares, _ in own_residuals) / own_dof if own_dof else math.nan
    noise = float(np.sum(variance) * np.trace(inverse))
    intercept = np.sum([m * (wbar - slope @ zbar) for zbar, wbar, m in means], axis=0) / walked
    # pinv: without one sub-ensemble, few members of the others can leave the design rank deficient.
    replicates = (np.linalg.pinv(zz_all.sum(axis=0)[None] - zz_all) @ (zw_all.sum(axis=0)[None] - zw_all)).transpose(
        0, 2, 1
    )
    return JacobianEstimate(
        matrix=unscale_matrix(slope, unit),
        scaled=slope,
        replicates=replicates,
        runs=walked,
        failed=per * len(ensembles) - walked,
        step=scale * unit,
        residual=np.sqrt(np.mean(residual**2, axis=0)),
        explained=float(1 - np.sum(residual**2) / total) if total > 0 else float("nan"),
        intercept=intercept,
        noise_trace=noise,
        excess_spread=_excess(replicates, noise),
    )


@dataclass
class Jacobians:
    """Both Jacobian estimates around a fixed point, and what they were measured in (see :func:`jacobians`).

    Attributes
    ----------
    roughness : Roughness
        The map's roughness at x*.
    unit : ndarray, shape (n,)
        The estimates' unit: the roughness, at least the smooth unit.
    dither : float
        The dither of each start (0 for a smooth map).
    fd : JacobianEstimate
        The finite-difference estimate.
    fit : JacobianEstimate
        The least-squares estimate.
    """

    roughness: Roughness
    unit: np.ndarray
    dither: float
    fd: JacobianEstimate
    fit: JacobianEstimate


def jacobians(
    step: StepMap,
    fixed: FixedPoint,
    rng,
    members: int,
    fd_scale: float = FD_SCALE,
    fit_scale: float = FIT_SCALE,
    say=lambda text: None,
) -> Jacobians:
    """Both estimates of the Jacobian at ``fixed``: the roughness there, the sub-ensembles, finite
    differences (``members`` runs in all: members / 12 pairs per component, split over the
    sub-ensembles) and least squares (``members`` starts); ``say`` is told each stage.

    Each sub-ensemble gets at least two pairs per component and n + 3 starts, so that its own
    scatter can be told from its disagreement with the others (:data:`EXCESS_LIMIT`): with 24
    sub-ensembles, below 576 ``members`` the finite differences use more runs than ``members``,
    below 216 the fit does.

    Parameters
    ----------
    step : callable
        The map P on a batch of states, (m, 6) → (m, 6), NaN rows where a step fell.
    fixed : FixedPoint
        The fixed point.
    rng : numpy.random.Generator
        Draws every start and dither.
    members : int
        Runs of each estimate, as above.
    fd_scale : float, optional
        The finite differences' step, in units of the roughness.
    fit_scale : float, optional
        The fit's spread of starts, in units of the roughness.
    say : callable, optional
        Told a line of text at each stage.

    Returns
    -------
    Jacobians
        Both estimates and their unit.

    References
    ----------
    docs/paper-notes.md E22.
    """
    roughness = probe(step, fixed.x, rng)
    unit = np.maximum(roughness.spread, smooth_unit(fixed.x))
    dither = 0.0 if roughness.smooth else DITHER
    say(f"sub-ensembles: the roughness at each chain's fixed point ({SUBENSEMBLE_PROBES} runs each)")
    ensembles = subensembles(step, fixed, rng, rough=not roughness.smooth)
    pairs = max(2, members // (12 * len(ensembles)))
    say(f"Jacobian: finite differences ({12 * pairs * len(ensembles)} runs)")
    fd = fd_jacobian(step, ensembles, unit, rng, fd_scale, pairs, dither)
    say(f"Jacobian: least squares ({fit_starts_each(members, len(ensembles), unit.size) * len(ensembles)} runs)")
    fit = fit_jacobian(step, ensembles, unit, rng, fit_scale, members, dither)
    return Jacobians(roughness, unit, dither, fd, fit)
