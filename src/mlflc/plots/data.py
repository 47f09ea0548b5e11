"""Reading a run file into memory for plotting.

:func:`load_run` reads every series of a ``result.h5`` (layout in :mod:`mlflc.results`)
and its resolved experiment, so that the figure functions never touch HDF5 and a damaged
file fails once, here, with a :class:`mlflc.results.ResultFileError` the user can read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..metrics import BY_NAME as METRICS_BY_NAME
from ..results import (
    COORDINATES,
    DESIGN,
    SERIES,
    STABILITY,
    STEPS,
    ResultFileError,
    file_kind,
    open_result,
    read_metrics,
    result_path,
)
from ..status import RunStatus
from ..sweep import KIND as SWEEP_KIND

#: Statuses a finished run file can hold (a sweep row's pending, error and invalid cannot).
RUN_STATUSES = tuple(s.label for s in (RunStatus.COMPLETED, RunStatus.FELL, RunStatus.DIVERGED))
#: Steps columns every figure reads; ``state_after`` is optional (older files lack it).
REQUIRED_STEPS = ("time", "duration", "length", "stance_angle", "hip_height")
#: Metrics the figures and tables cannot do without.
REQUIRED_METRICS = ("performance_index",)


@dataclass(frozen=True)
class RunData:
    """One run, as stored in its ``result.h5``.

    Attributes
    ----------
    source : Path
        The ``result.h5`` read.
    status : str
        ``completed``, ``fell`` or ``diverged``.
    experiment : mlflc.config.Experiment
        The resolved experiment (root attribute ``config_yaml``).
    config_yaml : str
        Its YAML text, as stored.
    series : dict of str to ndarray
        ``time`` (n,) s and every series of :data:`mlflc.results.SERIES`: ``q``,
        ``q_ref`` (n, 3) rad in the current support frame, ``qd``, ``qd_ref`` rad/s,
        ``torque`` N·m, ``surface`` 1, ``stance_foot``, ``hip``, ``torso_com``,
        ``swing_foot`` (n, 2) m in the world frame.
    steps : dict of str to ndarray
        One row per touchdown: ``time`` s, ``duration`` s, ``length`` m, ``stance_angle``
        rad, ``hip_height`` m.
    design : dict of str to ndarray
        ``poles_re``, ``poles_im`` (NaN when the run gave scaling factors), ``char_poly``,
        ``scaling_factors`` (3, 6), ``gains`` (3,) N·m.
    metrics : dict
        Metric name to value, as in :mod:`mlflc.metrics`.
    stability : dict of str to ndarray
        Lemma 3 at the stored samples (:data:`mlflc.results.STABILITY`: ``g_lower``, ``drift``,
        ``needed_gain``, ``margin``, ``in_boundary_layer``); empty for files written before
        the ``/stability`` group existed.
    """

    source: Path
    status: str
    experiment: object
    config_yaml: str
    series: dict
    steps: dict
    design: dict
    metrics: dict
    stability: dict = field(default_factory=dict)

    @property
    def run_dir(self) -> Path:
        return self.source.parent

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def label(self) -> str:
        """Short name for legends: the run directory's name (unique per run)."""
        return self.run_dir.name

    @property
    def time(self) -> np.ndarray:
        return self.series["time"]

    @property
    def poles(self) -> np.ndarray | None:
        """The five switching-surface poles (complex), or None for explicit scaling factors."""
        poles = self.design["poles_re"] + 1j * self.design["poles_im"]
        return None if np.isnan(poles).any() else poles

    @property
    def schedule(self) -> list[tuple[float, float, float, float]]:
        """Gait-speed segments as (start s, end s, θm deg, T_m s), the last ending at the run's end."""
        segments = self.experiment.gait.schedule
        end_time = float(self.time[-1]) if self.time.size else 0.0
        out = []
        for k, seg in enumerate(segments):
            stop = segments[k + 1].start if k + 1 < len(segments) else max(end_time, seg.start)
            if seg.start <= end_time:
                out.append((seg.start, min(stop, end_time), seg.theta_m_deg, seg.T_m))
        return out


def is_sweep_file(path) -> bool:
    """Whether ``path`` is an HDF5 file whose root attribute ``kind`` is ``mlflc-sweep``."""
    return file_kind(path) == SWEEP_KIND


def _read(f, name: str) -> np.ndarray:
    """A dataset as a float array, or a KeyError naming it (so the message says which one)."""
    if name not in f:
        raise KeyError(f"no /{name}")
    return np.asarray(f[name][()], dtype=float)


