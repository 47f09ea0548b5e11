"""``mlflc stability``: the limit cycle of a gait, its multipliers, push recovery and a basin slice."""

from __future__ import annotations

import json
from contextlib import suppress
from pathlib import Path

import typer

from ..stability import defaults
from .app import (
    AFTER_SEPARATOR,
    SCHEDULER_OPTION,
    WORKERS_OPTION,
    Command,
    ExitCode,
    UserError,
    Verbosity,
    app,
    executor_for,
    fail,
    say,
    split_items,
)

_EXAMPLE = """
Example: Fig. 9's gait, with push recovery at mid-step and a basin slice over θ1 and θ̇1 offsets:

mlflc stability configs/paper/fig09_small_error.yaml --push --basin theta1,theta1_rate

Exit 0: measured (an unstable or undetermined verdict is a result too); 2: invalid input, nothing written;
3: the walk falls from its own start (no gait to analyse), nothing written.

stdout: the stability file written (--json: the numbers as JSON); progress and the summary go to stderr.
"""


@app.command("stability", cls=Command, epilog=_EXAMPLE)
def stability_command(
    ctx: typer.Context,
    items: list[str] = typer.Argument(
        ..., metavar="CONFIG [KEY=VALUE]...", help="One experiment file (one gait segment), then dotted overrides."
    ),
    members: int = typer.Option(
        defaults.MEMBERS,
        "--members",
        metavar="N",
        help="Perturbed starts of the least-squares fit (and runs of each other estimate).",
    ),
    fd_scale: float = typer.Option(
        defaults.FD_SCALE, "--fd-scale", metavar="K", help="Finite-difference step, in units of the map's roughness."
    ),
    fit_scale: float = typer.Option(
        defaults.FIT_SCALE, "--fit-scale", metavar="K", help="Std. dev. of the fit's perturbations, in roughness units."
    ),
    decay_steps: int = typer.Option(
        defaults.DECAY_STEPS, "--decay-steps", metavar="N", help="Steps of the predicted-against-observed decay check."
    ),
    push: bool = typer.Option(False, "--push", help="Largest hip impulse survived, forward and backward (bisection)."),
    push_step: int | None = typer.Option(
        None, "--push-step", metavar="K", help=f"Step pushed, 1 = the first from x* (default {defaults.PUSH_STEP})."
    ),
    push_phase: float | None = typer.Option(
        None, "--push-phase", metavar="F", help=f"Fraction of that step when the push starts ({defaults.PUSH_PHASE:g})."
    ),
    push_duration: float | None = typer.Option(
        None, "--push-duration", metavar="S", help=f"Push duration, s ({defaults.PUSH_DURATION:g})."
    ),
    push_tol: float | None = typer.Option(
        None, "--push-tol", metavar="NS", help=f"Bisection tolerance, N·s ({defaults.PUSH_TOLERANCE:g})."
    ),
    payload: bool = typer.Option(False, "--payload", help="Largest extra torso payload survived, kg."),
    touchdown_force: bool = typer.Option(
        False, "--touchdown-force", help="Largest extra touchdown force survived, kg·g."
    ),
    load_tol: float = typer.Option(
        defaults.LOAD_TOLERANCE,
        "--load-tol",
        metavar="KG",
        help="Bisection tolerance of --payload and --touchdown-force, kg.",
    ),
    survive_steps: int = typer.Option(
        defaults.SURVIVE_STEPS, "--survive-steps", metavar="N", help="Steps a disturbed walk must make to survive."
    ),
    repeats: int = typer.Option(
        defaults.REPEATS, "--repeats", metavar="N", help="Dithered starts per candidate disturbance (all must survive)."
    ),
    basin: str | None = typer.Option(
        None,
        "--basin",
        metavar="X,Y",
        help="Basin slice over two initial offsets: theta1..theta3, theta1_rate..theta3_rate.",
    ),
    basin_range: str | None = typer.Option(
        None,
        "--basin-range",
        metavar="LO:HI:N,LO:HI:N",
        help=f"Offsets in deg or deg/s (default ±{defaults.BASIN_ANGLE_RANGE[1]:g} deg, "
        f"±{defaults.BASIN_RATE_RANGE[1]:g} deg/s, {defaults.BASIN_COUNT} each).",
    ),
    basin_steps: int | None = typer.Option(
        None, "--basin-steps", metavar="N", help=f"Steps walked from each basin start ({defaults.BASIN_STEPS})."
    ),
    seed: int = typer.Option(defaults.SEED, "--seed", metavar="N", help="Seed of every random draw."),
    workers: int | None = WORKERS_OPTION,
    scheduler: str | None = SCHEDULER_OPTION,
    out: Path = typer.Option(
        Path("stability"), "--out", metavar="DIR", help="Folder of the stability file (a new file every time)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the numbers as one JSON object on stdout."),
):
    """Measure a gait's stability: its Poincaré map's multipliers, push recovery, a basin slice.

    Finds the fixed point of the map (the state just after each support exchange), its Jacobian by finite
    differences and by least squares on 24 independent sub-ensembles, and the multipliers with jackknife
    intervals (undetermined where the map is too rough at the probed scale for a linearisation).

    With --push, --payload, --touchdown-force: the largest disturbances survived; with --basin: a slice of
    its basin of attraction. Writes OUT/<name>-stability-<UTC>-<hash>.h5 (a new file every time, never
    overwriting one).
    """
    from .. import stability
    from ..config import ConfigError
    from ..storage import OutputError, check_output_folder, storage_reason, utc_now
    from .run import experiments_from_items

    started = utc_now()
    try:
        loaded, errors, single_file = experiments_from_items(
            "stability", *split_items(items, ctx.meta[AFTER_SEPARATOR])
        )
        if errors:
            raise UserError("\n".join(message for _, message in errors))
        if not single_file or len(loaded) != 1:
            raise UserError("stability: give exactly one experiment file (not a folder), then KEY=VALUE overrides")
        source, experiment = loaded[0]
        options = stability.StabilityOptions(
            members=members,
            fd_scale=fd_scale,
            fit_scale=fit_scale,
            decay_steps=decay_steps,
            survive_steps=survive_steps,
            repeats=repeats,
            push=_push_options(push, push_step, push_phase, push_duration, push_tol),
            payload=payload,
            touchdown_force=touchdown_force,
            load_tolerance=load_tol,
            basin=_basin_options(basin, basin_range, basin_steps),
            seed=seed,
        ).check()
        stability.check_experiment(experiment, str(source))
        check_output_folder(out)  # before the analysis: a result that cannot be stored is refused now
    except (UserError, ConfigError) as exc:
        fail(str(exc), ExitCode.INVALID)
    except OutputError as exc:
        fail(f"stability: {exc}", ExitCode.INVALID)

    with executor_for("stability", workers, scheduler) as executor:
        say(f"stability: {Path(source).resolve()} -> {experiment.name}, on {executor.label}", Verbosity.VERBOSE)
        try:
            result = stability.analyze(
                experiment, options, executor, progress=lambda text: say(f"{experiment.name}: {text}")
            )
        except ConfigError as exc:
            fail(f"stability: {exc}", ExitCode.INVALID)
        except stability.MapFailure as exc:
            fail(f"stability: {source}: {exc}", ExitCode.FELL)
    try:
        path = None
        while path is None:
            with suppress(FileExistsError):  # another analysis took the name meanwhile: the next free one
                path = stability.write_stability(
                    result, stability.output_path(out, experiment, options, started), started
                )
    except ConfigError as exc:
        fail(f"stability: {exc}", ExitCode.INVALID)
    except OSError as exc:  # a full disk
        fail(f"stability: cannot write into {out} ({storage_reason(exc)}); nothing was kept", ExitCode.ERROR)
    typer.echo(json.dumps({"file": str(path), **result.as_json()}) if as_json else str(path))
    say(result.summary_text(path))


def _push_options(push: bool, step, phase, duration, tolerance):
    from ..stability import PushOptions

    given = {"--push-step": step, "--push-phase": phase, "--push-duration": duration, "--push-tol": tolerance}
    if not push:
        stray = [name for name, value in given.items() if value is not None]
        if stray:
            raise UserError(f"stability: {', '.join(stray)} go with --push")
        return None
    defaults = PushOptions()
    return PushOptions(
        step=defaults.step if step is None else step,
        phase=defaults.phase if phase is None else phase,
        duration=defaults.duration if duration is None else duration,
        tolerance=defaults.tolerance if tolerance is None else tolerance,
    )


def _basin_options(components, ranges, steps):
    from ..stability import parse_basin

    if components is None:
        stray = [name for name, value in (("--basin-range", ranges), ("--basin-steps", steps)) if value is not None]
        if stray:
            raise UserError(f"stability: {', '.join(stray)} go with --basin X,Y")
        return None
    return parse_basin(components, ranges, steps)
