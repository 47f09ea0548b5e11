"""Planar three-link biped: dynamics, kinematics, energy and the impact map.

The model of Tu & Lee (2004), Section II and Appendix A, in the conventions of ERRATA
(stance foot pinned at the origin, walking towards +x, y up).

State
-----
======  ==============================  =====  ===============================================
index   quantity                        unit   sign convention
======  ==============================  =====  ===============================================
q[0]    θ1, stance leg (foot → hip)     rad    absolute, from the upward vertical, + towards +x
q[1]    θ2, torso (hip → torso CoM)     rad    same
q[2]    θ3, swing leg (foot → hip)      rad    same; swing foot at hip − ℓ3 (sin θ3, cos θ3)
qd[i]   θ̇i                              rad/s  time derivative of q[i]
======  ==============================  =====  ===============================================

Controls are the motor torques T = [ankle, hip–torso, hip–swing] in N·m, entering as
``M(q) q̈ + h(q, q̇) = B T`` (E1). A step starts with θ1 = −θm, θ3 = +θm and ends with
θ1 = +θm, θ3 = −θm; the support exchange is the plain swap θ1 ↔ θ3.

Paper versus corrected equations
--------------------------------
The printed Appendix A is garbled (E1); this module implements only the corrected
Lagrangian, checked against MuJoCo in ``tests/test_model.py``. The place where the paper's
printed choice and ours differ in behaviour is the actuation (E5), which is a switch of the
simulation (``controller.actuation``), not of the dynamics.

Parameters
----------
Every function takes the plant as a flat float array ``plant`` laid out by the ``P_*``
indices below (``RobotParameters.to_array`` in :mod:`mlflc.config` builds it), so that the
same compiled code serves the kernel and Python callers.

References
----------
K.-Y. Tu and T.-T. Lee, "Design of a multi-layer fuzzy logic controller using pole
assignment for bipedal walking at varying speeds", J. Chinese Inst. Eng. 27(1):55–68, 2004.
Y. Hurmuzlu and D. B. Marghitu, "Rigid body collisions of planar kinematic chains with
multiple contact points", Int. J. Robotics Research 13(1), 1994.
E. R. Westervelt et al., *Feedback Control of Dynamic Bipedal Robot Locomotion*, 2007, ch. 3.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit
from .elementary import cos, sincos, sincos_array

#: The plant array's entries, in order: the robot section's parameter names (Table 1, E2).
PLANT_NAMES = ("m1", "m2", "m3", "l1", "l2", "l3", "la1", "la3", "I1", "I2", "I3", "g")
N_PLANT = len(PLANT_NAMES)
P_M1, P_M2, P_M3, P_L1, P_L2, P_L3, P_LA1, P_LA3, P_I1, P_I2, P_I3, P_G = range(N_PLANT)

#: Input matrix of E1: virtual work T1·θ1 + T2·(θ2 − θ1) + T3·(θ2 − θ3).
INPUT_MATRIX = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, -1.0]])
#: B⁻¹: the motor torques T = B⁻¹ u that apply the generalized forces u (E5's decoupled actuation).
INPUT_MATRIX_INVERSE = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, -1.0]])


@jit(entry=True, inline=True)
def dynamics_constants(plant):
    """State-independent terms of E1 as a tuple (the kernel computes them once per call, not per step).

    Parameters
    ----------
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout): masses in kg, lengths in m, inertias in kg·m²,
        g in m/s².

    Returns
    -------
    tuple of float
        (Δ1, 1/Δ2, 1/Δ3, m2 ℓ1 ℓ2, m3 ℓ1 ℓa3, g(m_tot ℓ1 − m1 ℓa1), g m2 ℓ2, g m3 ℓa3):
        Δ1 in kg·m², 1/Δ2 and 1/Δ3 in 1/(kg·m²), the products of masses and lengths in
        kg·m², the gravity terms in N·m.

    References
    ----------
    Tu & Lee (2004), Appendix A; docs/paper-notes.md E1.
    """
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, la1, la3, g = plant[P_L1], plant[P_L2], plant[P_LA1], plant[P_LA3], plant[P_G]
    return (
        plant[P_I1] + m1 * (l1 - la1) * (l1 - la1) + (m2 + m3) * l1 * l1,
        1.0 / (plant[P_I2] + m2 * l2 * l2),
        1.0 / (plant[P_I3] + m3 * la3 * la3),
        m2 * l1 * l2,
        m3 * l1 * la3,
        g * ((m1 + m2 + m3) * l1 - m1 * la1),
        g * m2 * l2,
        g * m3 * la3,
    )


@jit(entry=True, inline=True)
def angle_sincos(q1, q2, q3):
    """(sin θ1, cos θ1, sin θ2, cos θ2, sin θ3, cos θ3): computed once per state and shared.

    Parameters
    ----------
    q1, q2, q3 : float
        θ1, θ2, θ3 in rad.

    Returns
    -------
    tuple of float
        The six values, in the order above.
    """
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    s3, c3 = sincos(q3)
    return s1, c1, s2, c2, s3, c3


#: Largest angle increment (rad) for which :func:`advanced_sincos` uses series: their
#: truncation error, |δ|⁷/5040 ≈ 2e-18 at the limit, is below the rounding of the result.
SERIES_ANGLE_LIMIT = 1e-2


@jit(inline=True)
def _advanced(s, c, angle, delta):
    """(sin, cos) of ``angle`` = θ + δ, from s = sin θ and c = cos θ (angle addition)."""
    if abs(delta) > SERIES_ANGLE_LIMIT:
        return sincos(angle)
    d2 = delta * delta
    sd = delta * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)))
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    return s * cd + c * sd, c * cd - s * sd


@jit(inline=True)
def advanced_sincos(sincos, q1, q2, q3, d1, d2, d3):
    """:func:`angle_sincos` of (q1, q2, q3) = (θ1 + d1, θ2 + d2, θ3 + d3), given that of θ.

    An RK4 stage moves the angles by h·θ̇, a few 1e-4 rad: sin and cos of the small
    increments come from their Taylor series, and the stage's trigonometry from the angle
    addition formulas, instead of three more :func:`mlflc.elementary.sincos`.

    Parameters
    ----------
    sincos : tuple of float
        :func:`angle_sincos` of θ = (q1 − d1, q2 − d2, q3 − d3).
    q1, q2, q3 : float
        The advanced angles θ + δ, rad; an angle whose increment exceeds
        :data:`SERIES_ANGLE_LIMIT` gets its sin and cos computed afresh.
    d1, d2, d3 : float
        The increments δ, rad.

    Returns
    -------
    tuple of float
        (sin, cos) of q1, q2 and q3, in the order of :func:`angle_sincos`.
    """
    s1, c1, s2, c2, s3, c3 = sincos
    a1, b1 = _advanced(s1, c1, q1, d1)
    a2, b2 = _advanced(s2, c2, q2, d2)
    a3, b3 = _advanced(s3, c3, q3, d3)
    return a1, b1, a2, b2, a3, b3


@jit(inline=True)
def accelerations_sincos(sincos, w1, w2, w3, f1, f2, f3, constants):
    """:func:`accelerations` from the angles' :func:`angle_sincos` and the :func:`dynamics_constants`.

    The hot path of the kernel: the trigonometry of a state is computed once and shared with
    the touchdown test, and the plant's constants once per kernel call.

    Parameters
    ----------
    sincos : tuple of float
        :func:`angle_sincos` of (θ1, θ2, θ3).
    w1, w2, w3 : float
        θ̇1, θ̇2, θ̇3 in rad/s.
    f1, f2, f3 : float
        Generalized forces on θ1, θ2, θ3 in N·m.
    constants : tuple of float
        :func:`dynamics_constants` of the plant.

    Returns
    -------
    tuple of float
        (θ̈1, θ̈2, θ̈3) in rad/s².

    References
    ----------
    docs/paper-notes.md E1.
    """
    d1, inv_d2, inv_d3, a12, a13, k1, k2, k3 = constants
    s1, c1, s2, c2, s3, c3 = sincos
    c12 = c1 * c2 + s1 * s2
    s12 = s1 * c2 - c1 * s2
    c13 = c1 * c3 + s1 * s3
    s13 = s1 * c3 - c1 * s3
    b = a12 * c12
    c = -a13 * c13
    r1 = f1 + k1 * s1 - a12 * w2 * w2 * s12 + a13 * w3 * w3 * s13
    r2 = f2 + k2 * s2 + a12 * w1 * w1 * s12
    r3 = f3 - k3 * s3 - a13 * w1 * w1 * s13
    # Eliminate θ̈2 and θ̈3 (rows 2 and 3 of M have one off-diagonal entry each).
    bd2 = b * inv_d2
    cd3 = c * inv_d3
    acc1 = (r1 - bd2 * r2 - cd3 * r3) / (d1 - b * bd2 - c * cd3)
    return acc1, (r2 - b * acc1) * inv_d2, (r3 - c * acc1) * inv_d3


@jit(inline=True)
def accelerations(q1, q2, q3, w1, w2, w3, f1, f2, f3, plant):
    """Joint accelerations q̈ = M⁻¹ (Q − h) for generalized forces Q = (f1, f2, f3).

    Solves E1 in closed form using the sparsity of M (M23 = M32 = 0).

    Parameters
    ----------
    q1, q2, q3 : float
        θ1, θ2, θ3 in rad.
    w1, w2, w3 : float
        θ̇1, θ̇2, θ̇3 in rad/s.
    f1, f2, f3 : float
        Generalized forces on θ1, θ2, θ3 in N·m (``B @ T`` plus disturbances).
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    tuple of float
        (θ̈1, θ̈2, θ̈3) in rad/s².
    """
    return accelerations_sincos(angle_sincos(q1, q2, q3), w1, w2, w3, f1, f2, f3, dynamics_constants(plant))


@jit
def mass_matrix(q, plant):
    """Mass matrix M(q) of E1, shape (3, 3), in kg·m².

    Parameters
    ----------
    q : ndarray, shape (3,)
        θ1, θ2, θ3 in rad.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    ndarray, shape (3, 3)
        M(q), symmetric, in kg·m²; M23 = M32 = 0.

    References
    ----------
    Tu & Lee (2004), Appendix A, corrected in docs/paper-notes.md E1.

    Examples
    --------
    >>> import numpy as np
    >>> from mlflc.config import RobotParameters
    >>> plant = RobotParameters().to_array()  # Table 1 with the defaults of E2
    >>> np.round(mass_matrix(np.zeros(3), plant), 2)
    array([[56.81, 12.8 , -5.31],
           [12.8 ,  5.12,  0.  ],
           [-5.31,  0.  ,  3.54]])
    """
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, la1, la3 = plant[P_L1], plant[P_L2], plant[P_LA1], plant[P_LA3]
    c12 = cos(q[0] - q[1])
    c13 = cos(q[0] - q[2])
    out = np.zeros((3, 3))
    out[0, 0] = plant[P_I1] + m1 * (l1 - la1) ** 2 + (m2 + m3) * l1 * l1
    out[1, 1] = plant[P_I2] + m2 * l2 * l2
    out[2, 2] = plant[P_I3] + m3 * la3 * la3
    out[0, 1] = out[1, 0] = m2 * l1 * l2 * c12
    out[0, 2] = out[2, 0] = -m3 * l1 * la3 * c13
    return out


@jit
def bias_forces(q, qd, plant):
    """Coriolis, centripetal and gravity terms h(q, q̇) of E1, shape (3,), in N·m.

    Computed as −M q̈ for zero generalized forces, from :func:`accelerations`.

    Parameters
    ----------
    q : ndarray, shape (3,)
        θ1, θ2, θ3 in rad.
    qd : ndarray, shape (3,)
        θ̇1, θ̇2, θ̇3 in rad/s.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    ndarray, shape (3,)
        h(q, q̇) in N·m, so that M q̈ + h = B T.

    References
    ----------
    docs/paper-notes.md E1.
    """
    f = np.zeros(3)
    acc = accelerations(q[0], q[1], q[2], qd[0], qd[1], qd[2], 0.0, 0.0, 0.0, plant)
    m = mass_matrix(q, plant)
    for i in range(3):
        f[i] = -(m[i, 0] * acc[0] + m[i, 1] * acc[1] + m[i, 2] * acc[2])
    return f


@jit
def hip_position(q1, plant):
    """Hip relative to the stance foot, (x, y) in m.

    Parameters
    ----------
    q1 : float
        θ1, the stance leg's angle, rad.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    tuple of float
        (ℓ1 sin θ1, ℓ1 cos θ1), m.
    """
    l1 = plant[P_L1]
    s1, c1 = sincos(q1)
    return l1 * s1, l1 * c1


@jit
def swing_foot_position(q1, q3, plant):
    """Swing foot relative to the stance foot, (x, y) in m.

    Parameters
    ----------
    q1 : float
        θ1, the stance leg's angle, rad.
    q3 : float
        θ3, the swing leg's angle (measured like a stance leg, foot → hip), rad.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    tuple of float
        (ℓ1 sin θ1 − ℓ3 sin θ3, ℓ1 cos θ1 − ℓ3 cos θ3), m.

    Examples
    --------
    At the start of a step of θm = 15° both feet are on the ground, the swing foot behind:

    >>> import math
    >>> from mlflc.config import RobotParameters
    >>> x, y = swing_foot_position(math.radians(-15), math.radians(15), RobotParameters().to_array())
    >>> round(x, 3), round(abs(y), 12)
    (-0.483, 0.0)
    """
    l1 = plant[P_L1]
    l3 = plant[P_L3]
    s1, c1 = sincos(q1)
    s3, c3 = sincos(q3)
    return l1 * s1 - l3 * s3, l1 * c1 - l3 * c3


def world_points(q, stance_foot, plant):
    """World-frame positions of the hip, torso CoM and swing foot.

    Plain NumPy over the samples: it runs on the stored series, not in the kernel, and a
    compiled version would cost each run the load of its machine code (a few milliseconds).

    Parameters
    ----------
    q : ndarray, shape (n, 3)
        Joint angles in the current support frame, rad.
    stance_foot : ndarray, shape (n, 2)
        World position of the stance foot, m.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    hip, torso_com, swing_foot : ndarray, shape (n, 2) each, m
        The world positions of each sample.
    """
    q = np.asarray(q, dtype=float)
    hip = stance_foot + plant[P_L1] * _unit_vectors(q[:, 0])
    torso = hip + plant[P_L2] * _unit_vectors(q[:, 1])
    swing = hip - plant[P_L3] * _unit_vectors(q[:, 2])
    return hip, torso, swing


def _unit_vectors(angle):
    """(sin, cos) of each angle from the vertical, shape (n, 2): a link's direction."""
    return np.column_stack(sincos_array(angle))


