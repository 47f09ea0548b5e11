"""Fuzzy Suction Controller (FSC), the MISO cascade Γ and the MIMO MLFLC.

FSC (Fig. 3, Lemmas 1–2, E10). Two normalized inputs E_e, E_c on the universe [−1, 1],
each covered by N (default 7, odd) complement-type triangular fuzzy sets Ã_i, B̃_j with
equally spaced centres (Appendix B: neighbouring grades sum to one). Rule (i, j), with
labels i, j ∈ {−h, …, h}, h = (N − 1)/2, fires the singleton output U_clip(i+j): the
diagonal U_0 is the switching line E_e + E_c = 0 of Lemma 1 and the parallel diagonals
are the boundary layer. Product t-norm and centre-average defuzzification give

    u(E_e, E_c) = Σ_ij μ_i(E_e) μ_j(E_c) U_clip(i+j) / Σ_ij μ_i(E_e) μ_j(E_c),

which, because the grades of complement sets sum to one, is exactly the bilinear
interpolation of the N × N rule table; it is *not* clip(E_e + E_c) (E10). Inputs outside
the universe saturate. The output levels U_−h … U_h default to linear, U_k = k/h.

Γ (Fig. 4, Eqs. 11–13). The first layer scales input j by its normalized scaling factor
G_j and pairs neighbours into FSCs; each next layer pairs the previous outputs; an odd one
passes straight to the next layer. The last output times the de-normalized factor G_u is
the controller output, T = −G_u Γ (Eq. 16). Its switching surface is S = Σ_j G_j x_j.

MIMO (Fig. 5, Eqs. 14–15). Γ_l, l = 1 … m, share the inputs x = Y − Y_d and differ in
their scaling factors (row l of the 3 × 6 matrix from :mod:`mlflc.design`).
"""

from __future__ import annotations

import numpy as np

from ._jit import jit


def output_levels(labels=7, levels=None):
    """Singleton output levels U_−h … U_h of the FSC.

    Parameters
    ----------
    labels : int
        Number N of fuzzy sets per input (odd, ≥ 3).
    levels : sequence of float, optional
        Explicit levels (length N, non-decreasing, in [−1, 1]); ``None`` gives linear ones.

    Returns
    -------
    ndarray, shape (N,)
        The levels, U_−h first.

    Raises
    ------
    ValueError
        If ``labels`` is not an odd integer ≥ 3 or ``levels`` does not have N entries.

    References
    ----------
    Tu & Lee (2004), Fig. 3; docs/paper-notes.md E10.

    Examples
    --------
    >>> output_levels(5)
    array([-1. , -0.5,  0. ,  0.5,  1. ])
    """
    if labels < 3 or labels % 2 == 0:
        raise ValueError(f"labels must be an odd integer >= 3, got {labels}")
    if levels is None:
        return np.linspace(-1.0, 1.0, labels)
    out = np.asarray(levels, dtype=float)
    if out.shape != (labels,):
        raise ValueError(f"expected {labels} output levels, got {out.size}")
    return out


def rule_table(levels):
    """The FSC rule table of Fig. 3: entry (i, j) is U_clip(i+j).

    Parameters
    ----------
    levels : ndarray, shape (N,)
        Output levels U_−h … U_h.

    Returns
    -------
    ndarray, shape (N, N)
        Row i is the label of E_e (−h … h from index 0), column j that of E_c.

    References
    ----------
    Tu & Lee (2004), Fig. 3; docs/paper-notes.md E10.

    Examples
    --------
    The diagonal of zeros is the switching line E_e + E_c = 0 (Lemma 1):

    >>> rule_table(output_levels(5))
    array([[-1. , -1. , -1. , -0.5,  0. ],
           [-1. , -1. , -0.5,  0. ,  0.5],
           [-1. , -0.5,  0. ,  0.5,  1. ],
           [-0.5,  0. ,  0.5,  1. ,  1. ],
           [ 0. ,  0.5,  1. ,  1. ,  1. ]])
    """
    n = len(levels)
    h = (n - 1) // 2
    idx = np.clip(np.arange(n)[:, None] + np.arange(n)[None, :] - h, 0, n - 1)
    return np.asarray(levels, dtype=float)[idx]


