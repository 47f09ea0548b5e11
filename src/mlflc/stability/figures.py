"""The guide's stability figures: both paper designs analysed and written as one markdown page.

``make stability`` runs ``python -m mlflc.stability.figures docs/stability.md``: :func:`analyze`
on :data:`DESIGNS` with :data:`OPTIONS` (what the guide's "Gait stability" page says it
measured), and :func:`markdown` of the results. The guide quotes that page instead of numbers
typed by hand; ``docs/reproduction.md`` (``make reproduce``) measures Fig. 9's multipliers the
same way (the same seed, members and estimators).
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

from ..config import load_config
from ..storage import atomic_write
from .analysis import StabilityResult, analyze, complex_text, threshold_text, vector_text
from .options import PushOptions, StabilityOptions, parse_basin

#: The paper's two designs, by their experiment files in :data:`PAPER_CONFIGS` (from the checkout's root).
PAPER_CONFIGS = Path("configs/paper")
DESIGNS = ("fig09_small_error", "fig07_large_error")
#: Defaults plus every disturbance search and a basin slice over θ1 and θ̇1.
OPTIONS = StabilityOptions(
    push=PushOptions(),
    payload=True,
    touchdown_force=True,
    basin=parse_basin("theta1,theta1_rate", "-20:20:21,-300:300:21"),
)


def command_options(options: StabilityOptions) -> str:
    """The ``mlflc stability`` options of ``options``' disturbance searches and basin slice.

    Parameters
    ----------
    options : StabilityOptions
        The options of an analysis.

    Returns
    -------
    str
        ``--push``, ``--payload``, ``--touchdown-force``, ``--basin`` and ``--basin-range`` as the
        analysis used them, separated by spaces.
    """
    words = [name for name, on in (("--push", options.push), ("--payload", options.payload)) if on]
    words += ["--touchdown-force"] if options.touchdown_force else []
    if options.basin is not None:
        x, y = options.basin.x, options.basin.y
        words.append(f"--basin {x.component},{y.component}")
        words.append(f"--basin-range={x.low:g}:{x.high:g}:{x.count},{y.low:g}:{y.high:g}:{y.count}")
    return " ".join(words)


def markdown(results: list[StabilityResult], seconds: float) -> str:
    """A page with one column per design: what :meth:`StabilityResult.summary_text` prints, as a table.

    Parameters
    ----------
    results : list of StabilityResult
        One analysis per design, in the columns' order.
    seconds : float
        Wall time of all the analyses, s, stated on the page.

    Returns
    -------
    str
        The Markdown page.
    """
    rows: list[tuple[str, list[str]]] = []

    def row(label: str, cell) -> None:
        rows.append((label, [cell(r) for r in results]))

    def multipliers(m) -> str:
        return ", ".join(complex_text(v) for v in m.values[:-1])

    row("verdict", lambda r: f"**{r.verdict}**")
    row("fixed point x* (θ1, θ2, θ3 rad; θ̇1, θ̇2, θ̇3 rad/s)", lambda r: vector_text(r.fixed_point.x))
    row("roughness ρ of P (rad, rad/s)", lambda r: vector_text(r.unit, 2))
    row("the walk's own scatter (rad, rad/s)", lambda r: vector_text(r.scatter, 2))
    row("multipliers, least squares", lambda r: multipliers(r.multipliers_fit))
    row("max \\|λ\\|, least squares", lambda r: r.multipliers_fit.describe())
    row("multipliers, finite differences", lambda r: multipliers(r.multipliers_fd))
    row("max \\|λ\\|, finite differences", lambda r: r.multipliers_fd.describe())
    row(
        "sub-ensembles' spread over their scatter's: least squares, finite differences",
        lambda r: f"{r.fit.excess_spread:.2f}, {r.fd.excess_spread:.2f}",
    )
    row(
        "spread: \\|Δ max \\|λ\\|\\|; paired multipliers; ‖J_fd − J_fit‖/‖J_fit‖",
        lambda r: f"{r.spread['max_modulus']:.3f}; {r.spread['eigenvalues']:.3f}; {r.spread['matrix']:.2f}",
    )
    row(
        "fit residual (in ρ, per component); R²",
        lambda r: f"{min(r.fit.residual):.2f}–{max(r.fit.residual):.2f}; {r.fit.explained:.2f}",
    )
    row("largest one-step gain (singular value, in ρ)", lambda r: f"{r.multipliers_fit.largest_gain:.2f}")
    row(
        "decay, RMS gain k = 1, 2, 3: predicted",
        lambda r: ", ".join(f"{p:.3f} ± {s:.3f}" for p, s in zip(r.decay.predicted, r.decay.predicted_sd)),
    )
    row(
        "observed (continuous walks)",
        lambda r: ", ".join(f"{o:.3f} ± {s:.3f}" for o, s in zip(r.decay.observed, r.decay.observed_sd)),
    )
    if all(r.push is not None for r in results):
        row("push forward", lambda r: threshold_text(r.push.forward, "N·s"))
        row("push backward", lambda r: threshold_text(r.push.backward, "N·s"))
    for label, attribute in (("largest extra payload", "payload"), ("largest touchdown force", "touchdown_force")):
        if all(getattr(r, attribute) is not None for r in results):
            row(label, lambda r, a=attribute: threshold_text(getattr(r, a), "kg"))
    if all(r.basin is not None for r in results):
        row(
            "basin slice: converge, off the cycle, fall",
            lambda r: ", ".join(str(v) for v in r.basin.counts().values()),
        )
    row("walks, time", lambda r: f"{r.runs} walks in {r.elapsed:.0f} s on {r.executor}")
    names = [r.experiment.name for r in results]
    lines = [
        "# Gait stability of the paper's designs",
        "",
        "Written by `make stability` (`python -m mlflc.stability.figures docs/stability.md`); do not edit.",
        f"Each column is `mlflc stability {PAPER_CONFIGS}/NAME.yaml {command_options(OPTIONS)}`",
        f"(seed {OPTIONS.seed}, {OPTIONS.members} members), {seconds:.0f} s in all on {platform.machine()}",
        f"with Python {platform.python_version()}. E22 of `docs/paper-notes.md` defines every number.",
        "",
        "| | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    return "\n".join(lines) + "\n"


def main(arguments: list[str]) -> int:
    """``python -m mlflc.stability.figures OUT.md``: analyse both designs and write the page.

    Parameters
    ----------
    arguments : list of str
        The command line after the program's name: one path ending in ``.md``.

    Returns
    -------
    int
        The exit code: 0 when written, 2 for a wrong command line.
    """
    from ..batch import make_executor

    if len(arguments) != 1 or not arguments[0].endswith(".md"):
        print("usage: python -m mlflc.stability.figures OUT.md", file=sys.stderr)
        return 2
    started = time.perf_counter()
    executor = make_executor()
    try:
        results = []
        for name in DESIGNS:
            print(f"stability: {name} ...", file=sys.stderr, flush=True)
            results.append(analyze(load_config(PAPER_CONFIGS / f"{name}.yaml"), OPTIONS, executor, source=name))
    finally:
        executor.close(cancel=True)
    out = Path(arguments[0])
    with atomic_write(out) as tmp:
        tmp.write_text(markdown(results, time.perf_counter() - started))
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
