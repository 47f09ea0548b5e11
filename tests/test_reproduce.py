"""``mlflc reproduce``: the claims file, each check's arithmetic against hand-made ensembles,
the Wilson interval against scipy, the command's options and exit codes, and the committed
report (``docs/reproduction.md`` is what its ``report.json`` renders to, and it covers the
claims file as it is).
"""

from __future__ import annotations

import dataclasses
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from conftest import PAPER, ROOT, invoke
from mlflc.ensemble import EnsembleResult, wilson_interval
from mlflc.metrics import METRICS
from mlflc.reproduce import VERDICTS, load_claims, markdown
from mlflc.reproduce.claims import Check
from mlflc.reproduce.evaluate import CheckResult, ClaimResult, evaluate_check, step_statistic
from mlflc.status import RunStatus

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

CLAIMS = PAPER / "claims.yaml"
DOCS = ROOT / "docs"


# ----------------------------------------------------------------------------- arithmetic


@pytest.mark.parametrize("held, n", [(0, 16), (1, 16), (8, 16), (15, 16), (16, 16), (3, 7), (81, 263)])
def test_the_wilson_interval_is_scipys(held, n):
    from scipy.stats import binomtest

    expected = binomtest(held, n).proportion_ci(0.95, method="wilson")
    assert wilson_interval(held, n) == pytest.approx((expected.low, expected.high), abs=1e-12)


def ensemble(name, values: dict, status=None, steps=None) -> EnsembleResult:
    """An ensemble of len(values) members with the given metric values (the others NaN)."""
    n = len(next(iter(values.values())))
    metrics = {m.name: np.full((n, 3) if m.is_vector else n, np.nan) for m in METRICS}
    for key, v in values.items():
        metrics[key] = np.asarray(v, dtype=float)
    status = np.full(n, RunStatus.COMPLETED, dtype=np.int8) if status is None else np.asarray(status, dtype=np.int8)
    return EnsembleResult(name, np.zeros((n, 3)), np.zeros((n, 3)), status, [""] * n, metrics, steps or [{}] * n)


def check(kind: str, **fields) -> Check:
    return Check(kind=kind, fields=fields, fraction=fields.pop("fraction", 1.0))


def test_a_stability_check_holds_for_a_stable_gait_and_not_for_an_undetermined_one():
    from types import SimpleNamespace

    from mlflc.stability import verdict
    from mlflc.stability.spectrum import Multipliers

    stable = Multipliers(np.array([0.3, 0.0]), 0.3, (0.1, 0.5), 0j, 0.4)
    rough = dataclasses.replace(stable, undetermined="its sub-ensembles' estimates vary 9 times as much")
    for fd, held in ((stable, 1), (rough, 0)):
        result = SimpleNamespace(
            multipliers_fit=stable, multipliers_fd=fd, fit=SimpleNamespace(runs=1200), verdict=verdict(fd, stable)
        )
        done = evaluate_check(check("stability", experiment="a"), {}, {"a": result})
        assert done.held == held
        assert fd.describe() in done.observed and done.observed.endswith(result.verdict)
    assert rough.describe() == "undetermined (its sub-ensembles' estimates vary 9 times as much)"


def test_a_comparison_pairs_member_m_with_member_m():
    a = ensemble("a", {"absolute_index": [1.0, 2.0, 3.0, 4.0]})
    b = ensemble("b", {"absolute_index": [2.0, 1.0, 4.0, 3.0]})
    result = evaluate_check(
        check("compare", experiment="a", metric="absolute_index", op="<", than="b"), {"a": a, "b": b}, {}
    )
    # Unpaired, every median and quartile of a and b is equal; paired, members 0 and 2 hold.
    assert (result.held, result.members, result.passed) == (2, 4, False)
    scaled = check("compare", experiment="a", metric="absolute_index", op="<", than="b", factor=2.5)
    assert evaluate_check(scaled, {"a": a, "b": b}, {}).held == 4


def test_a_bound_counts_a_member_without_a_value_as_failing():
    a = ensemble("a", {"rise_time": [[0.2, 0.1, 0.1], [np.nan, 0.1, 0.1], [0.3, 0.1, 0.1]]})
    result = evaluate_check(check("bound", experiment="a", metric="rise_time[0]", max=0.25), {"a": a}, {})
    assert (result.held, result.members) == (1, 3)
    assert "1 without a value" in result.observed
    # The vector metric without an index is its worst component (the largest, lower being better).
    worst = evaluate_check(check("bound", experiment="a", metric="rise_time", max=0.25), {"a": a}, {})
    assert worst.values[0] == pytest.approx(0.2)


