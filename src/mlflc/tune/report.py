"""``report.md`` and ``report.html``: what a search found, beside what the held-out starts say of it."""

from __future__ import annotations

import html
import math
from collections import Counter
from contextlib import suppress
from pathlib import Path

from ..storage import write_text
from .certify import Certified
from .search import is_feasible, outcome
from .spec import TuneSpec

#: Figures' resolution, dots per inch.
FIGURE_DPI = 110
#: Rows of the table of the search's best trials.
BEST_ROWS = 10


def _number(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def binding_constraint(study, checks: list[str]) -> str | None:
    """The constraint check that most finished trials violate (what binds when nothing is feasible).

    Parameters
    ----------
    study : optuna.Study
    checks : list of str
        The constraint checks' names, in the order of each trial's violations.
    """
    import optuna

    violated: Counter[str] = Counter()
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        for name, value in zip(checks, outcome(t).get("violations") or []):
            if value > 0:
                violated[name] += 1
    if not violated:
        return None
    return ", ".join(f"{name} ({n} trials)" for name, n in violated.most_common(3))


def sections(study, spec: TuneSpec, certified: list[Certified], summary: dict) -> list[tuple[str, list]]:
    """The report as (heading, blocks): a block is text, or a table (a list of rows, the first the header).

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    certified : list of Certified
        Best held-out first.
    summary : dict
        ``seconds`` and ``workers`` of this run.
    """
    import optuna

    labels = [o.label for o in spec.objectives]
    scenarios = [s.name for s in spec.scenarios]
    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    feasible = [t for t in done if is_feasible(t)]
    sign = 1.0 if spec.objectives[0].direction == "minimize" else -1.0
    best = sorted(feasible, key=lambda t: sign * t.values[0])[:BEST_ROWS]
    out: list[tuple[str, list]] = []
    out.append(
        (
            f"mlflc tune: {spec.name}",
            [
                spec.description,
                f"{len(done)} trials finished, {len(feasible)} feasible; sampler {spec.sampler}, "
                f"{spec.members} members per scenario (seed {spec.seed}); held-out: {spec.certify_members} members "
                f"(seed {spec.certify_seed}). This run: {summary['seconds']:.0f} s on {summary['workers']} worker(s).",
                "Scenarios: " + ", ".join(f"{s.name} ({s.source})" for s in spec.scenarios) + ".",
                "Objectives: "
                + ", ".join(f"{o.direction} {o.label}" for o in spec.objectives)
                + ". Constraints: "
                + (", ".join(_constraint_text(c) for c in spec.constraints) or "none")
                + ".",
            ],
        )
    )
    if not feasible:
        out.append(
            (
                "Nothing feasible",
                [
                    "No trial met every constraint in every scenario. The constraints violated most often: "
                    f"{binding_constraint(study, spec.checks) or 'none recorded'}. The closest trials (least "
                    "total violation) and the history below show how near the search came.",
                    _closest(done, spec, scenarios),
                ],
            )
        )
    header = ["trial", *[p.key for p in spec.space], *labels, *[f"walked {s}" for s in scenarios]]
    rows = [header]
    for t in best:
        walked = outcome(t).get("walked", {})
        rows.append(
            [
                str(t.number),
                *[_number(t.params[p.key]) for p in spec.space],
                *[_number(v) for v in t.values],
                *[f"{walked.get(s, '–')}/{spec.members}" for s in scenarios],
            ]
        )
    if best:
        out.append(("The search's best feasible trials", [rows]))
    if certified:
        header = [
            "trial",
            "scenario",
            "walked (search)",
            "walked (held-out)",
            "95 % interval",
            *[f"{label} search / held-out" for label in labels],
            "max multiplier",
            "push fwd / back, N·s",
        ]
        rows = [header]
        for c in certified:
            for s in scenarios:
                low, high = c.held_out["wilson"][s]
                stability = c.stability.get(s, {})
                rows.append(
                    [
                        str(c.number) + (" (winner)" if c is certified[0] and c.feasible else ""),
                        s,
                        f"{c.search.get('walked', {}).get(s, '–')}/{spec.members}",
                        f"{c.held_out['walked'][s]}/{spec.certify_members}",
                        f"{low:.3f}–{high:.3f}",
                        *[f"{_number(a)} / {_number(b)}" for a, b in zip(c.search["values"], c.held_out["values"])],
                        f"{_number(stability.get('max_multiplier'))} ({stability.get('verdict', '?')})"
                        if "reason" not in stability
                        else "n/a",
                        f"{_number(stability.get('push_forward'))} / {_number(stability.get('push_backward'))}"
                        if "reason" not in stability
                        else stability["reason"][:60],
                    ]
                )
        winner = certified[0]
        verdict = (
            f"The winner is trial {winner.number}: every constraint holds over the held-out starts. "
            "`best.yaml` is it: `mlflc run best.yaml` runs its held-out ensemble."
            if winner.feasible
            else "No certified design meets every constraint over the held-out starts; `best.yaml` is the closest "
            f"(trial {winner.number}), not a design that passes."
        )
        out.append(("Certification on held-out starts", [verdict, rows]))
        out.append(
            (
                "The winner's design",
                [[["key", "value"], *[[k, _number(v, 6)] for k, v in winner.params.items()]]],
            )
        )
    return out


def _closest(done: list, spec: TuneSpec, scenarios: list[str]) -> list:
    """A table of the finished trials of least total violation."""

    def total(t) -> float:
        return sum(max(v, 0.0) for v in outcome(t).get("violations") or [math.inf])

    rows = [["trial", *[p.key for p in spec.space], "total violation", *[f"walked {s}" for s in scenarios]]]
    for t in sorted(done, key=total)[:BEST_ROWS]:
        walked = outcome(t).get("walked", {})
        rows.append(
            [
                str(t.number),
                *[_number(t.params[p.key]) for p in spec.space],
                _number(total(t)),
                *[f"{walked.get(s, '–')}/{spec.members}" for s in scenarios],
            ]
        )
    return rows


def _constraint_text(c) -> str:
    bounds = " and ".join(
        part
        for part in (f">= {c.low:g}" if c.low is not None else "", f"<= {c.high:g}" if c.high is not None else "")
        if part
    )
    return f"{c.label} {bounds}" + ("" if c.scenario else " in every scenario")


def _markdown_table(rows: list) -> str:
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows[1:]]
    return "\n".join(lines)


