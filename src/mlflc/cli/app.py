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
130   interrupted (Ctrl-C, SIGINT); nothing half-written is left looking finished
143   terminated (SIGTERM); as for 130
====  ==========================================================================

Streams, the same for every command: stdout carries data only (``--json`` output, the tables
and analyses a command is asked for, the paths of the files it wrote, one a line); every message
for a human (progress, summaries, warnings, errors) goes to stderr through :func:`say` or
:func:`fail`, so ``--quiet`` leaves only the errors there and ``--verbose`` adds detail.

Heavy modules are imported inside the commands so that ``mlflc --help`` answers at once.
"""

from __future__ import annotations

import inspect
import json
import os
import re
import sys
import warnings
from contextlib import contextmanager
from enum import IntEnum
from pathlib import Path

import typer
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

from .. import __version__


class ExitCode(IntEnum):
    """The documented exit codes of every command."""

    OK = 0
    ERROR = 1
    INVALID = 2
    FELL = 3
    FAILED_DESIGNS = 4
    EXPECTATION = 5
    INTERRUPTED = 130
    TERMINATED = 143


#: Most worker processes of one command (``--workers``): each is a Python process with the kernel
#: loaded, so memory bounds them long before cores do.
MAX_WORKERS = 256
#: ``--workers`` and ``--scheduler`` of the commands that run their walks on an executor (:func:`executor_for`).
WORKERS_OPTION = typer.Option(
    None, "--workers", min=1, max=MAX_WORKERS, metavar="N", help="Worker processes (default: one per core)."
)
SCHEDULER_OPTION = typer.Option(
    None, "--scheduler", metavar="ADDR", help="tcp://HOST:PORT of a Dask scheduler, or local-dask."
)

#: For a batch of runs, the worst code by this order wins.
SEVERITY = {ExitCode.OK: 0, ExitCode.FELL: 1, ExitCode.EXPECTATION: 2, ExitCode.ERROR: 3}

EXIT_CODES_HELP = (
    "Exit codes: 0 success, 1 other error, 2 invalid input, 3 run fell or diverged, "
    "4 sweep finished with failed designs, 5 an expectation or a reproduced verdict differs, "
    "130 interrupted (Ctrl-C), 143 terminated (SIGTERM)."
)

#: The options of ``mlflc`` itself that may also follow the command (``mlflc run -q ...``).
GLOBAL_FLAGS = ("--quiet", "-q", "--verbose", "-v")


class Application(TyperGroup):
    """The ``mlflc`` group: its :data:`GLOBAL_FLAGS` may come after the command's name too."""

    def parse_args(self, ctx, args):
        """Parse the command line with the global flags moved before the command (:func:`lift_global_flags`).

        Parameters
        ----------
        ctx : click.Context
            The invocation's context.
        args : list of str
            The arguments after ``mlflc``.

        Returns
        -------
        list of str
            What click's parser leaves over, as :meth:`click.Group.parse_args` returns it.
        """
        return super().parse_args(ctx, lift_global_flags(args, self.commands))

    def get_params(self, ctx):
        """The group's parameters, without typer's type names in the help (:func:`without_type_names`).

        Parameters
        ----------
        ctx : click.Context
            The invocation's context.

        Returns
        -------
        list of click.Parameter
            The parameters.
        """
        return without_type_names(super().get_params(ctx))


def lift_global_flags(args: list[str], commands) -> list[str]:
    """``args`` with the :data:`GLOBAL_FLAGS` given after the command (before any ``--``) moved before it.

    The command is the first argument that is not an option, if it is one of ``commands``; no
    command has an option of those names, so each of them after it is the global one.

    Parameters
    ----------
    args : list of str
        The arguments after ``mlflc``.
    commands : collection of str
        The names of the commands.

    Returns
    -------
    list of str
        The arguments, reordered.
    """
    at = next((k for k, arg in enumerate(args) if not arg.startswith("-")), None)
    if at is None or args[at] not in commands:
        return args
    end = args.index("--", at) if "--" in args[at:] else len(args)
    tail = args[at + 1 : end]
    lifted = [arg for arg in tail if arg in GLOBAL_FLAGS]
    return [*args[:at], *lifted, args[at], *(arg for arg in tail if arg not in GLOBAL_FLAGS), *args[end:]]


app = typer.Typer(
    cls=Application,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Multi-Layer Fuzzy Logic Controller (Tu & Lee 2004) for a three-link biped: run, design, "
    "validate, plot and sweep experiments, and export the controller.",
    epilog=EXIT_CODES_HELP,
)


#: Key of ``ctx.meta``: how many of a command's arguments came after ``--`` (see :class:`Command`).
AFTER_SEPARATOR = "mlflc.after_separator"


