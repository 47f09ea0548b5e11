"""Estimators of a step-to-step (Poincaré) map: roughness, fixed point, Jacobian two ways, multipliers.

Every function takes the map as ``step(X) -> Y`` on a batch of states (one per row; a row of
NaN where the map failed, e.g. the walk fell), so the same code runs on the biped's kernel
(:mod:`mlflc.stability.gait_map`) and on synthetic maps with known answers (the tests).

The map may be *rough*: the closed loop of this project is chaotic at the scale of rounding
(E14), so that a 1e-9 change of the start moves the next post-exchange state by as much as
the walk's own step-to-step scatter. Such a map is treated as a random map
``x_{k+1} = m(x_k) + w_k``: its Jacobian is that of the mean map ``m``, estimated by
averaging over independent realizations of ``w``, which a tiny dither (:data:`DITHER`) of
each start draws. The unit of every perturbation is then the map's *roughness* ρ (the
spread of ``P(x + dither)`` per component), so that the estimators work in units of the
scatter they must average out; a smooth map gets small steps and plain Newton instead
(:func:`probe` decides). See ``docs/paper-notes.md`` E22.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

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
#: Default finite-difference step and least-squares perturbation size, in units of ρ. The
#: response to a perturbation of one ρ is smaller than the scatter (the multipliers are
#: small), so both estimates average, their error falling as 1/(scale·√runs). The walk's mean
#: map is not smooth on the scale of ρ: secants along single components at ±1ρ and ±2ρ depend
#: on its fine structure near x* (Fig. 9's largest multiplier is 1.1 at ±1ρ, 0.18 at ±2ρ),
#: at ±4ρ they are steady and agree with the fit for both paper designs. The fit uses 2ρ:
#: there its residual stays near the scatter and its prediction of the decay over three
#: steps holds; at 4ρ Fig. 9's residual grows up to tenfold and the prediction fails for
#: Fig. 7 (README, "Gait stability").
FD_SCALE = 4.0
FIT_SCALE = 2.0
#: Dithered evaluations that measure the roughness.
PROBES = 64
#: Chains, dropped and kept steps of the mean-of-settled-steps fixed point.
CHAINS = 8
SETTLE_STEPS = 5
KEPT_STEPS = 25
#: Newton on P(x) − x (smooth maps): tolerance on |P(x) − x| / (1 + |x|), iterations.
NEWTON_TOLERANCE = 1e-11
NEWTON_ITERATIONS = 20
#: Bootstrap resamples and the level of the reported intervals.
BOOTSTRAP = 200
CONFIDENCE = 0.95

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
    """

    x: np.ndarray
    method: str
    reason: str
    standard_error: np.ndarray
    samples: int
    settled_spread: np.ndarray


@dataclass
class JacobianEstimate:
    """One estimate of the step-to-step Jacobian (row: output component, column: input).

    Attributes
    ----------
    matrix : ndarray (n, n)
        In the map's units (∂x_{k+1,i} / ∂x_{k,j}).
    scaled : ndarray (n, n)
        In units of ``unit`` on both sides: D⁻¹ J D with D = diag(unit).
    bootstrap : ndarray (B, n, n)
        Scaled bootstrap replicates.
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
        Sum of the variances of the scaled matrix's entries (the regression's own noise).
    """

    matrix: np.ndarray
    scaled: np.ndarray
    bootstrap: np.ndarray
    runs: int
    failed: int
    step: np.ndarray
    residual: np.ndarray
    explained: float = float("nan")
    intercept: np.ndarray = field(default_factory=lambda: np.zeros(0))
    noise_trace: float = 0.0


@dataclass
class Multipliers:
    """Eigenvalues of a Jacobian estimate, with a bootstrap interval of the largest modulus.

    Attributes
    ----------
    values : ndarray (n,) complex
        The multipliers on the section, by decreasing modulus; the section-normal one (if a
        normal was given) last.
    max_modulus : float
        Largest modulus on the section.
    interval : tuple of float
        :data:`CONFIDENCE` percentile interval of ``max_modulus`` over the bootstrap.
    section_normal : complex or None
        The multiplier whose left eigenvector is the section's normal (structurally ~0).
    largest_gain : float
        Largest singular value of the scaled Jacobian: the worst one-step amplification, in
        units of the scatter.
    """

    values: np.ndarray
    max_modulus: float
    interval: tuple[float, float]
    section_normal: complex | None
    largest_gain: float


