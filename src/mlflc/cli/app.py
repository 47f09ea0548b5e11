"""The typer application, the exit codes and what every command shares.

Exit codes (all commands):

====  ==========================================================================
0     success; for ``run``: every experiment walked its whole duration
1     anything else went wrong (a bug, a full disk, ...)
2     invalid input: a bad experiment file, override, option or run file
3     ``run``: an experiment fell or diverged (its run directory is still written)
4     ``sweep-poles``: the sweep finished, but some designs failed (or ``--fail-fast`` stopped it)
5     ``run``: an expectation of an experiment failed; ``reproduce``: a verdict differs from
      the one expected
130   interrupted (Ctrl-C); nothing half-written is left looking finished
====  ==========================================================================

Heavy modules are imported inside the commands so that ``mlflc --help`` answers at once.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from enum import IntEnum

import typer


class ExitCode(IntEnum):
    """The documented exit codes of every command."""

    OK = 0
    ERROR = 1
    INVALID = 2
    FELL = 3
    FAILED_DESIGNS = 4
    EXPECTATION = 5
    INTERRUPTED = 130


#: For a batch of runs, the worst code by this order wins.
SEVERITY = {ExitCode.OK: 0, ExitCode.FELL: 1, ExitCode.EXPECTATION: 2, ExitCode.ERROR: 3}

EXIT_CODES_HELP = (
    "Exit codes: 0 success, 1 other error, 2 invalid input, 3 run fell or diverged, "
    "4 sweep finished with failed designs, 5 an expectation or a reproduced verdict differs, 130 interrupted."
)

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Multi-Layer Fuzzy Logic Controller (Tu & Lee 2004) for a three-link biped: run, design, "
    "validate, plot and sweep experiments, and export the controller.",
    epilog=EXIT_CODES_HELP,
)


class UserError(Exception):
    """Invalid input: printed as one line, exit code 2."""


def fail(message: str, code: int) -> None:
    """Print ``message`` on stderr and exit with ``code``."""
    typer.echo(message, err=True)
    raise typer.Exit(code)


@contextmanager
def executor_for(command: str, workers: int | None = None, scheduler: str | None = None):
    """The executor a command's runs go to (a process pool, or the Dask cluster of ``scheduler``
    or ``DASK_SCHEDULER_ADDRESS``), closed with its workers when the block ends. A bad scheduler
    address is exit 2; an unexpected error in the block (a bug, lost workers) becomes one line
    and exit 1 (``MLFLC_DEBUG=1`` shows the traceback instead).
    """
    from ..config import ConfigError
    from ..sweep import make_executor

    try:
        executor = make_executor(workers, scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None)
    except ConfigError as exc:  # a bad --scheduler
        fail(f"{command}: {exc}", ExitCode.INVALID)
    try:
        yield executor
    except (KeyboardInterrupt, typer.Exit):
        raise
    except Exception as exc:
        if os.environ.get("MLFLC_DEBUG"):
            raise
        fail(f"{command}: {type(exc).__name__}: {exc}", ExitCode.ERROR)
    finally:
        executor.close(cancel=True)