class Command(TyperCommand):
    """Every ``mlflc`` command.

    Its help shows each paragraph of its docstring and epilog as one line (typer's rich rendering
    keeps their line breaks; a line that ends in a shell's continuation, ``\\``, stays) and each
    value by its metavar alone (:func:`without_type_names`). It records how many of its arguments
    came after ``--``: a command of experiment files takes those as files whatever they look like
    (see :func:`split_items`).

    Parameters
    ----------
    *args
        Passed to typer's command.
    **kwargs
        Passed to typer's command.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.help = unwrap(self.help)
        self.epilog = unwrap(self.epilog)

    def get_params(self, ctx):
        """The command's parameters, without typer's type names in the help (:func:`without_type_names`).

        Parameters
        ----------
        ctx : click.Context
            The invocation's context.

        Returns
        -------
        list of click.Parameter
            The parameters.
        """
        return without_type_names(super().get_params(ctx))

    def parse_args(self, ctx, args):
        """Parse the arguments, recording in ``ctx.meta`` how many came after ``--``.

        Parameters
        ----------
        ctx : click.Context
            The invocation's context.
        args : list of str
            The command's arguments.

        Returns
        -------
        list of str
            What click's parser leaves over.
        """
        ctx.meta[AFTER_SEPARATOR] = len(args) - 1 - args.index("--") if "--" in args else 0
        return super().parse_args(ctx, args)


class _Argument(TyperArgument):
    """An argument whose help shows its metavar alone (typer adds its Python type, ``<list[str]>``)."""

    def display_type_rich(self, ctx):
        return None


class _Option(TyperOption):
    """An option whose help shows its metavar, and nothing for a flag (typer shows ``<bool>``)."""

    def display_type_rich(self, ctx):
        return None if self.is_flag else super().display_type_rich(ctx)


def without_type_names(params: list) -> list:
    """``params``, each made to leave typer's Python type names out of the help.

    Parameters
    ----------
    params : list of click.Parameter
        A command's parameters, changed in place.

    Returns
    -------
    list of click.Parameter
        ``params``.
    """
    for param in params:
        if type(param) is TyperArgument:
            param.__class__ = _Argument
        elif type(param) is TyperOption:
            param.__class__ = _Option
    return params


def unwrap(text: str | None) -> str | None:
    """``text`` with the line breaks inside each paragraph made spaces, except after a ``\\``.

    Parameters
    ----------
    text : str or None
        A help text or epilog.

    Returns
    -------
    str or None
        The text, dedented, one line per paragraph.
    """
    if not text:
        return text
    paragraphs = inspect.cleandoc(text).split("\n\n")
    return "\n\n".join(re.sub(r"(?<!\\)\n", " ", paragraph) for paragraph in paragraphs)


def split_items(items: list[str], after_separator: int = 0) -> tuple[list[str], list[str]]:
    """The (paths, overrides) among a command's ``CONFIG... [KEY=VALUE]...`` arguments.

    An item is a path when it names an existing file or folder, is one of the last
    ``after_separator`` items (those after ``--``), has no ``=``, or has a ``/`` before its first
    ``=`` (a key never does: ``./speed=fast.yaml`` is a file); every other item is an override.

    Parameters
    ----------
    items : list of str
        The command's positional arguments.
    after_separator : int, optional
        How many of them came after ``--``.

    Returns
    -------
    paths, overrides : list of str
        The items, in their order.
    """
    first_after = len(items) - after_separator
    paths, overrides = [], []
    for k, item in enumerate(items):
        key, is_pair, _ = item.partition("=")
        if k >= first_after or not is_pair or "/" in key or os.sep in key or os.path.exists(item):
            paths.append(item)
        else:
            overrides.append(item)
    return paths, overrides


class UserError(Exception):
    """Invalid input: printed as one line, exit code 2."""


def fail(message: str, code: int) -> None:
    """Print ``message`` on stderr and exit with ``code``.

    Parameters
    ----------
    message : str
        The message.
    code : int
        The exit code (:class:`ExitCode`).

    Raises
    ------
    typer.Exit
        Always.
    """
    typer.echo(message, err=True)
    raise typer.Exit(code)


def check_output_file(path, option: str) -> None:
    """Refuse, before any work, a file option (``--junit FILE``) that names a folder or whose folder
    cannot be written (that folder is created if missing).

    Parameters
    ----------
    path : str or pathlib.Path
        The file the option names.
    option : str
        The option, for the message.

    Raises
    ------
    mlflc.storage.OutputError
        With one line naming the option and the path.
    """
    from ..storage import OutputError, check_output_folder

    path = Path(path)
    if path.name in ("", "..") or path.is_dir():  # Path("") is "."
        raise OutputError(f"{option} {path}: is a folder, not a file")
    check_output_folder(path.parent, f"the folder of {option}")


@contextmanager
def executor_for(command: str, workers: int | None = None, scheduler: str | None = None):
    """The executor a command's runs go to (a process pool, or the Dask cluster of ``scheduler``
    or ``DASK_SCHEDULER_ADDRESS``), closed with its workers when the block ends. A bad scheduler
    address is exit 2; an unexpected error in the block (a bug, lost workers) becomes one line
    and exit 1 (``MLFLC_DEBUG=1`` shows the traceback instead).

    Parameters
    ----------
    command : str
        The command's name, for the messages.
    workers : int, optional
        Worker processes (default: the cores available).
    scheduler : str, optional
        A Dask scheduler's address, or ``local-dask``.
    """
    from ..batch import make_executor
    from ..config import ConfigError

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


class Verbosity(IntEnum):
    """How much the commands say on stderr (errors are always printed)."""

    QUIET = 0
    NORMAL = 1
    VERBOSE = 2


#: Set by the global ``--quiet`` / ``--verbose`` options for the command that runs.
verbosity = Verbosity.NORMAL


def says(level: Verbosity = Verbosity.NORMAL) -> bool:
    """Whether messages of ``level`` are printed (progress, for one, is not drawn under ``--quiet``).

    Parameters
    ----------
    level : Verbosity, optional
        The level of a message.

    Returns
    -------
    bool
        True when the verbosity is at least ``level``.
    """
    return verbosity >= level


def say(message, level: Verbosity = Verbosity.NORMAL) -> None:
    """Print a message for a human (text, or a rich table) on stderr when the verbosity is at least ``level``.

    Parameters
    ----------
    message : str or rich renderable
        What to print.
    level : Verbosity, optional
        The least verbosity at which it is printed.
    """
    if not says(level):
        return
    if isinstance(message, str):
        typer.echo(message, err=True)
    else:
        show(message, err=True)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning of the library (a kernel not built ahead of time, say) as the command's own, one line."""
    say(f"warning: {message}")


