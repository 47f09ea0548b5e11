"""The walking biped in the world frame: the ``stick`` diagram and the ``animate`` movie.

Links are drawn from the stored world positions (``/stance_foot``, ``/hip``, ``/torso_com``,
``/swing_foot``, m): the stance leg foot → hip in the θ1 colour, the torso hip → centre of
mass (the 49 kg point) in the θ2 colour and the swing leg hip → foot, dashed, in the θ3
colour. Because the series are in the current support frame, "stance" is always the leg
on the ground, whichever of the two physical legs that is.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..storage import atomic_write
from .style import JOINT_COLORS, figure_legend, legend_handles, new_figure, set_title

STANCE_STYLE = {"color": JOINT_COLORS[0], "linewidth": 1.3}
TORSO_STYLE = {"color": JOINT_COLORS[1], "linewidth": 1.6}
SWING_STYLE = {"color": JOINT_COLORS[2], "linewidth": 1.0, "linestyle": (0, (4, 2))}
HIP_PATH_STYLE = {"color": "0.35", "linewidth": 0.8}
FOOTHOLD_STYLE = {"marker": "^", "color": "black", "markersize": 6, "linestyle": "none"}

#: Default time between two drawn stick figures, s.
DEFAULT_STICK_INTERVAL = 0.1
#: Default walking distance per row of the stick diagram, m.
DEFAULT_ROW_LENGTH = 4.0
#: Most figures of one stick diagram: each is drawn as its own lines (a 10 s walk at the default
#: interval has 101).
MAX_STICK_FIGURES = 2000
#: Frames per second of the movie (``animate``).
MOVIE_FPS = 20.0
#: Most frames of one movie: a GIF holds every frame in memory until it is written; 150 s of walk
#: at :data:`MOVIE_FPS`.
MAX_MOVIE_FRAMES = 3000


def _count_over(run, interval: float) -> tuple[float, float]:
    """The duration of ``run``'s walk, s, and how many times ``interval`` s fit in it, plus one."""
    duration = float(run.time[-1] - run.time[0]) if run.time.size else 0.0
    return duration, duration / interval + 1


def check_stick_interval(run, interval: float) -> None:
    """Raise ValueError (a message for the user) when ``interval`` draws more than :data:`MAX_STICK_FIGURES` of ``run``.

    Checked before anything is drawn: the figures' times alone would take duration / interval floats.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    interval : float
        ``--stick-interval``, s.
    """
    duration, figures = _count_over(run, interval)
    if figures > MAX_STICK_FIGURES:
        raise ValueError(
            f"{run.source}: --stick-interval {interval:g} s draws {figures:.3g} stick figures over its "
            f"{duration:g} s walk, more than {MAX_STICK_FIGURES}; give at least "
            f"{duration / (MAX_STICK_FIGURES - 1):.3g} s"
        )


def check_movie_length(run, fps: float = MOVIE_FPS, speed: float = 1.0) -> None:
    """Raise ValueError (a message for the user) when the movie of ``run`` has more than :data:`MAX_MOVIE_FRAMES`.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    fps : float, optional
        Frames per second of the movie.
    speed : float, optional
        Simulated seconds per second of movie.
    """
    duration, frames = _count_over(run, speed / fps)
    if frames > MAX_MOVIE_FRAMES:
        raise ValueError(
            f"{run.source}: --kind animate makes {frames:.3g} frames of its {duration:g} s walk ({fps:g} a second), "
            f"more than {MAX_MOVIE_FRAMES}: animate a shorter run"
        )


def stick_sample_indices(time: np.ndarray, interval: float) -> np.ndarray:
    """Indices of the samples nearest to t0, t0 + interval, t0 + 2 interval, … (at least one).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times, s, increasing.
    interval : float
        Time between drawn figures, s (> 0).

    Returns
    -------
    ndarray of int, increasing and unique
    """
    if interval <= 0:
        raise ValueError("the stick interval must be > 0 s")
    if time.size == 0:
        return np.zeros(0, dtype=int)
    wanted = np.arange(time[0], time[-1] + 0.5 * interval, interval)
    idx = np.clip(np.searchsorted(time, wanted), 0, time.size - 1)
    before = np.clip(idx - 1, 0, time.size - 1)
    nearer_before = np.abs(time[before] - wanted) < np.abs(time[idx] - wanted)
    return np.unique(np.where(nearer_before, before, idx))


