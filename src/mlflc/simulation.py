"""Closed-loop simulation: the compiled kernel, run in segments, and the Python entry points.

The kernel (:func:`run_segment`) takes plain arrays and tuples and runs the closed loop as
compiled code, one segment of integration steps per call; everything it needs to go on is
in its ``state`` and accumulator arrays, so a run cut into segments is the same run:

* the MLFLC of :mod:`mlflc.fuzzy` as a zero-order hold updated every ``control_period``
  (default 1 ms, E9), and once more at each support exchange, when the reference restarts;
* actuation (E5): ``decoupled`` applies the output u_l = −G_l,u Γ_l as the generalized force
  on link l (motor torques T = B⁻¹u); ``paper`` uses T = u through B as printed, which
  pushes the swing leg along its own error and falls;
* fixed-step RK4 with step ``dt`` (default 1e-4 s) on the six state scalars;
* touchdown (E8, E12): once the stance leg has passed ``touchdown_fraction``·θm and with the
  swing foot ahead of the stance foot, a swing foot at or below the ground ends the step
  (:func:`touchdown_function`). The crossing time is found inside the RK4 step
  (:func:`locate_touchdown`), the legs are swapped — with velocities carried over
  (``impact: none``, as the paper) or through the rigid impact map (``rigid``) — and the
  rest of the step is integrated in the new support frame;
* disturbances: touchdown ground reactions on the trailing foot, joint torque pulses,
  horizontal pushes at the hip (a payload changes the plant before the run);
* a fall (hip below ``fall_hip_height`` or a link past ±``fall_angle``) or a non-finite
  state ends the run;
* the metrics' integrals and extrema (:func:`mlflc.metrics.accumulate`) at every
  integration step, so thinning the stored series (``record_every``) never changes them.

The Python side (:func:`run_experiment`) calls the kernel segment after segment (about one
simulated second each), hands each segment's stored rows to a *sink* (in memory for
:func:`simulate`, the HDF5 file for ``mlflc run``), so memory does not grow with the
duration, and a progress callback or Ctrl-C acts between segments.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import fuzzy, gait, metrics, model
from ._jit import jit
from .metrics import accumulate, start_accumulators
from .model import P_L1, P_L3
from .status import MOTORS, RunStatus

COMPLETED = int(RunStatus.COMPLETED)
FELL = int(RunStatus.FELL)
DIVERGED = int(RunStatus.DIVERGED)

#: Illinois iterations and tolerances that locate a touchdown inside an integration step.
TOUCHDOWN_MAX_ITERATIONS = 60
TOUCHDOWN_EVENT_TOLERANCE = 1e-13  # |touchdown function|, rad or m
TOUCHDOWN_TIME_TOLERANCE = 1e-15  # width of the bracket, s

#: Simulated time per kernel call, s: short enough for a responsive Ctrl-C and progress bar
#: (a few milliseconds of wall time), long enough that calling costs nothing.
SEGMENT_SECONDS = 1.0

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
N_STATE = ST_STARTED + 1

#: Stored series, in the order of the kernel's record tuple, and their widths.
SERIES = (("time", 0), ("q", 3), ("qd", 3), ("q_ref", 3), ("qd_ref", 3), ("torque", 3), ("surface", 3),
          ("stance_foot", 2))
#: Per-touchdown rows, in the order of the kernel's steps tuple.
STEP_FIELDS = ("time", "duration", "length", "stance_angle", "hip_height")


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


# ----------------------------------------------------------------------------- kernel helpers


@jit(inline=True)
def add_disturbance_forces(force, t, sincos, lengths, last_touchdown, disturbances):
    """``force`` (generalized forces on θ1, θ2, θ3, N·m) plus those of the disturbances at time t.

    ``disturbances`` is (touchdown forces (k, 3): [Fx, Fy, duration] on the swing foot after
    each touchdown; torque pulses (k, 4): [motor, start, duration, torque]; pushes (k, 3):
    [start, duration, Fx] at the hip). Forces enter by virtual work, Jᵀ F; a motor torque
    through the column of B (E1).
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
def stage_accelerations(t, sincos, w1, w2, w3, control_force, dynamics, lengths, last_touchdown, disturbances):
    """θ̈ at one RK4 stage: control plus disturbance forces through the dynamics of E1."""
    f1, f2, f3 = add_disturbance_forces(control_force, t, sincos, lengths, last_touchdown, disturbances)
    return model.accelerations_sincos(sincos, w1, w2, w3, f1, f2, f3, dynamics)