def print_written(paths, as_json: bool) -> None:
    """The paths a command wrote, on stdout: one a line, or with ``--json`` one JSON list.

    Parameters
    ----------
    paths : iterable of pathlib.Path
        The files written.
    as_json : bool
        Print one JSON list instead of lines.
    """
    if as_json:
        typer.echo(json.dumps([str(path) for path in paths]))
    else:
        for path in paths:
            typer.echo(str(path))


def show(renderable, err: bool = False) -> None:
    """Print a rich renderable (a table) on stdout (``err``: stderr), its text as given (no markup).

    On a terminal with rich's colours and the terminal's width; in a pipe or a file as plain lines
    that are never wrapped and carry no trailing blanks.

    Parameters
    ----------
    renderable : rich renderable
        What to print (a table).
    err : bool, optional
        Print on stderr instead of stdout.
    """
    from rich.console import Console

    stream = sys.stderr if err else sys.stdout
    if stream.isatty():
        Console(file=stream, markup=False, emoji=False, highlight=False).print(renderable)
        return
    plain = Console(file=stream, markup=False, emoji=False, highlight=False, width=PLAIN_WIDTH, color_system=None)
    with plain.capture() as captured:
        plain.print(renderable)
    stream.write("".join(line.rstrip() + "\n" for line in captured.get().splitlines()))


#: Line width of the plain text of :func:`show`: wide enough never to wrap a table row.
PLAIN_WIDTH = 10_000


def text_table(*columns: str | tuple[str, str]):
    """A rich table in the style of every command: a header, a rule under it, no frame.

    ``columns`` are headers, or (header, justify) pairs.

    Parameters
    ----------
    *columns : str or (str, str)
        Each column's header, or its header and justification (``left``, ``right``, ``center``).

    Returns
    -------
    rich.table.Table
        The empty table.
    """
    from rich import box
    from rich.table import Table

    table = Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False)
    for column in columns:
        header, justify = (column, "left") if isinstance(column, str) else column
        table.add_column(header, justify=justify)  # type: ignore[arg-type]
    return table


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"mlflc {__version__}")
        raise typer.Exit(ExitCode.OK)


@app.callback(invoke_without_command=True)
def global_options(
    ctx: typer.Context,
    version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only errors on stderr: no progress, summaries, warnings."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="More on stderr: resolved paths, workers, timings."),
) -> None:
    """Set the verbosity of the command that follows; without a command, print the help."""
    global verbosity
    if quiet and verbose:
        fail("mlflc: give --quiet or --verbose, not both", ExitCode.INVALID)
    verbosity = Verbosity.QUIET if quiet else Verbosity.VERBOSE if verbose else Verbosity.NORMAL
    warnings.showwarning = _show_warning
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(ExitCode.OK)
