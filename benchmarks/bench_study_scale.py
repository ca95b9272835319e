"""A study at scale (issue 17, section 3): N runs of the headline experiment (default 10 000, t_end =
2 s) kept as one dataset (``keep: decimated``) on 2 local workers.  Not a test; run it when the
machine is quiet (it prints the load average):

    python benchmarks/bench_study_scale.py [--runs 10000] [--jobs 2] [--t-end 2] [--no-kill] [--compare 5] [--update]
    python benchmarks/bench_study_scale.py --profile 1000      # where a run's time goes (plan and worker)

It measures, each in a fresh ``python -m nfexp.cli sweep`` process (Python's start-up included):

* **wall**: the whole sweep, from reading the file (the plan: every config built and checked) to
  the last batch, against the kernels' own time summed over the runs / the workers (the goal:
  at most 1.3x); the plan's time is reported apart (from the sweep's own progress);
* **peak memory of the coordinator** (its ``ru_maxrss``; the workers are other processes);
* **files** in the sweep folder;
* **kill -9 and resume** (unless ``--no-kill``): a second sweep killed (its process group) once a
  third of its runs are committed, then resumed: every run in the summary and the time series
  exactly once, the committed parts untouched;
* **the same as nfexp run** (``--compare K``): K runs of the sweep made with ``nfexp run`` one at a
  time from their stored configs: the largest relative difference of their metrics (not bit for
  bit: the metrics sum each chunk's rows, and where a run is cut into chunks depends on its timing)
  and the decimated series against every k-th row of the run's table (bit for bit).

``--update`` writes the figures into docs/studies.md (between the scale-table markers).

``--profile N`` first profiles (cProfile, in this process, one core) the plan of an N-run sweep and
the lean worker path of its runs (:func:`nfexp.studies.worker.execute_lean`, at most 300 of them),
and prints the breakdown per run: each part's share of the profiled time, applied to the part's
unprofiled CPU time (the profiler's own overhead is not counted as the code's).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the coordinator: the library's sweep, then its own peak memory on stdout
COORDINATOR = """
import resource, sys, time
from pathlib import Path
t0 = time.perf_counter()
from nfexp.studies.sweep import load_sweep_file, run_sweep
from nfexp.studies.runner import Options
sw = load_sweep_file(Path(sys.argv[1]))
t1 = time.perf_counter()
outcome, rows = run_sweep(sw, Path(sys.argv[2]), Options(jobs=int(sys.argv[3])))
t2 = time.perf_counter()
me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print(f"PLAN {t1 - t0:.3f} RUN {t2 - t1:.3f} STATE {outcome.state} OK {outcome.counts.ok} "
      f"MAXRSS_KB {me.ru_maxrss} CPU {me.ru_utime + me.ru_stime:.2f} KIDS {kids.ru_utime + kids.ru_stime:.2f}")