@jit
def total_energy(q, qd, plant, foot_height=0.0):
    """Kinetic plus potential energy in J, potential measured from the height of the first stance foot.

    On uneven or sloped ground the stance foot stands ``foot_height`` above where the walk began
    (the ``y`` of ``/stance_foot``), and its weight's potential ``m g foot_height`` is counted.

    Parameters
    ----------
    q : ndarray, shape (3,)
        θ1, θ2, θ3 in rad.
    qd : ndarray, shape (3,)
        θ̇1, θ̇2, θ̇3 in rad/s.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).
    foot_height : float, optional
        World height of the stance foot, m.

    Returns
    -------
    float
        ½ q̇ᵀ M(q) q̇ plus g Σ m_i y_i over the three centres of mass at world heights y_i, J.

    References
    ----------
    docs/paper-notes.md E16 (the energy jumps at a support exchange without impact).

    Examples
    --------
    >>> import numpy as np
    >>> from mlflc.config import RobotParameters
    >>> round(float(total_energy(np.zeros(3), np.zeros(3), RobotParameters().to_array())), 2)
    694.74
    """
    m = mass_matrix(q, plant)
    kinetic = 0.0
    for i in range(3):
        for j in range(3):
            kinetic += 0.5 * qd[i] * m[i, j] * qd[j]
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, la1, la3, g = plant[P_L1], plant[P_L2], plant[P_LA1], plant[P_LA3], plant[P_G]
    c1, c2, c3 = cos(q[0]), cos(q[1]), cos(q[2])
    potential = g * (m1 * (l1 - la1) * c1 + m2 * (l1 * c1 + l2 * c2) + m3 * (l1 * c1 - la3 * c3))
    return kinetic + potential + g * (m1 + m2 + m3) * foot_height


