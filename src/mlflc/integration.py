"""The plant side of the closed loop: RK4 on the six state scalars, disturbances, walking events.

Compiled helpers of :mod:`mlflc.kernel`, each inlined into it (numba ``inline="always"``, so
that the arrays they read cost no reference counting per call), but one:

* :func:`rk4_step` — classical RK4 under a held control force, the angles' sines and
  cosines of the start given (computed once per state and shared with the touchdown test);
* :func:`rk4_substep` — the same step as a call, for the few steps a touchdown needs;
* :func:`add_disturbance_forces` — touchdown reactions, torque pulses and pushes by virtual work;
* :func:`touchdown_function` and :func:`locate_touchdown` — the walking event of E8 and E12,
  located inside an integration step by Illinois iteration;
* :func:`exchange_support` — the leg swap, with the rigid impact map if asked (E8).
"""

from __future__ import annotations

import numpy as np

from . import model
from ._jit import jit

#: Illinois iterations and tolerances that locate a touchdown inside an integration step.
TOUCHDOWN_MAX_ITERATIONS = 60
TOUCHDOWN_EVENT_TOLERANCE = 1e-13  # |touchdown function|, rad or m
TOUCHDOWN_TIME_TOLERANCE = 1e-15  # width of the bracket, s


@jit(inline=True)
def add_disturbance_forces(force, t, sincos, lengths, last_touchdown, disturbances):
    """``force`` (generalized forces on θ1, θ2, θ3, N·m) plus those of the disturbances at time t.

    ``disturbances`` is (touchdown forces (k, 3): [Fx, Fy, duration] on the swing foot after
    each touchdown; torque pulses (k, 4): [motor, start, duration, torque]; pushes (k, 3):
    [start, duration, Fx] at the hip, random pushes among them). Forces enter by virtual work,
    Jᵀ F; a motor torque through the column of B (E1).

    Parameters
    ----------
    force : tuple of 3 float
        The generalized forces without disturbances (the control's), N·m.
    t : float
        Time, s.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of the state's angles.
    lengths : tuple of 2 float
        Leg lengths (ℓ1, ℓ3), m.
    last_touchdown : float
        Time of the last touchdown, s; negative before the first, when no touchdown force acts.
    disturbances : tuple of 3 ndarray
        (touchdown forces, torque pulses, pushes) as above; times and durations in s, forces
        in N, torques in N·m, ``motor`` 0, 1, 2 for ankle, hip–torso, hip–swing.

    Returns
    -------
    tuple of 3 float
        The generalized forces on θ1, θ2, θ3 with the disturbances', N·m.

    References
    ----------
    docs/paper-notes.md E1 (B) and E15 (the touchdown force).
    """
    touchdown_forces, pulses, pushes = disturbances
    s1, c1, _s2, _c2, s3, c3 = sincos
    l1, l3 = lengths
    f1, f2, f3 = force
    for k in range(touchdown_forces.shape[0]):
        if last_touchdown >= 0.0 and t - last_touchdown < touchdown_forces[k, 2]:
            fx = touchdown_forces[k, 0]
            fy = touchdown_forces[k, 1]
            f1 += l1 * c1 * fx - l1 * s1 * fy
            f3 += -l3 * c3 * fx + l3 * s3 * fy
    for k in range(pushes.shape[0]):
        if pushes[k, 0] <= t < pushes[k, 0] + pushes[k, 1]:
            f1 += l1 * c1 * pushes[k, 2]
    for k in range(pulses.shape[0]):
        if pulses[k, 1] <= t < pulses[k, 1] + pulses[k, 2]:
            tau = pulses[k, 3]
            j = int(pulses[k, 0])
            if j == 0:
                f1 += tau
            elif j == 1:
                f1 -= tau
                f2 += tau
            else:
                f2 += tau
                f3 -= tau
    return f1, f2, f3


