"""Benchmark: writing a very wide table (a 99 001-column rule base logged every step).

    python benchmarks/bench_wide.py [--rows 300] [--min-rows 1,128,256] [--run]

Not a test (minutes on a loaded machine; numbers in docs/runs.md).  Two measurements:

* the writer alone (``nfexp.runs.files.ParquetStream``): ``--rows`` rows of 99 001 float columns
  written in chunks of 40 rows (what ``chunk_steps_cap`` gives that width), for each minimum of
  rows a group (``--min-rows``; 1 is the bound by bytes alone: 21 rows a group); wall time, parts,
  rows a group, and the writer's peak memory above the table held in memory (the process's peak
  RSS, in a fresh subprocess each, minus the same process's RSS before the writer starts);
* with ``--run``: ``nfexp run`` end to end of the headline with 88 subsystems of 15 x 15 rules
  (19 800 rules: 99 001 rule-base columns), ``output.rulebase_every: 1``, ``t_end`` 0.3 s, for
  each ``--min-rows`` too.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WRITER = r'''
import resource, shutil, sys, tempfile, time
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[3])
from nfexp.runs.files import ParquetStream

rows, min_rows = int(sys.argv[1]), int(sys.argv[2])
cols = ["t"] + [f"w{i}" for i in range(99_000)]
x = np.random.default_rng(0).standard_normal((rows, len(cols)))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
d = Path(tempfile.mkdtemp())
t0 = time.perf_counter()
s = ParquetStream(d / "rulebase.parquet", cols, min_rows=min_rows)
for i in range(0, rows, 40):
    s.write(x[i:i + 40])
s.close()
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
shutil.rmtree(d)
print(f"{min_rows:>8} {s.group_rows:>10} {s.n_parts:>5} {wall:>8.1f} s {(peak - before) / 1024:>8.0f} MB")
'''


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=300)
    ap.add_argument("--min-rows", default="1,128,256")
    ap.add_argument("--run", action="store_true")
    a = ap.parse_args()
    print(f"writer alone: {a.rows} rows x 99 001 columns")
    print(f"{'min_rows':>8} {'group_rows':>10} {'parts':>5} {'wall':>10} {'peak':>11}")
    for m in [int(v) for v in a.min_rows.split(",")]:
        subprocess.run([sys.executable, "-c", WRITER, str(a.rows), str(m), str(ROOT)], check=True)
    if a.run:
        with tempfile.TemporaryDirectory() as d:
            sets = ["simulation.t_end=0.3", "output.rulebase_every=1", "controller.compensator.initial_weights=zeros"]
            sub = ["[" + ", ".join(
                f"{{target: g{k % 6 + 1}, output: {1 if k % 6 < 3 else 2}, inputs: "
                f"[{{signal: {('theta', 'dtheta', 'theta')[k % 3]}, n: 15}}, "
                f"{{signal: {('dv', 'v', 'dtheta')[k % 3]}, n: 15}}]}}" for k in range(88)) + "]"]
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            args = ["run", str(ROOT / "experiments" / "headline.yaml"), "--out", d, "-q",
                    *sum((["--set", s] for s in sets), []), "--set", f"controller.compensator.subsystems={sub[0]}"]
            for m in [int(v) for v in a.min_rows.split(",")]:
                # the run as `nfexp run` does it, with MIN_GROUP_ROWS set first (1: the bound by bytes alone)
                code = (f"import sys; import nfexp.runs.files as f; f.MIN_GROUP_ROWS = {m}; from nfexp.cli import main; "
                        f"sys.argv = ['nfexp'] + {args!r}; main()")
                t0 = time.perf_counter()
                p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
                wall = time.perf_counter() - t0
                print(f"nfexp run, 19 800 rules, rule base every step, 0.3 s, min_rows {m}: exit {p.returncode}, "
                      f"{wall:.1f} s wall" + (f" ({p.stderr.strip()[-300:]})" if p.returncode else ""))


if __name__ == "__main__":
    main()
