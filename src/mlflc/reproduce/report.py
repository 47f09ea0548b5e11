"""The reproduction report: ``report.json`` holds every number; ``report.md`` and ``report.html``
are rendered from it alone, so that a stored JSON regenerates both exactly.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

from .. import __version__
from .claims import VERDICT_MARKS, VERDICTS

#: ``kind`` of a report file.
KIND = "mlflc-reproduction"
#: Metrics summarized per experiment in the report (median [IQR] over members).
SUMMARY_METRICS = ("absolute_index", "performance_index", "rms_error_deg", "max_error_deg", "steps")


def report_json(reproduction, created: str) -> dict:
    """The report of a :class:`~mlflc.reproduce.runner.Reproduction` as JSON-ready data.

    Parameters
    ----------
    reproduction : Reproduction
        What ``mlflc reproduce`` measured.
    created : str
        When, as ISO 8601 text in UTC.

    Returns
    -------
    dict
        The summary, the claims with their checks, the experiments and the figures.
    """
    from ..metrics import json_value

    results = reproduction.results
    counts = {v: sum(r.verdict == v for r in results) for v in VERDICTS}
    claims_dir = Path(reproduction.source).parent
    experiments = {}
    for name, experiment in reproduction.experiments.items():
        spec = reproduction.claims.experiments[name]
        entry = {
            "config": str(claims_dir / spec.config),
            "set": spec.settings,
            "members": experiment.ensemble.members,
            "duration_s": experiment.simulation.duration,
            "command": _command(claims_dir / spec.config, experiment.ensemble.members, spec.settings),
        }
        ensemble = reproduction.ensembles.get(name)
        if ensemble is not None:
            entry["walked"] = ensemble.walked
            entry["summary"] = {m: {k: json_value(v) for k, v in ensemble.summary(m).items()} for m in SUMMARY_METRICS}
        experiments[name] = entry
    figures = []
    for spec in reproduction.claims.figures:
        if spec.id in reproduction.figures:
            claims_using = [
                r.claim.id
                for r in results
                if any(n in spec.experiments for c in r.claim.checks for n in c.experiments())
            ]
            figures.append(
                {
                    "id": spec.id,
                    "kind": spec.kind,
                    "experiments": spec.experiments,
                    "paper": spec.paper,
                    "caption": spec.caption,
                    "file": f"figures/{spec.id}.png",
                    "claims": claims_using,
                }
            )
    return {
        "kind": KIND,
        "mlflc_version": __version__,
        "claims_file": reproduction.source,
        "created_utc": created,
        "seconds": round(reproduction.seconds, 1),
        "machine": reproduction.machine,
        "summary": {
            "claims": len(results),
            "verdicts": counts,
            "as_expected": sum(r.as_expected for r in results),
            "undecided": sum(len(r.verdicts) > 1 for r in results),
            "differing": [r.claim.id for r in reproduction.differing],
        },
        "experiments": experiments,
        "claims": [r.as_json() for r in results],
        "figures": figures,
    }


def _command(config: Path, members: int, settings: dict) -> str:
    import shlex

    import yaml

    overrides = [
        f"{k}={yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}"
        for k, v in settings.items()
    ]
    return shlex.join(["mlflc", "run", str(config), "--members", str(members), *overrides])


def _cell(text: str) -> str:
    """Text for a markdown table cell: pipes escaped, line breaks as <br>."""
    return str(text).replace("|", "\\|").replace("\n", "<br>")


def _check_line(check: dict) -> str:
    low, high = check["interval"]
    mark = "✓" if check["passed"] else "✗"
    share = f"{check['held']}/{check['members']}"
    interval = f" (95 % {low:.2f}–{high:.2f})" if check["members"] > 1 else ""
    need = f", needs {check['required']:.0%}" if check["members"] > 1 and check["required"] < 1 else ""
    undecided = "" if check["decided"] else ": undecided"
    return f"{mark} {check['check']}: {check['observed']}; holds {share}{interval}{need}{undecided}"


def verdict_text(verdicts: list[str]) -> str:
    """A claim's verdict as the report and ``mlflc reproduce``'s table write it: the measured one,
    then those its undecided checks also allow (:attr:`mlflc.reproduce.ClaimResult.verdicts`).

    Parameters
    ----------
    verdicts : list of str
        The measured verdict first, then those still allowed.

    Returns
    -------
    str
        Its mark, the verdict, and the others in parentheses.
    """
    text = f"{VERDICT_MARKS[verdicts[0]]} {verdicts[0]}"
    if len(verdicts) > 1:
        text += f" (undecided: or {' or '.join(verdicts[1:])})"
    return text


def _verdict_text(claim: dict) -> str:
    text = verdict_text(claim["verdicts"])
    if not claim["as_expected"]:
        text += f" (expected {claim['expected']})"
    return text


def _summary_line(s: dict) -> str:
    counts = ", ".join(f"{n} {v}" for v, n in s["verdicts"].items() if n)
    undecided = f", {s['undecided']} of them undecided at this ensemble size" if s["undecided"] else ""
    return f"{s['claims']} claims: {counts}{undecided}. {s['as_expected']} of {s['claims']} as expected"


def markdown(report: dict, figure_prefix: str = "") -> str:
    """``report.md`` from the report's JSON; figures are linked as ``figure_prefix + file``.

    Parameters
    ----------
    report : dict
        The report's JSON data (:func:`report_json`).
    figure_prefix : str, optional
        Prefix of the figures' links (their folder relative to the page).

    Returns
    -------
    str
        The Markdown page.
    """
    s = report["summary"]
    lines = [
        "# Reproduction of Tu & Lee (2004) by mlflc",
        "",
        f"Generated by `mlflc reproduce {report['claims_file']}` (mlflc {report['mlflc_version']}, "
        f"{report['created_utc']}, {report['seconds']:g} s on {report['machine']['cores']} cores); "
        "do not edit: `make reproduce` writes it again.",
        "",
        "Every claim of the paper's Sections V–VII that a run can test is checked on ensembles of "
        "perturbed starts (the closed loop is chaotic at the scale of rounding, so one run is a "
        "sample). A check holds or not per member; it passes when it holds for the share of "
        "members it needs, and the 95 % Wilson interval says how sure that share is. A claim "
        "holds when every check passes, does not when none does, and partly otherwise. A check "
        "whose interval contains the share it needs is undecided: other starts, or another "
        "build's rounding, could make it go the other way; its claim then allows each verdict "
        "its undecided checks could give, and is as expected when the expected one is among "
        "them. The reasons cite the E-numbers of `docs/paper-notes.md`.",
        "",
        f"**{_summary_line(s)}**" + (f"; differing: {', '.join(s['differing'])}." if s["differing"] else "."),
        "",
        "| Claim | Where | The paper says | mlflc gives | Verdict |",
        "|---|---|---|---|---|",
    ]
    for claim in report["claims"]:
        gives = "<br>".join(_check_line(c) for c in claim["checks"]) or "—"
        lines.append(
            f"| [{claim['id']}](#{claim['id']}) | {_cell(claim['where'])} | {_cell(claim['paper'])} | "
            f"{_cell(gives)} | {_cell(_verdict_text(claim))} |"
        )
    lines += ["", "## Claims", ""]
    for claim in report["claims"]:
        lines += [
            f'<a id="{claim["id"]}"></a>',
            f"### {claim['id']}: {_verdict_text(claim)}",
            "",
            f"*{claim['where']}*: “{claim['quote']}”",
            "",
            f"- The paper: {claim['paper']}",
            *(f"- {_check_line(c)}" for c in claim["checks"]),
            f"- Why: {claim['reason']}",
            "",
        ]
    lines += [
        "## Experiments",
        "",
        "| Experiment | Members | Walked | Absolute index | Run it |",
        "|---|---|---|---|---|",
    ]
    for name, e in report["experiments"].items():
        walked = f"{e['walked']}/{e['members']}" if "walked" in e else "—"
        index = _summary_text(e["summary"]["absolute_index"]) if "summary" in e else "—"
        lines.append(f"| {name} | {e['members']} | {walked} | {index} | `{_cell(e['command'])}` |")
    if report["figures"]:
        lines += ["", "## Figures", ""]
        lines.append("Each figure is drawn by `mlflc plot` from member 0 of its experiment (the start as written).")
        lines.append("")
        for fig in report["figures"]:
            lines += [
                f"### {fig['paper']}: {fig['id']}",
                "",
                f"![{fig['id']}]({figure_prefix}{fig['file']})",
                "",
                f"*The paper's caption*: “{fig['caption']}”. Claims: "
                + ", ".join(f"[{c}](#{c})" for c in fig["claims"])
                + ".",
                "",
            ]
    return "\n".join(lines).rstrip() + "\n"


def _summary_text(stats: dict) -> str:
    if stats["median"] is None:
        return "—"
    return f"{stats['median']:.4g} [{stats['q25']:.4g}–{stats['q75']:.4g}]"


_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 80rem; margin: 2rem auto; padding: 0 1rem; color: #222; }
table { border-collapse: collapse; width: 100%; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.35rem 0.5rem; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
td.verdict { white-space: nowrap; font-weight: 600; }
tr.holds td.verdict { color: #1b7a3a; } tr.partly td.verdict { color: #9a6700; }
tr.does-not td.verdict { color: #b42318; } tr.not-checkable td.verdict { color: #666; }
tr.differs { outline: 3px solid #b42318; }
figure { margin: 2rem 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9rem; color: #444; }
code { font-size: 0.85rem; }
"""


