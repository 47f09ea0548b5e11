"""The ``mlflc`` command line: one module per command group, registered on one typer app.

==============  ===================================================
``app``         the application, exit codes, shared helpers
``run``         ``mlflc run`` and ``mlflc validate``
``check``       ``mlflc check``
``design``      ``mlflc design``
``export``      ``mlflc export``
``plot``        ``mlflc plot``
``sweep``       ``mlflc sweep-poles``
``stability``   ``mlflc stability``
``robustness``  ``mlflc robustness``
``reproduce``   ``mlflc reproduce``
==============  ===================================================
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
import sys
import threading
import time
from concurrent.futures import InvalidStateError
from contextlib import suppress

from .. import storage
from . import check, design, export, plot, reproduce, robustness, run, stability, sweep, tune  # noqa: F401  (each registers its commands)
from .app import ExitCode, app

__all__ = ["ExitCode", "app", "main"]

#: The signals that stop a command, and its exit code for each (128 + the signal's number, as shells report).
STOP_SIGNALS: dict[int, ExitCode] = {signal.SIGINT: ExitCode.INTERRUPTED, signal.SIGTERM: ExitCode.TERMINATED}
#: Time a command has to clean up after a stop signal before it exits regardless, s.
STOP_DEADLINE = 0.25
#: Time the worker processes of a stopping command have to remove their unfinished files, s
#: (they get SIGTERM with the first stop signal, SIGKILL after this).
CHILD_GRACE = 0.1
#: Net allocations between two collections of the youngest generation of objects. A command's
#: start-up (imports, numba's registries, the config's models) makes up to about 180,000 objects
#: (``mlflc run``) that live as long as the process; at Python's 700 the collector ran about 260
#: times over them, 0.09 s of a 0.8 s run. Above that count a short command never collects; a long
#: one still collects its reference cycles, each 200,000 allocations.
YOUNG_COLLECTION_THRESHOLD = 200_000
#: The stop signals received so far.
_received: list[int] = []
#: The exit code the command has announced on stderr, once it did.
_told: list[int] = []
#: Held while the exit code is announced (by the main thread or the deadline's).
_announcing = threading.Lock()


def main() -> None:
    """Console entry point: user errors without tracebacks, documented exit codes.

    Ctrl-C (SIGINT) and SIGTERM raise KeyboardInterrupt where the command is, so that it
    removes what it was writing (a sweep keeps its resumable ``.partial``), and the command
    exits with 130 or 143 within :data:`STOP_DEADLINE` whatever it was doing, ending the
    worker processes it forked first. Python acts on a signal between bytecodes, which is why
    the kernel runs in short calls (:data:`mlflc.simulation.SEGMENT_STEPS`).
    """
    gc.set_threshold(YOUNG_COLLECTION_THRESHOLD, *gc.get_threshold()[1:])
    _fill_closed_streams()
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_stop_signal)
    sys.unraisablehook = _unraisable
    threading.excepthook = _thread_exception
    os.register_at_fork(after_in_child=_in_forked_child)
    try:
        app()
    except KeyboardInterrupt:
        _leave_stopped()
    except BrokenPipeError:  # stdout's reader is gone (mlflc ... | head): nothing more to say
        leave(ExitCode.ERROR)
    except SystemExit as exc:
        if _received:
            _leave_stopped()
        leave(exc.code)
    if _received:  # the command lost the KeyboardInterrupt (see mlflc.storage.raise_if_stopped)
        _leave_stopped()
    leave(ExitCode.OK)


def _fill_closed_streams() -> None:
    """Give a standard stream the command was started without (``2>&-``) to /dev/null.

    A closed descriptor 0, 1 or 2 would be the number of the next file opened, and whatever
    is written to that stream (messages, progress, HDF5's and numba's own) would go into a
    result file. Writing to /dev/null instead drops it, as ``2>/dev/null`` would: a closed
    stderr costs no result.
    """
    for fd, name in enumerate(("stdin", "stdout", "stderr")):
        try:
            os.fstat(fd)
        except OSError:
            # The lowest free number, which is ``fd``: the ones below it are open by now.
            os.open(os.devnull, os.O_RDONLY if fd == 0 else os.O_WRONLY)
            if getattr(sys, name) is None:  # Python found it closed at start-up
                setattr(sys, name, open(fd, "r" if fd == 0 else "w", closefd=False))  # noqa: SIM115 (lives as long as the process)


def _on_stop_signal(signum, frame) -> None:
    _received.append(signum)
    storage.request_stop(signum)
    if len(_received) == 1:  # a second signal must not break off the cleanup of the first
        threading.Thread(target=_exit_at_deadline, daemon=True).start()
        _signal_children(signal.SIGTERM)
        raise KeyboardInterrupt


def _unraisable(unraisable) -> None:
    """Python's report of an exception it had to ignore, except the stop signal's KeyboardInterrupt.

    That one was raised inside a destructor or a weak-reference callback; the stop it asks for
    happens anyway (:func:`mlflc.storage.raise_if_stopped`), so its traceback would only alarm.
    """
    if not (_received and isinstance(unraisable.exc_value, KeyboardInterrupt)):
        sys.__unraisablehook__(unraisable)


def _thread_exception(args) -> None:
    """A thread's uncaught exception, except a process pool's complaint that its workers ended on a stop.

    The stop ends the workers (SIGTERM) while the pool's futures are being cancelled; Python 3.11's
    pool then sets an exception on a cancelled future from its management thread, which raises
    ``InvalidStateError`` there (fixed in later Pythons). The stop is what was asked for; the
    traceback would only alarm.
    """
    if not (_received and isinstance(args.exc_value, InvalidStateError)):
        threading.__excepthook__(args)


def _in_forked_child() -> None:
    """Stop signals in a forked worker (a sweep's, a plot pool's): the command's Ctrl-C is its parent's to
    handle; SIGTERM, which the parent sends when it stops, ends the worker at once, without the files it
    was writing (what the parent is writing is the parent's to remove)."""
    _received.clear()
    storage.unfinished.clear()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_forked_child)


