"""``mlflc tune``: search designs that pass every scenario, and certify the best on held-out starts."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer

from .app import (
    WORKERS_OPTION,
    Command,
    ExitCode,
    Verbosity,
    app,
    executor_for,
    fail,
    say,
    says,
)

#: Trials a search holds by default.
TRIALS = 100

_EXAMPLE = """
Example: search 500 designs that walk on human-size motors, on every core; run it again to resume:

mlflc tune configs/tune/human_torque.yaml --trials 500

Exit 0: searched and certified; 2: invalid spec, option, storage or scheduler, nothing run;
130/143: stopped by a signal (the study is kept: the same command resumes it).

stdout: the files written (--json: a summary as JSON); progress goes to stderr.
"""


@app.command("tune", cls=Command, epilog=_EXAMPLE)
def tune_command(
    spec_path: Path = typer.Argument(..., metavar="SPEC", help="The tune spec (YAML): scenarios, space, objectives."),
    trials: int = typer.Option(
        TRIALS, "--trials", min=1, max=1_000_000, metavar="N", help="Finished trials the study is to hold in all."
    ),
    workers: int | None = WORKERS_OPTION,
    scheduler: str | None = typer.Option(
        None, "--dask", "--scheduler", metavar="ADDR", help="tcp://HOST:PORT of a Dask scheduler, or local-dask."
    ),
    storage: str | None = typer.Option(
        None, "--storage", metavar="URL", help="The study's database URL or journal:PATH (default OUT/study.db)."
    ),
    out: Path | None = typer.Option(
        None, "--out", metavar="DIR", help="Folder of the study, tune.h5, best.yaml and the report (default tune/NAME)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print a summary as one JSON object on stdout."),
):
    """Search designs that pass every scenario of SPEC with Optuna, then walk the best from held-out starts.

    Each trial walks every scenario from protocol.members perturbed starts, on every core; a trial
    stops at the member that makes a constraint impossible.

    The study is kept in OUT/study.db (or --storage, which several processes can share): the same
    command again continues it to --trials in all.

    Afterwards the best designs walk certify.members held-out starts of another seed, and their
    gaits' Floquet multipliers and push recovery are measured where a scenario is periodic.

    Writes OUT/best.yaml (the winner, with its held-out ensemble), OUT/tune.h5 (every trial,
    netCDF-4), OUT/report.md and OUT/report.html with their figures.
    """
    from ..config import ConfigError
    from ..storage import OutputError, OutputLock, check_output_folder, utc_now
    from ..tune import certify, report, runner, search, store
    from ..tune import spec as specs

    started_at = time.perf_counter()
    try:
        spec = specs.load_spec(spec_path)
        folder = out if out is not None else Path("tune") / spec.name
        check_output_folder(folder)
        if storage is None:  # the study's file goes in it
            folder.mkdir(parents=True, exist_ok=True)
        url = search.storage_url(storage, folder)
        study = search.open_study(spec, search.open_storage(url))
        folder.mkdir(parents=True, exist_ok=True)
    except ConfigError as exc:
        fail(str(exc), ExitCode.INVALID)
    except OutputError as exc:
        fail(f"tune: {exc}", ExitCode.INVALID)

    driver = search.Search(study, spec.space, trials, spec.sampler, spec.search_seed, spec.checks)
    with executor_for("tune", workers, scheduler) as executor:
        with _Progress(trials, spec) as progress:
            told = runner.run_trials(spec, driver, executor, progress.update)
        say(f"tune {spec.name}: {told} trials run here; certifying the best on held-out starts")
        certified = certify.certify(study, spec, executor, progress=lambda text: say(f"tune {spec.name}: {text}"))
        summary = {"seconds": time.perf_counter() - started_at, "workers": executor.workers}
        with OutputLock(folder / store.TUNE_FILE, "tune", wait=True):
            written = []
            if certified:
                written += store.write_best(spec, certified[0], folder)
            written.append(store.write_dataset(store.dataset(study, spec, certified, utc_now(), url), folder))
            figures = report.write_figures(study, spec, certified, folder)
            written += report.write_report(study, spec, certified, summary, folder, figures)
            written += figures
    if as_json:
        typer.echo(json.dumps(_summary(study, spec, certified, told, summary, written)))
    else:
        typer.echo("\n".join(str(p) for p in written))


def _summary(study, spec, certified, told: int, summary: dict, written) -> dict:
    import optuna

    from ..tune.search import is_feasible

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    winner = certified[0] if certified else None
    return {
        "name": spec.name,
        "trials": len(done),
        "trials_run_here": told,
        "feasible": sum(is_feasible(t) for t in done),
        "seconds": summary["seconds"],
        "winner": None
        if winner is None
        else {
            "trial": winner.number,
            "params": winner.params,
            "feasible_held_out": winner.feasible,
            "search": {"values": winner.search["values"], "walked": winner.search.get("walked")},
            "held_out": {
                "values": winner.held_out["values"],
                "walked": winner.held_out["walked"],
                "members": spec.certify_members,
                "wilson": winner.held_out["wilson"],
            },
            "stability": winner.stability,
        },
        "files": [str(p) for p in written],
    }


class _Progress:
    """A progress bar on stderr: trials finished in the study, feasible so far, the best so far."""

    def __init__(self, total: int, spec):
        self.total = total
        self.spec = spec
        self.bar: Any = None

    def __enter__(self):
        if says(Verbosity.NORMAL):
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(
                TextColumn("tune"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                TimeElapsedColumn(), console=Console(stderr=True), transient=True,
            )  # fmt: skip
            self.bar.start()
            self.task = self.bar.add_task("", total=self.total)
        return self

    def update(self, study) -> None:
        if self.bar is None:
            return
        import optuna

        from ..tune.search import is_feasible

        done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        feasible = [t.values[0] for t in done if is_feasible(t)]
        best = (min if self.spec.objectives[0].direction == "minimize" else max)(feasible) if feasible else None
        text = f"feasible {len(feasible)}" + (f", best {best:.4g}" if best is not None else "")
        self.bar.update(self.task, completed=len(done), description=text)

    def __exit__(self, *exc_info):
        if self.bar is not None:
            self.bar.stop()
