"""The compiled closed loop: one call advances a run by a segment of integration steps.

:func:`run_segment` reads as the algorithm it runs, over the helpers of :mod:`mlflc.integration`,
:mod:`mlflc.control` and :mod:`mlflc.lemma3`: update the controller every control period (measure, compute
u = −G_u Γ, evaluate Lemma 3, command the motors through the delay line), take an RK4 step with the motors' applied
torque, locate a touchdown inside it (on the ground's next step, E24), exchange support and plan the next step (a
transition step where the speed changes, E17), accumulate the metrics (:func:`mlflc.metrics.accumulate`), check for
a fall (the hip's height above the ground), store a sample. It
takes plain arrays and tuples, and everything a run needs to go on is in its ``state`` vector (layout ``ST_*``),
its accumulators, its delay line and its random generator, so a run cut into segments is the same run as one call.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from . import control, elementary, gait, integration, lemma3, model
from ._jit import jit
from .gait import PLAN_SIZE
from .lemma3 import LEMMA
from .metrics import accumulate, accumulate_control, start_accumulators
from .model import P_L1, P_L3
from .recording import lemma_record, record_sample, record_step
from .schema import Slots
from .status import RunStatus

COMPLETED = int(RunStatus.COMPLETED)
FELL = int(RunStatus.FELL)
DIVERGED = int(RunStatus.DIVERGED)

#: Layout of the kernel's state vector: what a segment leaves for the next one.
STATE = Slots(
    y=6,  # [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3], rad and rad/s, current support frame
    time=1,  # t, s
    steps_taken=1,  # integration steps taken
    step_start=1,  # time the current single-support step began, s
    last_touchdown=1,  # time of the last touchdown, s (−1: none yet)
    foot_x=1,  # world x of the stance foot, m
    foot_y=1,  # world y of the stance foot, m
    rise=1,  # height of the next touchdown point's step above the stance foot's, m
    event=1,  # touchdown function at the current state
    force=3,  # held generalized control forces of ideal motors, N·m
    target=3,  # motor torques the motors are driven towards (after limit and delay), N·m
    applied=3,  # motor torques applied (after the lag), N·m
    surface=3,  # held switching-surface values
    lemma=LEMMA.size,  # held Lemma 3 quantities (layout LEMMA)
    segment=1,  # index of the schedule segment of the current step
    delay_head=1,  # position of the oldest command in the delay line
    touchdowns=1,  # support exchanges so far
    status=1,  # RunStatus value
    started=1,  # 1 once the initial control update and sample are done
    stopped=1,  # 1 once the run stopped at its last asked-for touchdown
    fall=1,  # why the run fell: FALL_* below (0: it did not)
    plan=PLAN_SIZE,  # the current step's reference plan
)
(
    ST_Y,
    ST_TIME,
    ST_STEPS_TAKEN,
    ST_STEP_START,
    ST_LAST_TOUCHDOWN,
    ST_FOOT_X,
    ST_FOOT_Y,
    ST_RISE,
    ST_EVENT,
    ST_FORCE,
    ST_TARGET,
    ST_APPLIED,
    ST_SURFACE,
    ST_LEMMA,
    ST_SEGMENT,
    ST_DELAY_HEAD,
    ST_TOUCHDOWNS,
    ST_STATUS,
    ST_STARTED,
    ST_STOPPED,
    ST_FALL,
    ST_PLAN,
) = STATE.offsets()
N_STATE = STATE.size
#: Length of the held Lemma 3 tuple: a global of this module, which numba reads as a constant.
LEMMA_SIZE = LEMMA.size


class KernelOptions(NamedTuple):
    """The scalar settings of a run, as the kernel reads them.

    Attributes
    ----------
    dt, touchdown_fraction, fall_hip_height, fall_angle, lag_factor, slope : float
        RK4 step, s; of θm, the angle the stance leg must pass before the ground counts (E8); the biped has fallen
        with the hip below this height above the ground, m, or a link past ± this angle, rad; 1 − exp(−dt/τ) of
        the motors' lag; tan of the ground's slope, uphill positive.
    n_total, control_every, record_every, stop_after_touchdowns, delay_periods : int
        Integration steps of the whole run, per control period (E9) and per stored sample; the touchdown that ends
        the run, just after the exchange (0: none); control periods from a command to the motors (E21).
    rigid_impact, decoupled, nearest_touchdown, blend, ideal_motors, ideal_sensors : bool
        Rigid impact map at touchdown instead of carrying velocities over (E8); u is the generalized force instead
        of T = u through B (E5); a speed change takes effect at the touchdown nearest its start, and the step
        after it is a transition (E17); motors without limit, lag or delay, sensors without noise or quantization.
    torque_limit, sensors : tuple of float
        |T_i| limits, N·m (inf: none); angle and rate noise std (rad, rad/s), angle and rate resolution (E21).
    """

    dt: float
    n_total: int
    control_every: int
    record_every: int
    touchdown_fraction: float
    rigid_impact: bool
    decoupled: bool
    fall_hip_height: float
    fall_angle: float
    stop_after_touchdowns: int
    nearest_touchdown: bool
    blend: bool
    ideal_motors: bool
    torque_limit: tuple
    lag_factor: float
    delay_periods: int
    ideal_sensors: bool
    sensors: tuple
    slope: float


#: Why a run fell (state slot ST_FALL).
FALL_HIP, FALL_STANCE, FALL_TORSO, FALL_SWING = 1, 2, 3, 4
FALL_REASONS = {
    FALL_HIP: "the hip fell below fall_hip_height",
    FALL_STANCE: "the stance leg passed fall_angle_deg",
    FALL_TORSO: "the torso passed fall_angle_deg",
    FALL_SWING: "the swing leg passed fall_angle_deg",
}


@jit(inline=True)
def hip_above_ground(lengths, stance_sin, stance_cos, slope):
    """The hip's height above the ground beneath it, m: the stance foot's step, or its slope.

    Parameters
    ----------
    lengths : tuple of 2 float
        Leg lengths (ℓ1, ℓ3), m.
    stance_sin, stance_cos : float
        sin θ1 and cos θ1.
    slope : float
        tan of the ground's slope (0 on level ground, where this is ℓ1 cos θ1 bit for bit).
    """
    return lengths[0] * stance_cos - slope * (lengths[0] * stance_sin)


@jit(inline=True)
def fall_reason(y, hip_height, fall_hip_height, fall_angle):
    """0, or why the biped has fallen (``FALL_*``): hip below the fall height, or a link past ±fall_angle.

    Parameters
    ----------
    y, hip_height, fall_hip_height, fall_angle
        The state (rad, rad/s), the hip's height above the ground (:func:`hip_above_ground`) and the fall height (m),
        the angle (rad).
    """
    if hip_height < fall_hip_height:
        return FALL_HIP
    if abs(y[0]) > fall_angle:
        return FALL_STANCE
    if abs(y[1]) > fall_angle:
        return FALL_TORSO
    if abs(y[2]) > fall_angle:
        return FALL_SWING
    return 0


@jit(inline=True)
def all_finite(y):
    """Whether every component of the state is finite (False: the run diverged).

    Parameters
    ----------
    y : tuple of 6 float
    """
    for i in range(6):  # noqa: SIM110  (numba compiles no generator expressions)
        if not np.isfinite(y[i]):
            return False
    return True


@jit(inline=True)
def _load(state, at, n):
    """``n`` consecutive slots of the state as a tuple (n a compile-time constant)."""
    if n == 3:
        return (state[at], state[at + 1], state[at + 2])
    return (state[at], state[at + 1], state[at + 2], state[at + 3], state[at + 4], state[at + 5])


@jit(inline=True)
def _store(state, at, values):
    for i in range(len(values)):
        state[at + i] = values[i]


@jit(inline=True)
def next_plan(schedule, omega, t_event, plan, segment, measured, options):
    """The schedule segment and the reference plan of the step that starts at a touchdown (E17).

    With ``nearest_touchdown`` a segment takes effect at the touchdown nearest its start: at a
    touchdown t, the segment in force at t + T/2 (T the period of the step that ends); else
    the segment in force at t. A step that starts a new segment is, with ``blend``, a
    transition step from the measured state to the new gait's end of step.

    Parameters
    ----------
    schedule, omega, options
        As :func:`run_segment` takes them.
    t_event, plan, segment, measured
        Time of the touchdown (s), plan and schedule segment of the step that ends, measured state just after
        the exchange (rad, rad/s).
    """
    new_segment = gait.segment_of_step(schedule, t_event, plan[2], options.nearest_touchdown)
    theta_m, period = schedule[new_segment, 1], schedule[new_segment, 2]
    if options.blend and new_segment != segment:
        return new_segment, gait.blend_plan(theta_m, period, omega, measured)
    return new_segment, gait.step_plan(theta_m, period, omega)


@jit(inline=True)
def through_delay_line(command, delay_line, head):
    """Push a periodic update's command into the delay line and take out the oldest (the new target).

    Returns (target, new head).

    Parameters
    ----------
    command, delay_line, head
        Motor torques (N·m); the commands in flight (updated in place) and the row of the oldest.
    """
    oldest = (delay_line[head, 0], delay_line[head, 1], delay_line[head, 2])
    delay_line[head, 0], delay_line[head, 1], delay_line[head, 2] = command
    return oldest, (head + 1) % delay_line.shape[0]


@jit(inline=True)
def replace_newest(command, delay_line, head):
    """The extra update at a support exchange replaces the newest command in flight (the reference restarted).

    Parameters
    ----------
    command, delay_line, head
        As :func:`through_delay_line` takes them.
    """
    newest = (head - 1) % delay_line.shape[0]
    delay_line[newest, 0], delay_line[newest, 1], delay_line[newest, 2] = command


@jit(inline=True)
def motor_targets(command, options, delay_line, head, periodic, target):
    """Where the motors are driven after an update's ``command``, and the new head: at once, or after the delay line.

    Parameters
    ----------
    command, delay_line, head
        As :func:`through_delay_line` takes them.
    options, periodic, target
        The settings; a periodic update (True) or the extra one at a support exchange; the current target, N·m.
    """
    if options.delay_periods == 0:
        return command, head
    if periodic:
        return through_delay_line(command, delay_line, head)
    replace_newest(command, delay_line, head)
    return target, head


@jit(inline=True)
def command_motors(u, options, delay_line, head, periodic, target, applied, control_force):
    """An update's control law ``u`` as motor commands: (target, applied, control_force, head).

    Ideal motors apply ``u``'s forces at once; real ones keep applying what they did, and are
    driven towards the new target (:func:`motor_targets`) from the next integration step on.

    Parameters
    ----------
    u : tuple of 3 float
        The controllers' outputs u = −G_u Γ, N·m (Eqs. 10 and 16, actuated as E5 reads them).
    options, delay_line, head, periodic, target
        As :func:`motor_targets` takes them.
    applied, control_force : tuple of 3 float
        Motor torques applied and generalized forces on the links, N·m.
    """
    command = control.motor_command(u, options.decoupled, options.torque_limit)
    if options.ideal_motors:
        return command, command, control.ideal_forces(u, options.decoupled), head
    target, head = motor_targets(command, options, delay_line, head, periodic, target)
    return target, applied, control_force, head


@jit(entry=True, nogil=True)
def run_segment(
    plant,
    controller,
    schedule,
    omega,
    options,
    disturbances,
    heights,
    state,
    acc,
    delay_line,
    rng,
    record,
    steps,
    k_stop,
):
    """Advance the closed loop from ``state`` to integration step ``k_stop`` (see the module docstring).

    Parameters
    ----------
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (:data:`mlflc.model.N_PLANT`, layout ``P_*``).
    controller : tuple
        (scaling factors (3, 6), gains G_u (3,), FSC rule table (N, N)).
    schedule : ndarray, shape (k, 3)
        Gait segments [from s, θm rad, T_m s].
    omega : float
        Gait constant, 1/s.
    options : KernelOptions
    disturbances : tuple of 3 ndarray
        See :func:`mlflc.integration.add_disturbance_forces`.
    heights : ndarray, shape (k,)
        Height of each touchdown point in turn above the slope's line through the first stance
        foot, m; empty for heights of 0. A run with heights stops at the last one's touchdown
        (``options.stop_after_touchdowns``).
    state, acc : ndarray
        The run's state (layout :data:`STATE`) and metric accumulators (:data:`mlflc.metrics.ACCUMULATORS`), in place.
    delay_line : ndarray, shape (max(1, delay), 3)
        Motor commands in flight; updated in place.
    rng : ndarray of uint64, shape (1,)
        State of the sensors' random generator; updated in place.
    record, steps : tuple of ndarray
        Buffers of the stored series (:data:`mlflc.schema.RECORDED`) and of the touchdown rows
        (:data:`mlflc.schema.STEP_RECORDED`), filled from row 0.
    k_stop : int
        Stop before this integration step (or earlier: a fall, a divergence, or a full buffer).

    Returns
    -------
    n_recorded, n_steps : int
        Rows written to ``record`` and to ``steps``.
    """
    scaling, gains, table = controller
    dynamics = model.dynamics_constants(plant)
    lengths = (plant[P_L1], plant[P_L3])
    dt = options.dt
    record_capacity = record[0].shape[0]
    steps_capacity = steps[0].shape[0]

    y = _load(state, ST_Y, 6)
    t = state[ST_TIME]
    k = int(state[ST_STEPS_TAKEN])
    step_start = state[ST_STEP_START]
    last_touchdown = state[ST_LAST_TOUCHDOWN]
    foot_x = state[ST_FOOT_X]
    foot_y = state[ST_FOOT_Y]
    next_ground = (options.slope, state[ST_RISE])
    event_before = state[ST_EVENT]
    control_force = _load(state, ST_FORCE, 3)
    target = _load(state, ST_TARGET, 3)
    applied = _load(state, ST_APPLIED, 3)
    surface = _load(state, ST_SURFACE, 3)
    # numba's stubs give an intrinsic's __call__ the typing context it gets when it compiles.
    lemma = to_fixed_tuple(state[ST_LEMMA : ST_LEMMA + LEMMA_SIZE], LEMMA_SIZE)  # type: ignore[call-arg, var-annotated]
    plan = to_fixed_tuple(state[ST_PLAN : ST_PLAN + PLAN_SIZE], PLAN_SIZE)
    segment = int(state[ST_SEGMENT])
    head = int(state[ST_DELAY_HEAD])
    touchdowns = int(state[ST_TOUCHDOWNS])
    status = int(state[ST_STATUS])
    sincos = model.angle_sincos(y[0], y[1], y[2])
    n_rec = 0
    n_steps = 0
    # The next integration steps after which the controller updates and a sample is stored:
    # counted, not divided, per step. An update due when the last segment ended was done then.
    next_control = (k // options.control_every + 1) * options.control_every
    next_record = (k // options.record_every + 1) * options.record_every
    update = state[ST_STARTED] == 0.0  # the first update, at τ = 0
    while True:
        if update and status == COMPLETED and k < max(options.n_total, 1):
            # One control update: measure, the MLFLC, Lemma 3 on the true state, the motors.
            tau = t - step_start
            measured = y if options.ideal_sensors else control.measure(y, options.sensors, rng)
            u, surface, yref = control.control_update(tau, measured, plan, scaling, gains, table)
            g_lower, drift, needed, margin = lemma3.lemma3_terms(
                y, sincos, tau, plan, scaling, gains, dynamics, options.decoupled
            )
            inside = control.inside_boundary_layer(u, gains)
            lemma = lemma_record(g_lower, drift, needed, margin, inside)
            accumulate_control(acc, g_lower, needed, margin, inside)
            target, applied, control_force, head = command_motors(
                u, options, delay_line, head, True, target, applied, control_force
            )
            if state[ST_STARTED] == 0.0:
                # The initial error (E7) and the first sample.
                if not options.ideal_motors:
                    applied = control.driven(applied, target, options.lag_factor)
                start_accumulators(acc, (y[0] - yref[0], y[1] - yref[2], y[2] - yref[4]), applied)
                record_sample(record, 0, 0.0, y, yref, applied, target, surface, (foot_x, foot_y), lemma)
                n_rec = 1
                event_before = integration.touchdown_function(
                    y[0], sincos, lengths, plan[1], options.touchdown_fraction, next_ground
                )
                state[ST_STARTED] = 1.0
        update = False
        if (
            k >= k_stop
            or status != COMPLETED
            or state[ST_STOPPED] != 0.0
            or n_rec == record_capacity
            or n_steps == steps_capacity
        ):
            break  # done, or the caller empties the buffers and calls again
        if not options.ideal_motors:
            applied = control.driven(applied, target, options.lag_factor)
            control_force = control.motor_forces(applied)
        t_next = (k + 1) * dt
        loop = (control_force, dynamics, lengths, last_touchdown, disturbances)
        y_new = integration.rk4_step(t, y, sincos, dt, loop)
        sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
        event_after = integration.touchdown_function(
            y_new[0], sincos_new, lengths, plan[1], options.touchdown_fraction, next_ground
        )

        if event_before < 0.0 and event_after >= 0.0:
            h, y_event = integration.locate_touchdown(
                t, y, sincos, dt, event_before, event_after, loop, plan[1], options.touchdown_fraction, next_ground
            )
            t_event = t + h
            stance_sin, stance_cos = elementary.sincos(y_event[0])
            length = lengths[0] * stance_sin - lengths[1] * elementary.sin(y_event[2])
            y = integration.exchange_support(y_event, plant, options.rigid_impact)
            measured = y if options.ideal_sensors else control.measure(y, options.sensors, rng)
            segment, plan = next_plan(schedule, omega, t_event, plan, segment, measured, options)
            rise = options.slope * length + next_ground[1]
            record_step(
                steps,
                n_steps,
                t_event,
                step_start,
                length,
                rise,
                y_event[0],
                hip_above_ground(lengths, stance_sin, stance_cos, options.slope),
                y,
                segment,
                plan[0],
            )
            n_steps += 1
            touchdowns += 1
            foot_x += length
            foot_y += rise
            # The step of the touchdown point after next; past the last height the run stops here.
            if touchdowns < heights.shape[0]:
                next_ground = (options.slope, heights[touchdowns] - heights[touchdowns - 1])
            step_start = t_event
            last_touchdown = t_event
            if touchdowns == options.stop_after_touchdowns:
                t = t_event
                state[ST_STOPPED] = 1.0
                break
            # The reference restarts: one more control update, then the rest of the step in the
            # new support frame.
            sincos = model.angle_sincos(y[0], y[1], y[2])
            u, surface, _ = control.control_update(0.0, measured, plan, scaling, gains, table)
            target, applied, control_force, head = command_motors(
                u, options, delay_line, head, False, target, applied, control_force
            )
            if not options.ideal_motors:
                if options.lag_factor >= 1.0:
                    applied = target
                control_force = control.motor_forces(applied)
            y_new = integration.rk4_substep(
                t_event, y, sincos, dt - h, (control_force, dynamics, lengths, last_touchdown, disturbances)
            )
            sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
            event_after = integration.touchdown_function(
                y_new[0], sincos_new, lengths, plan[1], options.touchdown_fraction, next_ground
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
            accumulate(acc, control.tracking_error(y, yref), applied, (y[3], y[4], y[5]), t, dt, options.torque_limit)
            reason = fall_reason(
                y,
                hip_above_ground(lengths, sincos[0], sincos[1], options.slope),
                options.fall_hip_height,
                options.fall_angle,
            )
            if reason:
                state[ST_FALL] = reason
                status = FELL

        if k == next_record:
            next_record += options.record_every
            record_sample(record, n_rec, t, y, yref, applied, target, surface, (foot_x, foot_y), lemma)
            n_rec += 1
        elif status != COMPLETED or k == options.n_total:
            record_sample(record, n_rec, t, y, yref, applied, target, surface, (foot_x, foot_y), lemma)
            n_rec += 1
        if k == next_control:
            update = True
            next_control += options.control_every

    _store(state, ST_Y, y)
    state[ST_TIME] = t
    state[ST_STEPS_TAKEN] = k
    state[ST_STEP_START] = step_start
    state[ST_LAST_TOUCHDOWN] = last_touchdown
    state[ST_FOOT_X] = foot_x
    state[ST_FOOT_Y] = foot_y
    state[ST_RISE] = next_ground[1]
    state[ST_EVENT] = event_before
    _store(state, ST_FORCE, control_force)
    _store(state, ST_TARGET, target)
    _store(state, ST_APPLIED, applied)
    _store(state, ST_SURFACE, surface)
    _store(state, ST_LEMMA, lemma)
    _store(state, ST_PLAN, plan)
    state[ST_SEGMENT] = segment
    state[ST_DELAY_HEAD] = head
    state[ST_TOUCHDOWNS] = touchdowns
    state[ST_STATUS] = status
    return n_rec, n_steps
