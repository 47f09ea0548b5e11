"""The controller side of the closed loop: sensors, the zero-order-hold MLFLC update, the motors.

Compiled helpers of :mod:`mlflc.kernel` (inlined into it). One control update:

1. the sensors measure the state (:func:`measure`): optional Gaussian noise, then encoder
   quantization, on the angles and on the rates (E21);
2. the MLFLC computes u = −G_u Γ(x) from x = Y_measured − Y_d (:func:`control_update`);
3. the motors are commanded (:func:`motor_command`). The actuation switch of E5 is here:
   ``decoupled`` applies u_l as the generalized force on link l, so the motor torques are
   T = B⁻¹u (:data:`mlflc.model.INPUT_MATRIX_INVERSE`); ``paper`` uses T = u through B as
   printed, which pushes the swing leg along its own error and falls. A torque limit clips
   T, the torque each motor produces (E21);

and between updates a command waits ``delay`` control periods, and a first-order motor lag
brings the applied torque towards it at every integration step (:func:`lagged`).
"""

from __future__ import annotations

import numpy as np

from . import fuzzy, gait
from ._jit import jit
from .elementary import log, sincos

_SPLITMIX_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_SPLITMIX_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_SPLITMIX_MIX2 = np.uint64(0x94D049BB133111EB)
_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@jit(inline=True)
def tracking_error(y, yref):
    """x = Y − Y_d in the paper's ordering (θ1, θ̇1, θ2, θ̇2, θ3, θ̇3).

    Parameters
    ----------
    y : sequence of 6 float
        The (measured) state in the kernel's ordering (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3), rad and rad/s.
    yref : sequence of 6 float
        Y_d in the paper's ordering (:func:`mlflc.gait.reference_state`).

    Returns
    -------
    tuple of 6 float
        The tracking errors, rad and rad/s, in the paper's ordering of Y (Eq. 3).
    """
    return (y[0] - yref[0], y[3] - yref[1], y[1] - yref[2], y[4] - yref[3], y[2] - yref[4], y[5] - yref[5])


@jit(inline=True)
def uniform(rng):
    """A uniform deviate in (0, 1) from the SplitMix64 generator whose state is ``rng[0]`` (uint64).

    Parameters
    ----------
    rng : ndarray of uint64, shape (1,)
        The generator's state, advanced in place.

    Returns
    -------
    float
        The top 53 bits of the output, centred in their interval of 2⁻⁵³: never 0 or 1.
    """
    rng[0] += _SPLITMIX_GAMMA
    z = rng[0]
    z = (z ^ (z >> np.uint64(30))) * _SPLITMIX_MIX1
    z = (z ^ (z >> np.uint64(27))) * _SPLITMIX_MIX2
    z = z ^ (z >> np.uint64(31))
    return (float(z >> np.uint64(11)) + 0.5) * _UNIT


@jit(inline=True)
def normal_pair(rng):
    """Two independent standard normal deviates (Box–Muller).

    Parameters
    ----------
    rng : ndarray of uint64, shape (1,)
        The state of :func:`uniform`'s generator, advanced in place by two draws.

    Returns
    -------
    tuple of 2 float
        The deviates.
    """
    radius = np.sqrt(-2.0 * log(uniform(rng)))
    s, c = sincos(2.0 * np.pi * uniform(rng))
    return radius * c, radius * s


@jit(inline=True)
def quantized(value, step):
    """``value`` to the nearest multiple of ``step`` (unchanged for step 0).

    Parameters
    ----------
    value : float
        A measured angle (rad) or rate (rad/s).
    step : float
        The encoder's resolution, same unit; 0 for none.

    Returns
    -------
    float
        The quantized value (halves round up).
    """
    if step > 0.0:
        return step * np.floor(value / step + 0.5)
    return value


@jit(inline=True)
def measure(y, sensors, rng):
    """What the controller sees of y = (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3).

    Noise is added first, then the encoder's quantization (E21).

    Parameters
    ----------
    y : sequence of 6 float
        The true state, rad and rad/s.
    sensors : tuple of 4 float
        (angle noise std rad, rate noise std rad/s, angle resolution rad, rate resolution
        rad/s).
    rng : ndarray of uint64, shape (1,)
        The noise generator's state, advanced in place (six draws, also without noise).

    Returns
    -------
    tuple of 6 float
        The measured state, in the order of ``y``.

    References
    ----------
    docs/paper-notes.md E21.
    """
    angle_noise, rate_noise, angle_step, rate_step = sensors
    n1, n2 = normal_pair(rng)
    n3, n4 = normal_pair(rng)
    n5, n6 = normal_pair(rng)
    return (
        quantized(y[0] + angle_noise * n1, angle_step),
        quantized(y[1] + angle_noise * n2, angle_step),
        quantized(y[2] + angle_noise * n3, angle_step),
        quantized(y[3] + rate_noise * n4, rate_step),
        quantized(y[4] + rate_noise * n5, rate_step),
        quantized(y[5] + rate_noise * n6, rate_step),
    )


