"""The trials' walks on the variants engine: every scenario's members of every trial in flight.

One :class:`~mlflc.batch.variants.VariantRunner` per scenario sends its members to the
executor, the trial's parameters among each member's changes (applied as a sweep's are, so
pole keys keep conjugate pairs). The runners share the executor's slots; a new trial is asked
for while its batches can still be queued behind the running ones, so the workers do not wait
for the sampler. A trial is told as soon as its last member has run, or as soon as it is
stopped (:class:`mlflc.tune.evaluate.TrialWalks`): its members not yet started are not run.
"""

from __future__ import annotations

import math

from ..batch.variants import Variant, VariantRunner, batch_size, results_of
from ..sweep.axes import apply_assignment
from .evaluate import TrialWalks, search_members
from .search import Search, Told
from .spec import TuneSpec

#: Trials in flight at most per worker (more only cost memory and the sampler's information).
TRIALS_PER_WORKER = 1


def trial_told(spec: TuneSpec, walks: TrialWalks) -> Told:
    """What a trial's walks tell the study: objectives, violations and the figures the report shows.

    Parameters
    ----------
    spec : TuneSpec
    walks : TrialWalks
        Complete, or stopped.
    """
    measures = {}
    for measure in (*spec.objectives, *spec.constraints):
        for scenario in walks.scenarios_of(measure):
            measures[f"{measure.label} @ {scenario}" if measure.scenario is None else measure.label] = finite_or_none(
                walks.value(measure, scenario)
            )
    walked = {s.name: int(walks.walked(s.name).sum()) for s in spec.scenarios}
    return Told(
        values=[walks.objective(o) for o in spec.objectives],
        violations=walks.violations(),
        attrs={
            "feasible": walks.feasible,
            "stopped": walks.stopped or "",
            "members_run": walks.members_run,
            "walked": walked,
            "measures": measures,
            "messages": walks.messages,
            "rk4_steps": walks.rk4_steps,
        },
    )


def finite_or_none(value: float) -> float | None:
    """A figure as the study and the JSON keep it: None for an infinite or NaN one.

    Parameters
    ----------
    value : float
    """
    return float(value) if math.isfinite(value) else None


def run_trials(spec: TuneSpec, search: Search, executor=None, progress=None) -> int:
    """Run trials to the study's total: their members on ``executor`` (or here, one after another).

    Parameters
    ----------
    spec : TuneSpec
    search : Search
    executor : optional
        From :func:`mlflc.batch.make_executor`.
    progress : callable, optional
        Called with the study after each trial is told.

    Returns
    -------
    int
        The trials this process told.
    """
    runners = [
        VariantRunner(s.experiment, executor, apply=apply_assignment, source=f"tune {spec.name}: {s.name}")
        for s in spec.scenarios
    ]
    members = [search_members(s, spec.members, spec.seed) for s in spec.scenarios]
    workers = executor.workers if executor is not None else 1
    size = batch_size(spec.members, workers, per_worker=2)
    in_flight_trials = 1 if workers == 1 else TRIALS_PER_WORKER * workers
    rows: dict[int, tuple[int, list]] = {}  # row -> (trial, the members of its batch)
    walks: dict[int, TrialWalks] = {}
    next_row = 0
    told = 0

    def batches(number: int, scenario: int, changes: list):
        """A trial's batches of one scenario, made as the runner takes them: none once it stopped."""
        nonlocal next_row
        for start in range(0, spec.members, size):
            trial = walks.get(number)
            if trial is None or trial.stopped is not None:
                return
            chunk = list(range(start, min(start + size, spec.members)))
            tasks = []
            for m in chunk:
                variant = members[scenario][m]
                tasks.append(
                    (next_row, Variant(changes=(*changes, *variant.changes), label=f"trial {number}, {variant.label}"))
                )
                rows[next_row] = (number, chunk)
                next_row += 1
            yield tasks

    search.fail_stale()
    try:
        while True:
            while len(walks) < in_flight_trials and (asked := search.ask()) is not None:
                trial, params = asked
                walks[trial.number] = TrialWalks(spec, params)
                changes = list(params.items())
                for i, runner in enumerate(runners):
                    runner.submit_batches(batches(trial.number, i, changes))
            if not walks:
                if search.finished():
                    return told
                search.wait_for_others()
                continue
            for index, result in results_of(runners):
                search.heartbeat()
                number, chunk = rows[int(result["rows"][0])]
                for row in result["rows"]:
                    rows.pop(int(row), None)
                trial_walks = walks.get(number)
                if trial_walks is None:  # a stopped trial's batch that was already running
                    break
                trial_walks.record(spec.scenarios[index].name, chunk, result)
                if trial_walks.complete or trial_walks.stopped is not None:
                    search.tell(number, trial_told(spec, walks.pop(number)))
                    told += 1
                    if progress is not None:
                        progress(search.study)
                break
            else:  # nothing in flight nor queued, yet trials untold: their members were lost
                raise RuntimeError(f"tune: trials {sorted(walks)} have members that were never run")
    except BaseException:
        search.abandon()
        raise