@jit(inline=True)
def rk4_step(t, y, sincos, h, control_force, dynamics, lengths, last_touchdown, disturbances):
    """One classical RK4 step of length h from (t, y), y = (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3).

    ``sincos`` is :func:`mlflc.model.angle_sincos` of y's angles (already known to the caller).
    The control force is held over the step (zero-order hold); disturbances are evaluated
    at each stage's time.
    """
    q1, q2, q3, w1, w2, w3 = y
    hh = 0.5 * h
    a1, b1, c1 = stage_accelerations(t, sincos, w1, w2, w3, control_force, dynamics, lengths, last_touchdown,
                                     disturbances)
    v1, u1, z1 = w1 + hh * a1, w2 + hh * b1, w3 + hh * c1
    a2, b2, c2 = stage_accelerations(t + hh, model.angle_sincos(q1 + hh * w1, q2 + hh * w2, q3 + hh * w3),
                                     v1, u1, z1, control_force, dynamics, lengths, last_touchdown, disturbances)
    v2, u2, z2 = w1 + hh * a2, w2 + hh * b2, w3 + hh * c2
    a3, b3, c3 = stage_accelerations(t + hh, model.angle_sincos(q1 + hh * v1, q2 + hh * u1, q3 + hh * z1),
                                     v2, u2, z2, control_force, dynamics, lengths, last_touchdown, disturbances)
    v3, u3, z3 = w1 + h * a3, w2 + h * b3, w3 + h * c3
    a4, b4, c4 = stage_accelerations(t + h, model.angle_sincos(q1 + h * v2, q2 + h * u2, q3 + h * z2),
                                     v3, u3, z3, control_force, dynamics, lengths, last_touchdown, disturbances)
    s = h / 6.0
    return (
        q1 + s * (w1 + 2.0 * v1 + 2.0 * v2 + v3),
        q2 + s * (w2 + 2.0 * u1 + 2.0 * u2 + u3),
        q3 + s * (w3 + 2.0 * z1 + 2.0 * z2 + z3),
        w1 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        w2 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
        w3 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4),
    )


@jit(inline=True)
def touchdown_function(stance_angle, sincos, lengths, theta_m, fraction):
    """E8's touchdown test as one continuous function: touchdown is where it reaches 0 from below (E12).

    min(θ1 − fraction·θm, swing-foot x, −swing-foot height), relative to the stance foot: the
    ground counts once the stance leg has passed fraction·θm with the swing foot ahead, and
    then a foot at or below the ground is down — also one that scuffed below it while the
    ground did not count yet.
    """
    s1, c1, _s2, _c2, s3, c3 = sincos
    l1, l3 = lengths
    ahead = l1 * s1 - l3 * s3
    height = l1 * c1 - l3 * c3
    return min(stance_angle - fraction * theta_m, ahead, -height)


