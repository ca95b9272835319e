"""Speed of the Rerun recording (not a test): run.rrd of the 10 s headline run.

    python benchmarks/bench_rerun.py [RUN_DIR]

Without RUN_DIR it makes the headline run once (results go to a temporary folder).  Reports the
first write in a fresh process (rerun-sdk imported and warmed up by that call) and the best of 5
further writes, and the file size.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))          # this tree's nfexp


def main(argv: list[str]) -> int:
    if argv:
        folder = Path(argv[0])
    else:
        tmp = Path(tempfile.mkdtemp())
        out = subprocess.run([sys.executable, "-m", "nfexp.cli", "run", str(ROOT / "experiments" / "headline.yaml"),
                              "--out", str(tmp), "-q"], cwd=ROOT, capture_output=True, text=True, check=True)
        folder = Path(out.stdout.strip())
    t0 = time.perf_counter()
    from nfexp.review.rerun import write_recording
    import rerun  # noqa: F401

    t_import = time.perf_counter() - t0
    t1 = time.perf_counter()
    path = write_recording(folder)
    first = time.perf_counter() - t1
    times = []
    for _ in range(5):
        t = time.perf_counter()
        write_recording(folder)
        times.append(time.perf_counter() - t)
    import pandas as pd

    n = len(pd.read_parquet(folder / "timeseries.parquet", columns=["t"]))
    print(f"run folder        {folder}  ({n} samples)")
    print(f"import            {t_import * 1e3:.0f} ms  (nfexp.review.rerun + rerun-sdk)")
    print(f"first write       {first * 1e3:.0f} ms")
    print(f"best of 5 writes  {min(times) * 1e3:.0f} ms")
    print(f"run.rrd           {path.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
