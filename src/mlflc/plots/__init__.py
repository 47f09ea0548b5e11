"""Figures of runs: what ``mlflc plot`` draws.

Each kind has a function that takes a :class:`mlflc.run.Run` (from :func:`mlflc.simulate` or
:func:`load_run`) and returns a matplotlib Figure, built without pyplot so that it works headless and leaves no global
state; :func:`render` saves them. Kinds:

================  =========================================================================
``trajectories``  θ1, θ2, θ3 (deg) against time, desired dotted, actual solid
``stick``         stick diagram in the world frame, wrapped into rows
``torques``       motor torques with the saturation levels (and u = B·T against ±G_u)
``surfaces``      switching-surface values S1–S3 and the tracking errors
``stability``     Lemma 3's margin per surface and the time inside the boundary layer (E18)
``phase``         θ against θ̇ per joint, over the whole run and over one step
``steps``         step length, duration and hip height per touchdown, against the schedule
``fsc``           the FSC control surface over its normalized inputs (Fig. 3)
``compare``       two or more runs: Fig. 6-style overlay and the Table 2 table
``animate``       the walking stick figure as a GIF (Pillow) or MP4 (ffmpeg)
``all``           every static kind (``compare`` too for several runs) and ``index.html``
================  =========================================================================

Files go to ``<run>/plots/<kind>.<format>`` unless an output folder is given: then
``OUT/<kind>.<format>`` for one run and ``OUT/<run directory name>-<hash>/<kind>.<format>``
for several, the hash being the first 8 hex digits of the SHA-256 of the run directory's
full path, so that runs whose folders share a name never write into the same place.
What belongs to several runs (``compare``, the ``index.html`` that links their pages) goes
to ``OUT/``, or without an output folder to ``<common parent>/compare-<hash>/``, the hash
taken over the list of run directories: never into one run's folder. Several sweep files
under one output folder get ``OUT/<sweep>-<hash>/`` each. Figures are derived from the run
files and are overwritten when drawn again; with an output folder nothing outside it is
written.

Sweep files (:func:`plot_sweep`) and stability files (:func:`plot_stability`: multipliers
and the basin slice) are drawn by their own modules.
"""

from __future__ import annotations

import hashlib
import os
import sys
from contextlib import ExitStack
from pathlib import Path

from ..batch import available_cores
from ..batch.workers import watch_client
from ..run import Run
from ..stability import is_stability_file, read_stability
from ..storage import OutputLock
from .basin import plot_stability, stability_figure, write_stability_plot
from .compare import TABLE_COLUMNS, compare_figure, table_rows
from .data import is_sweep_file, load_run
from .fsc_surface import fsc_figure
from .mfpt import mfpt_figure, write_mfpt_plot
from .phase import default_phase_step, phase_figure, step_window
from .report import write_index, write_shared_index
from .stick import (
    DEFAULT_ROW_LENGTH,
    DEFAULT_STICK_INTERVAL,
    MAX_STICK_FIGURES,
    animate,
    check_movie_length,
    check_stick_interval,
    movie_suffix,
    stick_figure,
)
from .style import RC, save_figure
from .sweep import SweepPlot, plot_sweep, read_sweep, sweep_figure, write_sweep_plot
from .time_series import lemma3_figure, steps_figure, surfaces_figure, torques_figure, trajectories_figure

#: Kinds drawn once per run, in the order of ``all`` and of ``index.html``.
RUN_KINDS = ("trajectories", "stick", "torques", "surfaces", "stability", "phase", "steps", "fsc")
KINDS = (*RUN_KINDS, "compare", "animate", "all")
FORMATS = ("png", "pdf", "svg")

__all__ = [
    "FORMATS",
    "KINDS",
    "MAX_STICK_FIGURES",
    "RUN_KINDS",
    "TABLE_COLUMNS",
    "SweepPlot",
    "animate",
    "check_options",
    "check_render",
    "compare_figure",
    "default_phase_step",
    "draw",
    "figure",
    "fsc_figure",
    "is_stability_file",
    "is_sweep_file",
    "lemma3_figure",
    "load_run",
    "mfpt_figure",
    "phase_figure",
    "plot_stability",
    "plot_sweep",
    "read_stability",
    "read_sweep",
    "render",
    "save_figure",
    "short_hash",
    "stability_figure",
    "steps_figure",
    "stick_figure",
    "surfaces_figure",
    "sweep_figure",
    "sweep_output_dir",
    "table_rows",
    "torques_figure",
    "trajectories_figure",
    "write_mfpt_plot",
    "write_stability_plot",
    "write_sweep_plot",
]