@jit(inline=True)
def locate_touchdown(t, y, sincos, dt, event_before, event_after, control_force, dynamics, lengths,
                     last_touchdown, disturbances, theta_m, fraction):
    """Where inside the step (t, t + dt] the touchdown function crosses zero: Illinois iteration.

    Returns
    -------
    h : float
        Time from t to the crossing, s.
    y_event : tuple of 6 float
        The state there (integrated from y over h).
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
        y_event = rk4_step(t, y, sincos, h, control_force, dynamics, lengths, last_touchdown, disturbances)
        f = touchdown_function(y_event[0], model.angle_sincos(y_event[0], y_event[1], y_event[2]), lengths,
                               theta_m, fraction)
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
    """The state in the new support frame: θ1 ↔ θ3 with their rates, after the impact map if rigid (E8)."""
    w1, w2, w3 = y[3], y[4], y[5]
    if rigid_impact:
        post = model.rigid_impact(np.array([y[0], y[1], y[2]]), np.array([w1, w2, w3]), plant)
        w1, w2, w3 = post[0], post[1], post[2]
    return (y[2], y[1], y[0], w3, w2, w1)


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


@jit(inline=True)
def has_fallen(y, hip_height, fall_hip_height, fall_angle):
    """Hip below the fall height, or a link past ±fall_angle from the vertical."""
    return (hip_height < fall_hip_height or abs(y[0]) > fall_angle or abs(y[1]) > fall_angle
            or abs(y[2]) > fall_angle)


@jit(inline=True)
def all_finite(y):
    for i in range(6):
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
def record_step(steps, n, t_event, step_start, length, stance_angle, hip_height):
    s_time, s_duration, s_length, s_stance, s_hip = steps
    s_time[n] = t_event
    s_duration[n] = t_event - step_start
    s_length[n] = length
    s_stance[n] = stance_angle
    s_hip[n] = hip_height


@jit(inline=True)
def _load3(state, at):
    return state[at], state[at + 1], state[at + 2]


@jit(inline=True)
def _store(state, at, values):
    for i in range(len(values)):
        state[at + i] = values[i]


# ----------------------------------------------------------------------------- the kernel


@jit(nogil=True)
def run_segment(dynamics, plant, controller, schedule, omega, options, disturbances, state, acc, record, steps,
                k_stop):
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
        See :func:`add_disturbance_forces`.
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
    plan = (state[ST_PLAN], state[ST_PLAN + 1], state[ST_PLAN + 2], state[ST_PLAN + 3], state[ST_PLAN + 4],
            state[ST_PLAN + 5], state[ST_PLAN + 6], state[ST_PLAN + 7])
    touchdowns = int(state[ST_TOUCHDOWNS])
    status = int(state[ST_STATUS])
    sincos = model.angle_sincos(y[0], y[1], y[2])
    n_rec = 0
    n_steps = 0

    if state[ST_STARTED] == 0.0:
        # The initial error (E7), the first control update (τ = 0) and the first sample.
        yref = gait.reference_state(0.0, plan)
        start_accumulators(acc, (y[0] - yref[0], y[1] - yref[2], y[2] - yref[4]))
        control_force, torque, surface, yref = control_update(0.0, y, plan, scaling, gains, table,
                                                              options.decoupled)
        record_sample(record, 0, 0.0, y, yref, torque, surface, foot_x)
        n_rec = 1
        event_before = touchdown_function(y[0], sincos, lengths, plan[0], options.touchdown_fraction)
        state[ST_STARTED] = 1.0

    # The next integration steps that update the controller (at the top of a step, from
    # k = control_every on) and store a sample (after a step): counted, not divided, per step.
    next_control = max(options.control_every, -(-k // options.control_every) * options.control_every)
    next_record = (k // options.record_every + 1) * options.record_every
    while k < k_stop and status == COMPLETED:
        if k == next_control:
            control_force, torque, surface, _ = control_update(t - step_start, y, plan, scaling, gains, table,
                                                               options.decoupled)
            next_control += options.control_every
        t_next = (k + 1) * dt
        y_new = rk4_step(t, y, sincos, dt, control_force, dynamics, lengths, last_touchdown, disturbances)
        sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
        event_after = touchdown_function(y_new[0], sincos_new, lengths, plan[0], options.touchdown_fraction)

        if event_before < 0.0 and event_after >= 0.0:
            h, y_event = locate_touchdown(t, y, sincos, dt, event_before, event_after, control_force, dynamics,
                                          lengths, last_touchdown, disturbances, plan[0],
                                          options.touchdown_fraction)
            t_event = t + h
            length = lengths[0] * np.sin(y_event[0]) - lengths[1] * np.sin(y_event[2])
            if n_steps < steps_capacity:
                record_step(steps, n_steps, t_event, step_start, length, y_event[0],
                            lengths[0] * np.cos(y_event[0]))
                n_steps += 1
            touchdowns += 1
            y = exchange_support(y_event, plant, options.rigid_impact)
            foot_x += length
            step_start = t_event
            last_touchdown = t_event
            segment = gait.segment_at(schedule, t_event)
            plan = gait.step_plan(schedule[segment, 1], schedule[segment, 2], omega)
            control_force, torque, surface, _ = control_update(0.0, y, plan, scaling, gains, table,
                                                               options.decoupled)
            # The rest of the step in the new support frame.
            sincos = model.angle_sincos(y[0], y[1], y[2])
            y_new = rk4_step(t_event, y, sincos, dt - h, control_force, dynamics, lengths, last_touchdown,
                             disturbances)
            sincos_new = model.angle_sincos(y_new[0], y_new[1], y_new[2])
            event_after = touchdown_function(y_new[0], sincos_new, lengths, plan[0], options.touchdown_fraction)

        event_before = event_after
        y = y_new
        sincos = sincos_new
        t = t_next
        k += 1
        yref = gait.reference_state(t - step_start, plan)

        if not all_finite(y):
            status = DIVERGED
        else:
            accumulate(acc, tracking_error(y, yref), torque, (y[3], y[4], y[5]), t, dt)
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


# ----------------------------------------------------------------------------- Python side


@dataclass
class SimulationResult:
    """Everything one run produced: series in the current support frame, steps, metrics.

    Attributes
    ----------
    status : str
        ``completed`` | ``fell`` | ``diverged``.
    time : ndarray (n,)
        s.
    q, qd, q_ref, qd_ref : ndarray (n, 3)
        [stance, torso, swing] angles (rad) and rates (rad/s), actual and desired.
    torque : ndarray (n, 3)
        Motor torques [ankle, hip–torso, hip–swing], N·m (held values of the ZOH).
    surface : ndarray (n, 3)
        Switching-surface values S_l = Σ_j G_l,j x_j.
    stance_foot, hip, torso_com, swing_foot : ndarray (n, 2)
        World positions, m.
    steps : dict of ndarray
        ``time``, ``duration``, ``length``, ``stance_angle``, ``hip_height``, one row per touchdown.
    design : dict of ndarray
        ``poles_re``, ``poles_im``, ``char_poly``, ``scaling_factors``, ``gains``.
    metrics : dict
        See :mod:`mlflc.metrics`.
    experiment : mlflc.config.Experiment
        The resolved experiment.
    """

    status: str
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    torque: np.ndarray
    surface: np.ndarray
    stance_foot: np.ndarray
    hip: np.ndarray
    torso_com: np.ndarray
    swing_foot: np.ndarray
    steps: dict
    design: dict
    metrics: dict
    experiment: object = field(repr=False)


@dataclass
class KernelInputs:
    """The plain arrays the kernel takes, built from an experiment (config never reaches compiled code)."""

    plant: np.ndarray
    dynamics: tuple
    scaling: np.ndarray
    gains: np.ndarray
    table: np.ndarray
    schedule: np.ndarray
    omega: float
    options: KernelOptions
    y0: np.ndarray
    disturbances: tuple

    @property
    def controller(self) -> tuple:
        return (self.scaling, self.gains, self.table)


def plant_with_payload(experiment):
    """The plant array, with any ``payload`` disturbances merged into the torso."""
    plant = experiment.robot.to_array()
    for d in experiment.disturbances:
        if d.type != "payload":
            continue
        m2, l2, i2 = plant[model.P_M2], plant[model.P_L2], plant[model.P_I2]
        at = l2 if d.position is None else d.position
        m_new = m2 + d.mass_kg
        com = (m2 * l2 + d.mass_kg * at) / m_new
        plant[model.P_I2] = i2 + m2 * (l2 - com) ** 2 + d.mass_kg * (at - com) ** 2
        plant[model.P_M2] = m_new
        plant[model.P_L2] = com
    return plant


def kernel_inputs(experiment) -> KernelInputs:
    """Translate a validated experiment into the kernel's arrays."""
    sim = experiment.simulation
    ctrl = experiment.controller
    plant = plant_with_payload(experiment)
    omega = gait.stance_frequency(plant) if experiment.gait.omega == "model" else float(experiment.gait.omega)
    schedule = np.array(
        [[s.start, np.radians(s.theta_m_deg), s.T_m] for s in experiment.gait.schedule], dtype=float
    )
    yref = gait.reference_state(0.0, gait.step_plan(schedule[0, 1], schedule[0, 2], omega))
    y0 = np.concatenate([np.array(yref[0::2]) + np.radians(sim.initial_offset_deg),
                         np.array(yref[1::2]) + np.radians(sim.initial_rate_offset_deg_s)])
    g = experiment.robot.g
    touchdown, pulses, pushes = [], [], []
    for d in experiment.disturbances:
        if d.type == "touchdown_force":
            direction = np.array(d.direction if d.direction is not None else [0.0, 1.0], dtype=float)
            force = d.mass_kg * g * direction / np.linalg.norm(direction)
            touchdown.append([force[0], force[1], d.duration])
        elif d.type == "torque_pulse":
            pulses.append([MOTORS.index(d.joint), d.start, d.duration, d.torque])
        elif d.type == "push":
            pushes.append([d.start, d.duration, d.force])
    return KernelInputs(
        plant=plant,
        dynamics=model.dynamics_constants(plant),
        scaling=np.ascontiguousarray(ctrl.design_matrix()),
        gains=np.array(ctrl.gains, dtype=float),
        table=fuzzy.rule_table(fuzzy.output_levels(ctrl.labels, ctrl.output_levels)),
        schedule=schedule,
        omega=omega,
        options=KernelOptions(
            dt=float(sim.dt),
            n_total=int(sim.n_steps),
            control_every=int(sim.control_every),
            record_every=int(sim.record_every),
            touchdown_fraction=float(sim.touchdown_fraction),
            rigid_impact=sim.impact == "rigid",
            decoupled=ctrl.actuation == "decoupled",
            fall_hip_height=float(sim.fall_hip_height),
            fall_angle=float(np.radians(sim.fall_angle_deg)),
        ),
        y0=y0,
        disturbances=(np.array(touchdown, dtype=float).reshape(-1, 3), np.array(pulses, dtype=float).reshape(-1, 4),
                      np.array(pushes, dtype=float).reshape(-1, 3)),
    )


