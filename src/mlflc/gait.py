"""Reference gait of Tu & Lee (2004), Eqs. (5)–(7) as corrected by E3, and the speed schedule.

Within one single-support step of period T_m (s) and amplitude θm (rad), with τ the time
since the step began:

    θ1*(τ) = D1 cosh ωτ + D2 sinh ωτ,      D1 = −θm,  D2 = θm / tanh(ω T_m / 2)
    θ2*(τ) = 0
    θ3*(τ) = P0 + P1 τ + P2 τ² + P3 τ³

with P0 = θm, P1 = θ̇1*(T_m) = ω D2, P2 = −(6θm + 3 P1 T_m)/T_m², P3 = (4θm + 2 P1 T_m)/T_m³,
so that θ3*(0) = θm, θ3*(T_m) = −θm and θ̇3* = ω D2 at both ends (velocity continuity
under the leg swap). The paper's C2 is D2, its T is T_m, and its P3 has "3P0" where "2P0"
is right (E3). Past τ = T_m the reference holds its end position at zero velocity.

The default ω = 3.094 1/s is the paper's; :func:`stance_frequency` gives the value this
model implies (E2).

A step's reference is a plain tuple of floats, its *plan* (:func:`step_plan`), so that the
kernel carries it in registers from one touchdown to the next.
"""

from __future__ import annotations

import functools

import numpy as np

from ._jit import interpreted, jit
from .elementary import exp, hyperbolic
from .model import P_G, P_I1, P_L1, P_L2, P_LA1, P_LA3, P_M1, P_M2, P_M3
from .paper import OMEGA as PAPER_OMEGA

#: A step's reference plan is a tuple of PLAN_SIZE floats: (kind, θm, T_m, ω, D1, D2, P1, P2,
#: P3, then per joint the cubic c0..c3 of a transition step). kind NOMINAL is the gait of
#: Eqs. (5)–(7); kind BLEND a transition step (E17).
PLAN_SIZE = 21
NOMINAL = 0.0
BLEND = 1.0


@jit(entry=True, inline=True)
def step_plan(theta_m, step_period, omega):
    """Coefficients of one step's reference, Eqs. (5)–(7) with E3.

    Parameters
    ----------
    theta_m : float
        Maximal swing angle θm, rad.
    step_period : float
        Single-support period T_m, s.
    omega : float
        Gait constant ω (the paper's 3.094), 1/s.

    Returns
    -------
    tuple of PLAN_SIZE float
        (NOMINAL, θm, T_m, ω, D1, D2, P1, P2, P3, 0, …).

    References
    ----------
    Tu & Lee (2004), Eqs. (5)–(7); docs/paper-notes.md E3.
    """
    d1 = -theta_m
    d2 = theta_m / hyperbolic(0.5 * omega * step_period)[2]
    sinh, cosh, _ = hyperbolic(omega * step_period)
    p1 = omega * (d1 * sinh + d2 * cosh)
    # Products, not powers: the interpreter's ** calls the C library's pow (start_of_walk).
    period_squared = step_period * step_period
    p2 = -(6.0 * theta_m + 3.0 * p1 * step_period) / period_squared
    p3 = (4.0 * theta_m + 2.0 * p1 * step_period) / (period_squared * step_period)
    z = 0.0
    return (NOMINAL, theta_m, step_period, omega, d1, d2, p1, p2, p3, z, z, z, z, z, z, z, z, z, z, z, z)


@jit(inline=True)
def _hermite(a0, v0, a1, v1, period):
    """Cubic c0 + c1 τ + c2 τ² + c3 τ³ with angle a0, rate v0 at τ = 0 and a1, v1 at τ = period."""
    c2 = (3.0 * (a1 - a0) - (2.0 * v0 + v1) * period) / period**2
    c3 = (2.0 * (a0 - a1) + (v0 + v1) * period) / period**3
    return a0, v0, c2, c3


