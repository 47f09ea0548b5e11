"""The compiled closed loop: one call advances a run by a segment of integration steps.

:func:`run_segment` reads as the algorithm it runs, over the helpers of
:mod:`mlflc.integration` and :mod:`mlflc.control`: update the controller (every control
period), take an RK4 step, locate a touchdown inside it and exchange support, accumulate the
metrics (:func:`mlflc.metrics.accumulate`), check for a fall, store a sample. It takes plain
arrays and tuples, and everything a run needs to go on is in its ``state`` vector (layout
``ST_*``) and accumulators, so a run cut into segments is the same run as one call.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import control, gait, integration, model
from ._jit import jit
from .metrics import accumulate, start_accumulators
from .model import P_L1, P_L3
from .status import RunStatus

COMPLETED = int(RunStatus.COMPLETED)
FELL = int(RunStatus.FELL)
DIVERGED = int(RunStatus.DIVERGED)

# Layout of the kernel's state vector: what a segment leaves for the next one.
ST_Y = 0  # [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3], rad and rad/s, current support frame
ST_TIME = 6  # t, s
ST_STEPS_TAKEN = 7  # integration steps taken
ST_STEP_START = 8  # time the current single-support step began, s
ST_LAST_TOUCHDOWN = 9  # time of the last touchdown, s (−1: none yet)
ST_FOOT_X = 10  # world x of the stance foot, m
ST_EVENT = 11  # touchdown function at the current state
ST_FORCE = 12  # held generalized control forces, (3,) N·m
ST_TORQUE = 15  # held motor torques, (3,) N·m
ST_SURFACE = 18  # held switching-surface values, (3,)
ST_PLAN = 21  # the current step's reference plan, (gait.PLAN_SIZE,)
ST_TOUCHDOWNS = ST_PLAN + gait.PLAN_SIZE  # support exchanges so far
ST_STATUS = ST_TOUCHDOWNS + 1  # RunStatus value
ST_STARTED = ST_STATUS + 1  # 1 once the initial control update and sample are done
ST_STOPPED = ST_STARTED + 1  # 1 once the run stopped at its last asked-for touchdown
N_STATE = ST_STOPPED + 1

#: Stored series, in the order of the kernel's record tuple, and their widths.
SERIES = (
    ("time", 0),
    ("q", 3),
    ("qd", 3),
    ("q_ref", 3),
    ("qd_ref", 3),
    ("torque", 3),
    ("surface", 3),
    ("stance_foot", 2),
)
#: Per-touchdown rows, in the order of the kernel's steps tuple, and their widths.
STEP_FIELDS = (("time", 0), ("duration", 0), ("length", 0), ("stance_angle", 0), ("hip_height", 0), ("state_after", 6))


class KernelOptions(NamedTuple):
    """The scalar settings of a run, as the kernel reads them."""

    dt: float  # RK4 step, s
    n_total: int  # integration steps of the whole run
    control_every: int  # integration steps per control period
    record_every: int  # integration steps per stored sample
    touchdown_fraction: float  # of θm the stance leg must pass before the ground counts (E8)
    rigid_impact: bool  # rigid impact map at touchdown (E8) instead of carrying velocities over
    decoupled: bool  # actuation of E5: u is the generalized force (True) or T = u through B
    fall_hip_height: float  # m
    fall_angle: float  # rad
    stop_after_touchdowns: int  # end the run at this touchdown, just after the exchange (0: never)


@jit(inline=True)
def has_fallen(y, hip_height, fall_hip_height, fall_angle):
    """Hip below the fall height, or a link past ±fall_angle from the vertical."""
    return hip_height < fall_hip_height or abs(y[0]) > fall_angle or abs(y[1]) > fall_angle or abs(y[2]) > fall_angle


@jit(inline=True)
def all_finite(y):
    for i in range(6):  # noqa: SIM110  (numba compiles no generator expressions)
        if not np.isfinite(y[i]):
            return False
    return True


@jit(inline=True)
def record_sample(record, n, t, y, yref, torque, surface, foot_x):
    """Store sample n: state, its reference, the held torque and surfaces, the stance foot."""
    r_time, r_q, r_qd, r_qref, r_qdref, r_torque, r_surface, r_foot = record
    r_time[n] = t
    for i in range(3):
        r_q[n, i] = y[i]
        r_qd[n, i] = y[3 + i]
        r_qref[n, i] = yref[2 * i]
        r_qdref[n, i] = yref[2 * i + 1]
        r_torque[n, i] = torque[i]
        r_surface[n, i] = surface[i]
    r_foot[n, 0] = foot_x
    r_foot[n, 1] = 0.0


@jit(inline=True)
def record_step(steps, n, t_event, step_start, length, stance_angle, hip_height, state_after):
    """Store touchdown n: its time, the step's duration and length, the posture, the state just after."""
    s_time, s_duration, s_length, s_stance, s_hip, s_state = steps
    s_time[n] = t_event
    s_duration[n] = t_event - step_start
    s_length[n] = length
    s_stance[n] = stance_angle
    s_hip[n] = hip_height
    for i in range(6):
        s_state[n, i] = state_after[i]