def initial_state(inputs: KernelInputs) -> np.ndarray:
    """The kernel state at t = 0: the start y0, the first segment's step plan, no touchdown yet."""
    state = np.zeros(N_STATE)
    state[ST_Y:ST_Y + 6] = inputs.y0
    state[ST_LAST_TOUCHDOWN] = -1.0
    state[ST_PLAN:ST_PLAN + gait.PLAN_SIZE] = gait.step_plan(inputs.schedule[0, 1], inputs.schedule[0, 2],
                                                           inputs.omega)
    state[ST_STATUS] = COMPLETED
    return state


def record_buffers(rows: int) -> tuple:
    """Empty buffers for ``rows`` stored samples, in the order of :data:`SERIES`."""
    return tuple(np.zeros(rows) if width == 0 else np.zeros((rows, width)) for _, width in SERIES)


def step_buffers(rows: int) -> tuple:
    return tuple(np.zeros(rows) for _ in STEP_FIELDS)


class MemorySink:
    """Collects the stored series and touchdown rows of a run in memory (for :func:`simulate`)."""

    def __init__(self):
        self._series: list[dict] = []
        self._steps: list[dict] = []

    def append_series(self, chunk: dict) -> None:
        self._series.append({k: v.copy() for k, v in chunk.items()})

    def append_steps(self, rows: dict) -> None:
        self._steps.append({k: v.copy() for k, v in rows.items()})

    def series(self) -> dict:
        names = [name for name, _ in SERIES] + ["hip", "torso_com", "swing_foot"]
        empty = {name: np.zeros((0,) if width == 0 else (0, width)) for name, width in SERIES}
        empty.update({name: np.zeros((0, 2)) for name in ("hip", "torso_com", "swing_foot")})
        return {name: np.concatenate([c[name] for c in self._series]) if self._series else empty[name]
                for name in names}

    def steps(self) -> dict:
        return {name: np.concatenate([c[name] for c in self._steps]) if self._steps else np.zeros(0)
                for name in STEP_FIELDS}


