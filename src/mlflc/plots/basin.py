"""Figures of stability files: the multipliers on the unit circle and the basin slice.

One figure per file, ``<file>.plots/stability.<format>`` (or in ``--out``): on the left the
multipliers of both Jacobian estimates in the complex plane with the unit circle (inside
it, a perturbation decays from step to step); on the right, if the file has one, the basin
slice: each start's outcome over the two initial offsets, with the experiment's own start
and the fixed point x* marked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from ..stability import OUTCOMES, StabilityError, read_stability
from ..stability.options import COMPONENTS
from ..storage import atomic_write
from .style import JOINT_COLORS, RC

#: Colours of the basin outcomes (converges, walks off the cycle, falls), Okabe–Ito.
OUTCOME_COLORS = ("#009E73", "#E69F00", "#D55E00")
OUTCOME_LABELS = ("converges to the gait", "walks, off the cycle", "falls")
_SYMBOLS = {
    "theta1": "θ1",
    "theta2": "θ2",
    "theta3": "θ3",
    "theta1_rate": "θ̇1",
    "theta2_rate": "θ̇2",
    "theta3_rate": "θ̇3",
}


def stability_figure(data: dict):
    """The Figure of one stability file's numbers (:func:`mlflc.stability.read_stability`).

    Parameters
    ----------
    data : dict
        What :func:`mlflc.stability.read_stability` returns.

    Returns
    -------
    matplotlib.figure.Figure
        The multipliers in the unit circle, and the basin slice beside them if the file has one.
    """
    from matplotlib.figure import Figure

    basin = data["basin"]
    fig = Figure(figsize=(11.0 if basin else 5.6, 5.0), layout="constrained")
    axes = fig.subplots(1, 2 if basin else 1, squeeze=False)[0]
    _multipliers(axes[0], data)
    if basin:
        _basin(fig, axes[1], data)
    fig.suptitle(f"{data['attrs']['title']}: {data['attrs']['verdict']}")
    return fig


def _multipliers(ax, data: dict) -> None:
    angle = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(angle), np.sin(angle), color="0.3", linewidth=1.0, label="unit circle")
    styles = {
        "fit": {"marker": "o", "color": JOINT_COLORS[0], "s": 42, "zorder": 4, "label": "least squares"},
        "fd": {
            "marker": "s",
            "facecolors": "none",
            "edgecolors": JOINT_COLORS[1],
            "s": 52,
            "linewidths": 1.4,
            "zorder": 5,
            "label": "finite differences",
        },
    }
    lines = []
    for label in ("fit", "fd"):
        values = data["multipliers"][label]
        ax.scatter(np.real(values[:-1]), np.imag(values[:-1]), **styles[label])
        modulus, low, high = data["max_modulus"][label]
        lines.append(f"{styles[label]['label']}: max |λ| {modulus:.3f} [{low:.3f}, {high:.3f}]")
        ax.plot(
            modulus * np.cos(angle),
            modulus * np.sin(angle),
            linestyle=":",
            linewidth=0.9,
            color=styles[label].get("color", styles[label].get("edgecolors")),
        )
    normal = data["multipliers"]["fit"][-1]
    ax.scatter(
        [np.real(normal)],
        [np.imag(normal)],
        marker="x",
        color="0.35",
        s=40,
        zorder=6,
        label="section normal (structural 0)",
    )
    ax.set_aspect("equal")
    ax.set_xlim(-1.15, 1.15)
    ax.set_ylim(-1.15, 1.15)
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title("multipliers of the Poincaré map\n" + "\n".join(lines), fontsize=9)
    ax.legend(loc="lower left", fontsize=7.5)


def _basin(fig, ax, data: dict) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    b = data["basin"]
    x, y, outcome = b["x"], b["y"], b["outcome"]
    cmap = ListedColormap(OUTCOME_COLORS)
    ax.pcolormesh(_edges(x), _edges(y), outcome, cmap=cmap, norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3), shading="flat")
    ax.grid(False)
    start = _configured_offsets(data["attrs"]["config_yaml"])
    sx, sy = start[COMPONENTS.index(b["x_component"])], start[COMPONENTS.index(b["y_component"])]
    ax.plot([sx], [sy], marker="+", color="black", markersize=12, markeredgewidth=1.6, linestyle="none")
    fx, fy = b["fixed_point_offset"]
    inside = x[0] <= fx <= x[-1] and y[0] <= fy <= y[-1]
    if inside:
        ax.plot([fx], [fy], marker="*", color="white", markeredgecolor="black", markersize=13, linestyle="none")
    ax.set_xlabel(f"initial offset of {_SYMBOLS[b['x_component']]} [{b['x_units']}]")
    ax.set_ylabel(f"initial offset of {_SYMBOLS[b['y_component']]} [{b['y_units']}]")
    counts = [int(np.count_nonzero(outcome == k)) for k in range(len(OUTCOMES))]
    handles = [Patch(color=c, label=f"{label} ({n})") for c, label, n in zip(OUTCOME_COLORS, OUTCOME_LABELS, counts)]
    handles.append(ax.lines[0])
    handles[-1].set_label("the experiment's start")
    if inside:
        handles.append(ax.lines[1])
        handles[-1].set_label("x* (the gait after an exchange)")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncols=2, fontsize=8, frameon=False)
    ax.set_title(
        f"basin slice: {b['steps']} steps from each start\n"
        f"converges: RMS distance of its last states from x* ≤ {b['tolerance']:g} × the gait's scatter",
        fontsize=9,
    )


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around evenly spaced centres."""
    half = (centres[1] - centres[0]) / 2
    return np.concatenate([centres - half, [centres[-1] + half]])


