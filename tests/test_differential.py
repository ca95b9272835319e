"""Differential tests: the C twins (fmu/*.c) against the Python models on random valid experiments.

A Hypothesis strategy draws experiments from the schema around ``headline-cosim`` (compensator
type, gains with zeros, adaptation gains and switches, force-augmented gain, robust term, path and
force references, disturbances, the plant's geometry and masses, payloads and parameter changes,
dt, controller_dt = m dt and the delay; issue 18's contact: compliant linear or Hunt-Crossley with
sub-steps, friction, the force sensor and the force filter; §2: a gap closed by the approach phase) and
checks, *bit for bit*:

* the controller's functions (calculated parameters, outputs, derivative, workspace) through
  ctypes, at random points near the constraint and a perturbed rule base;
* the plant's functions (calculated parameters, segment, the KKT solve with a lam feedthrough D,
  the outputs, one RK4 step with time-varying disturbance torques);
* a short co-simulation (our controller and plant FMUs, or one of them against the master's Python
  side) against ``nfexp run`` sampled, every signal and rule-base column equal.

Budget: a small fixed one in the default suite (``derandomize``: the same examples every run, a
few seconds); ``CI=true`` asks for more, still a fixed set (200 per test: a CI run that fails can
be repeated, and one that passed passes again); ``NFEXP_DIFF_EXAMPLES=N`` draws N per test afresh
each run (the exploratory search: ``NFEXP_DIFF_EXAMPLES=500 python -m pytest tests/test_differential.py``).  Any mismatch that is found is printed by Hypothesis as
the experiment (YAML) and the point that shows it.
"""
from __future__ import annotations

import copy
import ctypes
from pathlib import Path
import os

import numpy as np
import pytest
import yaml

from conftest import EXPERIMENTS

from hypothesis import HealthCheck, Phase, example, given, settings, strategies as st  # the test extra

_ENV_N = os.environ.get("NFEXP_DIFF_EXAMPLES")
_CI = os.environ.get("CI", "").lower() == "true"


def _budget(default: int) -> settings:
    """``NFEXP_DIFF_NO_SHRINK=1`` (benchmarks/mutants.py sets it): report the first failing example
    as found, without shrinking it (a mutant only needs to be caught)."""
    n = int(_ENV_N) if _ENV_N else (200 if _CI else default)
    phases = ([Phase.explicit, Phase.generate] if os.environ.get("NFEXP_DIFF_NO_SHRINK") == "1" else list(Phase))
    return settings(max_examples=n, deadline=None, derandomize=not _ENV_N, database=None, phases=phases,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])


BASE = yaml.safe_load((EXPERIMENTS / "headline-cosim.yaml").read_text())

# ----------------------------------------------------------------------------- the generator


def _gain(lo, hi, zero=True):
    """A gain: often exactly 0 (a switch in disguise), else uniform in [lo, hi]."""
    g = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    return st.one_of(st.just(0.0), g) if zero else g


_K_D = st.one_of(st.just([0.0, 0.0]), st.tuples(_gain(0.5, 30.0), _gain(0.5, 30.0)).map(list),
                 st.floats(0.5, 30.0).map(lambda k: [k, k]))


@st.composite
def _disturbance(draw, segments: bool, cosim: bool):
    """One event; ``cosim``: the kinds a co-simulation with our plant FMU reproduces exactly (the
    plant evaluates torque steps and sines itself at its stage times; torque noise reaches it held
    through tau_d, docs/fmu.md)."""
    kinds = (["torque_step", "torque_sine", "force_noise"] if cosim else
             ["torque_step", "torque_sine", "torque_noise", "force_noise"]) + (["payload", "parameter_change"] if segments else [])
    kind = draw(st.sampled_from(kinds))
    # switch times on the grid of every drawn dt (0.01, 0.05), of 5e-4 only (0.0375), inside a step of
    # every dt (0.0123, 0.0417): a step is cut at them (plant_step, nfexp_plant_step), C and Python alike
    t0 = draw(st.sampled_from([0.0, 0.01, 0.0123, 0.0375, 0.0417, 0.05]))
    win = {"t_start": t0, "t_end": draw(st.sampled_from([None, t0 + 0.04, t0 + 0.0261]))}
    j = draw(st.sampled_from([1, 2]))
    if kind == "torque_step":
        return {"type": kind, "joint": j, "amplitude": draw(st.floats(-1.0, 1.0)), **win}
    if kind == "torque_sine":
        return {"type": kind, "joint": j, "amplitude": draw(st.floats(-1.0, 1.0)),
                "frequency": draw(st.floats(0.5, 60.0)), "phase": draw(st.floats(-3.0, 3.0)), **win}
    if kind == "torque_noise":
        return {"type": kind, "joint": j, "rms": draw(st.floats(0.0, 0.5)),
                "bandwidth": draw(st.sampled_from([5.0, 20.0, 150.0, 1e6])), **win}
    if kind == "force_noise":
        return {"type": kind, "rms": draw(st.floats(0.0, 2.0)), "unit": draw(st.sampled_from(["lambda", "N"])),
                "bandwidth": draw(st.sampled_from([30.0, 100.0, 1e6])), **win}
    if kind == "payload":
        return {"type": kind, "t": draw(st.sampled_from([0.0, 0.02, 0.0271, 0.05])), "mass": draw(st.floats(0.01, 0.5))}
    return {"type": kind, "t": draw(st.sampled_from([0.0, 0.03, 0.0333])),
            "scale": {a: draw(st.floats(0.5, 1.5)) for a in draw(st.sets(st.sampled_from(
                ["a1", "a2", "a3", "a4", "a5", "a6", "a7"]), min_size=1, max_size=3))}}


