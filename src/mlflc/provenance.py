"""What made a result: the versions of Python and of the packages mlflc runs on, and mlflc's commit.

Every run directory's ``meta.json``, sweep file and stability file records them.
"""

from __future__ import annotations

import subprocess
import sys
from contextlib import suppress
from importlib import metadata
from pathlib import Path

#: The packages whose versions a result records, distribution name → the module it installs: those
#: that compute, read or write it (matplotlib only draws plots, which record nothing).
PACKAGES = {
    "numpy": "numpy",
    "numba": "numba",
    "llvmlite": "llvmlite",
    "h5py": "h5py",
    "pydantic": "pydantic",
    "typer": "typer",
    "pyyaml": "yaml",
}


def git_commit() -> str | None:
    """The commit of the mlflc source tree, if it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def package_versions() -> dict:
    """Python's version and each of :data:`PACKAGES`' (None: not installed).

    A package this process has imported gives its ``__version__``, the version its distribution
    was built as; the others are looked up in the installed distributions' metadata (a few
    milliseconds each: a command imports them all, a script that calls mlflc may not).
    """
    versions: dict[str, str | None] = {"python": sys.version.split()[0]}
    for name, module in PACKAGES.items():
        versions[name] = getattr(sys.modules.get(module), "__version__", None)
        if versions[name] is None:
            with suppress(metadata.PackageNotFoundError):
                versions[name] = metadata.version(name)
    return versions
