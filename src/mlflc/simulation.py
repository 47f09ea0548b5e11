"""Closed-loop simulation: the compiled kernel and the Python entry point.

The kernel (:func:`run_kernel`) takes plain arrays and runs the whole closed loop as
compiled code:

* fixed-step RK4 with step ``dt`` (default 1e-4 s);
* the MLFLC of :mod:`mlflc.fuzzy` as a zero-order hold updated every ``control_period``
  (default 1 ms, E9), and once more at each support exchange, when the reference restarts;
* actuation (E5): ``decoupled`` applies the output u_l = −G_l,u Γ_l as the generalized force
  on link l (motor torques T = B⁻¹u); ``paper`` uses T = u through B as printed, which
  pushes the swing leg along its own error and falls;
* touchdown (E8): once the stance leg has passed ``touchdown_fraction``·θm and with the
  swing foot ahead of the stance foot, a swing foot at or below the ground ends the step
  (:func:`touchdown_function`). The crossing time is found inside the RK4 step (Illinois
  iteration on the re-integrated step), the legs are swapped — with velocities carried over (``impact: none``,
  as the paper) or through the rigid impact map (``rigid``) — and the rest of the step is
  integrated in the new support frame;
* disturbances: touchdown ground reactions on the trailing foot, joint torque pulses,
  horizontal pushes at the hip (a payload changes the plant before the run);
* a fall (hip below ``fall_hip_height`` or a link past ±``fall_angle``) or a non-finite
  state ends the run;
* the metrics' integrals (∫x_i² dt, ∫T_i² dt, motor work) and extrema accumulate at every
  integration step, so thinning the stored series (``record_every``) never changes them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

FAST = {"contract", "arcp", "nsz", "reassoc"}

from . import fuzzy, gait, model
from .model import P_L1, P_L3

STATUS_COMPLETED, STATUS_FELL, STATUS_DIVERGED = 0, 1, 2
STATUS_NAMES = ("completed", "fell", "diverged")
JOINTS = ("ankle", "hip_torso", "hip_swing")

# Layout of the scalar accumulator vector of the kernel.
ACC_ENERGY, ACC_RISE90, ACC_RISE10, ACC_E0 = 0, 1, 4, 7
N_ACC = 10


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _generalized_force(t, q1, q3, control_force, plant, t_touchdown, touchdown_forces, pulses, pushes):
    """Control plus disturbance generalized forces on (θ1, θ2, θ3) at time t."""
    f1 = control_force[0]
    f2 = control_force[1]
    f3 = control_force[2]
    if touchdown_forces.shape[0] > 0 or pushes.shape[0] > 0:
        l1 = plant[P_L1]
        l3 = plant[P_L3]
        s1 = np.sin(q1)
        c1 = np.cos(q1)
        for k in range(touchdown_forces.shape[0]):
            if t_touchdown >= 0.0 and t - t_touchdown < touchdown_forces[k, 2]:
                fx = touchdown_forces[k, 0]
                fy = touchdown_forces[k, 1]
                # Force on the swing foot: generalized forces J_swingᵀ F.
                f1 += l1 * c1 * fx - l1 * s1 * fy
                f3 += -l3 * np.cos(q3) * fx + l3 * np.sin(q3) * fy
        for k in range(pushes.shape[0]):
            if pushes[k, 0] <= t < pushes[k, 0] + pushes[k, 1]:
                f1 += l1 * c1 * pushes[k, 2]
    for k in range(pulses.shape[0]):
        if pulses[k, 1] <= t < pulses[k, 1] + pulses[k, 2]:
            tau = pulses[k, 3]
            j = int(pulses[k, 0])
            # Column j of B (E1).
            if j == 0:
                f1 += tau
            elif j == 1:
                f1 -= tau
                f2 += tau
            else:
                f2 += tau
                f3 -= tau
    return f1, f2, f3


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _accel(t, q1, q2, q3, w1, w2, w3, control_force, plant, constants, t_touchdown, touchdown_forces, pulses,
           pushes):
    f1, f2, f3 = _generalized_force(t, q1, q3, control_force, plant, t_touchdown, touchdown_forces, pulses, pushes)
    return model.accelerations_with(q1, q2, q3, w1, w2, w3, f1, f2, f3, constants)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def rk4_step(t, y, h, out, control_force, plant, t_touchdown, touchdown_forces, pulses, pushes):
    """One classical RK4 step of length h from (t, y) into ``out``, y = [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3]."""
    q1, q2, q3, w1, w2, w3 = y[0], y[1], y[2], y[3], y[4], y[5]
    hh = 0.5 * h
    k = model.dynamics_constants(plant)
    a1, b1, c1 = _accel(t, q1, q2, q3, w1, w2, w3, control_force, plant, k, t_touchdown, touchdown_forces, pulses,
                        pushes)
    v1, u1, z1 = w1 + hh * a1, w2 + hh * b1, w3 + hh * c1
    a2, b2, c2 = _accel(t + hh, q1 + hh * w1, q2 + hh * w2, q3 + hh * w3, v1, u1, z1,
                        control_force, plant, k, t_touchdown, touchdown_forces, pulses, pushes)
    v2, u2, z2 = w1 + hh * a2, w2 + hh * b2, w3 + hh * c2
    a3, b3, c3 = _accel(t + hh, q1 + hh * v1, q2 + hh * u1, q3 + hh * z1, v2, u2, z2,
                        control_force, plant, k, t_touchdown, touchdown_forces, pulses, pushes)
    v3, u3, z3 = w1 + h * a3, w2 + h * b3, w3 + h * c3
    a4, b4, c4 = _accel(t + h, q1 + h * v2, q2 + h * u2, q3 + h * z2, v3, u3, z3,
                        control_force, plant, k, t_touchdown, touchdown_forces, pulses, pushes)
    s = h / 6.0
    out[0] = q1 + s * (w1 + 2.0 * v1 + 2.0 * v2 + v3)
    out[1] = q2 + s * (w2 + 2.0 * u1 + 2.0 * u2 + u3)
    out[2] = q3 + s * (w3 + 2.0 * z1 + 2.0 * z2 + z3)
    out[3] = w1 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    out[4] = w2 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    out[5] = w3 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def touchdown_function(y, plant, theta_m, fraction):
    """E8's touchdown test as one continuous function: touchdown is where it reaches 0 from below.

    min(θ1 − fraction·θm, swing-foot x, −swing-foot height), relative to the stance foot: the
    ground counts once the stance leg has passed fraction·θm with the swing foot ahead, and
    then a foot at or below the ground is down — also one that scuffed below it while the
    ground did not count yet.
    """
    ahead = plant[P_L1] * np.sin(y[0]) - plant[P_L3] * np.sin(y[2])
    height = plant[P_L1] * np.cos(y[0]) - plant[P_L3] * np.cos(y[2])
    return min(y[0] - fraction * theta_m, ahead, -height)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _first_crossing(acc, slot, level, before, after, t, dt):
    """Record (once) the time |error| first falls to ``level``, interpolated within the step."""
    if np.isnan(acc[slot]) and after <= level:
        w = (before - level) / (before - after) if before != after else 1.0
        acc[slot] = t - dt + w * dt


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _control(tau, y, coeff, yref, error, scaling, gains, table, scratch, decoupled, u, control_force, torque, surface):
    """ZOH controller update: x = Y − Y_d, u = −G_u Γ(x), mapped to forces and motor torques."""
    gait.reference_state(tau, coeff, yref)
    for i in range(3):
        error[2 * i] = y[i] - yref[2 * i]
        error[2 * i + 1] = y[3 + i] - yref[2 * i + 1]
    fuzzy.mlflc_update(error, scaling, gains, table, scratch[0], scratch[1], u, surface)
    if decoupled:
        # u is the generalized force on each link; T = B⁻¹ u (E5).
        control_force[0] = u[0]
        control_force[1] = u[1]
        control_force[2] = u[2]
        torque[2] = -u[2]
        torque[1] = u[1] + u[2]
        torque[0] = u[0] + u[1] + u[2]
    else:
        # As printed: T = −G_u Γ enters through B.
        torque[0] = u[0]
        torque[1] = u[1]
        torque[2] = u[2]
        control_force[0] = u[0] - u[1]
        control_force[1] = u[1] + u[2]
        control_force[2] = -u[2]


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _record(n, t, y, yref, torque, surface, foot_x, rec_time, rec_q, rec_qd, rec_qref, rec_qdref, rec_torque,
            rec_surface, rec_foot):
    """Store sample n of the series (state, its reference, the held torque and surfaces, the foot)."""
    rec_time[n] = t
    for i in range(3):
        rec_q[n, i] = y[i]
        rec_qd[n, i] = y[3 + i]
        rec_qref[n, i] = yref[2 * i]
        rec_qdref[n, i] = yref[2 * i + 1]
        rec_torque[n, i] = torque[i]
        rec_surface[n, i] = surface[i]
    rec_foot[n, 0] = foot_x
    rec_foot[n, 1] = 0.0


@njit(cache=True, error_model="numpy", fastmath=FAST)
def run_kernel(
    plant, scaling, gains, table, decoupled, schedule, omega,
    dt, n_total, control_every, record_every, fraction, rigid_impact, fall_hip_height, fall_angle,
    y0, touchdown_forces, pulses, pushes,
    rec_time, rec_q, rec_qd, rec_qref, rec_qdref, rec_torque, rec_surface, rec_foot,
    step_time, step_duration, step_length, step_stance, step_hip,
    x_sq_int, t_sq_int, x_max, t_max, acc,
):
    """Run the closed loop; see the module docstring. All outputs are written in place.

    Returns
    -------
    status : int
        0 completed, 1 fell, 2 diverged.
    n_recorded : int
        Rows written to the ``rec_*`` arrays.
    n_touchdowns : int
        Support exchanges (the ``step_*`` arrays hold the first ``len(step_time)``).
    n_integrated : int
        RK4 steps taken (a located touchdown counts its step once).
    t_end : float
        Time reached, s.
    """
    y = y0.copy()
    y_new = np.empty(6)
    y_try = np.empty(6)
    yref = np.empty(6)
    error = np.empty(6)
    scratch = np.empty((2, scaling.shape[1]))
    u = np.empty(3)
    control_force = np.zeros(3)
    torque = np.zeros(3)
    surface = np.zeros(3)
    max_steps = step_time.shape[0]

    seg = gait.segment_at(schedule, 0.0)
    coeff = gait.step_coefficients(schedule[seg, 1], schedule[seg, 2], omega)
    t_step = 0.0
    t_touchdown = -1.0
    foot_x = 0.0
    n_td = 0
    n_rec = 0
    status = STATUS_COMPLETED

    # Initial error for the rise time (E7).
    gait.reference_state(0.0, coeff, yref)
    prev_abs = np.empty(3)
    for i in range(3):
        e0 = abs(y[i] - yref[2 * i])
        acc[ACC_E0 + i] = e0
        prev_abs[i] = e0
        acc[ACC_RISE90 + i] = np.nan
        acc[ACC_RISE10 + i] = np.nan

    # _control leaves yref at the reference of τ = 0.
    _control(0.0, y, coeff, yref, error, scaling, gains, table, scratch, decoupled, u, control_force, torque, surface)
    _record(0, 0.0, y, yref, torque, surface, foot_x, rec_time, rec_q, rec_qd, rec_qref, rec_qdref, rec_torque,
            rec_surface, rec_foot)
    n_rec = 1

    t = 0.0
    k = 0
    event_before = touchdown_function(y, plant, coeff[0], fraction)
    while k < n_total:
        if k % control_every == 0 and k > 0:
            _control(t - t_step, y, coeff, yref, error, scaling, gains, table, scratch, decoupled, u,
                     control_force, torque, surface)
        t_next = (k + 1) * dt
        rk4_step(t, y, dt, y_new, control_force, plant, t_touchdown, touchdown_forces, pulses, pushes)
        event_after = touchdown_function(y_new, plant, coeff[0], fraction)
        if event_before < 0.0 and event_after >= 0.0:
            # Locate the crossing inside the step: Illinois iteration on h ∈ (0, dt].
            lo = 0.0
            hi = dt
            f_lo = event_before
            f_hi = event_after
            side = 0
            h = dt
            for _ in range(60):
                h = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
                rk4_step(t, y, h, y_try, control_force, plant, t_touchdown, touchdown_forces, pulses, pushes)
                f = touchdown_function(y_try, plant, coeff[0], fraction)
                if abs(f) < 1e-13 or hi - lo < 1e-15:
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
            # y_try is the state at t + h from the last iteration.
            t_event = t + h
            length = plant[P_L1] * np.sin(y_try[0]) - plant[P_L3] * np.sin(y_try[2])
            if n_td < max_steps:
                step_time[n_td] = t_event
                step_duration[n_td] = t_event - t_step
                step_length[n_td] = length
                step_stance[n_td] = y_try[0]
                step_hip[n_td] = plant[P_L1] * np.cos(y_try[0])
            n_td += 1
            if rigid_impact:
                post = model.rigid_impact(y_try[:3].copy(), y_try[3:].copy(), plant)
                for i in range(3):
                    y_try[3 + i] = post[i]
            # Support exchange: θ1 ↔ θ3 with their rates.
            y[0] = y_try[2]
            y[1] = y_try[1]
            y[2] = y_try[0]
            y[3] = y_try[5]
            y[4] = y_try[4]
            y[5] = y_try[3]
            foot_x += length
            t_step = t_event
            t_touchdown = t_event
            seg = gait.segment_at(schedule, t_event)
            coeff = gait.step_coefficients(schedule[seg, 1], schedule[seg, 2], omega)
            _control(0.0, y, coeff, yref, error, scaling, gains, table, scratch, decoupled, u,
                     control_force, torque, surface)
            rk4_step(t_event, y, dt - h, y_new, control_force, plant, t_touchdown, touchdown_forces, pulses,
                     pushes)
            event_after = touchdown_function(y_new, plant, coeff[0], fraction)
        event_before = event_after
        for i in range(6):
            y[i] = y_new[i]
        t = t_next
        k += 1
        gait.reference_state(t - t_step, coeff, yref)

        finite = True
        for i in range(6):
            if not np.isfinite(y[i]):
                finite = False
        if not finite:
            status = STATUS_DIVERGED
        else:
            # Metrics at every integration step (E6, E7).
            for i in range(3):
                error[2 * i] = y[i] - yref[2 * i]
                error[2 * i + 1] = y[3 + i] - yref[2 * i + 1]
            for i in range(6):
                ax = abs(error[i])
                if ax > x_max[i]:
                    x_max[i] = ax
                x_sq_int[i] += error[i] * error[i] * dt
            for i in range(3):
                at = abs(torque[i])
                if at > t_max[i]:
                    t_max[i] = at
                t_sq_int[i] += torque[i] * torque[i] * dt
                e0 = acc[ACC_E0 + i]
                ae = abs(error[2 * i])
                if e0 > 0.0:
                    _first_crossing(acc, ACC_RISE90 + i, 0.9 * e0, prev_abs[i], ae, t, dt)
                    _first_crossing(acc, ACC_RISE10 + i, 0.1 * e0, prev_abs[i], ae, t, dt)
                prev_abs[i] = ae
            # Mechanical work of the motors, ∫ |T · ω_rel| dt with ω_rel = Bᵀ q̇.
            acc[ACC_ENERGY] += (
                abs(torque[0] * y[3]) + abs(torque[1] * (y[4] - y[3])) + abs(torque[2] * (y[4] - y[5]))
            ) * dt
            hip_height = plant[P_L1] * np.cos(y[0])
            if hip_height < fall_hip_height or abs(y[0]) > fall_angle or abs(y[1]) > fall_angle \
                    or abs(y[2]) > fall_angle:
                status = STATUS_FELL

        if status != STATUS_COMPLETED or k % record_every == 0 or k == n_total:
            if n_rec < rec_time.shape[0]:
                _record(n_rec, t, y, yref, torque, surface, foot_x, rec_time, rec_q, rec_qd, rec_qref, rec_qdref,
                        rec_torque, rec_surface, rec_foot)
                n_rec += 1
        if status != STATUS_COMPLETED:
            break
    return status, n_rec, n_td, k, t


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
        See :func:`mlflc.metrics.compute`.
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
    scaling: np.ndarray
    gains: np.ndarray
    table: np.ndarray
    decoupled: bool
    schedule: np.ndarray
    omega: float
    dt: float
    n_total: int
    control_every: int
    record_every: int
    fraction: float
    rigid_impact: bool
    fall_hip_height: float
    fall_angle: float
    y0: np.ndarray
    touchdown_forces: np.ndarray
    pulses: np.ndarray
    pushes: np.ndarray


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
    coeff = gait.step_coefficients(schedule[0, 1], schedule[0, 2], omega)
    yref = np.empty(6)
    gait.reference_state(0.0, coeff, yref)
    y0 = np.concatenate([yref[0::2] + np.radians(sim.initial_offset_deg),
                         yref[1::2] + np.radians(sim.initial_rate_offset_deg_s)])
    g = experiment.robot.g
    touchdown, pulses, pushes = [], [], []
    for d in experiment.disturbances:
        if d.type == "touchdown_force":
            direction = np.array(d.direction if d.direction is not None else [0.0, 1.0], dtype=float)
            force = d.mass_kg * g * direction / np.linalg.norm(direction)
            touchdown.append([force[0], force[1], d.duration])
        elif d.type == "torque_pulse":
            pulses.append([JOINTS.index(d.joint), d.start, d.duration, d.torque])
        elif d.type == "push":
            pushes.append([d.start, d.duration, d.force])
    return KernelInputs(
        plant=plant,
        scaling=np.ascontiguousarray(ctrl.design_matrix()),
        gains=np.array(ctrl.gains, dtype=float),
        table=fuzzy.rule_table(fuzzy.output_levels(ctrl.labels, ctrl.output_levels)),
        decoupled=ctrl.actuation == "decoupled",
        schedule=schedule,
        omega=omega,
        dt=sim.dt,
        n_total=sim.n_steps,
        control_every=sim.control_every,
        record_every=sim.record_every,
        fraction=sim.touchdown_fraction,
        rigid_impact=sim.impact == "rigid",
        fall_hip_height=sim.fall_hip_height,
        fall_angle=np.radians(sim.fall_angle_deg),
        y0=y0,
        touchdown_forces=np.array(touchdown, dtype=float).reshape(-1, 3),
        pulses=np.array(pulses, dtype=float).reshape(-1, 4),
        pushes=np.array(pushes, dtype=float).reshape(-1, 3),
    )


def _buffers(n_rec, max_steps):
    """Output arrays of the kernel: stored series, per-step rows and metric accumulators."""
    series = {
        "time": np.zeros(n_rec),
        "q": np.zeros((n_rec, 3)),
        "qd": np.zeros((n_rec, 3)),
        "q_ref": np.zeros((n_rec, 3)),
        "qd_ref": np.zeros((n_rec, 3)),
        "torque": np.zeros((n_rec, 3)),
        "surface": np.zeros((n_rec, 3)),
        "stance_foot": np.zeros((n_rec, 2)),
    }
    steps = {k: np.zeros(max_steps) for k in ("time", "duration", "length", "stance_angle", "hip_height")}
    acc = {"x_sq_int": np.zeros(6), "t_sq_int": np.zeros(3), "x_max": np.zeros(6),
           "t_max": np.zeros(3), "acc": np.zeros(N_ACC)}
    return series, steps, acc


def _call_kernel(inputs, n_total, record_every, series, steps, acc):
    return run_kernel(
        inputs.plant, inputs.scaling, inputs.gains, inputs.table, inputs.decoupled, inputs.schedule,
        inputs.omega, inputs.dt, n_total, inputs.control_every, record_every, inputs.fraction,
        inputs.rigid_impact, inputs.fall_hip_height, inputs.fall_angle, inputs.y0,
        inputs.touchdown_forces, inputs.pulses, inputs.pushes,
        series["time"], series["q"], series["qd"], series["q_ref"], series["qd_ref"], series["torque"],
        series["surface"], series["stance_foot"],
        steps["time"], steps["duration"], steps["length"], steps["stance_angle"], steps["hip_height"],
        acc["x_sq_int"], acc["t_sq_int"], acc["x_max"], acc["t_max"], acc["acc"],
    )


def run_arrays(inputs: KernelInputs, record=True):
    """Run the kernel on prepared inputs; returns the raw outputs as a dict.

    With ``record=False`` only the first and last samples are kept (sweeps store metrics only).
    ``wall_time`` is the kernel's own time: compiling (first run on a machine) or loading the
    cached machine code happens in a zero-step call before the clock starts.
    """
    n_rec = inputs.n_total // inputs.record_every + 3 if record else 3
    record_every = inputs.record_every if record else max(inputs.n_total, 1)
    duration = inputs.n_total * inputs.dt
    max_steps = int(4 * duration / float(inputs.schedule[:, 2].min())) + 64
    _call_kernel(inputs, 0, record_every, *_buffers(1, 1))
    series, steps, acc = _buffers(n_rec, max_steps)
    start = time.perf_counter()
    status, n, n_td, n_int, t_end = _call_kernel(inputs, inputs.n_total, record_every, series, steps, acc)
    wall = time.perf_counter() - start
    kept = min(n_td, max_steps)
    return {
        "status": STATUS_NAMES[status],
        "series": {k: v[:n] for k, v in series.items()},
        "steps": {k: v[:kept] for k, v in steps.items()},
        "n_touchdowns": n_td,
        "n_integrated": n_int,
        "t_end": t_end,
        "accumulators": acc,
        "wall_time": wall,
    }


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


def run_experiment(experiment, record=True):
    """Run one experiment through the kernel: the pipeline shared by :func:`simulate` and sweeps.

    Returns
    -------
    inputs : KernelInputs
    raw : dict
        From :func:`run_arrays`.
    points : tuple of ndarray
        World hip, torso CoM and swing foot, each (n, 2), m.
    metrics : dict
        From :func:`mlflc.metrics.compute`.
    """
    from . import metrics

    inputs = kernel_inputs(experiment)
    raw = run_arrays(inputs, record=record)
    points = model.world_points(raw["series"]["q"], raw["series"]["stance_foot"], inputs.plant)
    return inputs, raw, points, metrics.compute(raw, experiment, points[0])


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
    Tu & Lee (2004), Figs. 5 and 7–14; ERRATA E5, E8, E9.
    """
    _, raw, (hip, torso, swing), values = run_experiment(experiment, record)
    s = raw["series"]
    return SimulationResult(
        status=raw["status"],
        time=s["time"], q=s["q"], qd=s["qd"], q_ref=s["q_ref"], qd_ref=s["qd_ref"],
        torque=s["torque"], surface=s["surface"], stance_foot=s["stance_foot"],
        hip=hip, torso_com=torso, swing_foot=swing,
        steps=raw["steps"],
        design=design_record(experiment),
        metrics=values,
        experiment=experiment,
    )
