"""Where a batch of runs (a sweep's designs, an ensemble's members, stability probes) goes: a local pool of
processes, or a Dask cluster.

Both executors run module-level functions ``fn(work, tasks)`` on batches of tasks: ``work``
is shared by the batches of one base (:meth:`prepare` gives the handle ``submit`` takes: for
Dask, the work sent to every worker once), ``tasks`` is the batch; several bases can be in
flight on one executor at once. A local pool
(one process per core by default) is started once with the kernel loaded and single-threaded
numerics (see :func:`_start_method`); a Dask cluster is an existing scheduler
(``tcp://HOST:PORT``) or a LocalCluster on 127.0.0.1 (``local-dask``), and its workers need
the same mlflc installed.

A local worker that dies takes its pool with it: the caller asks :meth:`lost` what to do and
:meth:`recover` restarts the pool (five times at most); Dask reschedules the batches of a lost
worker itself. Local workers end with their client, however it ends
(:func:`mlflc.batch.workers.init_local_worker`), and closing the executor with ``cancel``
ends them at once, without waiting for the batches they run.
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager, suppress

from .. import __version__
from ..config import ConfigError
from ..storage import raise_if_stopped
from .workers import init_local_worker, warm
from .workers import version as worker_version

#: How often the local pool may be restarted after a worker died.
MAX_RESTARTS = 5
_THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ExecutorError(ConfigError):
    """A Dask scheduler that cannot be used (not installed, unreachable, another mlflc); the message is for the user."""


class WorkersLost(RuntimeError):
    """The local worker processes kept dying; the finished designs stay in the partial file."""


def available_cores() -> int:
    """Cores this process may use (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextmanager
def _single_threaded_environment():
    """Environment for new workers: one numeric thread each, since the pool already uses every core."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    os.environ.update({k: "1" for k in _THREAD_VARIABLES})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _start_method():
    """``fork`` from a client without threads, after loading the kernel once; else ``spawn``.

    Forked workers start at once with the kernel loaded (a spawned one imports mlflc and loads
    the kernel, about half a second; twice that on numba's JIT). Forking is only safe while the client runs
    no other thread; a progress bar's, a Dask client's or a notebook's rule it out, and then
    workers are spawned.
    """
    import multiprocessing
    import threading

    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        warm()
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


class _LocalExecutor:
    """A pool of worker processes, warmed up once (see :func:`_start_method`)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.slots = 2 * workers
        self.label = f"{workers} local process{'es' if workers > 1 else ''}"
        self.generation = 0
        self._pool = self._start()

    def _start(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with _single_threaded_environment():
            before = {p.pid for p in multiprocessing.active_children()}
            pool = ProcessPoolExecutor(
                self.workers,
                mp_context=_start_method(),
                initializer=init_local_worker,
                initargs=(os.getpid(),),
            )
            # One task per worker starts them all now: spawned ones warm up while the client writes the file.
            for _ in range(self.workers):
                pool.submit(worker_version)
        self._processes = [p for p in multiprocessing.active_children() if p.pid not in before]
        return pool

    def prepare(self, work: dict) -> dict:
        return work

    def submit(self, fn, work, tasks):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._pool.submit(fn, work, tasks)
        except BrokenProcessPool:
            # A worker died since the last look; the batches it took down are retried as they report.
            self.recover()
            return self._pool.submit(fn, work, tasks)

    def wait(self, futures, timeout: float):
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)[0]

    def lost(self, exc) -> str | None:
        """``retry`` if the batch was lost with its worker, else None."""
        from concurrent.futures.process import BrokenProcessPool

        return "retry" if isinstance(exc, BrokenProcessPool) else None

    def recover(self) -> None:
        raise_if_stopped()  # the workers were ended because this process is stopping
        if self.generation >= MAX_RESTARTS:
            raise WorkersLost(
                f"the worker processes died {self.generation + 1} times; giving up "
                "(the finished designs stay in the .partial file: --resume continues)"
            )
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._start()
        self.generation += 1

    def close(self, cancel: bool) -> None:
        """Shut the pool down; with ``cancel``, end its workers now (their batches are given up)."""
        if cancel:
            self._pool.shutdown(wait=False, cancel_futures=True)
            for process in self._processes:
                process.kill()
            for process in self._processes:
                process.join(timeout=1.0)
        self._pool.shutdown(wait=True, cancel_futures=cancel)


class _DaskExecutor:
    """An existing Dask distributed cluster, or a LocalCluster on 127.0.0.1 (``local-dask``)."""

    def __init__(self, scheduler: str, workers: int):
        try:
            import distributed
        except ImportError:
            raise ExecutorError("--scheduler needs Dask distributed: pip install 'mlflc[dask]'") from None
        self._distributed = distributed
        self._cluster = None
        self.generation = 0
        try:
            if scheduler == "local-dask":
                with _single_threaded_environment():
                    self._cluster = distributed.LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                    )
                self._client = distributed.Client(self._cluster)
                self.label = f"local Dask cluster of {workers} worker{'s' if workers > 1 else ''}"
            else:
                self._client = distributed.Client(scheduler, timeout="15s")
                self.label = f"Dask cluster at {scheduler}"
            self._client.wait_for_workers(1, timeout=60)
        except (OSError, TimeoutError) as exc:
            self.close(cancel=True)
            raise ExecutorError(f"--scheduler {scheduler}: cannot use the Dask cluster ({exc})") from None
        versions = self._client.run(warm)
        wrong = {address: v for address, v in versions.items() if v != __version__}
        if wrong:
            self.close(cancel=True)
            address, version = next(iter(wrong.items()))
            raise ExecutorError(
                f"--scheduler {scheduler}: worker {address} runs mlflc {version}, this client "
                f"{__version__}; install the same mlflc on every worker"
            )
        self.workers = sum(self._client.nthreads().values())
        self.slots = 2 * self.workers

    def prepare(self, work: dict):
        return self._client.scatter(work, broadcast=True, hash=False)

    def submit(self, fn, work, tasks):
        return self._client.submit(fn, work, tasks, pure=False)

    def wait(self, futures, timeout: float):
        with suppress(TimeoutError):
            self._distributed.wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        return [f for f in futures if f.done()]

    def lost(self, exc) -> str | None:
        # The scheduler already re-ran the batch on other workers; KilledWorker means it lost
        # every worker it tried, so the batch is recorded as failed rather than tried again.
        return "record" if isinstance(exc, self._distributed.KilledWorker) else None

    def recover(self) -> None:
        """Nothing to do: the scheduler replaces lost workers' tasks itself."""

    def close(self, cancel: bool) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """A local process pool (``scheduler`` None) or a Dask executor (``tcp://HOST:PORT`` or ``local-dask``).

    Parameters
    ----------
    workers : int, optional
        Worker processes (default: the cores available to this process).
    scheduler : str, optional
        A Dask scheduler's address ``tcp://HOST:PORT`` (or another of Dask's protocols), or ``local-
        dask``.

    Returns
    -------
    executor
        The local pool or the Dask executor.

    Raises
    ------
    ExecutorError
        For a scheduler that is neither an address nor ``local-dask``.
    """
    workers = workers or available_cores()
    if scheduler is None:
        return _LocalExecutor(workers)
    if scheduler != "local-dask" and not re.match(r"^(tcp|tls|inproc|ucx|ws|wss)://\S+$", scheduler):
        raise ExecutorError(f"--scheduler: expected tcp://HOST:PORT or local-dask, got {scheduler!r}")
    return _DaskExecutor(scheduler, workers)
