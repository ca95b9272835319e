"""Issue 18 §3 (first part): the compliant headline against the rigid one as the stiffness grows.

    python benchmarks/contact_convergence.py      (not a test; about a minute; numbers in docs/model.md;
                                                    writes docs/studies/contact_convergence.png)

The 10 s headline with a constant force, continuous mode, dt = 1 ms; for each k the damping is
c = sqrt(0.4 k) (about half of critical for a 0.4 kg effective tip mass) and the sub-steps
N = ceil(sqrt(k / 0.4) dt / 0.6).
"""
import math, numpy as np, pandas as pd
from nfexp.config import load_experiment
from nfexp.prepare import resolve
from nfexp.sim.engine import run_in_memory
from nfexp.runs.metrics import compute_metrics
def go(sets):
    exp = resolve(load_experiment("experiments/headline.yaml", sets=sets))
    s, sig, rb = run_in_memory(exp)
    m = compute_metrics(pd.DataFrame(sig, columns=s.columns), exp.metrics.last_window, exp.metrics.force_from)
    return s.status, m
C = ["reference.force.profile=constant"]
ROWS = []
st, r = go(C)
print(f"rigid: F rms {r['force_err_rms_pct']:.5f} % e_rms_last {r['e_rms_last']*1e3:.5f} mrad")
for k in (1e3, 1e4, 1e5, 1e6, 1e7, 1e8):
    n = max(1, math.ceil(math.sqrt(k / 0.4) * 1e-3 / 0.6))
    c = math.sqrt(0.4 * k)
    st, m = go(C + ["constraint.contact=compliant", f"constraint.compliant.stiffness={k}", f"constraint.compliant.damping={c:.4g}",
                    f"constraint.compliant.substeps={n}"])
    if m.get("force_err_rms_pct") is None:
        print(f"k={k:.0e} N={n} c={c:.3g}: {st}"); continue
    ROWS.append((k, m['force_err_rms_pct'], m['e_rms_last']))
    print(f"k={k:.0e} N={n} c={c:.3g}: {st} F rms {m['force_err_rms_pct']:.5f} % (rigid +{m['force_err_rms_pct']-r['force_err_rms_pct']:+.5f} pp) "
          f"e_rms_last {m['e_rms_last']*1e3:.5f} mrad ({100*(m['e_rms_last']/r['e_rms_last']-1):+.3f} %) losses {m['contact_losses']} pen_max {m['penetration_max']:.3e}")


def figure(rows, rigid, out="docs/studies/contact_convergence.png"):
    """The metrics against k approaching the rigid values (issue 18 §3)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ks = [r[0] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, i, name, scale in ((axes[0], 1, "force error RMS [%]", 1.0), (axes[1], 2, "e RMS, last 2 s [mrad]", 1e3)):
        ax.semilogx(ks, [r[i] * scale for r in rows], "o-", label="compliant")
        ax.axhline(rigid[i - 1] * scale, color="0.4", ls="--", label="rigid")
        ax.set_xlabel("contact stiffness k [N/m]")
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.suptitle("The compliant headline (constant force, continuous, c = sqrt(0.4 k)) against the rigid one", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


figure(ROWS, (r['force_err_rms_pct'], r['e_rms_last']))
