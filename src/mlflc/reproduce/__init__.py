"""``mlflc reproduce``: the paper's claims as data, measured over ensembles, in one report.

=============  ===================================================================
``claims``     the claims file (``configs/paper/claims.yaml``): load and validate
``evaluate``   each check per member, its pass fraction and Wilson interval, verdicts
``runner``     run each experiment the claims need once, as an ensemble
``figures``    the report's figures, drawn by ``mlflc plot``'s own code
``report``     ``report.json`` and, rendered from it alone, ``report.md`` and ``report.html``
=============  ===================================================================

From Python::

    from mlflc import reproduce
    done = reproduce.reproduce("configs/paper/claims.yaml", only=["fig09-walks"])
    [(r.claim.id, r.verdict) for r in done.results]
"""

from .claims import VERDICTS, ClaimsError, load_claims
from .evaluate import CheckResult, ClaimResult, evaluate_claims
from .report import html_page, markdown, report_json, write_report
from .runner import Reproduction, UnknownClaim, reproduce

__all__ = [
    "VERDICTS",
    "CheckResult",
    "ClaimResult",
    "ClaimsError",
    "Reproduction",
    "UnknownClaim",
    "evaluate_claims",
    "html_page",
    "load_claims",
    "markdown",
    "report_json",
    "reproduce",
    "write_report",
]