def figure(
    kind: str,
    run: Run,
    stick_interval: float = DEFAULT_STICK_INTERVAL,
    row_length: float = DEFAULT_ROW_LENGTH,
    phase_step: int | None = None,
):
    """The Figure of one per-run ``kind`` (one of :data:`RUN_KINDS`) for ``run``.

    ``stick_interval`` (s) and ``row_length`` (m) shape ``stick``; ``phase_step`` is the step
    of ``phase``'s one-cycle view (default :func:`default_phase_step`).

    Parameters
    ----------
    kind : str
        A per-run kind.
    run : mlflc.run.Run
        The run (:func:`mlflc.simulate`, :func:`mlflc.plots.data.load_run`).
    stick_interval : float, optional
        Time between two drawn postures of ``stick``, s.
    row_length : float, optional
        Walking distance per row of ``stick``, m.
    phase_step : int, optional
        The step of ``phase``'s one-cycle view.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    run = run.drawable()  # a diverged run as far as it can be drawn
    with matplotlib.rc_context(RC):
        if kind == "stick":
            return stick_figure(run, interval=stick_interval, row_length=row_length)
        if kind == "phase":
            return phase_figure(run, step=phase_step)
        builders = {
            "trajectories": trajectories_figure,
            "torques": torques_figure,
            "surfaces": surfaces_figure,
            "steps": steps_figure,
            "stability": lemma3_figure,
            "fsc": fsc_figure,
        }
        return builders[kind](run)


def draw(kind: str, runs) -> object:
    """The Figure of ``kind`` for ``runs``: a per-run kind of its one run, or ``compare`` of them all.

    Parameters
    ----------
    kind : str
        A per-run kind (:data:`RUN_KINDS`) or ``compare``.
    runs : sequence of mlflc.run.Run
        One run for a per-run kind, two or more for ``compare``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    if kind != "compare":
        (run,) = runs
        return figure(kind, run)
    with matplotlib.rc_context(RC):
        return compare_figure([run.drawable() for run in runs])


def resolve_kinds(kinds, n_runs: int) -> list[str]:
    """Expand ``all`` and check the kinds; raise ValueError with a message for the user.

    Parameters
    ----------
    kinds : sequence of str
        ``--kind`` values; empty means ``all``.
    n_runs : int
        Number of runs (``all`` adds ``compare`` for two or more).

    Returns
    -------
    list of str
        The kinds, each once, in order.

    Raises
    ------
    ValueError
        An unknown kind, or ``compare`` for one run.
    """
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise ValueError(f"unknown --kind {', '.join(unknown)} (choose from {', '.join(KINDS)})")
    out: list[str] = []
    for kind in kinds or ["all"]:
        expanded = (list(RUN_KINDS) + (["compare"] if n_runs > 1 else [])) if kind == "all" else [kind]
        out.extend(k for k in expanded if k not in out)
    if "compare" in out and n_runs < 2:
        raise ValueError("--kind compare needs two or more runs")
    return out


def short_hash(*parts) -> str:
    """First 8 hex digits of the SHA-256 of ``parts`` (paths or text), one per line.

    Parameters
    ----------
    *parts
        Paths or text.

    Returns
    -------
    str
        8 hex digits.
    """
    return hashlib.sha256("\n".join(str(p) for p in parts).encode()).hexdigest()[:8]


def output_dir(run: Run, out: Path | None, n_runs: int) -> Path:
    """Where the figures of ``run`` go: ``<run>/plots``, ``OUT``, or ``OUT/<run directory name>-<hash>``.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    out : pathlib.Path or None
        ``--out``.
    n_runs : int
        Number of runs drawn.

    Returns
    -------
    pathlib.Path
        The folder.
    """
    if out is None:
        return stored_dir(run) / "plots"
    return out if n_runs == 1 else out / f"{run.label}-{short_hash(stored_dir(run).resolve())}"


def stored_dir(run: Run) -> Path:
    """The run directory of a run read from (or saved to) a file.

    Parameters
    ----------
    run : mlflc.run.Run
        The run.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For a run only in memory, which has no folder of its own to put figures in.
    """
    if run.run_dir is None:
        raise ValueError(f"{run.name}: the run is only in memory; give the folder for its figures")
    return run.run_dir


def shared_dir(runs, out: Path | None) -> Path:
    """Where the figures of several runs go: ``OUT``, or ``<common parent>/compare-<hash of the run list>``.

    The common parent of the runs' parent folders is a folder none of the runs is in, so a
    run's folder never receives another run's files. The hash depends on the order of the
    runs, as the overlay's line styles do.

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        The runs.
    out : pathlib.Path or None
        ``--out``.

    Returns
    -------
    pathlib.Path
        The folder.
    """
    if out is not None:
        return out
    run_dirs = [stored_dir(r).resolve() for r in runs]
    parent = Path(os.path.commonpath([d.parent for d in run_dirs]))
    return parent / f"compare-{short_hash(*run_dirs)}"


