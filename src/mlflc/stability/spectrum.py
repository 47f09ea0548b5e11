"""What a Jacobian estimate says about the gait: its multipliers, and the decay check.

The eigenvalues (multipliers) of a Jacobian estimate of :mod:`mlflc.stability.estimators`, the
largest modulus on the Poincaré section with its jackknife interval over the sub-ensembles,
and whether the sub-ensembles agree well enough for a linearisation to mean something
(:func:`multipliers`); and the check that the least-squares fit predicts how an ensemble of
perturbed starts decays over the first steps (:func:`decay_check`). See ``docs/paper-notes.md``
E22.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .estimators import EXCESS_LIMIT, JacobianEstimate, regress
from .fixed_point import DITHER, dithered
from .intervals import CONFIDENCE, jackknife_interval, jackknife_variance

#: Bootstrap resamples of the decay check.
BOOTSTRAP = 200


@dataclass
class Multipliers:
    """Eigenvalues of a Jacobian estimate, with an interval of the largest modulus.

    Attributes
    ----------
    values : ndarray (n,) complex
        The multipliers on the section, by decreasing modulus; the section-normal one (if a
        normal was given) last.
    max_modulus : float
        Largest modulus on the section.
    interval : tuple of float
        :data:`CONFIDENCE` interval of ``max_modulus`` (:func:`jackknife_interval`; it always
        contains ``max_modulus``).
    section_normal : complex or None
        The multiplier whose left eigenvector is the section's normal (structurally ~0).
    largest_gain : float
        Largest singular value of the scaled Jacobian: the worst one-step amplification, in
        units of the scatter.
    undetermined : str
        Why no multiplier can be given at the probed scale, in words; empty when it can.
    """

    values: np.ndarray
    max_modulus: float
    interval: tuple[float, float]
    section_normal: complex | None
    largest_gain: float
    undetermined: str = ""

    @property
    def determined(self) -> bool:
        """Whether the linearisation means something at the probed scale (see :func:`multipliers`)."""
        return not self.undetermined

    def describe(self) -> str:
        """``0.100 (95 % interval 0.077–0.178)``, or ``undetermined (why)``."""
        if not self.determined:
            return f"undetermined ({self.undetermined})"
        low, high = self.interval
        return f"{self.max_modulus:.3f} ({CONFIDENCE * 100:.0f} % interval {low:.3f}–{high:.3f})"


@dataclass
class DecayCheck:
    """Predicted against observed decay of an ensemble of perturbed starts over the first steps.

    For k = 1 … K: the RMS gain ‖M‖_F/√n (scaled units) of the k-step response, predicted
    M = A^k from the fit, observed M = B_k, the regression of the state after k steps of the
    walk on the start's offset; both without the regression's own noise (see
    :func:`rms_gain`). ``modulus_power`` is λ_max^k.

    Attributes
    ----------
    steps : ndarray of int
        k = 1 … K.
    predicted : ndarray
        RMS gain of A^k per step.
    predicted_sd : ndarray
        Its standard deviation (jackknife over the fit's sub-ensembles).
    observed : ndarray
        RMS gain of B_k per step.
    observed_sd : ndarray
        Its standard deviation (bootstrap over the members).
    modulus_power : ndarray
        λ_max^k per step.
    members : int
        Starts that walked all K steps.
    failed : int
        Starts that fell before.
    """

    steps: np.ndarray
    predicted: np.ndarray
    predicted_sd: np.ndarray
    observed: np.ndarray
    observed_sd: np.ndarray
    modulus_power: np.ndarray
    members: int
    failed: int

    @property
    def z(self) -> np.ndarray:
        """(observed − predicted) / combined standard deviation, per step."""
        return (self.observed - self.predicted) / np.hypot(self.observed_sd, self.predicted_sd)


def _section_eigenvalues(scaled: np.ndarray, normal: np.ndarray | None):
    """Eigenvalues (section ones by decreasing modulus, the normal one last) and the normal one's value."""
    values, left = np.linalg.eig(scaled.T)  # left eigenvectors of the Jacobian
    if normal is None:
        return values[np.argsort(-np.abs(values))], None
    alignment = np.abs(normal @ left) / np.linalg.norm(left, axis=0)
    k = int(np.argmax(alignment))
    rest = np.delete(values, k)
    return np.append(rest[np.argsort(-np.abs(rest))], values[k]), complex(values[k])


def multipliers(estimate: JacobianEstimate, unit, normal=None) -> Multipliers:
    """The multipliers of an estimate, the largest modulus on the section and its interval.

    ``normal`` is the gradient of the section's defining function at x* (map units); it is
    carried into the scaled coordinates (a covector: times ``unit``). Its multiplier is left
    out of the largest modulus: perturbations off the section return onto it in one step.

    The interval is :func:`jackknife_interval` over the sub-ensembles, its low end reaching
    down by the radius of the estimate's own noise. The multiplier is *undetermined*
    (``undetermined`` says why) when the sub-ensembles disagree more than
    :data:`EXCESS_LIMIT` times what their own scatter explains.

    Parameters
    ----------
    estimate : JacobianEstimate
        A Jacobian estimate, in scaled units.
    unit : array_like, shape (n,)
        Its unit.
    normal : array_like, shape (n,), optional
        The section's normal (:func:`mlflc.stability.gait_map.section_normal`); None when there is
        no section.

    Returns
    -------
    Multipliers
        The eigenvalues, the largest modulus on the section, its interval, and why it is
        undetermined (empty when it is not).

    References
    ----------
    docs/paper-notes.md E22.
    """
    scaled_normal = None if normal is None else np.asarray(normal, dtype=float) * np.asarray(unit, dtype=float)
    values, normal_value = _section_eigenvalues(estimate.scaled, scaled_normal)
    count = values.size - (0 if normal is None else 1)
    samples = [np.max(np.abs(_section_eigenvalues(b, scaled_normal)[0][:count])) for b in estimate.replicates]
    max_modulus = float(np.max(np.abs(values[:count])))
    # The circular law: n × n independent noise of entry variance v = noise_trace / n² has its
    # eigenvalues within √(n·v) of 0; it moves the largest modulus by up to about that much.
    noise_radius = math.sqrt(estimate.noise_trace / estimate.scaled.shape[0])
    interval = jackknife_interval(samples, max_modulus, noise_radius)
    undetermined = ""
    if estimate.excess_spread > EXCESS_LIMIT:
        probed = float(np.median(estimate.step / np.asarray(unit, dtype=float)))
        undetermined = (
            f"its sub-ensembles' estimates vary {estimate.excess_spread:.3g} times as much as their scatter "
            f"explains: the map is too rough for a linearisation at the probed scale ({probed:g} ρ)"
        )
    return Multipliers(
        values=values,
        max_modulus=max_modulus,
        interval=interval,
        section_normal=normal_value,
        largest_gain=float(np.linalg.svd(estimate.scaled, compute_uv=False)[0]),
        undetermined=undetermined,
    )


def eigenvalue_spread(a: Multipliers, b: Multipliers, count: int) -> float:
    """Largest distance between the first ``count`` multipliers of two estimates, paired so that
    the distances sum to the least (every pairing is tried: at most 6! = 720 of them).

    Parameters
    ----------
    a : Multipliers
        One estimate's multipliers.
    b : Multipliers
        The other's.
    count : int
        How many of the first multipliers to pair (at most 6).

    Returns
    -------
    float
        The largest distance of the best pairing.
    """
    distance = np.abs(a.values[:count, None] - b.values[None, :count])
    rows = np.arange(count)
    best = min(itertools.permutations(range(count)), key=lambda cols: float(distance[rows, list(cols)].sum()))
    return float(distance[rows, list(best)].max())


def rms_gain(matrix: np.ndarray, noise_trace: float = 0.0) -> float:
    """‖M‖_F / √n without an estimate's own noise: √(max(0, ‖M̂‖_F² − Σ var(M̂ entries)) / n).

    Parameters
    ----------
    matrix : ndarray, shape (n_out, n)
        An estimate M̂.
    noise_trace : float, optional
        Σ var(M̂ entries), removed from ‖M̂‖_F².

    Returns
    -------
    float
        The RMS gain, n the number of columns.
    """
    return float(np.sqrt(max(0.0, float(np.sum(matrix**2)) - noise_trace) / matrix.shape[1]))


def decay_check(
    walk, x, unit, fit: JacobianEstimate, max_modulus: float, rng, members: int, n_steps: int = 3, dither=DITHER
) -> DecayCheck:
    """Does the fit predict how an ensemble of perturbed starts decays over the first ``n_steps`` steps?

    A fresh ensemble x* + δ (δ drawn as for the fit) walks ``n_steps`` steps; B_k is the
    regression of the scaled state after step k on the scaled δ. Predicted gain: of A^k
    (the fit's own noise removed for k = 1, where it enters at first order; beyond, it enters
    as ‖A‖^{2(k−1)} times that and is left in); observed: of B_k, its noise removed. Their
    uncertainties are standard deviations: the jackknife's over the fit's sub-ensembles
    (predicted) and a bootstrap's over the members (observed).

    Parameters
    ----------
    walk : callable
        ``walk(starts, n_steps) -> (members, n_steps, n)``, NaN after a fall.
    x : array_like, shape (n,)
        The fixed point x*.
    unit : array_like, shape (n,)
        The scaled units of the fit.
    fit : JacobianEstimate
        The least-squares estimate A.
    max_modulus : float
        λ_max of the fit.
    rng : numpy.random.Generator
        Draws the ensemble and the bootstrap.
    members : int
        Starts of the ensemble.
    n_steps : int, optional
        Steps K to compare.
    dither : float, optional
        Size of the dither of each start.

    Returns
    -------
    DecayCheck
        Predicted and observed gains per step.

    References
    ----------
    docs/paper-notes.md E22.
    """
    x = np.asarray(x, dtype=float)
    unit = np.asarray(unit, dtype=float)
    n = x.size
    scale = float(np.median(fit.step / unit))
    z = rng.standard_normal((members, n)) * scale
    states = walk(x + z * unit + dithered(np.zeros(n), members, rng, dither), n_steps)
    ok = np.isfinite(states).all(axis=(1, 2))
    z, w = z[ok], (states[ok] - x) / unit
    steps = np.arange(1, n_steps + 1)
    predicted = np.array(
        [rms_gain(np.linalg.matrix_power(fit.scaled, k), fit.noise_trace if k == 1 else 0.0) for k in steps]
    )
    predicted_sd = np.sqrt(
        [jackknife_variance([rms_gain(np.linalg.matrix_power(b, k)) for b in fit.replicates]) for k in steps]
    )
    observed = np.empty(n_steps)
    observed_sd = np.empty(n_steps)
    for i in range(n_steps):
        result = regress(z, w[:, i])
        observed[i] = rms_gain(result.slope, result.noise_trace)
        samples = []
        for _ in range(BOOTSTRAP):
            rows = rng.integers(0, len(z), len(z))
            replicate = regress(z[rows], w[rows, i])
            samples.append(rms_gain(replicate.slope, replicate.noise_trace))
        observed_sd[i] = np.std(samples)
    return DecayCheck(
        steps=steps,
        predicted=predicted,
        predicted_sd=predicted_sd,
        observed=observed,
        observed_sd=observed_sd,
        modulus_power=max_modulus**steps,
        members=int(ok.sum()),
        failed=int((~ok).sum()),
    )