def _placements(run, axis: int, moves: np.ndarray) -> np.ndarray:
    """The first stance foot's world coordinate ``axis`` (0: x, 1: y), then one per touchdown by ``moves``."""
    first = run.series["stance_foot"][:, axis]
    if first.size == 0:
        return first
    return first[0] + np.concatenate([[0.0], np.cumsum(moves)])


def footholds(run) -> np.ndarray:
    """World x of every foot placement, m: the initial stance foot, then one per touchdown.

    Touchdown k moves the stance foot by the step length (``/steps/length``), as the kernel does.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    ndarray
        The positions, m (empty for a run without samples).
    """
    return _placements(run, 0, run.steps["length"])


def foothold_heights(run) -> np.ndarray:
    """World y of every foot placement, m, as :func:`footholds` has them: by the step rises (``/steps/rise``).

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`); one written before the ground could be uneven
        has no rises, and walked on level ground.

    Returns
    -------
    ndarray
        The heights, m (empty for a run without samples).
    """
    return _placements(run, 1, run.steps.get("rise", np.zeros(len(run.steps["length"]))))


def ground_profile(run, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The ground the run walked on, as a polyline: the slope, stepping at each touchdown point.

    The ground through foothold k runs at the slope up to foothold k + 1, where it steps to
    that foothold's height: the kernel's ground, flat between touchdown points (E24).

    Parameters
    ----------
    run : mlflc.run.Run
        The run.
    margin : float
        How far the ground reaches before the first foothold and past the last, m.

    Returns
    -------
    x, y : ndarray
        The polyline's vertices, m (world frame).
    """
    holds_x, holds_y = footholds(run), foothold_heights(run)
    slope = math.tan(math.radians(run.experiment.ground.slope_deg))
    if holds_x.size == 0:
        return np.array([-margin, margin]), slope * np.array([-margin, margin])
    ends = np.append(holds_x[1:], holds_x[-1] + margin)
    x = np.concatenate([[holds_x[0] - margin], np.column_stack([holds_x, ends]).ravel()])
    y = np.concatenate(
        [[holds_y[0] - slope * margin], np.column_stack([holds_y, holds_y + slope * (ends - holds_x)]).ravel()]
    )
    return x, y


def _draw_ground(ax, x: np.ndarray, y: np.ndarray, bottom: float) -> None:
    """The ground line and the grey earth below it."""
    ax.fill_between(x, y, bottom, color="0.9", zorder=0, linewidth=0)
    ax.plot(x, y, color="black", linewidth=1.0, zorder=1, gid="ground")


def _segments(a: np.ndarray, b: np.ndarray) -> list[np.ndarray]:
    """The line segments from each point of ``a`` to the point of ``b`` at the same index, each (2, 2)."""
    return list(np.stack([a, b], axis=1))


def stick_rows(run, indices: np.ndarray, row_length: float) -> list[np.ndarray]:
    """Split the drawn samples into rows of equal hip travel, about ``row_length`` metres, in time order.

    The number of rows is the travel over ``row_length`` rounded, so that the last row is
    never a stub of one or two figures.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    indices : ndarray of int
        The samples drawn, in time order.
    row_length : float
        Hip travel per row, m.

    Returns
    -------
    list of ndarray of int
        The samples of each row.
    """
    if indices.size == 0:
        return [indices]
    hip_x = run.series["hip"][indices, 0]
    travel = float(np.max(hip_x) - hip_x[0])
    n_rows = max(1, round(travel / row_length))
    # A hair more than travel / n_rows, so that the farthest figure lands in the last row.
    per_row = travel / n_rows * (1 + 1e-9) + 1e-12
    row = np.floor((hip_x - hip_x[0]) / per_row).astype(int)
    # A row never goes back: a stumble backwards stays in the row where it happened.
    row = np.maximum.accumulate(np.clip(row, 0, n_rows - 1))
    return [indices[row == r] for r in np.unique(row)]


def stick_figure(run, interval: float = DEFAULT_STICK_INTERVAL, row_length: float = DEFAULT_ROW_LENGTH):
    """Stick diagram of the walk (Figs. 8, 10, 12, 14), wrapped into rows of equal scale.

    Parameters
    ----------
    run : mlflc.run.Run
    interval : float
        Time between two drawn figures, s.
    row_length : float
        About this much hip travel per row, m (the rows share the travel equally); every
        row has the same metres per inch.

    Returns
    -------
    matplotlib.figure.Figure
        Per row one axes with equal aspect; the link artists are LineCollections with gids
        ``stance-leg``, ``torso``, ``swing-leg`` whose segments are the world positions.
    """
    from matplotlib.collections import LineCollection

    s = run.series
    indices = stick_sample_indices(run.time, interval)
    rows = stick_rows(run, indices, row_length)
    robot = run.experiment.robot
    points = (
        np.concatenate([s[k][indices] for k in ("stance_foot", "hip", "torso_com", "swing_foot")])
        if indices.size
        else np.zeros((1, 2))
    )
    # Every row spans the same width (the longest row's hip travel plus a leg's reach either side).
    reach = max(robot.l1, robot.l3) * 0.75
    spans = [float(np.ptp(s["hip"][r, 0])) if r.size else 0.0 for r in rows]
    width_m = max([*spans, 0.5]) + 2 * reach
    y_low = min(-0.12, float(points[:, 1].min()) - 0.05)
    y_high = max(float(points[:, 1].max()), robot.l1) + 0.12
    height_m = y_high - y_low
    inch_per_m = min(11.2 / width_m, 3.2)
    axes_w, axes_h = width_m * inch_per_m, height_m * inch_per_m
    # At least 10 in wide, so that the title and the legend fit beside a short walk.
    fig = new_figure(max(axes_w + 0.9, 10.0), len(rows) * (axes_h + 0.45) + 1.5)
    axes = np.atleast_1d(fig.subplots(len(rows), 1, squeeze=False)[:, 0])
    holds, hold_heights = footholds(run), foothold_heights(run)
    ground = ground_profile(run, width_m)
    for ax, idx in zip(axes, rows):
        x0 = float(s["hip"][idx[0], 0]) - reach if idx.size else -reach
        ax.set_xlim(x0, x0 + width_m)
        ax.set_ylim(y_low, y_high)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(False)
        _draw_ground(ax, *ground, y_low)
        ax.plot(s["hip"][:, 0], s["hip"][:, 1], zorder=2, gid="hip-path", **HIP_PATH_STYLE)
        ax.plot(holds, hold_heights, zorder=4, clip_on=True, gid="footholds", **FOOTHOLD_STYLE)
        for x, y, t_down in zip(holds[1:], hold_heights[1:], run.steps["time"]):
            if x0 <= x <= x0 + width_m:
                ax.text(x, 0.5 * (y_low + y), f"{t_down:.2f} s", ha="center", va="center", fontsize=7, color="0.25")
        ax.add_collection(
            LineCollection(_segments(s["stance_foot"][idx], s["hip"][idx]), gid="stance-leg", zorder=3, **STANCE_STYLE)
        )
        ax.add_collection(
            LineCollection(_segments(s["hip"][idx], s["torso_com"][idx]), gid="torso", zorder=3, **TORSO_STYLE)
        )
        ax.add_collection(
            LineCollection(_segments(s["hip"][idx], s["swing_foot"][idx]), gid="swing-leg", zorder=3, **SWING_STYLE)
        )
        ax.plot(s["torso_com"][idx, 0], s["torso_com"][idx, 1], "o", color=JOINT_COLORS[1], markersize=2.5, zorder=3)
        ax.set_ylabel("height $y$ (m)")
        if idx.size:
            ax.set_title(f"$t$ = {run.time[idx[0]]:.2f} – {run.time[idx[-1]]:.2f} s", loc="left", fontsize=9, pad=3)
    axes[-1].set_xlabel("distance along the ground $x$ (m)")
    set_title(fig, "Stick diagram", run)
    entries = [
        (r"stance leg $\theta_1$", "line", STANCE_STYLE),
        (r"torso $\theta_2$ (to its centre of mass)", "line", TORSO_STYLE),
        (r"swing leg $\theta_3$", "line", SWING_STYLE),
        ("hip path", "line", HIP_PATH_STYLE),
        ("foothold (touchdown time below)", "line", FOOTHOLD_STYLE),
    ]
    figure_legend(fig, legend_handles(entries), title=f"one figure every {interval:g} s", title_fontsize=8.5)
    return fig


def animation_frames(time: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Sample indices shown by the movie: one frame per 1/fps s of wall time at ``speed``× real time.

    Parameters
    ----------
    time : ndarray
        The run's sample times, s.
    fps : float
        Frames per second of the movie.
    speed : float
        Simulated seconds per second of movie.

    Returns
    -------
    ndarray of int
        One sample index per frame.
    """
    return stick_sample_indices(time, speed / fps)


def movie_figure(run, speed: float = 1.0, dpi: int = 100, window_m: float = 3.0):
    """The movie's figure and a function that shows one sample in it.

    The view follows the hip: the x axis is the distance from the hip, x − x_hip, the y axis
    the height above the stance foot, and the world (ground, footholds, hip path) moves under
    the biped.

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    speed : float, optional
        Simulated seconds per second of movie.
    dpi : int, optional
        Dots per inch of the frames.
    window_m : float, optional
        Width of the view, m.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Everything but the moving artists, which are animated (left out of a plain draw).
    show : callable
        ``show(k)`` puts the biped, the world and the clock at sample ``k`` and returns the
        moving artists, to be drawn over the figure.
    """
    from matplotlib.patches import Polygon

    s = run.series
    robot = run.experiment.robot
    top = max(robot.l1 + robot.l2, float(np.nanmax(s["torso_com"][:, 1])) if run.time.size else 0.0) + 0.15
    bottom = -0.15
    # The figure is sized to the view, so that equal aspect needs no change of the limits.
    fig = new_figure(0.9 + 2.4 * window_m, 1.0 + 2.4 * (top - bottom))
    fig.set_dpi(dpi)
    ax = fig.subplots()
    ax.set_xlim(-0.5 * window_m, 0.5 * window_m)
    ax.set_ylim(bottom, top)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(False)
    ax.set_xlabel(r"distance from the hip $x - x_\mathrm{hip}$ (m)")
    ax.set_ylabel(r"height above the stance foot $y - y_\mathrm{foot}$ (m)")
    ax.set_title(f"{run.name} ({run.status}) — {speed:g}× real time", fontsize=9.5)
    holds, hold_heights = footholds(run), foothold_heights(run)
    ground_x, ground_y = ground_profile(run, window_m)
    moving = {
        "earth": ax.add_patch(Polygon(np.zeros((3, 2)), color="0.9", zorder=0, linewidth=0)),
        "ground": ax.plot([], [], color="black", linewidth=1.0, zorder=1)[0],
        "footholds": ax.plot([], [], **FOOTHOLD_STYLE)[0],
        "hip_path": ax.plot([], [], **HIP_PATH_STYLE)[0],
        "stance": ax.plot([], [], **(STANCE_STYLE | {"linewidth": 3.0}))[0],
        "torso": ax.plot([], [], **(TORSO_STYLE | {"linewidth": 3.0}))[0],
        "mass": ax.plot([], [], "o", color=JOINT_COLORS[1], markersize=9)[0],
        "swing": ax.plot([], [], **(SWING_STYLE | {"linewidth": 2.4}))[0],
        "clock": ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9),
    }
    for artist in moving.values():
        artist.set_animated(True)

    def show(k: int) -> list:
        foot, hip, com, swing_foot = (s[n][k] for n in ("stance_foot", "hip", "torso_com", "swing_foot"))
        x0, y0 = hip[0], foot[1]
        # The earth reaches well below the view, wherever the ground is relative to the foot.
        depth = float(ground_y.min()) - y0 + bottom - 1.0
        moving["earth"].set_xy(
            np.column_stack([np.r_[ground_x[0], ground_x, ground_x[-1]] - x0, np.r_[depth, ground_y - y0, depth]])
        )
        moving["ground"].set_data(ground_x - x0, ground_y - y0)
        moving["footholds"].set_data(holds - x0, hold_heights - y0)
        moving["hip_path"].set_data(s["hip"][: k + 1, 0] - x0, s["hip"][: k + 1, 1] - y0)
        moving["stance"].set_data([foot[0] - x0, 0.0], [0.0, hip[1] - y0])
        moving["torso"].set_data([0.0, com[0] - x0], [hip[1] - y0, com[1] - y0])
        moving["mass"].set_data([com[0] - x0], [com[1] - y0])
        moving["swing"].set_data([0.0, swing_foot[0] - x0], [hip[1] - y0, swing_foot[1] - y0])
        moving["clock"].set_text(rf"$t$ = {run.time[k]:5.2f} s    hip at $x$ = {x0:5.2f} m")
        return list(moving.values())

    return fig, show


