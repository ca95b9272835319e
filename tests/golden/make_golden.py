"""Write the golden data of the test suite (run by hand; the files are committed).

    python tests/golden/make_golden.py vectors   # controller_vectors.json
    python tests/golden/make_golden.py metrics   # metrics.json (after a change verified otherwise)
    python tests/golden/make_golden.py metrics NAME ...   # only those experiments' entries, the rest kept

controller_vectors.json: for several configurations, a few random controller inputs and rule
bases, with the outputs and state derivative computed by the *independent* implementation
tests/_ctrl.py (nfexp only resolves the config and gives the starting rule base to perturb).
metrics.json: the metrics of every shipped experiment, to pin them (tests/test_golden.py);
metrics.platform.json: the installation they were computed with (numpy, numba, llvmlite, machine,
C library), on which test_golden asserts them to 1e-12.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(ROOT))

import _ctrl  # noqa: E402

VECTOR_CASES = {
    "headline": ("headline", []),
    "headline-R060-up-paper-law": ("headline", ["constraint.radius=0.6", "constraint.elbow=up",
                                                "controller.adaptation.force_gain=0"]),
    "headline-R062-forcegain": ("headline", ["constraint.radius=0.62", "controller.gains.K_D=[12,25]",
                                             "controller.gains.K_F=0.7"]),
    "computed-torque-R055": ("computed-torque", ["constraint.radius=0.55"]),
    "baseline-pd": ("baseline-pd", []),
    "mismatch-switches": ("headline", ["controller.model.l1=0.42", "controller.model.payload=0.2",
                                       "controller.model.scale={a6: 1.1, a2: 0.9}", "controller.adaptation.centres=false",
                                       "constraint.radius=0.58"]),
    "periodic-trap-sine-N": ("headline", ["reference.path.motion=periodic", "reference.path.profile=trapezoidal",
                                          "reference.path.dwell=0.5", "reference.path.duration=3",
                                          "reference.force.profile=sine", "reference.force.unit=N",
                                          "reference.force.value=8", "reference.force.amplitude=2",
                                          "reference.force.frequency=1.5", "controller.robust.K_z=0.3"]),
    "explicit-small-rulebase": (None, []),
    "regressor": ("regressor", []),
    "regressor-full-gamma-bounds-sigma": ("regressor", [
        "constraint.radius=0.58", "controller.model.l1=0.42", "controller.regressor.initial=nominal",
        "controller.regressor.sigma=0.3", "controller.adaptation.force_gain=5",
        "controller.regressor.Gamma=[[5,1,0,0,0,0,0],[1,4,0.5,0,0,0,0],[0,0.5,3,0,0,0,0],[0,0,0,2,0,0,0],"
        "[0,0,0,0,2,0.2,0],[0,0,0,0,0.2,6,0],[0,0,0,0,0,0,7]]",
        "controller.regressor.bounds={a1: [0.1, 0.2], a2: [0.05, 0.1], a6: [-100, 0.0], a7: [3.0, 100]}"]),
    "regressor-elbow-up-paper-law": ("regressor", ["constraint.elbow=up", "controller.adaptation.force_gain=0",
                                                   "controller.regressor.Gamma=[1,2,3,4,5,6,7]"]),
    "rbf": ("rbf", []),
    "rbf-normalised-R06": ("rbf", ["controller.compensator.normalise=true", "constraint.radius=0.6",
                                   "controller.adaptation.k=0.2", "controller.adaptation.F_W=7"]),
}

EXPLICIT = """
name: explicit-small
controller:
  gains: {K_D: [8, 9], Lambda: 3, K_F: 0.8}
  compensator:
    type: neuro_fuzzy
    initial_weights: explicit
    subsystems:
      - {target: g3, output: 1, inputs: [{signal: theta, n: 2}, {signal: dtheta, n: 3}], weights: [1, 2, 3, 4, 5, 6]}
      - {target: g6, output: 2, inputs: [{signal: e, n: 2}, {signal: s, n: 2}], weights: [-1, 0.5, 0.2, 0.1]}
  adaptation: {F_W: 3, F_c: 0.5, F_r: 0.2, k: 0.05, force_gain: 4}
