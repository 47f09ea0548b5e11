"""Closed-loop simulation: from an experiment to the compiled kernel (:mod:`mlflc.kernel`) and back.

:func:`kernel_inputs` translates an experiment into the kernel's arrays; :func:`run_kernel` calls the kernel (built
ahead of time where it can be, :mod:`mlflc.aot`) one segment of about a simulated second at a time and hands each
segment's rows to a *sink* (memory for :func:`simulate`, the HDF5 file for ``mlflc run``): memory does not grow
with the duration, and a progress callback or Ctrl-C acts between segments. The kernel updates the metrics'
integrals and extrema at every integration step, so thinning the stored series (``record_every``) never changes them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from . import aot, gait, kernel, metrics, model
from ._jit import interpreted
from .elementary import cos, expm1, sin
from .kernel import (
    COMPLETED,
    FALL_REASONS,
    N_STATE,
    ST_FALL,
    ST_FOOT_X,
    ST_LAST_TOUCHDOWN,
    ST_PLAN,
    ST_RISE,
    ST_SEGMENT,
    ST_STATUS,
    ST_STEPS_TAKEN,
    ST_STOPPED,
    ST_TIME,
    ST_TOUCHDOWNS,
    ST_Y,
    KernelOptions,
)
from .progress import COMPILE_NOTICE_AFTER
from .run import Run
from .schema import RECORDED, SERIES, STABILITY, STEP_RECORDED
from .sinks import WORLD_POINTS, MemorySink
from .status import MOTORS, RunStatus

#: Simulated time per kernel call, s: short enough for a responsive Ctrl-C and progress bar
#: (a few milliseconds of wall time), long enough that calling costs nothing.
SEGMENT_SECONDS = 1.0
#: Integration steps per kernel call at most, whatever ``dt`` and ``record_every``: a small fraction
#: of a second of wall time at the kernel's speed (the guide's "Speed"), so that a stop signal,
#: which acts between calls, ends even a walk at the smallest ``dt`` at once.
SEGMENT_STEPS = 50_000


@dataclass
class KernelInputs:
    """The plain arrays the kernel takes, built from an experiment (config never reaches compiled code).

    Attributes
    ----------
    plant : ndarray, shape (N_PLANT,)
        Plant parameters (:data:`mlflc.model.N_PLANT`), any payload merged (:func:`plant_with_payload`).
    scaling, gains, table : ndarray
        Scaling factors (3, 6), gains G_u (3,) N·m and the FSC rule table (N, N) (E10).
    schedule : ndarray, shape (k, 3)
        Gait segments [from s, θm rad, T_m s].
    omega : float
        Gait constant ω, 1/s (Eqs. 5–7).
    options : KernelOptions
    y0 : ndarray, shape (6,)
        Initial state (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3), rad and rad/s.
    disturbances : tuple of 3 ndarray
        Touchdown forces, torque pulses, pushes with any random pushes among them
        (:func:`mlflc.integration.add_disturbance_forces`).
    heights : ndarray, shape (k,)
        Each touchdown point's height above the slope's line, m; empty on even ground (:func:`ground_heights`).
    seed : int
        Seed of the sensors' noise (E21).
    """

    plant: np.ndarray
    scaling: np.ndarray
    gains: np.ndarray
    table: np.ndarray
    schedule: np.ndarray
    omega: float
    options: KernelOptions
    y0: np.ndarray
    disturbances: tuple
    heights: np.ndarray
    seed: int = 0

    @property
    def controller(self) -> tuple:
        """``(scaling, gains, table)``, as :func:`mlflc.kernel.run_segment` takes them."""
        return (self.scaling, self.gains, self.table)


def plant_with_payload(experiment):
    """The plant array (:data:`mlflc.model.N_PLANT`), with any ``payload`` disturbances merged into the torso.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    """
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


#: The sections an experiment's kernel inputs are made from, besides its controller.
PLANT_SECTIONS = ("robot", "gait", "simulation", "ground", "disturbances")


def _controller_inputs(ctrl) -> tuple[dict, dict]:
    """What the kernel takes from a controller: fields of :class:`KernelInputs`, and of its options."""
    inputs = {
        "scaling": np.ascontiguousarray(ctrl.design_matrix()),
        "gains": np.array(ctrl.gains, dtype=float),
        "table": ctrl.rule_table(),
    }
    return inputs, {"decoupled": ctrl.actuation == "decoupled"}


def _same(section, other) -> bool:
    """Whether two sections are the same objects (a list of them: item by item)."""
    if isinstance(section, list) and isinstance(other, list):
        return len(section) == len(other) and all(a is b for a, b in zip(section, other))
    return section is other


def ground_heights(experiment) -> np.ndarray:
    """Each touchdown point's height above the slope's line through the first stance foot, m.

    ``ground.heights`` as given, or ``ground.terrain_std`` times standard normal draws of
    ``numpy.random.default_rng(ground.terrain_seed)``, as many as four times the touchdowns
    the schedule plans and eight more (a walk that takes more stops at the last); empty on
    even ground.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    """
    ground = experiment.ground
    if ground.heights is not None:
        return np.array(ground.heights, dtype=float)
    if ground.terrain_std == 0:
        return np.zeros(0)
    count = 4 * experiment.planned_touchdowns + 8
    return ground.terrain_std * np.random.default_rng(ground.terrain_seed).standard_normal(count)


def random_pushes(disturbance, duration: float) -> np.ndarray:
    """A ``random_pushes`` disturbance's pushes over ``duration`` s: rows [start s, duration s, force N].

    Push k in [k·interval, (k + 1)·interval), its start drawn uniformly so that it ends in
    it, its impulse normal (``impulse_std``, N·s), from ``numpy.random.default_rng(seed)``:
    the starts of all, then the impulses.

    Parameters
    ----------
    disturbance : mlflc.config.sections.RandomPushes
    duration : float
        The run's duration, s.
    """
    count = math.ceil(duration / disturbance.interval)
    rng = np.random.default_rng(disturbance.seed)
    slack = disturbance.interval - disturbance.duration
    starts = disturbance.interval * np.arange(count) + slack * rng.random(count)
    forces = disturbance.impulse_std * rng.standard_normal(count) / disturbance.duration
    return np.column_stack([starts, np.full(count, disturbance.duration), forces])


def kernel_inputs(experiment, like=None) -> KernelInputs:
    """Translate a validated experiment into the kernel's arrays.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    like : tuple of (mlflc.config.Experiment, KernelInputs), optional
        Another experiment and its inputs. Where ``experiment`` has that one's very sections but
        its controller (:data:`PLANT_SECTIONS`: a variant :func:`mlflc.config.derive_experiment`
        made by changing the controller alone), only the controller's part is made again.
    """
    ctrl = experiment.controller
    controller, controller_options = _controller_inputs(ctrl)
    if like is not None and all(_same(getattr(experiment, s), getattr(like[0], s)) for s in PLANT_SECTIONS):
        base = like[1]
        return dataclasses.replace(base, **controller, options=base.options._replace(**controller_options))
    sim = experiment.simulation
    motors, sensors = experiment.robot.motors, experiment.robot.sensors
    plant = plant_with_payload(experiment)
    heights = ground_heights(experiment)
    slope = math.radians(experiment.ground.slope_deg)
    omega = gait.stance_frequency(plant) if experiment.gait.omega == "model" else float(experiment.gait.omega)
    schedule = np.array([[s.start, np.radians(s.theta_m_deg), s.T_m] for s in experiment.gait.schedule], dtype=float)
    _, yref = gait.start_of_walk(schedule[0, 1], schedule[0, 2], omega)
    y0 = np.concatenate(
        [
            np.array(yref[0::2]) + np.radians(sim.initial_offset_deg),
            np.array(yref[1::2]) + np.radians(sim.initial_rate_offset_deg_s),
        ]
    )
    g = experiment.robot.g
    touchdown, pulses, pushes = [], [], []
    for d in experiment.disturbances:
        if d.type == "touchdown_force":
            direction = np.array(d.direction if d.direction is not None else [0.0, 1.0], dtype=float)
            force = d.mass_kg * g * direction / math.hypot(*direction)
            touchdown.append([force[0], force[1], d.duration])
        elif d.type == "torque_pulse":
            pulses.append([MOTORS.index(d.joint), d.start, d.duration, d.torque])
        elif d.type == "push":
            pushes.append([d.start, d.duration, d.force])
        elif d.type == "random_pushes":
            # Among the pushes: a lookup of its own in the RK4 stages slowed every run by a sixth.
            pushes.extend(random_pushes(d, float(sim.duration)).tolist())
    return KernelInputs(
        plant=plant,
        **controller,
        schedule=schedule,
        omega=omega,
        options=KernelOptions(
            dt=float(sim.dt),
            n_total=int(sim.n_steps),
            control_every=int(sim.control_every),
            record_every=int(sim.record_every),
            touchdown_fraction=float(sim.touchdown_fraction),
            rigid_impact=sim.impact == "rigid",
            **controller_options,
            fall_hip_height=float(sim.fall_hip_height),
            fall_angle=float(np.radians(sim.fall_angle_deg)),
            stop_after_touchdowns=heights.size,
            nearest_touchdown=experiment.gait.switching == "nearest_touchdown",
            blend=experiment.gait.transition == "blend",
            ideal_motors=motors.ideal,
            torque_limit=tuple(motors.limits()),
            lag_factor=-interpreted(expm1)(-sim.dt / motors.time_constant) if motors.time_constant > 0 else 1.0,
            delay_periods=int(motors.delay_periods),
            ideal_sensors=sensors.ideal,
            sensors=(
                float(np.radians(sensors.angle_noise_deg)),
                float(np.radians(sensors.rate_noise_deg_s)),
                float(np.radians(sensors.angle_resolution_deg)),
                float(np.radians(sensors.rate_resolution_deg_s)),
            ),
            slope=interpreted(sin)(slope) / interpreted(cos)(slope),
        ),
        seed=int(sensors.seed),
        y0=y0,
        disturbances=(
            np.array(touchdown, dtype=float).reshape(-1, 3),
            np.array(pulses, dtype=float).reshape(-1, 4),
            np.array(pushes, dtype=float).reshape(-1, 3),
        ),
        heights=heights,
    )


def initial_state(inputs: KernelInputs) -> np.ndarray:
    """The kernel state at t = 0 (layout :data:`mlflc.kernel.STATE`): y0, the first step's plan, no touchdown.

    Parameters
    ----------
    inputs : KernelInputs
    """
    state = np.zeros(N_STATE)
    state[ST_Y : ST_Y + 6] = inputs.y0
    state[ST_LAST_TOUCHDOWN] = -1.0
    state[ST_RISE] = inputs.heights[0] if inputs.heights.size else 0.0
    plan, _ = gait.start_of_walk(inputs.schedule[0, 1], inputs.schedule[0, 2], inputs.omega)
    state[ST_PLAN : ST_PLAN + gait.PLAN_SIZE] = plan
    state[ST_SEGMENT] = 0
    state[ST_STATUS] = COMPLETED
    return state


def record_buffers(rows: int) -> tuple:
    """Empty buffers for ``rows`` stored samples, in the order of :data:`mlflc.schema.RECORDED`.

    Parameters
    ----------
    rows : int
    """
    return tuple(np.zeros((rows, *v.trailing_shape)) for v in RECORDED)


def step_buffers(rows: int) -> tuple:
    """Empty buffers for ``rows`` touchdowns, in the order of :data:`mlflc.schema.STEP_RECORDED`.

    Parameters
    ----------
    rows : int
    """
    return tuple(np.zeros((rows, *v.trailing_shape)) for v in STEP_RECORDED)


def kernel_arguments(inputs: KernelInputs, options: KernelOptions, record_rows: int, step_rows: int) -> tuple:
    """A run's first call of :func:`mlflc.kernel.run_segment`: state at t = 0, empty accumulators and buffers.

    Parameters
    ----------
    inputs : KernelInputs
    options : KernelOptions
        ``inputs.options``, perhaps with another ``record_every``.
    record_rows, step_rows : int
    """
    return (
        inputs.plant,
        inputs.controller,
        inputs.schedule,
        inputs.omega,
        options,
        inputs.disturbances,
        inputs.heights,
        initial_state(inputs),
        metrics.new_accumulators(),
        np.zeros((max(1, options.delay_periods), 3)),
        np.array([inputs.seed], dtype=np.uint64),
        record_buffers(record_rows),
        step_buffers(step_rows),
        0,
    )


def _segment_steps(options: KernelOptions, recording: bool) -> int:
    """Integration steps per kernel call: about :data:`SEGMENT_SECONDS`, at most :data:`SEGMENT_STEPS`,
    a whole number of stored samples where a segment holds one (the kernel stores by the step count,
    so any length gives the same run)."""
    per_segment = max(1, min(options.n_total, round(SEGMENT_SECONDS / options.dt), SEGMENT_STEPS))
    if recording and options.record_every <= per_segment:
        per_segment = per_segment // options.record_every * options.record_every
    return per_segment


#: The kernel's arguments before ``state``: the run's inputs, which it only reads.
GIVEN = list(inspect.signature(kernel.run_segment.py_func).parameters).index("state")
#: :func:`mlflc.aot.argument_kinds` of the arguments :func:`kernel_arguments` makes for the kernel to write.
_WRITTEN_KINDS: list = []


def argument_kinds(first_call: tuple) -> tuple:
    """:func:`mlflc.aot.argument_kinds` of a run's first call (:func:`kernel_arguments`).

    What the kernel writes (state, accumulators, buffers) is made by :func:`kernel_arguments`,
    always of the same kinds: those are looked at once per process. The options' kinds are
    remembered by their value (the variants of a sweep share a few), the other inputs' are
    looked at every call.

    Parameters
    ----------
    first_call : tuple
    """
    if not _WRITTEN_KINDS:
        _WRITTEN_KINDS.append(tuple(map(aot.argument_kinds, first_call[GIVEN:])))
    given = (_options_kinds(a) if type(a) is KernelOptions else aot.argument_kinds(a) for a in first_call[:GIVEN])
    return ("tuple", *given, *_WRITTEN_KINDS[0])


#: :func:`mlflc.aot.argument_kinds` of options, by value: a number's kind is its type's, and the
#: extension module converts a number to the type it expects.
_options_kinds = functools.lru_cache(maxsize=256)(aot.argument_kinds)

#: The runners of :func:`mlflc.aot.segment_runner` called once in this process: their machine code is loaded.
_LOADED: set = set()


def run_kernel(inputs: KernelInputs, sink=None, progress=None) -> dict:
    """Run the kernel segment by segment, handing the stored rows to ``sink``.

    Parameters
    ----------
    inputs : KernelInputs
    sink : object, optional
        Anything with ``append_series(chunk)``, ``append_steps(rows)`` and a ``records_series`` flag (a
        :class:`mlflc.sinks.MemorySink`, :class:`mlflc.results.RunWriter`); None keeps nothing (sweeps: metrics only).
    progress : callable, optional
        Called after each segment with the simulated time reached, s; its ``compiling()`` method, if any, is
        called (from a timer thread) when the first call takes over :data:`mlflc.progress.COMPILE_NOTICE_AFTER` s.

    Returns
    -------
    dict
        ``status`` (str), ``reason`` (why it fell, diverged or stopped on the ground's last height, when, else
        ""), ``n_touchdowns``, ``n_integrated`` (RK4 steps; a located touchdown counts its step once), ``t_end``
        (s), ``accumulators``, ``hip_x`` (first and last world x of the hip, m), ``wall_time`` (the kernel's own
        time, s: compiling or loading the cached machine code happens in a call before the clock starts),
        ``kernel_build`` (:func:`mlflc.aot.build_of`).
    """
    options = inputs.options
    recording = sink is not None and sink.records_series
    if not recording:
        # No series: a sample only at the very end (and where the run stops).
        options = options._replace(record_every=max(options.n_total, 1))
    per_segment = _segment_steps(options, recording)
    rows = per_segment // options.record_every + 2 if recording else 4
    step_rows = max(64, int(4 * per_segment * options.dt / float(inputs.schedule[:, 2].min())) + 8)
    first_call = kernel_arguments(inputs, options, rows, step_rows)
    arguments, (state, acc, delay_line, rng, record, steps, _) = first_call[:GIVEN], first_call[GIVEN:]
    kinds = argument_kinds(first_call)
    # Load (or compile and build) the machine code and run it on copies, before the clock starts;
    # a progress that can tell the user is told when that takes long (a compile, once per machine).
    notice = getattr(progress, "compiling", None)
    timer = threading.Timer(COMPILE_NOTICE_AFTER, notice) if notice is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        run_segment = aot.segment_runner(first_call, progress, kinds)
        if run_segment not in _LOADED:
            run_segment(*arguments, state.copy(), acc.copy(), delay_line.copy(), rng.copy(), record, steps, 0)
            _LOADED.add(run_segment)
    finally:
        if timer is not None:
            timer.cancel()
    hip_start = _hip_x(state, inputs.plant)
    wall = 0.0
    k = 0
    while True:
        start = time.perf_counter()
        n_rec, n_steps = run_segment(
            *arguments, state, acc, delay_line, rng, record, steps, min(options.n_total, k + per_segment)
        )
        wall += time.perf_counter() - start
        k = int(state[ST_STEPS_TAKEN])
        if recording and n_rec:
            chunk = {v.name: buffer[:n_rec] for v, buffer in zip(RECORDED, record)}
            chunk.update(zip(WORLD_POINTS, model.world_points(chunk["q"], chunk["stance_foot"], inputs.plant)))
            sink.append_series(chunk)
        if sink is not None and n_steps:
            sink.append_steps({v.name: buffer[:n_steps] for v, buffer in zip(STEP_RECORDED, steps)})
        finished = k >= options.n_total or state[ST_STATUS] != COMPLETED or state[ST_STOPPED] != 0.0
        if progress is not None:
            progress(state[ST_TIME])
        if finished:
            break
    status = RunStatus(int(state[ST_STATUS]))
    reason = ""
    if status == RunStatus.FELL:
        reason = f"fell at t = {state[ST_TIME]:.4g} s: {FALL_REASONS[int(state[ST_FALL])]}"
    elif status == RunStatus.DIVERGED:
        reason = f"diverged (non-finite state) at t = {state[ST_TIME]:.4g} s"
    elif state[ST_STOPPED] != 0.0 and options.stop_after_touchdowns == inputs.heights.size:
        reason = f"stopped at t = {state[ST_TIME]:.4g} s, on the last of the ground's {inputs.heights.size} heights"
    return {
        "status": status.label,
        "reason": reason,
        "n_touchdowns": int(state[ST_TOUCHDOWNS]),
        "n_integrated": k,
        "t_end": float(state[ST_TIME]),
        "accumulators": acc,
        "hip_x": (hip_start, _hip_x(state, inputs.plant)),
        "wall_time": wall,
        "kernel_build": aot.build_of(run_segment),
    }


def _hip_x(state, plant) -> float:
    """World x of the hip in ``state``: the stance foot's plus l1·sin θ1, as :func:`mlflc.model.world_points` has it."""
    return float(state[ST_FOOT_X] + plant[model.P_L1] * interpreted(sin)(float(state[ST_Y])))