def _configured_offsets(config_yaml: str) -> np.ndarray:
    """The experiment's own initial offsets (deg, deg/s) in the order of the state components."""
    simulation = (yaml.safe_load(config_yaml) or {}).get("simulation", {})
    return np.array(
        list(simulation.get("initial_offset_deg", [0.0] * 3))
        + list(simulation.get("initial_rate_offset_deg_s", [0.0] * 3)),
        dtype=float,
    )


def plot_stability(path, out_dir: Path | None = None, fmt: str = "png", dpi: int = 150) -> list[Path]:
    """Draw a stability file into ``<out_dir>/stability.<fmt>`` (default ``<file>.plots/``).

    Parameters
    ----------
    path : str or pathlib.Path
        The stability file.
    out_dir : pathlib.Path, optional
        The output folder.
    fmt : str, optional
        The image format (``png``, ``svg``, ``pdf``, …).
    dpi : int, optional
        Resolution of raster formats, dots per inch.

    Returns
    -------
    list of pathlib.Path
        The image written.

    Raises
    ------
    StabilityError
        Not a stability file, a damaged one, or a format matplotlib cannot write.
    """
    path = Path(path)
    return write_stability_plot(read_stability(path), path, out_dir, fmt, dpi)


def write_stability_plot(data: dict, path: Path, out_dir: Path | None = None, fmt: str = "png", dpi: int = 150):
    """Draw the numbers of the stability file ``path`` (:func:`mlflc.stability.read_stability`), as
    :func:`plot_stability` does.

    Parameters
    ----------
    data : dict
        The file's numbers.
    path : pathlib.Path
        The stability file (names the default folder and the messages).
    out_dir : pathlib.Path, optional
        The output folder.
    fmt : str, optional
        The image format (``png``, ``svg``, ``pdf``, …).
    dpi : int, optional
        Resolution of raster formats, dots per inch.

    Returns
    -------
    list of pathlib.Path
        The image written.

    Raises
    ------
    StabilityError
        A format matplotlib cannot write.
    """
    import matplotlib

    with matplotlib.rc_context(RC):
        fig = stability_figure(data)
        supported = fig.canvas.get_supported_filetypes()
        if fmt not in supported:
            raise StabilityError(f"{path}: cannot write format {fmt!r}; choose one of {', '.join(sorted(supported))}")
        if out_dir is None:
            out_dir = path.with_name(f"{path.name.removesuffix('.h5')}.plots")
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        target = out_dir / f"stability.{fmt}"
        with atomic_write(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi)
    return [target]
