"""``mlflc plot``: figures of runs and sweep files."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import typer

from .app import Command, ExitCode, Verbosity, app, fail, print_written, say, says, text_table

_PLOT_KINDS_HELP = (
    "trajectories, stick, torques, surfaces, stability (Lemma 3's margins), phase, steps, fsc, "
    "compare (2+ runs), animate, all (every static kind + index.html; the default). Repeat for several."
)


def _complete_kind(incomplete: str) -> list[str]:
    """The plot kinds that start with what was typed, for the shell's completion of ``--kind``."""
    from ..plots import KINDS

    return [kind for kind in KINDS if kind.startswith(incomplete)]


_EXAMPLE = """
Example: a 2 s Fig. 9 walk (run prints its run directory on stdout), then its trajectories and stick diagram:

mlflc plot "$(mlflc --quiet run configs/paper/fig09_small_error.yaml simulation.duration=2)" \\
    --kind trajectories --kind stick

Table 2's two designs side by side (Fig. 6), as PDF into one folder:

mlflc plot "$(mlflc -q run configs/paper/table2_pole_0.2.yaml)" "$(mlflc -q run configs/paper/table2_pole_1.0.yaml)" \\
    --kind compare --format pdf --out table2

stdout: the files written, one a line (--json: as a JSON list); the Table 2 comparison goes to stderr.
"""


@app.command("plot", cls=Command, epilog=_EXAMPLE)
def plot_command(
    paths: list[Path] = typer.Argument(
        ..., metavar="PATH", help="Run directories or result.h5 files (several: compare), sweep or stability files."
    ),
    kinds: list[str] = typer.Option(
        [], "--kind", "-k", metavar="KIND", help=_PLOT_KINDS_HELP, autocompletion=_complete_kind
    ),
    out: Path | None = typer.Option(
        None,
        "--out",
        metavar="DIR",
        help="Output folder (default: RUN/plots; for several runs OUT/RUN-DIRECTORY-NAME-HASH, compare in OUT).",
    ),
    fmt: str = typer.Option("png", "--format", metavar="png|pdf|svg", help="png, pdf or svg."),
    dpi: int = typer.Option(150, "--dpi", metavar="N", help="Pixels per inch of raster output."),
    stick_interval: float = typer.Option(0.1, "--stick-interval", metavar="S", help="Seconds between stick figures."),
    video: str = typer.Option("gif", "--video", metavar="gif|mp4", help="animate: gif (Pillow) or mp4 (needs ffmpeg)."),
    metric: str | None = typer.Option(None, "--metric", metavar="METRIC", help="Sweep files: the metric to draw."),
    as_json: bool = typer.Option(False, "--json", help="Print the list of written files as JSON."),
):
    """Draw figures of runs into RUN/plots/KIND.FORMAT (derived files: drawing again overwrites them).

    Several runs each get their own figures; compare overlays them, into --out or a folder
    compare-HASH beside the runs (never into one run's folder).

    A sweep file is drawn as its metric map, a stability file as its multipliers and basin slice,
    robustness files as one MFPT figure (a curve per file's design).
    Exit 2 for a missing, partial, damaged or non-run file, checked for every file before anything
    is written, or for an --out that cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .. import plots
    from ..config import ConfigError
    from ..progress import progress_for
    from ..results import ResultFileError
    from ..robustness.store import is_robustness_file, read_robustness
    from ..storage import OutputError, check_output_folder

    sweep_files = [p for p in paths if plots.is_sweep_file(p)]
    stability_files = [p for p in paths if plots.is_stability_file(p)]
    robustness_files = [p for p in paths if is_robustness_file(p)]
    run_paths = [p for p in paths if p not in (*sweep_files, *stability_files, *robustness_files)]
    written: list[Path] = []
    clock = time.perf_counter()
    try:
        # Everything is read and checked first, so that bad input writes nothing.
        plots.check_options(fmt, dpi, stick_interval)
        runs = [plots.load_run(p) for p in run_paths]
        sweeps = [plots.read_sweep(p, metric) for p in sweep_files]
        stabilities = [plots.read_stability(p) for p in stability_files]
        robustness = [read_robustness(p) for p in robustness_files]
        if runs:
            plots.check_render(runs, kinds or ["all"], fmt, dpi, stick_interval, video)
        if out is not None:
            check_output_folder(out)
        if runs:
            # One run's figures take seconds; several runs' can take minutes: say how far it got.
            progress = progress_for("plot", sys.stderr, unit="files", tally=False) if len(runs) > 1 and says() else None
            written += plots.render(
                runs,
                kinds or ["all"],
                out=out,
                fmt=fmt,
                dpi=dpi,
                stick_interval=stick_interval,
                video=video,
                progress=progress,
            )
        for sweep in sweeps:
            written += plots.write_sweep_plot(sweep, plots.sweep_output_dir(sweep, out, len(sweeps)), fmt, dpi)
        for stability_file, stability in zip(stability_files, stabilities):
            written += plots.write_stability_plot(stability, stability_file, out, fmt, dpi)
        if robustness:
            written += plots.write_mfpt_plot(robustness, robustness_files, out, fmt, dpi)
    except (ResultFileError, ConfigError, OutputError, ValueError) as exc:
        fail(f"plot: {exc}", ExitCode.INVALID)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a bug or a full disk: one line, unless debugging
        if os.environ.get("MLFLC_DEBUG"):
            raise
        fail(f"plot: {type(exc).__name__}: {exc}", ExitCode.ERROR)
    print_written(written, as_json)
    say(f"plot: {len(written)} files in {time.perf_counter() - clock:.1f} s", Verbosity.VERBOSE)
    if runs and "compare" in plots.resolve_kinds(kinds or ["all"], len(runs)):
        table = text_table(*(c if k < 3 else (c, "right") for k, c in enumerate(plots.TABLE_COLUMNS)))
        for row in plots.table_rows(runs):
            table.add_row(*row)
        say(table)
