"""Figures against time or per step: ``trajectories``, ``torques``, ``surfaces``, ``steps``.

Every function takes a :class:`mlflc.run.Run` and returns a matplotlib Figure;
the artists that carry the run's data have a ``gid`` (``actual-0``, ``desired-2``, ...)
so that tests can compare what is drawn against the file.
"""

from __future__ import annotations

import numpy as np

from ..stored import LARGEST_VALUE
from .style import (
    ACTUAL_WIDTH,
    DARK_EDGE,
    DESIRED_STYLE,
    JOINT_COLORS,
    JOINT_NAMES,
    MOTOR_NAMES,
    color_ylabel,
    figure_legend,
    legend_handles,
    mark_changes,
    mark_touchdowns,
    new_figure,
    schedule_legend_entries,
    set_panel_title,
    set_title,
    shade_schedule,
    time_legend_entries,
)


def _time_panels(run, rows: int, cols: int = 1, width: float = 11.0, height: float = 7.5, touchdowns=True):
    fig = new_figure(width, height)
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False)
    for r in range(rows):
        for c in range(cols):
            ax = axes[r, c]
            shade_schedule(ax, run, annotate=r == 0)
            if touchdowns:
                mark_touchdowns(ax, run)
            mark_changes(ax, run)
            if run.time.size:
                ax.set_xlim(run.time[0], run.time[-1])
    for ax in axes[-1]:
        ax.set_xlabel("time $t$ (s)")
    return fig, axes


#: Columns of the min–max band that stands for a chattering series (≥ the pixel columns of
#: a panel at 300 dpi, so that the band looks exactly like the drawn samples).
BAND_COLUMNS = 2000
#: Window of the running mean drawn over chattering torques, s.
MEAN_WINDOW = 0.05


def min_max_band(time: np.ndarray, values: np.ndarray, columns: int = BAND_COLUMNS):
    """Per-column extremes of a densely sampled series: (column times, minima, maxima).

    A bang–bang torque switching every control period fills its panel with a solid band
    however it is drawn; drawing that band directly is exact at screen resolution and far
    cheaper to render than 10⁴ zig-zag segments. Series shorter than two samples per column
    come back unchanged (minima = maxima = values).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times, s.
    values : ndarray, shape (n,)
        The series.
    columns : int, optional
        Number of columns of the band.

    Returns
    -------
    times, minima, maxima : ndarray
        Per column.
    """
    if time.size < 2 * columns:
        return time, values, values
    starts = np.linspace(0, time.size, columns + 1).astype(int)[:-1]
    return time[starts], np.minimum.reduceat(values, starts), np.maximum.reduceat(values, starts)


def running_mean(time: np.ndarray, values: np.ndarray, window: float = MEAN_WINDOW) -> np.ndarray:
    """Centred running mean over ``window`` seconds (shorter at the ends).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times, s (about evenly spaced).
    values : ndarray, shape (n,)
        The series.
    window : float, optional
        Width of the window, s.

    Returns
    -------
    ndarray, shape (n,)
        The running mean (a copy of ``values`` for fewer than three samples).
    """
    if time.size < 3:
        return values.copy()
    half = max(1, round(0.5 * window / float(np.median(np.diff(time)))))
    sums = np.concatenate([[0.0], np.cumsum(values)])
    index = np.arange(time.size)
    lo, hi = np.clip(index - half, 0, time.size), np.clip(index + half + 1, 0, time.size)
    return (sums[hi] - sums[lo]) / (hi - lo)


def _plot_band(ax, time, values, color, gid: str, mean: bool) -> bool:
    """Draw a possibly chattering series; return whether it was dense enough for a band.

    Dense series become their min–max band (with ``mean``, plus the running mean, which is
    what the plant feels of a bang–bang torque); sparse ones are drawn sample by sample as
    the zero-order-hold steps they are.
    """
    band_t, low, high = min_max_band(time, values)
    if band_t.size == time.size:
        ax.step(time, values, where="post", color=color, linewidth=1.0, gid=gid)
        return False
    # The outline keeps one-column spikes (a torque peak at touchdown) visible.
    ax.fill_between(
        band_t,
        low,
        high,
        step="post",
        facecolor=color,
        alpha=0.5 if mean else 0.85,
        edgecolor=color,
        linewidth=0.5,
        gid=f"{gid}-band",
    )
    if mean:
        ax.plot(time, running_mean(time, values), color=color, linewidth=1.2, gid=f"{gid}-mean", path_effects=DARK_EDGE)
    return True


