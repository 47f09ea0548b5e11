"""The ``phase`` figure: θ against θ̇ per joint, over the whole run and over one step.

Over a whole run the torso's rate chatters (the bang–bang FSC output switches every control
period) into a solid block, so beside it one step is drawn alone: from the touchdown that
starts it to the touchdown that ends it, desired against actual. Steps are numbered from 1:
step k runs from touchdown k − 1 (the start of the run for k = 1) to touchdown k.
"""

from __future__ import annotations

import numpy as np

from .style import (
    ACTUAL_WIDTH,
    DARK_EDGE,
    DESIRED_STYLE,
    JOINT_COLORS,
    JOINT_NAMES,
    RATE_SYMBOLS,
    figure_legend,
    legend_handles,
    new_figure,
    segment_text,
    set_title,
)
from .time_series import MEAN_WINDOW, running_mean, scheduled_step

#: Longest running mean of the one-step view, as a fraction of the step's duration: the mean
#: averages out the chattering (the FSC output switches every control period) and must stay
#: short beside the step, so that it keeps the shape of the cycle.
MEAN_STEP_FRACTION = 0.1
#: The stored samples of the one-step view, light, under their running mean.
SAMPLES_STYLE = {"linewidth": 0.7, "alpha": 0.45}
START_STYLE = {"marker": "o", "color": "black", "markersize": 4.5, "linestyle": "none"}
END_STYLE = {
    "marker": "s",
    "markerfacecolor": "white",
    "markeredgecolor": "black",
    "markersize": 5,
    "linestyle": "none",
}


