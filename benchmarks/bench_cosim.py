"""Benchmark: the co-simulation master's step pairs per second, beside `nfexp run` in sampled mode.

Run:  python benchmarks/bench_cosim.py [--repeat 5] [--fmi 2] [--update]   (--update rewrites the table in docs/fmu.md)

For headline-cosim.yaml (10 s at 1 kHz: 10 000 controller + plant step pairs) prints, best of
--repeat, the wall time of the master's loop and its step pairs per second for each pairing
(both FMUs; FMU controller + Python plant; Python controller + plant FMU) and the sampled kernel of
`nfexp run` (delay 0 and 1) for comparison.  The FMUs are built once, outside the timing.
Not a test: the figures go in the manual (docs/fmu.md).
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--fmi", type=int, default=2)
    ap.add_argument("--update", action="store_true")
    args = ap.parse_args()
    from nfexp import load_experiment, resolve, simulate
    from nfexp.fmu.export import export_fmu
    from nfexp.fmu.cosim import cosimulate

    res = resolve(load_experiment(ROOT / "experiments/headline-cosim.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        c = str(export_fmu(res, "controller", Path(tmp) / "c.fmu", args.fmi).path)
        p = str(export_fmu(res, "plant", Path(tmp) / "p.fmu", args.fmi).path)
        rows = []
        for label, ctl, plant in (("FMU controller + plant FMU", c, p), ("FMU controller + Python plant", c, "python"),
                                  ("Python controller + plant FMU", "python", p)):
            best = min(cosimulate(res, ctl, plant, folder=tmp).wall_s for _ in range(args.repeat))
            rows.append((f"nfexp cosim: {label} (FMI {args.fmi}, delay 1)", best))
        for d in (0, 1):
            e = resolve(load_experiment(ROOT / "experiments/headline-cosim.yaml", sets=[f"simulation.delay={d}"]))
            best = min(simulate(e).wall_s for _ in range(args.repeat))
            rows.append((f"nfexp run, sampled kernel (delay {d})", best))
    n = 10_000
    lines = ["| case | loop wall time for 10 s | step pairs per second |", "|---|---|---|"]
    lines += [f"| {label} | {w * 1e3:.0f} ms | {n / w / 1e3:.0f} k |" for label, w in rows]
    table = "\n".join(lines) + "\n"
    print(table, end="")
    if args.update:
        readme = ROOT / "docs" / "fmu.md"
        pat = re.compile(r"(<!-- cosim-speed:start -->\n).*?(<!-- cosim-speed:end -->)", re.S)
        readme.write_text(pat.sub(lambda m: m.group(1) + table + m.group(2), readme.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
