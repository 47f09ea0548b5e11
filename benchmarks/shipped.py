"""The shipped experiments that the regression records cover (record_exact.py, record_ensembles.py)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"
#: The paper's experiments (its claims file, claims.yaml, is not one) and the varying-speed walk.
CONFIGS = [*sorted(p for p in PAPER.glob("*.yaml") if p.name != "claims.yaml"), ROOT / "configs" / "varying_speed.yaml"]