@jit(inline=True)
def control_update(tau, measured, plan, scaling, gains, table):
    """The MLFLC at one ZOH update: x = Y − Y_d, u = −G_u Γ(x) (Eq. 16).

    Parameters
    ----------
    tau : float
        Time since the step began, s.
    measured : sequence of 6 float
        The measured state in the kernel's ordering (:func:`measure`).
    plan : tuple of float
        The step's reference plan (:func:`mlflc.gait.step_plan`).
    scaling : ndarray, shape (3, 6)
        Normalized scaling factors G_l,j.
    gains : ndarray, shape (3,)
        De-normalized scaling factors G_l,u, N·m.
    table : ndarray, shape (N, N)
        FSC rule table (:func:`mlflc.fuzzy.rule_table`).

    Returns
    -------
    u : tuple of 3 float
        Controller outputs, N·m.
    surface : tuple of 3 float
        Switching-surface values S_l.
    yref : tuple of 6 float
        The reference the update tracked.

    References
    ----------
    Tu & Lee (2004), Eqs. (14)–(16); docs/paper-notes.md E9 (the zero-order hold).
    """
    yref = gait.reference_state(tau, plan)
    u, surface = fuzzy.mlflc_outputs(tracking_error(measured, yref), scaling, gains, table)
    return u, surface, yref


@jit(inline=True)
def motor_command(u, decoupled, limit):
    """Motor torques T [ankle, hip–torso, hip–swing] that apply the controller outputs u (E5), clipped to ±limit.

    Parameters
    ----------
    u : tuple of 3 float
        Controller outputs, N·m.
    decoupled : bool
        ``controller.actuation: decoupled`` (T = B⁻¹u) or ``paper`` (T = u).
    limit : sequence of 3 float
        Each motor's torque limit, N·m (inf for none).

    Returns
    -------
    tuple of 3 float
        The clipped motor torques, N·m.

    References
    ----------
    docs/paper-notes.md E5 and E21.
    """
    if decoupled:
        t = (u[0] + u[1] + u[2], u[1] + u[2], -u[2])
    else:
        t = u
    return (
        min(limit[0], max(-limit[0], t[0])),
        min(limit[1], max(-limit[1], t[1])),
        min(limit[2], max(-limit[2], t[2])),
    )


@jit(inline=True)
def ideal_forces(u, decoupled):
    """Generalized forces of the controller outputs with ideal motors (no limit, lag or delay).

    Parameters
    ----------
    u : tuple of 3 float
        Controller outputs, N·m.
    decoupled : bool
        ``controller.actuation: decoupled`` (the forces are u) or ``paper`` (B u).

    Returns
    -------
    tuple of 3 float
        Generalized forces on (θ1, θ2, θ3), N·m.

    References
    ----------
    docs/paper-notes.md E5.
    """
    if decoupled:
        return u
    return (u[0] - u[1], u[1] + u[2], -u[2])


@jit(inline=True)
def motor_forces(torque):
    """Generalized forces on (θ1, θ2, θ3) of motor torques T: B T (E1).

    Parameters
    ----------
    torque : tuple of 3 float
        Motor torques [ankle, hip–torso, hip–swing], N·m.

    Returns
    -------
    tuple of 3 float
        B T, N·m.
    """
    return (torque[0] - torque[1], torque[1] + torque[2], -torque[2])


@jit(inline=True)
def driven(applied, target, factor):
    """The applied torques one integration step later, driven towards ``target``.

    A first-order lag with factor 1 − e^(−dt/τ) (exact for a target held over the step); a
    factor of 1 (no lag) gives the target itself.

    Parameters
    ----------
    applied : tuple of 3 float
        The torques the motors apply now, N·m.
    target : tuple of 3 float
        The commanded torques, N·m.
    factor : float
        1 − e^(−dt/τ), dt the integration step and τ the motors' time constant.

    Returns
    -------
    tuple of 3 float
        The applied torques at the end of the step, N·m.

    References
    ----------
    docs/paper-notes.md E21.
    """
    if factor >= 1.0:
        return target
    return (
        applied[0] + factor * (target[0] - applied[0]),
        applied[1] + factor * (target[1] - applied[1]),
        applied[2] + factor * (target[2] - applied[2]),
    )


#: Γ_l counts as saturated (outside its boundary layer) within this relative distance of ±1.
SATURATION_TOLERANCE = 1e-9


@jit(inline=True)
def inside_boundary_layer(u, gains):
    """1.0 for each Γ_l that is not saturated (|u_l| < G_l,u), else 0.0.

    Parameters
    ----------
    u : tuple of 3 float
        Controller outputs, N·m.
    gains : ndarray, shape (3,)
        G_l,u, N·m; |u_l| within :data:`SATURATION_TOLERANCE` of it counts as saturated.

    Returns
    -------
    tuple of 3 float
        The flags, one per output.

    References
    ----------
    docs/paper-notes.md E18.
    """
    return (
        1.0 if abs(u[0]) < gains[0] * (1.0 - SATURATION_TOLERANCE) else 0.0,
        1.0 if abs(u[1]) < gains[1] * (1.0 - SATURATION_TOLERANCE) else 0.0,
        1.0 if abs(u[2]) < gains[2] * (1.0 - SATURATION_TOLERANCE) else 0.0,
    )