def sweep_output_dir(sweep: SweepPlot, out: Path | None, n_sweeps: int) -> Path | None:
    """Where a sweep's plot goes: beside the file (None), ``OUT``, or ``OUT/<stem>-<hash>`` for several sweeps.

    Parameters
    ----------
    sweep : SweepPlot
        The sweep's plot.
    out : pathlib.Path or None
        ``--out``.
    n_sweeps : int
        Number of sweeps drawn.

    Returns
    -------
    pathlib.Path or None
        The folder; None for beside the sweep file.
    """
    if out is None or n_sweeps == 1:
        return out
    return out / f"{sweep.source.stem}-{short_hash(sweep.source.resolve())}"


def check_options(fmt: str, dpi: int, stick_interval: float) -> None:
    """Raise ValueError (a message for the user) for a bad ``--format``, ``--dpi`` or ``--stick-interval``.

    Parameters
    ----------
    fmt : str
        ``--format``.
    dpi : int
        ``--dpi``, 10 to 1200.
    stick_interval : float
        ``--stick-interval``, s, > 0.
    """
    if fmt not in FORMATS:
        raise ValueError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if dpi < 10 or dpi > 1200:
        raise ValueError(f"--dpi must be between 10 and 1200, got {dpi}")
    if not stick_interval > 0:
        raise ValueError(f"--stick-interval must be > 0 s, got {stick_interval:g}")


def check_runs(runs, phase_step: int | None = None) -> None:
    """Raise ValueError for a run given twice or a ``phase_step`` that is not a step of every run.

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        The runs.
    phase_step : int, optional
        ``--phase-step``, checked against each run.
    """
    seen: dict[Path, Run] = {}
    for run in runs:
        source = stored_dir(run).resolve()
        if source in seen:
            raise ValueError(f"{run.source}: the same run is given twice")
        seen[source] = run
        if phase_step is not None:
            step_window(run, phase_step)


def check_render(runs, kinds, fmt="png", dpi=150, stick_interval=DEFAULT_STICK_INTERVAL, video="gif", phase_step=None):
    """Check what :func:`render` is asked to draw before anything is written; returns the kinds and the movie's suffix.

    Raises ValueError (a message for the user) as :func:`render` does.

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        The runs.
    kinds : sequence of str
        ``--kind`` values.
    fmt : str, optional
        The image format (``png``, ``svg``, ``pdf``, …).
    dpi : int, optional
        Resolution of raster formats, dots per inch.
    stick_interval : float, optional
        ``--stick-interval``, s.
    video : str, optional
        The movie's format (``gif`` or ``mp4``).
    phase_step : int, optional
        ``--phase-step``.

    Returns
    -------
    kinds : list of str
        The resolved kinds (:func:`resolve_kinds`).
    suffix : str or None
        The movie's file suffix, None without ``animate``.
    """
    check_options(fmt, dpi, stick_interval)
    resolved = resolve_kinds(kinds, len(runs))
    suffix = movie_suffix(video) if "animate" in resolved else None
    check_runs(runs, phase_step if "phase" in resolved else None)
    for run in runs:  # what a figure's size follows from the run, within bounds
        if "stick" in resolved:
            check_stick_interval(run, stick_interval)
        if "animate" in resolved:
            check_movie_length(run)
    return resolved, suffix


#: The lock file of a folder of figures, held while one plot writes into it (:class:`mlflc.storage.OutputLock`).
PLOT_LOCK = ".mlflc-plot.lock"


def _draw_and_save(task) -> Path:
    kind, run, path, dpi, stick_interval, phase_step = task
    import matplotlib

    with matplotlib.rc_context(RC):
        return save_figure(figure(kind, run, stick_interval, phase_step=phase_step), path, dpi)


def _draw_all(tasks, jobs: int, done) -> list[Path]:
    """Draw and save (kind, run, path, dpi, interval, phase step) tasks, in worker processes where that pays;
    ``done()`` is called after each file.

    Drawing is single-threaded matplotlib work, so a 10 s run's seven figures take about
    half the time on two cores. Workers are forked (cheap: matplotlib is already imported),
    so only on Linux; elsewhere, or for one task, everything is drawn here. Workers end when
    this process does, however it ends.
    """
    import multiprocessing

    if jobs > 1 and len(tasks) > 1 and sys.platform.startswith("linux"):
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(
            max_workers=min(jobs, len(tasks)),
            mp_context=multiprocessing.get_context("fork"),
            initializer=watch_client,
            initargs=(os.getpid(),),
        ) as pool:
            return [_counted(path, done) for path in pool.map(_draw_and_save, tasks)]
    return [_counted(_draw_and_save(task), done) for task in tasks]