@jit
def rigid_impact(q, qd, plant):
    """Velocities just after a rigid, inelastic swing-foot impact, in the pre-impact frame.

    Solves ``[[De, −Eᵀ], [E, 0]] [q̇e⁺; F] = [De q̇e⁻; 0]`` over the extended coordinates
    (θ1, θ2, θ3, x, y) of the stance foot (E8; Westervelt et al. 2007, ch. 3). The caller
    swaps the legs afterwards.

    Parameters
    ----------
    q, qd : ndarray, shape (3,)
        Pre-impact angles (rad) and velocities (rad/s), stance foot at rest.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout).

    Returns
    -------
    ndarray, shape (3,)
        Post-impact θ̇ in rad/s, still in the pre-impact frame (θ1 = old stance leg).
    """
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, l3 = plant[P_L1], plant[P_L2], plant[P_L3]
    la1, la3 = plant[P_LA1], plant[P_LA3]
    s1, c1 = sincos(q[0])
    s2, c2 = sincos(q[1])
    s3, c3 = sincos(q[2])
    mtot = m1 + m2 + m3
    a = np.zeros((7, 7))
    a[:3, :3] = mass_matrix(q, plant)
    # Coupling of the joint angles with the stance-foot translation: Σ m_i ∂p_i/∂θ.
    mx = np.array([(mtot * l1 - m1 * la1) * c1, m2 * l2 * c2, -m3 * la3 * c3])
    my = np.array([-(mtot * l1 - m1 * la1) * s1, -m2 * l2 * s2, m3 * la3 * s3])
    a[:3, 3] = mx
    a[:3, 4] = my
    a[3, :3] = mx
    a[4, :3] = my
    a[3, 3] = mtot
    a[4, 4] = mtot
    jac = np.zeros((2, 5))
    jac[0, 0] = l1 * c1
    jac[0, 2] = -l3 * c3
    jac[0, 3] = 1.0
    jac[1, 0] = -l1 * s1
    jac[1, 2] = l3 * s3
    jac[1, 4] = 1.0
    a[:5, 5:] = -jac.T
    a[5:, :5] = jac
    rhs = np.zeros(7)
    for i in range(5):
        rhs[i] = a[i, 0] * qd[0] + a[i, 1] * qd[1] + a[i, 2] * qd[2]
    sol = solve_linear(a, rhs)
    return sol[:3].copy()