def trajectories_figure(run):
    """θ1, θ2, θ3 in degrees against time: desired dotted, actual solid (Figs. 7, 9, 11, 13).

    Angles are in the current support frame, so θ1 and θ3 trade values at each touchdown.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    References
    ----------
    Tu & Lee (2004), Figs. 7, 9, 11 and 13.
    """
    fig, axes = _time_panels(run, 3)
    t = run.time
    for i in range(3):
        ax = axes[i, 0]
        ax.plot(t, np.degrees(run.series["q_ref"][:, i]), gid=f"desired-{i}", **DESIRED_STYLE)
        ax.plot(t, np.degrees(run.series["q"][:, i]), color=JOINT_COLORS[i], linewidth=ACTUAL_WIDTH, gid=f"actual-{i}")
        color_ylabel(ax, f"{JOINT_NAMES[i]} (deg)", i)
    set_title(fig, "Joint trajectories", run)
    entries = time_legend_entries(run, actual_label=r"actual $\theta_i$ (solid, joint colour)")
    figure_legend(fig, legend_handles(entries))
    return fig


def torque_bounds(run) -> tuple[np.ndarray, np.ndarray]:
    """Largest |u_l| and |T_i| the controller can command, both N·m.

    The FSC cascade Γ is bounded by 1, so the controller output u_l = −G_l,u Γ_l is bounded
    by the saturation level G_l,u. With ``decoupled`` actuation (E5) the motors apply
    T = B⁻¹u, whose bound is |B⁻¹| G_u; with ``paper`` actuation T = u.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    control, motor : ndarray, shape (3,)
        The bounds of u and of T, N·m.

    References
    ----------
    docs/paper-notes.md E5.
    """
    from ..model import INPUT_MATRIX_INVERSE

    gains = np.asarray(run.design["gains"], dtype=float)
    if run.experiment.controller.actuation == "decoupled":
        return gains, np.abs(INPUT_MATRIX_INVERSE) @ gains
    return gains, gains


def _saturation(ax, level: float, label: str) -> None:
    """Dashed lines at ±level and the y range just beyond them; nothing where that range overflows.

    A gain near the largest float (the experiment may give any finite one) saturates nothing
    drawable, and an axis that spans its lines overflows.
    """
    top = 1.12 * level
    if not top <= LARGEST_VALUE:
        return
    for sign in (1, -1):
        ax.axhline(sign * level, color="#B00020", linestyle="--", linewidth=0.9, label=label if sign > 0 else None)
    ax.set_ylim(-top, top)


def torques_figure(run):
    """Motor torques per joint with their saturation levels.

    With ``decoupled`` actuation a second column shows the controller outputs u = B T,
    which saturate at ±G_u, beside the motor torques T, which saturate at ±|B⁻¹| G_u.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from ..model import INPUT_MATRIX

    decoupled = run.experiment.controller.actuation == "decoupled"
    control_bound, motor_bound = torque_bounds(run)
    fig, axes = _time_panels(run, 3, 2 if decoupled else 1, width=12.0 if decoupled else 11.0)
    t = run.time
    torque = run.series["torque"]
    for i in range(3):
        ax = axes[i, 0]
        banded = _plot_band(ax, t, torque[:, i], JOINT_COLORS[i], f"torque-{i}", mean=True)
        _saturation(ax, motor_bound[i], "saturation")
        color_ylabel(ax, f"{MOTOR_NAMES[i]} (N·m)", i)
    if decoupled:
        control = torque @ INPUT_MATRIX.T
        for l in range(3):
            ax = axes[l, 1]
            _plot_band(ax, t, control[:, l], JOINT_COLORS[l], f"control-{l}", mean=True)
            _saturation(ax, control_bound[l], r"$\pm G_u$")
            color_ylabel(ax, rf"$u_{l + 1} = -G_{{{l + 1},u}}\Gamma_{l + 1}$ (N·m)", l)
        set_panel_title(axes[0, 0], r"motor torques $T = B^{-1}u$  (saturation $\pm|B^{-1}|\,G_u$)")
        set_panel_title(axes[0, 1], r"controller outputs $u = BT$  (saturation $\pm G_u$)")
    set_title(fig, "Motor torques", run)
    if banded:
        entries = [
            ("stored samples (min–max band)", "patch", {"facecolor": "0.6"}),
            (
                f"{MEAN_WINDOW * 1000:g} ms running mean",
                "line",
                {"color": "0.4", "linewidth": 1.2, "path_effects": DARK_EDGE},
            ),
        ]
    else:
        entries = [("torque (held between controller updates)", "line", {"color": "0.4", "linewidth": 1.0})]
    entries.append(("saturation level", "line", {"color": "#B00020", "linestyle": "--", "linewidth": 0.9}))
    entries += time_legend_entries(run, desired=False)[1:]
    figure_legend(fig, legend_handles(entries))
    return fig


def surfaces_figure(run):
    """Switching-surface values S1–S3 (Eqs. 13–15) and the tracking errors θi − θi* in degrees.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = _time_panels(run, 3, 2, width=12.0)
    t = run.time
    error_deg = np.degrees(run.series["q"] - run.series["q_ref"])
    for i in range(3):
        ax = axes[i, 0]
        ax.axhline(0.0, color="0.2", linewidth=0.8)
        _plot_band(ax, t, run.series["surface"][:, i], JOINT_COLORS[i], f"surface-{i}", mean=False)
        color_ylabel(ax, rf"$S_{i + 1} = \sum_j G_{{{i + 1},j}}\,x_j$ (1)", i)
        ax = axes[i, 1]
        ax.axhline(0.0, color="0.2", linewidth=0.8)
        ax.plot(t, error_deg[:, i], color=JOINT_COLORS[i], linewidth=1.0, gid=f"error-{i}")
        color_ylabel(ax, rf"$x_{i + 1} = \theta_{i + 1} - \theta_{i + 1}^*$ (deg)", i)
    # {\sum}_j sets the j beside the Σ, not under it: a title one line high.
    set_panel_title(axes[0, 0], r"switching surfaces $S_l = {\sum}_j G_{l,j}\,x_j$ (normalized, 1)")
    set_panel_title(axes[0, 1], "tracking errors")
    set_title(fig, "Switching surfaces and tracking errors", run)
    entries = time_legend_entries(
        run, actual_label="value (joint colour; a dense $S_l$ as its min–max band)", desired=False
    )
    figure_legend(fig, legend_handles(entries))
    return fig


