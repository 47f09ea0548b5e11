"""Exact regression of the shipped configs, built without fast-math.

``tests/data/exact_runs.json`` holds, for every shipped config, the status, the touchdown
times and a SHA-256 of every stored series, step column and metric, as
``benchmarks/record_exact.py`` records them with ``MLFLC_FASTMATH=0`` (IEEE arithmetic, so
the same on every x86-64 machine with the same libm): a change that keeps these fingerprints
has not changed a single bit of what the shipped experiments compute. A change that means to
change the arithmetic records them again, and says so. The runs use the speed-change rules of
the build they were recorded from (``LEGACY``): the varying-speed configs then take exactly
the touchdowns they took before the transition step existed. History: the redesign of the kernel
into named helpers and segments kept every bit of the first version (commit 68b6336 with its
fast-math flags removed); the stage trigonometry by angle addition (README, "Speed") changed the last bits
and the file was recorded again from that build.

The run happens in one subprocess (the code compiles there without the on-disk cache, about
a minute); with fast-math on, rounding depends on how LLVM arranges the code, and the
statistical checks of ``benchmarks/bench.py`` take over.
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

RECORDED = ROOT / "tests" / "data" / "exact_runs.json"


#: The speed-change rules these fingerprints were recorded under, before the transition step
#: and the nearest-touchdown rule existed (E17): with them, the new code paths are not taken.
LEGACY = ["gait.switching=step_start", "gait.transition=jump"]


@pytest.fixture(scope="module")
def fingerprints(tmp_path_factory):
    out = tmp_path_factory.mktemp("exact") / "runs.json"
    env = {**os.environ, "MLFLC_FASTMATH": "0"}
    script = str(ROOT / "benchmarks" / "record_exact.py")
    subprocess.run([sys.executable, script, str(out), *LEGACY], env=env, check=True)
    return json.loads(out.read_text())


@pytest.mark.parametrize("config", sorted(json.loads(RECORDED.read_text())))
def test_shipped_config_is_bit_identical_to_the_recorded_build(fingerprints, config):
    recorded = json.loads(RECORDED.read_text())[config]
    got = fingerprints[config]
    assert got["touchdowns"] == recorded["touchdowns"]
    changed = [key for key in recorded if got.get(key) != recorded[key]]
    assert not changed, f"{config}: changed {changed}"