@st.composite
def experiments(draw, segments: bool = True, cosim: bool = False, t_end: float = 0.1):
    """A valid experiment (as a dict) of the headline-cosim rule-base structure (6 subsystems, 54 rules:
    the FMUs built once serve every example); ``segments``: payloads and parameter changes too;
    ``cosim``: the disturbances a co-simulation reproduces exactly (no torque noise)."""
    e = copy.deepcopy(BASE)
    e["name"] = "drawn"
    e["seed"] = draw(st.integers(0, 2**31))
    c = e["controller"]
    c["compensator"] = {"type": draw(st.sampled_from(["none", "exact", "neuro_fuzzy"])),
                        "initial_weights": draw(st.sampled_from(["zeros", "fit"]))}
    c["gains"] = {"K_D": draw(_K_D), "Lambda": draw(_gain(0.5, 10.0, zero=False)), "K_F": draw(_gain(0.1, 1.2))}
    c["adaptation"] = {"F_W": draw(_gain(0.01, 30.0)), "F_c": draw(_gain(0.01, 2.0)), "F_r": draw(_gain(0.01, 0.2)),
                       "k": draw(_gain(0.001, 0.1)), "force_gain": draw(_gain(0.5, 40.0)),
                       "weights": draw(st.booleans()), "centres": draw(st.booleans()),
                       "widths": draw(st.booleans())}
    c["robust"] = {"K_z": draw(_gain(0.01, 0.5)), "W_max": draw(st.floats(0.0, 3.0)),
                   "eps": draw(st.floats(1e-3, 0.1))}
    if draw(st.booleans()):
        c["model"] = {"scale": {"a1": draw(st.floats(0.7, 1.3)), "a6": draw(st.floats(0.7, 1.3))}}
    pl = e["plant"]
    pl.update(l1=draw(st.floats(0.3, 0.5)), l2=draw(st.floats(0.25, 0.35)), m1=draw(st.floats(0.5, 2.0)),
              m2=draw(st.floats(0.3, 1.5)), b1=draw(_gain(0.05, 0.5)), b2=draw(_gain(0.05, 0.5)))
    e["constraint"] = {"type": "circle", "radius": draw(st.floats(0.45, 0.6)),
                       "elbow": draw(st.sampled_from(["down", "up"]))}
    e["constraint"].update(draw(_contact()))
    motion = draw(st.sampled_from(["point_to_point", "periodic"]))
    path = {"start_deg": draw(st.floats(20.0, 60.0)), "end_deg": draw(st.floats(70.0, 130.0)),
            "profile": draw(st.sampled_from(["quintic", "trapezoidal", "cycloidal"])),
            "duration": draw(st.sampled_from([0.04, 0.5, 8.0])), "t_start": draw(st.sampled_from([0.0, 0.02])),
            "accel_fraction": draw(st.floats(0.1, 0.45)), "motion": motion}
    if motion == "periodic":
        path["dwell"] = draw(st.sampled_from([0.0, 0.01]))
    prof = draw(st.sampled_from(["constant", "quintic_ramp", "step", "sine"]))
    force = {"value": draw(st.floats(0.0, 20.0)), "unit": draw(st.sampled_from(["lambda", "N"])), "profile": prof,
             "t_start": draw(st.sampled_from([0.0, 0.03])), "rise_time": draw(st.sampled_from([0.05, 1.0]))}
    if prof == "sine":
        force.update(amplitude=draw(st.floats(0.0, 5.0)), frequency=draw(st.floats(0.5, 40.0)))
    e["reference"] = {"path": path, "force": force}
    e["disturbances"] = draw(st.lists(_disturbance(segments, cosim), max_size=3))
    for i, d in enumerate(e["disturbances"]):
        if d["type"] in ("torque_noise", "force_noise"):
            d["seed"] = i                          # two noise events of one kind need their own seeds
    dt = draw(st.sampled_from([1e-3, 5e-4, 2e-3]))
    every = draw(st.sampled_from([1, 2, 4]))
    e["simulation"] = {"t_end": t_end, "dt": dt, "integrator": "rk4", "controller": "sampled",
                       "controller_dt": every * dt, "delay": draw(st.sampled_from([0, 1])),
                       "baumgarte": {"alpha": draw(st.floats(5.0, 40.0)), "beta": draw(st.floats(5.0, 40.0))},
                       "initial": {"theta_error": draw(st.floats(-0.05, 0.05)), "dtheta": draw(st.floats(-0.2, 0.2))}}
    e["output"] = {"dir": "results", "rulebase_every": 1}
    T = every * dt                     # the sensor and the force filter: below the controller's Nyquist frequency
    if draw(st.booleans()):
        e["constraint"]["sensor_bandwidth"] = draw(st.floats(0.0, 0.45 / T))
    if draw(st.booleans()):
        c["force_filter"] = draw(st.floats(0.0, 0.45 / T))
    if e["constraint"]["contact"] == "compliant" and draw(st.booleans()):
        _approach(draw, e)
    return e


