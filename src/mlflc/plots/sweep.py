"""Plots of sweep files: one metric over the swept axes.

The first two axes that take more than one value (in the spec's order) are drawn: a heat map
for a grid, where a cell holds the best completed design over any further axes; a scatter for
random samples; a line for a single varying axis; bars when only named designs were run.
Cells and points with no completed design are marked: × fell, ◇ failed (diverged, raised or
invalid). A design that did not walk is never drawn at its metric's value, which would rank it
among the walks (a walk that falls early has a small tracking index): on the line its × sits in
a strip at the bad end of the axis, and bars list the walks first, best first, then the others
without a bar. Named designs (the paper's four in the shipped sweep) are drawn as labelled circles
at their own values of the two axes, and the best walk as a star. Colours go by rank
(:func:`colour_norm`).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..metrics import RANKING_METRIC
from ..status import FAILED_STATUSES, RunStatus
from ..storage import atomic_write
from ..stored import StoredFile
from ..sweep import MODES as SWEEP_MODES
from ..sweep import SweepError, metric_column, open_sweep, ranked_rows, read_columns, text
from .style import figure_legend

_FELL_STYLE = {"marker": "x", "color": "crimson", "s": 36, "linewidths": 1.4, "zorder": 4}
_FAILED_STYLE = {"marker": "D", "facecolors": "none", "edgecolors": "black", "s": 30, "linewidths": 1.0, "zorder": 4}
_NAMED_STYLE = {"marker": "o", "facecolors": "white", "edgecolors": "black", "s": 46, "linewidths": 1.3, "zorder": 5}
#: The best walk, drawn whole where it sits on the frame (a corner of the grid).
_BEST_STYLE = {
    "marker": "*",
    "facecolors": "white",
    "edgecolors": "black",
    "s": 240,
    "linewidths": 1.2,
    "zorder": 6,
    "clip_on": False,
}
#: Height (axes fraction) of the strip of designs that fell, at the bad end of a line plot.
BAD_END_STRIP = 0.97


#: Pole-axis keys of a sweep spec (see :mod:`mlflc.sweep.axes`): ``poles.real``,
#: ``poles.real[k]``, ``poles.pairs[k].re`` and ``poles.pairs[k].im``.
_POLE_KEY = re.compile(r"poles\.(?:real(?:\[(?P<real>\d+)\])?|pairs\[(?P<pair>\d+)\]\.(?P<part>re|im))")
_GAIN_KEY = re.compile(r"controller\.gains\[(?P<link>[0-2])\]")


def readable_units(units: str) -> str:
    """UDUNITS-style units as figure text: ``N*m`` → ``N·m``; ``1`` and empty stay as they are.

    Parameters
    ----------
    units : str
        A units attribute.
    """
    return units.replace("*", "·")


def axis_title(key: str, long_name: str = "", units: str = "") -> str:
    """The name of a swept axis for a figure, with its units, e.g. ``Re of pole pair 1 (1/s)``.

    Pole axes and the saturation levels G_l,u get readable names (pairs and real poles
    numbered from 1, as a reader counts); any other axis its ``long_name`` attribute when
    it says more than the key, else the key. ``units`` is the axis dataset's attribute
    (pole axes are 1/s and gains N·m when the file does not say).

    Parameters
    ----------
    key : str
        The axis's key.
    long_name : str, optional
        The axis dataset's ``long_name`` attribute.
    units : str, optional
        Its ``units`` attribute.
    """
    from ..schema import DESIGN

    pole, gain = _POLE_KEY.fullmatch(key), _GAIN_KEY.fullmatch(key)
    if pole and pole["pair"] is not None:
        name, units = f"{'Re' if pole['part'] == 're' else 'Im'} of pole pair {int(pole['pair']) + 1}", units or "1/s"
    elif pole:
        name = "real pole" if pole["real"] is None else f"real pole {int(pole['real']) + 1}"
        units = units or "1/s"
    elif gain:
        link = int(gain["link"]) + 1
        name, units = rf"saturation level $G_{{{link},u}}$", units or DESIGN["gains"].units
    else:
        name = long_name if long_name and long_name != key else key
    return f"{name} ({readable_units(units)})" if units else name


@dataclass(frozen=True)
class SweepPlot:
    """A metric of a sweep file and its axes, read completely (see :func:`read_sweep`).

    Attributes
    ----------
    source : Path
        The sweep file.
    metric : str
        The metric asked for (the stem of the written file).
    title : str
        ``<sweep name>: <metric label>``.
    colour_label : str
        The metric with its units and which direction is better.
    mode : str
        ``grid`` or ``random``.
    grid_shape : tuple of int
    keys : list of str
        Every swept axis, in the spec's order.
    axis_titles : dict of str to str
        :func:`axis_title` per key.
    sweep : _Sweep
        The columns.
    """

    source: Path
    metric: str
    title: str
    colour_label: str
    mode: str
    grid_shape: tuple
    keys: list
    axis_titles: dict
    sweep: _Sweep


def read_sweep(path: Path, metric: str | None = None) -> SweepPlot:
    """Read what a plot of ``metric`` needs from a sweep file, before anything is drawn.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file (finished or partial).
    metric : str, optional
        The metric to draw (:data:`mlflc.metrics.RANKING_METRIC` by default), as
        :func:`mlflc.sweep.query.metric_column` reads it.

    Returns
    -------
    SweepPlot
        The columns, titles and the metric's values.

    Raises
    ------
    SweepError
        Not a sweep file, an unknown metric, or a damaged file (the message names it).
    """
    path = Path(path)
    metric = metric or RANKING_METRIC
    with open_sweep(path) as f:
        sweep = read_columns(f, path)
        stored = StoredFile(f, path, SweepError, "sweep")
        mode = stored.text("mode", SWEEP_MODES)
        grid_shape = stored.integers("grid_shape")
        n_named = stored.integer("n_named")
        title = f"{stored.text('name')}: "
        titles = {}
        for key in sweep.axes:
            attrs = f[key].attrs
            titles[key] = axis_title(key, text(attrs.get("long_name", "")), text(attrs.get("units", "")))
    values, label, lower, units = metric_column(sweep, metric, path)
    title += label
    keys, columns, status = sweep.axes, {key: sweep.columns[key] for key in sweep.axes}, sweep.columns["status"]
    names = list(sweep.columns["name"])
    if mode == "grid" and int(np.prod(grid_shape)) != values.shape[0] - n_named:
        raise SweepError(f"{path}: damaged sweep file (grid_shape {grid_shape} does not match the rows)")
    shown_units = "" if units == "1" else f" ({readable_units(units)})"
    return SweepPlot(
        source=path,
        metric=metric,
        title=title,
        colour_label=f"{label}{shown_units}, {'lower' if lower else 'higher'} is better",
        mode=mode,
        grid_shape=grid_shape,
        keys=keys,
        axis_titles=titles,
        sweep=_Sweep(values, status, names, columns, n_named, lower),
    )


def sweep_figure(plot: SweepPlot):
    """The Figure of a :class:`SweepPlot` (heat map, scatter, line or bars; see the module docstring).

    Parameters
    ----------
    plot : SweepPlot
        What :func:`read_sweep` read.
    """
    from matplotlib.figure import Figure

    sweep, titles = plot.sweep, plot.axis_titles
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax = fig.add_subplot()
    ax.set_facecolor("0.88")  # grey shows through where no design completed
    varying = [k for k in plot.keys if len(set(sweep.columns[k][sweep.n_named :].tolist())) > 1]
    title = plot.title
    if len(varying) >= 2 and plot.mode == "grid":
        _heat_map(fig, ax, sweep, plot.keys, plot.grid_shape, varying[0], varying[1], plot.colour_label)
        if varying[2:]:
            title += f"\nbest over {', '.join(titles[k] for k in varying[2:])}"
    elif len(varying) >= 2:
        _scatter(fig, ax, sweep, varying[0], varying[1], plot.colour_label)
        if varying[2:]:
            title += f"\n{', '.join(titles[k] for k in varying[2:])} vary too"
    elif len(varying) == 1:
        _line(ax, sweep, varying[0], plot.colour_label)
    else:
        _bars(ax, sweep, plot.colour_label)
    if len(varying) >= 1:
        ax.set_xlabel(titles[varying[0]])
    if len(varying) >= 2:
        ax.set_ylabel(titles[varying[1]])
    ax.set_title(title)
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        figure_legend(fig, handles, fontsize=8)
    return fig


def default_sweep_plot_dir(path: Path) -> Path:
    """``<sweep>.plots/`` next to the sweep file.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file.
    """
    stem = path.name.removesuffix(".partial").removesuffix(".h5")
    return path.with_name(f"{stem}.plots")


def check_sweep_format(fmt: str, source) -> None:
    """Raise :class:`SweepError` unless matplotlib writes ``fmt``.

    Parameters
    ----------
    fmt : str
        The image format.
    source : str or pathlib.Path
        The sweep file, for the message.
    """
    from matplotlib.figure import Figure

    supported = Figure().canvas.get_supported_filetypes()
    if fmt not in supported:
        raise SweepError(f"{source}: cannot write format {fmt!r}; choose one of {', '.join(sorted(supported))}")


def write_sweep_plot(plot: SweepPlot, out_dir: Path | None = None, fmt: str = "png", dpi: int = 150) -> list[Path]:
    """Draw ``plot`` and write ``<out_dir>/<metric>.<fmt>`` (default folder :func:`default_sweep_plot_dir`).

    Parameters
    ----------
    plot : SweepPlot
        What :func:`read_sweep` read.
    out_dir : pathlib.Path, optional
        The output folder.
    fmt : str, optional
        The image format.
    dpi : int, optional
        Resolution of raster formats, dots per inch.

    Returns
    -------
    list of pathlib.Path
        The image written.

    Raises
    ------
    SweepError
        A format matplotlib cannot write.
    """
    check_sweep_format(fmt, plot.source)
    fig = sweep_figure(plot)
    out_dir = default_sweep_plot_dir(plot.source) if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', plot.metric).strip('_')}.{fmt}"
    with atomic_write(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
    return [target]


def plot_sweep(
    path: Path, out_dir: Path | None = None, metric: str | None = None, fmt: str = "png", dpi: int = 150
) -> list[Path]:
    """Draw a metric of a sweep over its first two varying axes.

    A heat map for grids (the best value over any further axes, in the title), a scatter for
    random sweeps, a line for one varying axis, bars for a sweep of named designs only.
    Fallen designs are marked ×, failed ones (diverged, error, invalid) ◇, named designs
    labelled. Axes are named with their units (:func:`axis_title`).

    Parameters
    ----------
    path : Path
        The sweep file.
    out_dir : Path, optional
        Default ``<sweep>.plots/`` next to the file.
    metric : str, optional
        Default :data:`mlflc.metrics.RANKING_METRIC`; see :func:`mlflc.sweep.metric_column`.
    fmt : str
        Any format matplotlib writes (png, pdf, svg, ...).
    dpi : int
        Resolution of raster formats.

    Returns
    -------
    list of Path
        ``[<out_dir>/<metric>.<fmt>]`` (an earlier plot of the same metric is replaced).

    Raises
    ------
    SweepError
        Not a sweep file, an unknown metric or format.
    """
    check_sweep_format(fmt, path)
    return write_sweep_plot(read_sweep(path, metric), out_dir, fmt, dpi)


class _Sweep:
    """The columns a plot needs, split into named designs and swept rows."""

    def __init__(self, values, status, names, columns, n_named, lower):
        self.values, self.status, self.names, self.columns = values, status, names, columns
        self.n_named, self.lower = n_named, lower
        self.good = (status == RunStatus.COMPLETED) & np.isfinite(values)

    def positions(self, key):
        """Plot coordinates of every row on an axis, and tick labels for a text axis."""
        column = self.columns[key]
        if column.dtype != object:
            return column.astype(float), None
        categories = list(dict.fromkeys(column[self.n_named :].tolist()))
        return np.array([categories.index(v) if v in categories else np.nan for v in column]), categories

    def mark_best(self, ax, x, y) -> None:
        """A star at the best walk among the rows drawn at (x, y), named in the legend with its value.

        Its name is the design's, or its row for ``mlflc run --from-sweep --row``.
        """
        shown = self.good & np.isfinite(x) & np.isfinite(y)
        if not shown.any():
            return
        row = int(ranked_rows(self.values, shown, self.lower)[0])
        name = self.names[row] or f"row {row}"
        ax.scatter([x[row]], [y[row]], label=f"best: {name}, {self.values[row]:.4g}", gid="best-design", **_BEST_STYLE)

    def label_named(self, ax, x, y) -> None:
        """Circles with the names of the named designs at (x, y); designs at the same place share a label."""
        places: dict = {}
        for row in range(self.n_named):
            if np.isfinite(x[row]) and np.isfinite(y[row]):
                places.setdefault((float(x[row]), float(y[row])), []).append(self.names[row])
        if not places:
            return
        xy = np.array(list(places))
        ax.scatter(xy[:, 0], xy[:, 1], label="named designs", **_NAMED_STYLE)
        for (px, py), labels in places.items():
            ax.annotate(
                ", ".join(labels),
                (px, py),
                xytext=(6, 6),
                textcoords="offset points",
                fontsize=8,
                bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.8, "linewidth": 0},
            )
        ax.update_datalim(xy)
        ax.autoscale_view()


def _count(mask, noun: str) -> str:
    n = int(np.count_nonzero(mask))
    return f"{n} {noun}{'s' if n != 1 else ''}"


def _ticks(ax, which: str, categories) -> None:
    if categories is not None:
        getattr(ax, f"set_{which}ticks")(range(len(categories)), categories)


def _edges(centres: np.ndarray) -> np.ndarray:
    mids = (centres[1:] + centres[:-1]) / 2
    return np.concatenate([[centres[0] - (mids[0] - centres[0])], mids, [centres[-1] + (centres[-1] - mids[-1])]])


#: A positive axis spanning this ratio or more, more evenly spaced in its logarithm than in
#: itself (100, 200, 500, 1000, ...), is drawn on a log scale.
LOG_SPAN = 10.0


def is_geometric(values: np.ndarray) -> bool:
    """Whether sorted positive values read better on a log axis (see :data:`LOG_SPAN`).

    Parameters
    ----------
    values : ndarray
        An axis's values (NaN ignored).

    Returns
    -------
    bool
        True for at least three distinct positive values spanning :data:`LOG_SPAN` whose logarithms
        are more evenly spaced than they are.
    """
    v = np.unique(values[np.isfinite(values)])
    if v.size < 3 or v[0] <= 0 or v[-1] / v[0] < LOG_SPAN:
        return False

    def unevenness(x):
        steps = np.diff(x)
        return float(np.std(steps) / np.mean(steps))

    return unevenness(np.log(v)) < unevenness(v)


def _axis_edges(ax, which: str, centres: np.ndarray) -> np.ndarray:
    """Cell edges of a heat-map axis, geometric (and the axis logarithmic) where :func:`is_geometric`."""
    if centres.size > 1 and is_geometric(centres):
        getattr(ax, f"set_{which}scale")("log")
        return np.exp(_edges(np.log(centres)))
    return _edges(centres) if centres.size > 1 else np.array([centres[0] - 0.5, centres[0] + 0.5])


#: Colour steps of the rank scale, and the shares of the values drawn at which its colour bar gives the value.
RANK_COLOURS = 64
RANK_TICKS = (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0)


def colour_norm(values: np.ndarray):
    """A colour scale by rank: each of :data:`RANK_COLOURS` colours holds an equal share of the values.

    A metric's walks crowd at its good end (the heat map of the shipped sweep's absolute index:
    three quarters of its cells between 6.5 and 12.8, the rest up to 167), so a linear scale,
    and even a logarithmic one, gives the region that matters one or two colours. Fewer than
    three distinct values get a linear scale.

    Parameters
    ----------
    values : ndarray
        The metric's values (NaN ignored).

    Returns
    -------
    matplotlib.colors.Normalize
        A BoundaryNorm at the values' quantiles, or a linear Normalize.
    """
    from matplotlib.colors import BoundaryNorm, Normalize

    finite = values[np.isfinite(values)]
    bounds = np.unique(np.quantile(finite, np.linspace(0.0, 1.0, RANK_COLOURS + 1))) if finite.size else finite
    if bounds.size < 3:
        return Normalize()
    return BoundaryNorm(bounds, ncolors=256)


def _colour_bar(fig, mappable, ax, label: str) -> None:
    """The colour bar of :func:`colour_norm`'s scale; a rank scale is ticked with the values at
    the shares :data:`RANK_TICKS` of the values drawn."""
    from matplotlib.colors import BoundaryNorm

    norm = mappable.norm
    if not isinstance(norm, BoundaryNorm):
        fig.colorbar(mappable, ax=ax, label=label)
        return
    bar = fig.colorbar(mappable, ax=ax, label=f"{label}\n(colour by rank)")
    values = np.ma.compressed(mappable.get_array())
    ticks = np.unique(np.quantile(values[np.isfinite(values)], RANK_TICKS))
    bar.set_ticks(ticks, labels=[f"{v:.3g}" for v in ticks])
    bar.minorticks_off()


def _heat_map(fig, ax, sweep: _Sweep, axes, grid_shape, x_key, y_key, colour_label) -> None:
    i, j = axes.index(x_key), axes.index(y_key)
    order = [i, j] + [k for k in range(len(grid_shape)) if k not in (i, j)]
    cells = (grid_shape[i], grid_shape[j], -1)

    def grid(column):
        return np.transpose(column[sweep.n_named :].reshape(grid_shape), order).reshape(cells)

    values, status, good = grid(sweep.values), grid(sweep.status), grid(sweep.good)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells without a completed design stay NaN
        masked = np.where(good, values, np.nan)
        best = np.nanmin(masked, axis=2) if sweep.lower else np.nanmax(masked, axis=2)
    none_good = ~good.any(axis=2)
    some_fell = (status == RunStatus.FELL).any(axis=2)
    fell, partly_fell = none_good & some_fell, ~none_good & some_fell
    failed = none_good & ~fell & np.isin(status, FAILED_STATUSES).any(axis=2)

    x_all, x_categories = sweep.positions(x_key)
    y_all, y_categories = sweep.positions(y_key)
    xs, ys = grid(x_all)[:, 0, 0], grid(y_all)[0, :, 0]
    ox, oy = np.argsort(xs, kind="stable"), np.argsort(ys, kind="stable")
    xs, ys = xs[ox], ys[oy]
    best, fell, partly_fell, failed = (a[ox][:, oy] for a in (best, fell, partly_fell, failed))
    x_edges = _axis_edges(ax, "x", xs) if x_categories is None else _edges(xs)
    y_edges = _axis_edges(ax, "y", ys) if y_categories is None else _edges(ys)
    mesh = ax.pcolormesh(x_edges, y_edges, best.T, cmap="viridis", shading="flat", norm=colour_norm(best))
    _colour_bar(fig, mesh, ax, colour_label)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    if fell.any():
        ax.scatter(gx[fell], gy[fell], label=f"all fell ({_count(fell, 'cell')})", **_FELL_STYLE)
    if partly_fell.any():
        ax.scatter(
            gx[partly_fell],
            gy[partly_fell],
            label=f"some fell ({_count(partly_fell, 'cell')})",
            **{**_FELL_STYLE, "s": 12, "linewidths": 0.9},
        )
    if failed.any():
        ax.scatter(
            gx[failed], gy[failed], label=f"diverged / error / invalid ({_count(failed, 'cell')})", **_FAILED_STYLE
        )
    pending = int((grid(sweep.status) == RunStatus.PENDING).all(axis=2).sum())
    if pending:
        ax.text(0.01, 0.01, f"{pending} cells not run yet", transform=ax.transAxes, fontsize=8)
    _ticks(ax, "x", x_categories)
    _ticks(ax, "y", y_categories)
    sweep.label_named(ax, x_all, y_all)
    sweep.mark_best(ax, x_all, y_all)


def _scatter(fig, ax, sweep: _Sweep, x_key, y_key, colour_label) -> None:
    x, x_categories = sweep.positions(x_key)
    y, y_categories = sweep.positions(y_key)
    swept = np.arange(x.size) >= sweep.n_named
    good = swept & sweep.good
    points = ax.scatter(
        x[good], y[good], c=sweep.values[good], cmap="viridis", norm=colour_norm(sweep.values[good]), s=22, zorder=3
    )
    if good.any():
        _colour_bar(fig, points, ax, colour_label)
    fell = swept & (sweep.status == RunStatus.FELL)
    failed = swept & np.isin(sweep.status, FAILED_STATUSES)
    if fell.any():
        ax.scatter(x[fell], y[fell], label=f"fell ({_count(fell, 'design')})", **_FELL_STYLE)
    if failed.any():
        ax.scatter(
            x[failed], y[failed], label=f"diverged / error / invalid ({_count(failed, 'design')})", **_FAILED_STYLE
        )
    ax.set_facecolor("white")
    _ticks(ax, "x", x_categories)
    _ticks(ax, "y", y_categories)
    sweep.label_named(ax, x, y)
    sweep.mark_best(ax, x, y)


def _line(ax, sweep: _Sweep, x_key, colour_label) -> None:
    x, categories = sweep.positions(x_key)
    swept = np.arange(x.size) >= sweep.n_named
    good = np.flatnonzero(swept & sweep.good)
    good = good[np.argsort(x[good], kind="stable")]
    ax.plot(x[good], sweep.values[good], marker="o", markersize=4, color="tab:blue", label="completed")
    if categories is None and is_geometric(x[swept]):
        ax.set_xscale("log")
    fell = swept & (sweep.status == RunStatus.FELL)
    if fell.any():
        # A strip at the bad end of the axis (top where lower is better), in axes coordinates.
        strip = np.full(int(fell.sum()), BAD_END_STRIP if sweep.lower else 1.0 - BAD_END_STRIP)
        ax.scatter(
            x[fell],
            strip,
            transform=ax.get_xaxis_transform(),
            label=f"fell ({_count(fell, 'design')}; not a value)",
            clip_on=False,
            **_FELL_STYLE,
        )
    failed = int((swept & np.isin(sweep.status, FAILED_STATUSES)).sum())
    if failed:
        ax.text(0.01, 0.01, f"{failed} designs diverged, raised or are invalid", transform=ax.transAxes, fontsize=8)
    ax.set_facecolor("white")
    ax.set_ylabel(colour_label)
    _ticks(ax, "x", categories)
    walks = np.where(sweep.good, sweep.values, np.nan)
    sweep.label_named(ax, x, walks)
    sweep.mark_best(ax, x, walks)


def _bars(ax, sweep: _Sweep, colour_label) -> None:
    rows = ranked_rows(sweep.values, sweep.good, sweep.lower)
    heights = np.where(sweep.good[rows], sweep.values[rows], 0.0)
    ax.barh(np.arange(rows.size), heights, color="tab:blue")
    for position, row in enumerate(rows):
        if not sweep.good[row]:
            fell = sweep.status[row] == RunStatus.FELL
            ax.text(0, position, " fell" if fell else " failed", va="center", color="crimson" if fell else "0.4")
    ax.set_yticks(np.arange(rows.size), [sweep.names[r] or f"row {r}" for r in rows])
    ax.invert_yaxis()
    ax.set_facecolor("white")
    ax.set_xlabel(colour_label + " (walks only, best first)")
