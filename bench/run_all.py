"""Run every bench/bench_*.py in turn (each prints its own side-by-side table).

Usage: python bench/run_all.py [NAME_SUBSTRING ...]
Benchmarks print numbers; they never fail on a slow machine. A script that crashes is reported and
makes the exit code non-zero.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if argv:
        scripts = [s for s in scripts if any(a in s.name for a in argv)]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    failed = []
    for script in scripts:
        print(f"\n=== {script.name} ===", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script)], env=env, cwd=HERE.parent)
        print(f"--- {script.name}: {'ok' if rc == 0 else f'FAILED rc={rc}'} in {time.perf_counter() - t0:.1f} s")
        if rc != 0:
            failed.append(script.name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
