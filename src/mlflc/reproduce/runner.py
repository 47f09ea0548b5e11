"""Running what the claims need: each experiment once as an ensemble, each stability analysis once.

Member 0 of each ensemble is written as a run (``result.h5``) into a scratch folder, so that
the report's figures are drawn from a representative trajectory by ``mlflc plot``'s own code;
the scratch folder is removed afterwards.
"""

from __future__ import annotations

import platform
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from .claims import Claim, ClaimsFile, load_claims
from .evaluate import ClaimResult, evaluate_claims


class UnknownClaim(ValueError):
    """``--only`` named a claim the file does not have."""


@dataclass
class Reproduction:
    """Everything one ``mlflc reproduce`` measured.

    Attributes
    ----------
    source : str
        The claims file.
    claims : ClaimsFile
        Its content.
    results : list of ClaimResult
    ensembles : dict of str to mlflc.ensemble.EnsembleResult
    stability : dict of str to mlflc.stability.StabilityResult
    experiments : dict of str to mlflc.config.Experiment
        Those that were run, as they were run.
    figures : dict of str to Path
        Figure id → the drawn file (inside the output folder).
    seconds : float
        Wall time of the whole reproduction.
    machine : dict
        ``python`` (its version), ``platform`` and ``cores``: where it ran.
    """

    source: str
    claims: ClaimsFile
    results: list
    ensembles: dict
    stability: dict
    experiments: dict
    figures: dict = field(default_factory=dict)
    seconds: float = 0.0
    machine: dict = field(default_factory=dict)

    @property
    def differing(self) -> list[ClaimResult]:
        """Claims whose verdict differs from the one expected."""
        return [r for r in self.results if not r.as_expected]


def select_claims(claims: ClaimsFile, only) -> list[Claim]:
    """The claims named by ``only`` (all when empty), in the file's order.

    Parameters
    ----------
    claims : ClaimsFile
        The claims file.
    only : sequence of str
        Claim ids (``--only``); empty for all.

    Returns
    -------
    list of Claim
        The claims.

    Raises
    ------
    UnknownClaim
        An id that is not a claim of the file.
    """
    if not only:
        return list(claims.claims)
    ids = [c.id for c in claims.claims]
    unknown = [i for i in only if i not in ids]
    if unknown:
        raise UnknownClaim(f"--only: no claim {', '.join(map(repr, unknown))}; the claims are {', '.join(ids)}")
    return [c for c in claims.claims if c.id in set(only)]


def needed(selected: list[Claim], claims: ClaimsFile) -> tuple[list[str], list[str], list]:
    """The experiments to run as ensembles, those to analyse for stability, and the figures to draw.

    Parameters
    ----------
    selected : list of Claim
        The claims to check.
    claims : ClaimsFile
        The claims file, whose figures are drawn when their experiments run.

    Returns
    -------
    runs : list of str
        Experiments to run as ensembles.
    analyses : list of str
        Experiments to analyse for stability.
    figures : list of FigureSpec
        Figures whose experiments all run.
    """
    runs: list[str] = []
    analyses: list[str] = []
    for claim in selected:
        for check in claim.checks:
            target = analyses if check.kind == "stability" else runs
            for name in check.experiments():
                if name not in target:
                    target.append(name)
    figures = [f for f in claims.figures if all(name in runs for name in f.experiments)]
    return runs, analyses, figures


def reproduce(
    path,
    members: int | None = None,
    only=(),
    out: Path | None = None,
    executor=None,
    progress=None,
) -> Reproduction:
    """Run every experiment the selected claims need and evaluate them.

    Parameters
    ----------
    path : str or Path
        The claims file.
    members : int, optional
        Ensemble size instead of the file's.
    only : sequence of str
        Claim ids (default: all).
    out : Path, optional
        Where the figures go (``OUT/figures/``); None draws none.
    executor : optional
        From :func:`mlflc.batch.make_executor`, for the members and the stability runs.
    progress : callable, optional
        Called with a line of text as each stage starts.

    Raises
    ------
    mlflc.reproduce.ClaimsError
        A bad claims file (nothing has run).
    UnknownClaim
    """
    from ..ensemble import run_simulation_into
    from ..stability import StabilityOptions, analyze
    from ..storage import utc_now

    say = progress or (lambda text: None)
    started = time.perf_counter()
    claims, experiments = load_claims(path, members)
    selected = select_claims(claims, only)
    runs, analyses, figures = needed(selected, claims)
    ensembles, run_files = {}, {}
    with tempfile.TemporaryDirectory(prefix="mlflc-reproduce-") as scratch:
        for name in runs:
            experiment = experiments[name]
            say(f"{name}: {experiment.ensemble.members} members of {experiment.simulation.duration:g} s")
            run_dir, _, _, ensembles[name] = run_simulation_into(
                Path(scratch), experiment, ["mlflc", "reproduce", str(path)], utc_now(), executor=executor
            )
            run_files[name] = run_dir / "result.h5"
        stability = {}
        for name in analyses:
            say(f"{name}: stability of the gait from {claims.stability_members} starts")
            stability[name] = analyze(
                experiments[name], StabilityOptions(members=claims.stability_members), executor=executor, source=name
            )
        results = evaluate_claims(selected, ensembles, stability)
        drawn = {}
        if out is not None and figures:
            from .figures import draw_figures

            say(f"drawing {len(figures)} figures")
            drawn = draw_figures(figures, run_files, Path(out) / "figures")
    machine = {"python": platform.python_version(), "platform": platform.platform(), "cores": _cores(executor)}
    return Reproduction(
        str(path),
        claims,
        results,
        ensembles,
        stability,
        {n: experiments[n] for n in [*runs, *analyses]},
        drawn,
        time.perf_counter() - started,
        machine,
    )


def _cores(executor) -> int:
    from ..batch import available_cores

    return int(getattr(executor, "workers", available_cores()))
