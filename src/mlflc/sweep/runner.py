"""Running a sweep: batches of designs to an executor, results into the sweep file as they arrive.

:func:`run_sweep` sends batches of designs to a local pool of worker processes (one per core,
started once with the kernel loaded, single-threaded numerics; see :mod:`mlflc.batch.executors`) or
to a Dask cluster (``scheduler`` = ``tcp://HOST:PORT``, or ``local-dask`` for a LocalCluster on
127.0.0.1). Workers return arrays; only the client writes the file, and at most two batches
per worker are in flight.
The outputs are claimed first (:class:`mlflc.storage.OutputLock`: a second sweep into
them is refused). Finished rows are written into the ``.partial`` file in place, batch by
batch, the status last, so a sweep stopped in any way (Ctrl-C, SIGTERM, a killed client, a
lost worker, a full disk) continues with ``resume=True`` without redoing them; resuming is
refused when the spec or the base changed, or the file is inconsistent.
A local worker that dies takes its pool with it: the pool is restarted (five times at most)
and the unfinished batches are retried (twice at most, then recorded as ``error``); Dask
reschedules the batches of a lost worker itself. A design that raises, diverges or is invalid is recorded and the
sweep goes on, unless ``fail_fast``. ``fell`` is a result of a design, not a failure.
"""

from __future__ import annotations

import time
from collections import deque
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..batch import make_executor
from ..batch.variants import VariantRunner
from ..batch.variants import batch_size as variant_batch_size
from ..metrics import RANKING_METRIC
from ..status import FAILED_STATUSES, RunStatus
from ..storage import (
    OutputLock,
    StorageError,
    check_output_folder,
    close_hdf5,
    storage_reason,
    utc_now,
)
from .axes import apply_assignment
from .query import poles_text, text
from .spec import SweepError, SweepPlan
from .store import (
    SweepWriter,
    check_resumable,
    create_file,
    end_session,
    finish_file,
    new_session,
    open_sweep,
    output_paths,
    start_session,
)

#: Batches per worker a sweep is cut into by default, so that the workers finish close together.
BATCHES_PER_WORKER = 32
#: Most designs in a default batch. Each batch costs the client a fixed overhead (submitting it,
#: writing its rows and then their status) of the order of a short walk's kernel time, which larger
#: batches share out; ``make bench``'s sweep rounds found no gain beyond this size.
MAX_BATCH_DESIGNS = 64


@dataclass
class SweepSummary:
    """What one :func:`run_sweep` call did.

    Attributes
    ----------
    path : Path
        The finished file, or the ``.partial`` one when the sweep stopped early.
    name : str
        The sweep's name.
    n_designs : int
        Designs in the sweep file.
    complete : bool
        Every design has a result (the file was renamed).
    counts : dict
        Designs per status name, over the whole file.
    ran : int
        Designs run by this call (a resumed sweep skips the finished ones).
    rk4_steps : int
        Integration steps of the designs run by this call.
    elapsed : float
        Wall time of this call, s.
    executor : str
        Where the designs ran (the executor's description).
    workers : int
        Worker processes.
    stopped : str or None
        Why ``fail_fast`` stopped the sweep.
    best : dict or None
        Row, name, ``metric`` (:data:`mlflc.metrics.RANKING_METRIC`) and its ``value``, the
        paper's performance index and the poles of the design that walked with the smallest
        value of that metric (designs that fell are never best).
    note : str or None
        Whose stale lock this sweep took over, if it did.
    """

    path: Path
    name: str
    n_designs: int
    complete: bool
    counts: dict
    ran: int
    rk4_steps: int
    elapsed: float
    executor: str
    workers: int
    stopped: str | None = None
    best: dict | None = None
    note: str | None = None

    @property
    def failed(self) -> int:
        """Designs whose status is one of :data:`FAILED_STATUSES`, over the whole file."""
        return sum(self.counts.get(s.label, 0) for s in FAILED_STATUSES)

    def as_json(self) -> dict:
        """The summary as JSON-able data (``mlflc sweep-poles --json``), elapsed time as ``elapsed_s``."""
        return {
            "file": str(self.path),
            "name": self.name,
            "n_designs": self.n_designs,
            "complete": self.complete,
            "counts": self.counts,
            "failed": self.failed,
            "ran": self.ran,
            "rk4_steps": self.rk4_steps,
            "elapsed_s": round(self.elapsed, 3),
            "executor": self.executor,
            "workers": self.workers,
            "stopped": self.stopped,
            "best": self.best,
        }