def design_record(experiment) -> dict:
    """The ``/design`` group: poles (NaN for explicit scaling factors), characteristic polynomial, factors, gains.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    """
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
    """Run one experiment through the kernel: the pipeline shared by :func:`simulate`, ``mlflc run`` and sweeps;
    ``(raw, values)``, :func:`run_kernel`'s outcome and the metrics (:func:`mlflc.metrics.compute`).

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    sink, progress
        As for :func:`run_kernel`.
    """
    inputs = kernel_inputs(experiment)
    raw = run_kernel(inputs, sink, progress)
    return raw, metrics.compute(raw, experiment, inputs.gains, inputs.plant)


def simulate(experiment, record=True) -> Run:
    """Run one experiment through the compiled closed loop into a :class:`mlflc.run.Run`.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    record : bool, optional
        Keep the time series (thinned by ``simulation.record_every``); metrics are complete either way.

    Returns
    -------
    mlflc.run.Run
        Series, touchdowns, design and metrics: :meth:`~mlflc.run.Run.save` writes it,
        :func:`mlflc.plots.draw` draws it.

    References
    ----------
    Tu & Lee (2004), Figs. 5 and 7–14; ``docs/paper-notes.md`` E5, E8, E9, E12.

    Examples
    --------
    >>> from mlflc import load_config
    >>> result = simulate(load_config("configs/paper/fig09_small_error.yaml", ["simulation.duration=0.2"]))
    >>> result.status, result.time.size
    ('completed', 201)
    """
    sink = MemorySink() if record else None
    raw, values = run_experiment(experiment, sink)
    s = sink.series() if sink is not None else MemorySink().series()
    steps = sink.steps() if sink is not None else MemorySink().steps()
    return Run(
        status=raw["status"],
        experiment=experiment,
        series={name: s[name] for name in ("time", *SERIES)},
        steps=steps,
        design=design_record(experiment),
        metrics=values,
        stability={name: s[name] for name in STABILITY},
        kernel_build=raw["kernel_build"],
    )


