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
* **speed-up** = time on 1 worker / time on 2 workers;
* **breakdown** (issue 17): where a run's time goes in a worker, for ``keep: full`` (a run folder
  each) and ``keep: decimated`` (the study's dataset, no run folder): validation, resolve, pack,
  kernel, metrics, writing, the rest; timed by wrapping each step in the warm process, 12 runs;
* **per-run cost / kernel** inside a sweep of each ``keep`` on 1 worker: the running phase (pool
  started, runs, batches written; the plan's building and checking excluded, reported apart)
  divided by the runs, against the median kernel wall time of the same runs.

``--update`` writes the figures into the manual, docs/studies.md (between the scaling-table and
keep-table markers).
"""
from __future__ import annotations

import argparse
import importlib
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
    from nfexp.prepare import prepare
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


def sweep_once(runs: int, jobs: int | None, dask: str | None = None, keep: str = "full",
               t_end: float | None = None) -> tuple[float, dict]:
    from nfexp.studies.runner import Options
    from nfexp.studies.sweep import load_quick, run_sweep

    side = round(runs ** 0.5)
    other = runs // side
    d = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    t0 = time.perf_counter()
    sw = load_quick(ROOT / "experiments" / "headline.yaml",
                    [f"controller.gains.K_F=linspace(0.5,2,{side})", f"controller.adaptation.F_W=linspace(10,30,{other})"],
                    extra_sets=[f"simulation.t_end={t_end}"] if t_end else None)
    sw.keep = keep
    t1 = time.perf_counter()
    outcome, rows = run_sweep(sw, d / "sweep", Options(jobs=jobs, dask=dask))
    t2 = time.perf_counter()
    assert outcome.state == "complete" and outcome.counts.ok == len(sw.runs), outcome
    walls = [r["wall_s"] for r in rows]
    kernels = [r["kernel_wall_s"] for r in rows]
    files = sum(len(f) for _, _, f in os.walk(d / "sweep"))
    shutil.rmtree(d)
    return t2 - t0, {"build_s": t1 - t0, "run_s": t2 - t1, "runs": len(sw.runs),
                     "median_run_wall_s": statistics.median(walls), "median_kernel_s": statistics.median(kernels),
                     "kernel_sum_s": sum(kernels), "files": files}


STEPS = ("validation", "resolve", "pack", "kernel", "metrics", "writing", "rest")


def breakdown(keep: str, n: int = 12) -> dict[str, float]:
    """Median ms per step of a run in a (warm) worker process, for ``keep`` (full: run_to_folder
    into a run folder; decimated: the lean run of a dataset study)."""
    from contextlib import ExitStack
    from unittest import mock

    import nfexp.runs.folder as folder
    import nfexp.runs.metrics as metrics
    resolve_mod = importlib.import_module("nfexp.prepare.resolve")
    import nfexp.sim.engine as engine
    from nfexp.config import Experiment
    from nfexp.studies import worker
    from nfexp.studies.executors import task_of
    from nfexp.studies.store import StudyFolder
    from nfexp.studies.sweep import load_quick

    sw = load_quick(ROOT / "experiments" / "headline.yaml", [f"controller.gains.K_F=linspace(0.5,2,{n + 1})"])
    d = Path(tempfile.mkdtemp(prefix="bench-breakdown-"))
    store = StudyFolder(d, "sweep")
    lean = {"keep": keep, "decimate_hz": 100.0}
    worker.warm({sw.runs[0].mode: sw.runs[0].config})
    worker.preload()
    worker.execute({**task_of(sw.runs[0], store), "check_id": False, **lean})      # warm
    acc: dict[str, float] = {}

    def timed(step, fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[step] = acc.get(step, 0.0) + time.perf_counter() - t
        return wrapper

    per: dict[str, list[float]] = {s: [] for s in STEPS}
    with ExitStack() as st:
        vj = Experiment.model_validate_json
        st.enter_context(mock.patch.object(Experiment, "model_validate_json", timed("validation", vj)))
        st.enter_context(mock.patch.object(folder, "resolve", timed("resolve", folder.resolve)))
        st.enter_context(mock.patch.object(resolve_mod, "resolve", timed("resolve", resolve_mod.resolve)))
        st.enter_context(mock.patch.object(engine, "pack", timed("pack", engine.pack)))
        for name in ("update", "result"):
            st.enter_context(mock.patch.object(metrics.MetricsAccumulator, name,
                                               timed("metrics", getattr(metrics.MetricsAccumulator, name))))
        for name in ("dump_yaml", "write_json", "write_text"):
            st.enter_context(mock.patch.object(folder, name, timed("writing", getattr(folder, name))))
        for name in ("write", "close"):
            st.enter_context(mock.patch.object(folder.ParquetStream, name,
                                               timed("writing", getattr(folder.ParquetStream, name))))
        for s in sw.runs[1:]:
            acc.clear()
            t = time.perf_counter()
            r = worker.execute({**task_of(s, store), "check_id": False, **lean})
            total = time.perf_counter() - t
            acc["kernel"] = r["kernel_wall_s"]
            acc["rest"] = total - sum(acc.get(k, 0.0) for k in STEPS if k != "rest")
            for k in STEPS:
                per[k].append(acc.get(k, 0.0))
            per.setdefault("total", []).append(total)
    shutil.rmtree(d)
    return {k: statistics.median(v) * 1e3 for k, v in per.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="sweeps per job count (the best is kept)")
    ap.add_argument("--dask", action="store_true", help="also run on a Dask LocalCluster of 2 workers")
    ap.add_argument("--update", action="store_true", help="write the figures into docs/studies.md")
    ap.add_argument("--keep", nargs="+", default=["full", "decimated", "summary"],
                    help="the keep settings whose per-run cost is measured on 1 worker")
    ap.add_argument("--only-keep", action="store_true", help="measure only the breakdown and the keep table")
    a = ap.parse_args()
    if a.only_keep:
        keep_table(a)
        return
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


def keep_table(a) -> list[str]:
    """The breakdown of a run and the per-run cost / kernel inside a sweep of each ``keep``."""
    print(f"load average before: {load()}")
    lines = ["| keep | validation | resolve | pack | kernel | metrics | writing | rest | run in worker |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for keep in ("full", "decimated"):
        b = breakdown(keep)
        print(f"breakdown of a run in a worker, keep: {keep} (median ms): "
              + ", ".join(f"{k} {b[k]:.1f}" for k in STEPS) + f"; total {b['total']:.1f}")
        lines.append(f"| {keep} | " + " | ".join(f"{b[k]:.1f}" for k in STEPS) + f" | {b['total']:.1f} ms |")
    lines += ["", "| keep | runs | plan built and checked | running | per run | kernel (median) | per run / kernel | files |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for keep in a.keep:
        best = None
        for _ in range(a.repeat):
            tot, info = sweep_once(a.runs, 1, keep=keep)
            if best is None or info["run_s"] < best[1]["run_s"]:
                best = (tot, info)
        tot, info = best
        per = info["run_s"] / info["runs"]
        ratio = per / info["median_kernel_s"]
        print(f"keep: {keep}, {info['runs']} runs on 1 worker: plan {info['build_s']:.2f} s, running {info['run_s']:.2f} s; "
              f"{per * 1e3:.1f} ms per run, kernel median {info['median_kernel_s'] * 1e3:.1f} ms: "
              f"per run / kernel = {ratio:.2f}x ({(tot / info['runs']) / info['median_kernel_s']:.2f}x with the plan); "
              f"{info['files']} files")
        lines.append(f"| {keep} | {info['runs']} | {info['build_s']:.2f} s | {info['run_s']:.2f} s | {per * 1e3:.1f} ms | "
                     f"{info['median_kernel_s'] * 1e3:.1f} ms | **{ratio:.2f}x** ({(tot / info['runs']) / info['median_kernel_s']:.2f}x "
                     f"with the plan) | {info['files']} |")
    after = load()
    print(f"load average after: {after}")
    text = "\n".join(lines) + (f"\n\nMeasured on the shared 2-core machine, load average {after.split()[2]} "
                                f"(1-minute) after.\n")
    if a.update:
        import re

        doc = ROOT / "docs" / "studies.md"
        src = doc.read_text()
        start, end = "<!-- keep-table:start -->", "<!-- keep-table:end -->"
        doc.write_text(re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: f"{start}\n{text}{end}", src,
                              flags=re.S))
        print("docs/studies.md: keep-table updated")
    return lines


if __name__ == "__main__":
    main()