#: Window of the boundary-layer occupancy's running fraction, s.
OCCUPANCY_WINDOW = 0.1


def lemma3_figure(run):
    """Lemma 3 along the run (E18): each surface's margin G_l,u − |F_l|/g_l, positive where the
    condition holds, and the fraction of the time Γ_l spends inside its boundary layer.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    References
    ----------
    Tu & Lee (2004), Lemma 3 (Eq. 20); docs/paper-notes.md E18.
    """
    fig, axes = _time_panels(run, 3, 2, width=12.0)
    data = run.stability
    if not data:
        for ax in axes.ravel():
            ax.text(0.5, 0.5, "no Lemma 3 series in this file", transform=ax.transAxes, ha="center", va="center")
        set_title(fig, "Lemma 3 and the boundary layer", run)
        return fig
    t = run.time
    margin = data["margin"]
    inside = data["in_boundary_layer"].astype(float)
    for l in range(3):
        ax = axes[l, 0]
        ax.axhline(0.0, color="#B00020", linestyle="--", linewidth=0.9)
        # Where g_l <= 0 no gain satisfies the lemma: the margin is -inf, drawn at the axis bottom.
        finite = np.where(np.isfinite(margin[:, l]), margin[:, l], np.nan)
        _plot_band(ax, t, finite, JOINT_COLORS[l], f"margin-{l}", mean=False)
        holds = float(np.mean(margin[:, l] > 0)) if t.size else float("nan")
        ax.text(0.01, 0.04, f"holds {holds:.0%} of the samples", transform=ax.transAxes, fontsize=8, color="0.25")
        color_ylabel(ax, rf"$G_{{{l + 1},u}} - |F_{l + 1}|/g_l$ (N·m)", l)
        ax = axes[l, 1]
        ax.plot(t, running_mean(t, inside[:, l], OCCUPANCY_WINDOW), color=JOINT_COLORS[l], gid=f"inside-{l}")
        ax.set_ylim(-0.05, 1.05)
        color_ylabel(ax, rf"$\Gamma_{l + 1}$ inside (fraction)", l)
    set_panel_title(axes[0, 0], r"Lemma 3 margin: holds where positive (Eq. 20)")
    set_panel_title(
        axes[0, 1],
        f"time inside the boundary layer ($|u_l| < G_{{l,u}}$), {OCCUPANCY_WINDOW * 1000:g} ms running mean",
    )
    set_title(fig, "Lemma 3 and the boundary layer", run)
    entries = [("margin 0: the condition's edge", "line", {"color": "#B00020", "linestyle": "--", "linewidth": 0.9})]
    entries += time_legend_entries(run, actual_label="value (joint colour)", desired=False)
    figure_legend(fig, legend_handles(entries))
    return fig


def scheduled_step(run, start_time: float) -> tuple[float, float]:
    """θm (deg) and T_m (s) of the schedule segment in force at ``start_time`` (files without
    the steps' ``segment`` column: each step keeps the segment it starts in).

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    start_time : float
        When the step starts, s.

    Returns
    -------
    theta_m_deg, period : float
        θm in deg, T_m in s.
    """
    theta_m_deg, period = run.schedule[0][2], run.schedule[0][3]
    for start, _stop, theta, t_m in run.schedule:
        if start <= start_time + 1e-12:
            theta_m_deg, period = theta, t_m
    return theta_m_deg, period