@jit(inline=True)
def fsc_scalar(e, ec, table):
    """One FSC inference for normalized inputs e = E_e, ec = E_c (saturating at ±1).

    Only the (at most) four rules whose both premises have non-zero grade contribute, and
    their product grades sum to one, so centre-average reduces to the weighted sum below.

    Parameters
    ----------
    e : float
        E_e, the first normalized input; clipped to [−1, 1].
    ec : float
        E_c, the second normalized input; clipped to [−1, 1].
    table : ndarray, shape (N, N)
        FSC rule table (:func:`rule_table`).

    Returns
    -------
    float
        The FSC output: the bilinear interpolation of ``table`` at (E_e, E_c).

    References
    ----------
    Tu & Lee (2004), Fig. 3 and Lemma 1; docs/paper-notes.md E10.
    """
    n = table.shape[0]
    span = 0.5 * (n - 1)
    pe = (min(max(e, -1.0), 1.0) + 1.0) * span
    pc = (min(max(ec, -1.0), 1.0) + 1.0) * span
    i = min(int(pe), n - 2)
    j = min(int(pc), n - 2)
    we = pe - i
    wc = pc - j
    return (1.0 - we) * ((1.0 - wc) * table[i, j] + wc * table[i, j + 1]) + we * (
        (1.0 - wc) * table[i + 1, j] + wc * table[i + 1, j + 1]
    )


@jit
def cascade_scalar(scaled, table, work):
    """Γ of Fig. 4 on already-scaled inputs G_j x_j; ``work`` is scratch of the same size.

    Parameters
    ----------
    scaled : ndarray, shape (n,)
        The normalized inputs G_j x_j; with n odd, the last one of a layer passes on to the next.
    table : ndarray, shape (N, N)
        FSC rule table (:func:`rule_table`).
    work : ndarray, shape (n,)
        Scratch space, overwritten.

    Returns
    -------
    float
        Γ before de-normalization; 0.0 for no inputs.

    References
    ----------
    Tu & Lee (2004), Fig. 4 and Eqs. (11)–(13).
    """
    n = scaled.shape[0]
    for k in range(n):
        work[k] = scaled[k]
    while n > 1:
        m = 0
        for k in range(0, n - 1, 2):
            work[m] = fsc_scalar(work[k], work[k + 1], table)
            m += 1
        if n % 2 == 1:
            work[m] = work[n - 1]
            m += 1
        n = m
    if n == 1:
        return work[0]
    return 0.0


@jit(inline=True)
def gamma_six(x1, x2, x3, x4, x5, x6, table):
    """Γ of Fig. 4 for six scaled inputs, unrolled: three layers of FSCs.

    Layer 1 pairs (x1, x2), (x3, x4), (x5, x6); layer 2 pairs the first two outputs and
    passes the third on; layer 3 pairs what is left. Equal to :func:`cascade_scalar` on six
    inputs, without its scratch array (the kernel's controller, every control period).

    Parameters
    ----------
    x1, x2, x3, x4, x5, x6 : float
        The normalized inputs G_l,j x_j, j = 1 … 6.
    table : ndarray, shape (N, N)
        FSC rule table (:func:`rule_table`).

    Returns
    -------
    float
        Γ_l before de-normalization.

    References
    ----------
    Tu & Lee (2004), Fig. 4 and Eqs. (11)–(13).
    """
    a = fsc_scalar(x1, x2, table)
    b = fsc_scalar(x3, x4, table)
    c = fsc_scalar(x5, x6, table)
    return fsc_scalar(fsc_scalar(a, b, table), c, table)


@jit(inline=True)
def mlflc_outputs(error, scaling_factors, gains, table):
    """One update of the MIMO MLFLC of Fig. 5 for the biped's six inputs and three outputs.

    Parameters
    ----------
    error : tuple of 6 float
        x = Y − Y_d in the paper's ordering (θ1, θ̇1, θ2, θ̇2, θ3, θ̇3).
    scaling_factors : ndarray, shape (3, 6)
        Normalized scaling factors G_l,j.
    gains : ndarray, shape (3,)
        De-normalized scaling factors G_l,u (N·m).
    table : ndarray, shape (N, N)
        FSC rule table.

    Returns
    -------
    control : tuple of 3 float
        u_l = −G_l,u Γ_l(x), Eq. (16), N·m.
    surface : tuple of 3 float
        Switching-surface values S_l = Σ_j G_l,j x_j, Eq. (14).
    """
    u1, s1 = _miso_output(0, error, scaling_factors, gains, table)
    u2, s2 = _miso_output(1, error, scaling_factors, gains, table)
    u3, s3 = _miso_output(2, error, scaling_factors, gains, table)
    return (u1, u2, u3), (s1, s2, s3)


@jit(inline=True)
def _miso_output(l, error, scaling_factors, gains, table):
    """Γ_l's output −G_l,u Γ_l(x) and its switching surface S_l (Eqs. 14 and 16)."""
    x1 = scaling_factors[l, 0] * error[0]
    x2 = scaling_factors[l, 1] * error[1]
    x3 = scaling_factors[l, 2] * error[2]
    x4 = scaling_factors[l, 3] * error[3]
    x5 = scaling_factors[l, 4] * error[4]
    x6 = scaling_factors[l, 5] * error[5]
    return -gains[l] * gamma_six(x1, x2, x3, x4, x5, x6, table), x1 + x2 + x3 + x4 + x5 + x6


@jit(entry=True)
def _fsc_array(e, ec, table, out):
    for k in range(e.size):
        out[k] = fsc_scalar(e[k], ec[k], table)


