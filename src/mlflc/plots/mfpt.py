"""The MFPT figure: mean first-passage time against a disturbance's size, one colour per design.

Drawn from robustness files (:mod:`mlflc.robustness.store`) by ``mlflc robustness`` and by
``mlflc plot`` (:func:`mlflc.plots.write_mfpt_plot`).
"""

from __future__ import annotations

from pathlib import Path

from .style import new_figure, save_figure


def mfpt_figure(datasets):
    """MFPT against the disturbance's size, one colour per design: long walks solid, the chain dashed.

    Each estimate with its interval; where no walk failed, its lower bound as a triangle.

    Parameters
    ----------
    datasets : sequence of xarray.Dataset
        :func:`dataset` of each design, or the files read back.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(6.4, 4.2)
    ax = fig.subplots()
    for k, ds in enumerate(datasets):
        color = f"C{k % 10}"
        sizes = float(ds.attrs["plot_scale"]) * ds[ds.attrs["axis"]].values
        for name, marker, style, offset in (("long_walks", "o", "-", -0.015), ("chain", "s", "--", 0.015)):
            value, low, high = (ds[f"mfpt_{name}{s}"].values for s in ("", "_low", "_high"))
            bounded = ds[f"bounded_{name}"].values.astype(bool)
            x = sizes + offset * max(float(sizes.max()), 1.0)
            label = f"{ds.attrs.get('name', '?')}, " + {"long_walks": "long walks", "chain": "chain"}[name]
            ax.errorbar(
                x[bounded],
                value[bounded],
                yerr=[value[bounded] - low[bounded], high[bounded] - value[bounded]],
                marker=marker,
                linestyle=style,
                color=color,
                capsize=3,
                label=label,
                gid=f"mfpt-{k}-{name}",
            )
            if (~bounded).any():
                ax.plot(x[~bounded], low[~bounded], marker="^", linestyle="none", color=color, gid=f"bound-{k}-{name}")
    ax.set_yscale("log")
    ax.set_xlabel(datasets[0].attrs["plot_label"] if datasets else "")
    ax.set_ylabel("MFPT (steps before a failure)")
    budgets = sorted({(int(ds.attrs["members"]), int(ds.attrs["budget_steps"])) for ds in datasets})
    walks = ", ".join(f"{m} walks of up to {n} steps" for m, n in budgets)
    ax.set_title(f"{walks} per point; ▲ lower bound (no failure)", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def write_mfpt_plot(datasets, paths, out: Path | None = None, fmt: str = "png", dpi: int = 150) -> list[Path]:
    """The MFPT figure of robustness files, one curve per file's design, into ``<out>/mfpt.<fmt>``.

    Parameters
    ----------
    datasets : sequence of xarray.Dataset
        The files read (:func:`mlflc.robustness.store.read_robustness`).
    paths : sequence of pathlib.Path
        The files (the default folder is ``<first file>.plots/``).
    out : pathlib.Path, optional
        The output folder.
    fmt : str, optional
        The image format.
    dpi : int, optional
        Resolution of raster formats.

    Returns
    -------
    list of pathlib.Path
        The image written; none when no file has MFPT estimates (margins alone).
    """
    drawn = [ds for ds in datasets if ds.attrs.get("axis") in ds.coords]
    if not drawn:
        return []
    folder = out if out is not None else Path(paths[0]).with_name(Path(paths[0]).name + ".plots")
    return [save_figure(mfpt_figure(drawn), folder / f"mfpt.{fmt}", dpi)]