def test_walks_counts_the_members_that_completed():
    status = [RunStatus.COMPLETED, RunStatus.FELL, RunStatus.COMPLETED, RunStatus.DIVERGED]
    a = ensemble("a", {"steps": [20, 3, 20, 1]}, status=status)
    result = evaluate_check(check("walks", experiment="a", fraction=0.5), {"a": a}, {})
    assert (result.held, result.passed) == (2, True)
    assert result.interval == pytest.approx(wilson_interval(2, 4))
    assert "1 fell" in result.observed and "1 diverged" in result.observed


def test_step_statistics_over_a_window():
    rows = {"time": np.array([0.5, 1.0, 1.5, 2.0]), "hip_height": np.array([0.90, 0.88, 0.86, 0.84])}
    assert step_statistic(rows, "hip_height", "trend") == pytest.approx(-0.02)
    assert step_statistic(rows, "hip_height", "spread") == pytest.approx(0.06)
    assert step_statistic(rows, "hip_height", "mean", window=(0.9, 1.6)) == pytest.approx(0.87)
    assert np.isnan(step_statistic(rows, "hip_height", "trend", window=(1.9, 3.0)))


def test_a_step_count_counts_short_steps_ending_in_the_window():
    rows = {"time": np.array([1.0, 2.0, 2.5, 3.0, 4.0]), "duration": np.array([1.0, 1.0, 0.5, 0.5, 1.0])}
    a = ensemble("a", {"steps": [5]}, steps=[rows])
    counted = check("step_count", experiment="a", window=[1.5, 3.5], duration_below=0.75, count=[2, 2])
    assert evaluate_check(counted, {"a": a}, {}).values == [2.0]


def test_design_checks_compute_the_polynomial_themselves():
    poles = [-0.2, "-5+5j", "-5-5j", "4.8+5j", "4.8-5j"]
    # numpy.poly on the same poles, written out: (s + 0.2)(s² + 10s + 50)(s² − 9.6s + 48.04).
    expected = np.polymul(np.polymul([1, 0.2], [1, 10, 50]), [1, -9.6, 48.04])
    right = evaluate_check(check("design", poles=poles, coefficients=expected.tolist(), atol=1e-9), {}, {})
    wrong = evaluate_check(check("design", poles=poles, coefficients=(expected + np.eye(6)[5]).tolist()), {}, {})
    assert right.passed and not wrong.passed
    assert wrong.values[0] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "held, members, required",
    [
        (11, 16, 0.75),
        (12, 16, 0.75),
        (13, 16, 0.75),
        (15, 16, 0.75),
        (16, 16, 0.75),
        (4, 16, 0.75),
        (8, 16, 0.75),
        (41, 64, 0.75),
        (3, 16, 0.5),
        (12, 16, 0.5),
    ],
)
def test_a_check_is_undecided_when_its_interval_contains_the_share_it_needs(held, members, required):
    from scipy.stats import binomtest

    ci = binomtest(held, members).proportion_ci(0.95, method="wilson")
    result = CheckResult("a check", held, members, required, "")
    assert result.passed == (held >= required * members)
    assert result.decided == (not ci.low < required <= ci.high)


def test_every_member_and_single_evaluations_are_decided_by_what_ran():
    assert CheckResult("every member", 15, 16, 1.0, "").decided
    assert not CheckResult("every member", 15, 16, 1.0, "").passed
    assert CheckResult("every member", 16, 16, 1.0, "").decided
    assert CheckResult("a design", 0, 1, 1.0, "").decided


def test_a_claim_allows_every_verdict_its_undecided_checks_could_give():
    claims, _ = load_claims(CLAIMS)
    claim = next(c for c in claims.claims if c.expected == "partly")
    sure_pass, sure_fail = CheckResult("a", 16, 16, 0.75, ""), CheckResult("b", 2, 16, 0.75, "")
    open_pass, open_fail = CheckResult("c", 12, 16, 0.75, ""), CheckResult("d", 11, 16, 0.75, "")
    assert ClaimResult(claim, [sure_pass, sure_fail]).verdicts == ["partly"]
    assert ClaimResult(claim, [sure_pass, open_pass]).verdicts == ["holds", "partly"]
    assert ClaimResult(claim, [open_fail, sure_fail]).verdicts == ["does not", "partly"]
    assert ClaimResult(claim, [open_pass, open_fail]).verdicts == ["partly", "does not", "holds"]
    assert ClaimResult(claim, [sure_pass, open_pass]).as_expected  # partly is allowed
    assert not ClaimResult(claim, [sure_pass, sure_pass]).as_expected  # holds, and only that
    line = markdown_line(ClaimResult(claim, [sure_pass, open_pass]))
    assert "(undecided: or partly)" in line and "holds 12/16 (95 % 0.51–0.90), needs 75%: undecided" in line
    assert "(expected" not in line


