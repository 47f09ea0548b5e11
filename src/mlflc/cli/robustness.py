"""``mlflc robustness``: the mean first-passage time of a design over a range of terrain roughness."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..robustness.margins import MAX_ERROR, THRESHOLD
from .app import (
    AFTER_SEPARATOR,
    SCHEDULER_OPTION,
    WORKERS_OPTION,
    Command,
    ExitCode,
    UserError,
    app,
    executor_for,
    fail,
    say,
    split_items,
)

#: Resolution of the figure, dots per inch.
FIGURE_DPI = 120
#: Defaults of the command's options.
TERRAIN_STDS = "0.005,0.01,0.02"
MEMBERS = 16
BUDGET_STEPS = 200

_EXAMPLE = """
Example: the Fig. 9 design on 0.5, 1 and 2 cm terrain, 32 walks of up to 500 steps each:

mlflc robustness configs/paper/fig09_small_error.yaml --terrain-std 0.005,0.01,0.02 --members 32 --steps 500

Exit 0: measured; 2: invalid input, nothing written.

stdout: the file written (--json: the numbers as JSON); progress and the summary go to stderr.
"""


def parse_sizes(text: str, option: str, units: str) -> list[float]:
    """A sizes option (``--terrain-std``, ``--push``): comma-separated numbers, each finite and ≥ 0, increasing.

    Parameters
    ----------
    text : str
    option, units : str
        The option and its units, for the messages.
    """
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(
            f"robustness: {option}: expected numbers in {units} separated by commas, got {text!r}"
        ) from None
    if not values:
        raise UserError(f"robustness: {option}: give at least one size, {units}")
    if any(not (v >= 0 and v < float("inf")) for v in values):
        raise UserError(f"robustness: {option}: every size must be a finite number >= 0 {units}, got {text!r}")
    if values != sorted(set(values)):
        raise UserError(f"robustness: {option}: give each size once, in increasing order, got {text!r}")
    return values


@app.command("robustness", cls=Command, epilog=_EXAMPLE)
def robustness_command(
    ctx: typer.Context,
    items: list[str] = typer.Argument(
        ..., metavar="CONFIG... [KEY=VALUE]...", help="Experiment files (one design each), then dotted overrides."
    ),
    terrain_std: str | None = typer.Option(
        None,
        "--terrain-std",
        metavar="M,M,...",
        help=f"Spreads of the touchdown points' heights, m (default {TERRAIN_STDS}, none with --margins alone).",
    ),
    push: str | None = typer.Option(
        None,
        "--push",
        metavar="NS,NS,...",
        help="Instead of terrain: std of random pushes' impulses at the hip, one per step, N·s.",
    ),
    margins: str | None = typer.Option(
        None, "--margins", metavar="KEY,KEY,...", help="Numeric config keys whose relative-error margins to find."
    ),
    threshold: float = typer.Option(
        THRESHOLD, "--threshold", min=0.01, max=1.0, metavar="F", help="Walk fraction a margin must keep."
    ),
    max_error: float = typer.Option(
        MAX_ERROR, "--max-error", min=0.01, max=0.99, metavar="E", help="Largest relative error a margin searches."
    ),
    members: int = typer.Option(
        MEMBERS, "--members", min=2, max=4096, metavar="N", help="Walks per spread, members per margin ensemble."
    ),
    steps: int = typer.Option(
        BUDGET_STEPS, "--steps", min=2, max=1_000_000, metavar="N", help="Steps each walk may take at most."
    ),
    seed: int = typer.Option(0, "--seed", min=0, metavar="N", help="Seed of the starts, terrains and mesh."),
    workers: int | None = WORKERS_OPTION,
    scheduler: str | None = SCHEDULER_OPTION,
    out: Path = typer.Option(
        Path("robustness"), "--out", metavar="DIR", help="Folder of the file and figure (new names every time)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the numbers as one JSON object on stdout."),
):
    """Estimate the mean first-passage time (steps before a failure) on rough ground or under pushes, and margins.

    For each terrain spread (or, with --push, each spread of random pushes' impulses), --members walks
    on a world of their own (from perturbed starts) of at most --steps steps give two estimates: from
    the long walks (censored at the budget), and from the metastable chain on a mesh of the states they
    visited (Byl & Tedrake 2009). A walk fails when it falls, diverges or stops stepping.

    Where no walk failed, both are lower bounds. With --margins: for each key, the largest relative
    error (members drawing it uniformly within ±error) at which --threshold of the walks still walk.

    Writes OUT/<name>-robustness-<UTC>.nc (netCDF-4) per design and, with sizes, the figure of all
    of them (.png: beside the file for one design, OUT/robustness-<UTC>.png for several).
    """
    from ..config import ConfigError
    from ..plots import mfpt_figure, save_figure
    from ..robustness import store
    from ..robustness.margins import parameter_margins, with_spread
    from ..robustness.walks import PUSH, TERRAIN, describe, mfpt_over
    from ..storage import OutputError, check_output_folder, storage_reason, utc_now, utc_stamp
    from .run import experiments_from_items

    started = utc_now()
    try:
        loaded, errors, _ = experiments_from_items("robustness", *split_items(items, ctx.meta[AFTER_SEPARATOR]))
        if errors:
            raise UserError("\n".join(message for _, message in errors))
        if not loaded:
            raise UserError("robustness: give one or more experiment files, then KEY=VALUE overrides")
        if terrain_std is not None and push is not None:
            raise UserError("robustness: give --terrain-std or --push, not both")
        axis = PUSH if push is not None else TERRAIN
        if push is not None:
            sizes = parse_sizes(push, "--push", "N*s")
        elif terrain_std is None and margins is not None:
            sizes = []
        else:
            sizes = parse_sizes(terrain_std or TERRAIN_STDS, "--terrain-std", "m")
            for source, experiment in loaded:
                if experiment.ground.heights is not None:
                    raise UserError(f"robustness: {source}: ground.heights: the terrain is drawn here; remove the list")
        keys = [k.strip() for k in (margins or "").split(",") if k.strip()]
        if margins is not None and not keys:
            raise UserError("robustness: --margins: give one or more config keys, e.g. robot.m2,robot.l1")
        for source, experiment in loaded:  # a key that cannot vary is refused before anything walks
            for key in keys:
                with_spread(experiment, key, max_error, members, seed, f"{source} (--margins)")
        check_output_folder(out)
    except (UserError, ConfigError) as exc:
        fail(str(exc), ExitCode.INVALID)
    except OutputError as exc:
        fail(f"robustness: {exc}", ExitCode.INVALID)

    analyses = []
    with executor_for("robustness", workers, scheduler) as executor:
        for source, experiment in loaded:
            tell = lambda text, name=experiment.name: say(f"{name}: {text}")  # noqa: E731
            try:
                points = mfpt_over(experiment, axis, sizes, members, steps, seed, executor, tell)
                found = parameter_margins(
                    experiment, keys, threshold, members, max_error, seed=seed, executor=executor, progress=tell,
                    source=f"{source} (--margins)",
                )  # fmt: skip
            except ConfigError as exc:
                fail(f"robustness: {source}: {exc}", ExitCode.INVALID)
            analyses.append((experiment, points, found))
    datasets = [store.dataset(p, f, e, members, steps, seed, started, axis) for e, p, f in analyses]
    written: list[Path] = []
    try:
        try:
            for (experiment, _, _), ds in zip(analyses, datasets):
                written.append(store.write_robustness(ds, out, experiment.name, started))
            figure = None
            if sizes:
                stem = written[0].stem if len(written) == 1 else f"robustness-{utc_stamp(started)}"
                figure = save_figure(mfpt_figure(datasets), store.free_path(out, stem, ".png"), FIGURE_DPI)
        except BaseException:
            for path in written:  # the files and their figure are kept together or not at all
                path.unlink()
            raise
    except OSError as exc:
        fail(f"robustness: cannot write into {out} ({storage_reason(exc)}); nothing was kept", ExitCode.ERROR)
    if as_json:
        designs = [{"file": str(path), **store.as_json(ds)} for path, ds in zip(written, datasets)]
        typer.echo(json.dumps({"figure": None if figure is None else str(figure), "designs": designs}))
    else:
        typer.echo("\n".join(str(path) for path in [*written, *([figure] if figure else [])]))
    for experiment, points, found in analyses:
        for p in points:
            say(
                f"{experiment.name}: {axis.plot_label} {axis.plot_scale * p.size:g}: MFPT {describe(p.long_walks)} "
                f"(long walks), {describe(p.chain)} (chain)"
            )
        for m in found:
            beyond = f", not at {100 * m.fails:.3g} %" if m.fails == m.fails else " (the most searched)"
            say(f"{experiment.name}: {m.key}: {100 * m.threshold:g} % walk with {100 * m.holds:.3g} % error{beyond}")
