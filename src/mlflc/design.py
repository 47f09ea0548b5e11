"""Normalized scaling factors from pole assignment, Tu & Lee (2004) Sections V–VI.

The n − 1 poles of the switching surface give the characteristic function
Π (ϑ − p_i) = a0 ϑ^(n−1) + a1 ϑ^(n−2) + … + a_(n−1), a0 = 1 (Eq. 26; Eq. 27's (−1)^k
contradicts Eq. 26, and the paper's numbers are plainly ``numpy.poly(poles)``, E4). Divided
by the normalization (62.8 in the paper, Eq. 30), the coefficients become the normalized
scaling factors by the paper's assignment pattern (E4): surface l puts the two largest
coefficients on its own joint's error and rate,

    S1 = [a5, a4, a3, a2, a1, a0],  S2 = [a1, a0, a5, a4, a3, a2],  S3 = [a3, a2, a1, a0, a5, a4],

i.e. row l is the reversed coefficient vector rolled by 2l, over [x1, ẋ1, x2, ẋ2, x3, ẋ3].
The listed right-half-plane poles are not closed-loop poles (the surface mixes all joints);
:func:`rhp_poles` reports them.

This module also holds the one definition of how poles are read, written and paired.

References
----------
K.-Y. Tu and T.-T. Lee, J. Chinese Inst. Eng. 27(1):55–68, 2004, Eqs. (26)–(31).
"""

from __future__ import annotations

import functools

import numpy as np

from .paper import DESIGNS as PAPER_DESIGNS
from .paper import NORMALIZATION as PAPER_NORMALIZATION

__all__ = [
    "PAPER_DESIGNS",
    "PAPER_NORMALIZATION",
    "characteristic_polynomial",
    "check_conjugate_pairs",
    "conjugate_layout",
    "format_pole",
    "format_poles",
    "parse_pole",
    "parse_poles",
    "pole_text",
    "rhp_poles",
    "scaling_factors",
]

#: Relative tolerance of "real" and of "conjugate" (scaled by max(1, |p|)).
CONJUGATE_TOLERANCE = 1e-9


def characteristic_polynomial(poles):
    """Real coefficients [a0 = 1, a1, …] of Π (ϑ − p_i), highest power first (Eq. 26, E4).

    Parameters
    ----------
    poles : sequence of complex
        Poles of the switching surface; complex ones in conjugate pairs.

    Returns
    -------
    ndarray, shape (len(poles) + 1,)
        The coefficients, a0 = 1 first; the imaginary parts, zero up to rounding for conjugate
        pairs, are dropped.

    Raises
    ------
    ValueError
        If complex poles do not come in conjugate pairs.

    References
    ----------
    Tu & Lee (2004), Eqs. (26)–(27); docs/paper-notes.md E4 (the coefficients are those of
    ``numpy.poly(poles)``, without Eq. 27's (−1)^k).

    Examples
    --------
    The poles of the paper's first design give the coefficients of Eq. (30), unrounded (E4):

    >>> [round(float(a), 3) for a in characteristic_polynomial([-0.2, -5+5j, -5-5j, 4.8+5j, 4.8-5j])]
    [1.0, 0.6, 2.12, 0.808, 2402.08, 480.4]
    """
    p = np.asarray(poles, dtype=complex)
    check_conjugate_pairs(p)
    # numpy.poly's convolution in Python's complex arithmetic: numpy.poly sums with BLAS, whose
    # rounding differs between CPUs (E23).
    coefficients = [1.0 + 0.0j]
    for pole in p.tolist():
        coefficients = [a - pole * b for a, b in zip([*coefficients, 0.0j], [0.0j, *coefficients])]
    return np.array([c.real for c in coefficients])


