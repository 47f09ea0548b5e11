"""``mlflc reproduce``: every claim of the paper measured over ensembles, in one report."""

from __future__ import annotations

import json
from contextlib import ExitStack
from pathlib import Path

import typer

from .app import (
    SCHEDULER_OPTION,
    WORKERS_OPTION,
    Command,
    ExitCode,
    UserError,
    Verbosity,
    app,
    check_output_file,
    executor_for,
    fail,
    say,
    text_table,
)

DEFAULT_CLAIMS = Path("configs/paper/claims.yaml")
REPORT_FILES = ("report.json", "report.md", "report.html")

_EXAMPLE = """
Example: the whole paper with 16 members per experiment, then two claims with 32:

mlflc reproduce --out reproduction

mlflc reproduce --only fig09-walks --only table2-pi-order --members 32 --out /tmp/repro --junit repro.xml

Exit 0: every claim allows the verdict the claims file expects (one with undecided checks allows
more than one); 5: one does not (a regression or an improvement); 2: a bad claims file or option,
or a report already in --out (nothing run).

stdout: the files written, one a line (--json: the report as JSON); progress and verdicts: stderr.
"""


@app.command("reproduce", cls=Command, epilog=_EXAMPLE)
def reproduce_command(
    claims_file: Path = typer.Argument(DEFAULT_CLAIMS, metavar="[CLAIMS.yaml]", help="The claims file."),
    members: int | None = typer.Option(
        None, "--members", min=1, metavar="N", help="Members of every ensemble (default: the file's, 16)."
    ),
    only: list[str] | None = typer.Option(None, "--only", metavar="ID", help="Only this claim (repeatable)."),
    out: Path = typer.Option(Path("reproduction"), "--out", metavar="DIR", help="Folder of the report."),
    replace: bool = typer.Option(False, "--replace", help="Replace a report already in --out (and --markdown)."),
    markdown_copy: Path | None = typer.Option(
        None, "--markdown", metavar="FILE", help="Also write the markdown report here, figure links relative to it."
    ),
    junit: Path | None = typer.Option(None, "--junit", metavar="FILE", help="JUnit XML: one test case per claim."),
    as_json: bool = typer.Option(False, "--json", help="Print the report's JSON on stdout."),
    workers: int | None = WORKERS_OPTION,
    scheduler: str | None = SCHEDULER_OPTION,
):
    """Run the experiments the paper's claims need as ensembles and say which claims hold.

    Writes DIR/report.json (every number), DIR/report.md and DIR/report.html (rendered from it) and
    DIR/figures/. A claim's checks each hold or not per member; the report gives the share of members
    with its 95 % Wilson interval, and the verdict: holds, partly, does not, or not checkable (and the
    others its undecided checks, those whose interval contains the share they need, allow).
    """
    from ..reproduce import ClaimsError, UnknownClaim, load_claims
    from ..reproduce.runner import select_claims

    with ExitStack() as session:
        try:
            if not claims_file.is_file():
                raise UserError(f"reproduce: no claims file {claims_file}")
            claims, _ = load_claims(claims_file, members)
            select_claims(claims, only or [])
            _check_outputs(out, markdown_copy, junit, replace, session)
        except (UserError, ClaimsError, UnknownClaim) as exc:
            fail(str(exc), ExitCode.INVALID)
        _reproduce(claims_file, members, only or [], out, markdown_copy, junit, as_json, workers, scheduler)


def _reproduce(claims_file, members, only, out, markdown_copy, junit, as_json, workers, scheduler) -> None:
    """Run the claims, write the report and say how it went (the outputs are this process's)."""
    from ..expectations import junit_xml
    from ..reproduce import report_json, reproduce, write_report
    from ..storage import utc_now, write_text

    started = utc_now().isoformat(timespec="seconds")
    with executor_for("reproduce", workers, scheduler) as executor:
        say(f"reproduce: {claims_file.resolve()} on {executor.label}, report into {out.resolve()}", Verbosity.VERBOSE)
        done = reproduce(claims_file, members, only, out, executor, progress=lambda text: say(f"reproduce: {text}"))
    report = report_json(done, started)
    _remove_stale_figures(out, report)
    written = write_report(report, out, markdown_copy) + [out / figure["file"] for figure in report["figures"]]
    if junit is not None:
        cases = [
            {
                "classname": "mlflc reproduce",
                "name": r.claim.id,
                "failure": None
                if r.as_expected
                else f"verdict {' or '.join(map(repr, r.verdicts))}, expected {r.claim.expected!r}: "
                + "; ".join(f"{c.text}: {c.observed}, {c.held}/{c.members}" for c in r.checks),
            }
            for r in done.results
        ]
        written.append(write_text(junit, junit_xml("mlflc reproduce", cases)))
    if as_json:
        typer.echo(json.dumps(report, ensure_ascii=False))
    else:
        for path in written:
            typer.echo(str(path))
    _print_summary(done, out)
    raise typer.Exit(ExitCode.EXPECTATION if done.differing else ExitCode.OK)


def _check_outputs(out: Path, markdown_copy: Path | None, junit: Path | None, replace: bool, session) -> None:
    """Refuse, before anything runs, to write where a report is and --replace was not given, into a
    folder that cannot be written (each is created if missing), or where another reproduce writes;
    the report's outputs are then this process's until ``session`` (an ExitStack) ends."""
    from ..storage import OutputError, OutputLock, check_output_folder

    try:
        check_output_folder(out)
        for option, path in (("--markdown", markdown_copy), ("--junit", junit)):
            if path is not None:
                check_output_file(path, option)
        session.enter_context(OutputLock(out / "report.json", "reproduce"))
    except OutputError as exc:
        raise UserError(f"reproduce: {exc}") from None
    existing = [out / name for name in REPORT_FILES if (out / name).exists()]
    if markdown_copy is not None and markdown_copy.exists():
        existing.append(markdown_copy)
    if existing and not replace:
        raise UserError(f"reproduce: {existing[0]} exists; give --replace to replace the report, or another --out")


def _remove_stale_figures(out: Path, report: dict) -> None:
    """Figures of a replaced report that the new one does not draw (only files that report listed)."""
    old = out / "report.json"
    if not old.is_file():
        return
    try:
        listed = [f["file"] for f in json.loads(old.read_text(encoding="utf-8")).get("figures", [])]
    except (ValueError, TypeError, KeyError):
        return
    keep = {f["file"] for f in report["figures"]}
    for name in listed:
        path = out / name
        if name not in keep and path.parent == out / "figures" and path.is_file():
            path.unlink()


def _print_summary(done, out: Path) -> None:
    from rich.console import Group

    from ..reproduce.report import verdict_text

    table = text_table("claim", "verdict", "expected")
    for r in done.results:
        style = None if r.as_expected else "bold red"
        table.add_row(r.claim.id, verdict_text(r.verdicts), r.claim.expected, style=style)
    differing = done.differing
    summary = f"{len(done.results) - len(differing)} of {len(done.results)} verdicts as expected; report in {out}/"
    say(
        Group(
            f"{len(done.results)} claims, {done.seconds:.0f} s",
            table,
            summary + (f"; differing: {', '.join(r.claim.id for r in differing)}" if differing else ""),
        )
    )
