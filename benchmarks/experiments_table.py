"""Run every shipped experiment and print the manual's results table (Markdown, docs/experiments.md).

Run:  python benchmarks/experiments_table.py [--update]   (--update rewrites the table in docs/experiments.md)
Ratios are to the PD baseline (baseline-pd.yaml): < 1 means smaller error than PD.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nfexp import load_experiment, resolve, simulate  # noqa: E402
from nfexp.runs.metrics import compute_metrics  # noqa: E402

NAMES = ["paper", "paper-pretrained", "baseline-pd", "computed-torque", "headline", "headline-disturbed", "mismatch",
         "headline-cosim", "sampled-200hz-predictor", "contact-approach", "regressor", "rbf", "third-party-plant"]


def table() -> str:
    rows = {}
    for n in NAMES:
        exp = resolve(load_experiment(ROOT / "experiments" / f"{n}.yaml"))
        r = simulate(exp)
        m = compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from)
        m["status"] = r.status
        rows[n] = m
    pd_ = rows["baseline-pd"]
    out = ["| experiment | e RMS [mrad] | e RMS last 2 s [mrad] | e max [mrad] | tip err RMS last 2 s [mrad] | "
           "force err RMS [%] | force err max [%] | e RMS last / PD | force RMS / PD |",
           "|---|---|---|---|---|---|---|---|---|"]
    for n, m in rows.items():
        out.append(f"| `{n}` | {1e3 * m['e_rms']:.4g} | {1e3 * m['e_rms_last']:.4g} | {1e3 * m['e_max']:.4g} | "
                   f"{1e3 * m['tip_err_rms_last']:.4g} | {m['force_err_rms_pct']:.3g} | {m['force_err_max_pct']:.3g} | "
                   f"{m['e_rms_last'] / pd_['e_rms_last']:.2g} | {m['force_err_rms_pct'] / pd_['force_err_rms_pct']:.2g} |")
    return "\n".join(out) + "\n"


def main() -> None:
    tab = table()
    print(tab, end="")
    if "--update" in sys.argv[1:]:
        readme = ROOT / "docs" / "experiments.md"
        text = readme.read_text()
        start, end = "<!-- results-table:start -->\n", "<!-- results-table:end -->"
        a, b = text.index(start) + len(start), text.index(end)
        readme.write_text(text[:a] + tab + text[b:])


if __name__ == "__main__":
    main()