def scheduled_steps(run) -> tuple[np.ndarray, np.ndarray]:
    """θm (deg) and T_m (s) each step ran under, shape (steps, 2), and which steps were transition steps.

    A row's ``segment`` and ``transition`` describe the step that starts at its touchdown, so
    step k ran under row k − 1's (segment 0 for the first); a transition step aims at its
    segment's gait (E17). Files without those columns: :func:`scheduled_step` at each step's start.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    nominal : ndarray, shape (steps, 2)
        θm (deg) and T_m (s) per step.
    transition : ndarray of bool, shape (steps,)
        Which steps were transition steps.

    References
    ----------
    docs/paper-notes.md E17.
    """
    steps = run.steps
    n = steps["time"].size
    if "segment" in steps:
        segment = np.concatenate([[0], np.asarray(steps["segment"])[:-1]]).astype(int)[:n]
        transition = np.concatenate([[0], np.asarray(steps["transition"])[:-1]]).astype(bool)[:n]
        nominal = np.array([run.schedule[k][2:4] for k in segment], dtype=float).reshape(-1, 2)
        return nominal, transition
    starts = steps["time"] - steps["duration"]
    return np.array([scheduled_step(run, s) for s in starts], dtype=float).reshape(-1, 2), np.zeros(n, dtype=bool)


#: A transition step's point in the steps figure.
TRANSITION_MARKER = {"marker": "D", "markersize": 8, "markerfacecolor": "none", "markeredgecolor": "#CC79A7"}


#: Time added before the start and after the end of the steps figure, as a fraction of the run.
STEPS_TIME_MARGIN = 0.02


def steps_figure(run):
    """Step length, step duration and hip height at each touchdown, with the scheduled values.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    # Every point is a touchdown already, so no touchdown lines.
    fig, axes = _time_panels(run, 3, width=11.0, height=7.0, touchdowns=False)
    if run.time.size:
        # A touchdown at either end of the run is drawn whole, not cut by the frame.
        margin = STEPS_TIME_MARGIN * float(run.time[-1] - run.time[0])
        axes[0, 0].set_xlim(run.time[0] - margin, run.time[-1] + margin)
    steps = run.steps
    robot = run.experiment.robot
    t = steps["time"]
    nominal, transition = scheduled_steps(run)
    theta_m = np.radians(nominal[:, 0])
    panels = (
        ("length", "step length (m)", (robot.l1 + robot.l3) * np.sin(theta_m)),
        ("duration", "step duration (s)", nominal[:, 1]),
        ("hip_height", "hip height at touchdown (m)", robot.l1 * np.cos(theta_m)),
    )
    for ax, (key, label, planned) in zip(axes[:, 0], panels):
        ax.plot(
            t,
            planned,
            linestyle="none",
            marker="s",
            markersize=7,
            markerfacecolor="none",
            markeredgecolor="0.45",
            gid=f"scheduled-{key}",
        )
        ax.plot(t, steps[key], color="black", marker="o", markersize=4.5, linewidth=1.0, gid=f"step-{key}")
        if transition.any():
            ax.plot(
                t[transition], steps[key][transition], linestyle="none", **TRANSITION_MARKER, gid=f"transition-{key}"
            )
        ax.set_ylabel(label)
        if not t.size:
            ax.text(0.5, 0.5, "no touchdown in this run", transform=ax.transAxes, ha="center", va="center", color="0.4")
        else:
            # Leave room so that equal values do not sit on the frame.
            both = np.concatenate([planned, steps[key]])
            span = max(float(np.ptp(both)), 0.05 * float(np.max(np.abs(both))), 1e-3)
            ax.set_ylim(float(np.min(both)) - 0.15 * span, float(np.max(both)) + 0.15 * span)
    axes[-1, 0].set_xlabel("touchdown time $t$ (s)")
    set_title(fig, "Steps", run)
    entries = [
        ("actual, per touchdown", "line", {"color": "black", "marker": "o", "markersize": 4.5}),
        (
            r"scheduled: $(\ell_1 + \ell_3)\sin\theta_m$, $T_m$, $\ell_1\cos\theta_m$",
            "line",
            {"linestyle": "none", "marker": "s", "markerfacecolor": "none", "markeredgecolor": "0.45"},
        ),
    ]
    if transition.any():
        entries.append(("transition step (E17)", "line", {"linestyle": "none", **TRANSITION_MARKER}))
    entries += schedule_legend_entries(run)
    figure_legend(fig, legend_handles(entries))
    return fig
