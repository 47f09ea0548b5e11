"""The controller side of the closed loop: tracking error and the zero-order-hold MLFLC update.

Compiled helpers of :mod:`mlflc.kernel` (inlined into it). The actuation switch of E5 is here:
``decoupled`` applies the MLFLC output u_l = −G_l,u Γ_l as the generalized force on link l
(motor torques T = B⁻¹u, :data:`mlflc.model.INPUT_MATRIX_INVERSE`); ``paper`` uses T = u
through B as printed, which pushes the swing leg along its own error and falls.
"""

from __future__ import annotations

from . import fuzzy, gait
from ._jit import jit


@jit(inline=True)
def tracking_error(y, yref):
    """x = Y − Y_d in the paper's ordering (θ1, θ̇1, θ2, θ̇2, θ3, θ̇3)."""
    return (y[0] - yref[0], y[3] - yref[1], y[1] - yref[2], y[4] - yref[3], y[2] - yref[4], y[5] - yref[5])


@jit(inline=True)
def control_update(tau, y, plan, scaling, gains, table, decoupled):
    """ZOH controller update: x = Y − Y_d, u = −G_u Γ(x), mapped to forces and motor torques (E5).

    Returns
    -------
    control_force : tuple of 3 float
        Generalized forces on (θ1, θ2, θ3), N·m.
    torque : tuple of 3 float
        Motor torques [ankle, hip–torso, hip–swing], N·m.
    surface : tuple of 3 float
        Switching-surface values S_l.
    yref : tuple of 6 float
        The reference the update tracked.
    """
    yref = gait.reference_state(tau, plan)
    u, surface = fuzzy.mlflc_outputs(tracking_error(y, yref), scaling, gains, table)
    if decoupled:
        # u is the generalized force on each link; T = B⁻¹ u.
        return u, (u[0] + u[1] + u[2], u[1] + u[2], -u[2]), surface, yref
    # As printed: T = −G_u Γ enters through B.
    return (u[0] - u[1], u[1] + u[2], -u[2]), u, surface, yref