@jit
def solve_linear(a, b):
    """x with a x = b, by Gaussian elimination with partial pivoting (small dense systems).

    The impact map's 7 × 7 system is the only linear solve of the compiled code; solving it
    here keeps the kernel free of LAPACK (and numba from needing SciPy for it).

    Parameters
    ----------
    a : ndarray, shape (n, n)
        The matrix (not modified).
    b : ndarray, shape (n,)
        The right-hand side (not modified).

    Returns
    -------
    ndarray, shape (n,)
        NaN everywhere if ``a`` is singular to working precision.
    """
    n = b.shape[0]
    m = a.copy()
    x = b.copy()
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(m[row, col]) > abs(m[pivot, col]):
                pivot = row
        if m[pivot, col] == 0.0:
            return np.full(n, np.nan)
        if pivot != col:
            for k in range(n):
                m[col, k], m[pivot, k] = m[pivot, k], m[col, k]
            x[col], x[pivot] = x[pivot], x[col]
        for row in range(col + 1, n):
            factor = m[row, col] / m[col, col]
            for k in range(col, n):
                m[row, k] -= factor * m[col, k]
            x[row] -= factor * x[col]
    for row in range(n - 1, -1, -1):
        total = x[row]
        for k in range(row + 1, n):
            total -= m[row, k] * x[k]
        x[row] = total / m[row, row]
    return x