def _summarize(
    path: Path, complete: bool, ran: int, rk4_steps: int, elapsed: float, executor: str, workers: int, stopped=None
) -> SweepSummary:
    with open_sweep(path) as f:
        status = f["status"][:]
        index = f[RANKING_METRIC][:]
        ok = np.flatnonzero((status == RunStatus.COMPLETED) & np.isfinite(index))
        best = None
        if ok.size:
            row = int(ok[np.argmin(index[ok])])
            best = {
                "row": row,
                "name": text(f["name"][row]),
                "metric": RANKING_METRIC,
                "value": float(index[row]),
                "performance_index": float(f["performance_index"][row]),
                "poles": poles_text(f["poles_re"][row], f["poles_im"][row]),
            }
        counts = {s.label: int(np.count_nonzero(status == s)) for s in RunStatus if np.any(status == s)}
        name = f.attrs["name"]
    return SweepSummary(
        path=path,
        name=name,
        n_designs=int(status.size),
        complete=complete,
        counts=counts,
        ran=ran,
        rk4_steps=rk4_steps,
        elapsed=elapsed,
        executor=executor,
        workers=workers,
        stopped=stopped,
        best=best,
    )


def run_sweep(
    plan: SweepPlan,
    out_dir,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    fail_fast: bool = False,
    progress=None,
    batch_size: int | None = None,
    executor=None,
) -> SweepSummary:
    """Run every pending design of a sweep into ``<out_dir>/<name>.h5``.

    Parameters
    ----------
    plan : SweepPlan
        From :func:`load_spec`.
    out_dir : str or Path
        Folder of the sweep file (created if needed).
    workers : int, optional
        Local worker processes (default: one per core), or the workers of ``local-dask``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler, or ``local-dask``; None for the process pool.
    resume : bool, optional
        Continue ``<name>.h5.partial``; refused if the spec or the base changed.
    fail_fast : bool, optional
        Stop at the first design that diverges, raises or is invalid (the file stays partial).
    progress : object, optional
        :class:`BarProgress`, :class:`LineProgress` or anything with ``start``, ``advance``
        and ``close``; None for no progress output.
    batch_size : int, optional
        Designs per task (default: about :data:`BATCHES_PER_WORKER` per worker, at most
        :data:`MAX_BATCH_DESIGNS` designs each).
    executor : optional
        An executor from :func:`make_executor`, if the caller manages its lifetime.

    Returns
    -------
    SweepSummary

    Raises
    ------
    ConfigError
        The output exists (a sweep never overwrites a file: use ``resume``, another
        ``out_dir`` or delete it), the partial file belongs to another spec or is
        inconsistent, or the executor cannot start.
    OutputError
        ``out_dir`` cannot be used (a file, not writable), or another process is writing the
        outputs (:class:`~mlflc.storage.OutputBusy`).
    StorageError
        A write failed (a full disk); the partial file keeps every finished row.
    mlflc.batch.WorkersLost
        The local pool had to be restarted more than five times.
    KeyboardInterrupt
        After closing the partial file: ``resume=True`` continues it.
    """
    started_clock = time.perf_counter()
    started = utc_now()
    final, partial = output_paths(plan, out_dir)
    check_output_folder(final.parent)
    with OutputLock(final, "sweep") as lock:
        if final.exists():
            if not resume:
                raise SweepError(
                    f"{final} already exists; a sweep never overwrites one: use another --out, rename or delete it"
                )
            check_resumable(final, plan)
            partial.unlink(missing_ok=True)  # left if the last session ended between writing the file and this
            summary = _summarize(final, True, 0, 0, time.perf_counter() - started_clock, "none (already complete)", 0)
            summary.note = lock.took_over()
            return summary
        if partial.exists() and not resume:
            raise SweepError(
                f"{partial}: an interrupted sweep is there; continue it with --resume, or delete it to start over"
            )
        status = check_resumable(partial, plan) if partial.exists() else None
        try:
            summary = _run_session(
                plan, final, partial, status, started, workers, scheduler, fail_fast, progress, batch_size, executor
            )
        except BrokenPipeError:  # stderr's reader is gone (progress): the command ends, the file stays resumable
            raise
        except OSError as exc:
            kept = f"the finished designs are kept in {partial}" if partial.exists() else "nothing was kept"
            raise StorageError(f"{exc.filename or partial}: {storage_reason(exc)}; {kept}") from None
        summary.elapsed = time.perf_counter() - started_clock
        summary.note = lock.took_over()
        return summary