def _approach(draw, e):
    """Issue 18 §2: the arm starts at rest off the surface and approaches it (a gap closed within the run
    at the faster speed, not at the slower); the detection's threshold and debounce, the transfer's blend."""
    e["simulation"]["initial"]["gap"] = draw(st.sampled_from([5e-4, 2e-3]))
    e["controller"]["approach"] = {
        "speed": draw(st.sampled_from([0.02, 0.1])), "stiffness": draw(st.floats(500.0, 3000.0)),
        "damping": draw(_gain(10.0, 80.0)), "threshold": draw(st.floats(0.1, 2.0)),
        "debounce": draw(st.sampled_from([0.0, 0.002, 0.005])), "blend": draw(st.floats(0.01, 0.1))}


@st.composite
def _contact(draw):
    """Issue 18's contact: rigid or compliant (linear or Hunt-Crossley, sub-steps), with or without friction."""
    out = {"contact": draw(st.sampled_from(["rigid", "rigid", "compliant"]))}
    if out["contact"] == "compliant":
        law = draw(st.sampled_from(["linear", "hunt_crossley"]))
        out["compliant"] = {"law": law, "stiffness": draw(st.sampled_from([1e3, 1e5, 1e6])),
                            "damping": draw(_gain(1.0, 300.0)), "dissipation": draw(_gain(0.01, 2.0)),
                            "exponent": draw(st.floats(1.0, 2.0)), "substeps": draw(st.sampled_from([1, 2, 5]))}
    if draw(st.booleans()):
        out["friction"] = {"mu": draw(_gain(0.01, 0.5)), "viscous": draw(_gain(0.1, 3.0)),
                           "v_stick": draw(st.sampled_from([1e-3, 1e-2]))}
    return out


#: the bug of issue 13 §1: no compensator, K_D = 0, gamma > 0 (the C controller divided by k_D = 0)
BUG = copy.deepcopy(BASE)
BUG.update(name="bug13", disturbances=[])
BUG["controller"]["compensator"] = {"type": "none"}
BUG["controller"]["gains"] = {"K_D": [0.0, 0.0], "Lambda": 5.0, "K_F": 0.7}
BUG["controller"]["adaptation"]["force_gain"] = 1.0
BUG["simulation"].update(t_end=0.1, delay=0)


#: each adaptation class switched off alone, every rate > 0 (adaptation.weights / centres / widths):
#: the C law must multiply each rate by its switch as the Python does (a mutant dropping the centres'
#: switch survived 30 random draws once)
SWITCHED = {}
for _off in ("weights", "centres", "widths"):
    SWITCHED[_off] = copy.deepcopy(BASE)
    SWITCHED[_off].update(name=f"switched-{_off}", disturbances=[])
    SWITCHED[_off]["controller"]["compensator"] = {"type": "neuro_fuzzy", "initial_weights": "fit"}
    SWITCHED[_off]["controller"]["adaptation"] = {"F_W": 10.0, "F_c": 1.0, "F_r": 0.1, "k": 0.01, "force_gain": 5.0,
                                                  "weights": True, "centres": True, "widths": True, _off: False}