@jit(entry=True)
def _cascade_array(scaled, table, out):
    work = np.empty(scaled.shape[1])
    for k in range(scaled.shape[0]):
        out[k] = cascade_scalar(scaled[k], table, work)


@jit(entry=True)
def _mlflc_array(errors, scaling_factors, gains, table, control, surface):
    for k in range(errors.shape[0]):
        e = errors[k]
        u, s = mlflc_outputs((e[0], e[1], e[2], e[3], e[4], e[5]), scaling_factors, gains, table)
        for l in range(3):
            control[k, l] = u[l]
            surface[k, l] = s[l]


def fsc(e, ec, labels=7, levels=None):
    """Fuzzy Suction Controller output for arrays of normalized inputs.

    Parameters
    ----------
    e, ec : array_like
        Normalized inputs E_e = G_1 x_1 and E_c = G_2 x_2 (Eq. 9); broadcast together.
    labels : int, optional
        Fuzzy sets per input (odd, default 7).
    levels : sequence of float, optional
        Output levels U_−h … U_h (default linear).

    Returns
    -------
    ndarray
        Normalized FSC output in [min(levels), max(levels)], shaped like the broadcast inputs.

    References
    ----------
    Tu & Lee (2004), Fig. 3 and Lemma 1; docs/paper-notes.md E10.

    Examples
    --------
    In label units (E × 3 for seven sets) the output is E_e + E_c while that sum is at most 2;
    between 2 and 4 it is not clip(E_e + E_c) (E10); past the universe it saturates:

    >>> import numpy as np
    >>> np.round(fsc([0.2, 0.5, 1.5], [0.1, 0.5, 0.0]), 4)
    array([0.3   , 0.9167, 1.    ])
    """
    e_b, ec_b = np.broadcast_arrays(np.asarray(e, dtype=float), np.asarray(ec, dtype=float))
    out = np.empty(e_b.size)
    table = rule_table(output_levels(labels, levels))
    _fsc_array(np.ascontiguousarray(e_b).ravel(), np.ascontiguousarray(ec_b).ravel(), table, out)
    return out.reshape(e_b.shape)


def cascade(scaled_inputs, labels=7, levels=None):
    """The MISO cascade Γ (Fig. 4) over the last axis of already-scaled inputs G_j x_j.

    Parameters
    ----------
    scaled_inputs : array_like, shape (..., n)
        Normalized inputs, n ≥ 1 (odd n allowed: the odd one passes to the next layer).
    labels, levels
        As for :func:`fsc`.

    Returns
    -------
    ndarray, shape (...)
        Γ before de-normalization (multiply by −G_u for the torque, Eq. 16).

    References
    ----------
    Tu & Lee (2004), Fig. 4 and Eqs. (11)–(13).

    Examples
    --------
    Six inputs of 0.1: layer 1 gives three 0.2, layer 2 gives 0.4 and passes 0.2 on, layer 3
    gives 0.6 (all within the linear part of the FSC):

    >>> cascade([[0.1, 0.1, 0.1, 0.1, 0.1, 0.1]]).round(4)
    array([0.6])
    """
    arr = np.asarray(scaled_inputs, dtype=float)
    flat = np.ascontiguousarray(arr.reshape(-1, arr.shape[-1]))
    out = np.empty(flat.shape[0])
    _cascade_array(flat, rule_table(output_levels(labels, levels)), out)
    return out.reshape(arr.shape[:-1])


def mlflc(errors, scaling_factors, gains, labels=7, levels=None):
    """The MIMO MLFLC (Fig. 5) of the biped on arrays of errors.

    Parameters
    ----------
    errors : array_like, shape (..., 6)
        x = Y − Y_d in the paper's ordering [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3] (rad, rad/s).
    scaling_factors : array_like, shape (3, 6)
        Normalized scaling factors (:func:`mlflc.design.scaling_factors`).
    gains : array_like, shape (3,)
        De-normalized scaling factors G_u, N·m.
    labels, levels
        As for :func:`fsc`.

    Returns
    -------
    control, surface : ndarray, shape (..., 3)
        u_l = −G_l,u Γ_l(x) (N·m) and S_l = Σ_j G_l,j x_j.

    References
    ----------
    Tu & Lee (2004), Fig. 5 and Eqs. (14)–(16).
    """
    x = np.asarray(errors, dtype=float)
    flat = np.ascontiguousarray(x.reshape(-1, 6))
    control = np.empty((flat.shape[0], 3))
    surface = np.empty((flat.shape[0], 3))
    _mlflc_array(
        flat,
        np.ascontiguousarray(scaling_factors, dtype=float),
        np.ascontiguousarray(gains, dtype=float),
        rule_table(output_levels(labels, levels)),
        control,
        surface,
    )
    return control.reshape((*x.shape[:-1], 3)), surface.reshape((*x.shape[:-1], 3))