def _counted(path: Path, done) -> Path:
    done()
    return path


def default_jobs() -> int:
    """Worker processes for drawing: the usable cores, at most 4."""
    return min(4, available_cores())


def render(
    runs,
    kinds,
    out: Path | None = None,
    fmt: str = "png",
    dpi: int = 150,
    stick_interval: float = DEFAULT_STICK_INTERVAL,
    video: str = "gif",
    jobs: int | None = None,
    phase_step: int | None = None,
    progress=None,
) -> list[Path]:
    """Draw ``kinds`` for ``runs`` and write the files.

    Parameters
    ----------
    runs : list of mlflc.run.Run
    kinds : list of str
        From :data:`KINDS`; ``all`` expands to every per-run kind, ``compare`` for several
        runs and an ``index.html`` per run (and one for all of them).
    out : Path, optional
        Output folder (see the module docstring); default ``<run>/plots``.
    fmt : {"png", "pdf", "svg"}
    dpi : int
    stick_interval : float
        Time between the stick figures of ``stick``, s.
    video : {"gif", "mp4"}
        Movie format of ``animate``.
    jobs : int, optional
        Worker processes for the static figures (default :func:`default_jobs`; 1 draws
        everything in this process).
    phase_step : int, optional
        The step of ``phase``'s one-cycle view, from 1 (default: a settled step in the
        middle of each run, :func:`default_phase_step`).
    progress : optional
        Told of every figure and movie written (:mod:`mlflc.progress`: ``start``, ``advance``, ``close``).

    Returns
    -------
    list of Path
        Every file written, in order.

    Raises
    ------
    ValueError
        Bad kind, format, dpi, interval, video option or phase step, or a run given twice
        (the message is for the user); raised before anything is written.

    Notes
    -----
    One plot at a time writes into a folder: another plot into any of the same folders is
    waited for, so every file is one plot's, whole.
    """
    resolved, suffix = check_render(runs, kinds, fmt, dpi, stick_interval, video, phase_step)
    folders = {output_dir(run, out, len(runs)) for run in runs}
    if len(runs) > 1 and ("compare" in resolved or "all" in kinds):
        folders.add(shared_dir(runs, out))
    with ExitStack() as owned:
        for folder in sorted(folders):  # in one order, so that two plots never wait for each other
            folder.mkdir(parents=True, exist_ok=True)
            owned.enter_context(OutputLock(folder, "plot", wait=True, lock=folder / PLOT_LOCK))
        tasks, per_run = [], []
        for run in runs:
            directory = output_dir(run, out, len(runs))
            files = {kind: directory / f"{kind}.{fmt}" for kind in resolved if kind in RUN_KINDS}
            tasks += [(kind, run, path, dpi, stick_interval, phase_step) for kind, path in files.items()]
            per_run.append(files)
        jobs = default_jobs() if jobs is None else jobs
        movies = len(runs) if "animate" in resolved else 0

        def done() -> None:
            if progress is not None:
                progress.advance(1, None)

        if progress is not None:
            progress.start(len(tasks) + movies + ("compare" in resolved), 0, None, f"{jobs} processes")
        try:
            written = _draw_all(tasks, jobs, done)
            return _write_files(runs, kinds, resolved, per_run, written, out, fmt, dpi, suffix, done)
        finally:
            if progress is not None:
                progress.close()


def _write_files(runs, kinds, resolved, per_run, written, out, fmt, dpi, suffix, done) -> list[Path]:
    """What :func:`render` writes after the per-run figures (``written``): movies, the comparison, pages."""
    import matplotlib

    shared_files: dict[str, Path] = {}
    # Saving reads rc settings too (font embedding), so the style covers it.
    with matplotlib.rc_context(RC):
        if "animate" in resolved:
            for run, files in zip(runs, per_run):
                directory = output_dir(run, out, len(runs))
                directory.mkdir(parents=True, exist_ok=True)
                files["animate"] = animate(run, directory / f"animate{suffix}", dpi=min(dpi, 100))
                written.append(files["animate"])
                done()
        if "compare" in resolved:
            shared_files["compare"] = save_figure(compare_figure(runs), shared_dir(runs, out) / f"compare.{fmt}", dpi)
            written.append(shared_files["compare"])
            done()
    if "all" in kinds:
        shared_index = shared_dir(runs, out) / "index.html" if len(runs) > 1 else None
        pages = [
            write_index(run, files, output_dir(run, out, len(runs)), shared_index) for run, files in zip(runs, per_run)
        ]
        written += pages
        if shared_index is not None:
            written.append(write_shared_index(runs, pages, shared_files, shared_index.parent))
    return written