def _stop_forked_child(signum, frame) -> None:
    # Not SystemExit: a process pool's worker catches that as its task's outcome and takes the next task.
    storage.remove_unfinished()
    os._exit(ExitCode.TERMINATED)


def _children() -> list:
    """The worker processes this command started (a sweep's, a plot pool's, a local Dask cluster's)."""
    # Not loaded (or still loading, when the signal came): there are none.
    active_children = getattr(sys.modules.get("multiprocessing"), "active_children", None)
    return [] if active_children is None else active_children()


def _signal_children(signum: int) -> None:
    for child in _children():
        with suppress(ProcessLookupError):
            os.kill(child.pid, signum)


def _exit_at_deadline() -> None:
    """Exit once :data:`STOP_DEADLINE` has passed, removing what is unfinished (the cleanup did not end in time)."""
    time.sleep(STOP_DEADLINE)
    _signal_children(signal.SIGKILL)
    storage.remove_unfinished()
    code = _stop_code()
    _announce(code)
    os._exit(code)


def _leave_stopped() -> None:
    until = time.monotonic() + CHILD_GRACE  # for the workers to remove their unfinished files
    for child in _children():
        child.join(max(0.0, until - time.monotonic()))
    _signal_children(signal.SIGKILL)
    storage.remove_unfinished()
    code = _stop_code()
    with suppress(OSError, ValueError):
        sys.stderr.flush()
    _announce(code)
    leave(code)


def _announce(code: int) -> None:
    """A stopped command's last words on stderr, once, whichever thread ends it: how to continue
    (:func:`mlflc.storage.note_when_stopped`), then ``interrupted`` or ``terminated``."""
    with _announcing:
        if _told:
            return
        _told.append(code)
        note = storage.stop_note()
        with suppress(OSError):  # a closed stderr
            os.write(2, (f"{note}\n" if note else "").encode() + f"{_stopped_word(code)}\n".encode())


def _stop_code() -> ExitCode:
    """130 or 143 for the first stop signal; 130 for a KeyboardInterrupt without one (raised by code)."""
    return STOP_SIGNALS.get(_received[0], ExitCode.INTERRUPTED) if _received else ExitCode.INTERRUPTED


def _stopped_word(code: int) -> str:
    return "terminated" if code == ExitCode.TERMINATED else "interrupted"


def leave(code) -> None:
    """Exit with ``code`` once every file is closed: run the exit handlers, flush, skip the teardown.

    Tearing down the interpreter after the JIT has run (numba's and LLVM's objects) takes a
    quarter of a second, longer than a short run itself; the command has closed its files, so
    the exit handlers and a flush of the standard streams are all that is left to do. A
    closed pipe on stdout (``mlflc ... | head``) ends the command with 1, without a traceback.

    Parameters
    ----------
    code : int, str or None
        The exit code; None is 0, a message is printed on stderr and exits 1 (as :class:`SystemExit`
        takes them).
    """
    status = code if isinstance(code, int) else (0 if code is None else 1)
    if not isinstance(code, int) and code is not None:
        print(code, file=sys.stderr)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            status = status or 1
    os._exit(status)
