"""``mlflc export``: the controller as fuzzylite (.fll) and MATLAB (.fis) files, and cascade.json."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import (
    AFTER_SEPARATOR,
    Command,
    ExitCode,
    UserError,
    Verbosity,
    app,
    fail,
    print_written,
    say,
    split_items,
)

#: ``--format`` values and the node formats each writes.
FORMAT_CHOICES = {"fll": ("fll",), "fis": ("fis",), "both": ("fll", "fis")}

_EXAMPLE = """
Example: the Fig. 9 design's controller, from its experiment file or from its poles:

mlflc export configs/paper/fig09_small_error.yaml --out fsc_export

mlflc export --poles "-0.1794,-6+5j,-6-5j,6+5j,6-5j" --gains 1500,1000,1500 --out fsc_export --force

stdout: the files written, one a line (--json: as a JSON list).
"""


def number_list(text: str, option: str) -> list[float]:
    """Comma-separated numbers of an option, e.g. ``--gains 1500,1000,1500``.

    Parameters
    ----------
    text : str
        The option's value.
    option : str
        The option, for the message.

    Returns
    -------
    list of float
        The numbers; empty items are skipped.

    Raises
    ------
    UserError
        An item that is not a number.
    """
    try:
        return [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise UserError(f"export: {option}: expected comma-separated numbers, got {text!r}") from None


def controller_from_options(poles: str, normalization, gains, labels, levels):
    """The controller section the options describe, validated like an experiment file's.

    Parameters
    ----------
    poles : str
        ``--poles``, comma-separated (:func:`mlflc.design.parse_poles`).
    normalization : float or None
        ``--normalization``.
    gains : str or None
        ``--gains``, comma-separated, N·m.
    labels : int or None
        ``--labels``.
    levels : str or None
        ``--levels``, comma-separated.

    Returns
    -------
    mlflc.config.Controller
        The controller; options left out take the section's defaults.

    Raises
    ------
    UserError
        Poles that cannot be read, or what the section's validation refuses.
    """
    from pydantic import ValidationError

    from .. import design
    from ..config import Controller, format_validation_error

    try:
        data: dict = {"poles": design.parse_poles(poles)}
    except ValueError as exc:
        raise UserError(f"export: --poles: {exc}") from None
    if normalization is not None:
        data["normalization"] = normalization
    if gains is not None:
        data["gains"] = number_list(gains, "--gains")
    if labels is not None:
        data["labels"] = labels
    if levels is not None:
        data["output_levels"] = number_list(levels, "--levels")
    try:
        return Controller.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error("export: options", exc)) from None


def controller_from_items(paths: list[str], overrides: list[str]):
    """The controller section of one experiment file with dotted overrides.

    Parameters
    ----------
    paths : list of str
        The experiment files given: exactly one.
    overrides : list of str
        ``KEY=VALUE`` overrides.

    Returns
    -------
    mlflc.config.Controller
        The file's controller section.

    Raises
    ------
    UserError
        Not exactly one file, or a file that does not load.
    """
    from ..config import ConfigError, load_config

    if len(paths) != 1:
        raise UserError(f"export: give one experiment file (CONFIG), got {len(paths)}")
    try:
        return load_config(paths[0], overrides).controller
    except ConfigError as exc:
        raise UserError(str(exc)) from None


@app.command("export", cls=Command, epilog=_EXAMPLE)
def export_command(
    ctx: typer.Context,
    items: list[str] | None = typer.Argument(
        None,
        metavar="[CONFIG] [KEY=VALUE]...",
        help="An experiment file (its controller section is exported), then dotted overrides.",
    ),
    poles: str | None = typer.Option(
        None,
        "--poles",
        metavar="P1,...,P5",
        help='Instead of CONFIG: five comma-separated poles, e.g. "-0.1794,-6+5j,-6-5j,6+5j,6-5j".',
    ),
    normalization: float | None = typer.Option(
        None, "--normalization", metavar="N", help="With --poles: divisor of the coefficients (Eq. 30, default 62.8)."
    ),
    gains: str | None = typer.Option(
        None, "--gains", metavar="G1,G2,G3", help='With --poles: G_u per output, N·m (default "1500,1000,1500").'
    ),
    labels: int | None = typer.Option(
        None, "--labels", metavar="N", help="With --poles: fuzzy sets per FSC input (odd, default 7)."
    ),
    levels: str | None = typer.Option(
        None,
        "--levels",
        metavar="U1,...",
        help="With --poles: the output levels U_-h … U_h, comma-separated (default linear).",
    ),
    fmt: str = typer.Option("both", "--format", metavar="fll|fis|both", help="Node file format(s)."),
    out: Path = typer.Option(..., "--out", metavar="DIR", help="Folder for the files (created if missing)."),
    force: bool = typer.Option(False, "--force", help="Replace files that exist in DIR."),
    as_json: bool = typer.Option(False, "--json", help="Print the list of written files as JSON on stdout."),
):
    """Write the controller for fuzzylite and MATLAB: DIR/fsc.fll, DIR/fsc.fis and DIR/cascade.json.

    fsc.fll and fsc.fis hold one Fuzzy Suction Controller (Fig. 3, E10), shared by every FSC of the cascade.

    cascade.json wires them (Fig. 4): the 3 x 6 scaling factors, the gains G_u, the sign u_l = -G_l,u Γ_l.

    Nothing is overwritten without --force.
    """
    items = items or []
    paths, overrides = split_items(items, ctx.meta[AFTER_SEPARATOR])
    pole_options = {"--normalization": normalization, "--gains": gains, "--labels": labels, "--levels": levels}
    options_given = [name for name, value in pole_options.items() if value is not None]
    try:
        if fmt not in FORMAT_CHOICES:
            raise UserError(f"export: --format: expected one of {', '.join(FORMAT_CHOICES)}, got {fmt!r}")
        if out.exists() and not out.is_dir():
            raise UserError(f"export: --out {out}: exists and is not a folder")
        if poles is not None:
            if items:
                raise UserError("export: give either CONFIG (with controller.* overrides) or --poles, not both")
            controller = controller_from_options(poles, normalization, gains, labels, levels)
        else:
            if options_given:
                raise UserError(f"export: {options_given[0]} goes with --poles; with CONFIG use controller.* overrides")
            if not items:
                raise UserError("export: give an experiment file (CONFIG) or --poles")
            controller = controller_from_items(paths, overrides)
    except UserError as exc:
        fail(str(exc), ExitCode.INVALID)
    source = f"poles {poles}" if poles is not None else Path(paths[0]).resolve()
    say(f"export: the controller of {source} into {out.resolve()}", Verbosity.VERBOSE)

    from ..export import export_controller
    from ..storage import OutputError, check_output_folder, storage_reason

    try:
        check_output_folder(out)
        written = export_controller(
            out,
            controller.design_matrix(),
            controller.gains,
            controller.labels,
            controller.output_levels,
            FORMAT_CHOICES[fmt],
            poles=controller.poles,
            normalization=None if controller.poles is None else controller.normalization,
            force=force,
        )
    except (OutputError, FileExistsError, ValueError) as exc:
        fail(f"export: {exc}", ExitCode.INVALID)
    except OSError as exc:  # a full disk
        fail(f"export: cannot write into {out} ({storage_reason(exc)}); nothing was written", ExitCode.ERROR)
    print_written(written, as_json)
