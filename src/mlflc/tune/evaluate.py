"""A trial's walks: the members each scenario runs, what they measure, and when a trial is lost.

A trial runs every scenario from ``protocol.members`` perturbed starts: members 1 … N of the
scenario's ensemble with ``ensemble.seed = protocol.seed`` (E14; member 0, the unperturbed
start, is left to the held-out ensembles). Each member is a variant of the scenario (its
starting offsets, sensor seed and drawn values) with the trial's parameters set, run by the
variants engine. Its measures (:class:`mlflc.tune.spec.Measure`) are statistics over the
members that walked the whole duration; the walk fraction counts every member.

A trial is *stopped* (pruned) as soon as a constraint can no longer hold whatever the members
still to run do: more falls than the walk fraction allows, or a walked member beyond the bound
of a ``max`` (``min``) statistic.
"""

from __future__ import annotations

import math

import numpy as np

from ..batch.variants import Variant, experiment_with, result_columns
from ..ensemble import member_draws, member_offsets, member_variants, statistic
from ..metrics import parse_metric_key, select
from ..status import RunStatus
from .spec import WALK_FRACTION, Constraint, Measure, Objective, Scenario, TuneSpec

#: Stands for a measure that no member gave (none walked): the worst value, so a trial ranks last.
NO_VALUE = math.inf


def search_members(scenario: Scenario, members: int, seed: int) -> list[Variant]:
    """The starts a trial walks a scenario from: members 1 … ``members`` of its ensemble of ``seed``.

    Parameters
    ----------
    scenario : Scenario
    members : int
        How many.
    seed : int
        ``ensemble.seed`` of the starts (``protocol.seed``).

    Returns
    -------
    list of mlflc.batch.variants.Variant
        Each member's changes: initial offsets, sensor seed, own terrain and pushes, drawn values.
    """
    ensemble = experiment_with(
        scenario.experiment, (("ensemble.members", members + 1), ("ensemble.seed", seed)), f"scenario {scenario.name}"
    )
    angles, rates = member_offsets(ensemble)
    return member_variants(ensemble, angles, rates, member_draws(ensemble, f"scenario {scenario.name}"))


