"""The ``mlflc`` command line: one module per command group, registered on one typer app.

==============  ===================================================
``app``         the application, exit codes, shared helpers
``run``         ``mlflc run`` and ``mlflc validate``
``design``      ``mlflc design``
``plot``        ``mlflc plot``
``sweep``       ``mlflc sweep-poles``
``stability``   ``mlflc stability``
==============  ===================================================
"""

from __future__ import annotations

import sys

import typer

from . import design, plot, run, stability, sweep  # noqa: F401  (each registers its commands)
from .app import ExitCode, app

__all__ = ["ExitCode", "app", "main"]


def main() -> None:
    """Console entry point: user errors without tracebacks, documented exit codes."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(ExitCode.INTERRUPTED)
