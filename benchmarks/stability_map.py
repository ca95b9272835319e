"""Issue 18 §3: the stability map of the sampled force loop against a compliant surface.

    python benchmarks/stability_map.py [--quick]     (not a test; a few minutes; numbers in docs/model.md)

For k in [1e3, 1e8] N/m and delay 0 and 1 at 1 kHz, the K_F limit predicted by the linearised
discrete-time model (nfexp.models.forceloop) and the one found by simulation (bisection on
nfexp.studies.forcemap.verdict in K_F in [0, 2], 2 % tolerance), without and with the force filter
(controller.force_filter = 50 Hz), and at delay 1 the measured limit with the delay-compensated law
(controller.delay_compensation: predictor; the linear model does not include it).  Writes
docs/studies/stability_map.png and prints two Markdown tables.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nfexp.studies import forcemap as fm  # noqa: E402

H = ROOT / "experiments" / "headline.yaml"
FILTER = 50.0


def main(argv) -> int:
    import numpy as np

    ks_sim = [1e3, 1e4, 1e5, 3e5, 1e6, 3e6, 1e7, 1e8] if "--quick" not in argv else [1e5, 1e6]
    ks_line = np.logspace(3, 8, 41)
    rows, curves = [], {}
    for delay in (0, 1):
        for ff in (0.0, FILTER):
            curves[delay, ff] = [min(fm.predicted_limit(fm.experiment(H, fm.map_sets(k, 1.0, delay, ff))), 2.5)
                                 for k in ks_line]
            for k in ks_sim:
                pred = fm.predicted_limit(fm.experiment(H, fm.map_sets(k, 1.0, delay, ff)))
                meas = fm.measured_limit(H, k, delay, ff)
                rows.append((delay, ff, k, pred, meas))
                print(f"delay {delay} filter {ff:g} Hz k {k:.0e}: predicted {pred:.3g} measured {meas:.3g}", flush=True)
    pred_rows = []
    for k in ks_sim:
        plain = next(m for d, f, kk, p, m in rows if d == 1 and f == 0.0 and kk == k)
        pred_rows.append((k, plain, fm.measured_limit(H, k, 1, delay_compensation="predictor")))
        print(f"delay 1 predictor k {k:.0e}: measured {pred_rows[-1][2]:.3g} (eq. 3.5: {plain:.3g})", flush=True)
    print("\n| delay | filter | k [N/m] | predicted K_F limit | measured (simulation, 2 %) | difference |")
    print("|---|---|---|---|---|---|")
    for delay, ff, k, pred, meas in rows:
        if pred >= 2.0 and meas >= 2.0:
            diff = "both above 2"
        elif meas >= 2.0:
            diff = f"stable up to 2, the model says {pred:.3g}"
        else:
            diff = f"{100 * (meas / pred - 1):+.1f} %"
        print(f"| {delay} | {'%g Hz' % ff if ff else 'none'} | {k:.0e} | {pred:.3g} | {meas:.3g} | {diff} |")
    print("\n| k [N/m] | measured K_F limit, delay 1, eq. 3.5 | with the predictor |")
    print("|---|---|---|")
    for k, plain, pr in pred_rows:
        print(f"| {k:.0e} | {plain:.3g} | {pr:.3g} |")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, delay in zip(axes, (0, 1)):
        for ff, col in ((0.0, "C0"), (FILTER, "C1")):
            lab = "force filter %g Hz" % ff if ff else "eq. 3.5 as is"
            ax.semilogx(ks_line, curves[delay, ff], color=col, label=f"{lab}: linear model")
            pts = [(k, m) for d, f, k, p, m in rows if d == delay and f == ff]
            ax.semilogx([p[0] for p in pts], [p[1] for p in pts], "o", color=col, mfc="none",
                        label=f"{lab}: simulation")
        if delay == 1:
            ax.semilogx([r[0] for r in pred_rows], [r[2] for r in pred_rows], "^", color="C2", mfc="none",
                        label="delay-compensated law (predictor): simulation")
        ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
        ax.set_ylim(0, 4.2)
        ax.axhline(2.0, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("contact stiffness k [N/m]")
        ax.set_title(f"1 kHz, delay {delay}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("largest stable K_F (simulation: searched in [0, 2])")
    axes[1].legend(fontsize=7, loc="upper right")
    fig.suptitle("Sampled force loop on a compliant surface (c = sqrt(0.4 k)): stable below the curves", fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs" / "studies" / "stability_map.png"
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