def markdown_line(result: ClaimResult) -> str:
    """The row of ``result`` in a report's markdown table."""
    summary = {"claims": 1, "verdicts": {result.verdict: 1}, "as_expected": 1, "undecided": 1, "differing": []}
    report = {
        "claims_file": "claims.yaml",
        "mlflc_version": "0",
        "created_utc": "now",
        "seconds": 0.0,
        "machine": {"cores": 2},
        "summary": summary,
        "experiments": {},
        "claims": [result.as_json()],
        "figures": [],
    }
    return next(row for row in markdown(report).splitlines() if row.startswith(f"| [{result.claim.id}]"))


# ----------------------------------------------------------------------------- the claims file


def test_the_shipped_claims_cover_the_paper():
    claims, experiments = load_claims(CLAIMS)
    assert len(claims.claims) >= 25
    assert {c.expected for c in claims.claims} <= set(VERDICTS)
    assert all(e.ensemble.members == claims.members >= 16 for e in experiments.values())
    expected = {c.id: c.expected for c in claims.claims}
    # What the issue lists as not reproducing is reported so, with a reason.
    for claim_id in ("table2-pi-values", "table2-rise-theta1", "eq31-coefficients", "fig07-touches-down-early"):
        assert expected[claim_id] in ("does not", "partly")
    places = " ".join(c.where for c in claims.claims)
    for place in (
        "Eq. (29)",
        "Eq. (31)",
        "Table 2",
        "Fig. 6",
        "Fig. 7",
        "Fig. 8",
        "Fig. 9",
        "Fig. 10",
        "Figs. 11",
        "Figs. 13",
    ):
        assert place in places


def bad_claims(tmp_path, edit) -> str:
    data = yaml.safe_load(CLAIMS.read_text())
    for spec in data["experiments"].values():
        spec["config"] = str(PAPER / spec["config"])
    edit(data)
    path = tmp_path / "claims.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    return str(path)


def _claim(data, claim_id):
    return next(c for c in data["claims"] if c["id"] == claim_id)


BAD_EDITS = {
    "unknown experiment": (
        lambda d: _claim(d, "fig09-walks")["checks"][0]["walks"].update(experiment="fig99"),
        "fig99",
    ),
    "unknown metric": (lambda d: _claim(d, "fig09-small-error")["checks"][0]["bound"].update(metric="speed"), "speed"),
    "two kinds in a check": (
        lambda d: _claim(d, "fig09-walks")["checks"][0].update(bound={"experiment": "fig09"}),
        "exactly one kind",
    ),
    "a bad verdict": (lambda d: _claim(d, "fig09-walks").update(expected="mostly"), "expected"),
    "a claim listed twice": (lambda d: d["claims"].append(dict(_claim(d, "fig09-walks"))), "listed twice"),
    "checks but not checkable": (lambda d: _claim(d, "fig09-walks").update(expected="not checkable"), "not checkable"),
    "a bound without limits": (
        lambda d: _claim(d, "fig09-small-error")["checks"][0]["bound"].pop("max"),
        "min, max or both",
    ),
    "a figure of an unknown kind": (lambda d: d["figures"][0].update(kind="movie"), "movie"),
    "a missing config": (lambda d: d["experiments"]["fig09"].update(config="/nonexistent.yaml"), "nonexistent"),
}


@pytest.mark.parametrize("case", list(BAD_EDITS))
def test_a_bad_claims_file_is_refused_before_anything_runs(tmp_path, case):
    edit, words = BAD_EDITS[case]
    path = bad_claims(tmp_path, edit)
    out = tmp_path / "out"
    result = invoke("reproduce", path, "--out", out)
    assert result.exit_code == 2, result.output
    assert path in result.output and words in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_a_claims_file_that_is_not_yaml_is_refused_in_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("claims:\n  - {id: fig09-walks\n")
    out = tmp_path / "out"
    result = invoke("reproduce", path, "--out", out)
    assert result.exit_code == 2, result.output
    assert result.stderr == f"{path}: YAML syntax error at line 3, column 1: did not find expected ',' or '}}'\n"
    assert not out.exists()