"""


def _resolved(name, sets):
    from nfexp.prepare import pack, resolve
    from nfexp.config import dump_yaml, load_experiment

    exp = load_experiment(text=EXPLICIT, sets=sets) if name is None else load_experiment(
        ROOT / "experiments" / f"{name}.yaml", sets=sets)
    res = resolve(exp)
    return yaml.safe_load(dump_yaml(res)), pack(res).controller


def vectors() -> dict:
    rng = np.random.default_rng(20261213)
    out = {}
    for key, (name, sets) in VECTOR_CASES.items():
        cfg, ctl = _resolved(name, sets)
        NR = ctl.n_rules
        W0 = ctl.z0[:NR]
        C0 = np.stack([ctl.z0[NR:2 * NR], ctl.z0[2 * NR:3 * NR]], 1)
        R0 = np.stack([ctl.z0[3 * NR:4 * NR], ctl.z0[4 * NR:]], 1)
        m = cfg["controller"]["model"]
        delta, _ = _ctrl.geometry(cfg, cfg["plant"]["l1"], cfg["plant"]["l2"])
        cases = []
        for _ in range(3):
            t = float(rng.uniform(0.0, 10.0))
            q1 = float(rng.uniform(-1.0, 3.0))
            q = [q1, q1 - delta + float(rng.normal(scale=0.01))]
            dq = [float(v) for v in rng.normal(scale=0.5, size=2)]
            lam = float(rng.uniform(0.0, 15.0))
            W = W0 + rng.normal(scale=0.5, size=NR)
            C = C0 + rng.normal(scale=0.05, size=C0.shape)
            R = R0 * (1 + 0.1 * rng.normal(size=R0.shape))
            o = _ctrl.outputs(cfg, t, q, dq, lam, W, C, R)
            dW, dC, dR = _ctrl.derivative(cfg, o, W, C, R)
            cases.append({
                "t": t, "q": q, "dq": dq, "lam_meas": lam, "W": W.tolist(), "C": C.tolist(), "R": R.tolist(),
                "expect": {
                    "u": o["u"].tolist(), "uc": o["uc"].tolist(), "upd": o["upd"].tolist(), "uf": o["uf"].tolist(),
                    "ur": o["ur"].tolist(), "E": o["E"].tolist(), "W_norm": o["W_norm"], "ghat": o["ghat"].tolist(),
                    "lam_d": o["lam_d"], "lam_tilde": o["lam_tilde"], "J": o["J"].tolist(), "phi_d": o["phi_d"],
                    "sig": o["sig"], "dW": dW.tolist(), "dC": dC.tolist(), "dR": dR.tolist(),
                },
            })
        out[key] = {"config": cfg, "model_l1": m["l1"], "cases": cases}
    return out


def metrics(names=()) -> dict:
    """Every shipped experiment's metrics, or only those named (the others kept as metrics.json has them)."""
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.runs.metrics import compute_metrics
    from nfexp.sim import simulate

    out = json.loads((HERE / "metrics.json").read_text()) if names else {}
    for p in sorted((ROOT / "experiments").glob("*.yaml")):
        if names and p.stem not in names:
            continue
        exp = resolve(load_experiment(p))
        r = simulate(exp)
        m = compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from)
        out[p.stem] = {"status": r.status, **m}
    return out


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else ""
    if what == "vectors":
        (HERE / "controller_vectors.json").write_text(json.dumps(vectors(), indent=1) + "\n")
    elif what == "metrics":    # metrics NAME ...: only those experiments
        from test_golden import installation

        (HERE / "metrics.json").write_text(json.dumps(metrics(sys.argv[2:]), indent=1, sort_keys=True) + "\n")
        (HERE / "metrics.platform.json").write_text(json.dumps(installation(), indent=1, sort_keys=True) + "\n")
    else:
        sys.exit("usage: make_golden.py vectors | metrics [EXPERIMENT ...]")
