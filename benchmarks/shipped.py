"""The shipped experiments that the regression records cover (record_exact.py, record_ensembles.py)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = [*sorted((ROOT / "configs" / "paper").glob("*.yaml")), ROOT / "configs" / "varying_speed.yaml"]
