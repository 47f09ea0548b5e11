"""Lemma 3 of Tu & Lee (2004), Section IV, evaluated along a run (E18).

The closed loop of Eq. (18) is Ẏ = F(Y) + G(Y) T, with the MLFLC's switching manifold
S = C0ᵀ x, x = Y − Y_d (Eq. 15), and the controller of Eq. (17) at its saturated output
T_l = −G_l,u sgn(S_l). Lemma 3 states that the system is asymptotically stable if

    G_l,u > ‖F_l‖ / g_ℓ,    l = 1 … m,                                    (Eq. 20)

with g_ℓ = λ_min(C0ᵀ G(Y)) (Eq. 19, read as the smallest eigenvalue of the symmetric part, the
bound of the quadratic form) and F_l the l-th element of C0ᵀ F. The printed proof writes Ṡ =
C0ᵀ(F + G T), which drops the reference's own motion: Ṡ = C0ᵀ(Ẏ − Ẏ_d) = C0ᵀ(F − Ẏ_d) + C0ᵀ G T.
Here F_l is the l-th element of C0ᵀ(F − Ẏ_d), the drift the controller must overcome.

What "G" is depends on the actuation (E5): with ``decoupled`` actuation the controller's output
u is the generalized force, so G's rate rows are M⁻¹; with the printed ``paper`` actuation the
output T enters through B, so they are M⁻¹B. F's rate rows are the accelerations without any
input, M⁻¹(−h); its angle rows are the rates.

:func:`lemma3_terms` returns, at one state, g_ℓ, |F_l|, the gain each surface needs,
|F_l|/g_ℓ (infinite where g_ℓ ≤ 0: no gain satisfies the condition), and the margin
G_l,u − |F_l|/g_ℓ. The kernel evaluates it at every control update and accumulates the
fraction of updates where the condition holds, the smallest margin, a histogram of the needed
gain (for its percentiles, :data:`GAIN_BINS` log-spaced bins) and the fraction of updates each
Γ_l spends unsaturated, inside its boundary layer.
"""

from __future__ import annotations

import bisect
import itertools
import math

import numpy as np

from . import gait, model
from ._jit import jit
from .elementary import acos, cos, log10
from .schema import Slots

#: The Lemma 3 quantities of one control update, as the kernel holds them between updates and
#: stores them: g_ℓ, then per surface |F_l|, the gain it needs, the margin, and 1 inside the layer.
LEMMA = Slots(g_lower=1, drift=3, needed=3, margin=3, inside=3)
L_G_LOWER, L_DRIFT, L_NEEDED, L_MARGIN, L_INSIDE = LEMMA.offsets()

#: Histogram of the needed gain: this many log-spaced bins from 10^GAIN_LOG_LOW to
#: 10^GAIN_LOG_HIGH N·m, plus one below (index 0) and one above (index GAIN_BINS + 1, also
#: for infinite gains): a resolution of 10^(10/2048), about 1.1 %.
GAIN_BINS = 2048
GAIN_LOG_LOW = -2.0
GAIN_LOG_HIGH = 8.0


@jit(inline=True)
def smallest_symmetric_eigenvalue(a00, a01, a02, a11, a12, a22):
    """Smallest eigenvalue of the symmetric 3 × 3 matrix [[a00, a01, a02], [·, a11, a12], [·, ·, a22]].

    The trigonometric solution of the characteristic cubic (all three roots are real), with
    :mod:`mlflc.elementary`'s arccos and cos, whose rounding is the same on every CPU (E23).

    Parameters
    ----------
    a00, a01, a02, a11, a12, a22 : float
        The entries on and above the diagonal.

    Returns
    -------
    float
        The smallest eigenvalue (the diagonal's minimum for a diagonal matrix).

    References
    ----------
    docs/paper-notes.md E18 (g_ℓ is that of the symmetric part of C0ᵀG).
    """
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    if p1 == 0.0:
        return min(a00, a11, a22)
    p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    b00, b11, b22 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p
    b01, b02, b12 = a01 / p, a02 / p, a12 / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    r = min(1.0, max(-1.0, r))
    return q + 2.0 * p * cos(acos(r) / 3.0 + 2.0 * np.pi / 3.0)