def _shape_text(dims, sizes: dict) -> str:
    return "(" + ", ".join(f"{d}={sizes[d]}" if d in sizes else d for d in dims) + ")"


def layout_problems(status: str, series: dict, steps: dict, design: dict, metrics: dict) -> list[str]:
    """Everything in a run file's contents that does not match the layout of :mod:`mlflc.results`.

    Checked before any figure is drawn, so that a damaged file is refused as a whole
    instead of failing half-way through the figures. Shapes come from the dimensions of
    :data:`~mlflc.results.SERIES`, :data:`~mlflc.results.STEPS` and
    :data:`~mlflc.results.DESIGN` with the sizes of :data:`~mlflc.results.COORDINATES`.

    Returns
    -------
    list of str
        One phrase per problem, naming the dataset; empty for a sound file.
    """
    problems = []
    if status not in RUN_STATUSES:
        problems.append(f"status {status!r} is none of {', '.join(RUN_STATUSES)}")
    sizes = {name: len(values) for name, values in COORDINATES.items()}
    sizes["time"] = series["time"].shape[0] if series["time"].ndim == 1 else -1
    sizes["step"] = steps["time"].shape[0] if steps.get("time", np.zeros((0, 0))).ndim == 1 else -1
    expected = {"time": ("time",)}
    expected |= {name: dims for name, (dims, _units, _long) in SERIES.items()}
    groups = [("", series, expected)]
    groups.append(("steps/", steps, {name: ("step", *STEPS[name][0]) for name in STEPS}))
    groups.append(("design/", design, {name: DESIGN[name][0] for name in DESIGN}))
    for prefix, data, shapes in groups:
        for name, dims in shapes.items():
            if name not in data:
                if not (prefix == "steps/" and name not in REQUIRED_STEPS):
                    problems.append(f"no /{prefix}{name}")
                continue
            want = tuple(sizes.get(d, -1) for d in dims)
            if data[name].shape != want:
                problems.append(f"/{prefix}{name} has shape {data[name].shape}, expected {_shape_text(dims, sizes)}")
    for name in REQUIRED_METRICS:
        if name not in metrics:
            problems.append(f"no /metrics/{name}")
    for name, value in metrics.items():
        metric = METRICS_BY_NAME[name]
        want = (len(COORDINATES[metric.shape]),) if metric.is_vector else ()
        if np.shape(value) != want:
            problems.append(f"/metrics/{name} has shape {np.shape(value)}, expected {want or 'a scalar'}")
    return problems


def load_run(path) -> RunData:
    """Read a run directory or ``result.h5`` completely.

    Parameters
    ----------
    path : str or Path
        A run directory or its ``result.h5``.

    Returns
    -------
    RunData

    Raises
    ------
    mlflc.results.ResultFileError
        Missing, partial, damaged or not a run file (every dataset the figures read is
        checked against the layout first, :func:`layout_problems`); the message names the
        file and the dataset.
    """
    import yaml

    from ..config import ConfigError, experiment_from_data

    file = result_path(path)
    f = open_result(path)
    try:
        with f:
            status = str(f.attrs["status"])
            config_yaml = str(f.attrs["config_yaml"])
            series = {"time": _read(f, "time")}
            for name in SERIES:
                series[name] = _read(f, name)
            steps = {name: _read(f, f"steps/{name}") for name in STEPS if name in f["steps"]}
            design = {name: _read(f, f"design/{name}") for name in DESIGN}
            metrics = read_metrics(f["metrics"])
            group = f.get("stability")
            stability = {name: _read(f, f"stability/{name}") for name in STABILITY if name in group} if group else {}
    except (KeyError, OSError, ValueError, TypeError) as exc:
        # A file cut short can open yet fail on reading a dataset.
        detail = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        raise ResultFileError(f"{file}: damaged or incomplete run file ({detail})") from None
    problems = layout_problems(status, series, steps, design, metrics)
    if problems:
        raise ResultFileError(f"{file}: damaged run file ({'; '.join(problems)})")
    try:
        experiment = experiment_from_data(yaml.safe_load(config_yaml), str(file), file.parent.name)
    except (ConfigError, yaml.YAMLError) as exc:
        raise ResultFileError(f"{file}: its stored experiment cannot be read ({exc})") from None
    return RunData(
        source=file,
        status=status,
        experiment=experiment,
        config_yaml=config_yaml,
        series=series,
        steps=steps,
        design=design,
        metrics=metrics,
        stability=stability,
    )
