"""Progress on stderr: a rich progress bar on a terminal, plain lines in logs and pipes.

Sweeps, ensembles, long runs and plots of several runs report through the same three calls:
``start``, ``advance`` and ``close``. What is counted (``designs``, ``figures``) is the ``unit``;
``tally`` shows what was done before this session and what failed (a sweep's; figures are
neither resumed nor counted as failures).
"""

from __future__ import annotations

import time
from typing import Any


class BarProgress:
    """A rich progress bar with ETA (for a terminal).

    Parameters
    ----------
    name : str
        What is in progress, the first word of each line (e.g. the sweep's name).
    stream : file-like
        Where the progress goes (stderr).
    unit : str, optional
        What is counted, in the plural (``designs``, ``figures``).
    tally : bool, optional
        Show what was done before this session and what failed.
    """

    def __init__(self, name: str, stream, unit: str = "designs", tally: bool = True):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._name, self._unit, self._tally = name, unit, tally
        self._bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.percentage:>3.0f}%"),
            *([TextColumn("{task.fields[failed]} failed")] if tally else []),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=Console(file=stream),
            refresh_per_second=4,
        )

    def start(self, total: int, done: int, failed: int, label: str) -> None:
        """Begin: one line saying what is counted, how many and on what.

        Parameters
        ----------
        total : int
            Items in all.
        done : int
            Items done before this session.
        failed : int
            Items that failed so far.
        label : str
            Where the work runs (the executor's description).
        """
        self._bar.start()
        self._bar.console.print(
            f"{self._name}: {total} {self._unit}{f' ({done} done before)' * self._tally} on {label}"
        )
        self._task = self._bar.add_task(self._name, total=total, completed=done, failed=failed)

    def advance(self, done: int, failed: int) -> None:
        """Count more items done.

        Parameters
        ----------
        done : int
            Items done since the last call.
        failed : int
            Items failed so far in all (not since the last call).
        """
        self._bar.update(self._task, advance=done, failed=failed)

    def close(self) -> None:
        """Stop the bar."""
        self._bar.stop()


class LineProgress:
    """Plain progress lines every ``interval`` seconds (for logs and pipes).

    Parameters
    ----------
    name : str
        What is in progress, the first word of each line (e.g. the sweep's name).
    stream : file-like
        Where the progress goes (stderr).
    interval : float, optional
        Least time between two lines, s (the last line comes with :meth:`close`).
    unit : str, optional
        What is counted, in the plural (``designs``, ``figures``).
    tally : bool, optional
        Show what was done before this session and what failed.
    """

    def __init__(self, name: str, stream, interval: float = 10.0, unit: str = "designs", tally: bool = True):
        self._name, self._stream, self._interval = name, stream, interval
        self._unit, self._tally = unit, tally

    def start(self, total: int, done: int, failed: int, label: str) -> None:
        """Begin: one line saying what is counted, how many and on what.

        Parameters
        ----------
        total : int
            Items in all.
        done : int
            Items done before this session.
        failed : int
            Items that failed so far.
        label : str
            Where the work runs (the executor's description).
        """
        self._total, self._done, self._failed, self._first = total, done, failed, done
        self._started = self._last = time.monotonic()
        self._print(f"{self._name}: {total} {self._unit}{f' ({done} done before)' * self._tally} on {label}")

    def advance(self, done: int, failed: int) -> None:
        """Count more items done.

        Parameters
        ----------
        done : int
            Items done since the last call.
        failed : int
            Items failed so far in all (not since the last call).
        """
        self._done += done
        self._failed = failed
        now = time.monotonic()
        if now - self._last >= self._interval:
            self._last = now
            self._print(self._line(now))

    def close(self) -> None:
        """Print the last line: done, failed, rate and ETA."""
        self._print(self._line(time.monotonic()))

    def _line(self, now: float) -> str:
        elapsed = now - self._started
        rate = (self._done - self._first) / elapsed if elapsed > 0 else 0.0
        eta = f"{(self._total - self._done) / rate:.0f} s" if rate > 0 else "?"
        failed = f"{self._failed} failed, " if self._tally else ""
        return (
            f"{self._name}: {self._done}/{self._total} {self._unit} ({100 * self._done / max(self._total, 1):.0f}%), "
            f"{failed}{rate:.1f} {self._unit}/s, ETA {eta}"
        )

    def _print(self, line: str) -> None:
        print(line, file=self._stream, flush=True)


