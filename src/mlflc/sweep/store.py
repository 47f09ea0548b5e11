"""The sweep file: one HDF5 (netCDF-4) file with one row per design.

``<out>/<name>.h5``, written as ``<name>.h5.partial`` and renamed when every design is done;
one row per design, ``design`` (0 … n−1) being a dimension scale, so that
``xarray.open_dataset(path, engine="h5netcdf")`` gives a Dataset indexed by design::

    /                       attrs: kind = "mlflc-sweep", format_version, name, mode (grid |
                            random | designs), axes (JSON), grid_shape, n_named, seed,
                            spec_yaml, spec_sha256, base_config_yaml, base_config_sha256,
                            mlflc_version, versions (JSON), git_commit, created_utc,
                            finished_utc, sessions (JSON: one entry per invocation)
    /design /pole /link /motor     dimension scales: rows; 0–4; stance, torso, swing;
                                   ankle, hip_torso, hip_swing
    /name                   (n,)   the named design's name, "" for swept rows
    /<axis key>             (n,)   every swept value, e.g. /poles.real, /controller.gains[0]
                                   (for named designs: their own value of that setting)
    /poles_re /poles_im     (n, 5) 1/s, the design's poles
    /performance_index /steps /distance /mean_speed /energy /wall_time /steps_per_second
                            (n,)   the scalar metrics of ``mlflc run`` (:mod:`mlflc.metrics`)
    /rms_error_deg /max_error_deg /rise_time   (n, 3) per link;  /peak_torque (n, 3) per motor
    /rk4_steps /t_end       (n,)   integration steps taken; simulated time reached, s
    /status                 (n,)   int8: −1 pending, 0 completed, 1 fell, 2 diverged,
                                   3 error (the design raised), 4 invalid (attributes
                                   ``legend``, and CF ``flag_values`` / ``flag_meanings``)
    /message                (n,)   why a design fell, diverged, raised or is invalid (UTF-8,
                                   at most :data:`MESSAGE_BYTES` bytes)

All metric columns are float64 (``steps`` too), NaN for pending, ``error`` and ``invalid``
rows; a design that fell or diverged has the metrics of its run up to that moment. No time
series are stored (``simulation.record_every`` does not apply); :func:`experiment_from_row`
rebuilds one design for ``mlflc run --from-sweep`` to re-run with its series.

What survives what. A session (one ``mlflc sweep-poles`` call) first claims the outputs
(:class:`mlflc.storage.OutputLock`), then writes a complete partial file under a temporary name: a new one,
or a copy of the old one with the session added. Every column is allocated then, and during
the session rows are only overwritten in place, the status last, so the file never grows: a
full disk, a kill or a power cut leave every row that says it is done complete, and resuming
re-runs the rest. The finished file is written as a copy, so a disk that fills at the end
leaves the partial file as it was, complete and resumable. :func:`check_resumable` checks a
partial file against its plan before anything is appended.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..config import ConfigError
from ..metrics import METRICS
from ..provenance import git_commit, package_versions
from ..status import LINKS, MOTORS, STATUS_MEANINGS, RunStatus
from ..storage import atomic_write, partial_path, storage_reason, utc_now
from .spec import SweepError, SweepPlan

#: Root attribute ``kind`` of a sweep file.
KIND = "mlflc-sweep"
#: Root attribute ``mode``: how the rows after the named designs were made.
MODES = ("grid", "random", "designs")
#: 2: fixed-length messages and sessions, so that writing a row never grows the file.
FORMAT_VERSION = 2
#: Bytes of a row's message (UTF-8, longer ones are cut): a fixed length keeps each write in place.
MESSAGE_BYTES = 256
#: Bytes kept free in a partial file's ``sessions`` attribute, for the end of the running session.
SESSION_SLACK = 128
#: Rows whose results must be finite (a status written without its row would show NaN or 0 here).
DONE_STATUSES = (RunStatus.COMPLETED, RunStatus.FELL, RunStatus.DIVERGED)
#: Every code a row's ``/status`` can hold.
STATUS_CODES = tuple(int(s) for s in RunStatus)
#: The ``legend`` attribute of ``/status``.
STATUS_LEGEND = ", ".join(f"{int(s)} {s.label} ({STATUS_MEANINGS[s]})" for s in RunStatus)


def output_paths(plan: SweepPlan, out_dir) -> tuple[Path, Path]:
    """``(<out>/<name>.h5, <out>/<name>.h5.partial)``.

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan.
    out_dir : str or pathlib.Path
        The output folder.

    Returns
    -------
    final, partial : pathlib.Path
        The finished file's path and the partial one's.
    """
    final = Path(out_dir) / f"{plan.name}.h5"
    return final, partial_path(final)


def open_sweep(path):
    """Open a sweep file (finished or partial) for reading, or raise ConfigError with a clear message.

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file.

    Returns
    -------
    h5py.File
        The file, open for reading.

    Raises
    ------
    SweepError
        A missing file (saying whether a partial one exists), or one that is not a sweep file.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        partial = partial_path(path)
        if partial.exists():
            raise SweepError(
                f"{path}: not finished, only {partial.name} exists (continue it with mlflc sweep-poles SPEC --resume)"
            )
        raise SweepError(f"{path}: no such sweep file")
    if path.is_dir() or not h5py.is_hdf5(path):
        raise SweepError(f"{path}: not an HDF5 sweep file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SweepError(f"{path}: cannot be opened ({exc}); is a sweep still writing it?") from None
    if f.attrs.get("kind") != KIND:
        f.close()
        raise SweepError(f"{path}: not an mlflc sweep file (no kind = {KIND!r} attribute)")
    return f


def _columns(plan: SweepPlan) -> list:
    """Every dataset of a new sweep file: ``(name, initial data, dimensions, attributes)``."""
    n = plan.n_rows
    columns: list[tuple] = [
        ("design", np.arange(n, dtype=np.int64), ("design",), {"long_name": "design (row) number"}),
        ("pole", np.arange(5, dtype=np.int64), ("pole",), {"long_name": "pole number"}),
        ("link", np.array(LINKS, dtype=object), ("link",), {"long_name": "link"}),
        ("motor", np.array(MOTORS, dtype=object), ("motor",), {"long_name": "motor"}),
        (
            "name",
            np.array([d["name"] for d in plan.named] + [""] * (n - len(plan.named)), dtype=object),
            ("design",),
            {"long_name": "design name (named designs; empty for grid and random rows)"},
        ),
    ]
    for axis in plan.axes:
        attrs = {"long_name": axis.key, "units": "1/s" if axis.is_pole else "", "axis_definition": str(axis.definition)}
        values = np.asarray(plan.axis_values[axis.key])
        columns.append((axis.key, values.astype(object) if values.dtype.kind == "U" else values, ("design",), attrs))
    for name in ("poles_re", "poles_im"):
        part = "real" if name == "poles_re" else "imaginary"
        attrs = {"units": "1/s", "long_name": f"{part} part of the closed-loop poles"}
        columns.append((name, np.full((n, 5), np.nan), ("design", "pole"), attrs))
    for metric in METRICS:
        data = np.full((n, 3) if metric.is_vector else n, np.nan)
        dims = ("design", metric.shape) if metric.is_vector else ("design",)
        columns.append((metric.name, data, dims, {"units": metric.unit, "long_name": metric.description}))
    columns += [
        ("rk4_steps", np.zeros(n, dtype=np.int64), ("design",), {"units": "1", "long_name": "RK4 steps integrated"}),
        ("t_end", np.full(n, np.nan), ("design",), {"units": "s", "long_name": "time the run ended"}),
        (
            "status",
            np.full(n, RunStatus.PENDING, dtype=np.int8),
            ("design",),
            {
                "long_name": "run status",
                "legend": STATUS_LEGEND,
                "flag_values": np.array(STATUS_CODES, dtype=np.int8),
                "flag_meanings": " ".join(s.label for s in RunStatus),
            },
        ),
        (
            "message",
            np.zeros(n, dtype=f"S{MESSAGE_BYTES}"),
            ("design",),
            {"long_name": "why the run fell, diverged or failed"},
        ),
    ]
    return columns


def _sessions_value(sessions: list) -> np.bytes_:
    """The ``sessions`` attribute of a partial file: JSON with room for the running session's end."""
    return np.bytes_(json.dumps(sessions).encode() + b" " * SESSION_SLACK)


def new_session(started, label: str) -> dict:
    """The ``sessions`` entry of a session that starts now (:func:`end_session` completes it).

    Parameters
    ----------
    started : datetime.datetime
        When the session started, UTC.
    label : str
        Where its designs run (the executor's description).

    Returns
    -------
    dict
        ``started_utc``, ``ended_utc`` (empty), ``executor``, ``designs_run`` (0) and
        ``mlflc_version``.
    """
    return {
        "started_utc": started.isoformat(),
        "ended_utc": "",
        "executor": label,
        "designs_run": 0,
        "mlflc_version": __version__,
    }


def create_file(path: Path, plan: SweepPlan, started, session: dict | None = None) -> None:
    """Write a new partial sweep file with every row pending (built in memory, written atomically).

    Parameters
    ----------
    path : pathlib.Path
        The partial file to write.
    plan : SweepPlan
        The sweep's plan.
    started : datetime.datetime
        When the sweep started, UTC.
    session : dict, optional
        The first session's entry (:func:`new_session`).
    """
    import h5py

    text = h5py.string_dtype()
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        f.attrs.update(
            {
                "kind": KIND,
                "format_version": FORMAT_VERSION,
                "name": plan.name,
                "description": plan.description,
                "mode": plan.mode,
                "axes": json.dumps([a.key for a in plan.axes]),
                "grid_shape": np.array(plan.grid_shape, dtype=np.int64),
                "n_named": len(plan.named),
                "seed": -1 if plan.seed is None else plan.seed,
                "spec_yaml": yaml.safe_dump(plan.spec, sort_keys=False),
                "spec_sha256": plan.spec_sha256,
                "base_config_yaml": plan.base.to_yaml(),
                "base_config_sha256": plan.base.sha256(),
                "mlflc_version": __version__,
                "versions": json.dumps(package_versions()),
                "git_commit": git_commit() or "",
                "created_utc": started.isoformat(),
                "finished_utc": "",
                "sessions": _sessions_value([session] if session else []),
            }
        )
        datasets: dict = {}
        for name, data, dims, attrs in _columns(plan):
            ds = f.create_dataset(name, data=data, dtype=text if data.dtype == object else data.dtype)
            if name in ("design", "pole", "link", "motor"):
                ds.make_scale(name)
            else:
                for axis, dim in enumerate(dims):
                    ds.dims[axis].attach_scale(datasets[dim])
            ds.attrs.update(attrs)
            datasets[name] = ds
    with atomic_write(path) as tmp:
        tmp.write_bytes(image.getbuffer())


class SweepWriter:
    """Writes batches into an open sweep file in place, the status last: a row is done once all of it is written.

    Parameters
    ----------
    f : h5py.File
        The partial sweep file, open for writing.
    """

    def __init__(self, f):
        import h5py

        self._file = f
        self._datasets = {name: f[name] for name in f if isinstance(f[name], h5py.Dataset)}

    def write(self, result: dict) -> None:
        """Write one batch's result and flush, the status column last.

        Parameters
        ----------
        result : dict
            ``rows`` (their indices), ``columns`` (name → values per row), ``message`` and
            ``status`` per row, as a worker returns them.
        """
        rows = result["rows"]
        order = np.argsort(rows)
        rows = rows[order]
        contiguous = rows[-1] - rows[0] + 1 == len(rows)
        where = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows
        for name, values in result["columns"].items():
            self._datasets[name][where] = values[order]
        self._datasets["message"][where] = np.array([fit_message(result["message"][k]) for k in order])
        self._file.flush()
        self._datasets["status"][where] = result["status"][order]
        self._file.flush()


def fit_message(message: str) -> bytes:
    """``message`` as UTF-8 in at most :data:`MESSAGE_BYTES` bytes (cut at a character, marked with …).

    Parameters
    ----------
    message : str
        A design's message.

    Returns
    -------
    bytes
        The UTF-8 bytes.
    """
    data = message.encode()
    if len(data) <= MESSAGE_BYTES:
        return data
    return data[: MESSAGE_BYTES - 3].decode(errors="ignore").encode() + "…".encode()


def end_session(f, ran: int) -> None:
    """Complete the running session's entry of an open partial file, in place (its room was kept).

    Parameters
    ----------
    f : h5py.File
        The partial file, open for writing.
    ran : int
        Designs the session ran.
    """
    sessions = json.loads(f.attrs["sessions"])
    sessions[-1].update(ended_utc=utc_now().isoformat(), designs_run=ran)
    value = json.dumps(sessions).encode()
    if len(value) <= f.attrs.get_id("sessions").dtype.itemsize:
        f.attrs.modify("sessions", np.bytes_(value))


def start_session(partial: Path, session: dict) -> None:
    """Add ``session`` to a partial file's sessions: the file is replaced by a copy, since the attribute grows.

    Parameters
    ----------
    partial : pathlib.Path
        The partial file.
    session : dict
        The new session's entry (:func:`new_session`).
    """
    _rewrite_copy(partial, partial, {"sessions": lambda old: _sessions_value([*json.loads(old), session])})


def finish_file(partial: Path, final: Path) -> None:
    """Write the finished sweep file as a copy of the complete partial one, then remove the partial file.

    A disk that fills here leaves the partial file as it was: complete, and ``--resume`` finishes it.

    Parameters
    ----------
    partial : pathlib.Path
        The complete partial file.
    final : pathlib.Path
        The finished file to write.
    """
    _rewrite_copy(
        partial,
        final,
        {"finished_utc": lambda _: utc_now().isoformat(), "sessions": lambda old: json.dumps(json.loads(old))},
    )
    partial.unlink()


def _rewrite_copy(source: Path, target: Path, changes: dict) -> None:
    """Copy ``source`` to ``target`` (atomically, via ``<source>.partial``) with root attributes changed.

    ``changes`` maps an attribute's name to a function of its old value that gives the new one.
    The copy is changed in memory: HDF5 never meets a full disk, the final write does.
    """
    import h5py

    image = io.BytesIO(source.read_bytes())
    with h5py.File(image, "r+") as f:
        for name, change in changes.items():
            f.attrs[name] = change(f.attrs[name])
    with atomic_write(target, partial_path(source)) as tmp:
        tmp.write_bytes(image.getbuffer())


def check_resumable(partial: Path, plan: SweepPlan) -> np.ndarray:
    """The status column of an interrupted sweep, after checking that it is this plan's and consistent.

    Parameters
    ----------
    partial : pathlib.Path
        The partial file.
    plan : SweepPlan
        The sweep's plan.

    Returns
    -------
    ndarray
        The stored status per row.

    Raises
    ------
    SweepError
        The file cannot be read, belongs to another spec or base, or is inconsistent (the
        message says what is wrong and how to start over).
    """
    start_over = f"delete {partial} (its finished designs are lost) or use another --out to start over"
    try:
        f = open_sweep(partial)
    except ConfigError as exc:
        raise SweepError(f"{exc}; --resume refused: {start_over}") from None
    with f:
        if f.attrs.get("format_version") != FORMAT_VERSION:
            raise SweepError(
                f"{partial}: --resume refused: written by mlflc {f.attrs.get('mlflc_version', '?')} in format "
                f"{f.attrs.get('format_version')}, this mlflc writes format {FORMAT_VERSION}; {start_over}"
            )
        if f.attrs["base_config_sha256"] != plan.base.sha256():
            raise SweepError(
                f"{partial}: --resume refused: the base experiment changed since the sweep started "
                f"(hash {f.attrs['base_config_sha256'][:12]}, now {plan.base.sha256()[:12]}); "
                "delete the file or use another --out to start a new sweep"
            )
        if f.attrs["spec_sha256"] != plan.spec_sha256:
            raise SweepError(
                f"{partial}: --resume refused: the sweep spec changed since the sweep started "
                "(axes, designs, overrides, --set or the base file's text); "
                "delete the file or use another --out to start a new sweep"
            )
        try:
            problems = consistency_problems(f, plan)
        except (OSError, RuntimeError, ValueError) as exc:  # HDF5 cannot read a damaged block
            problems = [f"it cannot be read ({storage_reason(exc) if isinstance(exc, OSError) else exc})"]
        if problems:
            more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
            raise SweepError(f"{partial}: --resume refused, the file is damaged: {problems[0]}{more}; {start_over}")
        return f["status"][:]


def consistency_problems(f, plan: SweepPlan) -> list[str]:
    """What is wrong with an open sweep file made for ``plan``: missing or misshapen datasets, rows marked
    done without their results, stored axis values that are not the plan's. Empty when nothing is.

    Parameters
    ----------
    f : h5py.File
        The open sweep file.
    plan : SweepPlan
        The sweep's plan.

    Returns
    -------
    list of str
        One phrase per problem.
    """
    import h5py

    problems = []
    try:
        json.loads(f.attrs["sessions"])
    except (KeyError, ValueError):
        problems.append("its sessions attribute is not JSON")
    for name, data, _, _ in _columns(plan):
        ds = f.get(name)
        if not isinstance(ds, h5py.Dataset):
            problems.append(f"dataset /{name} is missing")
        elif ds.shape != data.shape or (ds.dtype != data.dtype and not (ds.dtype.kind == data.dtype.kind == "O")):
            problems.append(f"/{name} is {ds.dtype}{ds.shape}, expected {data.dtype}{data.shape}")
        elif name in plan.axis_values and not _same_values(ds[:], data):
            problems.append(f"/{name} does not hold the axis values of the spec")
    if problems:
        return problems
    status = f["status"][:]
    unknown = np.flatnonzero(~np.isin(status, STATUS_CODES))
    if unknown.size:
        problems.append(f"row {int(unknown[0])} has status {int(status[unknown[0]])}, which is not one of the legend")
    done = np.isin(status, DONE_STATUSES)
    for name in ("t_end", "wall_time", "steps"):
        bad = np.flatnonzero(done & ~np.isfinite(f[name][:]))
        if bad.size:
            problems.append(f"{bad.size} row(s) marked done have no {name} (first: row {int(bad[0])})")
    bad = np.flatnonzero(done & (f["rk4_steps"][:] <= 0))
    if bad.size:
        problems.append(f"{bad.size} row(s) marked done ran no integration step (first: row {int(bad[0])})")
    failed = np.isin(status, (RunStatus.ERROR, RunStatus.INVALID))
    bad = np.flatnonzero(failed & (f["message"][:] == b""))
    if bad.size:
        problems.append(f"{bad.size} failed row(s) have no message (first: row {int(bad[0])})")
    return problems


def _same_values(stored: np.ndarray, planned: np.ndarray) -> bool:
    if planned.dtype.kind in "OUS":
        return [v.decode() if isinstance(v, bytes) else str(v) for v in stored] == [str(v) for v in planned]
    return bool(np.array_equal(stored, planned, equal_nan=True))
