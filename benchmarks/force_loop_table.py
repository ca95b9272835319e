"""The sampled force loop's limit: force error against K_F and the controller rate, delay 0 and 1.

Run:  python benchmarks/force_loop_table.py [--update]   (--update rewrites the table in docs/fmu.md)

The headline recipe (experiments/headline.yaml) in sampled mode, 10 s, plant RK4 at 1 ms; the
controller at 1 kHz, 500 Hz and 200 Hz with no delay (delay 0: a Gauss-Seidel co-simulation)
and with one period of delay (delay 1: a Jacobi master such as libcosim or Ecos).  Each cell is
the force error RMS from t = 2 s in per cent of the desired force (and its maximum); "diverged"
when the run stopped.  Theory (docs/fmu.md): lam_k ~ lam_free - K_F lam_(k-1-delay), so |z| = K_F
(delay 0) or sqrt(K_F) (delay 1), marginal at K_F = 1.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nfexp import load_experiment, resolve, simulate  # noqa: E402
from nfexp.runs.metrics import compute_metrics  # noqa: E402

K_F = (0.3, 0.5, 0.7, 0.9, 1.0)
RATES = ((0.001, "1 kHz"), (0.002, "500 Hz"), (0.005, "200 Hz"))


def cell(kf: float, cdt: float, delay: int) -> str:
    sets = ["simulation.controller=sampled", f"simulation.controller_dt={cdt}", f"simulation.delay={delay}",
            f"controller.gains.K_F={kf}"]
    exp = resolve(load_experiment(ROOT / "experiments" / "headline.yaml", sets=sets))
    r = simulate(exp)
    if r.status != "ok":
        return f"diverged at {r.t_stop:.2g} s"
    m = compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from)
    return f"{m['force_err_rms_pct']:.3g} ({m['force_err_max_pct']:.3g})"


def table() -> str:
    head = "| delay | rate | " + " | ".join(f"K_F = {k:g}" for k in K_F) + " |"
    out = [head, "|" + "---|" * (2 + len(K_F))]
    for delay in (0, 1):
        for cdt, label in RATES:
            out.append(f"| {delay} | {label} | " + " | ".join(cell(k, cdt, delay) for k in K_F) + " |")
    return "\n".join(out) + "\n"


def main(argv) -> int:
    t = table()
    print(t, end="")
    if "--update" in argv:
        readme = ROOT / "docs" / "fmu.md"
        text = readme.read_text()
        pat = re.compile(r"(<!-- force-loop-table:start -->\n).*?(<!-- force-loop-table:end -->)", re.S)
        if not pat.search(text):
            print("docs/fmu.md has no force-loop-table markers", file=sys.stderr)
            return 1
        readme.write_text(pat.sub(lambda m: m.group(1) + t + m.group(2), text))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
