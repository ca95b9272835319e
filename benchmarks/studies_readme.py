"""The manual's study results (docs/studies.md): the tuning frontier and the default disturbance study (not a test).

    python benchmarks/studies_readme.py frontier [--trials 100] [--update]
    python benchmarks/studies_readme.py disturb [--update]
    python benchmarks/studies_readme.py sampling [--update]
    python benchmarks/studies_readme.py laws [--update]

``frontier`` runs ``experiments/sweeps/tune-sampled.yaml`` (Optuna, resumable) at each controller
rate of RATES and each delay of DELAYS into ``results/tune/frontier/<rate>hz-delay<d>/``, then draws
the best feasible force error against the sample rate (``docs/studies/frontier.png``, nfexp's paper
style) and prints the table (``--update`` writes it into docs/studies.md between the frontier markers).

``disturb`` runs ``nfexp disturb experiments/headline.yaml`` (the default battery) into
``results/studies/headline-disturb/``, prints two of its tables and issue 19's goal table (the
force-augmented neuro-fuzzy law over the force-augmented regressor law, per scenario, with where the
regressor's model structure is exact) and draws the study's figure (``docs/studies/disturb.png``,
as ``nfexp plot`` draws it); ``--update`` writes the tables into docs/studies.md and the ratios into README.md.

``laws`` runs (resumes) the three per-law tuning studies of issue 19, ``experiments/sweeps/tune-{neuro-fuzzy,
regressor,rbf}.yaml``, into ``results/tune/<name>/`` (the folders ``nfexp tune FILE`` uses) and prints their
table (``--update``: into docs/studies.md between the laws-table markers); each best trial's gains are
what experiments/regressor.yaml and rbf.yaml ship (the neuro-fuzzy headline keeps the paper's set-up). A study's
definition holds its base's text: the table in docs/studies.md was measured with the bases before they took
the best gains (commit 7b983b3), so run now (with --force) the regressor and RBF searches start from those gains.

``sampling`` runs ``experiments/sweeps/sampling.yaml`` into ``results/sweeps/sampling/`` and prints
the force error against the controller rate and K_F (``--update``: into docs/studies.md).
"""
from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RATES = [200, 500, 1000]            # Hz
DELAYS = [0, 1]                     # controller periods between measurement and actuation (simulation.delay)
TUNE = ROOT / "experiments" / "sweeps" / "tune-sampled.yaml"


def _replace_block(name: str, text: str, file: str = "docs/studies.md") -> None:
    readme = ROOT / file
    src = readme.read_text()
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if start not in src or end not in src:
        raise SystemExit(f"{file} has no {start} ... {end} block")
    new = re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: f"{start}\n{text}{end}", src, flags=re.S)
    readme.write_text(new)
    print(f"{file}: {name} updated")


def frontier(trials: int, update: bool, jobs: int | None, force: bool = False) -> None:
    from nfexp.config.schema import Simulation
    from nfexp.studies.runner import Options
    from nfexp.studies.tune import load_tune, run_tune

    if any(d for d in DELAYS) and "delay" not in Simulation.model_fields:
        raise SystemExit("DELAYS asks for a delay but simulation.delay is not in this nfexp's schema")
    rows = []
    for delay in DELAYS:
        for rate in RATES:
            sets = [f"simulation.controller_dt={1.0 / rate!r}"] + ([f"simulation.delay={delay}"] if delay else [])
            tn = load_tune(TUNE, sets, trials)
            folder = ROOT / "results" / "tune" / "frontier" / f"{rate}hz-delay{delay}"
            outcome, trows, best = run_tune(tn, folder, Options(jobs=jobs, force=force))
            base = next(r for r in trows if r["trial"] == 0)         # the base's own gains (start_from_base)
            feas = sum(1 for r in trows if r["feasible"])
            print(f"{rate} Hz, delay {delay}: {outcome.state}; best {best and best['objective']:.4g} % "
                  f"(trial {best and best['trial']}), default gains {base['force_err_rms_pct']:.4g} %")
            rows.append({"rate": rate, "delay": delay, "best": best, "base": base, "feasible": feas, "trials": len(trows)})
    draw(rows, ROOT / "docs" / "studies" / "frontier.png")
    table = markdown(rows)
    print(table)
    if update:
        _replace_block("frontier-table", table)