@jit(inline=True)
def _load3(state, at):
    return state[at], state[at + 1], state[at + 2]


@jit(inline=True)
def _store(state, at, values):
    for i in range(len(values)):
        state[at + i] = values[i]


@jit(nogil=True)
def run_segment(dynamics, plant, controller, schedule, omega, options, disturbances, state, acc, record, steps, k_stop):
    """Advance the closed loop from ``state`` to integration step ``k_stop`` (see the module docstring).

    Parameters
    ----------
    dynamics : tuple of 8 float
        :func:`mlflc.model.dynamics_constants` of the plant.
    plant : ndarray, shape (12,)
    controller : tuple
        (scaling factors (3, 6), gains G_u (3,), FSC rule table (N, N)).
    schedule : ndarray, shape (k, 3)
        Gait segments [from s, θm rad, T_m s].
    omega : float
        Gait constant, 1/s.
    options : KernelOptions
    disturbances : tuple of 3 ndarray
        See :func:`mlflc.integration.add_disturbance_forces`.
    state, acc : ndarray
        The run's state (``ST_*`` layout) and metric accumulators; updated in place.
    record : tuple of 8 ndarray
        Buffers of the stored series (:data:`SERIES`), filled from row 0.
    steps : tuple of 5 ndarray
        Buffers of the touchdown rows (:data:`STEP_FIELDS`), filled from row 0.
    k_stop : int
        Stop before this integration step (or earlier: a fall, a divergence, or a full buffer).

    Returns
    -------
    n_recorded : int
        Rows written to ``record``.
    n_steps : int
        Rows written to ``steps``.
    """
    scaling, gains, table = controller
    lengths = (plant[P_L1], plant[P_L3])
    dt = options.dt
    record_capacity = record[0].shape[0]
    steps_capacity = steps[0].shape[0]

    y = (state[0], state[1], state[2], state[3], state[4], state[5])
    t = state[ST_TIME]
    k = int(state[ST_STEPS_TAKEN])
    step_start = state[ST_STEP_START]
    last_touchdown = state[ST_LAST_TOUCHDOWN]
    foot_x = state[ST_FOOT_X]
    event_before = state[ST_EVENT]
    control_force = _load3(state, ST_FORCE)
    torque = _load3(state, ST_TORQUE)
    surface = _load3(state, ST_SURFACE)
    plan = (
        state[ST_PLAN],
        state[ST_PLAN + 1],
        state[ST_PLAN + 2],
        state[ST_PLAN + 3],
        state[ST_PLAN + 4],
        state[ST_PLAN + 5],
        state[ST_PLAN + 6],
        state[ST_PLAN + 7],
    )
    touchdowns = int(state[ST_TOUCHDOWNS])
    status = int(state[ST_STATUS])
    sincos = model.angle_sincos(y[0], y[1], y[2])
    n_rec = 0
    n_steps = 0

    if state[ST_STARTED] == 0.0:
        # The initial error (E7), the first control update (τ = 0) and the first sample.
        yref = gait.reference_state(0.0, plan)
        start_accumulators(acc, (y[0] - yref[0], y[1] - yref[2], y[2] - yref[4]))
        control_force, torque, surface, yref = control.control_update(
            0.0, y, plan, scaling, gains, table, options.decoupled
        )
        record_sample(record, 0, 0.0, y, yref, torque, surface, foot_x)
        n_rec = 1
        event_before = integration.touchdown_function(y[0], sincos, lengths, plan[0], options.touchdown_fraction)
        state[ST_STARTED] = 1.0

    # The next integration steps that update the controller (at the top of a step, from
    # k = control_every on) and store a sample (after a step): counted, not divided, per step.
    next_control = max(options.control_every, -(-k // options.control_every) * options.control_every)
    next_record = (k // options.record_every + 1) * options.record_every
    while k < k_stop and status == COMPLETED and state[ST_STOPPED] == 0.0:
        if k == next_control:
            control_force, torque, surface, _ = control.control_update(
                t - step_start, y, plan, scaling, gains, table, options.decoupled
            )
            next_control += options.control_every
        t_next = (k + 1) * dt
        loop = (control_force, dynamics, lengths, last_touchdown, disturbances)
        y_new = integration.rk4_step(t, y, sincos, dt, loop)
        sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
        event_after = integration.touchdown_function(y_new[0], sincos_new, lengths, plan[0], options.touchdown_fraction)

        if event_before < 0.0 and event_after >= 0.0:
            h, y_event = integration.locate_touchdown(
                t, y, sincos, dt, event_before, event_after, loop, plan[0], options.touchdown_fraction
            )
            t_event = t + h
            length = lengths[0] * np.sin(y_event[0]) - lengths[1] * np.sin(y_event[2])
            y = integration.exchange_support(y_event, plant, options.rigid_impact)
            record_step(steps, n_steps, t_event, step_start, length, y_event[0], lengths[0] * np.cos(y_event[0]), y)
            n_steps += 1
            touchdowns += 1
            foot_x += length
            step_start = t_event
            last_touchdown = t_event
            if touchdowns == options.stop_after_touchdowns:
                t = t_event
                state[ST_STOPPED] = 1.0
                break
            segment = gait.segment_at(schedule, t_event)
            plan = gait.step_plan(schedule[segment, 1], schedule[segment, 2], omega)
            control_force, torque, surface, _ = control.control_update(
                0.0, y, plan, scaling, gains, table, options.decoupled
            )
            # The rest of the step in the new support frame.
            sincos = model.angle_sincos(y[0], y[1], y[2])
            y_new = integration.rk4_step(
                t_event, y, sincos, dt - h, (control_force, dynamics, lengths, last_touchdown, disturbances)
            )
            sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
            event_after = integration.touchdown_function(
                y_new[0], sincos_new, lengths, plan[0], options.touchdown_fraction
            )

        event_before = event_after
        y = y_new
        sincos = sincos_new
        t = t_next
        k += 1
        yref = gait.reference_state(t - step_start, plan)

        if not all_finite(y):
            status = DIVERGED
        else:
            accumulate(acc, control.tracking_error(y, yref), torque, (y[3], y[4], y[5]), t, dt)
            if has_fallen(y, lengths[0] * sincos[1], options.fall_hip_height, options.fall_angle):
                status = FELL

        if k == next_record:
            next_record += options.record_every
            record_sample(record, n_rec, t, y, yref, torque, surface, foot_x)
            n_rec += 1
        elif status != COMPLETED or k == options.n_total:
            record_sample(record, n_rec, t, y, yref, torque, surface, foot_x)
            n_rec += 1
        if n_rec == record_capacity or n_steps == steps_capacity:
            break  # the caller empties the buffers and calls again

    _store(state, ST_Y, y)
    state[ST_TIME] = t
    state[ST_STEPS_TAKEN] = k
    state[ST_STEP_START] = step_start
    state[ST_LAST_TOUCHDOWN] = last_touchdown
    state[ST_FOOT_X] = foot_x
    state[ST_EVENT] = event_before
    _store(state, ST_FORCE, control_force)
    _store(state, ST_TORQUE, torque)
    _store(state, ST_SURFACE, surface)
    _store(state, ST_PLAN, plan)
    state[ST_TOUCHDOWNS] = touchdowns
    state[ST_STATUS] = status
    return n_rec, n_steps