def conjugate_layout(poles, tol=CONJUGATE_TOLERANCE):
    """Which poles are real and which form conjugate pairs.

    Parameters
    ----------
    poles : sequence of complex
        The poles, in any order.
    tol : float, optional
        A pole is real when |Im p| ≤ tol·max(1, |p|); two poles are conjugate when they
        differ from each other's conjugate by at most that much.

    Returns
    -------
    reals : list of int
        Indices of the real poles, in order of appearance.
    pairs : list of (int, int)
        Per conjugate pair, in order of first appearance: the index of the member with the
        positive imaginary part, then its conjugate's.

    Raises
    ------
    ValueError
        A complex pole without its conjugate.

    Examples
    --------
    >>> conjugate_layout([-0.2, -5-5j, -5+5j, 3])
    ([0, 3], [(2, 1)])
    """
    reals, pairs = _layout(tuple(complex(z) for z in poles), tol)
    return list(reals), list(pairs)


# A sweep's design is checked when it is set, validated and placed: three times the same poles.
@functools.lru_cache(maxsize=256)
def _layout(p: tuple, tol: float) -> tuple:
    scale = [tol * max(1.0, abs(z)) for z in p]
    is_real = [abs(z.imag) <= s for z, s in zip(p, scale)]
    reals, pairs, used = [], [], set()
    for i, z in enumerate(p):
        if i in used:
            continue
        if is_real[i]:
            reals.append(i)
            continue
        mate = next(
            (
                j
                for j in range(i + 1, len(p))
                if j not in used and not is_real[j] and abs(p[j] - z.conjugate()) <= scale[i]
            ),
            None,
        )
        if mate is None:
            raise ValueError(f"complex pole {format_pole(z)} has no conjugate {format_pole(z.conjugate())}")
        used.add(mate)
        pairs.append((i, mate) if z.imag > 0 else (mate, i))
    return tuple(reals), tuple(pairs)


def check_conjugate_pairs(poles, tol=CONJUGATE_TOLERANCE):
    """Raise ``ValueError`` unless every complex pole has its conjugate in the list.

    Parameters
    ----------
    poles : sequence of complex
        The poles to check.
    tol : float, optional
        Relative tolerance of "real" and of "conjugate", as in :func:`conjugate_layout`.

    Raises
    ------
    ValueError
        A complex pole without its conjugate.
    """
    conjugate_layout(poles, tol)


def scaling_factors(poles, normalization=PAPER_NORMALIZATION, outputs=3):
    """Normalized scaling factors G_l,j of the MLFLC from its poles (Section VI, E4).

    Parameters
    ----------
    poles : sequence of complex
        The 2·outputs − 1 poles of the switching surface.
    normalization : float, optional
        Divisor of the characteristic coefficients (the paper's 62.8).
    outputs : int, optional
        Number of MISO controllers Γ_l (3 for the biped: one per link).

    Returns
    -------
    ndarray, shape (outputs, 2·outputs)
        Row l multiplies [x1, ẋ1, x2, ẋ2, x3, ẋ3] in Γ_l.

    Raises
    ------
    ValueError
        If the normalization is zero, the number of poles is not 2·outputs − 1, or a complex
        pole lacks its conjugate.

    References
    ----------
    Tu & Lee (2004), Eqs. (28)–(31); docs/paper-notes.md E4 (assignment pattern) and E11.

    Examples
    --------
    >>> s = scaling_factors([-0.2, -5+5j, -5-5j, 4.8+5j, 4.8-5j])
    >>> round(float(s[0, 0] * 62.8), 1), round(float(s[0, 1] * 62.8), 2)
    (480.4, 2402.08)
    """
    if normalization == 0:
        raise ValueError("normalization must be non-zero")
    coeff = characteristic_polynomial(poles)
    if coeff.size != 2 * outputs:
        raise ValueError(f"{2 * outputs - 1} poles are needed for {outputs} outputs, got {coeff.size - 1}")
    reversed_coeff = coeff[::-1] / normalization
    # Row l is the coefficients rotated by 2l places (numpy.roll's layout, in one gather).
    n = reversed_coeff.size
    return reversed_coeff[(np.arange(n) - 2 * np.arange(outputs)[:, None]) % n]


