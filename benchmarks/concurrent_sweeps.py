"""Two identical sweeps into the same --out, started together: one runs, the other is refused.

Starts ``--pairs`` (20) back-to-back pairs of ``mlflc sweep-poles SPEC --out DIR`` as two
subprocesses each, 0 s apart (the second is started right after the first, before either
has read its spec), each pair into a fresh folder. A pair is as it should be when one exits
0 and the other 2 (refused: "another sweep is writing it", or "already exists" when the
first had finished), with no traceback, and the folder then holds only the finished file,
which opens and has every row done. Prints one line per pair and the count; nothing is
asserted (the exit code says whether every pair was as it should be).

    .venv/bin/python benchmarks/concurrent_sweeps.py [--pairs 20] [--workers 1]
"""

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import yaml

from mlflc.status import RunStatus

ROOT = Path(__file__).resolve().parents[1]
FIG09 = ROOT / "configs" / "paper" / "fig09_small_error.yaml"
MLFLC = str(Path(sys.executable).with_name("mlflc"))
SPEC = {
    "name": "pair",
    "base": str(FIG09),
    "overrides": {"simulation.duration": 0.4},
    "grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6], "poles.real": [-1.0, -0.1794]},
    "designs": ["fig07_large_error", "fig09_small_error"],
}


def finished_file_is_whole(path: Path) -> str:
    """ "" when ``path`` opens and every row is done, else what is wrong."""
    try:
        with h5py.File(path, "r") as f:
            status = f["status"][:]
            pending = int(np.count_nonzero(status == RunStatus.PENDING))
            return f"{pending} row(s) pending" if pending else ""
    except (OSError, KeyError) as exc:
        return f"cannot be read ({exc})"


def run_pair(spec: Path, out: Path, workers: int) -> tuple[bool, str]:
    """Start two identical sweeps at once; (as it should be, one line saying what happened)."""
    command = [MLFLC, "sweep-poles", str(spec), "--workers", str(workers), "--out", str(out)]
    pair = [subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in pair]
    codes = sorted(code for code, _ in results)
    refused = [err for code, err in results if code == 2]
    left = sorted(p.name for p in out.iterdir()) if out.exists() else []
    problem = finished_file_is_whole(out / "pair.h5") if (out / "pair.h5").exists() else "no finished file"
    traceback = any("Traceback" in err for _, err in results)
    ok = codes == [0, 2] and left == ["pair.h5"] and not problem and not traceback
    why = refused[0].strip().splitlines()[-1] if refused else "nobody refused"
    return ok, f"exit codes {codes}, left {left}{', ' + problem if problem else ''}; refused: {why}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1, help="worker processes of each sweep")
    args = parser.parse_args()
    good = 0
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "pair.yaml"
        spec.write_text(yaml.safe_dump(SPEC, sort_keys=False))
        for k in range(args.pairs):
            ok, line = run_pair(spec, Path(tmp) / f"out{k}", args.workers)
            good += ok
            print(f"pair {k + 1:2d}: {'ok  ' if ok else 'BAD '} {line}", flush=True)
    print(f"{good}/{args.pairs} pairs: one sweep completed, the other was refused with exit 2, no file damaged")
    return 0 if good == args.pairs else 1


if __name__ == "__main__":
    sys.exit(main())
