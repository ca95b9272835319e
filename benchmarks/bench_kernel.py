"""Benchmark: simulation speed of the compiled kernel and of `nfexp run` end to end.

Run:  python benchmarks/bench_kernel.py [--repeat 7] [--python-steps 300]

Prints, for the headline experiment (10 s at 1 kHz, RK4, 274 states): the kernel wall time
(JIT compile excluded; best of --repeat), the real-time factor, the same for the sampled mode
and for the PD baseline, the plain-Python (NFEXP_JIT=0) cost per step measured on a short run
in a subprocess, and the warm end-to-end time of `nfexp run experiments/headline.yaml`.
Not a test: the figures go in the issue notes and the manual (docs/experiments.md: Speed).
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
sys.path.insert(0, str(ROOT))


def best_kernel(path: str, sets: list[str], repeat: int) -> tuple[float, float]:
    from nfexp import load_experiment, resolve, simulate

    exp = resolve(load_experiment(ROOT / path, sets=sets))
    walls = [simulate(exp).wall_s for _ in range(repeat)]
    return min(walls), exp.simulation.t_end


def python_per_step(steps: int) -> float:
    code = (
        "import time,sys; from nfexp import load_experiment, resolve, simulate;"
        f"exp=resolve(load_experiment(r'{ROOT / 'experiments/headline.yaml'}', sets=['simulation.t_end={steps / 1000}']));"
        "r=simulate(exp); print(r.wall_s/r.n_steps)")
    env = dict(os.environ, NFEXP_JIT="0")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def end_to_end(repeat: int) -> float:
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run(["nfexp", "run", str(ROOT / "experiments/headline.yaml"), "--out", tmp, "-q"],
                           check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--python-steps", type=int, default=300)
    args = ap.parse_args()
    rows = []
    for label, path, sets in [
        ("headline continuous", "experiments/headline.yaml", []),
        ("headline sampled 1 kHz", "experiments/headline.yaml", ["simulation.controller=sampled"]),
        ("baseline-pd continuous", "experiments/baseline-pd.yaml", []),
    ]:
        wall, t_end = best_kernel(path, sets, args.repeat)
        steps = round(t_end / 1e-3)
        rows.append((label, wall, t_end / wall, 1e6 * wall / steps))
    for label, wall, rtf, us in rows:
        print(f"{label:26s} kernel {wall * 1e3:7.1f} ms   {rtf:6.0f}x real time   {us:5.2f} us/step")
    py = python_per_step(args.python_steps)
    jit_us = rows[0][3]
    print(f"plain Python (NFEXP_JIT=0) {py * 1e6:8.1f} us/step   compiled/plain speed-up {py * 1e6 / jit_us:6.0f}x")
    e2e = end_to_end(max(3, args.repeat // 2))
    print(f"nfexp run headline.yaml end to end (warm, best): {e2e:.2f} s")


if __name__ == "__main__":
    main()