def rhp_poles(poles):
    """Poles with a positive real part (listed in the paper's designs; E4).

    Parameters
    ----------
    poles : sequence of complex
        The poles of a design.

    Returns
    -------
    list of complex
        The poles with Re p > 0, in their order in ``poles``.

    Examples
    --------
    >>> rhp_poles([-0.2, -5+5j, -5-5j, 4.8+5j, 4.8-5j])
    [(4.8+5j), (4.8-5j)]
    """
    return [complex(p) for p in poles if complex(p).real > 0]


def parse_pole(value):
    """A pole from a number, a string such as ``"-6+5j"`` / ``"-6+5i"``, or an [re, im] pair.

    Parameters
    ----------
    value : int, float, complex, str or sequence of two numbers
        The pole as a config file or the command line writes it; spaces in a string are
        ignored and ``i`` reads as ``j``.

    Returns
    -------
    complex
        The pole.

    Raises
    ------
    ValueError
        If ``value`` is a bool or none of the forms above.

    Examples
    --------
    >>> parse_pole("-6 + 5i"), parse_pole([4.8, -5]), parse_pole(-0.2)
    ((-6+5j), (4.8-5j), (-0.2+0j))
    """
    if isinstance(value, bool):
        raise ValueError("a pole must be a number, a string like '-6+5j' or an [re, im] pair")
    if isinstance(value, (int, float, complex)):
        return complex(value)
    if isinstance(value, str):
        text = value.strip().replace(" ", "").replace("i", "j")
        try:
            return complex(text)
        except ValueError:
            raise ValueError(f"cannot read {value!r} as a pole; write it like '-6+5j'") from None
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        return complex(float(value[0]), float(value[1]))
    raise ValueError("a pole must be a number, a string like '-6+5j' or an [re, im] pair")


def parse_poles(text):
    """Poles from comma-separated text, as ``--poles`` takes them: ``"-0.1794,-6+5j,-6-5j"``.

    Parameters
    ----------
    text : str
        Poles in the forms :func:`parse_pole` reads from a string, separated by commas; empty
        items are ignored.

    Returns
    -------
    list of complex
        The poles, in order.

    Examples
    --------
    >>> parse_poles("-0.1794, -6+5j, -6-5j,")
    [(-0.1794+0j), (-6+5j), (-6-5j)]
    """
    return [parse_pole(p) for p in text.split(",") if p.strip()]


def pole_text(z):
    """A pole as YAML-able data that reads back exactly: a float, or text like ``'-6.0+5.0j'``.

    Parameters
    ----------
    z : complex
        The pole.

    Returns
    -------
    float or str
        The real part for a real pole, else text that :func:`parse_pole` reads back to the
        same complex number (the parts are written with ``repr``).

    Examples
    --------
    >>> pole_text(-0.2), pole_text(-6+5j)
    (-0.2, '-6.0+5.0j')
    """
    z = complex(z)
    if z.imag == 0:
        return z.real
    return f"{z.real!r}{'+' if z.imag >= 0 else '-'}{abs(z.imag)!r}j"


def format_pole(z):
    """Short text of a pole: ``-6+5j``, ``-0.1794``.

    Parameters
    ----------
    z : complex
        The pole.

    Returns
    -------
    str
        Its parts in ``%g`` format, the imaginary one with its sign and a ``j``.
    """
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:g}"
    return f"{z.real:g}{z.imag:+g}j"


def format_poles(poles, digits=None):
    """Poles with conjugate pairs folded, e.g. ``-0.1794, -6±5j, 6±5j``.

    Parameters
    ----------
    poles : sequence of complex
        The poles; if a complex one lacks its conjugate, each pole is written alone.
    digits : int, optional
        Significant digits (default: ``%g``'s six).

    Returns
    -------
    str
        The poles separated by commas, each pair at the place of its first member.

    Examples
    --------
    >>> format_poles([-0.1794, -6+5j, -6-5j, 6-5j, 6+5j])
    '-0.1794, -6±5j, 6±5j'
    """
    spec = "g" if digits is None else f".{digits}g"
    p = [complex(z) for z in poles]
    try:
        reals, pairs = conjugate_layout(p)
    except ValueError:
        return ", ".join(format_pole(z) for z in p)
    first = {i: f"{p[i].real:{spec}}" for i in reals}
    first.update({a: f"{p[a].real:{spec}}±{p[a].imag:{spec}}j" for a, _ in pairs})
    order = sorted(reals + [min(a, b) for a, b in pairs])
    return ", ".join(first[i] if i in first else first[next(a for a, b in pairs if b == i)] for i in order)