@jit(inline=True)
def blend_plan(theta_m, step_period, omega, start):
    """A transition step (E17): from the state ``start`` to the end of the new gait's step.

    Each joint follows the cubic that matches ``start`` = (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3) at τ = 0
    and, at τ = T_m, the state in which the new gait (θm, T_m) ends its steps: θ1 = θm,
    θ2 = 0, θ3 = −θm with the rates θ̇1 = θ̇3 = ω D2, θ̇2 = 0. The next step is the new gait's.

    Parameters
    ----------
    theta_m : float
        θm of the new gait, rad.
    step_period : float
        T_m of the new gait, s: the transition step lasts as long.
    omega : float
        Gait constant ω, 1/s.
    start : tuple of 6 float
        The measured state just after the support exchange, (θ1, θ2, θ3) in rad then
        (θ̇1, θ̇2, θ̇3) in rad/s (the kernel's ordering).

    Returns
    -------
    tuple of PLAN_SIZE float
        (BLEND, θm, T_m, ω, D1, D2, P1, P2, P3 of the new gait, cubic of θ1, of θ2, of θ3).

    References
    ----------
    docs/paper-notes.md E17.
    """
    nominal = step_plan(theta_m, step_period, omega)
    end_rate = omega * nominal[5]
    a = _hermite(start[0], start[3], theta_m, end_rate, step_period)
    b = _hermite(start[1], start[4], 0.0, 0.0, step_period)
    c = _hermite(start[2], start[5], -theta_m, end_rate, step_period)
    return (
        BLEND,
        nominal[1],
        nominal[2],
        nominal[3],
        nominal[4],
        nominal[5],
        nominal[6],
        nominal[7],
        nominal[8],
        a[0],
        a[1],
        a[2],
        a[3],
        b[0],
        b[1],
        b[2],
        b[3],
        c[0],
        c[1],
        c[2],
        c[3],
    )


@jit(inline=True)
def _cubic(plan, at, tau):
    c0, c1, c2, c3 = plan[at], plan[at + 1], plan[at + 2], plan[at + 3]
    return c0 + tau * (c1 + tau * (c2 + tau * c3)), c1 + tau * (2.0 * c2 + 3.0 * tau * c3), 2.0 * c2 + 6.0 * c3 * tau


@jit(entry=True, inline=True)
def reference_state(tau, plan):
    """Desired state Y_d = (θ1*, θ̇1*, θ2*, θ̇2*, θ3*, θ̇3*) at time τ into the step.

    Parameters
    ----------
    tau : float
        Time since the step began, s.
    plan : tuple of PLAN_SIZE float
        From :func:`step_plan` or :func:`blend_plan`.

    Returns
    -------
    tuple of 6 float
        rad and rad/s, in the paper's ordering of Y; past τ = T_m the end position at zero
        rate.

    References
    ----------
    Tu & Lee (2004), Eqs. (5)–(7); docs/paper-notes.md E3 and E17.
    """
    theta_m, period, omega = plan[1], plan[2], plan[3]
    if tau >= period:
        return (theta_m, 0.0, 0.0, 0.0, -theta_m, 0.0)
    if plan[0] == BLEND:
        a, b, c = _cubic(plan, 9, tau), _cubic(plan, 13, tau), _cubic(plan, 17, tau)
        return (a[0], a[1], b[0], b[1], c[0], c[1])
    d1, d2, p1, p2, p3 = plan[4], plan[5], plan[6], plan[7], plan[8]
    e = exp(omega * tau)
    ch = 0.5 * (e + 1.0 / e)
    sh = 0.5 * (e - 1.0 / e)
    return (
        d1 * ch + d2 * sh,
        omega * (d1 * sh + d2 * ch),
        0.0,
        0.0,
        theta_m + tau * (p1 + tau * (p2 + tau * p3)),
        p1 + tau * (2.0 * p2 + 3.0 * tau * p3),
    )


