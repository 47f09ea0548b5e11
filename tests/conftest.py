"""Shared paths and helpers of the test suite (independent of the working directory)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
PAPER = CONFIGS / "paper"
FIG09 = PAPER / "fig09_small_error.yaml"
VARYING = CONFIGS / "varying_speed.yaml"


def paper_config(name: str) -> Path:
    """A config of ``configs/paper/`` by its stem."""
    return PAPER / f"{name}.yaml"


def invoke(*args, env=None, catch_exceptions=False):
    """Run the ``mlflc`` typer app in-process with string arguments."""
    from mlflc.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env=env, catch_exceptions=catch_exceptions)


def run_paper(name: str, *overrides: str, record: bool = True):
    """Simulate a paper config with dotted overrides."""
    from mlflc import simulate
    from mlflc.config import load_config

    return simulate(load_config(paper_config(name), list(overrides)), record=record)


def perturbed_offsets(base, n: int, seed: int = 0, scale: float = 1e-6):
    """``n`` initial offsets (deg) around ``base``, each component moved by up to ±``scale``."""
    rng = np.random.default_rng(seed)
    return [[float(b + x) for b, x in zip(base, rng.uniform(-scale, scale, 3))] for _ in range(n)]


@pytest.fixture(scope="session")
def fig09():
    """The Fig. 9 walk (10 s), simulated once per test session."""
    return run_paper("fig09_small_error")