@dataclass
class DecayCheck:
    """Predicted against observed decay of an ensemble of perturbed starts over the first steps.

    For k = 1 … K: the RMS gain ‖M‖_F/√n (scaled units) of the k-step response, predicted
    M = A^k from the fit, observed M = B_k, the regression of the state after k steps of the
    walk on the start's offset; both without the regression's own noise (see
    :func:`rms_gain`). ``modulus_power`` is λ_max^k.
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


def dithered(x: np.ndarray, count: int, rng, size: float) -> np.ndarray:
    """``count`` copies of x, each moved by up to ±size in every component (none for size 0)."""
    x = np.asarray(x, dtype=float)
    return x + (rng.uniform(-size, size, (count, x.size)) if size else np.zeros((count, x.size)))


def probe(step: StepMap, x, rng, probes: int = PROBES) -> Roughness:
    """The map's answer to :data:`DITHER`-sized changes of x: its roughness (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    y = step(dithered(x, probes, rng, DITHER))
    ok = np.isfinite(y).all(axis=1)
    if ok.sum() < 2:
        raise MapFailure("the map fails from this state: nothing to measure")
    spread = y[ok].std(axis=0)
    return Roughness(spread, y[ok].mean(axis=0) - x, bool(np.all(spread <= SMOOTH_LIMIT * (1 + np.abs(x)))))


def smooth_unit(x) -> np.ndarray:
    """The perturbation unit of a smooth map at x: :data:`SMOOTH_STEP`·(1 + |x|)."""
    return SMOOTH_STEP * (1 + np.abs(np.asarray(x, dtype=float)))


def newton(step: StepMap, x0, iterations: int = NEWTON_ITERATIONS, tolerance: float = NEWTON_TOLERANCE):
    """Newton on P(x) − x with a central-difference Jacobian; returns (x, iterations, converged)."""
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
    """States after each of ``n_steps`` steps from every start: (members, n_steps, n)."""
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
    independent; the steps within one need not be).

    Parameters
    ----------
    step : callable
        The map on a batch of states.
    x0 : array_like (n,)
        Where the chains start (for the walk: the experiment's own start).
    rng : numpy.random.Generator
    walk : callable, optional
        ``walk(starts, n_steps) -> (members, n_steps, n)`` (for the biped: continuous walks,
        so that x* and the settled spread are those of the walk itself); default
        :func:`iterate` on ``step``.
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
            return FixedPoint(x, "newton", reason, zeros, iterations, zeros)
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
    )