def lemma3_at(experiment, y=None, tau: float = 0.0) -> dict:
    """Lemma 3's quantities (E18, :mod:`mlflc.lemma3`) at one state of an experiment, for its actuation:
    ``g_lower`` (s/(kg·m²)), ``drift`` |F_l| (1/s), ``needed_gain`` |F_l|/g_ℓ and ``margin`` G_l,u − |F_l|/g_ℓ
    (N·m), per surface.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    y : array_like, shape (6,), optional
        (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3) in rad and rad/s; default the experiment's start.
    tau : float, optional
        Time into the first step, s (for the reference's motion Ẏ_d).
    """
    from . import lemma3

    inputs = kernel_inputs(experiment)
    state = tuple(float(v) for v in (inputs.y0 if y is None else y))
    plan = gait.step_plan(inputs.schedule[0, 1], inputs.schedule[0, 2], inputs.omega)
    g_lower, drift, needed, margin = lemma3.lemma3_terms(
        state,
        model.angle_sincos(*state[:3]),
        float(tau),
        plan,
        inputs.scaling,
        inputs.gains,
        model.dynamics_constants(inputs.plant),
        inputs.options.decoupled,
    )
    return {
        "g_lower": float(g_lower),
        "drift": np.array(drift),
        "needed_gain": np.array(needed),
        "margin": np.array(margin),
    }