def _run_session(
    plan, final, partial, status, started, workers, scheduler, fail_fast, progress, batch_size, executor
) -> SweepSummary:
    """Run the pending rows of the claimed outputs (``status`` None: a new sweep) and finish the file."""
    own_executor = executor is None
    executor = executor or make_executor(workers, scheduler)
    counters: dict[str, Any] = {"ran": 0, "rk4_steps": 0, "stopped": None}
    showing = False
    try:
        session = new_session(started, executor.label)
        if status is None:
            create_file(partial, plan, started, session)
            status = np.full(plan.n_rows, RunStatus.PENDING, dtype=np.int8)
        else:
            start_session(partial, session)
        pending = np.flatnonzero(status == RunStatus.PENDING)
        size = batch_size or variant_batch_size(len(pending), executor.workers, BATCHES_PER_WORKER, MAX_BATCH_DESIGNS)
        if progress is not None:
            progress.start(
                plan.n_rows, plan.n_rows - len(pending), int(np.isin(status, FAILED_STATUSES).sum()), executor.label
            )
            showing = True
        import h5py

        f = h5py.File(partial, "r+")
        try:
            _run_batches(f, plan, executor, batches(pending, size), status, fail_fast, progress, counters)
            end_session(f, counters["ran"])
        except BaseException:
            # Record what can be recorded, but let nothing hide why the session ended.
            with suppress(Exception):
                end_session(f, counters["ran"])
            with suppress(OSError, RuntimeError):
                close_hdf5(f)
            raise
        close_hdf5(f)
        complete = not np.any(status == RunStatus.PENDING)
    finally:
        try:
            if showing:
                progress.close()  # raises BrokenPipeError when stderr's reader is gone
        finally:
            if own_executor:
                executor.close(cancel=True)
    if complete:
        finish_file(partial, final)
    return _summarize(
        final if complete else partial,
        complete,
        counters["ran"],
        counters["rk4_steps"],
        0.0,
        executor.label,
        executor.workers,
        counters["stopped"],
    )


def _run_batches(
    f, plan: SweepPlan, executor, batches: deque, status: np.ndarray, fail_fast: bool, progress, counters: dict
) -> None:
    """Run the designs as variants of the base (:mod:`mlflc.batch.variants`) and write each batch as it arrives."""
    writer = SweepWriter(f)
    runner = VariantRunner(plan.base, executor, apply=apply_assignment, source=plan.source)
    runner.submit_batches([(int(r), plan.variant(int(r))) for r in rows] for rows in batches)

    def record(result: dict) -> None:
        writer.write(result)
        status[result["rows"]] = result["status"]
        counters["ran"] += len(result["rows"])
        counters["rk4_steps"] += int(result["columns"]["rk4_steps"].sum())
        if progress is not None:
            progress.advance(len(result["rows"]), int(np.isin(status, FAILED_STATUSES).sum()))

    for result in runner.results():
        record(result)
        bad = np.flatnonzero(np.isin(result["status"], FAILED_STATUSES))
        if fail_fast and bad.size:
            k = int(bad[0])
            counters["stopped"] = (
                f"row {int(result['rows'][k])}: {RunStatus(int(result['status'][k])).label}: {result['message'][k]}"
            )
            for done in runner.finished():  # the batches that ran with the failing one: none is run twice
                record(done)
            return


def batches(rows: np.ndarray, size: int) -> deque:
    """Rows in consecutive batches of ``size``.

    Parameters
    ----------
    rows : ndarray
        Row indices of the designs to run.
    size : int
        Rows per batch (the last may have fewer).

    Returns
    -------
    collections.deque of ndarray
        The batches, in order.
    """
    return deque(rows[k : k + size] for k in range(0, len(rows), size))