"""


def load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def sweep_file(tmp: Path, n: int, t_end: float) -> Path:
    a = max(1, round(n ** 0.5))
    b = max(1, n // a)
    f = tmp / "scale.yaml"
    f.write_text(json.dumps({
        "name": "scale", "base": str(ROOT / "experiments" / "headline.yaml"), "keep": "decimated",
        "set": [f"simulation.t_end={t_end}"],
        "axes": [{"path": "controller.gains.K_F", "values": f"linspace(0.5,2,{a})"},
                 {"path": "controller.adaptation.F_W", "values": f"linspace(10,30,{b})"}]}))
    return f


def coordinator(f: Path, out: Path, jobs: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", COORDINATOR, str(f), str(out), str(jobs)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})


#: the parts of a planned run's cost, (label, functions whose cumulative time is that part)
PLAN_PARTS = [("read, --set, validate (pydantic)", ("read_experiment",)), ("resolve (rule base, ranges)", ("resolve",)),
              ("pack (blocks, initial rule base)", ("pack",)), ("run id (dump, sha256)", ("run_id",)),
              ("resolved config as JSON", ("model_dump_json",)), ("blocks and sections pickled", ("dumps",))]
WORK_PARTS = [("config from JSON (pydantic)", ("model_validate_json",)),
              ("plan's blocks, sections (unpickled)", ("loads",)), ("pack (blocks, initial rule base)", ("pack",)),
              ("kernel (compiled loop)", ("run_continuous", "run_sampled")),
              ("metrics (accumulate, result)", ("update", "result")), ("id check", ("run_id",))]


def _breakdown(prof, top: str, parts, cpu_s: float, n: int) -> list[str]:
    """Lines: each part's ms per run (its share of ``top``'s profiled time times the unprofiled CPU time)."""
    import pstats

    st = pstats.Stats(prof).stats
    cum = {}
    for (path, _, fn), (_, _, _, ct, _) in st.items():
        pickled = fn.startswith("<built-in method _pickle.")          # pickle.loads / dumps: "loads", "dumps"
        fn = fn[len("<built-in method _pickle."):-1] if pickled else fn
        cum.setdefault(fn, 0.0)
        cum[fn] += ct if ("nfexp" in path or pickled or fn.startswith("run_") or fn.startswith("model_")) else 0.0
    total = cum.get(top, 0.0) or 1.0
    out, known = [], 0.0
    for label, fns in parts:
        t = sum(cum.get(f, 0.0) for f in fns)
        known += t
        out.append(f"  {label:<36} {1e3 * cpu_s * t / total / n:7.2f} ms  ({100 * t / total:4.1f} %)")
    out.append(f"  {'the rest':<36} {1e3 * cpu_s * max(total - known, 0) / total / n:7.2f} ms  "
               f"({100 * max(total - known, 0) / total:4.1f} %)")
    return out


def profile(n: int, t_end: float) -> str:
    """The breakdown of the plan and of the lean worker path per run (text, also printed)."""
    import cProfile

    from nfexp.studies import plan as plan_mod
    from nfexp.studies.sweep import load_sweep_file
    from nfexp.studies.worker import execute_lean, preload

    tmp = Path(tempfile.mkdtemp(prefix="bench-profile-"))
    load_sweep_file(sweep_file(tmp, 4, t_end))          # imports and caches, not the plan's cost
    f = sweep_file(tmp, n, t_end)
    old, plan_mod.PARALLEL_FROM = plan_mod.PARALLEL_FROM, 10 ** 12
    try:
        c0, w0 = time.process_time(), time.perf_counter()
        sw = load_sweep_file(f)
        plan_cpu, plan_wall = time.process_time() - c0, time.perf_counter() - w0
        prof = cProfile.Profile()
        prof.runcall(load_sweep_file, f)
    finally:
        plan_mod.PARALLEL_FROM = old
    runs = len(sw.runs)
    preload()
    tasks = [{"index": s.index, "run_id": s.run_id, "config": s.config, "mode": s.mode, "keep": "decimated",
              "decimate_hz": 100.0, "check_id": False, "lean": s.lean} for s in sw.runs[:300]]
    execute_lean(tasks[0])                               # the kernels loaded
    c0, w0 = time.process_time(), time.perf_counter()
    kern = sum(execute_lean(t)["kernel_wall_s"] for t in tasks)
    work_cpu, work_wall = time.process_time() - c0, time.perf_counter() - w0
    prof2 = cProfile.Profile()
    prof2.enable()
    for t in tasks:
        execute_lean(t)
    prof2.disable()
    shutil.rmtree(tmp, ignore_errors=True)
    m = len(tasks)
    lines = [f"profile (one core, load average {load()}): the plan of {runs} runs (serial) "
             f"{1e3 * plan_cpu / runs:.2f} ms CPU a run ({1e3 * plan_wall / runs:.2f} ms wall)",
             *_breakdown(prof, "load_sweep_file", PLAN_PARTS, plan_cpu, runs),
             f"the lean worker path (keep: decimated, t_end {t_end:g} s), {m} runs: {1e3 * work_cpu / m:.2f} ms CPU a run "
             f"({1e3 * work_wall / m:.2f} ms wall; kernel {1e3 * kern / m:.2f} ms wall: "
             f"run / kernel = {work_wall / kern:.2f}x)",
             *_breakdown(prof2, "execute_lean", WORK_PARTS, work_cpu, m)]
    text = "\n".join(lines)
    print(text, flush=True)
    return text


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--no-kill", action="store_true")
    ap.add_argument("--compare", type=int, default=5)
    ap.add_argument("--update", action="store_true")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="first profile an N-run plan and its runs")
    a = ap.parse_args()
    import pandas as pd

    prof_text = profile(a.profile, a.t_end) if a.profile else ""
    if a.runs <= 0:                     # --runs 0: the profile only
        return

    tmp = Path(tempfile.mkdtemp(prefix="bench-scale-"))
    f = sweep_file(tmp, a.runs, a.t_end)
    print(f"{os.cpu_count()} cores; load average before {load()}")
    out = tmp / "sweep"
    t = time.perf_counter()
    p = coordinator(f, out, a.jobs)
    stdout, stderr = p.communicate()
    wall = time.perf_counter() - t
    m = re.search(r"PLAN (\S+) RUN (\S+) STATE (\S+) OK (\d+) MAXRSS_KB (\d+) CPU (\S+) KIDS (\S+)", stdout)
    assert p.returncode == 0 and m, (stdout, stderr[-2000:])
    plan_s, run_s, state, ok, rss_kb = float(m[1]), float(m[2]), m[3], int(m[4]), int(m[5])
    cpu_me, cpu_kids = float(m[6]), float(m[7])
    t_sum = pd.read_parquet(out / "summary")
    n = len(t_sum)
    kernel_sum = float(t_sum["kernel_wall_s"].sum())
    ideal = kernel_sum / a.jobs
    n_files = sum(len(fs) for _, _, fs in os.walk(out))
    print(f"{n} runs (t_end {a.t_end:g} s, keep decimated) on {a.jobs} workers: {wall:.1f} s in all "
          f"(plan {plan_s:.1f} s, running {run_s:.1f} s; {state}, {ok} ok)")
    print(f"kernel time summed / {a.jobs}: {ideal:.1f} s -> wall / ideal = {wall / ideal:.2f}x "
          f"(running phase alone {run_s / ideal:.2f}x)")
    print(f"coordinator peak memory {rss_kb / 1024:.0f} MB; {n_files} files in the sweep folder")
    print(f"CPU per run: coordinator {1e3 * cpu_me / n:.2f} ms, workers and the plan's processes "
          f"{1e3 * cpu_kids / n:.2f} ms (the kernel {1e3 * kernel_sum / n:.2f} ms of it)")
    lines = [f"| runs | workers | wall | plan | running | kernels / {a.jobs} | wall / ideal | running / ideal | "
             f"coordinator peak | files |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
             f"| {n} | {a.jobs} | {wall:.1f} s | {plan_s:.1f} s | {run_s:.1f} s | {ideal:.1f} s | **{wall / ideal:.2f}x** | "
             f"{run_s / ideal:.2f}x | {rss_kb / 1024:.0f} MB | {n_files} |"]
    notes = []
    if not a.no_kill:
        out2 = tmp / "killed"
        p = coordinator(f, out2, a.jobs)
        t0 = time.monotonic()
        while True:
            try:
                done = len(pd.read_parquet(out2 / "summary")) if (out2 / "summary").exists() else 0
            except Exception:  # noqa: BLE001 - a part being renamed in
                done = 0
            if done >= n // 3 or p.poll() is not None or time.monotonic() - t0 > 3600:
                break
            time.sleep(0.2)
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        before = {q: q.stat().st_mtime_ns for q in (out2 / "summary").glob("part-*.parquet")}
        killed_at = len(pd.read_parquet(out2 / "summary"))
        p = coordinator(f, out2, a.jobs)
        p.communicate()
        again = pd.read_parquet(out2 / "summary")
        ts = pd.read_parquet(out2 / "timeseries", columns=["run_id"])
        once = (len(again) == n and again["run_id"].is_unique and set(ts["run_id"]) == set(again["run_id"])
                and ts.groupby("run_id").size().nunique() == 1
                and all(q.stat().st_mtime_ns == mt for q, mt in before.items()))
        print(f"kill -9 after {killed_at} committed runs, then resumed: {len(again)} runs, each exactly once: {once}")
        notes.append(f"killed (kill -9 of the coordinator and its workers) after {killed_at} committed runs and resumed: "
                     f"{len(again)} runs, each in the summary and the time series exactly once, the committed parts "
                     f"untouched: **{'yes' if once else 'NO'}**")
    if a.compare:
        from nfexp.config import Experiment
        from nfexp.runs.folder import run_to_folder
        from nfexp.studies.dataset import decimation, read_config, read_series

        worst, same = 0.0, True
        metrics = ["e_rms", "e_max", "e_rms_last", "tip_err_rms_last", "force_err_rms_pct", "force_err_max_pct",
                   "h_max", "effort_rms", "lam_peak"]
        d = tmp / "single"
        for rid in t_sum["run_id"].iloc[:: max(1, n // a.compare)][: a.compare]:
            exp = Experiment.model_validate_json(read_config(out, rid))
            r = run_to_folder(exp, d, run_id=rid)
            row = t_sum[t_sum["run_id"] == rid].iloc[0]
            for k in metrics:
                x, y = float(row[k]), float(r.metrics[k])
                worst = max(worst, abs(x - y) / max(abs(y), 1e-300))
            full = pd.read_parquet(r.folder / "timeseries.parquet")
            k = decimation(100.0, exp.simulation.dt, exp.output.every)
            same &= read_series(out, rid).to_numpy().tobytes() == full.iloc[::k].to_numpy().tobytes()
        print(f"{a.compare} runs against run_to_folder: largest relative metric difference {worst:.1e}; "
              f"series bit for bit: {same}")
        agree = ("bit for bit" if worst == 0.0 else
                 f"within a relative {worst:.0e} (a chunk's rows are summed, and where a run is cut into chunks "
                 f"depends on its timing)")
        notes.append(f"{a.compare} runs made again one at a time from their stored configs (as `nfexp run` makes them): "
                     f"metrics {agree}; the stored series every 100 Hz row of theirs, bit for bit: "
                     f"**{'yes' if same else 'NO'}**")
    after = load()
    print(f"load average after {after}")
    text = "\n".join(lines) + "\n\n" + "".join(f"* {x};\n" for x in notes) + (
        f"* measured on the shared 2-core machine, load average {after.split()[0]} (1-minute) after.\n") + (
        f"\nWhere a run's time goes (`--profile {a.profile}`):\n\n```text\n{prof_text}\n```\n" if prof_text else "")
    if a.update:
        doc = ROOT / "docs" / "studies.md"
        src = doc.read_text()
        start, end = "<!-- scale-table:start -->", "<!-- scale-table:end -->"
        doc.write_text(re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: f"{start}\n{text}{end}", src,
                              flags=re.S))
        print("docs/studies.md: scale-table updated")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