def default_phase_step(run) -> int:
    """The step the one-cycle view shows unless told: the median settled step.

    A step is settled when the step before it was planned with the same speed segment
    (θm, T_m), so that neither the start of the run nor a speed change falls in the step
    before it. Without a settled step it is the median complete step; without a complete
    step (a run that fell before its first touchdown) step 1, up to the run's end.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    int
        The step, from 1.
    """
    touchdowns = run.steps["time"]
    if touchdowns.size <= 1:
        return 1
    starts = np.concatenate([[float(run.time[0])], touchdowns[:-1]])
    plans = [scheduled_step(run, float(start)) for start in starts]
    settled = [k + 1 for k in range(1, touchdowns.size) if plans[k] == plans[k - 1]]
    candidates = settled or list(range(1, touchdowns.size + 1))
    return candidates[(len(candidates) - 1) // 2]


def step_window(run, step: int) -> tuple[float, float, bool]:
    """Start and end of step ``step`` (s) and whether it ended in a touchdown.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    step : int
        The step, from 1.

    Returns
    -------
    start, end : float
        s; the end of an incomplete step is the run's end.
    complete : bool
        Whether the step ended in a touchdown.

    Raises
    ------
    ValueError
        ``step`` outside 1 … the number of complete steps (1 for a run without one).
    """
    touchdowns = run.steps["time"]
    last = max(touchdowns.size, 1)
    if not 1 <= step <= last:
        raise ValueError(
            f"phase step must be between 1 and {last} ({run.label} has {touchdowns.size} complete steps), got {step}"
        )
    start = float(run.time[0]) if step == 1 else float(touchdowns[step - 2])
    complete = step <= touchdowns.size
    end = float(touchdowns[step - 1]) if complete else float(run.time[-1])
    return start, end, complete


def step_indices(run, step: int) -> np.ndarray:
    """Indices of the samples of step ``step``: after the touchdown that starts it, up to the one that ends it.

    Samples sit on the recording grid, touchdowns between two samples; a sample at
    t ≤ touchdown is still in the old support frame.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    step : int
        The step, from 1.

    Returns
    -------
    ndarray of int
        Indices into the run's samples.
    """
    start, end, _complete = step_window(run, step)
    t = run.time
    after_start = t >= start if step == 1 else t > start
    return np.flatnonzero(after_start & (t <= end))


def _break_at_touchdowns(values: np.ndarray, time: np.ndarray, touchdowns: np.ndarray) -> np.ndarray:
    """``values`` with a NaN row before each touchdown, so that the leg swap is not drawn as a line."""
    cuts = np.searchsorted(time, touchdowns, side="right")
    cuts = cuts[(cuts > 0) & (cuts < len(time))]
    return np.insert(values.astype(float), cuts, np.nan, axis=0)


def _label_axes(ax, i: int) -> None:
    ax.set_xlabel(f"{JOINT_NAMES[i]} (deg)", color=JOINT_COLORS[i])
    ax.set_ylabel(f"{RATE_SYMBOLS[i]} (deg/s)", color=JOINT_COLORS[i])


def phase_figure(run, step: int | None = None):
    """θ against θ̇ per joint: the whole run (left) and one step (right), desired dotted, actual solid.

    Parameters
    ----------
    run : mlflc.run.Run
    step : int, optional
        The step of the one-cycle view, from 1 (see the module docstring); default
        :func:`default_phase_step`, a settled step in the middle of the run.

    Returns
    -------
    matplotlib.figure.Figure
        Rows per joint; the left axes have gid ``phase-run-i``, the right ``phase-step-i``,
        their lines ``actual-i`` / ``desired-i`` and ``step-actual-i`` (the samples),
        ``step-mean-i`` (their running mean) / ``step-desired-i``.

    Raises
    ------
    ValueError
        ``step`` is not a step of the run.
    """
    step = default_phase_step(run) if step is None else int(step)
    start, end, complete = step_window(run, step)
    fig = new_figure(11.0, 10.5)
    axes = fig.subplots(3, 2)
    t, td = run.time, run.steps["time"]
    whole = {name: _break_at_touchdowns(np.degrees(run.series[name]), t, td) for name in ("q", "qd", "q_ref", "qd_ref")}
    index = step_indices(run, step)
    one_time = t[index]
    # The torques' running mean, shortened for a short step (a run that fell early).
    window = min(MEAN_WINDOW, MEAN_STEP_FRACTION * (end - start))
    one = {name: np.degrees(run.series[name][index]) for name in ("q", "qd", "q_ref", "qd_ref")}
    for i in range(3):
        ax = axes[i, 0]
        ax.set_gid(f"phase-run-{i}")
        ax.plot(whole["q"][:, i], whole["qd"][:, i], color=JOINT_COLORS[i], linewidth=1.0, gid=f"actual-{i}")
        # The desired cycle goes on top: the actual one chatters into a band that would hide it.
        ax.plot(whole["q_ref"][:, i], whole["qd_ref"][:, i], gid=f"desired-{i}", zorder=4, **DESIRED_STYLE)
        if t.size:
            ax.plot(np.degrees(run.series["q"][0, i]), np.degrees(run.series["qd"][0, i]), zorder=5, **START_STYLE)
        _label_axes(ax, i)

        ax = axes[i, 1]
        ax.set_gid(f"phase-step-{i}")
        ax.plot(one["q"][:, i], one["qd"][:, i], color=JOINT_COLORS[i], gid=f"step-actual-{i}", **SAMPLES_STYLE)
        # The rate chatters at the control period; its running mean is the cycle the joint follows.
        ax.plot(
            running_mean(one_time, one["q"][:, i], window),
            running_mean(one_time, one["qd"][:, i], window),
            color=JOINT_COLORS[i],
            linewidth=ACTUAL_WIDTH + 0.3,
            path_effects=DARK_EDGE,
            gid=f"step-mean-{i}",
        )
        # The torso's reference is a point (upright, at rest): the + at the step's start shows it.
        ax.plot(
            one["q_ref"][:, i],
            one["qd_ref"][:, i],
            gid=f"step-desired-{i}",
            zorder=4,
            marker="+",
            markersize=9,
            markevery=[0],
            **DESIRED_STYLE,
        )
        if index.size:
            ax.plot(one["q"][0, i], one["qd"][0, i], zorder=5, **START_STYLE)
            ax.plot(one["q"][-1, i], one["qd"][-1, i], zorder=5, **END_STYLE)
        _label_axes(ax, i)

    span = f"$t$ = {float(t[0]):.2f} – {float(t[-1]):.2f} s" if t.size else "no samples"
    axes[0, 0].set_title(
        f"whole run, {span}, {td.size} touchdown{'' if td.size == 1 else 's'}\n(lines break at each leg swap)",
        fontsize=9.5,
    )
    theta_m_deg, period = scheduled_step(run, start)
    ending = "" if complete else f", the run {run.status} before its touchdown"
    axes[0, 1].set_title(
        f"step {step} of {max(td.size, 1)}: $t$ = {start:.2f} – {end:.2f} s{ending}\n"
        f"planned {segment_text(theta_m_deg, period)}",
        fontsize=9.5,
    )
    set_title(fig, "Phase portraits", run)
    entries = [
        ("actual (solid, joint colour)", "line", {"color": "0.35", "linewidth": ACTUAL_WIDTH}),
        ("one step: stored samples", "line", {"color": "0.35", **SAMPLES_STYLE}),
        (
            f"one step: {window * 1000:.2g} ms running mean",
            "line",
            {"color": "0.35", "linewidth": ACTUAL_WIDTH + 0.3, "path_effects": DARK_EDGE},
        ),
        ("desired (dotted; + at the step's start)", "line", {**DESIRED_STYLE, "marker": "+", "markersize": 9}),
        ("start (of the run, of the step)", "line", START_STYLE),
        ("end of the step", "line", END_STYLE),
    ]
    figure_legend(fig, legend_handles(entries), title="angles in the current support frame", title_fontsize=8.5)
    return fig