def movie_frames(run, fps: float = MOVIE_FPS, speed: float = 1.0, dpi: int = 100, window_m: float = 3.0):
    """Render the movie's frames: yields (index of the sample shown, RGB ndarray (h, w, 3) uint8).

    The figure is :func:`movie_figure`'s; with fixed axes everything but the moving artists is
    drawn once and restored for each frame (blitting).

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).
    fps : float, optional
        Frames per second of the movie.
    speed : float, optional
        Simulated seconds per second of movie.
    dpi : int, optional
        Dots per inch of the frames.
    window_m : float, optional
        Width of the view, m.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, show = movie_figure(run, speed, dpi, window_m)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    # Lay out once: the frames differ only in their moving artists.
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    for k in animation_frames(run.time, fps, speed):
        moving = show(k)
        canvas.restore_region(background)
        for artist in moving:
            artist.axes.draw_artist(artist)
        yield k, np.asarray(canvas.buffer_rgba())[..., :3].copy()


def animate(run, path: Path, fps: float = MOVIE_FPS, speed: float = 1.0, dpi: int = 100, window_m: float = 3.0) -> Path:
    """Write the walking stick figure as a movie: GIF through Pillow, or MP4 through ffmpeg.

    Parameters
    ----------
    run : mlflc.run.Run
    path : Path
        ``.gif`` or ``.mp4``; written under a temporary name and renamed when complete.
    fps : float
        Frames per second of the movie.
    speed : float
        Simulated seconds per second of movie.
    dpi : int
        Pixels per inch of the frames (2.4 in per metre of the view).
    window_m : float
        Width of the view that follows the hip, m.

    Returns
    -------
    Path
    """
    frames = movie_frames(run, fps, speed, dpi, window_m)
    with atomic_write(path) as tmp:
        if path.suffix == ".mp4":
            _write_mp4(frames, tmp, fps)
        else:
            _write_gif(frames, tmp, fps)
    return path


def _write_gif(frames, path: Path, fps: float) -> None:
    """GIF through Pillow, every frame mapped onto one palette taken from the first frame.

    One shared palette is much faster than Pillow's per-frame median cut and keeps the
    colours from flickering between frames.
    """
    from PIL import Image

    images, palette = [], None
    for _k, rgb in frames:
        frame = Image.fromarray(rgb)
        if palette is None:
            palette = frame.quantize(colors=96, method=Image.Quantize.FASTOCTREE)
        images.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)


def _write_mp4(frames, path: Path, fps: float) -> None:
    """MP4 (H.264, yuv420p) by piping raw RGB frames into the ffmpeg found on the PATH."""
    import shutil
    import subprocess

    executable = shutil.which("ffmpeg")
    if executable is None:
        raise ValueError("--video mp4 needs ffmpeg on the PATH (none found); use --video gif")
    process = None
    try:
        for _k, rgb in frames:
            if process is None:
                height, width = rgb.shape[:2]
                process = subprocess.Popen(
                    [
                        executable,
                        "-loglevel",
                        "error",
                        "-y",
                        "-f",
                        "rawvideo",
                        "-pix_fmt",
                        "rgb24",
                        "-s",
                        f"{width}x{height}",
                        "-r",
                        f"{fps:g}",
                        "-i",
                        "-",
                        # H.264 in yuv420p needs even sides.
                        "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                        "-pix_fmt",
                        "yuv420p",
                        "-f",
                        "mp4",
                        str(path),
                    ],
                    stdin=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                )
            assert process.stdin is not None, "ffmpeg was started with stdin=subprocess.PIPE"
            process.stdin.write(rgb.tobytes())
    finally:
        if process is not None:
            _out, err = process.communicate()
            if process.returncode != 0:
                last = (err.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
                raise RuntimeError(f"ffmpeg failed (exit {process.returncode}): {last}")


def ffmpeg_available() -> bool:
    """Whether ``ffmpeg`` is on the PATH (needed for an mp4 movie).

    Returns
    -------
    bool
        True when it is found.
    """
    import shutil

    return shutil.which("ffmpeg") is not None


def movie_suffix(video: str) -> str:
    """File suffix for ``--video``: ``gif`` always works; ``mp4`` needs ffmpeg on the PATH.

    Parameters
    ----------
    video : str
        ``gif`` or ``mp4``.

    Returns
    -------
    str
        ``.gif`` or ``.mp4``.

    Raises
    ------
    ValueError
        Another format, or mp4 without ffmpeg.
    """
    if video not in ("gif", "mp4"):
        raise ValueError(f"--video must be gif or mp4, got {video!r}")
    if video == "mp4" and not ffmpeg_available():
        raise ValueError("--video mp4 needs ffmpeg on the PATH (none found); use --video gif")
    return "." + video
