"""``mlflc run`` and ``mlflc validate``: experiments from files (or a sweep row) into run directories."""

from __future__ import annotations

import errno
import json
import os
import sys
import time
from pathlib import Path

import typer

from .app import (
    AFTER_SEPARATOR,
    MAX_WORKERS,
    SEVERITY,
    Command,
    ExitCode,
    UserError,
    Verbosity,
    app,
    check_output_file,
    fail,
    say,
    says,
    split_items,
    text_table,
)

#: A folder's claims of the paper (``mlflc reproduce``) are not an experiment.
CLAIMS_FILE = "claims.yaml"

_RUN_EXAMPLE = """
Example: the Fig. 9 walk, its metrics as JSON; a shorter walk with other poles; every experiment of the paper:

mlflc run configs/paper/fig09_small_error.yaml --json

mlflc run configs/paper/fig09_small_error.yaml simulation.duration=2 'controller.poles=[-1,-6+5j,-6-5j,6+5j,6-5j]'

mlflc run configs/paper/

stdout: the run directories written, one a line (--json: the JSON); the summary goes to stderr.
"""

_VALIDATE_EXAMPLE = """
Example: every shipped experiment, as JSON (one object per file):

mlflc validate configs/paper/ configs/varying_speed.yaml --json
"""


def experiment_files(paths: list[str]) -> list[Path]:
    """The experiment files named by ``paths``: files as given, folders as their ``*.yaml`` files
    (but a :data:`CLAIMS_FILE`).

    Parameters
    ----------
    paths : list of str
        Files and folders, as given.

    Returns
    -------
    list of pathlib.Path
        The files, a folder's sorted by name.

    Raises
    ------
    UserError
        A folder without experiment files.
    """
    files: list[Path] = []
    for item in paths:
        path = Path(item)
        if path.is_dir():
            found = sorted(
                p for p in path.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file() and p.name != CLAIMS_FILE
            )
            if not found:
                raise UserError(f"{path}: folder has no .yaml experiment files")
            files.extend(found)
        else:
            files.append(path)
    return files


