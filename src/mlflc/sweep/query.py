"""Reading a sweep file: a metric's column, the best designs, and one design rebuilt as an experiment."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..config import Experiment
from ..design import format_poles
from ..metrics import METRICS, RANKING_METRIC, parse_metric_key, select
from ..status import LINKS, MOTORS, RunStatus
from ..stored import StoredFile
from .spec import SweepError, plan_from_data
from .store import STATUS_CODES, open_sweep


def text(value) -> str:
    """An HDF5 string value as str.

    Parameters
    ----------
    value : bytes or str
        A value read from HDF5.

    Returns
    -------
    str
        Decoded as UTF-8 if bytes.
    """
    return value.decode() if isinstance(value, bytes) else str(value)


@dataclass(frozen=True)
class SweepColumns:
    """Every column of a sweep file, read and checked (:func:`read_columns`).

    Attributes
    ----------
    rows : int
        The number of designs.
    axes : list of str
        The swept keys, in the spec's order (root attribute ``axes``).
    columns : dict of str to ndarray
        ``name`` and ``message`` (str), ``status`` (codes of :class:`mlflc.status.RunStatus`),
        ``poles_re``, ``poles_im`` (rows, 5), every metric (rows,) or (rows, 3), ``rk4_steps``,
        ``t_end``, and each axis (numbers, or text as str).
    """

    rows: int
    axes: list
    columns: dict


def _axis_column(sweep: StoredFile, key: str, n: int) -> np.ndarray:
    stored_as_text = getattr(sweep.f.get(key), "dtype", np.dtype(float)).kind in "OSU"
    return sweep.array(key, (n,), "text" if stored_as_text else "number", nan=True)


def read_columns(f, path) -> SweepColumns:
    """Read every column of an open sweep file (from :func:`mlflc.sweep.open_sweep`), each checked
    against the layout of :mod:`mlflc.sweep.store`.

    Parameters
    ----------
    f : h5py.File
        The open sweep file.
    path : str or pathlib.Path
        Its path, for the messages.

    Returns
    -------
    SweepColumns
        The columns.

    Raises
    ------
    SweepError
        A missing or misshapen column, a dtype the writer does not write, a status that is not
        one of the legend's codes, or a root attribute ``axes`` that is not a JSON list of the
        axes' dataset names; the message names the file and the dataset.
    """
    sweep = StoredFile(f, path, SweepError, "sweep")
    n = int(sweep.array("design", (None,), "integer").size)
    axes = sweep.json("axes")
    if not isinstance(axes, list) or not all(isinstance(key, str) for key in axes):
        sweep.fail("root attribute 'axes' is not a JSON list of dataset names")
    columns = {
        "name": sweep.array("name", (n,), "text"),
        "message": sweep.array("message", (n,), "text"),
        "status": sweep.array("status", (n,), "integer", codes=STATUS_CODES),
        "rk4_steps": sweep.array("rk4_steps", (n,), "integer"),
        "t_end": sweep.array("t_end", (n,), nan=True),
    }
    for name in ("poles_re", "poles_im"):
        columns[name] = sweep.array(name, (n, 5), nan=True)
    for metric in METRICS:
        # NaN where a row has no result; a design that diverged may have any value.
        shape = (n, 3) if metric.is_vector else (n,)
        columns[metric.name] = sweep.array(metric.name, shape, nan=True, inf=True, bounded=False)
    columns |= {key: _axis_column(sweep, key, n) for key in axes}
    return SweepColumns(n, axes, columns)


def metric_column(sweep: SweepColumns, metric: str, source) -> tuple[np.ndarray, str, bool, str]:
    """``(values, label, lower_is_better, units)`` of a metric of a sweep file's columns.

    ``metric`` is a scalar metric, ``NAME[i]`` for one joint of a vector metric, or a vector
    metric's ``NAME`` for its worst joint (:func:`mlflc.metrics.select`). Values are NaN where
    a row has none (pending, failed).

    Parameters
    ----------
    sweep : SweepColumns
        The sweep file's columns.
    metric : str
        The metric, as above.
    source : str or pathlib.Path
        The sweep file, for the message.

    Returns
    -------
    values : ndarray, shape (rows,)
        The metric per design.
    label : str
        The metric's name, with the joint or motor of a component, or ``(worst joint)``.
    lower_is_better : bool
        Whether lower values rank better.
    units : str
        The metric's unit.

    Raises
    ------
    SweepError
        For an unknown metric or component.
    """
    try:
        known, index = parse_metric_key(metric)
    except ValueError as exc:
        raise SweepError(f"{source}: {exc}") from None
    values = select(sweep.columns[known.name], known, index)
    if not known.is_vector:
        label = known.name
    elif index is None:
        label = f"{known.name} (worst joint)"
    else:
        labels = MOTORS if known.shape == "motor" else LINKS
        label = f"{known.name}[{index}] ({labels[index]})"
    return values, label, known.better != "higher", known.unit


def poles_text(re_parts, im_parts) -> str:
    """A design's poles as short text (conjugate pairs folded), "" when it has none.

    Parameters
    ----------
    re_parts : array_like, shape (5,)
        Real parts of the design's poles (NaN when it has none).
    im_parts : array_like, shape (5,)
        Their imaginary parts.

    Returns
    -------
    str
        As :func:`mlflc.design.format_poles` writes them, 4 significant digits.
    """
    if not np.all(np.isfinite(re_parts)):
        return ""
    return format_poles([complex(r, i) for r, i in zip(re_parts, im_parts)], digits=4)


def ranked_rows(values: np.ndarray, walked: np.ndarray, lower: bool) -> np.ndarray:
    """Row order of a ranking: the walks by value, best first, then every other row in file order.

    ``walked`` marks the rows that walked with a finite value; nothing that fell or failed is
    ranked among them, whatever its value.

    Parameters
    ----------
    values : ndarray, shape (rows,)
        The ranking metric per row.
    walked : ndarray of bool, shape (rows,)
        As above.
    lower : bool
        Whether lower values rank better.

    Returns
    -------
    ndarray of int
        Every row once, the ranked walks first (ties in file order).

    References
    ----------
    docs/paper-notes.md E13 (a fall is never ranked among the walks).
    """
    good = np.flatnonzero(walked)
    good = good[np.argsort(values[good] if lower else -values[good], kind="stable")]
    return np.concatenate([good, np.flatnonzero(~walked)]).astype(int)


def top_designs(path, k: int, by: str = RANKING_METRIC) -> list[dict]:
    """The best ``k`` designs that walked, by a metric (see :func:`metric_column`); designs that
    fell, diverged or failed are never ranked, whatever their value.

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file.
    k : int
        How many designs at most.
    by : str, optional
        The ranking metric (:data:`mlflc.metrics.RANKING_METRIC` by default).

    Returns
    -------
    list of dict
        ``rank``, ``row``, ``name``, ``status``, ``value`` (of ``by``), ``axes`` (key → value)
        and ``poles`` (text), best first.
    """
    with open_sweep(path) as f:
        sweep = read_columns(f, path)
    values, label, lower, _ = metric_column(sweep, by, path)
    columns = sweep.columns
    status = columns["status"]
    walked = (status == RunStatus.COMPLETED) & np.isfinite(values)
    order = ranked_rows(values, walked, lower)[: min(k, int(walked.sum()))]
    return [
        {
            "rank": rank,
            "row": int(row),
            "name": columns["name"][row],
            "status": RunStatus(int(status[row])).label,
            "value": float(values[row]),
            "metric": label,
            "axes": {
                key: columns[key][row] if columns[key].dtype == object else float(columns[key][row])
                for key in sweep.axes
            },
            "poles": poles_text(columns["poles_re"][row], columns["poles_im"][row]),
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
        sweep = read_columns(f, path)
        n = sweep.rows
        if isinstance(row, bool) or not isinstance(row, (int, np.integer)) or not 0 <= row < n:
            raise SweepError(f"{path}: row {row} does not exist (the sweep has rows 0-{n - 1})")
        stored = StoredFile(f, path, SweepError, "sweep")
        try:
            spec = yaml.safe_load(stored.text("spec_yaml"))
        except yaml.YAMLError:
            stored.fail("root attribute 'spec_yaml' is not YAML")
        if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
            stored.fail("root attribute 'spec_yaml' is not a sweep spec with a name")
        stored_base = stored.text("base_config_sha256")
    values = {key: sweep.columns[key][row] for key in sweep.axes}
    plan = plan_from_data(spec, str(path), None, spec["name"])
    if plan.base.sha256() != stored_base:
        raise SweepError(
            f"{path}: the sweep's base experiment resolves differently in mlflc {__version__}; "
            "its designs cannot be rebuilt exactly"
        )
    if sorted(values) != sorted(a.key for a in plan.axes):
        raise SweepError(f"{path}: damaged sweep file (root attribute 'axes' does not name the spec's axes)")
    row = int(row)
    if row < len(plan.named):
        return plan.experiment(row)
    return plan.experiment(row, [(a.key, a.python(values[a.key])) for a in plan.axes])