def html_page(report: dict) -> str:
    """``report.html`` from the report's JSON (figures beside their captions).

    Parameters
    ----------
    report : dict
        The report's JSON data (:func:`report_json`).

    Returns
    -------
    str
        The HTML page.
    """
    e = html.escape
    s = report["summary"]
    rows = []
    for claim in report["claims"]:
        classes = claim["verdict"].replace(" ", "-") + ("" if claim["as_expected"] else " differs")
        gives = "<br>".join(e(_check_line(c)) for c in claim["checks"]) or "—"
        rows.append(
            f'<tr class="{classes}" id="{e(claim["id"])}"><td><b>{e(claim["id"])}</b><br><i>{e(claim["where"])}</i>'
            f"<br>“{e(claim['quote'])}”</td><td>{e(claim['paper'])}</td><td>{gives}</td>"
            f'<td class="verdict">{e(_verdict_text(claim))}</td><td>{e(claim["reason"])}</td></tr>'
        )
    experiments = []
    for name, x in report["experiments"].items():
        walked = f"{x['walked']}/{x['members']}" if "walked" in x else "—"
        index = _summary_text(x["summary"]["absolute_index"]) if "summary" in x else "—"
        experiments.append(
            f"<tr><td>{e(name)}</td><td>{x['members']}</td><td>{walked}</td><td>{e(index)}</td>"
            f"<td><code>{e(x['command'])}</code></td></tr>"
        )
    figures = [
        f'<figure id="figure-{e(f["id"])}"><img src="{e(f["file"])}" alt="{e(f["id"])}">'
        f"<figcaption><b>{e(f['paper'])}</b>, the paper's caption: “{e(f['caption'])}”. Claims: "
        + ", ".join(f'<a href="#{e(c)}">{e(c)}</a>' for c in f["claims"])
        + "</figcaption></figure>"
        for f in report["figures"]
    ]
    differing = f"; differing: {e(', '.join(s['differing']))}" if s["differing"] else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>Reproduction of Tu &amp; Lee (2004)</title><style>{_STYLE}</style></head><body>\n"
        "<h1>Reproduction of Tu &amp; Lee (2004) by mlflc</h1>\n"
        f"<p>mlflc {e(report['mlflc_version'])}, {e(report['claims_file'])}, {e(report['created_utc'])}, "
        f"{report['seconds']:g} s on {report['machine']['cores']} cores.</p>\n"
        f"<p><b>{e(_summary_line(s))}{differing}.</b></p>\n"
        "<table><tr><th>Claim</th><th>The paper says</th><th>mlflc gives</th><th>Verdict</th><th>Why</th></tr>\n"
        + "\n".join(rows)
        + "\n</table>\n<h2>Experiments</h2>\n<table><tr><th>Experiment</th><th>Members</th><th>Walked</th>"
        "<th>Absolute index</th><th>Run it</th></tr>\n"
        + "\n".join(experiments)
        + "\n</table>\n"
        + ("<h2>Figures</h2>\n" + "\n".join(figures) + "\n" if figures else "")
        + "</body></html>\n"
    )


def write_report(report: dict, out: Path, markdown_copy: Path | None = None) -> list[Path]:
    """Write ``report.json``, ``report.md`` and ``report.html`` into ``out`` (and the markdown
    again at ``markdown_copy``, its figure links relative to that file).

    Parameters
    ----------
    report : dict
        The report's JSON data (:func:`report_json`).
    out : pathlib.Path
        The output folder.
    markdown_copy : pathlib.Path, optional
        A second place for the Markdown page (``--markdown``).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    import json

    from ..storage import write_text

    out.mkdir(parents=True, exist_ok=True)
    written = [
        write_text(out / "report.json", json.dumps(report, indent=1, ensure_ascii=False, allow_nan=False) + "\n"),
        write_text(out / "report.md", markdown(report)),
        write_text(out / "report.html", html_page(report)),
    ]
    if markdown_copy is not None:
        prefix = os.path.relpath(out, markdown_copy.parent).replace(os.sep, "/") + "/"
        written.append(write_text(markdown_copy, markdown(report, prefix)))
    return written