def test_an_unknown_only_lists_the_claims(tmp_path):
    result = invoke("reproduce", CLAIMS, "--only", "fig99-flies", "--out", tmp_path / "out")
    assert result.exit_code == 2
    assert "fig99-flies" in result.output and "fig09-walks" in result.output


# ----------------------------------------------------------------------------- the command


def test_only_and_junit(tmp_path):
    out, junit = tmp_path / "out", tmp_path / "claims.xml"
    only = ["eq29-coefficients", "table2-pi-order", "fig06-response"]  # in the file's order
    args = [a for claim_id in only for a in ("--only", claim_id)]
    result = invoke("reproduce", CLAIMS, *args, "--members", 4, "--out", out, "--junit", junit, "--workers", 1)
    report = json.loads((out / "report.json").read_text())
    assert [c["id"] for c in report["claims"]] == only
    assert set(report["experiments"]) == {"table2_pole_0.2", "table2_pole_1.0"}
    assert all(e["members"] == 4 for e in report["experiments"].values())
    assert result.exit_code == (0 if all(c["as_expected"] for c in report["claims"]) else 5)
    suite = ET.parse(junit).getroot().find("testsuite")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == only
    assert int(suite.get("tests")) == len(only)
    # The Fig. 6 figure needs only these two experiments, so it is drawn; the others are not.
    assert [f["id"] for f in report["figures"]] == ["fig06-compare"]
    assert (out / "figures" / "fig06-compare.png").stat().st_size > 10_000
    assert (out / "report.md").read_text() == markdown(report)
    assert "table2-pi-order" in (out / "report.html").read_text()


def test_a_verdict_that_differs_exits_5_and_fails_its_junit_case(tmp_path):
    path = bad_claims(tmp_path, lambda d: _claim(d, "eq29-coefficients").update(expected="does not"))
    out, junit = tmp_path / "out", tmp_path / "claims.xml"
    result = invoke(
        "reproduce",
        path,
        "--only",
        "eq29-coefficients",
        "--only",
        "lemma1-switching-line",
        "--out",
        out,
        "--junit",
        junit,
    )
    assert result.exit_code == 5, result.output
    assert "eq29-coefficients" in result.output
    cases = {c.get("name"): c for c in ET.parse(junit).getroot().iter("testcase")}
    assert cases["eq29-coefficients"].find("failure") is not None
    assert cases["lemma1-switching-line"].find("failure") is None
    report = json.loads((out / "report.json").read_text())
    assert report["summary"]["differing"] == ["eq29-coefficients"]


def test_a_report_is_never_replaced_unless_asked(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("my notes")
    refused = invoke("reproduce", CLAIMS, "--only", "eq29-coefficients", "--out", out)
    assert refused.exit_code == 2 and "--replace" in refused.output
    assert (out / "report.md").read_text() == "my notes"
    replaced = invoke("reproduce", CLAIMS, "--only", "eq29-coefficients", "--out", out, "--replace")
    assert replaced.exit_code == 0, replaced.output
    assert (out / "report.md").read_text().startswith("# Reproduction")


def test_every_verdict_is_the_expected_one():
    """The whole reproduction at the file's ensemble size, without figures: the regression check of main."""
    from mlflc.batch import make_executor
    from mlflc.reproduce import reproduce

    executor = make_executor()
    try:
        done = reproduce(CLAIMS, executor=executor)
    finally:
        executor.close(cancel=True)
    differing = {r.claim.id: (r.verdict, r.claim.expected) for r in done.differing}
    assert not differing
    assert all(len(e.status) == 16 for e in done.ensembles.values())


# ----------------------------------------------------------------------------- the committed report


def test_the_committed_report_renders_to_the_committed_markdown():
    report = json.loads((DOCS / "reproduction" / "report.json").read_text())
    assert (DOCS / "reproduction.md").read_text() == markdown(report, "reproduction/")
    assert (DOCS / "reproduction" / "report.md").read_text() == markdown(report)
    for figure in report["figures"]:
        assert (DOCS / "reproduction" / figure["file"]).is_file()


def test_the_committed_report_covers_the_claims_file_as_it_is():
    claims, _ = load_claims(CLAIMS)
    report = json.loads((DOCS / "reproduction" / "report.json").read_text())
    assert [(c["id"], c["expected"], c["reason"]) for c in report["claims"]] == [
        (c.id, c.expected, c.reason) for c in claims.claims
    ]
    assert report["summary"]["differing"] == []