@jit(inline=True)
def reference_acceleration(tau, plan):
    """Desired accelerations (θ̈1*, θ̈2*, θ̈3*) at time τ into the step, rad/s² (zero past T_m).

    Parameters
    ----------
    tau : float
        Time since the step began, s.
    plan : tuple of PLAN_SIZE float
        From :func:`step_plan` or :func:`blend_plan`.

    Returns
    -------
    tuple of 3 float
        The second derivatives of :func:`reference_state`'s angles, rad/s².
    """
    period, omega = plan[2], plan[3]
    if tau >= period:
        return (0.0, 0.0, 0.0)
    if plan[0] == BLEND:
        return (_cubic(plan, 9, tau)[2], _cubic(plan, 13, tau)[2], _cubic(plan, 17, tau)[2])
    d1, d2, p2, p3 = plan[4], plan[5], plan[7], plan[8]
    e = exp(omega * tau)
    return (omega * omega * (d1 * 0.5 * (e + 1.0 / e) + d2 * 0.5 * (e - 1.0 / e)), 0.0, 2.0 * p2 + 6.0 * p3 * tau)


@jit(inline=True)
def segment_at(schedule, t):
    """Index of the schedule segment in force at time t (rows sorted by start time).

    Parameters
    ----------
    schedule : ndarray, shape (k, 3)
        One row per segment: its start time (s), θm (rad) and T_m (s).
    t : float
        Time, s.

    Returns
    -------
    int
        The last row whose start time is at most t (0 before the first start).

    Examples
    --------
    >>> import numpy as np
    >>> schedule = np.array([[0.0, 0.61, 1.0], [4.0, 0.26, 0.5], [6.0, 0.61, 1.0]])
    >>> segment_at(schedule, 3.99), segment_at(schedule, 4.0)
    (0, 1)
    """
    k = 0
    for i in range(schedule.shape[0]):
        if schedule[i, 0] <= t:
            k = i
    return k


@jit(inline=True)
def segment_of_step(schedule, t_touchdown, ending_period, nearest):
    """The schedule segment of the step that starts at a touchdown at ``t_touchdown`` (E17).

    With ``nearest``, a segment takes effect at the touchdown nearest its ``from``: the one in
    force at t + T/2, T the period of the step that ends (so a change asked for at 4.0 s is
    made at a touchdown at 3.993 s, not one step later). Without, the segment in force at t
    (a step keeps the gait in force when it started).

    Parameters
    ----------
    schedule : ndarray, shape (k, 3)
        One row per segment: its start time (s), θm (rad) and T_m (s).
    t_touchdown : float
        Time of the touchdown that starts the step, s.
    ending_period : float
        T_m of the step that ends at the touchdown, s.
    nearest : bool
        ``gait.switching: nearest_touchdown`` (True) or ``step_start`` (False).

    Returns
    -------
    int
        The row of ``schedule`` whose gait the new step follows.

    References
    ----------
    docs/paper-notes.md E17.

    Examples
    --------
    >>> import numpy as np
    >>> schedule = np.array([[0.0, 0.61, 1.0], [4.0, 0.26, 0.5], [6.0, 0.61, 1.0]])
    >>> segment_of_step(schedule, 3.993, 1.0, True), segment_of_step(schedule, 3.993, 1.0, False)
    (1, 0)
    """
    return segment_at(schedule, t_touchdown + 0.5 * ending_period if nearest else t_touchdown)


@jit(entry=True)
def _reference_series(times, plan, q_ref, qd_ref):
    for k in range(times.size):
        y = reference_state(times[k], plan)
        q_ref[k, 0], q_ref[k, 1], q_ref[k, 2] = y[0], y[2], y[4]
        qd_ref[k, 0], qd_ref[k, 1], qd_ref[k, 2] = y[1], y[3], y[5]