#: the example CI drew (issue 12's stop): K_F = 1.12 > 1 makes the force loop's pole |z| > 1, and
#: |lam| crosses simulation.limits.force (1e6 N/m) at the last sample, under the u applied there
OVER_AT_THE_END = copy.deepcopy(BASE)
OVER_AT_THE_END.update(name="over-at-the-end", disturbances=[])
OVER_AT_THE_END["plant"].update(m1=1.0, m2=0.5, l1=0.3125, l2=0.25, b1=0.0, b2=0.0)
OVER_AT_THE_END["constraint"].update(radius=0.46875)
OVER_AT_THE_END["reference"]["path"].update(start_deg=20.0, end_deg=70.0, profile="quintic", duration=0.04)
OVER_AT_THE_END["reference"]["force"].update(value=0.0, profile="constant")
OVER_AT_THE_END["controller"].update(
    gains={"K_D": [0.0, 19.0], "Lambda": 1.0, "K_F": 1.12109375},
    compensator={"type": "neuro_fuzzy", "initial_weights": "fit"},
    adaptation={"F_W": 0.0, "F_c": 0.0, "F_r": 0.0, "k": 0.0, "force_gain": 0.0,
                "weights": False, "centres": False, "widths": False},
    robust={"K_z": 0.0, "W_max": 0.0, "eps": 0.0625})
OVER_AT_THE_END["simulation"].update(t_end=0.1, dt=0.001, controller_dt=0.001, delay=0)

#: issue 15 §6: a torque step that ends and a sine inside the run, with controller_dt = 10 dt (the
#: two time grids k (m dt) and (k m) dt first differed at k = 11)
MULTIRATE = copy.deepcopy(BASE)
MULTIRATE.update(name="multirate", disturbances=[
    {"type": "torque_step", "joint": 1, "amplitude": 0.5, "t_start": 0.0375, "t_end": 0.0775},
    {"type": "torque_sine", "joint": 2, "amplitude": 0.3, "frequency": 40.0, "phase": 0.4, "t_start": 0.01}])
MULTIRATE["controller"]["gains"]["K_F"] = 0.5
MULTIRATE["simulation"].update(t_end=0.2, dt=0.001, controller_dt=0.01, delay=0)
MULTIRATE["output"] = {"dir": "results", "rulebase_every": 1}


#: issue 18 §2: the compliant surface 0.5 mm away, approached at 50 mm/s, contact detected (debounced)
#: within the run, the transfer; with one period of delay the tip bounces: contact is lost and found again
#: (every phase; delay 0 runs in tests/test_cosim.py)
APPROACH = copy.deepcopy(BASE)
APPROACH.update(name="approach", disturbances=[])
APPROACH["constraint"].update(contact="compliant", compliant={"law": "linear", "stiffness": 1e5, "damping": 100.0})
APPROACH["reference"]["force"].update(profile="constant")
APPROACH["controller"]["approach"] = {"speed": 0.05, "threshold": 1.0, "debounce": 0.002, "blend": 0.02}
APPROACH["simulation"].update(t_end=0.1, delay=1, initial={"gap": 5e-4})
APPROACH["output"] = {"dir": "results", "rulebase_every": 1}


def _resolve(e):
    """The resolved experiment, or None when the schema refuses the draw (then the example is rejected)."""
    from hypothesis import reject

    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.config.errors import ConfigError

    try:
        return resolve(load_experiment(text=yaml.safe_dump(e)))
    except ConfigError:
        reject()


