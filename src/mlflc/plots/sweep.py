"""Plots of sweep files: one metric over the swept axes.

The first two axes that take more than one value (in the spec's order) are drawn: a heat map
for a grid, where a cell holds the best completed design over any further axes; a scatter for
random samples; a line for a single varying axis; bars when only named designs were run.
Cells and points with no completed design are marked: × fell, ◇ failed (diverged, raised or
invalid). Named designs (the paper's four in the shipped sweep) are drawn as labelled circles
at their own values of the two axes.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np

from ..results import atomic_write
from ..status import FAILED_STATUSES, RunStatus
from ..sweep import SweepError, metric_column, open_sweep, text

_FELL_STYLE = {"marker": "x", "color": "crimson", "s": 36, "linewidths": 1.4, "zorder": 4}
_FAILED_STYLE = {"marker": "D", "facecolors": "none", "edgecolors": "black", "s": 30, "linewidths": 1.0, "zorder": 4}
_NAMED_STYLE = {"marker": "o", "facecolors": "white", "edgecolors": "black", "s": 46, "linewidths": 1.3, "zorder": 5}


def plot_sweep(
    path: Path, out_dir: Path | None = None, metric: str | None = None, fmt: str = "png", dpi: int = 150
) -> list[Path]:
    """Draw a metric of a sweep over its first two varying axes.

    A heat map for grids (the best value over any further axes, in the title), a scatter for
    random sweeps, a line for one varying axis, bars for a sweep of named designs only.
    Fallen designs are marked ×, failed ones (diverged, error, invalid) ◇, named designs
    labelled.

    Parameters
    ----------
    path : Path
        The sweep file.
    out_dir : Path, optional
        Default ``<sweep>.plots/`` next to the file.
    metric : str, optional
        Default ``performance_index``; see :func:`mlflc.sweep.metric_column`.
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
    from matplotlib.figure import Figure

    path = Path(path)
    metric = metric or "performance_index"
    with open_sweep(path) as f:
        values, label, lower, units = metric_column(f, metric, path)
        status = f["status"][:]
        names = [text(v) for v in f["name"][:]]
        axes = json.loads(f.attrs["axes"])
        mode = text(f.attrs["mode"])
        grid_shape = tuple(int(v) for v in f.attrs["grid_shape"])
        n_named = int(f.attrs["n_named"])
        title = f"{text(f.attrs['name'])}: {label}"
        columns = {}
        for key in axes:
            data = f[key][:]
            columns[key] = np.array([text(v) for v in data], dtype=object) if data.dtype.kind in "OS" else data

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    if fmt not in fig.canvas.get_supported_filetypes():
        raise SweepError(
            f"{path}: cannot write format {fmt!r}; choose one of "
            f"{', '.join(sorted(fig.canvas.get_supported_filetypes()))}"
        )
    ax = fig.add_subplot()
    ax.set_facecolor("0.88")  # grey shows through where no design completed
    colour_label = f"{label}{'' if units == '1' else f' [{units}]'}, {'lower' if lower else 'higher'} is better"
    varying = [k for k in axes if len(set(columns[k][n_named:].tolist())) > 1]
    sweep = _Sweep(values, status, names, columns, n_named, lower)
    if len(varying) >= 2 and mode == "grid":
        others = varying[2:]
        _heat_map(fig, ax, sweep, axes, grid_shape, varying[0], varying[1], colour_label)
        if others:
            title += f"\nbest over {', '.join(others)}"
    elif len(varying) >= 2:
        _scatter(fig, ax, sweep, varying[0], varying[1], colour_label)
        if len(varying) > 2:
            title += f"\n{', '.join(varying[2:])} vary too"
    elif len(varying) == 1:
        _line(ax, sweep, varying[0], colour_label)
    else:
        _bars(ax, sweep, colour_label)
    ax.set_title(title)
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        fig.legend(loc="outside lower center", ncols=len(handles), fontsize=8, frameon=False)

    if out_dir is None:
        stem = path.name.removesuffix(".partial").removesuffix(".h5")
        out_dir = path.with_name(f"{stem}.plots")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', metric).strip('_')}.{fmt}"
    with atomic_write(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
    return [target]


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
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), best.T, cmap="viridis", shading="flat")
    fig.colorbar(mesh, ax=ax, label=colour_label)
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
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    _ticks(ax, "x", x_categories)
    _ticks(ax, "y", y_categories)
    sweep.label_named(ax, x_all, y_all)


def _scatter(fig, ax, sweep: _Sweep, x_key, y_key, colour_label) -> None:
    x, x_categories = sweep.positions(x_key)
    y, y_categories = sweep.positions(y_key)
    swept = np.arange(x.size) >= sweep.n_named
    good = swept & sweep.good
    points = ax.scatter(x[good], y[good], c=sweep.values[good], cmap="viridis", s=22, zorder=3)
    if good.any():
        fig.colorbar(points, ax=ax, label=colour_label)
    fell = swept & (sweep.status == RunStatus.FELL)
    failed = swept & np.isin(sweep.status, FAILED_STATUSES)
    if fell.any():
        ax.scatter(x[fell], y[fell], label=f"fell ({_count(fell, 'design')})", **_FELL_STYLE)
    if failed.any():
        ax.scatter(
            x[failed], y[failed], label=f"diverged / error / invalid ({_count(failed, 'design')})", **_FAILED_STYLE
        )
    ax.set_facecolor("white")
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    _ticks(ax, "x", x_categories)
    _ticks(ax, "y", y_categories)
    sweep.label_named(ax, x, y)


def _line(ax, sweep: _Sweep, x_key, colour_label) -> None:
    x, categories = sweep.positions(x_key)
    swept = np.arange(x.size) >= sweep.n_named
    good = np.flatnonzero(swept & sweep.good)
    good = good[np.argsort(x[good], kind="stable")]
    ax.plot(x[good], sweep.values[good], marker="o", markersize=4, color="tab:blue", label="completed")
    fell = swept & (sweep.status == RunStatus.FELL) & np.isfinite(sweep.values)
    if fell.any():
        ax.scatter(x[fell], sweep.values[fell], label=f"fell ({_count(fell, 'design')})", **_FELL_STYLE)
    failed = int((swept & np.isin(sweep.status, FAILED_STATUSES)).sum())
    if failed:
        ax.text(0.01, 0.01, f"{failed} designs diverged, raised or are invalid", transform=ax.transAxes, fontsize=8)
    ax.set_facecolor("white")
    ax.set_xlabel(x_key)
    ax.set_ylabel(colour_label)
    _ticks(ax, "x", categories)
    sweep.label_named(ax, x, np.where(sweep.good, sweep.values, np.nan))


def _bars(ax, sweep: _Sweep, colour_label) -> None:
    rows = np.arange(sweep.values.size)
    heights = np.where(np.isfinite(sweep.values), sweep.values, 0.0)
    colours = ["tab:blue" if sweep.good[r] else "crimson" if sweep.status[r] == RunStatus.FELL else "0.5" for r in rows]
    ax.barh(rows, heights, color=colours)
    ax.set_yticks(rows, [sweep.names[r] or f"row {r}" for r in rows])
    ax.invert_yaxis()
    ax.set_facecolor("white")
    ax.set_xlabel(colour_label + " (red: fell, grey: failed)")