def reference(t, theta_m, step_period, omega=PAPER_OMEGA):
    """Desired joint angles and rates over one step, for plotting and notebooks.

    Parameters
    ----------
    t : array_like
        Times since the step began, s.
    theta_m : float
        θm, rad.
    step_period : float
        T_m, s.
    omega : float, optional
        Gait constant, 1/s.

    Returns
    -------
    q_ref, qd_ref : ndarray, shape (n, 3)
        [θ1*, θ2*, θ3*] in rad and their rates in rad/s.

    References
    ----------
    Tu & Lee (2004), Eqs. (5)–(7); docs/paper-notes.md E3.

    Examples
    --------
    The step of θm = 15°, T_m = 0.5 s starts and ends with the legs at ∓θm and the torso
    upright; the stance leg leaves at the rate the swing leg arrives with (E3):

    >>> import math
    >>> import numpy as np
    >>> q_ref, qd_ref = reference([0.0, 0.25, 0.4999999], math.radians(15), 0.5)
    >>> np.degrees(q_ref).round(2)
    array([[-15.,   0.,  15.],
           [  0.,   0.,   0.],
           [ 15.,   0., -15.]])
    >>> float(qd_ref[0, 0].round(4)), float(qd_ref[2, 2].round(4))
    (1.2482, 1.2482)
    """
    times = np.atleast_1d(np.asarray(t, dtype=float))
    q_ref = np.empty((times.size, 3))
    qd_ref = np.empty((times.size, 3))
    _reference_series(times, step_plan(float(theta_m), float(step_period), float(omega)), q_ref, qd_ref)
    return q_ref, qd_ref


@functools.lru_cache(maxsize=64)  # the variants of an experiment share its start, and a run needs it twice
def start_of_walk(theta_m, step_period, omega):
    """The first step's plan and the reference state Y_d at its start, computed by Python.

    The formulas of :func:`step_plan` and :func:`reference_state`, run by the interpreter
    (:func:`mlflc._jit.interpreted`): a walk's start then needs no compiled code, so a process
    that runs the kernel built ahead of time (:mod:`mlflc.aot`) never starts numba's compiler,
    and, from :mod:`mlflc.elementary`'s functions, the start is the same bits in every build
    and on every CPU.

    Parameters
    ----------
    theta_m, step_period, omega : float
        θm (rad), T_m (s) and ω (1/s) of the schedule's first segment.

    Returns
    -------
    plan : tuple of PLAN_SIZE float
        :func:`step_plan` of the first segment.
    y_ref : tuple of 6 float
        Y_d at τ = 0, as :func:`reference_state` orders it.
    """
    plan = interpreted(step_plan)(float(theta_m), float(step_period), float(omega))
    return plan, interpreted(reference_state)(0.0, plan)


def stance_frequency(plant):
    """Stance-leg frequency ω (1/s) implied by the model (E2, a reconstruction).

    ω² = g (m_tot ℓ1 − m1 ℓa1) / [I1 + m1(ℓ1 − ℓa1)² + m2 ℓ1(ℓ1 + ℓ2) + m3 ℓ1(ℓ1 − ℓa3)],
    the linearized stance leg with the torso upright and the swing leg translating.
    3.0950 for the default parameters (the paper prints 3.094).

    Parameters
    ----------
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout of :mod:`mlflc.model`).

    Returns
    -------
    float
        ω, 1/s.

    References
    ----------
    Tu & Lee (2004), Eqs. (5) and (7); docs/paper-notes.md E2.

    Examples
    --------
    >>> from mlflc.config import RobotParameters
    >>> round(stance_frequency(RobotParameters().to_array()), 4)
    3.095
    """
    m1, m2, m3 = plant[P_M1], plant[P_M2], plant[P_M3]
    l1, l2, la1, la3 = plant[P_L1], plant[P_L2], plant[P_LA1], plant[P_LA3]
    num = plant[P_G] * ((m1 + m2 + m3) * l1 - m1 * la1)
    den = plant[P_I1] + m1 * (l1 - la1) ** 2 + m2 * l1 * (l1 + l2) + m3 * l1 * (l1 - la3)
    return float(np.sqrt(num / den))
