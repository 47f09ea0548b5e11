"""The Python API mirrors the CLI: names resolve to the documented callables."""

import importlib
import subprocess
import sys

import numpy as np
import pytest

import mlflc
from conftest import FIG09

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


def test_api_entry_points():
    exp = mlflc.load_config(FIG09, ["simulation.duration=0.3"])
    importlib.import_module("mlflc.simulation")  # importing the module must not shadow the function

    result = mlflc.simulate(exp)
    assert result.status == "completed" and result.time[-1] == 0.3
    s = mlflc.design.scaling_factors([-0.1794, -6 + 5j, -6 - 5j, 6 + 5j, 6 - 5j], 62.8)
    np.testing.assert_allclose(s[0, :2] * 62.8, [667.5474, 3721.0], rtol=1e-6)
    out = mlflc.fuzzy.fsc(np.array([0.1, -0.2]), np.array([0.05, 0.9]), labels=7)
    assert out.shape == (2,) and abs(out[0] - 0.15) < 1e-12


def test_importing_mlflc_is_light():
    """``mlflc --help`` stays fast because the package imports nothing heavy up front."""
    code = "import sys, mlflc, mlflc.cli; print(any(m in sys.modules for m in ('numpy', 'numba', 'h5py', 'pydantic')))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"
