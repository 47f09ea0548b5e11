"""The claims file: the paper's claims as data, each with its checks and the verdict expected today.

See ``configs/paper/claims.yaml`` for the format (its header lists the check kinds). Loading
validates everything — experiments, metrics, check fields, verdicts — before anything runs, and
every error names the file and the claim.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..config import MAX_MEMBERS, ConfigError, format_validation_error, load_config, read_yaml
from ..metrics import parse_metric_key

#: The verdicts a claim can get.
VERDICTS = ("holds", "partly", "does not", "not checkable")
#: A mark per verdict for tables.
VERDICT_MARKS = {"holds": "✓", "partly": "◐", "does not": "✗", "not checkable": "—"}
CHECK_KINDS = ("design", "walks", "bound", "compare", "value", "steps", "step_count", "stability", "fsc_switching_line")
#: The touchdown fields a steps check reads, and their units.
STEP_UNITS = {"duration": "s", "length": "m", "hip_height": "m"}
STEP_FIELDS = tuple(STEP_UNITS)
STEP_STATS = ("mean", "min", "max", "spread", "trend")


class ClaimsError(ConfigError):
    """An invalid claims file; the message names the file and the claim."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class ExperimentSpec(_Model):
    """An experiment the claims need: a config of the paper's folder, with optional settings."""

    config: str = Field(description="the config file, relative to the claims file")
    settings: dict[str, Any] = Field(
        default_factory=dict, alias="set", description="dotted keys and their values, applied to the config"
    )
    members: int | None = Field(None, ge=1, le=10_000, description="ensemble members; default the file's members")


class Check(_Model):
    """One check of a claim: exactly one kind, its fields, and the share of members it must hold for."""

    kind: str = Field(description="one of CHECK_KINDS")
    fields: dict[str, Any] = Field(description="the kind's fields (the claims file's header lists them)")
    fraction: float = Field(1.0, ge=0, le=1, description="share of the members the check must hold for")

    def experiments(self) -> list[str]:
        """The experiments the check reads: its ``experiment`` and, for a comparison, ``than``."""
        names = [self.fields[k] for k in ("experiment", "than") if k in self.fields]
        return [str(n) for n in names]

    def text(self) -> str:
        """A one-line description of the check, for the report."""
        f = self.fields
        if self.kind == "design":
            what = "characteristic coefficients" if "coefficients" in f else "scaling factors × 62.8"
            return f"{what} of poles {', '.join(str(p) for p in f['poles'])} within {f.get('atol', 0.05):g}"
        if self.kind == "walks":
            return f"{f['experiment']} walks the whole duration"
        if self.kind == "bound":
            return f"{f['experiment']}: {_range_text(f['metric'], f.get('min'), f.get('max'), _unit(f['metric']))}"
        if self.kind == "compare":
            factor = f.get("factor", 1.0)
            scale = f"{factor:g} × " if factor != 1 else ""
            return f"{f['experiment']} {f['metric']} {f['op']} {scale}{f['than']}'s"
        if self.kind == "value":
            unit = _unit(f["metric"])
            return f"{f['experiment']}: {f['metric']} within {f.get('rtol', 0.1):.0%} of {f['value']:g}{unit}"
        if self.kind == "steps":
            window = f" in {f['window'][0]:g}–{f['window'][1]:g} s" if "window" in f else ""
            what = f"{f['stat']} of step {f['field']}{window}"
            unit = f" {STEP_UNITS[f['field']]}" + ("/step" if f["stat"] == "trend" else "")
            return f"{f['experiment']}: {_range_text(what, f.get('min'), f.get('max'), unit)}"
        if self.kind == "step_count":
            lo, hi = f["count"]
            return (
                f"{f['experiment']}: {lo}–{hi} steps shorter than {f['duration_below']:g} s ending in "
                f"{f['window'][0]:g}–{f['window'][1]:g} s"
            )
        if self.kind == "stability":
            return f"{f['experiment']}: both estimates of the largest Floquet multiplier below 1"
        return "the FSC output vanishes on the switching line E_e + E_c = 0"


def _unit(key: str) -> str:
    """`` unit`` of a metric key for text ("" for dimensionless)."""
    unit = parse_metric_key(key)[0].unit
    return "" if unit == "1" else f" {unit}"


def _range_text(what: str, low, high, unit: str = "") -> str:
    if low is not None and high is not None:
        return f"{low:g} <= {what} <= {high:g}{unit}"
    return f"{what} >= {low:g}{unit}" if low is not None else f"{what} <= {high:g}{unit}"


