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
"""

from __future__ import annotations

import numpy as np

#: The paper's normalization constant (Eq. 30).
PAPER_NORMALIZATION = 62.8

#: The paper's four designs (Sections VI.1–VI.2). ``table2_pole_1.0`` is the design the
#: text and Table 2 describe; the coefficients printed in Eq. (31) belong to −1.2 (E4).
PAPER_DESIGNS = {
    "table2_pole_0.2": [-0.2, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j],
    "table2_pole_1.0": [-1.0, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j],
    "eq31_printed_pole_1.2": [-1.2, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j],
    "fig07_large_error": [-0.1794, -3 + 5j, -3 - 5j, 3 + 5j, 3 - 5j],
    "fig09_small_error": [-0.1794, -6 + 5j, -6 - 5j, 6 + 5j, 6 - 5j],
}


def characteristic_polynomial(poles):
    """Real coefficients [a0 = 1, a1, …] of Π (ϑ − p_i), highest power first (Eq. 26, E4).

    Parameters
    ----------
    poles : sequence of complex
        Poles of the switching surface; complex ones in conjugate pairs.

    Returns
    -------
    ndarray, shape (len(poles) + 1,)

    Raises
    ------
    ValueError
        If complex poles do not come in conjugate pairs.
    """
    p = np.asarray(poles, dtype=complex)
    check_conjugate_pairs(p)
    return np.real(np.poly(p))


def check_conjugate_pairs(poles, tol=1e-9):
    """Raise ``ValueError`` unless every complex pole has its conjugate in the list."""
    p = np.asarray(poles, dtype=complex)
    remaining = list(p[np.abs(p.imag) > tol * np.maximum(1.0, np.abs(p))])
    while remaining:
        z = remaining.pop()
        match = [k for k, w in enumerate(remaining) if abs(w - np.conj(z)) <= tol * max(1.0, abs(z))]
        if not match:
            raise ValueError(f"complex pole {format_pole(z)} has no conjugate {format_pole(np.conj(z))}")
        remaining.pop(match[0])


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
    return np.array([np.roll(reversed_coeff, 2 * l) for l in range(outputs)])


def rhp_poles(poles):
    """Poles with a positive real part (listed in the paper's designs; E4)."""
    return [complex(p) for p in poles if complex(p).real > 0]


def parse_pole(value):
    """A pole from a number, a string such as ``"-6+5j"`` / ``"-6+5i"``, or an [re, im] pair."""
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
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        return complex(float(value[0]), float(value[1]))
    raise ValueError("a pole must be a number, a string like '-6+5j' or an [re, im] pair")


def format_pole(z):
    """Short text of a pole: ``-6+5j``, ``-0.1794``."""
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:g}"
    return f"{z.real:g}{z.imag:+g}j"
