"""Certification: the best designs of a search walked again from starts the search never saw.

The candidates are the best ``certify.best`` feasible trials by the first objective (with
several objectives, the feasible Pareto set, at most ``certify.best`` of it). Each runs every
scenario as an ensemble of ``certify.members`` members of ``ensemble.seed = certify.seed``:
member 0 is the unperturbed start, which the search never walks, and the others' starts come
from another seed than the search's (:func:`mlflc.tune.evaluate.search_members`). That
ensemble is exactly what ``mlflc run best.yaml --members M`` runs. Where a scenario has one
periodic gait, ``mlflc stability`` measures its Floquet multipliers and push recovery.

The winner is the best held-out design: feasible held-out before infeasible, then by the first
objective's held-out value (infeasible ones by their total violation).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from ..config import experiment_from_data
from ..design import pole_text
from ..ensemble import run_ensemble, wilson_interval
from ..sweep.axes import apply_assignment
from .evaluate import TrialWalks
from .runner import finite_or_none, trial_told
from .search import is_feasible, outcome
from .spec import TuneSpec


@dataclass
class Certified:
    """One candidate's search figures and held-out figures.

    Attributes
    ----------
    number : int
        Its trial in the study.
    params : dict
        Its parameters.
    search : dict
        The trial's attributes as the search told them (objectives under ``values``).
    held_out : dict
        As :func:`mlflc.tune.runner.trial_told` gives them for the held-out ensembles, with
        ``values``, ``violations`` and, per scenario, ``wilson`` (the walk fraction's 95 % interval).
    stability : dict of str to dict
        Per scenario: ``max_multiplier`` (least squares), the analysis's ``verdict`` (``orbitally
        stable``, ``unstable``, ``undecided`` where its two estimates disagree) and ``push_forward`` /
        ``push_backward`` (N·s), or ``reason`` where it was not measured.
    """

    number: int
    params: dict
    search: dict
    held_out: dict
    stability: dict = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """Every constraint holds over the held-out members."""
        return bool(self.held_out["feasible"])

    def rank(self, directions: list[str]) -> tuple:
        """Sort key: feasible first, then the first objective (held-out), then the violation.

        Parameters
        ----------
        directions : list of str
            ``minimize`` or ``maximize`` per objective.
        """
        violation = sum(max(v, 0.0) for v in self.held_out["violations"])
        value = self.held_out["values"][0]
        value = value if directions[0] == "minimize" else -value
        return (not self.feasible, violation if not self.feasible else 0.0, value)


def design_data(
    spec: TuneSpec, scenario: str, params: dict, members: int | None = None, seed: int | None = None
) -> dict:
    """A scenario's experiment data with a design's parameters set (and the held-out ensemble).

    Parameters
    ----------
    spec : TuneSpec
    scenario : str
        The scenario's name.
    params : dict
        The design's parameters.
    members, seed : int, optional
        ``ensemble.members`` and ``ensemble.seed`` (default ``certify``'s).

    Returns
    -------
    dict
        The experiment as a file would hold it.
    """
    data = copy.deepcopy(spec.scenario(scenario).experiment.as_written())
    apply_assignment(data, list(params.items()), f"tune {spec.name}: {scenario}")
    controller = data.get("controller") or {}
    if controller.get("poles") is not None:  # as a file writes them
        controller["poles"] = [pole_text(complex(p)) for p in controller["poles"]]
    ensemble = data.setdefault("ensemble", {}) or {}
    ensemble["members"] = members or spec.certify_members
    ensemble["seed"] = spec.certify_seed if seed is None else seed
    data["ensemble"] = ensemble
    return data


def candidates(study, spec: TuneSpec) -> list:
    """The trials to certify: feasible, best first (module docstring).

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    """
    import optuna

    done = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)) if is_feasible(t)]
    if len(spec.objectives) > 1:
        front = {t.number for t in study.best_trials}
        chosen = [t for t in done if t.number in front]
        return sorted(chosen, key=lambda t: t.number)[: spec.certify_best]
    sign = 1.0 if spec.objectives[0].direction == "minimize" else -1.0
    return sorted(done, key=lambda t: (sign * t.values[0], t.number))[: spec.certify_best]


def certify(study, spec: TuneSpec, executor=None, progress=None) -> list[Certified]:
    """Walk the candidates from held-out starts; best held-out first.

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    executor : optional
        From :func:`mlflc.batch.make_executor`.
    progress : callable, optional
        Called with a line of text per candidate.

    Returns
    -------
    list of Certified
        Sorted by :meth:`Certified.rank`; empty when the search found no feasible design.
    """
    directions = [o.direction for o in spec.objectives]
    out = []
    for trial in candidates(study, spec):
        params = dict(trial.params)
        walks = TrialWalks(spec, params, members=spec.certify_members)
        stability = {}
        for scenario in spec.scenarios:
            data = design_data(spec, scenario.name, params)
            experiment = experiment_from_data(data, f"held-out {scenario.name}", scenario.experiment.name)
            _, _, ensemble = run_ensemble(experiment, executor=executor)
            walks.record(
                scenario.name,
                range(ensemble.members),
                {"status": ensemble.status, "columns": ensemble.metrics, "message": ensemble.reasons},
            )
            if spec.certify_stability:
                stability[scenario.name] = _stability(experiment, executor)
        told = trial_told(spec, walks)
        walked: dict[str, int] = told.attrs["walked"]
        held_out = dict(told.attrs, values=told.values, violations=told.violations)
        held_out["wilson"] = {name: list(wilson_interval(n, spec.certify_members)) for name, n in walked.items()}
        search = dict(outcome(trial), values=list(trial.values))
        out.append(Certified(trial.number, params, search, held_out, stability))
        if progress is not None:
            fractions = ", ".join(f"{k} {v}/{spec.certify_members}" for k, v in walked.items())
            progress(f"trial {trial.number}: held-out {fractions}")
    return sorted(out, key=lambda c: c.rank(directions))


def _stability(experiment, executor) -> dict:
    """The Floquet multipliers and push recovery of a scenario's gait, or why they were not measured."""
    from ..config import ConfigError
    from ..stability.analysis import analyze
    from ..stability.fixed_point import MapFailure
    from ..stability.options import PushOptions, StabilityOptions

    try:
        result = analyze(experiment, StabilityOptions(push=PushOptions()), executor=executor)
    except ConfigError as exc:
        return {"reason": str(exc).splitlines()[0]}
    except MapFailure as exc:
        return {"reason": f"no limit cycle: {str(exc).splitlines()[0]}"}
    push = result.push
    return {
        "max_multiplier": float(result.multipliers_fit.max_modulus),
        "verdict": result.verdict,
        "push_forward": finite_or_none(push.forward.survived) if push is not None else None,
        "push_backward": finite_or_none(push.backward.survived) if push is not None else None,
    }