# ----------------------------------------------------------------------------- the C side


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Our FMUs (FMI 2) of headline-cosim: controller with delay 0 (feedthrough) and 1 (held), plant;
    and the loaded shared libraries of the feedthrough controller and the plant."""
    from nfexp.fmu.export import export_fmu

    from conftest import experiment

    d = tmp_path_factory.mktemp("diff")
    ft = experiment("headline-cosim", ["simulation.delay=0"])
    held = experiment("headline-cosim")
    host = ("host",)          # this machine's binary only: the master loads nothing else
    out = {"feedthrough": export_fmu(ft, "controller", d / "ft.fmu", 2, build_dir=d / "ft", platforms=host).path,
           "held": export_fmu(held, "controller", d / "held.fmu", 2, platforms=host).path,
           "plant": export_fmu(ft, "plant", d / "plant.fmu", 2, build_dir=d / "plant", platforms=host).path}
    dp, lp = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64)
    from nfexp.fmu.compile import compile_library

    def helpers(build: Path, cfile: str) -> ctypes.CDLL:
        """The model's nfexp_* functions from the FMU's own sources, with the FMU's flags (the FMU
        itself exports only fmi2*)."""
        lib = build / "helpers" / (cfile.replace(".c", ".so"))
        compile_library(build / "sources", [cfile], lib, extra=("-DNFEXP_EXPORT_HELPERS",))
        return ctypes.CDLL(str(lib))

    c = helpers(d / "ft", "controller.c")
    c.nfexp_controller_outputs.argtypes = [ctypes.c_double] * 6 + [dp, dp, lp, ctypes.c_int, dp, ctypes.c_int, dp]
    c.nfexp_controller_derivative.argtypes = [dp, dp, lp, ctypes.c_int, dp, ctypes.c_int, dp, dp]
    c.nfexp_controller_calculated_parameters.argtypes = [dp]
    p = helpers(d / "plant", "plant.c")
    p.nfexp_plant_solve.argtypes = [dp, dp] + [ctypes.c_double] * 10 + [dp]
    p.nfexp_plant_outputs.argtypes = [dp, dp] + [ctypes.c_double] * 4 + [dp]
    p.nfexp_plant_rk4_step.argtypes = [ctypes.c_double, ctypes.c_double, dp, ctypes.c_double, ctypes.c_double, dp,
                                       dp, dp, ctypes.c_int, dp]
    p.nfexp_plant_segment.argtypes = [ctypes.c_double, dp, ctypes.c_int, dp]
    p.nfexp_plant_calculated_parameters.argtypes = [dp]
    p.nfexp_plant_torques.argtypes = [ctypes.c_double, dp, ctypes.c_int, dp]
    p.nfexp_plant_step.argtypes = [ctypes.c_double, ctypes.c_double, dp, ctypes.c_double, ctypes.c_double, dp, dp,
                                   ctypes.c_int, dp, dp, ctypes.c_int, dp]
    p.nfexp_plant_sensor.argtypes = [dp, ctypes.c_double, ctypes.c_double, ctypes.c_double]
    p.nfexp_plant_sensor.restype = ctypes.c_double
    c.nfexp_controller_force_lowpass.argtypes = [dp, ctypes.c_double, ctypes.c_double, ctypes.c_double]
    c.nfexp_controller_force_lowpass.restype = ctypes.c_double
    c.nfexp_controller_approach_law.argtypes = [ctypes.c_double] * 5 + [dp, dp]
    c.nfexp_controller_approach_detect.argtypes = [ctypes.c_double] * 6 + [dp, dp]
    c.nfexp_controller_approach_detect.restype = ctypes.c_int
    c.nfexp_controller_approach_start.argtypes = [ctypes.c_double, ctypes.c_double, dp]
    out.update(c=c, p=p)
    return out


_NO_DIST = np.zeros((0, 8))


def _p(a, t=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(t))


def _same(a, b, what):
    """Bit for bit (NaN where NaN); on a mismatch, the first differing positions."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    ok = (a == b) | (np.isnan(a) & np.isnan(b))
    bad = np.flatnonzero(~ok)
    assert bad.size == 0, f"{what}: C and Python differ at {bad[:6].tolist()}: {a.flat[bad[:6]]} vs {b.flat[bad[:6]]}"


def _calc_slots(layout):
    return [i for i, v in enumerate(layout) if v.causality == "calculatedParameter"]


# ----------------------------------------------------------------------------- controller and plant functions


@_budget(30)
@given(e=experiments(), point=st.data())
@example(e=BUG, point=None)
@example(e=SWITCHED["weights"], point=None)
@example(e=SWITCHED["centres"], point=None)
@example(e=SWITCHED["widths"], point=None)
def test_c_controller_functions_equal_python_bit_for_bit(built, e, point):
    from nfexp.prepare import pack
    from nfexp.layout import CO, CO_N, CONTROLLER_PARAMS, PC
    from nfexp.models.controller import controller_derivative, controller_outputs, force_lowpass
    from nfexp.sim.loops import workspace

    ctl = pack(_resolve(e)).controller
    lib = built["c"]
    # the calculated parameters (the decisions among them): C recomputes them from the parameters
    Pc = ctl.P.copy()
    Pc[_calc_slots(CONTROLLER_PARAMS)] = np.nan
    lib.nfexp_controller_calculated_parameters(_p(Pc))
    _same(Pc, ctl.P, "calculated parameters")
    rng = np.random.default_rng(0 if point is None else point.draw(st.integers(0, 2**32 - 1), label="rng"))
    NR, n_sub = ctl.n_rules, ctl.n_sub
    NF = np.ascontiguousarray(ctl.NF, dtype=np.int64)
    P = ctl.P
    ts, T, dw, fs = P[PC.path_t_start], P[PC.path_duration], P[PC.dwell], P[PC.force_t_start]
    edges = [ts, ts + T, ts + T + dw, ts + 2.0 * T + dw, ts + 2.0 * T + 2.0 * dw, fs, fs + P[PC.rise_time]]
    for i in range(4):
        # a random time, and the references' break points (where a < put for a <= would show)
        t = float(rng.uniform(0.0, 10.0)) if i % 2 == 0 else float(edges[rng.integers(len(edges))])
        z = ctl.z0.copy()
        z[:NR] += rng.normal(0.0, 0.5, NR)                       # conclusions W
        z[NR:3 * NR] += rng.normal(0.0, 0.05, 2 * NR)            # centres
        z[3 * NR:] *= rng.uniform(0.8, 1.2, 2 * NR)              # widths, kept positive
        q1 = float(rng.uniform(-1.0, 3.0))
        q2 = q1 - float(ctl.P[PC.delta]) + float(rng.normal(0.0, 0.01))   # near the constraint (eq. 2.7)
        args = (t, q1, q2, *rng.normal(0.0, 1.0, 2), float(rng.normal(5.0, 5.0)))
        _, Rw, y, _, _, _ = workspace(NR, n_sub, 4 + z.size)
        Rw_c, y_c = Rw.copy(), y.copy()
        controller_outputs(*args, z, ctl.P, ctl.NF, Rw, y)
        lib.nfexp_controller_outputs(*args, _p(z), _p(ctl.P), _p(NF, ctypes.c_int64), n_sub, _p(Rw_c), NR, _p(y_c))
        dz, dz_c = np.zeros_like(z), np.zeros_like(z)
        controller_derivative(z, ctl.P, ctl.NF, Rw, y, dz)
        lib.nfexp_controller_derivative(_p(z), _p(ctl.P), _p(NF, ctypes.c_int64), n_sub, _p(Rw_c), NR, _p(y_c), _p(dz_c))
        _same(y_c[:CO_N + n_sub], y[:CO_N + n_sub], "outputs")
        Tc = float(e["simulation"]["controller_dt"])
        _same(np.array([lib.nfexp_controller_force_lowpass(_p(ctl.P), Tc, y[CO.lam_d], args[5])]),
              np.array([force_lowpass(ctl.P, Tc, y[CO.lam_d], args[5])]), "force filter")
        _same(dz_c, dz, "derivative")
        _same(Rw_c, Rw, "workspace")
        assert np.all(np.isfinite(y[:CO_N + n_sub])), "a valid experiment gave non-finite outputs"
        _same_approach(lib, rng, args, Tc, ctl.P, y)