def _segment_steps(options: KernelOptions, recording: bool) -> int:
    """Integration steps per kernel call: about :data:`SEGMENT_SECONDS`, a whole number of stored samples."""
    per_segment = max(1, int(round(SEGMENT_SECONDS / options.dt)))
    if recording:
        per_segment = max(options.record_every, per_segment // options.record_every * options.record_every)
    return per_segment


def run_kernel(inputs: KernelInputs, sink=None, progress=None) -> dict:
    """Run the kernel segment by segment, handing the stored rows to ``sink``.

    Parameters
    ----------
    inputs : KernelInputs
    sink : object, optional
        Anything with ``append_series(chunk)`` and ``append_steps(rows)`` (a
        :class:`MemorySink`, :class:`mlflc.results.RunWriter`); None keeps no series (sweeps:
        metrics only).
    progress : callable, optional
        Called after each segment with the simulated time reached, s.

    Returns
    -------
    dict
        ``status`` (str), ``n_touchdowns``, ``n_integrated`` (RK4 steps; a located touchdown
        counts its step once), ``t_end`` (s), ``accumulators``, ``hip_x`` (first and last
        world x of the hip, m), ``wall_time`` (the kernel's own time, s: compiling or loading
        the cached machine code happens in a call before the clock starts).
    """
    options = inputs.options
    if sink is None:
        # Nothing is stored: a sample only at the very end (and where the run stops).
        options = options._replace(record_every=max(options.n_total, 1))
    per_segment = _segment_steps(options, sink is not None)
    rows = per_segment // options.record_every + 2 if sink is not None else 4
    record = record_buffers(rows)
    steps = step_buffers(max(64, int(4 * per_segment * options.dt / float(inputs.schedule[:, 2].min())) + 8))
    state = initial_state(inputs)
    acc = metrics.new_accumulators()
    arguments = (inputs.dynamics, inputs.plant, inputs.controller, inputs.schedule, inputs.omega, options,
                 inputs.disturbances)
    run_segment(*arguments, state.copy(), acc.copy(), record, steps, 0)  # load (or compile) the machine code
    hip_start = _hip_x(state, inputs.plant)
    wall = 0.0
    k = 0
    while True:
        start = time.perf_counter()
        n_rec, n_steps = run_segment(*arguments, state, acc, record, steps, min(options.n_total, k + per_segment))
        wall += time.perf_counter() - start
        k = int(state[ST_STEPS_TAKEN])
        if sink is not None:
            if n_rec:
                chunk = {name: buffer[:n_rec] for (name, _), buffer in zip(SERIES, record)}
                chunk["hip"], chunk["torso_com"], chunk["swing_foot"] = model.world_points(
                    chunk["q"], chunk["stance_foot"], inputs.plant)
                sink.append_series(chunk)
            if n_steps:
                sink.append_steps({name: buffer[:n_steps] for name, buffer in zip(STEP_FIELDS, steps)})
        finished = k >= options.n_total or state[ST_STATUS] != COMPLETED
        if progress is not None:
            progress(state[ST_TIME])
        if finished:
            break
    return {
        "status": RunStatus(int(state[ST_STATUS])).label,
        "n_touchdowns": int(state[ST_TOUCHDOWNS]),
        "n_integrated": k,
        "t_end": float(state[ST_TIME]),
        "accumulators": acc,
        "hip_x": (hip_start, _hip_x(state, inputs.plant)),
        "wall_time": wall,
    }


def _hip_x(state, plant) -> float:
    """World x of the hip in ``state`` (as :func:`mlflc.model.world_points` computes it)."""
    hip, _, _ = model.world_points(state[None, ST_Y:ST_Y + 3].copy(), np.array([[state[ST_FOOT_X], 0.0]]), plant)
    return float(hip[0, 0])


def design_record(experiment) -> dict:
    """The ``/design`` group: poles, characteristic polynomial, scaling factors, gains."""
    from . import design

    ctrl = experiment.controller
    if ctrl.poles is not None:
        poles = np.array(ctrl.poles, dtype=complex)
        char_poly = design.characteristic_polynomial(poles)
    else:
        poles = np.full(5, np.nan + 0j)
        char_poly = np.full(6, np.nan)
    return {
        "poles_re": poles.real.copy(),
        "poles_im": poles.imag.copy(),
        "char_poly": char_poly,
        "scaling_factors": ctrl.design_matrix(),
        "gains": np.array(ctrl.gains, dtype=float),
    }


def run_experiment(experiment, sink=None, progress=None):
    """Run one experiment through the kernel: the pipeline shared by :func:`simulate`, ``mlflc run`` and sweeps.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    sink, progress
        As for :func:`run_kernel`.

    Returns
    -------
    raw : dict
        From :func:`run_kernel`.
    values : dict
        The metrics (:func:`mlflc.metrics.compute`).
    """
    raw = run_kernel(kernel_inputs(experiment), sink, progress)
    return raw, metrics.compute(raw, experiment)


def simulate(experiment, record=True) -> SimulationResult:
    """Run one experiment through the compiled closed loop.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        A validated experiment (see :func:`mlflc.load_config`).
    record : bool, optional
        Keep the time series (thinned by ``simulation.record_every``); metrics are complete
        either way.

    Returns
    -------
    SimulationResult

    References
    ----------
    Tu & Lee (2004), Figs. 5 and 7–14; ``docs/paper-notes.md`` E5, E8, E9, E12.
    """
    sink = MemorySink() if record else None
    raw, values = run_experiment(experiment, sink)
    s = sink.series() if sink is not None else MemorySink().series()
    return SimulationResult(
        status=raw["status"],
        time=s["time"], q=s["q"], qd=s["qd"], q_ref=s["q_ref"], qd_ref=s["qd_ref"],
        torque=s["torque"], surface=s["surface"], stance_foot=s["stance_foot"],
        hip=s["hip"], torso_com=s["torso_com"], swing_foot=s["swing_foot"],
        steps=sink.steps() if sink is not None else MemorySink().steps(),
        design=design_record(experiment),
        metrics=values,
        experiment=experiment,
    )