def progress_for(name: str, stream, unit: str = "designs", tally: bool = True):
    """A :class:`BarProgress` when ``stream`` is a terminal, else :class:`LineProgress`, counting ``unit``.

    Parameters
    ----------
    name : str
        What is in progress, the first word of each line (e.g. the sweep's name).
    stream : file-like
        Where the progress goes (stderr).
    unit : str, optional
        What is counted, in the plural (``designs``, ``figures``).
    tally : bool, optional
        Show what was done before this session and what failed.

    Returns
    -------
    BarProgress or LineProgress
        The progress, not started yet.
    """
    if stream.isatty():
        return BarProgress(name, stream, unit, tally)
    return LineProgress(name, stream, unit=unit, tally=tally)


#: A run's progress bar appears only once the run has taken this long (s): short runs stay quiet.
RUN_BAR_AFTER = 2.0
#: The first kernel call (loading its machine code, or compiling it) may take this long (s)
#: before a notice says that it is compiling.
COMPILE_NOTICE_AFTER = 1.5


class RunProgress:
    """Progress of one run for :func:`mlflc.simulation.run_kernel`: called with the simulated
    time reached after each segment; ``compiling()`` is called (from a timer thread) when the
    kernel's first call is still compiling after :data:`COMPILE_NOTICE_AFTER` s, and
    ``building(seconds)`` and ``built(seconds)`` around the kernel's build ahead of time
    (:func:`mlflc.aot.build`).

    A rich bar on ``stream`` when it is a terminal and the run has taken more than
    :data:`RUN_BAR_AFTER` s; nothing otherwise. Each notice is one line, on a terminal or not.

    Parameters
    ----------
    name : str
        The run's name, the first word of each notice.
    duration : float
        The simulated time the run is to reach, s (the bar's total).
    stream : file-like
        Where the progress goes (stderr).
    notices : bool, optional
        Print the notices about compiling and building the kernel.
    """

    def __init__(self, name: str, duration: float, stream, notices: bool = True):
        self._name, self._duration, self._stream, self._notices = name, duration, stream, notices
        self._started = time.monotonic()
        self._bar: Any = None
        self._task: Any = None

    def compiling(self) -> None:
        """Say that the kernel is being compiled for this machine."""
        self._notice("compiling the kernel for this machine (once; a minute or more) …")

    def building(self, compile_seconds: float) -> None:
        """Say that the kernel compiled and that its build ahead of time starts.

        Parameters
        ----------
        compile_seconds : float
            How long numba's compile took, s.
        """
        self._notice(
            f"kernel ready after {compile_seconds:.0f} s; now building it ahead of time into an extension module, "
            "so that later runs start without numba's compiler (once) …"
        )

    def built(self, seconds: float) -> None:
        """Say that the build ahead of time is done.

        Parameters
        ----------
        seconds : float
            How long it took, s.
        """
        self._notice(f"kernel built ahead of time in {seconds:.0f} s")

    def _notice(self, text: str) -> None:
        if self._notices:
            print(f"{self._name}: {text}", file=self._stream, flush=True)

    def __call__(self, simulated: float) -> None:
        if self._bar is None:
            if not self._stream.isatty() or time.monotonic() - self._started < RUN_BAR_AFTER:
                return
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:.0f} / {task.total:.0f} s simulated"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(file=self._stream),
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task(self._name, total=self._duration)
        self._bar.update(self._task, completed=min(simulated, self._duration))

    def close(self) -> None:
        """Remove the bar, if one was shown."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
