"""Plain-NumPy reference of one derivative evaluation and one controller update.

This module exists to test and benchmark the compiled kernel (:mod:`mlflc.simulation`),
not as a second code path for users, so it is not part of the package. It is written
independently of the kernel, from the equations directly:

* the dynamics in matrix form, ``M q̈ = B T + Q_ext − h`` with M and h assembled as the
  matrices of E1 and solved with ``numpy.linalg.solve``;
* the reference gait from Eqs. (5)–(7) with E3, using ``numpy.cosh``/``numpy.sinh``;
* the FSC as a full fuzzy inference: the grade of every one of the N sets per input, the
  product t-norm over all N² rules of Fig. 3, centre-average defuzzification (E10);
* the actuation of E5 by solving with B.
"""

from __future__ import annotations

import numpy as np

from mlflc.model import INPUT_MATRIX, P_G, P_I1, P_I2, P_I3, P_L1, P_L2, P_LA1, P_LA3, P_M1, P_M2, P_M3


def mass_matrix_and_bias(q, qd, plant):
    """M(q) and h(q, q̇) of E1 as NumPy arrays."""
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, la1, la3, g = plant[P_L1], plant[P_L2], plant[P_LA1], plant[P_LA3], plant[P_G]
    c12, s12 = np.cos(q[0] - q[1]), np.sin(q[0] - q[1])
    c13, s13 = np.cos(q[0] - q[2]), np.sin(q[0] - q[2])
    mass = np.array(
        [
            [plant[P_I1] + m1 * (l1 - la1) ** 2 + (m2 + m3) * l1**2, m2 * l1 * l2 * c12, -m3 * l1 * la3 * c13],
            [m2 * l1 * l2 * c12, plant[P_I2] + m2 * l2**2, 0.0],
            [-m3 * l1 * la3 * c13, 0.0, plant[P_I3] + m3 * la3**2],
        ]
    )
    bias = np.array(
        [
            -g * ((m1 + m2 + m3) * l1 - m1 * la1) * np.sin(q[0])
            + m2 * l1 * l2 * qd[1] ** 2 * s12
            - m3 * l1 * la3 * qd[2] ** 2 * s13,
            -m2 * l2 * (g * np.sin(q[1]) + l1 * qd[0] ** 2 * s12),
            m3 * la3 * (g * np.sin(q[2]) + l1 * qd[0] ** 2 * s13),
        ]
    )
    return mass, bias


def derivative(y, generalized_force, plant):
    """ẏ for y = [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3] under generalized forces Q (3,)."""
    q, qd = np.asarray(y[:3]), np.asarray(y[3:])
    mass, bias = mass_matrix_and_bias(q, qd, plant)
    return np.concatenate([qd, np.linalg.solve(mass, np.asarray(generalized_force) - bias)])


def desired_state(tau, theta_m, step_period, omega):
    """Y_d = [θ1*, θ̇1*, θ2*, θ̇2*, θ3*, θ̇3*] from Eqs. (5)–(7) with E3."""
    if tau >= step_period:
        return np.array([theta_m, 0.0, 0.0, 0.0, -theta_m, 0.0])
    d1 = -theta_m
    d2 = theta_m / np.tanh(omega * step_period / 2)
    v = omega * d2
    # Cubic through (0, θm, v) and (T_m, −θm, v), solved as a linear system.
    period = step_period
    a = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, period, period**2, period**3], [0, 1, 2 * period, 3 * period**2]])
    p = np.linalg.solve(a, np.array([theta_m, v, -theta_m, v]))
    return np.array(
        [
            d1 * np.cosh(omega * tau) + d2 * np.sinh(omega * tau),
            omega * (d1 * np.sinh(omega * tau) + d2 * np.cosh(omega * tau)),
            0.0,
            0.0,
            p[0] + p[1] * tau + p[2] * tau**2 + p[3] * tau**3,
            p[1] + 2 * p[2] * tau + 3 * p[3] * tau**2,
        ]
    )


def grades(value, labels):
    """Grades of the N complement triangular sets on [−1, 1] (inputs saturate)."""
    centres = np.linspace(-1.0, 1.0, labels)
    width = centres[1] - centres[0]
    v = min(max(value, -1.0), 1.0)
    return np.maximum(0.0, 1.0 - np.abs(v - centres) / width)


def fsc_inference(e, ec, levels):
    """Full Mamdani-style inference of the FSC: product t-norm, centre-average (Fig. 3, E10)."""
    n = len(levels)
    h = (n - 1) // 2
    mu_e, mu_c = grades(e, n), grades(ec, n)
    num = 0.0
    den = 0.0
    for i in range(n):
        for j in range(n):
            w = mu_e[i] * mu_c[j]
            num += w * levels[min(max((i - h) + (j - h), -h), h) + h]
            den += w
    return num / den


def cascade_inference(scaled, levels):
    """Γ of Fig. 4: pair neighbours layer by layer, an odd one passes to the next layer."""
    layer = list(scaled)
    while len(layer) > 1:
        nxt = [fsc_inference(layer[k], layer[k + 1], levels) for k in range(0, len(layer) - 1, 2)]
        if len(layer) % 2:
            nxt.append(layer[-1])
        layer = nxt
    return layer[0]


def controller_update(tau, y, theta_m, step_period, omega, scaling, gains, levels, decoupled=True):
    """One MLFLC update: motor torques T, generalized forces, and switching surfaces.

    Returns
    -------
    torque, generalized_force, surface : ndarray, shape (3,) each
    """
    y = np.asarray(y)
    desired = desired_state(tau, theta_m, step_period, omega)
    actual = np.array([y[0], y[3], y[1], y[4], y[2], y[5]])
    error = actual - desired
    surface = scaling @ error
    u = np.array([-gains[l] * cascade_inference(scaling[l] * error, levels) for l in range(scaling.shape[0])])
    if decoupled:
        return np.linalg.solve(INPUT_MATRIX, u), u, surface
    return u, INPUT_MATRIX @ u, surface
