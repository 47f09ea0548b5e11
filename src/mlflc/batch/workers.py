"""The worker processes of every batch of runs: the kernel loaded once, and an end with their client.

A local pool's processes start with :func:`init_local_worker`; a Dask worker is checked with
:func:`warm`. Any pool of this package's processes (a sweep's, a plot's) watches its client
(:func:`watch_client`).
"""

from __future__ import annotations

import os
import signal
import threading
import time

from .. import __version__
from ..config import Experiment
from ..storage import remove_unfinished


def warm() -> str:
    """Load the kernel (built ahead of time, or numba's cached code) with a two-step run; returns mlflc's version."""
    from .. import simulation

    simulation.run_experiment(Experiment(name="warmup", simulation={"duration": 2e-4}))
    return __version__


#: How often a local worker checks that its client is alive, s.
PARENT_CHECK_SECONDS = 0.1


def init_local_worker(client_pid: int) -> None:
    """Initializer of a local worker process of the client ``client_pid``.

    Parameters
    ----------
    client_pid : int
        The process id of the client that started the pool.
    """
    # Ctrl-C belongs to the client: it stops the sweep cleanly and the file stays resumable. A
    # forked worker inherits the client's SIGTERM handler; a worker just ends.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    watch_client(client_pid)
    warm()


def watch_client(client_pid: int) -> None:
    """End this worker process once its client ``client_pid`` is gone, however the client ended (SIGKILL included).

    The initializer of every pool of workers (a sweep's, a plot's). A worker outliving its
    client would hold its memory and the client's stdout for good (``mlflc sweep-poles ... |
    cat`` would never end). The files the worker had not finished are removed first.

    Parameters
    ----------
    client_pid : int
        The process id of the client.
    """
    threading.Thread(target=_exit_with_client, args=(client_pid,), daemon=True, name="mlflc-client-watch").start()


def _exit_with_client(client_pid: int) -> None:
    while os.getppid() == client_pid:  # the parent of an orphan changes
        time.sleep(PARENT_CHECK_SECONDS)
    remove_unfinished()
    os._exit(1)


def version() -> str:
    """mlflc's version in this worker: a trivial task, submitted once per worker to start them all.

    Returns
    -------
    str
        ``mlflc.__version__``.
    """
    return __version__