class TrialWalks:
    """The results of one trial's members, scenario by scenario, as they come in.

    Parameters
    ----------
    spec : TuneSpec
    params : dict of str to float or int
        The trial's parameters.
    members : int, optional
        Members per scenario (default ``spec.members``; the held-out ensembles have more).
    """

    def __init__(self, spec: TuneSpec, params: dict, members: int | None = None):
        self.spec = spec
        self.params = params
        n = members or spec.members
        self.status = {s.name: np.full(n, RunStatus.PENDING, dtype=np.int8) for s in spec.scenarios}
        self.columns = {s.name: result_columns(n) for s in spec.scenarios}
        self.messages: dict[str, str] = {}
        self.rk4_steps = 0
        self.stopped: str | None = None

    def record(self, scenario: str, members, result: dict) -> None:
        """Take a batch's result (:func:`mlflc.batch.variants.run_batch`) for ``members`` of ``scenario``.

        Parameters
        ----------
        scenario : str
        members : sequence of int
            The members (0 … N − 1) of the batch's rows, in order.
        result : dict
            The batch's result.
        """
        members = np.asarray(members, dtype=np.int64)
        self.status[scenario][members] = result["status"]
        for name, values in result["columns"].items():
            self.columns[scenario][name][members] = values
        self.rk4_steps += int(np.sum(result["columns"].get("rk4_steps", 0)))
        for status, message in zip(result["status"], result["message"]):
            if status != RunStatus.COMPLETED and message and scenario not in self.messages:
                self.messages[scenario] = f"{RunStatus(int(status)).label}: {message}"
        if self.spec.prune and self.stopped is None:
            self.stopped = self._impossible()

    @property
    def complete(self) -> bool:
        """Every member of every scenario has run."""
        return all(not np.any(s == RunStatus.PENDING) for s in self.status.values())

    @property
    def members_run(self) -> int:
        """Members that have run, over every scenario."""
        return int(sum(np.count_nonzero(s != RunStatus.PENDING) for s in self.status.values()))

    def walked(self, scenario: str) -> np.ndarray:
        """Whether each member of the scenario walked the whole duration (False while pending).

        Parameters
        ----------
        scenario : str
        """
        return self.status[scenario] == RunStatus.COMPLETED

    def value(self, measure: Measure, scenario: str) -> float:
        """The measure in one scenario (:data:`NO_VALUE` where no member walked).

        The walk fraction of a stopped trial counts its members still to run as walking: the
        most it could have reached.

        Parameters
        ----------
        measure : Measure
        scenario : str
        """
        status = self.status[scenario]
        if measure.metric == WALK_FRACTION:
            return (
                float(np.count_nonzero((status == RunStatus.COMPLETED) | (status == RunStatus.PENDING))) / status.size
            )
        walked = self.walked(scenario)
        if not walked.any():
            return NO_VALUE
        metric, index = parse_metric_key(measure.metric)
        values = select(self.columns[scenario][metric.name][walked], metric, index)
        result = float(statistic(values, measure.stat))
        return NO_VALUE if math.isnan(result) else result

    def scenarios_of(self, measure: Measure) -> list[str]:
        """The scenarios a measure is taken in: its own, or all.

        Parameters
        ----------
        measure : Measure
        """
        return [measure.scenario] if measure.scenario is not None else [s.name for s in self.spec.scenarios]

    def objective(self, objective: Objective) -> float:
        """An objective's value: its worst scenario's (infinitely bad where no member walked).

        Parameters
        ----------
        objective : Objective
        """
        values = [self.value(objective, s) for s in self.scenarios_of(objective)]
        sign = 1.0 if objective.direction == "minimize" else -1.0
        if any(math.isinf(v) for v in values):
            return sign * math.inf
        return max(values) if sign > 0 else min(values)

    def violations(self) -> list[float]:
        """Each constraint's violation in each of its scenarios, relative to its bound (≤ 0: it holds).

        In the order of ``spec.constraints``, then of their scenarios; +inf where the measure has
        no value. A walk fraction below its bound adds the share of the walks' time its members
        did not walk (:meth:`unwalked_time`): among designs that fall, those that fall later rank
        closer to feasible, which the sampler learns from.
        """
        out = []
        for constraint in self.spec.constraints:
            for scenario in self.scenarios_of(constraint):
                v = violation(constraint, self.value(constraint, scenario))
                if constraint.metric == WALK_FRACTION and v > 0:
                    v += self.unwalked_time(scenario)
                out.append(v)
        return out

    def unwalked_time(self, scenario: str) -> float:
        """The share of the scenario's duration its members that ran did not walk, in [0, 1].

        Parameters
        ----------
        scenario : str
        """
        ran = self.status[scenario] != RunStatus.PENDING
        if not ran.any():
            return 1.0
        duration = self.spec.scenario(scenario).experiment.simulation.duration
        walked = np.where(self.walked(scenario), 1.0, np.clip(self.columns[scenario]["t_end"] / duration, 0.0, 1.0))
        return float(1.0 - np.mean(np.nan_to_num(walked[ran], nan=0.0)))

    @property
    def feasible(self) -> bool:
        """Every member ran and every constraint holds."""
        return self.complete and self.stopped is None and all(v <= 0 for v in self.violations())

    def _impossible(self) -> str | None:
        """Why no outcome of the members still to run can meet a constraint, or None."""
        for constraint in self.spec.constraints:
            for scenario in self.scenarios_of(constraint):
                status = self.status[scenario]
                if constraint.metric == WALK_FRACTION:
                    if constraint.low is not None and self.value(constraint, scenario) < constraint.low:
                        fell = int(np.count_nonzero((status != RunStatus.COMPLETED) & (status != RunStatus.PENDING)))
                        bound = f"{constraint.label} >= {constraint.low:g}"
                        return f"{fell} of {status.size} members did not walk {scenario} ({bound})"
                    continue
                walked = self.walked(scenario)
                if not walked.any() or constraint.stat not in ("min", "max"):
                    continue
                metric, index = parse_metric_key(constraint.metric)
                values = select(self.columns[scenario][metric.name][walked], metric, index)
                if constraint.stat == "max" and constraint.high is not None and np.nanmax(values) > constraint.high:
                    return f"{constraint.metric} {np.nanmax(values):.4g} > {constraint.high:g} in {scenario}"
                if constraint.stat == "min" and constraint.low is not None and np.nanmin(values) < constraint.low:
                    return f"{constraint.metric} {np.nanmin(values):.4g} < {constraint.low:g} in {scenario}"
        return None


def violation(constraint: Constraint, value: float) -> float:
    """How far a value lies outside a constraint's bounds, relative to the bound (≤ 0 inside).

    Parameters
    ----------
    constraint : Constraint
    value : float
        The measure (inf where it has none).

    Returns
    -------
    float
        The largest of ``(low − value) / |low|`` and ``(value − high) / |high|`` (a bound of 0
        divides by 1); +inf for an infinite value.
    """
    if math.isinf(value) or math.isnan(value):
        return math.inf
    worst = -math.inf
    if constraint.low is not None:
        worst = max(worst, (constraint.low - value) / (abs(constraint.low) or 1.0))
    if constraint.high is not None:
        worst = max(worst, (value - constraint.high) / (abs(constraint.high) or 1.0))
    return worst