def link_latest(run_dir: Path, name: str) -> Path:
    """Point ``<out>/latest-<name>`` at ``run_dir`` (a relative link), replacing the old link atomically.

    The link names the newest run of the experiment ``name``; ``<out>/<name>-*`` does not match it,
    so a glob over the runs never sees a run twice.

    Parameters
    ----------
    run_dir : pathlib.Path
        The run's directory.
    name : str
        The experiment's name.

    Returns
    -------
    pathlib.Path
        The link.

    Raises
    ------
    FileExistsError
        Something that is not a link has the link's name; it is left as it is.
    """
    link = run_dir.parent / f"latest-{name}"
    if link.exists() and not link.is_symlink():
        raise FileExistsError(errno.EEXIST, "exists and is not a link, so it was left as it is", str(link))
    tmp = link.with_name(f".{link.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    os.symlink(run_dir.name, tmp)
    os.replace(tmp, link)  # a reader sees the old run or the new one, never no link
    return link


def format_vector(v) -> str:
    """A vector as ``[a, b, c]`` to four significant digits, ``—`` for NaN.

    Parameters
    ----------
    v : sequence of float
        The vector.

    Returns
    -------
    str
        The text.
    """
    return "[" + ", ".join("—" if x != x else f"{x:.4g}" for x in v) + "]"


def summary_single(run_dir: Path, name: str, status: str, reason: str, metrics: dict):
    """The metrics of one run as a table (metric, value, unit) under a line of its outcome.

    Parameters
    ----------
    run_dir : pathlib.Path
        The run's directory.
    name : str
        The experiment's name.
    status : str
        The run's status label.
    reason : str
        Why it ended early (empty when it did not).
    metrics : dict
        The run's metrics by name.

    Returns
    -------
    rich.console.Group
        The line and the table.
    """
    from rich.console import Group

    from ..metrics import BY_NAME

    table = text_table("metric", "value", "unit")
    for key, value in metrics.items():
        text = format_vector(value) if hasattr(value, "__len__") else f"{value:.6g}"
        table.add_row(key, text, BY_NAME[key].unit)
    return Group(f"{name}: {status}{' - ' + reason if reason else ''}   ({run_dir})", table)


def summary_table(rows):
    """One row per experiment of a batch; an experiment that raised has its message as its run.

    Parameters
    ----------
    rows : list of dict
        Per experiment its ``name`` and ``status``, then ``metrics`` and ``run_dir``, or ``message``
        for an error.

    Returns
    -------
    rich.table.Table
        The table.
    """
    table = text_table(
        "experiment",
        "status",
        ("PI", "right"),
        "rms error θ1,θ2,θ3 (deg)",
        ("steps", "right"),
        ("dist m", "right"),
        "run",
    )
    for row in rows:
        if row["status"] == "error":
            table.add_row(row["name"], "error", "", "", "", "", row["message"])
            continue
        m = row["metrics"]
        table.add_row(
            row["name"],
            row["status"],
            f"{m['performance_index']:.4g}",
            format_vector(m["rms_error_deg"]),
            str(m["steps"]),
            f"{m['distance']:.3f}",
            row["run_dir"],
        )
    return table


def experiments_from_items(command: str, paths: list[str], overrides: list[str]):
    """Load every experiment file of ``paths`` (folders: their files) with ``overrides``;
    (experiments, errors, single_file).

    Raises ``UserError`` when no file or folder is given or a folder holds no experiment.

    Parameters
    ----------
    command : str
        The command's name, for the messages.
    paths : list of str
        Files and folders, as given.
    overrides : list of str
        ``KEY=VALUE`` overrides applied to each file.

    Returns
    -------
    experiments : list of (pathlib.Path, mlflc.config.Experiment)
        The files that loaded.
    errors : list of (pathlib.Path, str)
        The files that did not, with the message.
    single_file : bool
        Whether one file (not a folder) was given.
    """
    from ..config import ConfigError, load_config

    if not paths:
        raise UserError(f"{command}: give at least one experiment file or folder")
    files = experiment_files(paths)
    experiments, errors = [], []
    for file in files:
        try:
            experiment = load_config(file, overrides)
            if experiment.ensemble.vary:  # draws that validation refuses every time are an error of the file
                from ..ensemble import member_draws

                member_draws(experiment, str(file))
            experiments.append((file, experiment))
        except ConfigError as exc:
            errors.append((file, str(exc)))
    single_file = len(paths) == 1 and not Path(paths[0]).is_dir()
    return experiments, errors, single_file


def experiment_from_sweep(path: Path, row: int | None, overrides: list[str]):
    """One design of a sweep file, with dotted overrides applied on top.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file.
    row : int or None
        ``--row``: the design's row.
    overrides : list of str
        ``KEY=VALUE`` overrides.

    Returns
    -------
    mlflc.config.Experiment
        The design's experiment.

    Raises
    ------
    UserError
        Without ``--row``.
    """
    from ..config import experiment_from_data
    from ..sweep import experiment_from_row

    if row is None:
        raise UserError("run: --from-sweep needs --row I (see: mlflc sweep-poles --top K SWEEP.h5)")
    experiment = experiment_from_row(path, row)
    if not overrides:
        return experiment
    return experiment_from_data(experiment.to_dict(), f"{path}[row {row}]", experiment.name, overrides)


@app.command("run", cls=Command, epilog=_RUN_EXAMPLE)
def run_command(
    ctx: typer.Context,
    items: list[str] | None = typer.Argument(
        None, metavar="CONFIG... [KEY=VALUE]...", help="Experiment files or folders, then dotted overrides."
    ),
    out: Path = typer.Option(Path("runs"), "--out", metavar="DIR", help="Folder for the run directories."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout instead of the run directories."),
    from_sweep: Path | None = typer.Option(
        None, "--from-sweep", metavar="SWEEP.h5", help="Re-run one design of a sweep file, with its full time series."
    ),
    row: int | None = typer.Option(None, "--row", metavar="I", min=0, help="The design's row in --from-sweep."),
    compress: int = typer.Option(
        0,
        "--compress",
        min=0,
        max=9,
        metavar="LEVEL",
        help="Deflate level of the stored series, 0 (none, the default: fastest) to 9.",
    ),
    members: int | None = typer.Option(
        None, "--members", min=1, metavar="N", help="Run each experiment as an ensemble of N perturbed starts."
    ),
    junit: Path | None = typer.Option(
        None, "--junit", metavar="FILE", help="Write JUnit XML: one case per experiment and per expectation."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=1, max=MAX_WORKERS, metavar="N", help="Processes for ensemble members (default: cores)."
    ),
):
    """Simulate experiments and write runs/<name>-<UTC time>-<hash>/ with result.h5, config.yaml, meta.json.

    Exit 5 when an experiment's expectation (expect: in its file) fails.
    """
    from ..config import ConfigError

    paths, overrides = split_items(items or [], ctx.meta[AFTER_SEPARATOR])
    overrides += [f"ensemble.members={members}"] if members is not None else []
    try:
        if from_sweep is not None:
            if paths:
                raise UserError("run: give either experiment files or --from-sweep, not both")
            try:
                experiments = [experiment_from_sweep(from_sweep, row, overrides)]
            except ConfigError as exc:
                raise UserError(str(exc)) from None
            sources = [f"{from_sweep} row {row}"]
            single_file = True
        else:
            if row is not None:
                raise UserError("run: --row goes with --from-sweep")
            loaded, errors, single_file = experiments_from_items("run", paths, overrides)
            single_file = single_file and len(loaded) + len(errors) == 1
            if errors:
                raise UserError("\n".join(message for _, message in errors))
            experiments = [experiment for _, experiment in loaded]
            sources = [str(file) for file, _ in loaded]
    except UserError as exc:
        fail(str(exc), ExitCode.INVALID)

    from ..ensemble import run_simulation_into
    from ..expectations import evaluate, junit_xml
    from ..metrics import as_json as metrics_json
    from ..progress import RunProgress
    from ..storage import OutputError, StorageError, check_output_folder, utc_now, write_text

    try:  # before any simulation: a run that cannot be stored is refused now
        if junit is not None:
            check_output_file(junit, "--junit")
        check_output_folder(out)
    except OutputError as exc:
        fail(f"run: {exc}", ExitCode.INVALID)
    executor = None
    if any(e.ensemble.members > 1 for e in experiments):
        from ..batch import make_executor

        executor = make_executor(workers)
        say(f"run: ensemble members on {executor.label}", Verbosity.VERBOSE)
    rows, codes, cases = [], [], []
    try:
        for source, experiment in zip(sources, experiments):
            say(f"run: {source} -> {experiment.name} (config_sha256 {experiment.sha256()[:8]})", Verbosity.VERBOSE)
            started = utc_now()
            clock = time.perf_counter()
            progress = RunProgress(experiment.name, experiment.simulation.duration, sys.stderr) if says() else None
            try:
                run_dir, raw, metrics, ensemble = run_simulation_into(
                    out, experiment, sys.argv, started, compression=compress, executor=executor, progress=progress
                )
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # one broken run must not hide the others in a batch
                if os.environ.get("MLFLC_DEBUG") and not isinstance(exc, StorageError):
                    raise
                message = str(exc) if isinstance(exc, StorageError) else f"{type(exc).__name__}: {exc}"
                rows.append(
                    {"name": experiment.name, "status": "error", "message": message, "run_dir": None, "metrics": None}
                )
                codes.append(ExitCode.ERROR)
                cases.append({"classname": experiment.name, "name": "run", "failure": message})
                continue
            finally:
                if progress is not None:
                    progress.close()
            try:
                link_latest(run_dir, experiment.name)
            except OSError as exc:  # the run is kept either way
                say(f"warning: run: {exc.filename}: not pointed at {run_dir.name} ({exc.strerror})")
            status = raw["status"]
            outcomes = evaluate(experiment.expect, ensemble)
            failed = [o for o in outcomes if not o.passed]
            entry: dict = {
                "name": experiment.name,
                "status": status,
                "reason": raw["reason"],
                "run_dir": str(run_dir),
                "metrics": metrics_json(metrics),
            }
            if ensemble.members > 1:
                entry["ensemble"] = ensemble.as_json()
            if outcomes:
                entry["expectations"] = [
                    {"expectation": o.text, "satisfied": o.satisfied, "members": o.members, "passed": o.passed}
                    for o in outcomes
                ]
            rows.append(entry)
            walked = status == "completed" and ensemble.walked == ensemble.members
            codes.append(ExitCode.EXPECTATION if failed else ExitCode.OK if walked else ExitCode.FELL)
            elapsed = time.perf_counter() - clock
            say(
                f"run: {experiment.name}: {elapsed:.2f} s, of which kernel {raw['wall_time']:.2f} s -> {run_dir}",
                Verbosity.VERBOSE,
            )
            cases.append(
                {
                    "classname": experiment.name,
                    "name": "run",
                    "time": elapsed,
                    "failure": None if status == "completed" else raw["reason"],
                }
            )
            cases += [
                {"classname": experiment.name, "name": o.text, "failure": None if o.passed else o.message()}
                for o in outcomes
            ]
            if not as_json:
                typer.echo(str(run_dir))
            if len(experiments) == 1:
                say(summary_single(run_dir, experiment.name, status, raw["reason"], metrics))
                if ensemble.members > 1:
                    say(summary_ensemble(ensemble))
            for outcome in failed:
                typer.echo(f"{experiment.name}: expectation failed: {outcome.message()}", err=True)
    finally:
        if executor is not None:
            executor.close(cancel=True)
    if junit is not None:
        write_text(junit, junit_xml("mlflc run", cases))
    if as_json:
        typer.echo(json.dumps(rows[0] if single_file else rows))
    if len(experiments) > 1:
        say(summary_table(rows))
    elif rows[0]["status"] == "error":
        typer.echo(f"{rows[0]['name']}: error: {rows[0]['message']}", err=True)
    raise typer.Exit(max(codes, key=lambda c: SEVERITY[c]))


def summary_ensemble(ensemble):
    """Median, interquartile range and min–max of the main metrics over an ensemble's members, as a table.

    Parameters
    ----------
    ensemble : mlflc.ensemble.EnsembleResult
        The ensemble.

    Returns
    -------
    rich.console.Group
        A line on how many walked, and the table.
    """
    import numpy as np
    from rich.console import Group

    table = text_table("metric", "median", "IQR", "range")
    for name in ("absolute_index", "performance_index", "rms_error_deg", "max_error_deg", "steps"):
        stats = {key: format_vector(np.atleast_1d(value)) for key, value in ensemble.summary(name).items()}
        table.add_row(name, stats["median"], f"{stats['q25']}–{stats['q75']}", f"{stats['min']}–{stats['max']}")
    return Group(
        f"ensemble of {ensemble.members}: {ensemble.walked} walked ({ensemble.walked / ensemble.members:.0%})", table
    )


@app.command("validate", cls=Command, epilog=_VALIDATE_EXAMPLE)
def validate_command(
    ctx: typer.Context,
    items: list[str] = typer.Argument(
        ..., metavar="CONFIG... [KEY=VALUE]...", help="Experiment files or folders, then dotted overrides."
    ),
    as_json: bool = typer.Option(
        False, "--json", help="Print {file, name, valid, error} on stdout: one object, a list for several files."
    ),
):
    """Check experiment files without running them (exit 0 if all are valid, 2 otherwise)."""
    paths, overrides = split_items(items, ctx.meta[AFTER_SEPARATOR])
    try:
        loaded, errors, single_file = experiments_from_items("validate", paths, overrides)
    except UserError as exc:
        fail(str(exc), ExitCode.INVALID)
    if as_json:
        order = experiment_files(paths)
        entries = sorted(
            [(file, {"file": str(file), "name": e.name, "valid": True, "error": None}) for file, e in loaded]
            + [(file, {"file": str(file), "name": None, "valid": False, "error": message}) for file, message in errors],
            key=lambda entry: order.index(entry[0]),
        )
        reports = [report for _, report in entries]
        typer.echo(json.dumps(reports[0] if single_file else reports))
    for file, experiment in loaded:
        say(f"ok: {file}")
        say(f"  {experiment.name}, config_sha256 {experiment.sha256()}", Verbosity.VERBOSE)
    for _, message in errors:
        typer.echo(message, err=True)
    raise typer.Exit(ExitCode.INVALID if errors else ExitCode.OK)