@jit(entry=True, inline=True)
def lemma3_terms(y, sincos, tau, plan, scaling, gains, dynamics, decoupled):
    """Lemma 3's quantities at one state (see the module docstring).

    Parameters
    ----------
    y : tuple of 6 float
        (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3), rad and rad/s.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of y's angles.
    tau : float
        Time into the step, s (for Ẏ_d).
    plan : tuple
        The step's reference plan (:func:`mlflc.gait.step_plan`).
    scaling : ndarray, shape (3, 6)
        C0ᵀ: the normalized scaling factors, over x = [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3].
    gains : ndarray, shape (3,)
        G_l,u, N·m.
    dynamics : tuple
        :func:`mlflc.model.dynamics_constants`.
    decoupled : bool
        The actuation (E5).

    Returns
    -------
    g_lower : float
        λ_min of the symmetric part of C0ᵀG.
    drift : tuple of 3 float
        |F_l|, the surfaces' drift (1/s).
    needed : tuple of 3 float
        |F_l| / g_ℓ, N·m (inf where g_ℓ ≤ 0).
    margin : tuple of 3 float
        G_l,u − |F_l| / g_ℓ, N·m.
    """
    w1, w2, w3 = y[3], y[4], y[5]
    free = model.accelerations_sincos(sincos, w1, w2, w3, 0.0, 0.0, 0.0, dynamics)
    # Columns of G's rate rows: the accelerations one unit of each input adds (the dynamics are
    # affine in the generalized force). Decoupled: input l is the force on link l; paper: T
    # enters through the columns of B (E1).
    if decoupled:
        c0 = model.accelerations_sincos(sincos, w1, w2, w3, 1.0, 0.0, 0.0, dynamics)
        c1 = model.accelerations_sincos(sincos, w1, w2, w3, 0.0, 1.0, 0.0, dynamics)
        c2 = model.accelerations_sincos(sincos, w1, w2, w3, 0.0, 0.0, 1.0, dynamics)
    else:
        c0 = model.accelerations_sincos(sincos, w1, w2, w3, 1.0, 0.0, 0.0, dynamics)
        c1 = model.accelerations_sincos(sincos, w1, w2, w3, -1.0, 1.0, 0.0, dynamics)
        c2 = model.accelerations_sincos(sincos, w1, w2, w3, 0.0, 1.0, -1.0, dynamics)
    g = (
        (c0[0] - free[0], c1[0] - free[0], c2[0] - free[0]),
        (c0[1] - free[1], c1[1] - free[1], c2[1] - free[1]),
        (c0[2] - free[2], c1[2] - free[2], c2[2] - free[2]),
    )
    yref = gait.reference_state(tau, plan)
    accel_ref = gait.reference_acceleration(tau, plan)
    # F − Ẏ_d in the paper's ordering of Y.
    v = (
        w1 - yref[1],
        free[0] - accel_ref[0],
        w2 - yref[3],
        free[1] - accel_ref[1],
        w3 - yref[5],
        free[2] - accel_ref[2],
    )
    f1, a1 = _surface_terms(scaling, 0, v, g)
    f2, a2 = _surface_terms(scaling, 1, v, g)
    f3, a3 = _surface_terms(scaling, 2, v, g)
    g_lower = smallest_symmetric_eigenvalue(
        a1[0], 0.5 * (a1[1] + a2[0]), 0.5 * (a1[2] + a3[0]), a2[1], 0.5 * (a2[2] + a3[1]), a3[2]
    )
    drift = (abs(f1), abs(f2), abs(f3))
    if g_lower > 0.0:
        needed = (drift[0] / g_lower, drift[1] / g_lower, drift[2] / g_lower)
    else:
        needed = (np.inf, np.inf, np.inf)
    return g_lower, drift, needed, (gains[0] - needed[0], gains[1] - needed[1], gains[2] - needed[2])


