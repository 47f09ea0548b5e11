"""``mlflc sweep-poles``: run a sweep of controller designs, or list the best designs of a sweep file."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import typer

from .app import MAX_WORKERS, Command, ExitCode, Verbosity, app, fail, say, says, show, text_table

_EXAMPLE = """
Example: the pole grid around the Fig. 9 design (1,448 designs, about a minute on two cores);

then its ten best designs, and the five that track the stance leg best:

mlflc sweep-poles configs/sweeps/poles_grid.yaml

mlflc sweep-poles --top 10 sweeps/poles_grid.h5

mlflc sweep-poles --top 5 --by 'rms_error_deg[0]' sweeps/poles_grid.h5

stdout: the sweep file written (--json: the summary as JSON) or the --top table; progress, summary: stderr.
"""


def top_table(rows: list[dict]):
    """The rows of :func:`mlflc.sweep.top_designs` as a table: rank, row, name, the axes, poles, the metric.

    Parameters
    ----------
    rows : list of dict
        What :func:`mlflc.sweep.top_designs` returns (at least one row).

    Returns
    -------
    rich.table.Table
        The table.
    """
    axes = list(rows[0]["axes"])
    table = text_table(
        ("rank", "right"),
        ("row", "right"),
        "name",
        *((a, "right") for a in axes),
        "poles",
        (rows[0]["metric"], "right"),
    )
    for r in rows:
        table.add_row(
            str(r["rank"]),
            str(r["row"]),
            r["name"] or "-",
            *(f"{v:.5g}" if isinstance(v, float) else str(v) for v in (r["axes"][a] for a in axes)),
            r["poles"],
            f"{r['value']:.6g}",
        )
    return table


@app.command("sweep-poles", cls=Command, epilog=_EXAMPLE)
def sweep_poles_command(
    source: Path = typer.Argument(
        ..., metavar="SWEEP.yaml|SWEEP.h5", help="A sweep spec to run, or (with --top) a sweep file to read."
    ),
    sets: list[str] = typer.Option(
        [],
        "--set",
        metavar="KEY=VALUES",
        help="Add or replace an axis: 'poles.real=linspace(-1,-0.1,10)', "
        "'poles.pairs[0].im=[3,5,7]', 'controller.gains[0]=range(500,2001,500)'.",
    ),
    workers: int | None = typer.Option(
        None,
        "--workers",
        min=1,
        max=MAX_WORKERS,
        metavar="N",
        help="Worker processes (default: one per core); with local-dask, its workers.",
    ),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        metavar="ADDR",
        help="tcp://HOST:PORT of a Dask scheduler, or local-dask (default: "
        "$DASK_SCHEDULER_ADDRESS, else a local process pool).",
    ),
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Continue an interrupted sweep without redoing finished "
        "designs (refused if the spec or the base changed).",
    ),
    fail_fast: bool = typer.Option(
        False, "--fail-fast", help="Stop at the first design that diverges, raises or is invalid."
    ),
    out: Path = typer.Option(Path("sweeps"), "--out", metavar="DIR", help="Folder of the sweep file <name>.h5."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout (with --top: the rows)."),
    top: int | None = typer.Option(
        None, "--top", min=1, metavar="K", help="Print the best K completed designs of SWEEP.h5 (ties in row order)."
    ),
    by: str | None = typer.Option(
        None,
        "--by",
        metavar="METRIC",
        help="Metric for --top (default: the absolute index, E13): a scalar metric, NAME\\[i] for one joint "
        "of a vector metric, or NAME for its worst joint. Designs that fell are never ranked.",
    ),
):
    """Run a sweep of controller designs (a grid or random samples of poles and settings) into <out>/<name>.h5.

    Exit 0: every design has a result; 4: some diverged, raised or were invalid, or --fail-fast stopped the sweep.

    Exit 2: invalid input, or the sweep file exists (a sweep never overwrites one; --resume continues a .partial).

    With --top K, list the best designs of a sweep file instead.
    """
    from .. import sweep as sweeps
    from ..batch import WorkersLost
    from ..config import ConfigError
    from ..progress import progress_for
    from ..storage import OutputError, StorageError, note_when_stopped

    if top is not None:
        given = [
            name
            for name, value in (
                ("--set", sets),
                ("--workers", workers),
                ("--scheduler", scheduler),
                ("--resume", resume),
                ("--fail-fast", fail_fast),
            )
            if value
        ]
        if given:
            fail(f"sweep-poles --top reads a sweep file; {', '.join(given)} do not apply", ExitCode.INVALID)
        try:
            rows = sweeps.top_designs(source, top, *([by] if by else []))
        except ConfigError as exc:
            fail(f"sweep-poles: {exc}", ExitCode.INVALID)
        if as_json:
            typer.echo(json.dumps(rows))
        elif rows:
            show(top_table(rows))
        if not rows:
            say(f"sweep-poles: {source} has no completed designs")
        return
    if by is not None:
        fail(
            f"sweep-poles: --by ranks the designs --top K lists; give --top K and a sweep file, "
            f"or run {source} without --by",
            ExitCode.INVALID,
        )
    if source.suffix in (".h5", ".partial"):
        fail(
            f"sweep-poles: {source} is a sweep file: list its best designs with --top K, draw it with mlflc plot",
            ExitCode.INVALID,
        )
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    plan = None

    def again() -> str:
        """The command that continues this sweep."""
        import shlex

        return shlex.join(
            ["mlflc", "sweep-poles", str(source), *[f"--set={s}" for s in sets], "--out", str(out), "--resume"]
        )

    def when_stopped() -> str | None:
        if plan is None:
            return None
        _, partial = sweeps.output_paths(plan, out)
        return (
            f"sweep-poles: stopped; the finished designs are in {partial}: continue with {again()}"
            if partial.exists()
            else None
        )

    note_when_stopped(when_stopped)
    try:
        plan = sweeps.load_spec(source, sets)
        say(f"sweep-poles: {source.resolve()} -> {plan.name}, writing into {out.resolve()}", Verbosity.VERBOSE)
        progress = progress_for(plan.name, sys.stderr) if says() else None
        summary = sweeps.run_sweep(
            plan, out, workers=workers, scheduler=scheduler, resume=resume, fail_fast=fail_fast, progress=progress
        )
    except (ConfigError, OutputError) as exc:
        fail(f"sweep-poles: {exc}", ExitCode.INVALID)
    except (StorageError, WorkersLost) as exc:  # a full disk, dying workers
        fail(f"sweep-poles: {exc}; once that is fixed, continue with {again()}", ExitCode.ERROR)
    typer.echo(json.dumps(summary.as_json()) if as_json else str(summary.path))
    counts = ", ".join(f"{n} {name}" for name, n in summary.counts.items())
    where = (
        "already complete"
        if summary.complete and not summary.ran
        else f"in {summary.elapsed:.1f} s on {summary.executor}"
    )
    if summary.note:
        say(f"sweep-poles: {summary.note}")
    say(f"{summary.name}: {summary.n_designs} designs ({counts}) {where} -> {summary.path}")
    if summary.best:
        best = summary.best
        say(
            f"  best {best['metric']} {best['value']:.6g} (performance_index {best['performance_index']:.4g}): "
            f"row {best['row']}"
            f"{' (' + best['name'] + ')' if best['name'] else ''}, poles {best['poles']}"
        )
    if summary.stopped:
        typer.echo(f"  --fail-fast stopped at {summary.stopped}; continue with --resume", err=True)
    raise typer.Exit(ExitCode.FAILED_DESIGNS if summary.failed or summary.stopped else ExitCode.OK)
