"""The report's figures: ``mlflc plot``'s own figures of each experiment's representative member."""

from __future__ import annotations

from pathlib import Path

#: Resolution of the report's figures (dots per inch): readable in a browser, small in git.
REPORT_DPI = 90


def draw_figures(figures, run_files: dict, directory: Path) -> dict:
    """Draw each :class:`~mlflc.reproduce.claims.FigureSpec` as ``directory/<id>.png``.

    Parameters
    ----------
    figures : list of FigureSpec
    run_files : dict of str to Path
        Experiment name → its member-0 ``result.h5``.
    directory : Path

    Returns
    -------
    dict of str to Path
        Figure id → file written.
    """
    from ..plots import draw, load_run, save_figure

    loaded: dict = {}
    written = {}
    for spec in figures:
        for name in spec.experiments:
            if name not in loaded:
                loaded[name] = load_run(run_files[name])
        fig = draw(spec.kind, [loaded[name] for name in spec.experiments])
        written[spec.id] = save_figure(fig, directory / f"{spec.id}.png", REPORT_DPI)
    return written
