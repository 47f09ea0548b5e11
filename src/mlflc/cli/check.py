"""``mlflc check RUN``: what Lemma 3 says along a run, and how much of it the FSCs spend sliding."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .app import ExitCode, app, fail

SURFACES = ("S1 (stance)", "S2 (torso)", "S3 (swing)")
KEYS = ("lemma3_holds", "lemma3_min_margin", "lemma3_needed_gain_p95", "boundary_layer")


@app.command("check")
def check_command(
    run: Path = typer.Argument(..., metavar="RUN", help="A run directory or its result.h5."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
):
    """Lemma 3 along a run (E18): how often G_l,u > |F_l|/g_ℓ held, its margin, the gain needed, the boundary layer.

    Example: mlflc check runs/fig09_small_error-*/ --json
    """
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
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"Lemma 3 along {run} ({status}, {experiment.controller.actuation} actuation)")
    for column in (
        "surface",
        "G_u (N·m)",
        "condition holds",
        "min margin (N·m)",
        "needed gain, 95 % (N·m)",
        "inside boundary layer",
    ):
        table.add_column(column, justify="right")
    for l in range(3):
        table.add_row(
            SURFACES[l],
            f"{gains[l]:g}",
            f"{metrics['lemma3_holds'][l]:.1%}",
            f"{metrics['lemma3_min_margin'][l]:.5g}",
            f"{metrics['lemma3_needed_gain_p95'][l]:.5g}",
            f"{metrics['boundary_layer'][l]:.1%}",
        )
    console = Console()
    console.print(table)
    console.print(
        f"smallest g_ℓ = λ_min(C0ᵀG): {metrics['lemma3_g_lower_min']:.4g} s/(kg·m²)"
        + ("  (not positive: no gain satisfies Lemma 3 there)" if metrics["lemma3_g_lower_min"] <= 0 else "")
    )