def markdown(rows) -> str:
    from nfexp.studies.tables import fmt, markdown_table

    header = ["rate [Hz]", "delay [periods]", "default gains: force err RMS [%]", "tuned: force err RMS [%]",
              "e RMS last 2 s [mrad]", "K_F", "force_gain", "K_D", "Lambda", "F_W", "K_z", "feasible / trials"]
    body = []
    for r in rows:
        b = r["best"] or {}
        body.append([str(r["rate"]), str(r["delay"]), fmt(r["base"]["force_err_rms_pct"], 3),
                     fmt(b.get("force_err_rms_pct"), 3), fmt(1e3 * b["e_rms_last"], 3) if b else "-",
                     fmt(b.get("controller.gains.K_F"), 3), fmt(b.get("controller.adaptation.force_gain"), 3),
                     fmt(b.get("K_D"), 3), fmt(b.get("controller.gains.Lambda"), 3),
                     fmt(b.get("controller.adaptation.F_W"), 3), fmt(b.get("controller.robust.K_z"), 2),
                     f"{r['feasible']} / {r['trials']}"])
    return markdown_table(header, body)


def draw(rows, path: Path) -> None:
    from nfexp.review.figures import paper_style

    path.parent.mkdir(parents=True, exist_ok=True)
    with paper_style() as plt:
        fig, ax = plt.subplots(figsize=(4.5, 2.6))
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for i, delay in enumerate(sorted({r["delay"] for r in rows})):
            rs = sorted((r for r in rows if r["delay"] == delay), key=lambda r: r["rate"])
            x = [r["rate"] for r in rs]
            c = colors[i % len(colors)]
            ax.plot(x, [r["best"]["force_err_rms_pct"] if r["best"] else float("nan") for r in rs], "-o", color=c,
                    label=f"tuned, delay {delay}")
            ax.plot(x, [r["base"]["force_err_rms_pct"] for r in rs], "--x", color=c, alpha=0.7,
                    label=f"default gains, delay {delay}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        from matplotlib.ticker import NullFormatter

        ax.set_xticks(RATES, [str(r) for r in RATES])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("controller rate [Hz]")
        ax.set_ylabel("force error RMS [%]")
        ax.set_title("best force error found by nfexp tune")
        ax.legend(loc="best")
        fig.savefig(path, dpi=110)
        plt.close(fig)
    print(f"{path} written")


def disturb(update: bool, jobs: int | None, force: bool = False) -> None:
    from nfexp.studies.disturb import load_study, pivots, run_disturb
    from nfexp.studies.runner import Options
    from nfexp.studies.tables import markdown_table

    st = load_study(ROOT / "experiments" / "headline.yaml")
    folder = ROOT / "results" / "studies" / st.name
    outcome, rows = run_disturb(st, folder, Options(jobs=jobs, force=force))
    print(f"{outcome.state}: {outcome.counts.as_dict()}; {folder}")
    parts = []
    for title, header, body in pivots(rows, list(st.scenarios), list(st.controllers), st.baseline):
        if title.startswith(("tip error", "force error RMS")):
            parts.append(f"**{title}** (in parentheses: the ratio to `{st.baseline}`)\n\n" + markdown_table(header, body))
    text = "\n".join(parts)
    goal = goal_table(rows)
    print(text + "\n" + goal)
    from nfexp.review.figures import save_figures, study_figures
    from nfexp.review.folders import TableFolder

    figs = study_figures(TableFolder.read(folder), ["tip_err_rms_last", "force_err_rms_pct"])
    fig = save_figures(figs, ROOT / "docs" / "studies")[0]
    fig.replace(ROOT / "docs" / "studies" / "disturb.png")
    print(f"docs/studies/disturb.png written (nfexp plot {folder.relative_to(ROOT)})")
    if update:
        _replace_block("disturb-table", text)
        _replace_block("disturb-ratios", ratio_table(rows, list(st.scenarios), list(st.controllers), st.baseline),
                       "README.md")
        _replace_block("goal-table", goal)


def ratio_table(rows, scenarios, controllers, baseline) -> str:
    """The README's compact table: per scenario and controller, the tip and the force error RMS as
    ratios to the baseline's (2 significant digits; the values are docs/studies.md's tables)."""
    from nfexp.studies.disturb import cell
    from nfexp.studies.tables import markdown_table

    def q(s, c, m):
        a, b = cell(rows, s, c, m), cell(rows, s, baseline, m)
        return "-" if a is None or not b else f"{a / b:.2g}"

    def both(s, c):
        r = next((r for r in rows if r["scenario"] == s and r["controller"] == c), {})
        if r.get("status") not in (None, "ok"):                  # diverged, failed: no ratio to show
            return str(r["status"])
        return f"{q(s, c, 'tip_err_rms_last')}; {q(s, c, 'force_err_rms_pct')}"

    others = [c for c in controllers if c != baseline]
    body = [[s] + [both(s, c) for c in others] for s in scenarios]
    return markdown_table(["scenario"] + others, body)


#: issue 19's goal: the force-augmented neuro-fuzzy law against the force-augmented regressor law, within 2x
#: where the regressor's model structure (Y a of eq. 2.5 on a rigid circle) is exact and better where it is not
GOAL = ("nf-force-tuned", "nf-force", "regressor-force")
NOT_EXACT = {"link-calibration": "no: a kinematic error (l1), outside Y",
             "compliant-1e5": "no: compliant contact, not the rigid constraint",
             "friction-0.2": "no: Coulomb friction along the surface, not in Y",
             "approach-impact": "no: compliant contact and an impact"}


def goal_table(rows) -> str:
    from nfexp.studies.disturb import cell
    from nfexp.studies.tables import fmt, markdown_table

    tuned, hand, reg = GOAL
    metrics = [("tip_err_rms_last", "tip"), ("force_err_rms_pct", "force")]
    header = (["scenario", "regressor structure exact"]
              + [f"{c} / {reg}: {short}" for c in (tuned, hand) for _, short in metrics] + ["goal met (tuned)"])
    body = []
    for s in dict.fromkeys(r["scenario"] for r in rows):
        exact = s not in NOT_EXACT
        line, met = [s, "yes" if exact else NOT_EXACT[s]], []
        for c in (tuned, hand):
            for m, _ in metrics:
                a, b = cell(rows, s, c, m), cell(rows, s, reg, m)
                q = a / b if (a is not None and b) else None
                line.append(fmt(q, 3))
                if c == tuned:
                    met.append(q is not None and (q <= 2.0 if exact else q < 1.0))
        line.append({(True, True): "both", (True, False): "tip only", (False, True): "force only"}.get(tuple(met), "no"))
        body.append(line)
    return markdown_table(header, body)


#: issue 19's per-law tuning studies: (law, shipped experiment, study file, its adaptation-rate parameter)
LAWS = [("neuro-fuzzy", "headline", "tune-neuro-fuzzy", "controller.adaptation.F_W", "F_W"),
        ("regressor", "regressor", "tune-regressor", "controller.regressor.Gamma", "Gamma"),
        ("rbf", "rbf", "tune-rbf", "controller.adaptation.F_W", "F_W")]


def laws(update: bool, jobs: int | None, force: bool = False) -> None:
    import statistics
    import time

    from nfexp.studies.runner import Options
    from nfexp.studies.tables import fmt, markdown_table
    from nfexp.studies.tune import load_tune, run_tune

    header = ["law", "feasible / trials", "best force err RMS [%] (trial)", "its e RMS last 2 s [mrad]",
              "shipped gains (trial 0) [%]", "median of the trials [%]", "best K_F", "force_gain", "K_D", "Lambda",
              "rate", "K_z", "runs' wall time [s]"]
    body = []
    os.chdir(ROOT)              # the study's definition holds the file's path as given: as `nfexp tune` from the root
    for law, exp, name, rate, short in LAWS:
        tn = load_tune(Path("experiments") / "sweeps" / f"{name}.yaml")
        t0 = time.perf_counter()
        outcome, rows, best = run_tune(tn, ROOT / "results" / "tune" / name, Options(jobs=jobs, force=force))
        print(f"{name}: {outcome.state} in {time.perf_counter() - t0:.1f} s this call")
        base = next(r for r in rows if r["trial"] == 0)         # the shipped gains (start_from_base)
        b = best or {}
        body.append([f"{law} (`{exp}.yaml`)", f"{sum(1 for r in rows if r['feasible'])} / {len(rows)}",
                     f"{fmt(b.get('objective'), 3)} ({b.get('trial', '-')})",
                     fmt(1e3 * b["e_rms_last"], 2) if b else "-", fmt(base["force_err_rms_pct"], 3),
                     fmt(statistics.median(r["objective"] for r in rows if r["objective"] is not None), 3),
                     fmt(b.get("controller.gains.K_F"), 4), fmt(b.get("controller.adaptation.force_gain"), 4),
                     fmt(b.get("K_D"), 4), fmt(b.get("controller.gains.Lambda"), 4),
                     f"{short} {fmt(b.get(rate), 4)}", fmt(b.get("controller.robust.K_z"), 4),
                     fmt(sum(r.get("wall_s") or 0.0 for r in rows), 3)])
    text = markdown_table(header, body)
    print(text)
    if update:
        _replace_block("laws-table", text)


def sampling(update: bool, jobs: int | None, force: bool = False) -> None:
    from nfexp.studies.runner import Options
    from nfexp.studies.sweep import load_sweep_file, run_sweep
    from nfexp.studies.tables import fmt, markdown_table

    sw = load_sweep_file(ROOT / "experiments" / "sweeps" / "sampling.yaml")
    folder = ROOT / "results" / "sweeps" / sw.name
    outcome, rows = run_sweep(sw, folder, Options(jobs=jobs, force=force))
    print(f"{outcome.state}: {outcome.counts.as_dict()}; {folder}")
    dts = sorted({r["simulation.controller_dt"] for r in rows})
    kfs = sorted({r["controller.gains.K_F"] for r in rows})
    cell = {(r["simulation.controller_dt"], r["controller.gains.K_F"]): r for r in rows}
    body = []
    for dt in dts:
        line = [f"{1 / dt:.0f}"]
        for kf in kfs:
            r = cell.get((dt, kf))
            line.append("-" if r is None else (fmt(r["force_err_rms_pct"], 3) if r["status"] == "ok" else r["status"]))
        body.append(line)
    text = ("**force error RMS [%]**, the controller sampled at each rate (rows) with each K_F (columns)\n\n"
            + markdown_table(["rate [Hz]"] + [f"K_F = {k:g}" for k in kfs], body))
    print(text)
    if update:
        _replace_block("sampling-table", text)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["frontier", "disturb", "sampling", "laws"])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--update", action="store_true", help="write the table into docs/studies.md")
    ap.add_argument("--force", action="store_true", help="start the study over (e.g. after an nfexp that resolves "
                                                         "configs differently: the run ids changed)")
    a = ap.parse_args()
    if a.what == "frontier":
        frontier(a.trials, a.update, a.jobs, a.force)
    elif a.what == "disturb":
        disturb(a.update, a.jobs, a.force)
    elif a.what == "laws":
        laws(a.update, a.jobs, a.force)
    else:
        sampling(a.update, a.jobs, a.force)


if __name__ == "__main__":
    main()