def sliding_motion(scaling):
    """What a design places: the motion of the errors on the switching manifold S = C0ᵀx = 0 (E19).

    Split each surface into the coefficients of the angle errors C_e and of the rate errors C_r
    (S = C_e e + C_r ė over the three joints). On the manifold ė = Λ e with Λ = −C_r⁻¹ C_e:
    Λ's eigenvalues are the decay rates the sliding motion really has, whatever poles built
    the surfaces. In the paper's designs C_e ≈ r C_r (exactly for Figs. 7 and 9, whose
    characteristic polynomial is (ϑ + r) times an even polynomial; within 0.3 % for Table 2's),
    so Λ ≈ −r I: every joint's error decays as ė = −r e, and the complex pole pairs only weight
    the joints within each surface.

    Parameters
    ----------
    scaling : array_like, shape (3, 6)
        Normalized scaling factors over [x1, ẋ1, x2, ẋ2, x3, ẋ3] (:func:`scaling_factors`).

    Returns
    -------
    dict
        ``angle_coefficients`` and ``rate_coefficients`` (3, 3), surface × joint;
        ``sliding_matrix`` Λ (3, 3) and ``sliding_eigenvalues`` (3,), 1/s (NaN when C_r is
        singular); ``joint_rates`` (3,): −Λ_jj, the rate at which joint j's own error decays
        on the manifold, 1/s; ``coupling``: the largest off-diagonal |Λ_ij| over the largest
        |Λ_jj|; ``shared_rate``: r when Λ = −r I to within :data:`SHARED_RATE_TOLERANCE`
        (eigenvalues and coupling), else None; ``rate_spread``: the eigenvalues' range over
        their mean's magnitude.

    References
    ----------
    docs/paper-notes.md E19.

    Examples
    --------
    The Fig. 9 design (poles −0.1794, −6±5i, 6±5i) slides at one shared rate:

    >>> motion = sliding_motion(scaling_factors([-0.1794, -6+5j, -6-5j, 6+5j, 6-5j]))
    >>> round(motion["shared_rate"], 4)
    0.1794
    """
    s = np.asarray(scaling, dtype=float)
    angle, rate = s[:, 0::2], s[:, 1::2]
    try:
        sliding = -np.linalg.solve(rate, angle)
    except np.linalg.LinAlgError:
        sliding = np.full((3, 3), np.nan)
    finite = bool(np.all(np.isfinite(sliding)))
    eigenvalues = np.linalg.eigvals(sliding) if finite else np.full(3, np.nan)
    diagonal = np.diag(sliding)
    off = sliding - np.diag(diagonal)
    scale = float(np.max(np.abs(diagonal))) if finite else float("nan")
    coupling = float(np.max(np.abs(off)) / scale) if finite and scale > 0 else float("inf")
    mean = complex(np.mean(eigenvalues))
    spread = float(np.max(np.abs(eigenvalues - mean)) / abs(mean)) if finite and mean != 0 else float("inf")
    shared = -mean.real if spread <= SHARED_RATE_TOLERANCE and coupling <= SHARED_RATE_TOLERANCE else None
    return {
        "angle_coefficients": angle,
        "rate_coefficients": rate,
        "sliding_matrix": sliding,
        "sliding_eigenvalues": eigenvalues,
        "joint_rates": -diagonal,
        "coupling": coupling,
        "shared_rate": shared,
        "rate_spread": spread,
    }


#: Sliding rates within this relative spread (and joints coupled this weakly) count as one shared
#: rate (the Table 2 designs, whose pair 4.8±5i is not the mirror of −5±5i, spread by about 0.3 %;
#: Figs. 7 and 9 by none).
SHARED_RATE_TOLERANCE = 0.01
