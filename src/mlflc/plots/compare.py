"""The ``compare`` figure: Fig. 6-style overlay of several runs and the Table 2 table."""

from __future__ import annotations

import math

import numpy as np

from .style import (
    DESIRED_STYLE,
    FAILED_STATUS_COLOR,
    JOINT_COLORS,
    JOINT_NAMES,
    JOINT_SYMBOLS,
    RUN_LINESTYLES,
    figure_legend,
    format_poles,
    legend_handles,
    new_figure,
)

TABLE_COLUMNS = ("run", "poles", "status", "PI", "rise θ1 (s)", "rise θ2 (s)", "rise θ3 (s)")
#: The same columns as figure text (mathtext symbols).
FIGURE_COLUMNS = ("run", "poles", "status", "PI", *(f"rise {symbol} (s)" for symbol in JOINT_SYMBOLS))


def run_labels(runs) -> list[str]:
    """Experiment names, or run directory names where two runs share an experiment name.

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        The runs.

    Returns
    -------
    list of str
        One label per run.
    """
    names = [r.name for r in runs]
    return names if len(set(names)) == len(names) else [r.label for r in runs]


def _number(value, digits: int = 4) -> str:
    value = float(value)
    return "—" if not math.isfinite(value) else f"{value:.{digits}g}"


def table_rows(runs) -> list[list[str]]:
    """Table 2 per run: label, poles, status, PI (Eq. 4, E6), rise time per joint (E7, s).

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        The runs.

    Returns
    -------
    list of list of str
        One row per run, numbers as text (``—`` for NaN).

    References
    ----------
    Tu & Lee (2004), Table 2; docs/paper-notes.md E6 and E7.
    """
    rows = []
    for label, run in zip(run_labels(runs), runs):
        rise = np.asarray(run.metrics.get("rise_time", [np.nan] * 3), dtype=float)
        rows.append(
            [label, format_poles(run.poles), run.status, _number(run.metrics["performance_index"])]
            + [_number(r, 3) for r in rise]
        )
    return rows


def compare_figure(runs):
    """Joint angles and tracking errors of two or more runs overlaid, and their Table 2 row.

    Joints keep their colours; runs are told apart by line style (the paper's Fig. 6 draws
    the pole −0.2 design dash-dotted and the −1.0 design solid). Rise times are E7's
    90 % → 10 % of the initial error, "—" where a run starts on its reference.

    Parameters
    ----------
    runs : sequence of mlflc.run.Run
        Two or more runs.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Raises
    ------
    ValueError
        For fewer than two runs.
    """
    if len(runs) < 2:
        raise ValueError("compare needs two or more runs")
    labels = run_labels(runs)
    fig = new_figure(12.0, 8.2 + 0.28 * len(runs))
    grid = fig.add_gridspec(4, 2, height_ratios=[1, 1, 1, 0.32 + 0.14 * len(runs)])
    axes = np.array([[fig.add_subplot(grid[r, c]) for c in range(2)] for r in range(3)])
    for ax in axes.flat[1:]:
        ax.sharex(axes[0, 0])
    for k, run in enumerate(runs):
        style = RUN_LINESTYLES[k % len(RUN_LINESTYLES)]
        t = run.time
        error_deg = np.degrees(run.series["q"] - run.series["q_ref"])
        for i in range(3):
            axes[i, 0].plot(t, np.degrees(run.series["q_ref"][:, i]), gid=f"desired-{k}-{i}", **DESIRED_STYLE)
            axes[i, 0].plot(
                t,
                np.degrees(run.series["q"][:, i]),
                color=JOINT_COLORS[i],
                linestyle=style,
                linewidth=1.4,
                gid=f"actual-{k}-{i}",
            )
            axes[i, 1].plot(
                t, error_deg[:, i], color=JOINT_COLORS[i], linestyle=style, linewidth=1.4, gid=f"error-{k}-{i}"
            )
    for i in range(3):
        axes[i, 0].set_ylabel(f"{JOINT_NAMES[i]} (deg)", color=JOINT_COLORS[i])
        axes[i, 1].set_ylabel(rf"$\theta_{i + 1} - \theta_{i + 1}^*$ (deg)", color=JOINT_COLORS[i])
        axes[i, 1].axhline(0.0, color="0.2", linewidth=0.8)
    axes[0, 0].set_title("joint angles", fontsize=9.5)
    axes[0, 1].set_title("tracking errors", fontsize=9.5)
    for c in range(2):
        axes[2, c].set_xlabel("time $t$ (s)")
    end = max(float(r.time[-1]) for r in runs if r.time.size)
    axes[0, 0].set_xlim(min(float(r.time[0]) for r in runs if r.time.size), end)

    table_ax = fig.add_subplot(grid[3, :])
    table_ax.axis("off")
    rows = table_rows(runs)
    table = table_ax.table(cellText=rows, colLabels=FIGURE_COLUMNS, loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(8.5)
    table.scale(1.0, 1.35)
    table.auto_set_column_width(list(range(len(TABLE_COLUMNS))))
    for (row, _col), cell in table.get_celld().items():
        if row == 0:
            cell.set_facecolor("0.9")
            cell.set_text_props(fontweight="bold")
        elif rows[row - 1][2] != "completed":
            cell.get_text().set_color(FAILED_STATUS_COLOR)
    table.set_gid("table2")
    table_ax.set_title("Table 2: performance index (Eq. 4, E6) and rise time (E7, |error| 90 % → 10 %)", fontsize=9.5)

    entries: list[tuple[str, str, dict[str, object]]] = [
        (
            f"{label}  (poles {format_poles(run.poles)})",
            "line",
            {"color": "0.2", "linestyle": RUN_LINESTYLES[k % len(RUN_LINESTYLES)], "linewidth": 1.4},
        )
        for k, (label, run) in enumerate(zip(labels, runs))
    ]
    entries.append(("desired (dotted)", "line", DESIRED_STYLE))
    figure_legend(fig, legend_handles(entries))
    statuses = ", ".join(f"{label}: {run.status}" for label, run in zip(labels, runs))
    fig.suptitle(
        f"Comparison of time responses (Fig. 6) — {' vs '.join(labels)}\n{statuses}",
        fontsize=10.5,
        linespacing=1.5,
        color="black" if all(r.status == "completed" for r in runs) else FAILED_STATUS_COLOR,
    )
    return fig