def _same_approach(lib, rng, args, T, P, y):
    """The approach phase on top of the outputs y (issue 18 §2), at a drawn approach state: its start, law
    and contact detection in C equal nfexp.sim.loops' (outputs and the state they update)."""
    from nfexp.layout import PC
    from nfexp.sim.loops import approach_detect, approach_law, approach_start

    t, q1, q2, dq1, dq2, _ = args
    Pa = P.copy()
    Pa[PC.approach] = 1.0
    Pa_c = Pa.copy()
    approach_start(np.array([q1, q2, dq1, dq2]), Pa)
    lib.nfexp_controller_approach_start(q1, q2, _p(Pa_c))
    _same(Pa_c, Pa, "approach start")
    Pa[PC.ap_phase] = Pa_c[PC.ap_phase] = float(rng.integers(0, 3))          # approach, contact or lost
    Pa[PC.ap_timer] = Pa_c[PC.ap_timer] = float(rng.choice([0.0, Pa[PC.contact_debounce], 1.0]))
    Pa[PC.ap_ell] = Pa_c[PC.ap_ell] = float(rng.normal(0.0, 5.0))
    Pa[PC.ap_t_contact] = Pa_c[PC.ap_t_contact] = float(rng.uniform(0.0, max(t, 1e-3)))
    ya, ya_c = y.copy(), y.copy()
    approach_law(t, q1, q2, dq1, dq2, Pa, ya)
    lib.nfexp_controller_approach_law(t, q1, q2, dq1, dq2, _p(Pa_c), _p(ya_c))
    _same(ya_c, ya, "approach law")
    hit = approach_detect(t, T, np.array([q1, q2, dq1, dq2]), Pa, ya)
    assert lib.nfexp_controller_approach_detect(t, T, q1, q2, dq1, dq2, _p(Pa_c), _p(ya_c)) == int(hit)
    _same(Pa_c, Pa, "approach detection (its state)")
    _same(ya_c, ya, "approach detection (the phase output)")


