"""Reading a run file, every dataset checked against the layout of :mod:`mlflc.results`.

``mlflc check`` reads a run's status, stored experiment and metrics (:func:`read_summary`);
``mlflc plot`` and the report's figures read its series too (:func:`read_series`). Damage of any
kind (a missing or misshapen dataset, a dtype the writer does not write, NaN or absurd numbers,
an unreadable stored experiment) raises :class:`mlflc.results.ResultFileError` with one line
naming the file and the dataset, before anything is printed or drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .metrics import BY_NAME as METRICS_BY_NAME
from .results import ResultFileError, open_result, result_path
from .schema import COORDINATES, DESIGN, SERIES, STABILITY, STEPS
from .status import RunStatus
from .stored import StoredFile

if TYPE_CHECKING:
    from .config import Experiment

#: Statuses a finished run file can hold (a sweep row's pending, error and invalid cannot).
RUN_STATUSES = tuple(s.label for s in (RunStatus.COMPLETED, RunStatus.FELL, RunStatus.DIVERGED))
#: Steps columns every figure reads; ``state_after`` is optional (older files lack it).
REQUIRED_STEPS = ("time", "duration", "length", "stance_angle", "hip_height")
#: Samples every run stores: its start and its end.
MIN_SAMPLES = 2
#: Lemma 3's terms in units of the gains (any finite number an experiment gives), infinite where
#: g_l <= 0 (no gain satisfies it there, E18).
GAIN_TERMS = ("needed_gain", "margin")
#: Datasets that hold 0 or 1.
FLAGS = {"stability/in_boundary_layer", "steps/transition"}
#: Design entries that are NaN when a run gave scaling factors instead of poles.
POLE_DESIGN = ("poles_re", "poles_im", "char_poly")


@dataclass(frozen=True)
class RunSummary:
    """What a run file says besides its series.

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
    metrics : dict
        Metric name to value, as in :mod:`mlflc.metrics` (those an older mlflc did not write are absent).
    """

    source: Path
    status: str
    experiment: Experiment
    config_yaml: str
    metrics: dict


def checked(f, file) -> StoredFile:
    """The open run file ``f`` as a :class:`~mlflc.stored.StoredFile` that raises :class:`ResultFileError`.

    Parameters
    ----------
    f : h5py.File
        The open run file.
    file : Path
        Its path, for messages.
    """
    return StoredFile(f, file, ResultFileError, "run")


def _shape(dims, sizes: dict) -> tuple:
    return tuple(sizes.get(d, len(COORDINATES.get(d, ())) or None) for d in dims)


def read_metrics(run: StoredFile) -> dict:
    """Every metric of ``/metrics`` (metrics an older mlflc did not write are absent); ``steps`` as int.

    Parameters
    ----------
    run : mlflc.stored.StoredFile
        The open run file.

    Returns
    -------
    dict
        Metric name to value: a float (NaN and infinities allowed), an int, or an ndarray (3,).
    """
    out = {}
    for name, metric in METRICS_BY_NAME.items():
        if not run.has(f"metrics/{name}"):
            continue
        shape = (len(COORDINATES[metric.shape]),) if metric.is_vector else ()
        # NaN and infinity are values of some metrics (a rise time never reached, no gain that works).
        value = run.array(f"metrics/{name}", shape, nan=True, inf=True, bounded=False)
        out[name] = int(value) if name == "steps" else (float(value) if not shape else value)
    return out


def read_header(run: StoredFile) -> RunSummary:
    """The status, stored experiment and metrics of an open run file.

    Parameters
    ----------
    run : mlflc.stored.StoredFile
        The open run file; its folder's name names an experiment stored without one.

    Returns
    -------
    RunSummary
    """
    status = run.text("status", RUN_STATUSES)
    experiment, config_yaml = run.experiment(Path(run.source).parent.name)
    return RunSummary(Path(run.source), status, experiment, config_yaml, read_metrics(run))


def read_summary(path) -> RunSummary:
    """Open a run directory or ``result.h5`` and read its :class:`RunSummary`.

    Parameters
    ----------
    path : str or Path
        A run directory or its ``result.h5``.

    Returns
    -------
    RunSummary

    Raises
    ------
    mlflc.results.ResultFileError
        Missing, partial, damaged or not a run file; the message names the file and the dataset.
    """
    file = result_path(path)
    try:
        with open_result(path) as f:
            return read_header(checked(f, file))
    except (OSError, RuntimeError) as exc:  # HDF5 cannot read a damaged block
        raise ResultFileError(f"{file}: damaged run file ({exc})") from None


def read_series(run: StoredFile, status: str) -> tuple[dict, dict, dict, dict]:
    """``(series, steps, design, stability)`` of an open run file, each a dict of name to array.

    Series are finite (but the last sample of a diverged run, the state that ended it), a completed
    run's within :data:`mlflc.stored.LARGEST_VALUE`; ``/time`` increases. ``steps`` holds the
    columns present of :data:`~mlflc.schema.STEPS` (:data:`REQUIRED_STEPS` at least), ``stability``
    those of :data:`~mlflc.schema.STABILITY` (none for files written before that group existed).

    Parameters
    ----------
    run : mlflc.stored.StoredFile
        The open run file.
    status : str
        Its status (:func:`read_header`): a completed run's values must be bounded, a diverged run's last sample
        is left unchecked.

    Raises
    ------
    mlflc.results.ResultFileError
        A dataset missing, misshapen, of another dtype or with values the writer does not write.
    """
    # A walk that completes stays physical; one that falls or diverges may start or end anywhere the
    # experiment allows (any finite offset), and the state a divergence ends on is not finite.
    bounded = status == RunStatus.COMPLETED.label
    diverged = status == RunStatus.DIVERGED.label
    time = run.array("time", (None,))
    if time.size < MIN_SAMPLES:
        run.fail(f"/time has {time.size} samples; a run stores at least its start and its end")
    if not (np.diff(time) > 0).all():
        run.fail("/time does not increase")
    sizes = {"time": time.size}
    series = {"time": time}
    for name in SERIES:
        series[name] = run.array(name, _shape(SERIES[name].dims, sizes), bounded=bounded, unchecked_last_row=diverged)
    stability = {}
    for name in STABILITY:
        path = f"stability/{name}"
        if run.has(path):
            stability[name] = run.array(
                path,
                _shape(STABILITY[name].dims, sizes),
                nan=diverged,  # computed from states on their way to overflow
                inf=diverged or name in GAIN_TERMS,
                bounded=bounded and name not in GAIN_TERMS,
                codes=(0, 1) if path in FLAGS else None,
                unchecked_last_row=diverged,
            )
    step_rows = run.array("steps/time", (None,)).size
    steps = {}
    for name in STEPS:
        path = f"steps/{name}"
        if name in REQUIRED_STEPS or run.has(path):
            steps[name] = run.array(
                path, (step_rows, *_shape(STEPS[name].dims[1:], sizes)), codes=(0, 1) if path in FLAGS else None
            )
    design = {
        # Gains are the experiment's, which may be any finite number.
        name: run.array(f"design/{name}", _shape(DESIGN[name].dims, sizes), nan=name in POLE_DESIGN, bounded=False)
        for name in DESIGN
    }
    return series, steps, design, stability
