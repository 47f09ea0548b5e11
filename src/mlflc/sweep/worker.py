"""What a sweep runs in a worker process: batches of designs.

Workers return plain arrays (one per column of the sweep file); only the client writes files.
The worker processes themselves are :mod:`mlflc.batch`'s.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np

from ..config import ConfigError, experiment_from_data
from ..metrics import METRICS
from ..status import RunStatus
from .spec import apply_assignment


def empty_columns(n: int) -> dict:
    """NaN metric columns (and the bookkeeping ones) for ``n`` designs.

    Parameters
    ----------
    n : int
        Number of designs.

    Returns
    -------
    dict of str to ndarray
        Every metric of :data:`mlflc.metrics.METRICS`, ``t_end`` and the poles NaN, ``rk4_steps``
        zero.
    """
    columns = {m.name: np.full((n, 3) if m.is_vector else n, np.nan) for m in METRICS}
    columns.update(
        t_end=np.full(n, np.nan),
        rk4_steps=np.zeros(n, dtype=np.int64),
        poles_re=np.full((n, 5), np.nan),
        poles_im=np.full((n, 5), np.nan),
    )
    return columns


def run_designs(work: dict, tasks: list) -> dict:
    """Run designs without time series and return their results as arrays.

    Parameters
    ----------
    work : dict
        ``base_data``: the raw base experiment.
    tasks : list of (row, name, assignment)
        The designs, as :meth:`mlflc.sweep.spec.SweepPlan.assignment` gives them.

    Returns
    -------
    dict
        ``rows``, ``status`` (int8 :class:`~mlflc.status.RunStatus` values), ``message``
        (list of str) and ``columns``: one array per column of the sweep file (metrics,
        ``rk4_steps``, ``t_end``, ``poles_re``, ``poles_im``).
    """
    from .. import simulation

    n = len(tasks)
    columns = empty_columns(n)
    status = np.full(n, RunStatus.ERROR, dtype=np.int8)
    messages = [""] * n
    for i, (row, name, assignment) in enumerate(tasks):
        where = f"row {row} ({name})"
        data = copy.deepcopy(work["base_data"])
        data["name"] = name
        try:
            apply_assignment(data, assignment, where)
            experiment = experiment_from_data(data, where, name)
        except ConfigError as exc:
            status[i], messages[i] = RunStatus.INVALID, str(exc)
            continue
        if experiment.controller.poles is not None:
            poles = np.array(experiment.controller.poles, dtype=complex)
            columns["poles_re"][i], columns["poles_im"][i] = poles.real, poles.imag
        try:
            # Diverging designs overflow by nature; their status says so, warnings would only
            # scroll over the progress bar.
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                raw, values = simulation.run_experiment(experiment)
        except Exception as exc:  # a design that raises is a result of the sweep, not its end
            status[i], messages[i] = RunStatus.ERROR, f"{type(exc).__name__}: {exc}"
            continue
        for metric in METRICS:
            columns[metric.name][i] = values[metric.name]
        columns["rk4_steps"][i] = raw["n_integrated"]
        columns["t_end"][i] = raw["t_end"]
        status[i] = RunStatus.from_label(raw["status"])
        messages[i] = raw["reason"]
    return {
        "rows": np.array([t[0] for t in tasks], dtype=np.int64),
        "status": status,
        "message": messages,
        "columns": columns,
    }