@_budget(30)
@given(e=experiments(), point=st.data())
def test_c_plant_functions_equal_python_bit_for_bit(built, e, point):
    from nfexp.prepare import pack
    from nfexp.layout import PLANT_OUTPUTS, PLANT_PARAMS
    from nfexp.layout import PP
    from nfexp.models.plant import plant_outputs, plant_rk4_step, plant_segment, plant_solve, plant_step, sensor_lowpass

    pl = pack(_resolve(e)).plant
    lib = built["p"]
    Pc = pl.P.copy()
    Pc[_calc_slots(PLANT_PARAMS)] = np.nan
    lib.nfexp_plant_calculated_parameters(_p(Pc))
    _same(Pc, pl.P, "calculated parameters")
    SEG = np.ascontiguousarray(pl.SEG)
    rng = np.random.default_rng(point.draw(st.integers(0, 2**32 - 1), label="rng"))
    for _ in range(3):
        t = float(rng.choice([0.0, 0.02, 0.03, 0.05, rng.uniform(0.0, 0.1)]))   # on and between the switches
        xp = pl.xp0 + rng.normal(0.0, 0.05, 4) * np.array([1.0, 1.0, 10.0, 10.0])
        u = rng.normal(0.0, 2.0, 2)
        td = np.ascontiguousarray(rng.normal(0.0, 0.5, (3, 2)))
        D = rng.normal(0.0, 0.3, 2) * rng.integers(0, 2)
        a, a_c = np.zeros(7), np.zeros(7)
        plant_segment(t, SEG, a)
        lib.nfexp_plant_segment(t, _p(SEG), SEG.shape[0], _p(a_c))
        _same(a_c, a, "segment")
        s = np.array(plant_solve(a, pl.P, *xp, *u, *td[0], *D))
        s_c = np.zeros(4)
        lib.nfexp_plant_solve(_p(a), _p(pl.P), *xp, *u, *td[0], *D, _p(s_c))
        _same(s_c, s, "KKT solve")
        yp, yp_c = np.zeros(len(PLANT_OUTPUTS)), np.zeros(len(PLANT_OUTPUTS))
        plant_outputs(xp, pl.P, *s, yp)
        lib.nfexp_plant_outputs(_p(xp), _p(pl.P), *s, _p(yp_c))
        _same(yp_c, yp, "outputs")
        dt = float(rng.choice([5e-4, 1e-3, 2e-3]))
        x1, x1_c = xp.copy(), xp.copy()
        plant_rk4_step(t, dt, x1, *u, td, pl.P, SEG, a, np.zeros((5, 4)))
        lib.nfexp_plant_rk4_step(t, dt, _p(x1_c), *u, _p(td), _p(pl.P), _p(SEG), SEG.shape[0], _p(a_c))
        _same(x1_c, x1, "RK4 step")
        assert np.all(np.isfinite(x1))
        # the plant step with the contact sub-steps (no torque events here: td held), the force sensor
        x2, x2_c = xp.copy(), xp.copy()
        tdh = np.ascontiguousarray(td[0])
        plant_step(t, dt, x2, *u, td.copy(), pl.P, SEG, a, np.zeros((5, 4)), _NO_DIST, np.zeros((0, 1)), 1.0, 0.0,
                   *tdh)
        lib.nfexp_plant_step(t, dt, _p(x2_c), *u, _p(pl.P), _p(SEG), SEG.shape[0], _p(a_c), _p(_NO_DIST), 0, _p(tdh))
        if pl.P[PP.contact_substeps] > 1:
            _same(x2_c, x2, "plant step (sub-steps)")
        _same(np.array([lib.nfexp_plant_sensor(_p(pl.P), dt, s[2], 2.0 * s[2])]),
              np.array([sensor_lowpass(pl.P, dt, s[2], 2.0 * s[2])]), "force sensor")
    # the torque events the plant FMU evaluates itself (steps and sines), on and off their windows
    from nfexp.fmu.interface import plant_torque_rows
    from nfexp.models.disturbances import disturbance

    di = pack(_resolve(e)).disturbances
    D = np.ascontiguousarray(di.DIST[plant_torque_rows(di.DIST)])
    for t in [0.0, 0.01, 0.0375, 0.05, 0.09, *rng.uniform(0.0, 0.1, 4)]:
        td_c = np.zeros(2)
        lib.nfexp_plant_torques(float(t), _p(D), D.shape[0], _p(td_c))
        _same(td_c, disturbance(float(t), D, np.zeros((0, 1)), 1.0, 0.0)[:2], f"torques at t = {t}")
    # the plant step cut at the events inside it (torque switches, segment starts): each event at the
    # step's end, inside it, at its start, with and without the contact sub-steps
    from nfexp.layout import DT

    events = [float(v) for v in np.concatenate([SEG[1:, 0], D[:, DT.t_start], D[:, DT.t_end]]) if np.isfinite(v)]
    for t_ev in events[:4]:
        dt = float(rng.choice([5e-4, 1e-3, 2e-3]))
        t = t_ev - float(rng.choice([1.0, 0.37, 0.0])) * dt
        xp = pl.xp0 + rng.normal(0.0, 0.05, 4) * np.array([1.0, 1.0, 10.0, 10.0])
        u, tdh = rng.normal(0.0, 2.0, 2), rng.normal(0.0, 0.5, 2)
        x2, x2_c = xp.copy(), xp.copy()
        plant_step(t, dt, x2, *u, np.zeros((3, 2)), pl.P, SEG, np.zeros(7), np.zeros((5, 4)), D, np.zeros((0, 1)),
                   1.0, 0.0, *tdh)
        lib.nfexp_plant_step(t, dt, _p(x2_c), *u, _p(pl.P), _p(SEG), SEG.shape[0], _p(np.zeros(7)), _p(D),
                             D.shape[0], _p(tdh))
        _same(x2_c, x2, f"plant step over the event at {t_ev} s from t = {t}")


