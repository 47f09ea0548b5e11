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
``reproduce``   ``mlflc reproduce``
==============  ===================================================
"""

from __future__ import annotations

import atexit
import os
import sys

import typer

from . import check, design, export, plot, reproduce, run, stability, sweep  # noqa: F401  (each registers its commands)
from .app import ExitCode, app

__all__ = ["ExitCode", "app", "main"]


def main() -> None:
    """Console entry point: user errors without tracebacks, documented exit codes."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        leave(ExitCode.INTERRUPTED)
    except SystemExit as exc:
        leave(exc.code)
    leave(ExitCode.OK)


def leave(code) -> None:
    """Exit with ``code`` once every file is closed: run the exit handlers, flush, skip the teardown.

    Tearing down the interpreter after the JIT has run (numba's and LLVM's objects) takes a
    quarter of a second, longer than a short run itself; the command has closed its files, so
    the exit handlers and a flush of the standard streams are all that is left to do.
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
