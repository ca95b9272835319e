"""Every configuration field changes what a run produces.

For each leaf field of the schema, a short run with the field changed is compared with the same
run unchanged: the signal table, the rule-base table, the metrics, the status or the run folder's
place must differ (the resolved config itself does not count: it always shows the field).  The
table below must name every field the schema has, so a new field without an observable effect
fails here.  The physics tests check *how* each field acts; this one checks that none is ignored.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import EXPERIMENTS
from test_config import schema_field_paths

SHORT = ["simulation.t_end=0.3", "reference.path.duration=0.6", "reference.force.rise_time=0.1",
         "metrics.last_window=0.1", "metrics.force_from=0.05"]

SUBS = """
controller:
  gains: {{K_D: [20.0, 20.0], Lambda: 5.0, K_F: 1.0}}
  compensator:
    type: neuro_fuzzy
    initial_weights: {iw}
    subsystems:
      - {{target: g1, output: 1, inputs: [{{signal: theta, n: 2}}, {{signal: dv, n: 2}}]{w}}}
      - {{target: g3, output: 1, inputs: [{{signal: theta, n: 3}}, {{signal: dtheta, n: 2}}]{w6}}}
      - {{target: g6, output: 2, inputs: [{{signal: theta, n: 2}}, {{signal: dtheta, n: 2}}]{w}}}
  adaptation: {{F_W: 20.0, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 30.0}}
"""
SUBS_ZERO = SUBS.format(iw="zeros", w="", w6="")
SUBS_EXPLICIT = SUBS.format(iw="explicit", w=", weights: [0.5, 1, 1.5, 2]", w6=", weights: [1, 2, 3, 4, 5, 6]")
LUMPED = "plant: {a1: 0.2, a2: 0.05, a3: 0.03, a4: 0.2, a5: 0.2, a6: 5.0, a7: 1.2}\n"
DIST = """
constraint: {radius: 0.55}
disturbances:
  - {type: torque_step, joint: 1, t_start: 0.1, t_end: 0.2, amplitude: 0.5}
  - {type: torque_sine, joint: 2, t_start: 0.05, t_end: 0.25, amplitude: 0.3, frequency: 7.0, phase: 0.4}
  - {type: torque_noise, joint: 1, t_start: 0.02, t_end: 0.28, rms: 0.2, bandwidth: 30.0}
  - {type: force_noise, t_start: 0.01, t_end: 0.29, rms: 0.5, unit: lambda, bandwidth: 80.0}
  - {type: payload, t: 0.15, mass: 0.2}
  - {type: parameter_change, t: 0.12, scale: {a4: 2.0}}