# ----------------------------------------------------------------------------- co-simulation = nfexp run sampled


def _controller_fmu(built, res, held: bool, tmp_path_factory) -> Path:
    """The controller FMU for the drawn rates: the FMU runs a fixed period (controller_dt, compiled
    in and declared), so one is built per (dt, controller_dt, held) from headline-cosim, once."""
    from nfexp.fmu.export import export_fmu

    from conftest import experiment

    sim = res.simulation
    key = (sim.dt, sim.controller_dt, held)
    base = BASE["simulation"]                  # headline-cosim's rates: the fixture's two FMUs are those
    cache = built.setdefault("controllers", {(base["dt"], base["controller_dt"], False): built["feedthrough"],
                                             (base["dt"], base["controller_dt"], True): built["held"]})
    if key not in cache:
        exp = experiment("headline-cosim", [f"simulation.delay={1 if held else 0}", f"simulation.dt={sim.dt!r}",
                                            f"simulation.controller_dt={sim.controller_dt!r}"])
        d = tmp_path_factory.mktemp("ctl")
        cache[key] = export_fmu(exp, "controller", d / "c.fmu", 2, platforms=("host",)).path
    return cache[key]



def _plant_fmu(built, res, tmp_path_factory) -> Path:
    """The plant FMU for the drawn torque events: it takes them as parameters torque_<j>.*, so
    one is built per number of events (from headline-cosim), once; the master sets their values."""
    from nfexp.fmu.export import export_fmu
    from nfexp.prepare import pack
    from nfexp.fmu.interface import plant_torque_rows

    from conftest import experiment

    n = len(plant_torque_rows(pack(res).disturbances.DIST))
    cache = built.setdefault("plants", {0: built["plant"]})
    if n not in cache:
        steps = ", ".join(["{type: torque_step, joint: 1, amplitude: 0.1, t_start: 1.0}"] * n)
        d = tmp_path_factory.mktemp("plant")
        cache[n] = export_fmu(experiment("headline-cosim", [f"disturbances=[{steps}]"]), "plant", d / "p.fmu", 2,
                              platforms=("host",)).path
    return cache[n]


@_budget(12)
@given(e=experiments(segments=False, cosim=True), sides=st.sampled_from([("fmu", "fmu"), ("fmu", "fmu"), ("fmu", "python"),
                                                             ("python", "fmu")]),
       held=st.booleans())
@example(e=BUG, sides=("fmu", "fmu"), held=False)
@example(e=OVER_AT_THE_END, sides=("fmu", "fmu"), held=False)
@example(e=MULTIRATE, sides=("fmu", "fmu"), held=False)
@example(e=MULTIRATE, sides=("python", "python"), held=False)
@example(e=APPROACH, sides=("fmu", "fmu"), held=True)
def test_cosim_equals_sampled_run_bit_for_bit(built, tmp_path_factory, e, sides, held):
    """The FMUs were built from headline-cosim; the master sets every parameter of the drawn
    experiment (gains, references, torque events, the RK4 step dt).  A delay-1 draw runs the held
    controller (Jacobi) or the feedthrough one (Gauss-Seidel, the master holding u).

    Torque steps and sines of any window are drawn: the plant FMU evaluates them itself at its
    RK4 stage times, as ``nfexp run`` does, on the same time grid (docs/fmu.md "One time grid").
    Payloads and parameter changes would change the plant FMU's size (its segment table), so they
    are left to the function test above."""
    from hypothesis import assume

    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    res = _resolve(e)
    ref = simulate(res)
    # each side's FMU is built only when that side is an FMU (a controller FMU is one build per rates)
    got = cosimulate(res, str(_controller_fmu(built, res, held and res.simulation.delay == 1, tmp_path_factory))
                     if sides[0] == "fmu" else "python",
                     str(_plant_fmu(built, res, tmp_path_factory)) if sides[1] == "fmu" else "python",
                     folder=tmp_path_factory.mktemp("c"))
    # both stop, or neither (CI found a force over simulation.limits.force at the last sample, under
    # the u just applied, that the plant FMU refused and nfexp run did not check)
    assert got.status == ref.status, (ref.message, got.message)
    if ref.status != "ok":
        return
    m = ref.packed.ctrl_every                      # the master logs at its communication points
    a, b = got.signals, ref.signals.iloc[::m]
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == int(round(res.simulation.t_end / (m * res.simulation.dt))) + 1
    for k in a.columns:
        _same(a[k].to_numpy(), b[k].to_numpy(), f"signal {k}")
    ra, rb = got.rulebase, ref.rulebase.iloc[::m]
    assert list(ra.columns) == list(rb.columns) and len(ra) == len(rb)
    _same(ra.to_numpy(), rb.to_numpy(), "rule base")