class Claim(_Model):
    """One claim of the paper: where it is, what the paper prints, its checks and the verdict expected today."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9._-]*$", max_length=80, description="names the claim in reports")
    where: str = Field(description="the section, table or figure of the paper")
    quote: str = Field(description="a short quote of the claim")
    paper: str = Field(description="what the paper prints")
    checks: list[Check] = Field(description="the checks; none for a claim that is not checkable")
    expected: Literal["holds", "partly", "does not", "not checkable"] = Field(
        description="the verdict expected today; another one makes mlflc reproduce exit 5"
    )
    reason: str = Field(description="why that verdict is expected")

    @field_validator("checks", mode="before")
    @classmethod
    def _checks(cls, value):
        if not isinstance(value, list):
            raise ValueError("must be a list of checks")
        out = []
        for item in value:
            if not isinstance(item, dict) or not item:
                raise ValueError("a check is a mapping of one kind to its fields, e.g. {walks: {experiment: fig09}}")
            fraction = item.get("fraction")
            kinds = [k for k in item if k != "fraction"]
            if len(kinds) != 1 or kinds[0] not in CHECK_KINDS:
                raise ValueError(f"a check has exactly one kind of {', '.join(CHECK_KINDS)}, got {kinds}")
            fields = dict(item[kinds[0]] or {})
            fraction = fields.pop("fraction", fraction)
            out.append({"kind": kinds[0], "fields": fields, **({"fraction": fraction} if fraction is not None else {})})
        return out

    @model_validator(mode="after")
    def _consistent(self):
        if (self.expected == "not checkable") != (not self.checks):
            raise ValueError("a claim without checks is 'not checkable', and only such a claim")
        for check in self.checks:
            _validate_fields(check)
        return self


_REQUIRED = {
    "design": ("poles",),
    "walks": ("experiment",),
    "bound": ("experiment", "metric"),
    "compare": ("experiment", "metric", "op", "than"),
    "value": ("experiment", "metric", "value"),
    "steps": ("experiment", "field", "stat"),
    "step_count": ("experiment", "window", "duration_below", "count"),
    "stability": ("experiment",),
    "fsc_switching_line": (),
}


def _validate_fields(check: Check) -> None:
    f = check.fields
    missing = [k for k in _REQUIRED[check.kind] if k not in f]
    if missing:
        raise ValueError(f"{check.kind} check needs {', '.join(missing)}")
    if "metric" in f:
        parse_metric_key(str(f["metric"]))
    if check.kind in ("bound", "steps") and f.get("min") is None and f.get("max") is None:
        raise ValueError(f"{check.kind} check needs min, max or both")
    if check.kind == "compare" and f["op"] not in ("<", ">"):
        raise ValueError(f"compare op must be '<' or '>', got {f['op']!r}")
    if check.kind == "design" and ("coefficients" in f) == ("scaling_times_62_8" in f):
        raise ValueError("a design check gives coefficients or scaling_times_62_8")
    if check.kind == "steps" and (f["field"] not in STEP_FIELDS or f["stat"] not in STEP_STATS):
        raise ValueError(f"steps check: field one of {STEP_FIELDS}, stat one of {STEP_STATS}")


class FigureSpec(_Model):
    """A figure of the report: a kind of ``mlflc plot`` drawn from the representative member
    (member 0) of one experiment, or ``compare`` over several, beside the paper's caption."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9._-]*$", max_length=80, description="names the figure in the report")
    kind: str = Field(description="a per-run kind of mlflc plot, or compare")
    experiments: list[str] = Field(min_length=1, description="the experiments drawn: one, or several for compare")
    paper: str = Field(description="the paper's figure it sits beside")
    caption: str = Field(description="the paper's caption")

    @model_validator(mode="after")
    def _kind(self):
        from ..plots import RUN_KINDS

        if self.kind == "compare":
            if len(self.experiments) < 2:
                raise ValueError("a compare figure needs two or more experiments")
        elif self.kind not in RUN_KINDS:
            raise ValueError(f"figure kind must be one of {', '.join(RUN_KINDS)} or compare, got {self.kind!r}")
        elif len(self.experiments) != 1:
            raise ValueError(f"a {self.kind} figure draws one experiment")
        return self


class ClaimsFile(_Model):
    """A claims file (``configs/paper/claims.yaml``): the experiments, the claims and the report's figures."""

    members: int = Field(16, ge=1, le=10_000, description="ensemble members of each experiment")
    stability_members: int = Field(
        1200, ge=24, le=MAX_MEMBERS, description="runs of each estimate of a stability check"
    )
    experiments: dict[str, ExperimentSpec] = Field(description="the experiments, by the name checks use")
    claims: list[Claim] = Field(min_length=1, description="the claims, in the report's order")
    figures: list[FigureSpec] = Field(default_factory=list, description="the report's figures")

    @model_validator(mode="after")
    def _references(self):
        entries = [("claim", c.id, [n for k in c.checks for n in k.experiments()]) for c in self.claims]
        entries += [("figure", f.id, f.experiments) for f in self.figures]
        seen = set()
        for kind, ident, names in entries:
            if (kind, ident) in seen:
                raise ValueError(f"{kind} {ident!r} is listed twice")
            seen.add((kind, ident))
            unknown = [n for n in names if n not in self.experiments]
            if unknown:
                raise ValueError(f"{kind} {ident!r}: unknown experiment {unknown[0]!r}")
        return self


def load_claims(path, members: int | None = None) -> tuple[ClaimsFile, dict]:
    """Load and validate a claims file and the experiments it names.

    Parameters
    ----------
    path : str or Path
    members : int, optional
        Ensemble size of every experiment, instead of the file's (``members:``, or an
        experiment's own).

    Returns
    -------
    claims : ClaimsFile
    experiments : dict of str to mlflc.config.Experiment
        Each named experiment, resolved (its config relative to the claims file, with its
        settings), as an ensemble, its own expectations dropped.

    Raises
    ------
    ClaimsError
        One message naming the file, and the claim or experiment at fault.
    """
    path = Path(path)
    try:
        data = read_yaml(path)
    except ConfigError as exc:  # not YAML, or beyond the reader's limits
        raise ClaimsError(str(exc)) from None
    if not isinstance(data, dict):
        raise ClaimsError(f"{path}: a claims file is a mapping with experiments and claims")
    try:
        claims = ClaimsFile.model_validate(data)
    except ValidationError as exc:
        raise ClaimsError(format_validation_error(str(path), exc)) from None
    experiments = {}
    for name, spec in claims.experiments.items():
        overrides = [f"{key}={_yaml(value)}" for key, value in spec.settings.items()]
        size = members or spec.members or claims.members
        try:
            experiments[name] = load_config(
                path.parent / spec.config, [*overrides, f"ensemble.members={size}", "expect=[]"]
            )
        except ConfigError as exc:
            raise ClaimsError(f"{path}: experiment {name!r}: {exc}") from None
    return claims, experiments


def _yaml(value) -> str:
    import yaml

    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
