"""``mlflc design``: the characteristic polynomial and scaling factors of five poles."""

from __future__ import annotations

import json

import typer

from ..paper import NORMALIZATION
from .app import ExitCode, app, fail


@app.command("design")
def design_command(
    poles: str = typer.Option(..., "--poles", help='Comma-separated poles, e.g. "-0.1794,-6+5j,-6-5j,6+5j,6-5j".'),
    normalization: float = typer.Option(NORMALIZATION, "--normalization", help="Divisor of the coefficients (Eq. 30)."),
    as_json: bool = typer.Option(False, "--json", help="Print {char_poly, scaling_factors, rhp_poles} as JSON."),
):
    """Characteristic polynomial and normalized scaling factors for five poles (Sections V–VI, E4)."""
    from .. import design

    try:
        parsed = design.parse_poles(poles)
        if len(parsed) != 5:
            raise ValueError(f"five poles are needed, got {len(parsed)}")
        if normalization == 0:
            raise ValueError("--normalization must be non-zero")
        coeff = design.characteristic_polynomial(parsed)
        matrix = design.scaling_factors(parsed, normalization)
    except ValueError as exc:
        fail(f"design: --poles: {exc}", ExitCode.INVALID)
    rhp = design.rhp_poles(parsed)
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "char_poly": coeff.tolist(),
                    "scaling_factors": matrix.tolist(),
                    "rhp_poles": [design.format_pole(p) for p in rhp],
                }
            )
        )
        return
    terms = " ".join(f"{c:+.6g}·ϑ^{5 - k}" if k < 5 else f"{c:+.6g}" for k, c in enumerate(coeff))
    typer.echo(f"poles:             {', '.join(design.format_pole(p) for p in parsed)}")
    typer.echo(f"characteristic:    {terms}")
    typer.echo(f"scaling factors (÷ {normalization:g}), columns x1 ẋ1 x2 ẋ2 x3 ẋ3:")
    for l, row in enumerate(matrix, start=1):
        typer.echo(f"  S{l}  " + "  ".join(f"{v:10.5g}" for v in row))
    if rhp:
        typer.echo(
            f"warning: right-half-plane poles {', '.join(design.format_pole(p) for p in rhp)} "
            "(as in the paper; they are not closed-loop poles, E4)",
            err=True,
        )
