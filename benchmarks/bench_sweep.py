"""Scaling of sweeps: a 64-run sweep of the headline experiment on 1 and 2 local workers, and the
per-run overhead of the sweep machinery against the bare run.  Not a test; run it when the machine
is quiet (it prints the load average before and after):

    python benchmarks/bench_sweep.py [--runs 64] [--jobs 1 2] [--repeat 1] [--dask] [--update]

* **bare run**: one headline run as ``nfexp run`` makes it, minus starting Python: ``prepare`` (read,
  override, validate, resolve, pack) and ``run_to_folder`` (10 s simulated, its folder written), in a
  warm process, the median of 12, measured before and after the sweeps (the lower is kept: the
  machine is shared); and the kernel alone (what metrics.json calls wall_s);
* **sweep**: ``nfexp sweep experiments/headline.yaml -p K_F=... -p F_W=...`` (8 x 8 runs) through the
  library, from reading the files to the last summary write: building and validating the 64
  configs, forking the pool, the runs, the summary rewrites; Python's own start-up and imports
  are excluded and reported apart (``python -m nfexp.cli --help``);
* **overhead per run** = sweep time on 1 worker / runs - bare run, as a fraction of the bare run;
* **speed-up** = time on 1 worker / time on 2 workers.

``--update`` writes the figures into the manual, docs/studies.md (between the scaling-table markers).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def bare(n: int = 12) -> tuple[float, float]:
    from nfexp.build import prepare
    from nfexp.review import run_to_folder

    f = ROOT / "experiments" / "headline.yaml"
    exp, _ = prepare(f)
    d = Path(tempfile.mkdtemp(prefix="bench-bare-"))
    run_to_folder(exp, d)                       # warm: kernels, imports, provenance
    walls, kernels = [], []
    for i in range(n):
        t = time.perf_counter()
        exp, _ = prepare(f, sets=[f"controller.gains.K_F={0.5 + 0.1 * i}"])
        r = run_to_folder(exp, d)
        walls.append(time.perf_counter() - t)
        kernels.append(r.metrics["wall_s"])
    shutil.rmtree(d)
    return statistics.median(walls), statistics.median(kernels)


def sweep_once(runs: int, jobs: int | None, dask: str | None = None) -> tuple[float, dict]:
    from nfexp.studies.runner import Options
    from nfexp.studies.sweep import load_quick, run_sweep

    side = round(runs ** 0.5)
    other = runs // side
    d = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    t0 = time.perf_counter()
    sw = load_quick(ROOT / "experiments" / "headline.yaml",
                    [f"controller.gains.K_F=linspace(0.5,2,{side})", f"controller.adaptation.F_W=linspace(10,30,{other})"])
    t1 = time.perf_counter()
    outcome, rows = run_sweep(sw, d / "sweep", Options(jobs=jobs, dask=dask))
    t2 = time.perf_counter()
    assert outcome.state == "complete" and outcome.counts.ok == len(sw.runs), outcome
    walls = [r["wall_s"] for r in rows]
    shutil.rmtree(d)
    return t2 - t0, {"build_s": t1 - t0, "run_s": t2 - t1, "runs": len(sw.runs),
                     "median_run_wall_s": statistics.median(walls)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="sweeps per job count (the best is kept)")
    ap.add_argument("--dask", action="store_true", help="also run on a Dask LocalCluster of 2 workers")
    ap.add_argument("--update", action="store_true", help="write the figures into docs/studies.md")
    a = ap.parse_args()
    before = load()
    print(f"{os.cpu_count()} cores; before: {before}")
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "nfexp.cli", "--help"], cwd=ROOT, capture_output=True, check=True)
    print(f"python start-up and CLI imports (excluded below): {time.perf_counter() - t:.2f} s")
    b, k = bare()
    print(f"bare headline run (prepare + run_to_folder, warm): {b * 1e3:.0f} ms, of which the kernel {k * 1e3:.0f} ms")
    res = {}
    for j in a.jobs:
        best = None
        for _ in range(a.repeat):
            tot, info = sweep_once(a.runs, j)
            if best is None or tot < best[0]:
                best = (tot, info)
        res[j] = best
        tot, info = best
        per = tot / info["runs"]
        print(f"{info['runs']} runs on {j} worker(s): {tot:.2f} s (building and checking {info['build_s']:.2f} s, "
              f"running {info['run_s']:.2f} s); {per * 1e3:.0f} ms per run, median run wall {info['median_run_wall_s'] * 1e3:.0f} ms")
    b2, k2 = bare()
    print(f"bare headline run again: {b2 * 1e3:.0f} ms, of which the kernel {k2 * 1e3:.0f} ms")
    if b2 < b:
        b, k = b2, k2
    if 1 in res:
        per1 = res[1][0] / res[1][1]["runs"]
        print(f"overhead per run beyond the bare run on 1 worker: {(per1 / b - 1) * 100:+.1f} % "
              f"(against the kernel alone: {(per1 / k - 1) * 100:+.0f} %)")
        for j in res:
            if j != 1:
                print(f"speed-up on {j} workers: {res[1][0] / res[j][0]:.2f}x")
    dask_s = None
    if a.dask:
        dask_s, info = sweep_once(a.runs, 2, dask="local")
        print(f"{info['runs']} runs on a Dask LocalCluster of 2 workers: {dask_s:.2f} s (incl. starting the cluster)")
    after = load()
    print(f"after: {after}")
    if a.update and 1 in res and 2 in res:
        n = res[1][1]["runs"]
        lines = ["| | time for the sweep | per run | run wall (median) |", "|---|---:|---:|---:|",
                 f"| bare run (prepare + run_to_folder), warm | | {b * 1e3:.0f} ms (kernel {k * 1e3:.0f} ms) | |"]
        for j in (1, 2):
            tot, info = res[j]
            lines.append(f"| {n} runs, {j} worker{'s' if j > 1 else ''} | {tot:.2f} s | {tot / n * 1e3:.0f} ms | "
                         f"{info['median_run_wall_s'] * 1e3:.0f} ms |")
        if dask_s is not None:
            lines.append(f"| {n} runs, Dask LocalCluster of 2 (started in the time) | {dask_s:.2f} s | "
                         f"{dask_s / n * 1e3:.0f} ms | |")
        per1 = res[1][0] / n
        text = ("\n".join(lines) + "\n\n"
                f"Speed-up on 2 workers: **{res[1][0] / res[2][0]:.2f}x**; overhead per run beyond the bare run on "
                f"1 worker: **{(per1 / b - 1) * 100:+.1f} %** (building and checking the {n} configs included; "
                f"against the kernel alone {(per1 / k - 1) * 100:+.0f} %: writing a run folder costs more than "
                f"simulating it). Measured on the shared 2-core machine with a load average of {before.split()[2]} "
                f"before and {after.split()[2]} after (1-minute).\n")
        import re

        readme = ROOT / "docs" / "studies.md"
        src = readme.read_text()
        start, end = "<!-- scaling-table:start -->", "<!-- scaling-table:end -->"
        readme.write_text(re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: f"{start}\n{text}{end}", src,
                                 flags=re.S))
        print("docs/studies.md: scaling-table updated")


if __name__ == "__main__":
    main()
