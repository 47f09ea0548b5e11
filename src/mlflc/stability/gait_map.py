"""The biped's Poincaré map, run on the compiled kernel, in this process or on an executor.

The section is the state just after each support exchange, in the new support frame,
x = [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3] (rad, rad/s). The map P(x) starts the kernel from x at t = 0
as the start of a step (the reference restarts, the controller updates at τ = 0) and returns
the state just after the next exchange. A walk of n steps is one kernel run that stops just
after its n-th exchange. Inside such a run the zero-order hold keeps its 1 ms clock across
exchanges, so later steps start at a varying phase of that clock; the map P always starts
in phase (E22).

Every walk is a variant of the experiment (:mod:`mlflc.batch.variants`): its start, the
exchanges it is to make and perhaps a disturbance under test, added to the experiment's own: a
push at the hip (start s, duration s, force N), an extra payload (kg) or an extra touchdown
force (kg). They run on an executor, or here without one.
"""

from __future__ import annotations

import numpy as np

from ..status import RunStatus


def disturbance(variant) -> dict | None:
    """The disturbance under test as an experiment's ``disturbances`` entry.

    Parameters
    ----------
    variant : tuple or None
        None, ``("push", start_s, duration_s, force_N)``, ``("payload", kg)`` or
        ``("touchdown_force", kg)``.

    Returns
    -------
    dict or None
        The entry (raw data, validated with the variant).
    """
    if variant is None:
        return None
    if variant[0] == "push":
        _, start, duration, force = variant
        return {"type": "push", "start": float(start), "duration": float(duration), "force": float(force)}
    return {"type": variant[0], "mass_kg": float(variant[1])}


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
        from ..batch.variants import VariantRunner

        self.experiment = experiment
        self.inputs = simulation.kernel_inputs(experiment)
        self._disturbances = experiment.to_dict()["disturbances"]
        self.runner = VariantRunner(experiment, executor, steps=True, metrics=False, source="stability")
        self.runs = 0

    @property
    def start(self) -> np.ndarray:
        """The experiment's own start: the reference at t = 0 plus its initial offsets."""
        return np.array(self.inputs.y0, dtype=float)

    @property
    def plant(self) -> np.ndarray:
        """The plant parameters of the experiment (``P_*`` layout of :mod:`mlflc.model`)."""
        return self.inputs.plant

    def variant(self, start, n_exchanges: int, variant=None):
        """One walk as a variant of the experiment.

        Parameters
        ----------
        start : array_like, shape (6,)
            The state at t = 0, rad and rad/s.
        n_exchanges : int
            The walk stops just after this exchange.
        variant : tuple, optional
            The disturbance under test (:func:`disturbance`).

        Returns
        -------
        mlflc.batch.variants.Variant
        """
        from ..batch.variants import Variant

        extra = disturbance(variant)
        changes = () if extra is None else (("disturbances", [*self._disturbances, extra]),)
        return Variant(changes=changes, start=tuple(float(v) for v in start), exchanges=int(n_exchanges))

    def walks(self, starts, n_exchanges: int, variants=None):
        """Walks from each start: (state_after (m, n, 6), time (m, n), status (m,), exchanges made (m,)).

        ``variants`` is None (the experiment as it is) or one disturbance under test per start (:func:`disturbance`).

        Parameters
        ----------
        starts : sequence of array_like, shape (6,)
            States at t = 0, rad and rad/s.
        n_exchanges : int
            Support exchanges each walk is to make.
        variants : sequence, optional
            One disturbance under test per start (:func:`disturbance`).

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
        from ..batch.variants import gather

        starts = list(starts)
        variants = [None] * len(starts) if variants is None else list(variants)
        tasks = [(i, self.variant(s, n_exchanges, v)) for i, (s, v) in enumerate(zip(starts, variants))]
        self.runs += len(tasks)
        self.runner.submit(tasks)
        out = gather(self.runner.results(), len(tasks))
        states = np.full((len(tasks), n_exchanges, 6), np.nan)
        times = np.full((len(tasks), n_exchanges), np.nan)
        made = np.zeros(len(tasks), dtype=int)
        failed = np.flatnonzero(np.isin(out["status"], (RunStatus.ERROR, RunStatus.INVALID)))
        if failed.size:  # a walk that raises is a fault, not a fall: no estimate may count it
            raise RuntimeError(f"stability walk {int(failed[0])}: {out['message'][int(failed[0])]}")
        for i, steps in enumerate(out["steps"]):
            made[i] = min(len(steps["time"]), n_exchanges)
            states[i, : made[i]] = steps["state_after"][: made[i]]
            times[i, : made[i]] = steps["time"][: made[i]]
        return states, times, out["status"], made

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
            One disturbance under test per start (:func:`disturbance`).

        Returns
        -------
        ndarray of bool, shape (m,)
            True where the walk completed them.
        """
        _, _, status, made = self.walks(starts, n_exchanges, variants)
        return (status == 0) & (made == n_exchanges)
