"""The biped's Poincaré map, run on the compiled kernel, in this process or on an executor.

The section is the state just after each support exchange, in the new support frame,
x = [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3] (rad, rad/s). The map P(x) starts the kernel from x at t = 0
as the start of a step (the reference restarts, the controller updates at τ = 0) and returns
the state just after the next exchange. A walk of n steps is one kernel run that stops just
after its n-th exchange. Inside such a run the zero-order hold keeps its 1 ms clock across
exchanges, so later steps start at a varying phase of that clock; the map P always starts
in phase (E22).

Runs go to :func:`run_starts`, a module-level function that the executors of
:mod:`mlflc.sweep` run in worker processes (``fn(work, tasks)``); with no executor it runs
here. Disturbances under test are *variants* of the experiment: a push at the hip (start s,
duration s, force N), an extra payload (kg) or an extra touchdown force (kg).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings

import numpy as np

#: A walk asked for n exchanges may take (n + 1)·this·T_m seconds; one that has not made
#: them by then has stalled (stands, or shuffles).
STEP_TIME_BUDGET = 3.0
#: How often a batch is sent again after its local worker process died.
MAX_RETRIES = 2
#: Cached kernel inputs per worker process (experiments by hash).
_CACHE: dict = {}


def _base_inputs(work: dict):
    from .. import simulation
    from ..config import experiment_from_data

    key = work["key"]
    if key not in _CACHE:
        if len(_CACHE) > 8:
            _CACHE.clear()
        experiment = experiment_from_data(json.loads(work["experiment"]), "stability", "stability")
        _CACHE[key] = simulation.kernel_inputs(experiment)
    return _CACHE[key]


def _variant_inputs(work: dict, variant):
    """Kernel inputs of the experiment with the disturbance under test added."""
    from .. import simulation
    from ..config import experiment_from_data

    base = _base_inputs(work)
    if variant is None:
        return base
    kind = variant[0]
    if kind == "push":
        _, start, duration, force = variant
        touchdown, pulses, pushes = base.disturbances
        pushes = np.vstack([pushes, [[start, duration, force]]])
        return dataclasses.replace(base, disturbances=(touchdown, pulses, pushes))
    data = json.loads(work["experiment"])
    disturbance = {"type": kind, "mass_kg": float(variant[1])}
    data["disturbances"] = [*data.get("disturbances", []), disturbance]
    return simulation.kernel_inputs(experiment_from_data(data, "stability", "stability"))


def run_starts(work: dict, tasks: list) -> list:
    """Walks from given starts: what an executor runs in a worker.

    Parameters
    ----------
    work : dict
        ``experiment`` (the resolved experiment as JSON text) and ``key`` (its hash).
    tasks : list of (start, n_exchanges, variant)
        ``start`` (6,) rad and rad/s at t = 0; the run stops just after exchange
        ``n_exchanges``; ``variant`` None, ``("push", start_s, duration_s, force_N)``,
        ``("payload", kg)`` or ``("touchdown_force", kg)``.

    Returns
    -------
    list of (state_after, time, status, touchdowns)
        ``state_after`` (n_exchanges, 6) and touchdown ``time`` (n_exchanges,) s, NaN past
        the last exchange made; ``status`` the :class:`mlflc.status.RunStatus` value.
    """
    from .. import simulation
    from ..status import RunStatus

    out = []
    for start, n_exchanges, variant in tasks:
        inputs = _variant_inputs(work, variant)
        budget = (n_exchanges + 1) * STEP_TIME_BUDGET * float(inputs.schedule[0, 2])
        options = inputs.options._replace(
            stop_after_touchdowns=int(n_exchanges), n_total=math.ceil(budget / inputs.options.dt)
        )
        run = dataclasses.replace(inputs, y0=np.asarray(start, dtype=float), options=options)
        sink = simulation.MemorySink(series=False)
        # Falling and diverging starts overflow by nature; their status says so.
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            raw = simulation.run_kernel(run, sink)
        steps = sink.steps()
        states = np.full((n_exchanges, 6), np.nan)
        times = np.full(n_exchanges, np.nan)
        made = min(len(steps["time"]), n_exchanges)
        states[:made] = steps["state_after"][:made]
        times[:made] = steps["time"][:made]
        out.append((states, times, int(RunStatus.from_label(raw["status"])), made))
    return out


def section_normal(x, plant) -> np.ndarray:
    """Gradient of the touchdown surface g(x) = ℓ1 cos θ3 − ℓ3 cos θ1 (post-exchange frame) at x.

    After an exchange the new swing foot (the old stance foot) is on the ground, so every
    post-exchange state has g = 0; for equal legs the surface is θ3 = −θ1.

    Parameters
    ----------
    x : array_like, shape (6,)
        A post-exchange state, rad and rad/s.
    plant : ndarray, shape (12,)
        Plant parameters (``P_*`` layout of :mod:`mlflc.model`).

    Returns
    -------
    ndarray, shape (6,)
        ∂g/∂x: non-zero in the θ1 and θ3 entries only.

    References
    ----------
    docs/paper-notes.md E22.
    """
    from ..model import P_L1, P_L3

    gradient = np.zeros(6)
    gradient[0] = plant[P_L3] * np.sin(x[0])
    gradient[2] = -plant[P_L1] * np.sin(x[2])
    return gradient


class GaitMap:
    """The experiment's step-to-step map and walks, on an executor of :mod:`mlflc.sweep` or in this process.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    executor : optional
        From :func:`mlflc.batch.make_executor`; None runs everything here.
    """

    def __init__(self, experiment, executor=None):
        from .. import simulation

        self.experiment = experiment
        self.inputs = simulation.kernel_inputs(experiment)
        text = json.dumps(experiment.to_dict(), sort_keys=True)
        self.work = {"experiment": text, "key": hashlib.sha256(text.encode()).hexdigest()}
        self.executor = executor
        self.runs = 0
        if executor is not None:
            executor.prepare(self.work)

    @property
    def start(self) -> np.ndarray:
        """The experiment's own start: the reference at t = 0 plus its initial offsets."""
        return np.array(self.inputs.y0, dtype=float)

    @property
    def plant(self) -> np.ndarray:
        """The plant parameters of the experiment (``P_*`` layout of :mod:`mlflc.model`)."""
        return self.inputs.plant

    def run(self, tasks: list) -> list:
        """:func:`run_starts` on every task, in order (spread over the executor's workers).

        Parameters
        ----------
        tasks : list of (start, n_exchanges, variant)
            As :func:`run_starts` takes them.

        Returns
        -------
        list
            One result of :func:`run_starts` per task, in order.
        """
        self.runs += len(tasks)
        if self.executor is None or not tasks:
            return run_starts(self.work, tasks)
        size = max(1, math.ceil(len(tasks) / (4 * self.executor.workers)))
        chunks = [tasks[k : k + size] for k in range(0, len(tasks), size)]
        results: list = [None] * len(chunks)
        pending = {
            self.executor.submit(run_starts, chunk): (i, 0, self.executor.generation) for i, chunk in enumerate(chunks)
        }
        while pending:
            for future in self.executor.wait(list(pending), timeout=1.0):
                index, retries, generation = pending.pop(future)
                try:
                    results[index] = future.result()
                except Exception as exc:
                    if self.executor.lost(exc) != "retry" or retries >= MAX_RETRIES:
                        raise
                    if generation == self.executor.generation:  # the first loss of this pool restarts it
                        self.executor.recover()
                    again = self.executor.submit(run_starts, chunks[index])
                    pending[again] = (index, retries + 1, self.executor.generation)
        return [row for chunk in results for row in chunk]

    def walks(self, starts, n_exchanges: int, variants=None):
        """Walks from each start: (state_after (m, n, 6), time (m, n), status (m,), exchanges made (m,)).

        ``variants`` is None (the experiment as it is) or one variant per start (see :func:`run_starts`).

        Parameters
        ----------
        starts : sequence of array_like, shape (6,)
            States at t = 0, rad and rad/s.
        n_exchanges : int
            Support exchanges each walk is to make.
        variants : sequence, optional
            One disturbance variant per start (:func:`run_starts`).

        Returns
        -------
        state_after : ndarray, shape (m, n_exchanges, 6)
            The state just after each exchange, NaN past the last one made.
        time : ndarray, shape (m, n_exchanges)
            The exchanges' times, s.
        status : ndarray of int8, shape (m,)
            The :class:`mlflc.status.RunStatus` value of each walk.
        exchanges : ndarray, shape (m,)
            Exchanges each walk made.
        """
        starts = [np.asarray(s, dtype=float) for s in starts]
        variants = [None] * len(starts) if variants is None else list(variants)
        rows = self.run([(s, int(n_exchanges), v) for s, v in zip(starts, variants)])
        states = np.array([r[0] for r in rows]).reshape(len(rows), n_exchanges, 6)
        times = np.array([r[1] for r in rows]).reshape(len(rows), n_exchanges)
        return states, times, np.array([r[2] for r in rows], dtype=np.int8), np.array([r[3] for r in rows])

    def walk(self, starts, n_steps: int) -> np.ndarray:
        """Post-exchange states of walks of ``n_steps`` steps, NaN after a fall: (m, n_steps, 6).

        Parameters
        ----------
        starts : sequence of array_like, shape (6,)
            States at t = 0.
        n_steps : int
            Steps to walk.

        Returns
        -------
        ndarray, shape (m, n_steps, 6)
            The state after each step.
        """
        states, _, status, _ = self.walks(starts, n_steps)
        states[status != 0] = np.nan
        return states

    def step(self, starts) -> np.ndarray:
        """The Poincaré map P on a batch of states: (m, 6), NaN rows where the step fell.

        Parameters
        ----------
        starts : sequence of array_like, shape (6,)
            Post-exchange states, each the start of a step.

        Returns
        -------
        ndarray, shape (m, 6)
            P of each start.
        """
        return self.walk(starts, 1)[:, 0]

    def survives(self, starts, n_exchanges: int, variants=None) -> np.ndarray:
        """Whether each walk makes ``n_exchanges`` exchanges without falling, diverging or stalling.

        Parameters
        ----------
        starts : sequence of array_like, shape (6,)
            States at t = 0.
        n_exchanges : int
            Exchanges each walk must make.
        variants : sequence, optional
            One disturbance variant per start (:func:`run_starts`).

        Returns
        -------
        ndarray of bool, shape (m,)
            True where the walk completed them.
        """
        _, _, status, made = self.walks(starts, n_exchanges, variants)
        return (status == 0) & (made == n_exchanges)
