"""numba's on-disk cache of the kernel's functions (guarded by mlflc.aot): nothing is cached where a
change to another of the kernel's sources would go unseen, a damaged cache file compiles again, and
one that cannot be written costs a warning."""

import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import mlflc
from mlflc import _jit, aot, kernel

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

PACKAGE = Path(mlflc.__file__).parent

# A small cached function of the kernel's sources (it compiles in a second or two), called after
# importing mlflc.aot, as every run does: that import guards numba's cache.
CALL_FSC = "import numpy as np; from mlflc import aot, fuzzy; print(fuzzy.fsc(np.array([0.25]), np.array([-0.5])))"


def python(script: str, tmp_path: Path, **env) -> subprocess.CompletedProcess:
    """``script`` in a fresh interpreter whose user-wide caches are under ``tmp_path`` (numba's last resort)."""
    home = {"HOME": str(tmp_path / "home"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    return subprocess.run(
        [sys.executable, "-c", script], env={**os.environ, **home, **env}, capture_output=True, text=True, timeout=300
    )


def test_the_kernel_sources_are_found_from_its_imports(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("VERSION = 1\n")
    (package / "kernel.py").write_text(
        '"""Doc."""\nfrom . import a, b as bee\nfrom .c import f  # helper\nfrom pkg.d import (\n    g,\n    h,\n)\n'
    )
    (package / "a.py").write_text("from .e import CONSTANT\nimport numpy\n")
    (package / "b.py").write_text("from . import VERSION\n")
    for name in ("c", "d", "e", "unused"):
        (package / f"{name}.py").write_text("CONSTANT = 1\n")
    assert set(_jit.kernel_sources(package=package)) == {"kernel", "a", "b", "c", "d", "e", "VERSION"}
    assert _jit.kernel_sources(package=package)["VERSION"] == package / "__init__.py"
    before = _jit.sources_digest(package)
    (package / "unused.py").write_text("CONSTANT = 2\n")
    assert _jit.sources_digest(package) == before
    (package / "e.py").write_text("CONSTANT = 2\n")  # two imports away
    assert _jit.sources_digest(package) != before


def test_numba_caches_nothing_elsewhere_when_the_cache_folder_is_unusable(tmp_path):
    # numba would cache in the package's __pycache__ (or the user's cache) keyed on each function's
    # own file alone, and after a change to another source run the old machine code. A copy of the
    # package keeps that __pycache__ inside tmp_path.
    shutil.copytree(PACKAGE, tmp_path / "src" / "mlflc", ignore=shutil.ignore_patterns("__pycache__"))
    not_a_folder = tmp_path / "cache-is-a-file"
    not_a_folder.write_text("")
    script = (
        CALL_FSC + "\nimport importlib\n"
        "from numba.core.dispatcher import Dispatcher\n"
        "from mlflc._jit import COMPILED_MODULES\n"
        "print(aot.__file__)\n"
        "for name in COMPILED_MODULES:\n"
        "    for value in vars(importlib.import_module('mlflc.' + name)).values():\n"
        "        if isinstance(value, Dispatcher):\n"
        "            assert value.stats.cache_path is None, (value, value.stats.cache_path)\n"
    )
    out = python(script, tmp_path, PYTHONPATH=str(tmp_path / "src"), NUMBA_CACHE_DIR=str(not_a_folder))
    assert [p.relative_to(tmp_path) for p in tmp_path.rglob("*.nb[ic]")] == []
    assert out.returncode == 0, out.stderr
    assert str(tmp_path / "src" / "mlflc") in out.stdout  # the copy, not the installed package


def test_runs_on_an_uncached_kernel_say_so_once(monkeypatch):
    monkeypatch.setattr(aot, "ENABLED", False)
    monkeypatch.setattr(aot, "UNCACHED", "numba's cache folder /x: is a file, not a folder")
    monkeypatch.setattr(aot, "_runners", {})
    arguments = ("plant", "controller")
    with pytest.warns(RuntimeWarning, match="/x: is a file.*compiled anew in each process.*NUMBA_CACHE_DIR"):
        runner = aot.segment_runner(arguments)
    assert runner is kernel.run_segment
    assert aot.build_of(runner) == {"kind": "jit", "cached": False, "fastmath": aot._fastmath()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert aot.segment_runner(arguments) is kernel.run_segment


@pytest.mark.skipif(os.environ.get("MLFLC_FASTMATH") == "0", reason="MLFLC_FASTMATH=0: nothing is cached")
def test_a_truncated_cache_file_is_compiled_again(tmp_path):
    cache = tmp_path / "numba"
    first = python(CALL_FSC, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert first.returncode == 0, first.stderr
    (data,) = cache.rglob("*_fsc_array*.nbc")
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    damaged = python(CALL_FSC, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert damaged.returncode == 0, damaged.stderr
    assert damaged.stdout == first.stdout
    assert "_fsc_array" in damaged.stderr and "could not be read" in damaged.stderr
    assert "it is compiled again" in damaged.stderr
    repaired = python(CALL_FSC, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert (repaired.returncode, repaired.stdout, repaired.stderr) == (0, first.stdout, "")


@pytest.mark.skipif(os.environ.get("MLFLC_FASTMATH") == "0", reason="MLFLC_FASTMATH=0: nothing is cached")
def test_a_cache_that_cannot_be_written_costs_a_warning_not_the_call(tmp_path):
    # Files may grow to 2 kB (a write beyond fails as on a full disk, EFBIG instead of ENOSPC):
    # the index is written, the machine code is not.
    limited = (
        "import resource, signal; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
        "resource.setrlimit(resource.RLIMIT_FSIZE, (2048, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))\n"
    )
    cache = tmp_path / "numba"
    full = python(limited + CALL_FSC, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert full.returncode == 0, full.stderr
    assert "numba could not cache _fsc_array" in full.stderr and "File too large" in full.stderr
    later = python(CALL_FSC, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert (later.returncode, later.stdout, later.stderr) == (0, full.stdout, "")