@jit(inline=True)
def stage_accelerations(t, sincos, w1, w2, w3, loop):
    """θ̈ at one RK4 stage: control plus disturbance forces through the dynamics of E1.

    ``loop`` is what a step holds fixed: (control force, dynamics constants, leg lengths,
    time of the last touchdown, disturbances).

    Parameters
    ----------
    t : float
        The stage's time, s.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of the stage's angles.
    w1, w2, w3 : float
        The stage's rates θ̇1, θ̇2, θ̇3, rad/s.
    loop : tuple
        What the step holds fixed, as above (control force in N·m, :func:`mlflc.model.dynamics_constants`,
        (ℓ1, ℓ3) in m, last touchdown in s, the disturbances of :func:`add_disturbance_forces`).

    Returns
    -------
    tuple of 3 float
        (θ̈1, θ̈2, θ̈3), rad/s².
    """
    control_force, dynamics, lengths, last_touchdown, disturbances = loop
    f1, f2, f3 = add_disturbance_forces(control_force, t, sincos, lengths, last_touchdown, disturbances)
    return model.accelerations_sincos(sincos, w1, w2, w3, f1, f2, f3, dynamics)


@jit(inline=True)
def _stage_sincos(sincos, y, d1, d2, d3):
    """Trigonometry of a stage's angles θ + d (see :func:`mlflc.model.advanced_sincos`)."""
    return model.advanced_sincos(sincos, y[0] + d1, y[1] + d2, y[2] + d3, d1, d2, d3)


@jit(inline=True)
def rk4_step(t, y, sincos, h, loop):
    """One classical RK4 step of length h from (t, y), y = (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3).

    ``sincos`` is :func:`mlflc.model.angle_sincos` of y's angles (already known to the
    caller); the stages' own trigonometry follows from it by angle addition. The control
    force in ``loop`` (see :func:`stage_accelerations`) is held over the step (zero-order
    hold); disturbances are evaluated at each stage's time.

    Parameters
    ----------
    t : float
        Time at the start of the step, s.
    y : tuple of 6 float
        The state, rad and rad/s, in the kernel's ordering.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of y's angles.
    h : float
        Step length, s.
    loop : tuple
        What the step holds fixed (:func:`stage_accelerations`).

    Returns
    -------
    tuple of 6 float
        The state at t + h.
    """
    q1, q2, q3, w1, w2, w3 = y
    hh = 0.5 * h
    a1, b1, c1 = stage_accelerations(t, sincos, w1, w2, w3, loop)
    v1, u1, z1 = w1 + hh * a1, w2 + hh * b1, w3 + hh * c1
    a2, b2, c2 = stage_accelerations(t + hh, _stage_sincos(sincos, y, hh * w1, hh * w2, hh * w3), v1, u1, z1, loop)
    v2, u2, z2 = w1 + hh * a2, w2 + hh * b2, w3 + hh * c2
    a3, b3, c3 = stage_accelerations(t + hh, _stage_sincos(sincos, y, hh * v1, hh * u1, hh * z1), v2, u2, z2, loop)
    v3, u3, z3 = w1 + h * a3, w2 + h * b3, w3 + h * c3
    a4, b4, c4 = stage_accelerations(t + h, _stage_sincos(sincos, y, h * v2, h * u2, h * z2), v3, u3, z3, loop)
    s = h / 6.0
    return (
        q1 + s * (w1 + 2.0 * v1 + 2.0 * v2 + v3),
        q2 + s * (w2 + 2.0 * u1 + 2.0 * u2 + u3),
        q3 + s * (w3 + 2.0 * z1 + 2.0 * z2 + z3),
        w1 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        w2 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
        w3 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4),
    )


@jit
def rk4_substep(t, y, sincos, h, loop):
    """:func:`rk4_step` as a call, not inlined: the steps a touchdown needs (those that locate it,
    and the rest of its step after the exchange of support).

    They are few (those of one touchdown, against the thousands of whole steps of a walking step),
    so the kernel holds one copy of RK4 for them beside the inlined one of every step, not one at
    each of their two call sites: a fifth smaller, it compiles in a quarter less time and loads
    faster, at no cost in steps/s (the guide's "Speed").

    Parameters
    ----------
    t : float
        Time at the start of the step, s.
    y : tuple of 6 float
        The state, rad and rad/s, in the kernel's ordering.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of y's angles.
    h : float
        Step length, s.
    loop : tuple
        What the step holds fixed (:func:`stage_accelerations`).

    Returns
    -------
    tuple of 6 float
        The state at t + h.
    """
    return rk4_step(t, y, sincos, h, loop)


