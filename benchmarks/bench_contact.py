"""Issue 18 §1: the cost of a stiff compliant contact against the rigid kernel, and its step halving.

    python benchmarks/bench_contact.py      (not a test; about a minute; numbers in docs/model.md)

The 10 s headline with a constant force (the ramped one falls off a one-sided surface), rigid and
compliant at k = 1e7 N/m, c = 1000 N s/m, dt = 1 ms with 4, 8, 16, 32 RK4 sub-steps; wall times are
the best and the median of 5 (JIT compile excluded).
"""
import time, numpy as np, pandas as pd
from nfexp.config import load_experiment
from nfexp.prepare import resolve
from nfexp.sim.engine import run_in_memory
from nfexp.runs.metrics import compute_metrics
def go(sets, reps=5):
    exp = resolve(load_experiment("experiments/headline.yaml", sets=sets))
    run_in_memory(exp)
    ws = []
    for _ in range(reps):
        t0 = time.perf_counter(); s, sig, rb = run_in_memory(exp); ws.append(time.perf_counter() - t0)
    m = compute_metrics(pd.DataFrame(sig, columns=s.columns), exp.metrics.last_window, exp.metrics.force_from)
    return min(ws), np.median(ws), m, pd.DataFrame(sig, columns=s.columns)
C = ["reference.force.profile=constant"]
wr, mr, m_r, s_r = go(C)
print(f"rigid (force constant): min {wr:.3f} median {mr:.3f} s  F rms {m_r['force_err_rms_pct']:.6f} e_rms_last {m_r['e_rms_last']:.6e}")
res = {}
for n in (4, 8, 16, 32):
    w, md, m, s = go(C + ["constraint.contact=compliant", "constraint.compliant.stiffness=1e7", "constraint.compliant.damping=1000",
                          f"constraint.compliant.substeps={n}"])
    res[n] = s
    print(f"k=1e7 substeps {n}: min {w:.3f} median {md:.3f} s ({w/wr:.1f}x min, {md/mr:.1f}x median) F rms {m['force_err_rms_pct']:.6f} "
          f"e_rms_last {m['e_rms_last']:.6e} lam_peak {m['lam_peak']:.5f} pen_max {m['penetration_max']:.4e} losses {m['contact_losses']}")
for a, b in ((4, 8), (8, 16), (16, 32)):
    print(f"step halving {a}->{b}: max|dlam| {np.abs(res[a].lam - res[b].lam).max():.3e} N/m, max|de| {np.abs(res[a].e - res[b].e).max():.3e} rad")