def scale_matrix(matrix: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """D⁻¹ J D with D = diag(unit): the Jacobian in units of ``unit`` on both sides."""
    return matrix * unit[None, :] / unit[:, None]


def unscale_matrix(scaled: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """The inverse of :func:`scale_matrix`."""
    return scaled * unit[:, None] / unit[None, :]


def fd_jacobian(
    step: StepMap, x, unit, rng, scale: float = FD_SCALE, repeats: int = 1, dither: float = DITHER
) -> JacobianEstimate:
    """Central differences around x with step h = ``scale``·``unit``, averaged over ``repeats`` dithered pairs.

    Column j is the mean over pairs r of (P(x + h_j e_j + η_r) − P(x − h_j e_j + η'_r)) / (2 h_j);
    with a rough map each pair is an independent draw of its scatter, and the mean's error falls
    as ρ / (h √(2·repeats)). The bootstrap resamples the pairs of each column.
    """
    x = np.asarray(x, dtype=float)
    unit = np.asarray(unit, dtype=float)
    n = x.size
    h = scale * unit
    plus = np.repeat(x + np.diag(h), repeats, axis=0)
    minus = np.repeat(x - np.diag(h), repeats, axis=0)
    starts = np.concatenate([plus, minus])
    starts += dithered(np.zeros(n), starts.shape[0], rng, dither)
    y = step(starts)
    quotients = ((y[: n * repeats] - y[n * repeats :]) / (2 * np.repeat(h, repeats)[:, None])).reshape(n, repeats, n)
    ok = np.isfinite(quotients).all(axis=2)
    if not ok.any(axis=1).all():
        raise MapFailure("finite differences: every perturbed start of some component failed (fell)")
    scaled_quotients = quotients * unit[:, None, None] / unit[None, None, :]  # [column j, pair, row i]
    columns = [scaled_quotients[j, ok[j]] for j in range(n)]
    scaled = np.stack([c.mean(axis=0) for c in columns], axis=1)
    replicates = np.empty((BOOTSTRAP, n, n))
    for b in range(BOOTSTRAP):
        for j, c in enumerate(columns):
            replicates[b, :, j] = c[rng.integers(0, len(c), len(c))].mean(axis=0)
    spread = (
        np.sqrt(np.mean([np.mean((c - c.mean(axis=0)) ** 2, axis=0) for c in columns], axis=0)) * scale * np.sqrt(2)
    )
    noise = sum(float(np.sum(c.var(axis=0, ddof=1) / len(c))) if len(c) > 1 else 0.0 for c in columns)
    return JacobianEstimate(
        matrix=unscale_matrix(scaled, unit),
        scaled=scaled,
        bootstrap=replicates,
        runs=int(2 * ok.sum()),
        failed=int(2 * (~ok).sum()),
        step=h,
        residual=spread,
        noise_trace=noise,
    )


@dataclass
class Regression:
    """W ≈ Z Aᵀ + c over rows, Z and W scaled (see :func:`regress`)."""

    slope: np.ndarray
    intercept: np.ndarray
    residual: np.ndarray
    explained: float
    noise_trace: float


def regress(z: np.ndarray, w: np.ndarray) -> Regression:
    """Least squares w ≈ A z + c (one row per member): A, c, RMS residual per output, R², Σ var(A entries)."""
    m, n = z.shape
    design = np.hstack([z, np.ones((m, 1))])
    # Normal equations: the design (Gaussian offsets of a few units and a constant) is well
    # conditioned, and the bootstrap solves this many times.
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


def fit_jacobian(
    step: StepMap, x, unit, rng, scale: float = FIT_SCALE, members: int = 400, dither: float = DITHER
) -> JacobianEstimate:
    """Least squares x_{k+1} − x* ≈ A (x_k − x*) + c over ``members`` starts x* + δ, δ ~ N(0, (scale·unit)²).

    The regression runs in units of ``unit`` (both sides), with a constant term c that absorbs
    any error of x*; the bootstrap resamples members. The inputs are the exact starts, so the
    map's scatter biases nothing (it is noise on the outputs only).
    """
    x = np.asarray(x, dtype=float)
    unit = np.asarray(unit, dtype=float)
    n = x.size
    z = rng.standard_normal((members, n)) * scale
    starts = x + z * unit + dithered(np.zeros(n), members, rng, dither)
    y = step(starts)
    ok = np.isfinite(y).all(axis=1)
    if ok.sum() < 2 * (n + 1):
        raise MapFailure(f"least squares: only {int(ok.sum())} of {members} perturbed starts walked a step")
    z, w = z[ok], (y[ok] - x) / unit
    fit = regress(z, w)
    replicates = np.empty((BOOTSTRAP, n, n))
    for b in range(BOOTSTRAP):
        rows = rng.integers(0, len(z), len(z))
        replicates[b] = regress(z[rows], w[rows]).slope
    return JacobianEstimate(
        matrix=unscale_matrix(fit.slope, unit),
        scaled=fit.slope,
        bootstrap=replicates,
        runs=int(ok.sum()),
        failed=int((~ok).sum()),
        step=scale * unit,
        residual=fit.residual,
        explained=fit.explained,
        intercept=fit.intercept,
        noise_trace=fit.noise_trace,
    )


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
    """The multipliers of an estimate, the largest modulus on the section and its bootstrap interval.

    ``normal`` is the gradient of the section's defining function at x* (map units); it is
    carried into the scaled coordinates (a covector: times ``unit``). Its multiplier is left
    out of the largest modulus: perturbations off the section return onto it in one step.
    """
    scaled_normal = None if normal is None else np.asarray(normal, dtype=float) * np.asarray(unit, dtype=float)
    values, normal_value = _section_eigenvalues(estimate.scaled, scaled_normal)
    count = values.size - (0 if normal is None else 1)
    samples = [np.max(np.abs(_section_eigenvalues(b, scaled_normal)[0][:count])) for b in estimate.bootstrap]
    tail = (1 - CONFIDENCE) / 2 * 100
    low, high = np.percentile(samples, [tail, 100 - tail])
    return Multipliers(
        values=values,
        max_modulus=float(np.max(np.abs(values[:count]))),
        interval=(float(low), float(high)),
        section_normal=normal_value,
        largest_gain=float(np.linalg.svd(estimate.scaled, compute_uv=False)[0]),
    )


def eigenvalue_spread(a: Multipliers, b: Multipliers, count: int) -> float:
    """Largest distance between the first ``count`` multipliers of two estimates, paired so that
    the distances sum to the least (every pairing is tried: at most 6! = 720 of them)."""
    distance = np.abs(a.values[:count, None] - b.values[None, :count])
    rows = np.arange(count)
    best = min(itertools.permutations(range(count)), key=lambda cols: float(distance[rows, list(cols)].sum()))
    return float(distance[rows, list(best)].max())


def rms_gain(matrix: np.ndarray, noise_trace: float = 0.0) -> float:
    """‖M‖_F / √n without an estimate's own noise: √(max(0, ‖M̂‖_F² − Σ var(M̂ entries)) / n)."""
    return float(np.sqrt(max(0.0, float(np.sum(matrix**2)) - noise_trace) / matrix.shape[1]))


def decay_check(
    walk, x, unit, fit: JacobianEstimate, max_modulus: float, rng, members: int, n_steps: int = 3, dither=DITHER
) -> DecayCheck:
    """Does the fit predict how an ensemble of perturbed starts decays over the first ``n_steps`` steps?

    A fresh ensemble x* + δ (δ drawn as for the fit) walks ``n_steps`` steps; B_k is the
    regression of the scaled state after step k on the scaled δ. Predicted gain: of A^k
    (the fit's own noise removed for k = 1, where it enters at first order; beyond, it enters
    as ‖A‖^{2(k−1)} times that and is left in); observed: of B_k, its noise removed. Their
    uncertainties are bootstrap standard deviations (fit replicates; resampled members).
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
    predicted_sd = np.array([np.std([rms_gain(np.linalg.matrix_power(b, k)) for b in fit.bootstrap]) for k in steps])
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
