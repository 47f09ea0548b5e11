"""Run directories, the ``result.h5`` contract that every other command reads, and atomic writes.

``result.h5`` is a netCDF-4 file (HDF5 with a dimension scale on every axis), so h5py,
xarray (``engine="h5netcdf"``), netCDF4 and ``ncdump`` all read it::

    /                 attrs: Conventions, title, mlflc_version, created_utc, config_yaml,
                      config_sha256, status, kernel_build (JSON: which build ran the kernel,
                      :func:`mlflc.aot.build_of`)
    /time             (time,)  s, the unlimited dimension of every series
    /link /motor /xy  coordinates: stance, torso, swing; ankle, hip_torso, hip_swing; x, y
    /q /q_ref         (time, link)  rad    [stance, torso, swing], current support frame
    /qd /qd_ref       (time, link)  rad/s
    /torque           (time, motor) N·m    motor torques
    /surface          (time, link)  1      switching-surface values S1–S3
    /stance_foot /hip /torso_com /swing_foot   (time, xy) m, world frame
    /stability/       Lemma 3 at the stored samples (E18): g_lower (time,); drift, needed_gain,
                      margin, in_boundary_layer (time, link)
    /steps/           step (step,), state (6,); time, duration, length, stance_angle,
                      hip_height, segment, transition (step,); state_after (step, state):
                      the state just after the exchange
    /design/          pole (5,), power (6,), error (6,); poles_re, poles_im, char_poly,
                      scaling_factors (link, error), gains (link)
    /metrics/         one variable per metric of :data:`mlflc.metrics.METRICS`
                      (scalars, or (link,) / (motor,)), with units and long_name

Every variable has ``units`` and ``long_name``. The series are written as the run goes
(:class:`RunWriter`), so memory does not grow with the duration.

A run directory ``runs/<name>-<UTC time>-<hash>/`` holds ``result.h5``, the resolved
``config.yaml`` and ``meta.json``. Every file is written under a temporary name and renamed
when complete (:func:`atomic_write`), so an interrupted run never leaves a file that looks
finished; once a signal asked to stop, nothing is renamed into place, and an exit that cannot
wait removes what is being written (:mod:`mlflc.storage`).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from . import __version__
from .metrics import BY_NAME as METRICS_BY_NAME
from .provenance import git_commit, package_versions
from .schema import COORDINATES, DESIGN, SERIES, STABILITY, STATISTICS, STEPS
from .storage import (
    StorageError,
    close_hdf5,
    discard_hdf5,
    partial_path,
    raise_if_stopped,
    storage_reason,
    unfinished,
    utc_now,
    utc_stamp,
    write_text,
)

#: Rows per HDF5 chunk of the series (and per write: the writer buffers this many), or fewer for
#: a run that stores fewer: HDF5 writes whole chunks (a 0.01 s walk's file would be 5.3 MB).
CHUNK_ROWS = 16384
#: Rows per HDF5 chunk (and per write) of the touchdown rows.
STEP_CHUNK_ROWS = 1024
#: Default deflate level of the series: none. Deflating saves part of the file at several times the
#: cost of writing it as it is (measured in the guide's "Speed"); ``mlflc run --compress`` turns it on.
SERIES_COMPRESSION = 0
#: Deflate level of the small groups (steps, design, metrics).
SMALL_COMPRESSION = 4
#: Room a run file's writer leaves free on its disk, bytes: for HDF5's own metadata and the last groups,
#: since a metadata write that fails breaks HDF5 beyond a clean close.
WRITE_HEADROOM = 1 << 20


class ResultFileError(Exception):
    """A path that is not a complete run file; the message is meant for the user as is."""


# ----------------------------------------------------------------------------- the run file


def _coordinate(f, name, values, long_name):
    import h5py

    data = np.asarray(values)
    if data.dtype.kind in "US":
        ds = f.create_dataset(name, data=np.array(values, dtype=object), dtype=h5py.string_dtype())
    else:
        ds = f.create_dataset(name, data=data)
    ds.make_scale(name)
    ds.attrs["long_name"] = long_name
    return ds


def _attach(ds, scales, dims):
    for axis, dim in enumerate(dims):
        ds.dims[axis].attach_scale(scales[dim])


def _describe(ds, units: str, long_name: str):
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name


class BlockAppender:
    """Appends rows to resizable datasets a block at a time (one allocation, one write per block).

    Parameters
    ----------
    datasets : dict of str to h5py.Dataset
        Extendable along their first axis.
    block_rows : int
        Rows held before they are written (the datasets' chunk length).
    before_write : callable, optional
        Called with the bytes a block allocates (whole chunks) before it is written.
    """

    def __init__(self, datasets: dict, block_rows: int, before_write=None):
        self._datasets = datasets
        self._before_write = before_write
        self._block = {name: np.empty((block_rows, *ds.shape[1:]), dtype=ds.dtype) for name, ds in datasets.items()}
        self._capacity = block_rows
        self._filled = 0
        #: Rows written or held so far.
        self.rows = 0

    def append(self, rows: dict) -> None:
        """Hold ``rows`` (every dataset's name, rows along the first axis), writing every block that fills.

        Parameters
        ----------
        rows : dict of str to ndarray
        """
        n = len(next(iter(rows.values())))
        taken = 0
        while taken < n:
            count = min(n - taken, self._capacity - self._filled)
            for name, block in self._block.items():
                block[self._filled : self._filled + count] = rows[name][taken : taken + count]
            self._filled += count
            self.rows += count
            taken += count
            if self._filled == self._capacity:
                self.flush()

    def flush(self) -> None:
        """Write the rows held (a partial block), extending the datasets."""
        if not self._filled:
            return
        if self._before_write is not None:
            self._before_write(sum(block.nbytes for block in self._block.values()))
        stop = self.rows
        start = stop - self._filled
        for name, ds in self._datasets.items():
            ds.resize(stop, axis=0)
            ds[start:stop] = self._block[name][: self._filled]
        self._filled = 0


class RunWriter:
    """Streams one run into ``result.h5``, written as ``result.h5.partial`` and renamed by :meth:`finish`.

    A sink for :func:`mlflc.simulation.run_kernel`: the series arrive segment by segment and
    are written in blocks of :data:`CHUNK_ROWS` rows (or the run's, if it stores fewer), so memory
    stays bounded.

    Parameters
    ----------
    path : Path
        The final ``result.h5``.
    experiment : mlflc.config.Experiment
        The resolved experiment, stored as the root attribute ``config_yaml``.
    created : datetime
        When the run started (UTC), the root attribute ``created_utc``.
    compression : int, optional
        Deflate level of the series (0 = none, the default, see :data:`SERIES_COMPRESSION`).
    """

    #: The kernel stores samples for this sink.
    records_series = True

    def __init__(self, path, experiment, created: datetime, compression: int = SERIES_COMPRESSION):
        import h5py

        self.path = Path(path)
        self.partial = partial_path(self.path)
        self._experiment = experiment
        self._compressed = compression > 0
        # The series are written a whole chunk at a time, so no chunk cache is needed (HDF5's
        # default one would keep a long run's written chunks in memory).
        self._file = h5py.File(self.partial, "w", rdcc_nbytes=0)
        f = self._file
        f.attrs["Conventions"] = "CF-1.8"
        f.attrs["title"] = f"mlflc run {experiment.name}"
        f.attrs["mlflc_version"] = __version__
        f.attrs["created_utc"] = created.isoformat()
        f.attrs["config_yaml"] = experiment.to_yaml()
        f.attrs["config_sha256"] = experiment.sha256()
        f.attrs["status"] = "running"
        self._scales = {}
        chunk_rows = min(CHUNK_ROWS, experiment.simulation.stored_samples)
        time_ds = f.create_dataset(
            "time", shape=(0,), maxshape=(None,), chunks=(chunk_rows,), dtype=float, **self._filters(compression)
        )
        time_ds.make_scale("time")
        _describe(time_ds, "s", "time")
        self._scales["time"] = time_ds
        for name in ("link", "motor", "xy"):
            self._scales[name] = _coordinate(f, name, COORDINATES[name], name)
        self._series = {"time": time_ds}
        stability = f.create_group("stability")
        for group, layout in ((f, SERIES), (stability, STABILITY)):
            for name, variable in layout.items():
                width = variable.trailing_shape
                ds = group.create_dataset(
                    name,
                    shape=(0, *width),
                    maxshape=(None, *width),
                    chunks=(chunk_rows, *width),
                    dtype=variable.dtype,
                    **self._filters(compression),
                )
                _attach(ds, self._scales, variable.dims)
                _describe(ds, variable.units, variable.long_name)
                self._series[name] = ds
        steps = f.create_group("steps")
        step_ds = steps.create_dataset("step", shape=(0,), maxshape=(None,), chunks=(STEP_CHUNK_ROWS,), dtype=np.int64)
        step_ds.make_scale("step")
        step_ds.attrs["long_name"] = "touchdown number"
        self._steps = {"step": step_ds}
        state_ds = _coordinate(steps, "state", COORDINATES["state"], "state component")
        for name, variable in STEPS.items():
            extra = variable.trailing_shape
            ds = steps.create_dataset(
                name,
                shape=(0, *extra),
                maxshape=(None, *extra),
                chunks=(STEP_CHUNK_ROWS, *extra),
                dtype=variable.dtype,
                **self._filters(SMALL_COMPRESSION),
            )
            _attach(ds, {"step": step_ds, "state": state_ds}, variable.dims)
            _describe(ds, variable.units, variable.long_name)
            self._steps[name] = ds
        self._series_rows = BlockAppender(self._series, chunk_rows, self._check_space)
        self._step_rows = BlockAppender(self._steps, STEP_CHUNK_ROWS, self._check_space)
        #: Wall time spent writing so far, s.
        self.write_seconds = 0.0

    def _check_space(self, nbytes: int) -> None:
        """Refuse a write that would leave less than :data:`WRITE_HEADROOM` free on the disk.

        ``nbytes`` is the block's uncompressed size; deflated chunks are smaller by an unknown
        factor, so only the headroom is checked for them.
        """
        needed = WRITE_HEADROOM + (0 if self._compressed else nbytes)
        free = shutil.disk_usage(self.partial.parent).free
        if free < needed:
            raise OSError(errno.ENOSPC, f"{free} bytes free, {needed} needed", str(self.partial))

    @staticmethod
    def _filters(level: int) -> dict:
        return {"compression": "gzip", "compression_opts": level, "shuffle": True} if level else {}

    def append_series(self, chunk: dict) -> None:
        """Write a segment's stored samples; a stop signal raises here.

        Parameters
        ----------
        chunk : dict of str to ndarray
            ``time`` and every series of :data:`mlflc.schema.SERIES` and :data:`mlflc.schema.STABILITY`.
        """
        raise_if_stopped()  # once per kernel segment: a lost Ctrl-C acts here
        start = time.perf_counter()
        self._series_rows.append(chunk)
        self.write_seconds += time.perf_counter() - start

    def append_steps(self, rows: dict) -> None:
        """Write a segment's touchdown rows (:data:`mlflc.schema.STEPS`), numbered on from the last.

        Parameters
        ----------
        rows : dict of str to ndarray
        """
        start = time.perf_counter()
        first = self._step_rows.rows
        self._step_rows.append({"step": np.arange(first, first + len(rows["time"])), **rows})
        self.write_seconds += time.perf_counter() - start

    def finish(self, status: str, metrics: dict, design: dict, ensemble, kernel_build: dict) -> Path:
        """Write the design and metrics (and ``ensemble``'s, if any), close the file and rename it to ``result.h5``.

        Parameters
        ----------
        status : str
            How the run ended: ``completed``, ``fell`` or ``diverged``.
        metrics : dict
            Metric name to value (:func:`mlflc.metrics.compute`).
        design : dict of str to ndarray
            The ``/design`` group (:func:`mlflc.simulation.design_record`).
        ensemble : mlflc.ensemble.EnsembleResult or None
            Written as ``/ensemble`` when it has more than one member.
        kernel_build : dict
            :func:`mlflc.aot.build_of`'s record of the build that ran the kernel, the attribute ``kernel_build``
            as JSON.

        Returns
        -------
        Path
            The final ``result.h5``.
        """
        start = time.perf_counter()
        self._series_rows.flush()
        self._step_rows.flush()
        f = self._file
        group = f.create_group("design")
        scales = dict(self._scales)
        for name in ("pole", "power", "error"):
            scales[name] = _coordinate(group, name, COORDINATES[name], name)
        for name, variable in DESIGN.items():
            ds = group.create_dataset(
                name, data=np.asarray(design[name], dtype=variable.dtype), **self._filters(SMALL_COMPRESSION)
            )
            _attach(ds, scales, variable.dims)
            _describe(ds, variable.units, variable.long_name)
        write_metrics(f.create_group("metrics"), metrics, self._scales)
        if ensemble is not None and ensemble.members > 1:
            write_ensemble(f.create_group("ensemble"), ensemble, self._scales)
        f.attrs["status"] = status
        f.attrs["kernel_build"] = json.dumps(kernel_build)
        close_hdf5(f, self)
        raise_if_stopped()
        os.replace(self.partial, self.path)
        self.write_seconds += time.perf_counter() - start
        return self.path

    def abort(self) -> None:
        """Close and remove the partial file (an error or an interrupt)."""
        discard_hdf5(self._file, self)
        self.partial.unlink(missing_ok=True)


def write_metrics(group, metrics: dict, scales: dict) -> None:
    """One variable per metric in ``group``: scalars, or (link,) / (motor,) vectors, with units.

    Parameters
    ----------
    group : h5py.Group
        Where to write (``/metrics``).
    metrics : dict
        Metric name to value (:func:`mlflc.metrics.compute`).
    scales : dict of str to h5py.Dataset
        The file's dimension scales, ``link`` and ``motor`` among them.
    """
    for name, value in metrics.items():
        metric = METRICS_BY_NAME[name]
        data = np.asarray(value, dtype=float)
        ds = group.create_dataset(name, data=data)
        if metric.is_vector:
            ds.dims[0].attach_scale(scales[metric.shape])
        _describe(ds, metric.unit, metric.description)


def write_ensemble(group, ensemble, scales: dict) -> None:
    """``/ensemble``: every member's metrics (dimension ``member``), starts and outcome, and the summary (E14).

    Parameters
    ----------
    group : h5py.Group
        Where to write (``/ensemble``).
    ensemble : mlflc.ensemble.EnsembleResult
    scales : dict of str to h5py.Dataset
        The file's dimension scales, ``link`` and ``motor`` among them.
    """
    import h5py

    from .status import RunStatus

    member = _coordinate(group, "member", np.arange(ensemble.members), "ensemble member (0: as written)")
    statistic = _coordinate(group, "statistic", STATISTICS, "summary statistic over the members")
    group.attrs["members"] = ensemble.members
    group.attrs["walked"] = ensemble.walked
    local = {**scales, "member": member, "statistic": statistic}
    for name, values, units in (
        ("initial_offset_deg", ensemble.initial_offset_deg, "deg"),
        ("initial_rate_offset_deg_s", ensemble.initial_rate_offset_deg_s, "deg/s"),
    ):
        ds = group.create_dataset(name, data=values)
        _attach(ds, local, ("member", "link"))
        _describe(ds, units, f"member's {name.replace('_', ' ')}")
    ds = group.create_dataset("status", data=ensemble.status.astype(np.int8))
    _attach(ds, local, ("member",))
    ds.attrs.update(
        long_name="how the member's run ended",
        flag_values=np.array([int(s) for s in RunStatus], dtype=np.int8),
        flag_meanings=" ".join(s.label for s in RunStatus),
    )
    ds = group.create_dataset("reason", data=np.array(ensemble.reasons, dtype=object), dtype=h5py.string_dtype())
    _attach(ds, local, ("member",))
    ds.attrs["long_name"] = "why the member fell, diverged or raised"
    if ensemble.varied:
        varied = group.create_group("varied")
        for key, values in ensemble.varied.items():
            ds = varied.create_dataset(key, data=values)
            _attach(ds, local, ("member",))
            # As a sweep's axes: the key's units are the config's, which the file does not name.
            _describe(ds, "", f"member's value of {key} (ensemble.vary; member 0: nominal)")
    summary = group.create_group("summary")
    for metric in METRICS_BY_NAME.values():
        dims = ("member", metric.shape) if metric.is_vector else ("member",)
        ds = group.create_dataset(metric.name, data=np.asarray(ensemble.metrics[metric.name], dtype=float))
        _attach(ds, local, dims)
        _describe(ds, metric.unit, metric.description)
        stats = ensemble.summary(metric.name)
        ds = summary.create_dataset(metric.name, data=np.array([stats[k] for k in STATISTICS], dtype=float))
        _attach(ds, local, ("statistic", metric.shape) if metric.is_vector else ("statistic",))
        _describe(ds, metric.unit, f"{metric.description}: median, quartiles, min, max over the members")


# ----------------------------------------------------------------------------- run directories


def new_run_dir(out_root: Path, name: str, config_sha256: str, moment: datetime) -> Path:
    """Create a fresh run directory ``<out_root>/<name>-<UTC time>-<hash>`` (``-2``, ``-3`` … appended if it
    exists), registered as unfinished; never reuses an existing one.

    ``mkdir`` either creates the directory or fails, so two processes never share one.

    Parameters
    ----------
    out_root : Path
        The folder of run directories (created if missing).
    name, config_sha256 : str
        The experiment's name and the resolved experiment's hash (its first 8 digits end the name).
    moment : datetime
        When the run started, in the name as a UTC time stamp.

    Raises
    ------
    RuntimeError
        When no free name is found among 9,999.
    """
    out_root.mkdir(parents=True, exist_ok=True)
    base = f"{name}-{utc_stamp(moment)}-{config_sha256[:8]}"
    for k in range(1, 10_000):
        path = out_root / (base if k == 1 else f"{base}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        unfinished.add(path)
        return path
    raise RuntimeError(f"cannot create a run directory under {out_root}")


def remove_run_dir(run_dir: Path) -> None:
    """Remove a run directory this process created, with whatever it holds.

    Parameters
    ----------
    run_dir : Path
        A directory :func:`new_run_dir` returned.
    """
    shutil.rmtree(run_dir, ignore_errors=True)
    unfinished.discard(run_dir)


def write_run(out_root: Path, experiment, argv, started: datetime, fill, compression: int = SERIES_COMPRESSION):
    """Write a run into a new run directory: ``config.yaml`` first, ``result.h5`` as ``fill`` goes, ``meta.json`` last.

    The directory and its ``config.yaml`` exist before ``fill`` starts (so an unusable output
    folder is found at once). On any failure or interrupt, the directory is removed again.

    Parameters
    ----------
    out_root : Path
        The folder of run directories.
    experiment : mlflc.config.Experiment
        The resolved experiment.
    argv : sequence of str
        The command line, recorded in ``meta.json``.
    started : datetime
        When the run started (UTC): the directory's name and ``created_utc``.
    fill : callable
        ``fill(writer)`` appends the series and touchdowns to the :class:`RunWriter` (a simulation
        streams them as it goes) and returns ``(raw, metrics, ensemble, design)``: ``raw`` with the
        ``status`` and ``kernel_build`` of the run stored (and its kernel ``wall_time``, if any),
        its metrics and design, and the ensemble's (:class:`mlflc.ensemble.EnsembleResult` or None).
    compression : int, optional
        Deflate level of the series (:data:`SERIES_COMPRESSION`).

    Returns
    -------
    run_dir : Path
    filled : tuple
        What ``fill`` returned.

    Raises
    ------
    mlflc.storage.StorageError
        A failed write (a full disk); nothing is kept.
    """
    run_dir: Path | None = None
    writer: RunWriter | None = None
    try:
        run_dir = new_run_dir(out_root, experiment.name, experiment.sha256(), started)
        write_text(run_dir / "config.yaml", experiment.to_yaml())
        writer = RunWriter(run_dir / "result.h5", experiment, started, compression)
        filled = fill(writer)
        raw, values, ensemble, design = filled
        writer.finish(raw["status"], values, design, ensemble, raw["kernel_build"])
        write_seconds, writer = writer.write_seconds, None
        meta = {
            "mlflc_version": __version__,
            "packages": package_versions(),
            "git_commit": git_commit(),
            "argv": list(argv),
            "started_utc": started.isoformat(),
            "finished_utc": utc_now().isoformat(),
            "status": raw["status"],
            "config_sha256": experiment.sha256(),
            "timings_s": {"kernel": raw.get("wall_time", values.get("wall_time")), "write": write_seconds},
            "kernel_build": raw["kernel_build"],
        }
        write_text(run_dir / "meta.json", json.dumps(meta, indent=2) + "\n")
    except BaseException as exc:
        if writer is not None:
            writer.abort()
        if run_dir is not None:
            remove_run_dir(run_dir)
        if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):  # not a closed stderr
            reason = storage_reason(exc)
            raise StorageError(f"{run_dir or out_root}: cannot write the run ({reason}); nothing was kept") from None
        raise
    unfinished.discard(run_dir)
    return run_dir, filled


def result_path(path) -> Path:
    """``result.h5`` of a run directory, or the file itself.

    Parameters
    ----------
    path : str or Path
        A run directory or a file.
    """
    path = Path(path)
    return path / "result.h5" if path.is_dir() else path


def open_result(path):
    """Open a complete run file for reading.

    Parameters
    ----------
    path : str or Path
        A run directory or its ``result.h5``.

    Returns
    -------
    h5py.File
        Open for reading; the caller closes it.

    Raises
    ------
    ResultFileError
        No such file, only a ``.partial`` one, not HDF5, or not a run file; the message names the file.
    """
    import h5py

    file = result_path(path)
    if not file.exists():
        if partial_path(file).exists():
            raise ResultFileError(f"{file}: still being written (or interrupted): only {file.name}.partial exists")
        raise ResultFileError(f"{path}: no such run file or run directory")
    try:
        f = h5py.File(file, "r")
    except OSError as exc:
        raise ResultFileError(f"{file}: not a readable HDF5 file ({exc})") from None
    missing = [k for k in ("time", "q", "q_ref", "steps", "design", "metrics") if k not in f]
    if missing or "status" not in f.attrs:
        f.close()
        raise ResultFileError(f"{file}: not an mlflc run file (missing {', '.join(missing) or 'status'})")
    return f
