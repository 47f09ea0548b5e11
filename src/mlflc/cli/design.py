"""``mlflc design``: what five poles make of the MLFLC's switching surfaces, and what they do not."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..paper import NORMALIZATION
from .app import Command, ExitCode, UserError, Verbosity, app, fail, say, show, text_table

JOINTS = ("θ1 stance", "θ2 torso", "θ3 swing")

_EXAMPLE = """
Example: the Fig. 9 design, with the gains Lemma 3 needs at the start of its walk; the same poles as JSON:

mlflc design --poles "-0.1794,-6+5j,-6-5j,6+5j,6-5j" --config configs/paper/fig09_small_error.yaml

mlflc design --poles "-0.1794,-6+5j,-6-5j,6+5j,6-5j" --json
"""


@app.command("design", cls=Command, epilog=_EXAMPLE)
def design_command(
    poles: str | None = typer.Option(
        None, "--poles", metavar="P1,...,P5", help='Comma-separated poles, e.g. "-0.1794,-6+5j,-6-5j,6+5j,6-5j".'
    ),
    normalization: float = typer.Option(
        NORMALIZATION, "--normalization", metavar="N", help="Divisor of the coefficients (Eq. 30)."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        metavar="FILE",
        help="An experiment: its design (unless --poles), and the gains Lemma 3 needs at its start.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the whole analysis as JSON on stdout."),
):
    """Characteristic polynomial, scaling factors and the sliding motion of a design (Sections V–VI, E4, E19)."""
    from .. import design
    from ..config import ConfigError, load_config

    experiment = None
    try:
        if config is not None:
            try:
                experiment = load_config(config, [f"controller.poles=[{poles}]"] if poles else [])
            except ConfigError as exc:
                raise UserError(str(exc)) from None
            say(f"design: {config.resolve()} ({experiment.name})", Verbosity.VERBOSE)
            parsed = experiment.controller.poles
            matrix = experiment.controller.design_matrix()
            normalization = experiment.controller.normalization
        elif poles is None:
            raise UserError("design: give --poles, or --config with an experiment file")
        else:
            try:
                parsed = design.parse_poles(poles)
                if len(parsed) != 5:
                    raise ValueError(f"five poles are needed, got {len(parsed)}")
                if normalization == 0:
                    raise ValueError("--normalization must be non-zero")
                matrix = design.scaling_factors(parsed, normalization)
            except ValueError as exc:
                raise UserError(f"design: --poles: {exc}") from None
    except UserError as exc:
        fail(str(exc), ExitCode.INVALID)
    coeff = design.characteristic_polynomial(parsed) if parsed is not None else None
    rhp = design.rhp_poles(parsed) if parsed is not None else []
    sliding = design.sliding_motion(matrix)
    lemma = None
    if experiment is not None:
        from ..simulation import lemma3_at

        lemma = lemma3_at(experiment)
    if as_json:
        typer.echo(json.dumps(_as_json(parsed, coeff, matrix, rhp, sliding, lemma, experiment)))
    else:
        _print_text(parsed, coeff, matrix, normalization, rhp, sliding, lemma, experiment)
    _warn(rhp, sliding)


def _warn(rhp, sliding) -> None:
    """What a design's user should know: a shared rate per joint (E19), right-half-plane poles (E4)."""
    from .. import design

    if sliding["shared_rate"] is not None:
        say(
            f"warning: the design reduces to one shared rate per joint: on the switching manifold every "
            f"joint's error decays as ė = −{sliding['shared_rate']:.4g}·e, whatever the complex poles; they only "
            "weight the joints within each surface (E19)"
        )
    if rhp:
        say(
            f"warning: right-half-plane poles {', '.join(design.format_pole(p) for p in rhp)} "
            "(as in the paper; they are not closed-loop poles, E4)"
        )


def _as_json(parsed, coeff, matrix, rhp, sliding, lemma, experiment) -> dict:
    from .. import design
    from ..metrics import json_value

    out = {
        "poles": None if parsed is None else [design.format_pole(p) for p in parsed],
        "char_poly": None if coeff is None else coeff.tolist(),
        "scaling_factors": matrix.tolist(),
        "rhp_poles": [design.format_pole(p) for p in rhp],
        "sliding": {
            "angle_coefficients": sliding["angle_coefficients"].tolist(),
            "rate_coefficients": sliding["rate_coefficients"].tolist(),
            "joint_rates": json_value(sliding["joint_rates"]),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in sliding["sliding_eigenvalues"]],
            "coupling": json_value(sliding["coupling"]),
            "shared_rate": json_value(sliding["shared_rate"]),
        },
    }
    if lemma is not None:
        out["lemma3_at_start"] = {k: json_value(v) for k, v in lemma.items()}
        out["lemma3_at_start"]["gains"] = list(experiment.controller.gains)
        out["lemma3_at_start"]["actuation"] = experiment.controller.actuation
    return out


def _print_text(parsed, coeff, matrix, normalization, rhp, sliding, lemma, experiment) -> None:
    from .. import design

    if parsed is not None:
        terms = " ".join(f"{c:+.6g}·ϑ^{5 - k}" if k < 5 else f"{c:+.6g}" for k, c in enumerate(coeff))
        typer.echo(f"poles:             {', '.join(design.format_pole(p) for p in parsed)}")
        typer.echo(f"characteristic:    {terms}")
    typer.echo(f"scaling factors (÷ {normalization:g}):")
    factors = text_table("", *((column, "right") for column in ("x1", "ẋ1", "x2", "ẋ2", "x3", "ẋ3")))
    for l, row in enumerate(matrix, start=1):
        factors.add_row(f"S{l}", *(f"{v:.5g}" for v in row))
    show(factors)
    typer.echo("coefficients per joint (angle, rate) in each surface:")
    coefficients = text_table("", *((joint, "right") for joint in JOINTS))
    for l in range(3):
        coefficients.add_row(
            f"S{l + 1}",
            *(f"{sliding['angle_coefficients'][l, j]:.4g}, {sliding['rate_coefficients'][l, j]:.4g}" for j in range(3)),
        )
    show(coefficients)
    rates = ", ".join(f"{name} {r:.4g}" for name, r in zip(JOINTS, sliding["joint_rates"]))
    eigen = ", ".join(
        design.format_pole(complex(round(z.real, 6), round(z.imag, 6))) for z in sliding["sliding_eigenvalues"]
    )
    typer.echo(f"on the switching manifold (ė = Λe): decay rate of each joint's own error {rates} 1/s;")
    typer.echo(f"  eigenvalues of Λ {eigen} 1/s; coupling between joints {sliding['coupling']:.3g}")
    if lemma is not None:
        gains = experiment.controller.gains
        typer.echo(
            f"Lemma 3 at the start of {experiment.name} ({experiment.controller.actuation} actuation, E18): "
            f"g_ℓ = {lemma['g_lower']:.4g} s/(kg·m²)"
        )
        for l in range(3):
            typer.echo(
                f"  S{l + 1}: |F_l| = {lemma['drift'][l]:.4g} 1/s, needed gain {lemma['needed_gain'][l]:.5g} N·m, "
                f"G_u = {gains[l]:g} N·m, margin {lemma['margin'][l]:.5g} N·m"
            )