"""

#: field -> (base: experiment name or YAML text, extra sets for the base, the change)
H = "headline"
#: a compliant contact pressed from the start (the ramped force lets the arm fall off the surface)
CC = ["constraint.contact=compliant", "reference.force.profile=constant", "constraint.compliant.damping=50"]
EXACT = "controller.compensator.type=exact"
REG = ["controller.compensator.type=regressor", "controller.regressor.Gamma=100"]
F = {
    "name": (H, [], "name=other"),
    "seed": (DIST, [], "seed=5"),
    "plant.m1": (H, [], "plant.m1=1.3"),
    "plant.m2": (H, [], "plant.m2=1.0"),
    "plant.l1": (H, [], "plant.l1=0.42"),
    "plant.l2": (H, [], "plant.l2=0.32"),
    "plant.lc1": (H, [], "plant.lc1=0.25"),
    "plant.lc2": (H, [], "plant.lc2=0.1"),
    "plant.I1": (H, [], "plant.I1=0.05"),
    "plant.I2": (H, [], "plant.I2=0.02"),
    "plant.b1": (H, [], "plant.b1=0.6"),
    "plant.b2": (H, [], "plant.b2=0.6"),
    "plant.g": (H, [], "plant.g=9.0"),
    **{f"plant.a{i}": (LUMPED, [], f"plant.a{i}={v}") for i, v in
       zip(range(1, 8), (0.25, 0.06, 0.04, 0.4, 0.4, 6.0, 1.5))},
    "plant.payload": (H, [], "plant.payload=0.3"),
    "constraint.radius": (H, [], "constraint.radius=0.55"),
    "constraint.elbow": (H, [], "constraint.elbow=up"),
    "constraint.contact": (H, [], "constraint.contact=compliant"),
    **{f"constraint.compliant.{k}": (H, CC + pre, f"constraint.compliant.{k}={v}") for k, pre, v in
       (("law", [], "hunt_crossley"), ("stiffness", [], "3e4"), ("damping", [], "20"),
        ("dissipation", ["constraint.compliant.law=hunt_crossley", "constraint.compliant.stiffness=3e6"], "5"),
        ("exponent", ["constraint.compliant.law=hunt_crossley", "constraint.compliant.stiffness=3e6",
                      "constraint.compliant.dissipation=5"], "1.2"),
        ("substeps", ["constraint.compliant.stiffness=1e6"], "3"))},
    **{f"controller.approach.{k}": (H, CC + ["simulation.initial.gap=0.002"], f"controller.approach.{k}={v}")
       for k, v in (("speed", 0.03), ("stiffness", 3000), ("damping", 30), ("threshold", 6), ("debounce", 0.01),
                    ("blend", 0.1))},
    "constraint.sensor_bandwidth": (H, ["simulation.controller=sampled"], "constraint.sensor_bandwidth=100"),
    "controller.force_filter": (H, ["simulation.controller=sampled"], "controller.force_filter=100"),
    "controller.delay_compensation": (H, ["simulation.controller=sampled", "simulation.delay=1"],
                                      "controller.delay_compensation=predictor"),
    "reference.force.start_value": (H, [], "reference.force.start_value=2"),
    "constraint.friction.mu": (H, ["simulation.initial.dtheta=0.3"], "constraint.friction.mu=0.2"),
    "constraint.friction.viscous": (H, ["simulation.initial.dtheta=0.3"], "constraint.friction.viscous=1"),
    "constraint.friction.v_stick": (H, ["simulation.initial.dtheta=0.3", "constraint.friction.mu=0.2"],
                                    "constraint.friction.v_stick=0.05"),
    "reference.path.start_deg": (H, [], "reference.path.start_deg=40"),
    "reference.path.end_deg": (H, [], "reference.path.end_deg=100"),
    "reference.path.start_rad": (H, ["reference.path.start_deg=null", "reference.path.start_rad=0.5"],
                                 "reference.path.start_rad=0.6"),
    "reference.path.end_rad": (H, ["reference.path.end_deg=null", "reference.path.end_rad=2.0"],
                               "reference.path.end_rad=1.8"),
    "reference.path.profile": (H, [], "reference.path.profile=cycloidal"),
    "reference.path.duration": (H, [], "reference.path.duration=0.5"),
    "reference.path.t_start": (H, [], "reference.path.t_start=0.05"),
    "reference.path.accel_fraction": (H, ["reference.path.profile=trapezoidal"], "reference.path.accel_fraction=0.4"),
    "reference.path.motion": (H, ["reference.path.duration=0.1"], "reference.path.motion=periodic"),
    "reference.path.dwell": (H, ["reference.path.duration=0.1", "reference.path.motion=periodic"],
                             "reference.path.dwell=0.05"),
    "reference.force.profile": (H, [], "reference.force.profile=step"),
    "reference.force.value": (H, [], "reference.force.value=12"),
    "reference.force.unit": (H, ["constraint.radius=0.55"], "reference.force.unit=N"),   # lam = F / 2R
    "reference.force.rise_time": (H, [], "reference.force.rise_time=0.2"),
    "reference.force.t_start": (H, [], "reference.force.t_start=0.02"),
    "reference.force.amplitude": (H, ["reference.force.profile=sine", "reference.force.frequency=3"],
                                  "reference.force.amplitude=2"),
    "reference.force.frequency": (H, ["reference.force.profile=sine", "reference.force.amplitude=2"],
                                  "reference.force.frequency=5"),
    # the believed dynamics act through the exact compensator (and initial_weights: fit); the
    # believed lengths through the inverse kinematics and the Jacobian, whatever the compensator
    **{f"controller.model.{k}": (H, [EXACT], f"controller.model.{k}={v}") for k, v in
       (("m1", 1.2), ("m2", 0.9), ("lc1", 0.22), ("lc2", 0.17), ("I1", 0.02),
        ("I2", 0.01), ("b1", 0.3), ("b2", 0.3), ("g", 9.5), ("payload", 0.1))},
    "controller.model.l1": (H, [], "controller.model.l1=0.42"),
    "controller.model.l2": (H, [], "controller.model.l2=0.31"),
    **{f"controller.model.a{i}": (LUMPED, [EXACT], f"controller.model.a{i}={v}") for i, v in
       zip(range(1, 8), (0.25, 0.06, 0.04, 0.4, 0.4, 6.0, 1.5))},
    "controller.model.scale": (H, [EXACT], "controller.model.scale={a6: 1.2}"),
    "controller.gains.K_D": (H, [], "controller.gains.K_D=[15,25]"),
    "controller.gains.Lambda": (H, [], "controller.gains.Lambda=3"),
    "controller.gains.K_F": (H, [], "controller.gains.K_F=0.5"),
    "controller.compensator.type": (H, [], "controller.compensator.type=exact"),
    "controller.compensator.subsystems": (SUBS_ZERO, [], "controller.compensator.subsystems=null"),
    "controller.compensator.subsystems[i].target": (SUBS_ZERO, [], "controller.compensator.subsystems[1].target=g2"),
    "controller.compensator.subsystems[i].output": (SUBS_ZERO, [], "controller.compensator.subsystems[1].output=2"),
    "controller.compensator.subsystems[i].inputs": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs=[{signal: e}, {signal: s}]"),
    "controller.compensator.subsystems[i].inputs[i].signal": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].signal=v"),
    "controller.compensator.subsystems[i].inputs[i].n": (SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].n=3"),
    "controller.compensator.subsystems[i].inputs[i].range": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].range=[-1,1]"),
    "controller.compensator.subsystems[i].inputs[i].centres": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].centres=[-0.3,0.3]"),
    "controller.compensator.subsystems[i].inputs[i].widths": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].widths=[2,3]"),
    "controller.compensator.subsystems[i].inputs[i].overlap": (
        SUBS_ZERO, [], "controller.compensator.subsystems[1].inputs[1].overlap=0.2"),
    "controller.compensator.subsystems[i].weights": (
        SUBS_EXPLICIT, [], "controller.compensator.subsystems[0].weights=[1,1,1,1]"),
    "controller.compensator.initial_weights": (H, [], "controller.compensator.initial_weights=fit"),
    "controller.compensator.fit.grid": (H, ["controller.compensator.initial_weights=fit"], "controller.compensator.fit.grid=7"),
    "controller.compensator.fit.ridge": (H, ["controller.compensator.initial_weights=fit"], "controller.compensator.fit.ridge=0.1"),
    "controller.compensator.fit.margin": (H, ["controller.compensator.initial_weights=fit"], "controller.compensator.fit.margin=1.0"),
    "controller.compensator.normalise": (H, ["controller.compensator.type=rbf"], "controller.compensator.normalise=true"),
    "controller.regressor.Gamma": (H, REG, "controller.regressor.Gamma=[10,20,30,40,50,60,70]"),
    "controller.regressor.initial": (H, REG, "controller.regressor.initial=nominal"),
    "controller.regressor.bounds": (H, REG, "controller.regressor.bounds={a6: [-0.1, 0.1]}"),
    "controller.regressor.sigma": (H, REG, "controller.regressor.sigma=5"),
    "controller.adaptation.F_W": (H, [], "controller.adaptation.F_W=5"),
    "controller.adaptation.F_c": (H, [], "controller.adaptation.F_c=0.5"),
    "controller.adaptation.F_r": (H, [], "controller.adaptation.F_r=0.5"),
    "controller.adaptation.k": (H, [], "controller.adaptation.k=0.5"),
    "controller.adaptation.force_gain": (H, [], "controller.adaptation.force_gain=0"),
    "controller.adaptation.weights": (H, [], "controller.adaptation.weights=false"),
    "controller.adaptation.centres": (H, [], "controller.adaptation.centres=false"),
    "controller.adaptation.widths": (H, [], "controller.adaptation.widths=false"),
    "controller.robust.K_z": (H, [], "controller.robust.K_z=0.3"),
    "controller.robust.W_max": (H, [], "controller.robust.W_max=3"),
    "controller.robust.eps": (H, [], "controller.robust.eps=0.1"),
    "disturbances": (H, [], "disturbances=[{type: torque_step, joint: 1, amplitude: 0.2}]"),
    "simulation.t_end": (H, [], "simulation.t_end=0.25"),
    "simulation.dt": (H, [], "simulation.dt=0.0005"),
    "simulation.integrator": (H, [], "simulation.integrator=solve_ivp"),
    "simulation.controller": (H, [], "simulation.controller=sampled"),
    "simulation.controller_dt": (H, ["simulation.controller=sampled"], "simulation.controller_dt=0.004"),
    "simulation.delay": (H, ["simulation.controller=sampled"], "simulation.delay=1"),
    "simulation.rtol": (H, ["simulation.integrator=solve_ivp"], "simulation.rtol=1e-4"),
    "simulation.atol": (H, ["simulation.integrator=solve_ivp", "simulation.rtol=1e-3"], "simulation.atol=1e-3"),
    "simulation.baumgarte.alpha": (H, ["simulation.initial.constraint_offset=0.05"], "simulation.baumgarte.alpha=5"),
    "simulation.baumgarte.beta": (H, ["simulation.initial.constraint_offset=0.05"], "simulation.baumgarte.beta=5"),
    "simulation.initial.theta_error": (H, [], "simulation.initial.theta_error=0.02"),
    "simulation.initial.dtheta": (H, [], "simulation.initial.dtheta=0.1"),
    "simulation.initial.constraint_offset": (H, [], "simulation.initial.constraint_offset=0.02"),
    "simulation.initial.gap": (H, CC, "simulation.initial.gap=0.002"),
    "simulation.limits.speed": (H, [], "simulation.limits.speed=0.5"),
    "simulation.limits.force": (H, [], "simulation.limits.force=5"),
    "simulation.limits.control": (H, [], "simulation.limits.control=2"),
    "simulation.limits.weights": (H, [], "simulation.limits.weights=0.5"),
    "output.dir": (H, [], "output.dir=elsewhere"),
    "output.every": (H, [], "output.every=3"),
    "output.rulebase_every": (H, [], "output.rulebase_every=7"),
    "output.rerun": (H, [], "output.rerun=true"),
    "metrics.last_window": (H, [], "metrics.last_window=0.2"),
    "metrics.force_from": (H, [], "metrics.force_from=0.2"),
}

#: fields of the disturbance events: (event type, key) -> the change of disturbances[k]
_EV = {"torque_step": 0, "torque_sine": 1, "torque_noise": 2, "force_noise": 3, "payload": 4, "parameter_change": 5}
EVENTS = {
    ("torque_step", "t_start"): "0.12", ("torque_step", "t_end"): "0.25", ("torque_step", "joint"): "2",
    ("torque_step", "amplitude"): "0.8",
    ("torque_sine", "t_start"): "0.06", ("torque_sine", "t_end"): "0.2", ("torque_sine", "joint"): "1",
    ("torque_sine", "amplitude"): "0.5", ("torque_sine", "frequency"): "9", ("torque_sine", "phase"): "1.0",
    ("torque_noise", "t_start"): "0.05", ("torque_noise", "t_end"): "0.2", ("torque_noise", "joint"): "2",
    ("torque_noise", "rms"): "0.3", ("torque_noise", "bandwidth"): "10", ("torque_noise", "seed"): "3",
    ("force_noise", "t_start"): "0.05", ("force_noise", "t_end"): "0.2", ("force_noise", "rms"): "0.2",
    ("force_noise", "unit"): "N",   # the base's radius is 0.55: lam = F / 2R
    ("force_noise", "bandwidth"): "20", ("force_noise", "seed"): "4",
    ("payload", "t"): "0.1", ("payload", "mass"): "0.3",
    ("parameter_change", "t"): "0.08", ("parameter_change", "scale"): "{a6: 1.3}",
}

#: fields with nothing to observe beyond the resolved file, and why
EXEMPT = {
    "description": "free text: copied into config.resolved.yaml (tests/test_config.py round trip)",
    "constraint.type": "a single choice ('circle'): nothing to change it to yet",
    "output.flush_seconds": "when rows reach the disk, not what they are (the final files are the same): "
                            "test_robust.py::test_flush_seconds_is_how_long_rows_wait_for_the_disk",
    # read by nfexp cosim only; tests/test_cosim.py observes each in a co-simulation
    "cosim.fmi": "nfexp cosim: the FMI version of the FMUs it builds (test_cli_cosim_writes_a_run_folder_like_nfexp_run)",
    "cosim.plant.fmu": "nfexp cosim: the plant FMU (test_a_plant_with_other_names_plugs_in_through_the_cosim_section)",
    "cosim.plant.variables": "nfexp cosim: name map (test_a_plant_with_other_names_plugs_in_through_the_cosim_section)",
    "cosim.plant.parameters": "nfexp cosim: parameter map (the same test: without it the run differs)",
    "cosim.plant.values": "nfexp cosim: FMU parameter values (the same test sets max_speed)",
    "cosim.controller.fmu": "nfexp cosim: the controller FMU (tests/test_cosim.py)",
    "cosim.controller.variables": "nfexp cosim: name map (test_a_controller_with_other_names_plugs_in_too)",
    "cosim.controller.parameters": "nfexp cosim: parameter map (the same test: K_F reaches gain.force)",
    "cosim.controller.values": "nfexp cosim: FMU parameter values (tests/test_cosim.py)",
    "cosim.plant.angles": "nfexp cosim: relative angles (test_cosim_convention.py: without it the run differs)",
    "cosim.plant.torques": "nfexp cosim: motor torques (test_cosim_convention.py: without it the run differs)",
    "cosim.plant.signals": "nfexp cosim: per-signal unit, scale, offset (test_cosim_convention.py: each needed)",
    "cosim.controller.angles": "a plant-side convention: refused on the controller (test_cosim_convention.py)",
    "cosim.controller.torques": "a plant-side convention: refused on the controller (test_cosim_convention.py)",
    "cosim.controller.signals": "a plant-side convention: refused on the controller (test_cosim_convention.py)",
}


def _fingerprint(base, sets, tmp_path):
    """What a short run produces, besides its resolved config: folder place, tables, metrics, status."""
    from nfexp.config import load_experiment
    from nfexp import run_to_folder   # with the hooks of the packages above runs (output.rerun)

    sets = SHORT + list(sets)
    exp = (load_experiment(EXPERIMENTS / f"{base}.yaml", sets=sets) if base == H
           else load_experiment(text="name: fields\n" + base, sets=sets))
    run = run_to_folder(exp, tmp_path)
    rel = run.folder.relative_to(tmp_path).parent
    if exp.output.dir != "results":
        rel = (exp.output.dir, rel)
    ts = pd.read_parquet(run.folder / "timeseries.parquet") if (run.folder / "timeseries.parquet").exists() else None
    rb = pd.read_parquet(run.folder / "rulebase.parquet") if (run.folder / "rulebase.parquet").exists() else None
    m = json.loads((run.folder / "metrics.json").read_text())
    m = {k: v for k, v in m.items() if k not in ("wall_s", "realtime_factor")}
    return rel, ts, rb, m, run.status, sorted(p.name for p in run.folder.iterdir())


def _differs(a, b) -> list[str]:
    out = []
    if a[0] != b[0]:
        out.append("folder")
    for i, what in ((1, "signals"), (2, "rulebase")):
        x, y = a[i], b[i]
        if x.shape != y.shape or list(x.columns) != list(y.columns) or not np.array_equal(
                x.to_numpy(), y.to_numpy(), equal_nan=True):
            out.append(what)
    if a[3] != b[3]:
        out.append("metrics")
    if a[4] != b[4]:
        out.append("status")
    if a[5] != b[5]:
        out.append("files")
    return out


def _all_cases():
    cases = dict(F)
    for (typ, key), val in EVENTS.items():
        cases[f"{typ}.{key}"] = (DIST, [], f"disturbances[{_EV[typ]}].{key}={val}")
    return cases


CASES = _all_cases()


def test_the_table_names_every_schema_field():
    from nfexp.config import Experiment

    schema = set()
    for path, variant in schema_field_paths(Experiment.model_json_schema()):
        if variant is None:
            schema.add(path)
        elif not path.endswith(".type"):
            schema.add(f"{variant}.{path.rsplit('.', 1)[-1]}")
    # sections are not leaves
    sections = {p for p in schema if any(q.startswith(p + ".") for q in schema)} - {
        "controller.compensator.subsystems", "controller.compensator.subsystems[i].inputs", "disturbances"}
    leaves = schema - sections
    named = set(CASES) | set(EXEMPT)
    assert leaves - named == set(), f"fields without an observability case: {sorted(leaves - named)}"
    assert named - leaves == set(), f"cases for fields the schema does not have: {sorted(named - leaves)}"


#: (base, sets) -> the fingerprint of the unchanged run: a run is a function of its config (the same
#: tables, metrics, status and files every time), so the 166 cases' 30 distinct baselines run once each
_BASELINES: dict = {}


def _baseline(base, sets, tmp_path):
    key = (base, tuple(sets))
    if key not in _BASELINES:
        _BASELINES[key] = _fingerprint(base, sets, tmp_path)
    return _BASELINES[key]


@pytest.mark.parametrize("field", sorted(CASES))
def test_field_changes_what_a_run_produces(field, tmp_path):
    base, sets, change = CASES[field]
    a = _baseline(base, sets, tmp_path / "a")
    b = _fingerprint(base, list(sets) + [change], tmp_path / "b")
    assert _differs(a, b), f"{field}: changing it ({change}) changed nothing a run produces"