@jit(inline=True)
def touchdown_function(stance_angle, sincos, lengths, theta_m, fraction, next_ground):
    """E8's touchdown test as one continuous function: touchdown is where it reaches 0 from below (E12).

    min(θ1 − fraction·θm, swing-foot x, −swing-foot height above the ground ahead), relative to
    the stance foot: the ground counts once the stance leg has passed fraction·θm with the swing
    foot ahead, and then a foot at or below the ground is down — also one that scuffed below it
    while the ground did not count yet. The ground ahead is the line y = slope·x + rise through
    the next touchdown point (steps are flat between touchdown points; on flat, level ground
    both are 0 and the height is the swing foot's own, bit for bit).

    Parameters
    ----------
    stance_angle : float
        θ1, rad.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of the state's angles.
    lengths : tuple of 2 float
        Leg lengths (ℓ1, ℓ3), m.
    theta_m : float
        θm of the step, rad.
    fraction : float
        ``simulation.touchdown_fraction``: the part of θm the stance leg must pass first.
    next_ground : tuple of 2 float
        (slope, rise): tan of the ground's slope, uphill positive, and the height of the next
        touchdown point's step above the stance foot's, m.

    Returns
    -------
    float
        The minimum above (rad and m mixed: only its sign and zero matter).

    References
    ----------
    docs/paper-notes.md E8 and E12.
    """
    s1, c1, _s2, _c2, s3, c3 = sincos
    l1, l3 = lengths
    slope, rise = next_ground
    ahead = l1 * s1 - l3 * s3
    height = l1 * c1 - l3 * c3 - (slope * ahead + rise)
    return min(stance_angle - fraction * theta_m, ahead, -height)


@jit(inline=True)
def locate_touchdown(t, y, sincos, dt, event_before, event_after, loop, theta_m, fraction, next_ground):
    """Where inside the step (t, t + dt] the touchdown function crosses zero: Illinois iteration.

    Parameters
    ----------
    t : float
        Time at the start of the step, s.
    y : tuple of 6 float
        The state at t, rad and rad/s.
    sincos : tuple of 6 float
        :func:`mlflc.model.angle_sincos` of y's angles.
    dt : float
        The step's length, s.
    event_before : float
        :func:`touchdown_function` at t (negative).
    event_after : float
        :func:`touchdown_function` at t + dt (non-negative).
    loop : tuple
        What the step holds fixed (:func:`stage_accelerations`).
    theta_m : float
        θm of the step, rad.
    fraction : float
        ``simulation.touchdown_fraction``.
    next_ground : tuple of 2 float
        The ground ahead (:func:`touchdown_function`).

    Returns
    -------
    h : float
        Time from t to the crossing, s.
    y_event : tuple of 6 float
        The state there (integrated from y over h).

    References
    ----------
    docs/paper-notes.md E8 and E12.
    """
    lo = 0.0
    hi = dt
    f_lo = event_before
    f_hi = event_after
    side = 0
    h = dt
    y_event = y
    for _ in range(TOUCHDOWN_MAX_ITERATIONS):
        h = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        y_event = rk4_substep(t, y, sincos, h, loop)
        sincos_event = model.angle_sincos(y_event[0], y_event[1], y_event[2])
        f = touchdown_function(y_event[0], sincos_event, loop[2], theta_m, fraction, next_ground)
        if abs(f) < TOUCHDOWN_EVENT_TOLERANCE or hi - lo < TOUCHDOWN_TIME_TOLERANCE:
            break
        if f < 0.0:
            lo = h
            f_lo = f
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi = h
            f_hi = f
            if side == -1:
                f_lo *= 0.5
            side = -1
    return h, y_event


@jit(inline=True)
def exchange_support(y, plant, rigid_impact):
    """The state in the new support frame: θ1 ↔ θ3 with their rates, after the impact map if rigid (E8).

    Parameters
    ----------
    y : tuple of 6 float
        The state at touchdown, rad and rad/s, in the kernel's ordering.
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (``P_*`` layout of :mod:`mlflc.model`).
    rigid_impact : bool
        ``simulation.impact: rigid`` (:func:`mlflc.model.rigid_impact` first) or ``none``.

    Returns
    -------
    tuple of 6 float
        The state just after the exchange.

    References
    ----------
    docs/paper-notes.md E8 and E16.
    """
    w1, w2, w3 = y[3], y[4], y[5]
    if rigid_impact:
        post = model.rigid_impact(np.array([y[0], y[1], y[2]]), np.array([w1, w2, w3]), plant)
        w1, w2, w3 = post[0], post[1], post[2]
    return (y[2], y[1], y[0], w3, w2, w1)
