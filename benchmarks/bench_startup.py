"""Benchmark: how fast the command line starts, against typer itself.

Run:  python benchmarks/bench_startup.py [--repeat 5]

Times, paired and interleaved (so a busy machine slows both alike), ``python -c "import typer"``,
``nfexp --help``, ``nfexp run --help``, ``nfexp schema`` and ``nfexp validate experiments/headline.yaml``
(fresh interpreters each time), and prints the medians and each command's ratio to ``import typer``.
The goal (issue 12): ``nfexp --help`` within 1.5x of ``import typer``.  Not a test: the figures go
in the issue notes and docs/tests.md; tests/test_startup.py checks what is imported.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NFEXP = [sys.executable, "-c", "import sys; from nfexp.cli import main; sys.argv[0] = 'nfexp'; main()"]
CASES = {
    "import typer": [sys.executable, "-c", "import typer"],
    "nfexp --help": NFEXP + ["--help"],
    "nfexp run --help": NFEXP + ["run", "--help"],
    "nfexp schema": NFEXP + ["schema"],
    "nfexp validate headline": NFEXP + ["validate", "experiments/headline.yaml"],
}


def once(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for cmd in CASES.values():            # warm the file cache and numba's nothing
        once(cmd)
    times: dict[str, list[float]] = {k: [] for k in CASES}
    for _ in range(args.repeat):
        for name, cmd in CASES.items():
            times[name].append(once(cmd))
    base = statistics.median(times["import typer"])
    print(f"{'command':28s} {'median s':>9s} {'x typer':>8s}")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:28s} {m:9.3f} {m / base:8.2f}")


if __name__ == "__main__":
    main()
