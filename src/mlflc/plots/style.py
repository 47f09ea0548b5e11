"""What every figure shares: joint colours and names, titles, shading of the speed schedule.

One colour per joint, the same in every figure: θ1 (stance leg, ankle motor, S1) blue,
θ2 (torso, hip–torso motor, S2) orange, θ3 (swing leg, hip–swing motor, S3) green, from
the Okabe–Ito palette so that they stay apart for colour-blind readers and in grey print.
The desired trajectory is dotted and dark, the actual one solid in the joint's colour.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from matplotlib import patheffects

from .. import design
from ..storage import atomic_write

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

#: Colour of joint i (θ1 stance, θ2 torso, θ3 swing) in every figure.
JOINT_COLORS = ("#0072B2", "#E69F00", "#009E73")
#: Mathtext symbols of the joint angles, their rates and references (the paper's θi, θ̇i, θi*).
JOINT_SYMBOLS = (r"$\theta_1$", r"$\theta_2$", r"$\theta_3$")
RATE_SYMBOLS = (r"$\dot\theta_1$", r"$\dot\theta_2$", r"$\dot\theta_3$")
#: Axis names of the joint angles.
JOINT_NAMES = tuple(f"{symbol} {name}" for symbol, name in zip(JOINT_SYMBOLS, ("stance leg", "torso", "swing leg")))
#: Names of the motors, in the order of the ``torque`` series.
MOTOR_NAMES = (r"$T_1$ ankle", r"$T_2$ hip–torso", r"$T_3$ hip–swing")
DESIRED_STYLE = {"color": "0.15", "linestyle": ":", "linewidth": 1.3}
ACTUAL_WIDTH = 1.5
TOUCHDOWN_STYLE = {"color": "0.45", "linestyle": "--", "linewidth": 0.7, "alpha": 0.8}
SEGMENT_SHADE = {"color": "0.88", "zorder": 0, "linewidth": 0}
#: The touchdown at which a new gait segment takes effect (E17), beside the shaded schedule.
CHANGE_STYLE = {"color": "#CC79A7", "linestyle": "-", "linewidth": 1.6, "alpha": 0.9}
#: Line styles that tell runs apart in overlays (the joint keeps its colour).
RUN_LINESTYLES = ("-", "-.", "--", ":", (0, (5, 1, 1, 1, 1, 1)))
FAILED_STATUS_COLOR = "#B00020"
#: A dark outline that keeps a line readable over a band of its own colour (running means).
DARK_EDGE = [patheffects.Stroke(linewidth=2.4, foreground="black", alpha=0.55), patheffects.Normal()]

#: Matplotlib settings applied to every figure.
RC: dict[RcKeyType, Any] = {
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
}


def new_figure(width_in: float, height_in: float):
    """A Figure without pyplot (no global state, no display needed) with constrained layout.

    Parameters
    ----------
    width_in : float
        Width, inches.
    height_in : float
        Height, inches.

    Returns
    -------
    matplotlib.figure.Figure
        The empty figure.
    """
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout="constrained")


def format_poles(poles) -> str:
    """Poles for a figure, conjugate pairs folded, e.g. ``−0.1794, −6±5i, 6±5i``.

    Parameters
    ----------
    poles : sequence of complex or None
        A design's poles; None for explicit scaling factors.

    Returns
    -------
    str
        The text, with true minus signs and ``i``.
    """
    if poles is None:
        return "explicit scaling factors"
    return design.format_poles(poles).replace("-", "−").replace("j", "i")


def run_subtitle(run) -> str:
    """Poles, gains, actuation and run directory of a run: the second title line.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    str
        One line, with mathtext.
    """
    gains = ", ".join(f"{g:g}" for g in run.design["gains"])
    return (
        f"poles {format_poles(run.poles)}   ·   $G_u$ = [{gains}] N·m   ·   "
        f"{run.experiment.controller.actuation} actuation   ·   {run.label}"
    )


def set_title(fig, what: str, run) -> None:
    """Two title lines: what is drawn, the run and its status; then poles, gains, run directory.

    A run that did not complete gets its title in red, so that a fall is seen at a glance.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    what : str
        What the figure shows.
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    """
    color = "black" if run.status == "completed" else FAILED_STATUS_COLOR
    fig.suptitle(
        f"{what} — {run.name} ({run.status})\n{run_subtitle(run)}", fontsize=10.5, color=color, linespacing=1.5
    )


#: Points between a top panel's frame and the bottom of its title: room for the labels of
#: :func:`shade_schedule` (8 pt text just above the frame) and a gap.
PANEL_TITLE_PAD = 16


def set_panel_title(ax, text: str) -> None:
    """Title a panel of the top row above its speed-segment labels.

    The title's bottom, not its baseline, is placed :data:`PANEL_TITLE_PAD` points above the
    frame, so that what hangs below the baseline (the subscript under a Σ) stays clear of them.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    text : str
        The title.
    """
    ax.set_title(text, fontsize=9.5, pad=PANEL_TITLE_PAD, va="bottom")


def segment_text(theta_m_deg: float, period: float) -> str:
    """A gait-speed segment as figure text, e.g. ``θm = 35°, T_m = 1 s`` in mathtext.

    Parameters
    ----------
    theta_m_deg : float
        θm, deg.
    period : float
        T_m, s.

    Returns
    -------
    str
        The text.
    """
    return rf"$\theta_m$ = {theta_m_deg:g}°, $T_m$ = {period:g} s"


def shade_schedule(ax, run, annotate: bool) -> None:
    """Shade every other gait-speed segment; with ``annotate``, write θm and T_m over each.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    annotate : bool
        Write each segment's θm and T_m above the panel.
    """
    from matplotlib.transforms import blended_transform_factory

    segments = run.schedule
    for k, (start, stop, theta_m_deg, period) in enumerate(segments):
        if k % 2 == 1:
            ax.axvspan(start, stop, **SEGMENT_SHADE)
        if annotate and stop > start:
            ax.text(
                0.5 * (start + stop),
                1.01,
                segment_text(theta_m_deg, period),
                transform=blended_transform_factory(ax.transData, ax.transAxes),
                ha="center",
                va="bottom",
                fontsize=8,
                color="0.3",
                clip_on=False,
            )


def mark_touchdowns(ax, run) -> None:
    """A vertical line at every touchdown of ``run``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    """
    for t in run.steps["time"]:
        ax.axvline(t, **TOUCHDOWN_STYLE)


def change_times(run):
    """Touchdown times (s) at which a new gait segment took effect (E17): the rows whose
    ``segment`` (that of the step starting there) differs from the one before (the first
    step runs in segment 0). Empty for files without that column.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    ndarray
        The times, s.
    """
    import numpy as np

    steps = run.steps
    if "segment" not in steps or not steps["time"].size:
        return np.zeros(0)
    segment = np.asarray(steps["segment"])
    changed = segment != np.concatenate([[0], segment[:-1]])
    return np.asarray(steps["time"])[changed]


def mark_changes(ax, run) -> None:
    """A line at each touchdown where a speed change took effect (the shading shows when it was asked).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    """
    for t in change_times(run):
        ax.axvline(t, gid="speed-change", **CHANGE_STYLE)


def color_ylabel(ax, text: str, joint: int) -> None:
    """Label a panel's y axis in the colour of ``joint``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    text : str
        The label.
    joint : int
        0, 1, 2 for stance leg, torso, swing leg (:data:`JOINT_COLORS`).
    """
    ax.set_ylabel(text, color=JOINT_COLORS[joint])


def legend_handles(entries):
    """Proxy artists for a figure legend: (label, kind, style) with kind ``line`` or ``patch``.

    Parameters
    ----------
    entries : sequence of (str, str, dict)
        Label, kind and the artist's style keywords.

    Returns
    -------
    list of matplotlib.artist.Artist
        A line or a patch per entry.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    for label, kind, style in entries:
        handles.append(Line2D([], [], label=label, **style) if kind == "line" else Patch(label=label, **style))
    return handles


