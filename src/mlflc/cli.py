"""The ``mlflc`` command line.

Exit codes (all commands):

====  ==========================================================================
0     success; for ``run``: every experiment walked its whole duration
1     anything else went wrong (a bug, a full disk, ...)
2     invalid input: a bad experiment file, override, option or run file
3     ``run``: an experiment fell or diverged (its run directory is still written)
4     ``sweep-poles``: the sweep finished, but some designs failed (or ``--fail-fast`` stopped it)
130   interrupted (Ctrl-C); nothing half-written is left looking finished
====  ==========================================================================

For several experiments, ``run`` validates them all before running any (exit 2 if one is
invalid, nothing written), then exits with the worst code by severity 1 > 3 > 0.
Heavy modules are imported inside the commands so that ``mlflc --help`` answers at once.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import List, Optional

import typer

EXIT_OK, EXIT_ERROR, EXIT_INVALID, EXIT_FELL, EXIT_FAILED_DESIGNS = 0, 1, 2, 3, 4
_SEVERITY = {EXIT_OK: 0, EXIT_FELL: 1, EXIT_ERROR: 2}

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Multi-Layer Fuzzy Logic Controller (Tu & Lee 2004) for a three-link biped: run, design, "
    "validate, plot and sweep experiments.",
    epilog="Exit codes: 0 success, 1 other error, 2 invalid input, 3 run fell or diverged, "
    "4 sweep finished with failed designs, 130 interrupted.",
)


class UserError(Exception):
    """Invalid input: printed as one line, exit code 2."""


def _fail(message: str, code: int) -> None:
    typer.echo(message, err=True)
    raise typer.Exit(code)


def _experiment_files(paths: List[str]) -> List[Path]:
    files: List[Path] = []
    for item in paths:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
            if not found:
                raise UserError(f"{path}: folder has no .yaml experiment files")
            files.extend(found)
        else:
            files.append(path)
    return files


def _format_vector(v) -> str:
    return "[" + ", ".join("—" if x != x else f"{x:.4g}" for x in v) + "]"


def _summary_single(run_dir: Path, result) -> str:
    from .results import METRIC_UNITS

    lines = [f"{result.experiment.name}: {result.status}   ({run_dir})"]
    for name, value in result.metrics.items():
        text = _format_vector(value) if hasattr(value, "__len__") else f"{value:.6g}"
        lines.append(f"  {name:<20} {text:<40} {METRIC_UNITS[name]}")
    return "\n".join(lines)


def _summary_table(rows) -> str:
    header = f"{'experiment':<24} {'status':<10} {'PI':>9} {'rms error θ1,θ2,θ3 (deg)':<28} {'steps':>5} " \
             f"{'dist m':>7}  run"
    lines = [header, "-" * len(header)]
    for row in rows:
        if row["status"] == "error":
            lines.append(f"{row['name']:<24} {'error':<10} {row['message']}")
            continue
        m = row["metrics"]
        lines.append(
            f"{row['name']:<24} {row['status']:<10} {m['performance_index']:>9.4g} "
            f"{_format_vector(m['rms_error_deg']):<28} {m['steps']:>5} {m['distance']:>7.3f}  {row['run_dir']}"
        )
    return "\n".join(lines)


def _experiments_from_items(command: str, items: List[str]):
    """Split CLI items into files and overrides, load every file; (experiments, errors, single_file).

    Raises ``UserError`` when no file or folder is given or a folder holds no experiment.
    """
    from .config import ConfigError, load_config

    overrides = [i for i in items if "=" in i]
    paths = [i for i in items if "=" not in i]
    if not paths:
        raise UserError(f"{command}: give at least one experiment file or folder")
    files = _experiment_files(paths)
    experiments, errors = [], []
    for file in files:
        try:
            experiments.append((file, load_config(file, overrides)))
        except ConfigError as exc:
            errors.append((file, str(exc)))
    single_file = len(paths) == 1 and not Path(paths[0]).is_dir()
    return experiments, errors, single_file


def _experiment_from_sweep(path: Path, row: Optional[int], overrides: List[str]):
    """One design of a sweep file, with dotted overrides applied on top."""
    from .config import experiment_from_data
    from .sweeps import experiment_from_row

    if row is None:
        raise UserError("run: --from-sweep needs --row I (see: mlflc sweep-poles --top K SWEEP.h5)")
    experiment = experiment_from_row(path, row)
    if not overrides:
        return experiment
    return experiment_from_data(experiment.to_dict(), f"{path}[row {row}]", experiment.name, overrides)


@app.command("run")
def run_command(
    items: Optional[List[str]] = typer.Argument(None, metavar="CONFIG... [KEY=VALUE]...",
                                                help="Experiment files or folders, then dotted overrides."),
    out: Path = typer.Option(Path("runs"), "--out", help="Folder for the run directories."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout instead of a table on stderr."),
    from_sweep: Optional[Path] = typer.Option(None, "--from-sweep", metavar="SWEEP.h5",
                                              help="Re-run one design of a sweep file, with its full time series."),
    row: Optional[int] = typer.Option(None, "--row", metavar="I", min=0, help="The design's row in --from-sweep."),
):
    """Simulate experiments and write runs/<name>-<UTC time>-<hash>/ with result.h5, config.yaml, meta.json."""
    from .config import ConfigError

    items = items or []
    try:
        if from_sweep is not None:
            if any("=" not in i for i in items):
                raise UserError("run: give either experiment files or --from-sweep, not both")
            try:
                experiments = [_experiment_from_sweep(from_sweep, row, items)]
            except ConfigError as exc:
                raise UserError(str(exc)) from None
            single_file = True
        else:
            if row is not None:
                raise UserError("run: --row goes with --from-sweep")
            loaded, errors, single_file = _experiments_from_items("run", items)
            if errors:
                raise UserError("\n".join(message for _, message in errors))
            experiments = [experiment for _, experiment in loaded]
    except UserError as exc:
        _fail(str(exc), EXIT_INVALID)

    from .metrics import as_json as metrics_json
    from .results import utc_now, write_run
    from .simulation import simulate

    rows, codes = [], []
    for experiment in experiments:
        started = utc_now()
        try:
            result = simulate(experiment)
            run_dir = write_run(out, result, sys.argv, started)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # one broken run must not hide the others in a batch
            if os.environ.get("MLFLC_DEBUG"):
                raise
            rows.append({"name": experiment.name, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                         "run_dir": None, "metrics": None})
            codes.append(EXIT_ERROR)
            continue
        rows.append({"name": experiment.name, "status": result.status, "run_dir": str(run_dir),
                     "metrics": metrics_json(result.metrics)})
        codes.append(EXIT_OK if result.status == "completed" else EXIT_FELL)
        if not as_json and len(experiments) == 1:
            typer.echo(_summary_single(run_dir, result), err=True)
    if as_json:
        typer.echo(json.dumps(rows[0] if single_file else rows))
    elif len(experiments) > 1:
        typer.echo(_summary_table(rows), err=True)
    elif rows[0]["status"] == "error":
        typer.echo(f"{rows[0]['name']}: error: {rows[0]['message']}", err=True)
    raise typer.Exit(max(codes, key=lambda c: _SEVERITY[c]))


@app.command("validate")
def validate_command(
    items: List[str] = typer.Argument(..., metavar="CONFIG... [KEY=VALUE]...",
                                      help="Experiment files or folders, then dotted overrides."),
):
    """Check experiment files without running them (exit 0 if all are valid, 2 otherwise)."""
    try:
        loaded, errors, _ = _experiments_from_items("validate", items)
    except UserError as exc:
        _fail(str(exc), EXIT_INVALID)
    for file, _ in loaded:
        typer.echo(f"ok: {file}", err=True)
    for _, message in errors:
        typer.echo(message, err=True)
    raise typer.Exit(EXIT_INVALID if errors else EXIT_OK)


@app.command("design")
def design_command(
    poles: str = typer.Option(..., "--poles", help='Comma-separated poles, e.g. "-0.1794,-6+5j,-6-5j,6+5j,6-5j".'),
    normalization: float = typer.Option(62.8, "--normalization", help="Divisor of the coefficients (Eq. 30)."),
    as_json: bool = typer.Option(False, "--json", help="Print {char_poly, scaling_factors, rhp_poles} as JSON."),
):
    """Characteristic polynomial and normalized scaling factors for five poles (Sections V–VI, E4)."""
    from . import design

    try:
        parsed = [design.parse_pole(p) for p in poles.split(",") if p.strip()]
        if len(parsed) != 5:
            raise ValueError(f"five poles are needed, got {len(parsed)}")
        if normalization == 0:
            raise ValueError("--normalization must be non-zero")
        coeff = design.characteristic_polynomial(parsed)
        matrix = design.scaling_factors(parsed, normalization)
    except ValueError as exc:
        _fail(f"design: --poles: {exc}", EXIT_INVALID)
    rhp = design.rhp_poles(parsed)
    if as_json:
        typer.echo(json.dumps({
            "char_poly": coeff.tolist(),
            "scaling_factors": matrix.tolist(),
            "rhp_poles": [design.format_pole(p) for p in rhp],
        }))
        return
    terms = " ".join(f"{c:+.6g}·ϑ^{5 - k}" if k < 5 else f"{c:+.6g}" for k, c in enumerate(coeff))
    typer.echo(f"poles:             {', '.join(design.format_pole(p) for p in parsed)}")
    typer.echo(f"characteristic:    {terms}")
    typer.echo(f"scaling factors (÷ {normalization:g}), columns x1 ẋ1 x2 ẋ2 x3 ẋ3:")
    for l, row in enumerate(matrix, start=1):
        typer.echo(f"  S{l}  " + "  ".join(f"{v:10.5g}" for v in row))
    if rhp:
        typer.echo(f"warning: right-half-plane poles {', '.join(design.format_pole(p) for p in rhp)} "
                   "(as in the paper; they are not closed-loop poles, E4)", err=True)


# --- plot command (issue 3) ---
_PLOT_KINDS_HELP = ("trajectories, stick, torques, surfaces, phase, steps, fsc, compare (2+ runs), animate, "
                    "all (every static kind + index.html; the default). Repeat for several.")


@app.command("plot")
def plot_command(
    paths: List[Path] = typer.Argument(..., metavar="PATH",
                                       help="Run directories or result.h5 files (several: compare), or sweep files."),
    kinds: List[str] = typer.Option([], "--kind", "-k", metavar="KIND", help=_PLOT_KINDS_HELP),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default: RUN/plots; for several runs "
                                                            "OUT/RUN-DIRECTORY-NAME, compare in OUT)."),
    fmt: str = typer.Option("png", "--format", help="png, pdf or svg."),
    dpi: int = typer.Option(150, "--dpi", help="Pixels per inch of raster output."),
    stick_interval: float = typer.Option(0.1, "--stick-interval", help="Seconds between stick figures."),
    video: str = typer.Option("gif", "--video", help="animate: gif (Pillow) or mp4 (needs ffmpeg)."),
    metric: Optional[str] = typer.Option(None, "--metric", help="Sweep files: the metric to draw."),
    as_json: bool = typer.Option(False, "--json", help="Print the list of written files as JSON."),
):
    """Draw figures of runs into RUN/plots/KIND.FORMAT (derived files: drawing again overwrites them).

    Several runs each get their own figures; compare overlays them (into --out, or the first run's plots).

    A sweep file (issue 4) is drawn as its metric map. Exit 2 for a missing, partial or non-run file.
    """
    import matplotlib

    matplotlib.use("Agg")
    from . import plots
    from .config import ConfigError
    from .results import ResultFileError

    sweep_files = [p for p in paths if plots.is_sweep_file(p)]
    run_paths = [p for p in paths if p not in sweep_files]
    written: List[Path] = []
    try:
        runs = [plots.load_run(p) for p in run_paths]
        if runs:
            written += plots.render(runs, kinds or ["all"], out=out, fmt=fmt, dpi=dpi,
                                    stick_interval=stick_interval, video=video)
        if sweep_files:
            try:
                from .sweeps import plot_sweep  # issue 4; imported only when a sweep file is given
            except ImportError as exc:
                raise RuntimeError(f"sweep files need mlflc.sweeps, which cannot be imported ({exc})") from None
            for sweep in sweep_files:
                written += plot_sweep(sweep, out, metric, fmt, dpi)
    except (ResultFileError, ConfigError, ValueError) as exc:
        _fail(f"plot: {exc}", EXIT_INVALID)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a bug or a full disk: one line, unless debugging
        if os.environ.get("MLFLC_DEBUG"):
            raise
        _fail(f"plot: {type(exc).__name__}: {exc}", EXIT_ERROR)
    if as_json:
        typer.echo(json.dumps([str(p) for p in written]))
    else:
        for path in written:
            typer.echo(str(path), err=True)
    if runs and "compare" in plots.resolve_kinds(kinds or ["all"], len(runs)):
        typer.echo(plots.table_text(runs), err=True)


# --- sweep-poles command (issue 4) ---
@app.command("sweep-poles")
def sweep_poles_command(
    source: Path = typer.Argument(..., metavar="SWEEP.yaml|SWEEP.h5",
                                  help="A sweep spec to run, or (with --top) a sweep file to read."),
    sets: List[str] = typer.Option([], "--set", metavar="KEY=VALUES",
                                   help="Add or replace an axis: 'poles.real=linspace(-1,-0.1,10)', "
                                        "'poles.pairs[0].im=[3,5,7]', 'controller.gains[0]=range(500,2001,500)'."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1,
                                          help="Worker processes (default: one per core); with local-dask, "
                                               "its workers."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDR",
                                            help="tcp://HOST:PORT of a Dask scheduler, or local-dask (default: "
                                                 "$DASK_SCHEDULER_ADDRESS, else a local process pool)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted sweep without redoing finished "
                                                        "designs (refused if the spec or the base changed)."),
    fail_fast: bool = typer.Option(False, "--fail-fast", help="Stop at the first design that diverges, raises "
                                                              "or is invalid."),
    out: Path = typer.Option(Path("sweeps"), "--out", help="Folder of the sweep file <name>.h5."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout (with --top: the rows)."),
    top: Optional[int] = typer.Option(None, "--top", min=1, metavar="K",
                                      help="Print the best K completed designs of SWEEP.h5."),
    by: str = typer.Option("performance_index", "--by", metavar="METRIC",
                           help="Metric for --top: a scalar metric, NAME[i] for one joint of a vector metric, or "
                                "NAME for its worst joint."),
):
    """Run a sweep of controller designs (a grid or random samples of poles and settings) into <out>/<name>.h5.

    Exit 0: every design has a result; 4: some diverged, raised or were invalid, or --fail-fast stopped the sweep.

    Exit 2: invalid input, or the sweep file exists (a sweep never overwrites one; --resume continues a .partial).

    With --top K, list the best designs of a sweep file instead.
    """
    from . import sweeps
    from .config import ConfigError

    if top is not None:
        given = [name for name, value in (("--set", sets), ("--workers", workers), ("--scheduler", scheduler),
                                          ("--resume", resume), ("--fail-fast", fail_fast)) if value]
        if given:
            _fail(f"sweep-poles --top reads a sweep file; {', '.join(given)} do not apply", EXIT_INVALID)
        try:
            rows = sweeps.top_designs(source, top, by)
        except ConfigError as exc:
            _fail(f"sweep-poles: {exc}", EXIT_INVALID)
        typer.echo(json.dumps(rows) if as_json else sweeps.format_top(rows))
        return
    if source.suffix in (".h5", ".partial"):
        _fail(f"sweep-poles: {source} is a sweep file: list its best designs with --top K, draw it with "
              "mlflc plot", EXIT_INVALID)
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    plan = None
    try:
        plan = sweeps.load_spec(source, sets)
        progress = sweeps.progress_for(plan.name, sys.stderr)
        summary = sweeps.run_sweep(plan, out, workers=workers, scheduler=scheduler, resume=resume,
                                   fail_fast=fail_fast, progress=progress)
    except ConfigError as exc:
        _fail(f"sweep-poles: {exc}", EXIT_INVALID)
    except KeyboardInterrupt:
        if plan is None:
            raise
        import shlex

        _, partial = sweeps.output_paths(plan, out)
        again = ["mlflc", "sweep-poles", str(source)] + [f"--set={s}" for s in sets] + ["--out", str(out), "--resume"]
        typer.echo(f"sweep-poles: stopped; the finished designs are in {partial}: continue with "
                   f"{shlex.join(again)}", err=True)
        raise
    except (OSError, sweeps.WorkersLost) as exc:  # a full disk, a folder without write access, dying workers
        _fail(f"sweep-poles: {exc}", EXIT_ERROR)
    if as_json:
        typer.echo(json.dumps(summary.as_json()))
    counts = ", ".join(f"{n} {name}" for name, n in summary.counts.items())
    where = "already complete" if summary.complete and not summary.ran else \
        f"in {summary.elapsed:.1f} s on {summary.executor}"
    typer.echo(f"{summary.name}: {summary.n_designs} designs ({counts}) {where} -> {summary.path}", err=True)
    if summary.best:
        best = summary.best
        typer.echo(f"  best performance_index {best['performance_index']:.6g}: row {best['row']}"
                   f"{' (' + best['name'] + ')' if best['name'] else ''}, poles {best['poles']}", err=True)
    if summary.stopped:
        typer.echo(f"  --fail-fast stopped at {summary.stopped}; continue with --resume", err=True)
    raise typer.Exit(EXIT_FAILED_DESIGNS if summary.failed or summary.stopped else EXIT_OK)


def main() -> None:
    """Console entry point: user errors without tracebacks, documented exit codes."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
