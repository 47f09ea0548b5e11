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
    /message                (n,)   why a design fell, diverged, raised or is invalid

All metric columns are float64 (``steps`` too), NaN for pending, ``error`` and ``invalid``
rows; a design that fell or diverged has the metrics of its run up to that moment. No time
series are stored (``simulation.record_every`` does not apply); :func:`experiment_from_row`
rebuilds one design for ``mlflc run --from-sweep`` to re-run with its series.

"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..config import ConfigError
from ..metrics import METRICS
from ..results import git_commit, package_versions, partial_path
from ..status import LINKS, MOTORS, STATUS_MEANINGS, RunStatus
from .spec import SweepError, SweepPlan

#: Root attribute ``kind`` of a sweep file.
KIND = "mlflc-sweep"
FORMAT_VERSION = 1
#: The ``legend`` attribute of ``/status``.
STATUS_LEGEND = ", ".join(f"{int(s)} {s.label} ({STATUS_MEANINGS[s]})" for s in RunStatus)


def output_paths(plan: SweepPlan, out_dir) -> tuple[Path, Path]:
    """``(<out>/<name>.h5, <out>/<name>.h5.partial)``."""
    final = Path(out_dir) / f"{plan.name}.h5"
    return final, partial_path(final)


def open_sweep(path):
    """Open a sweep file (finished or partial) for reading, or raise ConfigError with a clear message."""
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


def create_file(path: Path, plan: SweepPlan, started) -> None:
    import h5py

    n = plan.n_rows
    text = h5py.string_dtype()
    with h5py.File(path, "w") as f:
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
                "sessions": "[]",
            }
        )
        scales = {}
        for dim, labels in (
            ("design", np.arange(n, dtype=np.int64)),
            ("pole", np.arange(5, dtype=np.int64)),
            ("link", np.array(LINKS, dtype=object)),
            ("motor", np.array(MOTORS, dtype=object)),
        ):
            ds = f.create_dataset(dim, data=labels, dtype=text if labels.dtype == object else labels.dtype)
            ds.make_scale(dim)
            scales[dim] = ds

        def column(name, data, dims=("design",), **attrs):
            data = np.asarray(data)
            ds = f.create_dataset(name, data=data, dtype=text if data.dtype == object else data.dtype)
            for axis, dim in enumerate(dims):
                ds.dims[axis].attach_scale(scales[dim])
            ds.attrs.update(attrs)

        column("name", np.array([d["name"] for d in plan.named] + [""] * (n - len(plan.named)), dtype=object))
        for axis in plan.axes:
            column(
                axis.key,
                plan.axis_values[axis.key],
                long_name=axis.key,
                units="1/s" if axis.is_pole else "",
                axis_definition=str(axis.definition),
            )
        for name in ("poles_re", "poles_im"):
            column(name, np.full((n, 5), np.nan), ("design", "pole"), units="1/s")
        for metric in METRICS:
            if metric.is_vector:
                column(
                    metric.name,
                    np.full((n, 3), np.nan),
                    ("design", metric.shape),
                    units=metric.unit,
                    long_name=metric.description,
                )
            else:
                column(metric.name, np.full(n, np.nan), units=metric.unit, long_name=metric.description)
        column("rk4_steps", np.zeros(n, dtype=np.int64), units="1")
        column("t_end", np.full(n, np.nan), units="s")
        column(
            "status",
            np.full(n, RunStatus.PENDING, dtype=np.int8),
            legend=STATUS_LEGEND,
            flag_values=np.array([int(s) for s in RunStatus], dtype=np.int8),
            flag_meanings=" ".join(s.label for s in RunStatus),
        )
        column("message", np.array([""] * n, dtype=object))


class SweepWriter:
    """Writes batches into an open sweep file; the status goes last, so a row counts as done only when complete."""

    def __init__(self, f):
        import h5py

        self._file = f
        self._datasets = {name: f[name] for name in f if isinstance(f[name], h5py.Dataset)}

    def write(self, result: dict) -> None:
        rows = result["rows"]
        order = np.argsort(rows)
        rows = rows[order]
        contiguous = rows[-1] - rows[0] + 1 == len(rows)
        where = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows
        for name, values in result["columns"].items():
            self._datasets[name][where] = values[order]
        for k in order:
            if result["message"][k]:
                self._datasets["message"][int(result["rows"][k])] = result["message"][k]
        self._datasets["status"][where] = result["status"][order]
        self._file.flush()


def check_resumable(partial: Path, plan: SweepPlan) -> np.ndarray:
    """The status column of an interrupted sweep, after checking it is this plan's."""
    try:
        f = open_sweep(partial)
    except ConfigError as exc:
        raise SweepError(f"{exc}; if it was damaged when the sweep was stopped, delete it to start over") from None
    with f:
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
        return f["status"][:]


def lost_result(tasks, message: str) -> dict:
    n = len(tasks)
    return {
        "rows": np.array([t[0] for t in tasks], dtype=np.int64),
        "status": np.full(n, RunStatus.ERROR, dtype=np.int8),
        "message": [message] * n,
        "columns": {},
    }