#: Share of the figure's width a legend under it may take (the layout's margins take the rest).
LEGEND_WIDTH_SHARE = 0.96


def figure_legend(fig, handles, **options):
    """A legend under the figure, in the fewest rows of equal length that fit its width.

    One row of many entries can be wider than the figure and is then cut at both edges;
    each row count is tried from one up until the legend fits. ``options`` go to
    :meth:`matplotlib.figure.Figure.legend` (a title, a font size).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    handles : list of matplotlib.artist.Artist
        The entries (:func:`legend_handles`).
    **options
        Passed to :meth:`matplotlib.figure.Figure.legend`.

    Returns
    -------
    matplotlib.legend.Legend or None
        The legend; None without handles.
    """
    for rows in range(1, len(handles) + 1):
        legend = fig.legend(
            handles=handles,
            loc="outside lower center",
            ncols=math.ceil(len(handles) / rows),
            frameon=False,
            **options,
        )
        if rows == len(handles) or legend.get_window_extent().width <= LEGEND_WIDTH_SHARE * fig.bbox.width:
            return legend
        legend.remove()
    return None


def time_legend_entries(run, actual_label="actual (solid, joint colour)", desired=True):
    """The legend shared by the time-series figures.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    actual_label : str, optional
        The label of the actual values' line.
    desired : bool, optional
        Include the desired trajectory's entry.

    Returns
    -------
    list of (str, str, dict)
        Entries for :func:`legend_handles`: actual, desired, touchdown, then
        :func:`schedule_legend_entries`.
    """
    entries = [(actual_label, "line", {"color": "0.35", "linewidth": ACTUAL_WIDTH})]
    if desired:
        entries.append((r"desired $\theta_i^*$ (dotted)", "line", DESIRED_STYLE))
    if run.steps["time"].size:
        entries.append(("touchdown", "line", TOUCHDOWN_STYLE))
    entries += schedule_legend_entries(run)
    return entries


def schedule_legend_entries(run):
    """Legend entries of the shaded schedule (when a change was asked) and of the change lines (when it took effect).

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    list of (str, str, dict)
        Entries for :func:`legend_handles`.
    """
    entries = []
    if len(run.schedule) > 1:
        entries.append(("alternate speed segments, as asked", "patch", {"facecolor": SEGMENT_SHADE["color"]}))
    if change_times(run).size:
        entries.append(("change takes effect (touchdown)", "line", CHANGE_STYLE))
    return entries


#: PNG compression level: 3 writes in about half the time of the default 6 for ~10 % larger files.
PNG_COMPRESS_LEVEL = 3


def save_figure(fig, path: Path, dpi: int) -> Path:
    """Save under a temporary name, then rename: a reader never sees a half-written image.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : pathlib.Path
        The image file; its suffix gives the format.
    dpi : int
        Resolution, dots per inch.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix[1:]
    with atomic_write(path) as tmp:
        fig.savefig(
            tmp, dpi=dpi, format=fmt, **({"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}} if fmt == "png" else {})
        )
    return path
