"""Reading a sweep file: a metric's column, the best designs, and one design rebuilt as an experiment."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..config import Experiment
from ..design import format_poles
from ..metrics import RANKING_METRIC, parse_metric_key, select
from ..status import LINKS, MOTORS, RunStatus
from .spec import SweepError, plan_from_data
from .store import open_sweep


def text(value) -> str:
    """An HDF5 string value as str."""
    return value.decode() if isinstance(value, bytes) else str(value)


def metric_column(f, metric: str, source) -> tuple[np.ndarray, str, bool, str]:
    """``(values, label, lower_is_better, units)`` of a metric in an open sweep file.

    ``metric`` is a scalar metric, ``NAME[i]`` for one joint of a vector metric, or a vector
    metric's ``NAME`` for its worst joint (:func:`mlflc.metrics.select`).
    """
    try:
        known, index = parse_metric_key(metric)
    except ValueError as exc:
        raise SweepError(f"{source}: {exc}") from None
    values = select(f[known.name][:], known, index)
    if not known.is_vector:
        label = known.name
    elif index is None:
        label = f"{known.name} (worst joint)"
    else:
        labels = MOTORS if known.shape == "motor" else LINKS
        label = f"{known.name}[{index}] ({labels[index]})"
    return values, label, known.better != "higher", known.unit


def poles_text(re_parts, im_parts) -> str:
    """A design's poles as short text (conjugate pairs folded), "" when it has none."""
    if not np.all(np.isfinite(re_parts)):
        return ""
    return format_poles([complex(r, i) for r, i in zip(re_parts, im_parts)], digits=4)


def ranked_rows(values: np.ndarray, walked: np.ndarray, lower: bool) -> np.ndarray:
    """Row order of a ranking: the walks by value, best first, then every other row in file order.

    ``walked`` marks the rows that walked with a finite value; nothing that fell or failed is
    ranked among them, whatever its value.
    """
    good = np.flatnonzero(walked)
    good = good[np.argsort(values[good] if lower else -values[good], kind="stable")]
    return np.concatenate([good, np.flatnonzero(~walked)]).astype(int)


def top_designs(path, k: int, by: str = RANKING_METRIC) -> list[dict]:
    """The best ``k`` designs that walked, by a metric (see :func:`metric_column`); designs that
    fell, diverged or failed are never ranked, whatever their value.

    Returns
    -------
    list of dict
        ``rank``, ``row``, ``name``, ``status``, ``value`` (of ``by``), ``axes`` (key → value)
        and ``poles`` (text), best first.
    """
    with open_sweep(path) as f:
        values, label, lower, _ = metric_column(f, by, path)
        status = f["status"][:]
        walked = (status == RunStatus.COMPLETED) & np.isfinite(values)
        order = ranked_rows(values, walked, lower)[: min(k, int(walked.sum()))]
        axes = json.loads(f.attrs["axes"])
        columns = {key: f[key][:] for key in axes}
        names = f["name"][:]
        poles_re, poles_im = f["poles_re"][:], f["poles_im"][:]
        return [
            {
                "rank": rank,
                "row": int(row),
                "name": text(names[row]),
                "status": RunStatus(int(status[row])).label,
                "value": float(values[row]),
                "metric": label,
                "axes": {
                    key: (text(columns[key][row]) if columns[key].dtype.kind in "OS" else float(columns[key][row]))
                    for key in axes
                },
                "poles": poles_text(poles_re[row], poles_im[row]),
            }
            for rank, row in enumerate(order, start=1)
        ]


def experiment_from_row(path, row: int) -> Experiment:
    """The full experiment of one design of a sweep file, to re-run it with its time series.

    The design is rebuilt from the file alone (its stored spec, with the base inline, and the
    row's stored values), so it needs neither the spec nor the base file.

    Parameters
    ----------
    path : str or Path
        A sweep file (``.h5``, or a ``.partial`` one).
    row : int
        0-based row (the ``design`` coordinate).

    Returns
    -------
    mlflc.config.Experiment
        Named ``<sweep>-row<I>`` (or the named design's name).

    Raises
    ------
    ConfigError
        Not a sweep file, no such row, or the row's settings do not validate.
    """
    path = Path(path)
    with open_sweep(path) as f:
        n = int(f["design"].shape[0])
        if isinstance(row, bool) or not isinstance(row, (int, np.integer)) or not 0 <= row < n:
            raise SweepError(f"{path}: row {row} does not exist (the sweep has rows 0-{n - 1})")
        spec = yaml.safe_load(f.attrs["spec_yaml"])
        stored_base = f.attrs["base_config_sha256"]
        values = {key: f[key][row] for key in json.loads(f.attrs["axes"])}
    plan = plan_from_data(spec, str(path), None, spec["name"])
    if plan.base.sha256() != stored_base:
        raise SweepError(
            f"{path}: the sweep's base experiment resolves differently in mlflc {__version__}; "
            "its designs cannot be rebuilt exactly"
        )
    row = int(row)
    if row < len(plan.named):
        return plan.experiment(row)
    return plan.experiment(
        row, [(a.key, a.python(text(values[a.key]) if a.text else values[a.key])) for a in plan.axes]
    )
