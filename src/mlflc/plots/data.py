"""Reading a run file into memory for plotting.

:func:`load_run` reads every series of a ``result.h5`` (layout in :mod:`mlflc.results`)
and its resolved experiment, so that the figure functions never touch HDF5 and a damaged
file fails once, here, with a :class:`mlflc.results.ResultFileError` the user can read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..results import ResultFileError, open_result, result_path
from ..runfile import GAIN_TERMS, checked, read_header, read_series
from ..status import RunStatus
from ..storage import file_kind
from ..sweep import KIND as SWEEP_KIND

if TYPE_CHECKING:
    from ..config import Experiment

#: Metrics the figures and tables cannot do without.
REQUIRED_METRICS = ("performance_index",)
#: A diverged run is drawn up to its last sample whose every stored value is finite and within
#: this magnitude: past it the state is on its way to overflow, and neither an axis nor what the
#: figures derive from it (energies, positions) can be drawn.
DRAWABLE_LIMIT = 1e6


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
        ``time`` (n,) s and every series of :data:`mlflc.schema.SERIES`: ``q``,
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
        Lemma 3 at the stored samples (:data:`mlflc.schema.STABILITY`: ``g_lower``, ``drift``,
        ``needed_gain``, ``margin``, ``in_boundary_layer``); empty for files written before
        the ``/stability`` group existed.
    """

    source: Path
    status: str
    experiment: Experiment
    config_yaml: str
    series: dict
    steps: dict
    design: dict
    metrics: dict
    stability: dict = field(default_factory=dict)

    @property
    def run_dir(self) -> Path:
        """The run directory: the folder of ``source``."""
        return self.source.parent

    @property
    def name(self) -> str:
        """The experiment's name."""
        return self.experiment.name

    @property
    def label(self) -> str:
        """Short name for legends: the run directory's name (unique per run; a ``latest-`` link's target's)."""
        return self.run_dir.resolve().name

    @property
    def time(self) -> np.ndarray:
        """Time of each stored sample, s (``series["time"]``)."""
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
    """Whether ``path`` is an HDF5 file whose root attribute ``kind`` is ``mlflc-sweep``.

    Parameters
    ----------
    path : str or Path
        Any path; a directory or a file that is not HDF5 is not a sweep file.
    """
    return file_kind(path) == SWEEP_KIND


def drawable_rows(series: dict, stability: dict) -> int:
    """How many leading samples of a run can be drawn: all values finite and within :data:`DRAWABLE_LIMIT`.

    Parameters
    ----------
    series, stability : dict of str to ndarray
        A run's stored series and Lemma 3 series, samples along the first axis. The Lemma 3
        gain terms are left out: an unbounded needed gain is a value of its own, drawn as such.

    Returns
    -------
    int
        At least 1 (the start).

    Examples
    --------
    >>> drawable_rows({"q": np.array([[0.1], [2e7], [0.2]])}, {})
    1
    """
    arrays = [*series.values(), *(v for name, v in stability.items() if name not in GAIN_TERMS)]
    rows = min(len(values) for values in arrays)
    for values in arrays:
        flat = np.asarray(values, dtype=float).reshape(len(values), -1)[:rows]
        bad = ~(np.abs(flat) <= DRAWABLE_LIMIT).all(axis=1)
        if bad.any():
            rows = int(np.argmax(bad))
    return max(rows, 1)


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
        checked against the layout first, :mod:`mlflc.runfile`); the message names the
        file and the dataset.
    """
    file = result_path(path)
    try:
        with open_result(path) as f:
            run = checked(f, file)
            header = read_header(run)
            missing = [name for name in REQUIRED_METRICS if name not in header.metrics]
            if missing:
                run.fail(f"no /metrics/{missing[0]}")
            series, steps, design, stability = read_series(run, header.status)
    except (OSError, RuntimeError) as exc:  # HDF5 cannot read a damaged block
        raise ResultFileError(f"{file}: damaged or incomplete run file ({exc})") from None
    if header.status == RunStatus.DIVERGED.label:
        rows = drawable_rows(series, stability)
        series = {name: values[:rows] for name, values in series.items()}
        stability = {name: values[:rows] for name, values in stability.items()}
    return RunData(
        source=file,
        status=header.status,
        experiment=header.experiment,
        config_yaml=header.config_yaml,
        series=series,
        steps=steps,
        design=design,
        metrics=header.metrics,
        stability=stability,
    )
