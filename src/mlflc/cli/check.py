"""``mlflc check RUN``: what Lemma 3 says along a run, and how much of it the FSCs spend sliding."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .app import Command, ExitCode, Verbosity, app, fail, say, show, text_table

SURFACES = ("S1 (stance)", "S2 (torso)", "S3 (swing)")
KEYS = ("lemma3_holds", "lemma3_min_margin", "lemma3_needed_gain_p95", "boundary_layer")

_EXAMPLE = """
Example: a 2 s Fig. 9 walk, then Lemma 3 along it (run prints its run directory on stdout):

mlflc check "$(mlflc --quiet run configs/paper/fig09_small_error.yaml simulation.duration=2)"

The newest Fig. 9 run (run points runs/latest-NAME at each experiment's newest run), then every one so far:

mlflc check runs/latest-fig09_small_error

mlflc check runs/fig09_small_error-*/
"""


@app.command("check", cls=Command, epilog=_EXAMPLE)
def check_command(
    runs: list[Path] = typer.Argument(..., metavar="RUN...", help="Run directories or their result.h5 files."),
    as_json: bool = typer.Option(
        False, "--json", help="Print the summary as JSON on stdout (one object; a list for several runs)."
    ),
):
    """Lemma 3 along runs (E18): how often G_l,u > |F_l|/g_ℓ held, its margin, the gain needed, the boundary layer.

    Every run is read and checked before anything is printed.
    """
    from ..results import ResultFileError
    from ..runfile import read_summary

    try:
        summaries = [read_summary(run) for run in runs]
        for run, summary in zip(runs, summaries):
            missing = [k for k in (*KEYS, "lemma3_g_lower_min") if k not in summary.metrics]
            if missing:
                raise ResultFileError(
                    f"{run}: the run file has no Lemma 3 metrics ({', '.join(missing)}); "
                    "it was written by an older mlflc: run the experiment again"
                )
    except ResultFileError as exc:
        fail(f"check: {exc}", ExitCode.INVALID)
    for run in runs:
        say(f"check: {Path(run).resolve()}", Verbosity.VERBOSE)
    if as_json:
        reports = [lemma3_report(run, summary) for run, summary in zip(runs, summaries)]
        typer.echo(json.dumps(reports[0] if len(reports) == 1 else reports))
        return
    from rich.console import Group

    show(Group(*(lemma3_table(run, summary) for run, summary in zip(runs, summaries))))


def lemma3_report(run: Path, summary) -> dict:
    """Lemma 3 along one run (a :class:`mlflc.runfile.RunSummary`) as a JSON object.

    Parameters
    ----------
    run : pathlib.Path
        The run's file or folder, as given.
    summary : mlflc.runfile.RunSummary
        What the run file holds.

    Returns
    -------
    dict
        The run, its status, actuation and gains, the smallest g_ℓ, and per surface the Lemma 3
        metrics.

    References
    ----------
    docs/paper-notes.md E18.
    """
    from ..metrics import json_value

    metrics = summary.metrics
    return {
        "run": str(run),
        "status": summary.status,
        "actuation": summary.experiment.controller.actuation,
        "gains": list(summary.experiment.controller.gains),
        "g_lower_min": json_value(metrics["lemma3_g_lower_min"]),
        "surfaces": [
            {
                "surface": l + 1,
                "holds_fraction": json_value(metrics["lemma3_holds"][l]),
                "min_margin": json_value(metrics["lemma3_min_margin"][l]),
                "needed_gain_p95": json_value(metrics["lemma3_needed_gain_p95"][l]),
                "boundary_layer_fraction": json_value(metrics["boundary_layer"][l]),
            }
            for l in range(3)
        ],
    }


def lemma3_table(run: Path, summary):
    """Lemma 3 along one run as a titled table and a line on the smallest g_ℓ.

    Parameters
    ----------
    run : pathlib.Path
        The run's file or folder, as given.
    summary : mlflc.runfile.RunSummary
        What the run file holds.

    Returns
    -------
    rich.console.Group
        The title, the table and the line.

    References
    ----------
    docs/paper-notes.md E18.
    """
    from rich.console import Group

    metrics, controller = summary.metrics, summary.experiment.controller
    table = text_table(
        *(
            (column, "right")
            for column in (
                "surface",
                "G_u (N·m)",
                "condition holds",
                "min margin (N·m)",
                "needed gain, 95 % (N·m)",
                "inside boundary layer",
            )
        )
    )
    for l in range(3):
        table.add_row(
            SURFACES[l],
            f"{controller.gains[l]:g}",
            f"{metrics['lemma3_holds'][l]:.1%}",
            f"{metrics['lemma3_min_margin'][l]:.5g}",
            f"{metrics['lemma3_needed_gain_p95'][l]:.5g}",
            f"{metrics['boundary_layer'][l]:.1%}",
        )
    return Group(
        f"Lemma 3 along {run} ({summary.status}, {controller.actuation} actuation)",
        table,
        f"smallest g_ℓ = λ_min(C0ᵀG): {metrics['lemma3_g_lower_min']:.4g} s/(kg·m²)"
        + ("  (not positive: no gain satisfies Lemma 3 there)" if metrics["lemma3_g_lower_min"] <= 0 else ""),
    )