@jit(inline=True)
def _surface_terms(scaling, l, v, g):
    """F_l = (C0ᵀ v)_l and row l of C0ᵀG (only G's rate rows 1, 3, 5 are non-zero)."""
    f = 0.0
    for j in range(6):
        f += scaling[l, j] * v[j]
    r1, r2, r3 = scaling[l, 1], scaling[l, 3], scaling[l, 5]
    return f, (
        r1 * g[0][0] + r2 * g[1][0] + r3 * g[2][0],
        r1 * g[0][1] + r2 * g[1][1] + r3 * g[2][1],
        r1 * g[0][2] + r2 * g[1][2] + r3 * g[2][2],
    )


@jit(inline=True)
def gain_bin(needed):
    """Histogram bin of a needed gain (N·m): 0 below the range, GAIN_BINS + 1 above it or infinite.

    Parameters
    ----------
    needed : float
        The gain |F_l|/g_ℓ Lemma 3 needs at one update, N·m (NaN falls in bin 0).

    Returns
    -------
    int
        The bin: 1 … GAIN_BINS over the log-spaced range from 10^GAIN_LOG_LOW to
        10^GAIN_LOG_HIGH N·m.
    """
    if not needed > 10.0**GAIN_LOG_LOW:
        return 0
    if not needed < 10.0**GAIN_LOG_HIGH:
        return GAIN_BINS + 1
    return 1 + min(GAIN_BINS - 1, int((log10(needed) - GAIN_LOG_LOW) * GAIN_BINS / (GAIN_LOG_HIGH - GAIN_LOG_LOW)))


#: Bins per block of :func:`gain_percentiles`' search: the largest divisor of the bin count up to 64.
_BLOCK = max(size for size in range(1, 65) if (GAIN_BINS + 2) % size == 0)


def gain_percentiles(histograms: np.ndarray, fraction: float) -> np.ndarray:
    """The needed gain below which ``fraction`` of the updates lie, per histogram of :func:`gain_bin`.

    The geometric centre of the bin of the update at rank ⌈fraction·N⌉ of the N updates sorted
    (the first, for a fraction of 0): the first bin where the cumulative count reaches
    fraction·N and one update at least (inf when that is the overflow bin, NaN for an empty
    histogram).

    Parameters
    ----------
    histograms : ndarray, shape (m, GAIN_BINS + 2)
        Counts per bin of :func:`gain_bin`, one row per surface.
    fraction : float
        The quantile, in [0, 1] (0.95 for ``lemma3_needed_gain_p95``).

    Returns
    -------
    ndarray, shape (m,)
        The gains, N·m: 10^GAIN_LOG_LOW where the quantile falls in the underflow bin.

    References
    ----------
    docs/paper-notes.md E18.

    Examples
    --------
    >>> counts = np.zeros((2, GAIN_BINS + 2))
    >>> counts[0, 1 + GAIN_BINS // 2] = 10  # every update needed about 10^3 N·m
    >>> gain_percentiles(counts, 0.95).round(1)
    array([1005.6,    nan])
    """
    width = (GAIN_LOG_HIGH - GAIN_LOG_LOW) / GAIN_BINS
    # The first bin whose cumulative count reaches the fraction, found block by block: a running
    # sum over thousands of bins costs more than the rest together (counts are whole: exact sums).
    block_sums = histograms.reshape(len(histograms), -1, _BLOCK).sum(axis=2).tolist()
    out = np.empty(len(histograms))
    for row, sums in enumerate(block_sums):
        block_cumulative = list(itertools.accumulate(sums))
        total = block_cumulative[-1]
        target = max(fraction * total, 1.0)
        block = bisect.bisect_left(block_cumulative, target)
        counts = histograms[row, block * _BLOCK : (block + 1) * _BLOCK].tolist()
        within = list(itertools.accumulate(counts, initial=block_cumulative[block - 1] if block else 0.0))
        k = block * _BLOCK + bisect.bisect_left(within, target, lo=1) - 1
        if total == 0:
            out[row] = math.nan
        elif k == 0:
            out[row] = 10.0**GAIN_LOG_LOW
        elif k >= GAIN_BINS + 1:
            out[row] = math.inf
        else:
            out[row] = 10.0 ** (GAIN_LOG_LOW + (k - 0.5) * width)
    return out
