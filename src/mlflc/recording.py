"""Where the compiled kernel writes what a run stores: one sample of the series, one touchdown row.

The buffers are those of :data:`mlflc.schema.RECORDED` and :data:`mlflc.schema.STEP_RECORDED`, in
their order; the positions below are looked up in the schema, so a stored variable is declared
once, there. Each helper is inlined into :func:`mlflc.kernel.run_segment`.
"""

from __future__ import annotations

from ._jit import jit
from .lemma3 import L_DRIFT, L_G_LOWER, L_INSIDE, L_MARGIN, L_NEEDED
from .schema import record_index, step_index

# Positions of the stored series among the record buffers, and of the touchdown columns among
# the step buffers (the order of mlflc.schema.RECORDED and STEP_RECORDED).
R_TIME = record_index("time")
R_Q = record_index("q")
R_QD = record_index("qd")
R_Q_REF = record_index("q_ref")
R_QD_REF = record_index("qd_ref")
R_TORQUE = record_index("torque")
R_TORQUE_TARGET = record_index("torque_target")
R_SURFACE = record_index("surface")
R_STANCE_FOOT = record_index("stance_foot")
R_G_LOWER = record_index("g_lower", "stability")
R_DRIFT = record_index("drift", "stability")
R_NEEDED_GAIN = record_index("needed_gain", "stability")
R_MARGIN = record_index("margin", "stability")
R_IN_BOUNDARY_LAYER = record_index("in_boundary_layer", "stability")
S_TIME = step_index("time")
S_DURATION = step_index("duration")
S_LENGTH = step_index("length")
S_RISE = step_index("rise")
S_STANCE_ANGLE = step_index("stance_angle")
S_HIP_HEIGHT = step_index("hip_height")
S_STATE_AFTER = step_index("state_after")
S_SEGMENT = step_index("segment")
S_TRANSITION = step_index("transition")


@jit(inline=True)
def record_sample(record, n, t, y, yref, torque, target, surface, foot, lemma):
    """Store sample n: state, its reference, the applied and commanded torques, surfaces, stance foot, Lemma 3.

    Parameters
    ----------
    record, n
        The buffers of :data:`mlflc.schema.RECORDED` and the row to write.
    t, y, yref, torque, target, surface, foot, lemma
        Time (s), state [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3] and reference Y_d (the paper's ordering) in rad and rad/s,
        applied and commanded motor torques (N·m), switching-surface values, stance foot's world (x, y) (m),
        Lemma 3's held tuple.
    """
    record[R_TIME][n] = t
    for i in range(3):
        record[R_Q][n, i] = y[i]
        record[R_QD][n, i] = y[3 + i]
        record[R_Q_REF][n, i] = yref[2 * i]
        record[R_QD_REF][n, i] = yref[2 * i + 1]
        record[R_TORQUE][n, i] = torque[i]
        record[R_TORQUE_TARGET][n, i] = target[i]
        record[R_SURFACE][n, i] = surface[i]
        record[R_DRIFT][n, i] = lemma[L_DRIFT + i]
        record[R_NEEDED_GAIN][n, i] = lemma[L_NEEDED + i]
        record[R_MARGIN][n, i] = lemma[L_MARGIN + i]
        record[R_IN_BOUNDARY_LAYER][n, i] = lemma[L_INSIDE + i]
    record[R_STANCE_FOOT][n, 0] = foot[0]
    record[R_STANCE_FOOT][n, 1] = foot[1]
    record[R_G_LOWER][n] = lemma[L_G_LOWER]


@jit(inline=True)
def lemma_record(g_lower, drift, needed, margin, inside):
    """The held Lemma 3 quantities (E18) as one tuple, in the order of :data:`mlflc.lemma3.LEMMA`.

    Parameters
    ----------
    g_lower, drift, needed, margin, inside
        g_ℓ (s/(kg·m²)); per surface |F_l| (1/s), the gain |F_l|/g_ℓ needed and the margin G_l,u − |F_l|/g_ℓ
        (N·m), 1.0 inside the boundary layer.
    """
    return (
        g_lower,
        drift[0],
        drift[1],
        drift[2],
        needed[0],
        needed[1],
        needed[2],
        margin[0],
        margin[1],
        margin[2],
        inside[0],
        inside[1],
        inside[2],
    )


@jit(inline=True)
def record_step(
    steps, n, t_event, step_start, length, rise, stance_angle, hip_height, state_after, segment, transition
):
    """Store touchdown n.

    Parameters
    ----------
    steps, n
        The buffers of :data:`mlflc.schema.STEP_RECORDED` and the row to write.
    t_event, step_start, length, rise, stance_angle, hip_height, state_after, segment, transition
        Touchdown time and step start (s), step length and rise (m), θ1 (rad) and hip height above the ground (m)
        at touchdown, the state just after the exchange (rad, rad/s), the next step's schedule segment and 1.0 if
        it is a transition (E17).
    """
    steps[S_TIME][n] = t_event
    steps[S_DURATION][n] = t_event - step_start
    steps[S_LENGTH][n] = length
    steps[S_STANCE_ANGLE][n] = stance_angle
    steps[S_RISE][n] = rise
    steps[S_HIP_HEIGHT][n] = hip_height
    for i in range(6):
        steps[S_STATE_AFTER][n, i] = state_after[i]
    steps[S_SEGMENT][n] = segment
    steps[S_TRANSITION][n] = transition