def _html_table(rows: list) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows[1:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_figures(study, spec: TuneSpec, certified: list[Certified], out: Path) -> list[Path]:
    """The history, the Pareto front (several objectives), the importances and the winner's torques.

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    certified : list of Certified
        Best held-out first; the first one's walk is drawn.
    out : pathlib.Path
        The folder.

    Returns
    -------
    list of pathlib.Path
    """
    from ..config import experiment_from_data
    from ..plots import save_figure
    from ..plots.time_series import torques_figure
    from ..plots.tune import history_figure, importance_figure, pareto_figure
    from ..simulation import simulate
    from .certify import design_data

    labels = [o.label for o in spec.objectives]
    paths = [
        save_figure(
            history_figure(study, labels, [o.direction for o in spec.objectives], is_feasible),
            out / "history.png",
            FIGURE_DPI,
        )
    ]
    if len(spec.objectives) > 1:
        paths.append(save_figure(pareto_figure(study, labels, is_feasible), out / "pareto.png", FIGURE_DPI))
    with suppress(RuntimeError, ValueError):  # too few finished trials, or parameters that never varied
        figure = importance_figure(study, spec.objectives[0].direction)
        paths.append(save_figure(figure, out / "importance.png", FIGURE_DPI))
    if certified:
        scenario = spec.scenarios[0]
        data = design_data(spec, scenario.name, certified[0].params)
        data.pop("ensemble", None)
        run = simulate(experiment_from_data(data, f"winner on {scenario.name}", scenario.experiment.name))
        paths.append(save_figure(torques_figure(run), out / "winner_torques.png", FIGURE_DPI))
    return paths


def write_report(study, spec: TuneSpec, certified: list[Certified], summary: dict, out: Path, figures: list[Path]):
    """Write ``report.md`` and ``report.html`` into ``out``; returns their paths.

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    certified : list of Certified
    summary : dict
        ``seconds`` and ``workers`` of this run.
    out : pathlib.Path
    figures : list of pathlib.Path
        The figures to show, in ``out``.
    """
    parts = sections(study, spec, certified, summary)
    md, body = [], []
    for i, (heading, blocks) in enumerate(parts):
        md.append(("# " if i == 0 else "## ") + heading)
        body.append(f"<h{1 if i == 0 else 2}>{html.escape(heading)}</h{1 if i == 0 else 2}>")
        for block in blocks:
            if isinstance(block, list):
                md.append(_markdown_table(block))
                body.append(_html_table(block))
            elif block:
                md.append(block)
                body.append(f"<p>{html.escape(block)}</p>")
    md.append("## Figures")
    body.append("<h2>Figures</h2>")
    for path in figures:
        md.append(f"![{path.stem}]({path.name})")
        body.append(f"<figure><img src='{html.escape(path.name)}' alt='{html.escape(path.stem)}'></figure>")
    style = "body{font-family:sans-serif;max-width:75em;margin:auto}td,th{border:1px solid #ccc;padding:2px 6px}"
    page = (
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(spec.name)}</title>"
        f"<style>table{{border-collapse:collapse}}{style}</style></head><body>{''.join(body)}</body></html>\n"
    )
    return [write_text(out / "report.md", "\n\n".join(md) + "\n"), write_text(out / "report.html", page)]
