"""``mlflc check RUN``: what Lemma 3 says along a run, and how much of it the FSCs spend sliding."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .app import ExitCode, Verbosity, app, fail, say, show, text_table

SURFACES = ("S1 (stance)", "S2 (torso)", "S3 (swing)")
KEYS = ("lemma3_holds", "lemma3_min_margin", "lemma3_needed_gain_p95", "boundary_layer")

_EXAMPLE = """
Example: a 2 s Fig. 9 walk, then Lemma 3 along it (run prints its run directory on stdout):

mlflc check "$(mlflc --quiet run configs/paper/fig09_small_error.yaml simulation.duration=2)"
"""


@app.command("check", epilog=_EXAMPLE)
def check_command(
    run: Path = typer.Argument(..., metavar="RUN", help="A run directory or its result.h5."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
):
    """Lemma 3 along a run (E18): how often G_l,u > |F_l|/g_ℓ held, its margin, the gain needed, the boundary layer."""
    from ..config import ConfigError, experiment_from_data
    from ..metrics import json_value
    from ..results import ResultFileError, open_result, read_metrics

    try:
        with open_result(run) as f:
            metrics = read_metrics(f["metrics"])
            config_yaml = str(f.attrs["config_yaml"])
            status = str(f.attrs["status"])
        missing = [k for k in (*KEYS, "lemma3_g_lower_min") if k not in metrics]
        if missing:
            raise ResultFileError(
                f"{run}: the run file has no Lemma 3 metrics ({', '.join(missing)}); "
                "it was written by an older mlflc: run the experiment again"
            )
        import yaml

        experiment = experiment_from_data(yaml.safe_load(config_yaml), str(run), "run")
    except (ResultFileError, ConfigError) as exc:
        fail(f"check: {exc}", ExitCode.INVALID)
    say(f"check: {Path(run).resolve()}", Verbosity.VERBOSE)
    gains = experiment.controller.gains
    summary = {
        "run": str(run),
        "status": status,
        "actuation": experiment.controller.actuation,
        "gains": list(gains),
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
    if as_json:
        typer.echo(json.dumps(summary))
        return
    from rich.console import Group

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
            f"{gains[l]:g}",
            f"{metrics['lemma3_holds'][l]:.1%}",
            f"{metrics['lemma3_min_margin'][l]:.5g}",
            f"{metrics['lemma3_needed_gain_p95'][l]:.5g}",
            f"{metrics['boundary_layer'][l]:.1%}",
        )
    show(
        Group(
            f"Lemma 3 along {run} ({status}, {experiment.controller.actuation} actuation)",
            table,
            f"smallest g_ℓ = λ_min(C0ᵀG): {metrics['lemma3_g_lower_min']:.4g} s/(kg·m²)"
            + ("  (not positive: no gain satisfies Lemma 3 there)" if metrics["lemma3_g_lower_min"] <= 0 else ""),
        )
    )
