"""Figures of a search (``mlflc tune``): its history, its Pareto front and what mattered."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .style import new_figure


def _finished(study):
    import optuna

    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def history_figure(study, labels: list[str], directions: list[str], feasible):
    """Each trial's first objective, feasible or not, and the best feasible value so far.

    Parameters
    ----------
    study : optuna.Study
    labels : list of str
        The objectives' labels.
    directions : list of str
        ``minimize`` or ``maximize`` per objective.
    feasible : callable
        ``feasible(trial)``: whether a finished trial met every constraint.
    """
    fig = new_figure(8, 4.5)
    ax = fig.subplots()
    trials = _finished(study)
    numbers = np.array([t.number for t in trials])
    values = np.array([t.values[0] if t.values else math.nan for t in trials], dtype=float)
    ok = np.array([bool(feasible(t)) for t in trials])
    shown = np.isfinite(values)
    ax.scatter(numbers[shown & ~ok], values[shown & ~ok], s=10, color="0.65", label="infeasible")
    ax.scatter(numbers[shown & ok], values[shown & ok], s=14, color="C0", label="feasible")
    if ok.any():
        best = np.where(ok, values, math.inf if directions[0] == "minimize" else -math.inf)
        running = np.minimum.accumulate(best) if directions[0] == "minimize" else np.maximum.accumulate(best)
        ok = np.isfinite(running)
        ax.step(numbers[ok], running[ok], where="post", color="C3", label="best feasible so far")
    ax.set_xlabel("trial")
    ax.set_ylabel(labels[0])
    ax.set_title("Optimisation history")
    ax.legend(loc="best", fontsize="small")
    return fig


def pareto_figure(study, labels: list[str], feasible):
    """The first two objectives of every finished trial, the feasible Pareto front marked.

    Parameters
    ----------
    study : optuna.Study
    labels : list of str
        The objectives' labels.
    feasible : callable
        ``feasible(trial)``: whether a finished trial met every constraint.
    """
    fig = new_figure(6.5, 5)
    ax = fig.subplots()
    trials = _finished(study)
    front = {t.number for t in study.best_trials}
    for t in trials:
        if not t.values or not all(math.isfinite(v) for v in t.values[:2]):
            continue
        on_front = t.number in front and feasible(t)
        ax.scatter(*t.values[:2], s=24 if on_front else 10, color="C3" if on_front else "0.6")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title("Pareto front (red: feasible, non-dominated)")
    return fig


def importance_figure(study, direction: str):
    """The parameters' importances for the first objective (PED-ANOVA, over the finished trials).

    Parameters
    ----------
    study : optuna.Study
    direction : str
        The first objective's, ``minimize`` or ``maximize`` (PED-ANOVA looks for low values).
    """
    import optuna

    with warnings.catch_warnings():  # that it looks for low values: the target is turned so
        warnings.simplefilter("ignore", UserWarning)
        importances = optuna.importance.get_param_importances(
            study,
            evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
            target=lambda t: t.values[0] if direction == "minimize" else -t.values[0],
        )
    names = list(importances)[::-1]
    fig = new_figure(7, 0.4 * max(3, len(names)) + 1.5)
    ax = fig.subplots()
    ax.barh(names, [importances[n] for n in names], color="C0")
    ax.set_xlabel("importance (PED-ANOVA)")
    ax.set_title("What mattered")
    return fig
