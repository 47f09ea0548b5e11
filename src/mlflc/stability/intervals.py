"""Jackknife intervals with Student's t: the spread of an estimate over independent sub-ensembles.

The Jacobian estimates of :mod:`mlflc.stability.estimators` run on K independent,
identically drawn sub-ensembles; leaving out one at a time gives K replicates, whose spread
holds every source of variation of the estimate from seed to seed (the error of the fixed
point each is probed around, the measured unit, the step). :func:`jackknife_variance` is
that spread, :func:`jackknife_interval` an interval of t·se either side (t of K − 1 degrees
of freedom, :func:`student_t_quantile`) of both the estimate and its jackknife bias
correction, reaching further down by a given bias: the largest modulus of a noisy matrix is
biased up. See ``docs/paper-notes.md`` E22.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np

#: The level of the reported intervals.
CONFIDENCE = 0.95


def jackknife_variance(replicates) -> np.ndarray:
    """The delete-one jackknife's variance of an estimate from its K leave-one-out replicates (axis 0).

    Parameters
    ----------
    replicates : array_like, shape (K, ...)
        The estimate computed K times, each time without one sub-ensemble.

    Returns
    -------
    ndarray
        (K − 1) times the replicates' variance, per entry.

    References
    ----------
    docs/paper-notes.md E22.
    """
    replicates = np.asarray(replicates, dtype=float)
    return (replicates.shape[0] - 1) * replicates.var(axis=0)


def student_t_quantile(probability: float, dof: int) -> float:
    """Student's t quantile (Cornish-Fisher expansion in 1/dof, Abramowitz & Stegun 26.7.5; to 1e-4 from 10 dof).

    Parameters
    ----------
    probability : float
        The cumulative probability, in (0, 1).
    dof : int
        Degrees of freedom.

    Returns
    -------
    float
        The quantile t with P(T ≤ t) = probability.
    """
    z = NormalDist().inv_cdf(probability)
    terms = (
        (z**3 + z) / 4,
        (5 * z**5 + 16 * z**3 + 3 * z) / 96,
        (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384,
        (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160,
    )
    return z + sum(term / dof ** (k + 1) for k, term in enumerate(terms))


def jackknife_interval(replicates, estimate: float, bias: float = 0.0, confidence: float = CONFIDENCE):
    """A jackknife interval of ``estimate`` from its K leave-one-out replicates.

    t·se either side (t of K − 1 degrees of freedom) of both the estimate and its jackknife
    bias correction K·estimate − (K − 1)·mean(replicates), the low end ``bias`` further down
    (never below 0): the largest modulus of a noisy matrix is biased up, by up to the radius of
    the noise's own eigenvalues, more than the jackknife corrects.

    Parameters
    ----------
    replicates : array_like, shape (K,)
        The leave-one-out replicates of the estimate.
    estimate : float
        The estimate from all sub-ensembles pooled.
    bias : float, optional
        How much further down the low end reaches (the noise's eigenvalue radius).
    confidence : float, optional
        The interval's level.

    Returns
    -------
    low, high : float
        The interval's ends.

    References
    ----------
    docs/paper-notes.md E22.
    """
    replicates = np.asarray(replicates, dtype=float)
    count = replicates.size
    se = float(np.sqrt(jackknife_variance(replicates)))
    corrected = count * estimate - (count - 1) * float(replicates.mean())
    half = student_t_quantile((1 + confidence) / 2, count - 1) * se
    return max(0.0, min(estimate, corrected) - half - bias), max(estimate, corrected) + half
