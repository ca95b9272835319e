"""The loop's declared connections (nfexp.wiring): the check reports every broken declaration, and
the compiled loops' positional exchange is the declaration.

The loops (numba) pass the exchanged signals by position; their calls are read from the source
(ast) and each argument's name is compared with the connection the declaration gives for that
parameter of the model function (q1 .. dq2 of the controller from the plant's states, the plant's
u1, u2 from the controller's u1, u2)."""
from __future__ import annotations

import ast
import inspect
from dataclasses import replace
from pathlib import Path

import pytest

from nfexp import wiring
from nfexp.layout import CONTROLLER_INPUTS, PLANT_OUTPUTS, PLANT_STATES, Layout, Var
from nfexp.wiring import CONNECTIONS, OUTLIST, SYSTEMS, Connection, check, feeding, model_pairs

PKG = Path(__file__).resolve().parents[1] / "nfexp"


def test_the_declaration_is_complete():
    assert check() == []
    # every input of the two models is fed, from the outputs of the same name (an independent
    # statement of the loop: docs/fmu.md "The exchange scheme")
    assert feeding("controller", "plant") == [(n, n) for n in ("q1", "q2", "dq1", "dq2", "lam")]
    assert feeding("plant", "controller") == [("u1", "u1"), ("u2", "u2")]
    assert feeding("plant", "disturbances") == [("tau_d1", "tau_d1"), ("tau_d2", "tau_d2")]
    assert feeding("controller", "disturbances") == [("lam", "force_noise")]
    assert wiring.delay_of("plant.u1") == wiring.CONTROL_DELAY and wiring.delay_of("controller.q1") == ""


def _without(sink: str):
    return tuple(c for c in CONNECTIONS if c.sink != sink)


@pytest.mark.parametrize("connections, outlist, systems, expect", [
    (_without("plant.u2"), OUTLIST, SYSTEMS, "plant.u2: an input that no connection feeds"),
    (_without("controller.lam"), OUTLIST, SYSTEMS, "controller.lam: an input that no connection feeds"),
    (CONNECTIONS + (Connection("plant.u1", ("controller.uc1",)),), OUTLIST, SYSTEMS,
     "plant.u1: an input fed by 2 connections"),
    (CONNECTIONS + (Connection("plant.q1", ("controller.u1",)),), OUTLIST, SYSTEMS,
     "connection to plant.q1: not an input of a system"),
    (_without("plant.u1") + (Connection("plant.u1", ("plant.u2",)),), OUTLIST, SYSTEMS,
     "connection to plant.u1: plant.u2 is not an output of a system"),
    (_without("plant.u1") + (Connection("plant.u1", ("controller.u1",), "2 steps"),), OUTLIST, SYSTEMS,
     "connection to plant.u1: delay '2 steps'"),
    (CONNECTIONS, tuple(o for o in OUTLIST if o != "controller.J2"), SYSTEMS,
     "controller.J2: an output neither connected nor in the outlist"),
    (CONNECTIONS, OUTLIST, {**SYSTEMS, "plant": (SYSTEMS["plant"][0], Layout("PlantOutputPlus", list(PLANT_OUTPUTS) + [
        Var("torque_sensor", "N m", "a new output nobody reads", "output")]))},
     "plant.torque_sensor: an output neither connected nor in the outlist"),
    (CONNECTIONS, OUTLIST, {**SYSTEMS, "plant": (Layout("PlantInputPlus", list(SYSTEMS["plant"][0]) + [
        Var("u3", "N m", "a third actuator", "input")]), PLANT_OUTPUTS)},
     "plant.u3: an input that no connection feeds"),
])
def test_a_broken_declaration_is_reported(connections, outlist, systems, expect):
    problems = check(connections, systems, outlist)
    assert any(p.startswith(expect) for p in problems), problems


def test_an_input_with_another_causality_is_not_an_input():
    """A connection is checked against the layout's causality, not only the name."""
    ins = Layout("ControllerInputLocal", [replace(v, causality="local") if v.name == "q2" else v
                                          for v in CONTROLLER_INPUTS])
    problems = check(CONNECTIONS, {**SYSTEMS, "controller": (ins, SYSTEMS["controller"][1])}, OUTLIST)
    assert "connection to controller.q2: not an input of a system" in problems


def test_the_model_pair_wiring():
    """What the engines and the SSP connect: the controller's inputs, then the plant's control."""
    assert model_pairs() == [("plant", n, "controller", n) for n in ("q1", "q2", "dq1", "dq2", "lam")] + \
        [("controller", n, "plant", n) for n in ("u1", "u2")]


def _calls(path: Path, name: str):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == name:
            yield node


def _signal(arg) -> str:
    """The signal an argument names: xp[i] -> the plant state i; u1 / yc[CO.u1] / carry[SC.u1] -> u1."""
    if isinstance(arg, ast.Subscript) and isinstance(arg.value, ast.Name) and arg.value.id == "xp" \
            and isinstance(arg.slice, ast.Constant):
        return "plant." + PLANT_STATES.names[arg.slice.value]
    if isinstance(arg, ast.Subscript) and isinstance(arg.slice, ast.Attribute):
        return arg.slice.attr
    if isinstance(arg, ast.Name):
        return arg.id
    return ast.unparse(arg)


def _params(fn) -> list[str]:
    return list(inspect.signature(getattr(fn, "py_func", fn)).parameters)


def test_the_loops_exchange_is_the_declaration():
    """Every call of the controller's and the plant's model functions in the compiled loops passes,
    at each exchanged parameter, the signal the declaration connects to it."""
    from nfexp.models.controller import controller_outputs
    from nfexp.models.plant import plant_solve, plant_step

    src = PKG / "sim" / "loops.py"
    sources = dict(feeding("controller", "plant"))
    cparams = _params(controller_outputs)
    n_ctl = 0
    for call in _calls(src, "controller_outputs"):
        for name, arg in zip(cparams, call.args):
            if name in sources and name in PLANT_STATES:        # q1 .. dq2: the plant's state
                assert _signal(arg) == f"plant.{sources[name]}", (call.lineno, name, ast.unparse(arg))
            if name == "lam_meas":                              # the measured force (lam + noise)
                assert _signal(arg).startswith("lam"), (call.lineno, ast.unparse(arg))
        n_ctl += 1
    # the sampled loop's ticks (inlined helpers around controller_outputs): the plant's state xp and
    # the measured force, passed on to controller_outputs as above; or (controller.delay_compensation)
    # xh, what predict_inputs advanced from them
    from nfexp.models.controller import predict_inputs
    from nfexp.sim.loops import tick_laws, tick_outputs

    n_pred = 0
    for call in _calls(src, "predict_inputs"):
        for name, arg in zip(_params(predict_inputs), call.args):
            if name in sources and name in PLANT_STATES:
                assert _signal(arg) == f"plant.{sources[name]}", (call.lineno, name, ast.unparse(arg))
            if name == "lam_meas":
                assert _signal(arg).startswith("lam"), (call.lineno, ast.unparse(arg))
        assert ast.unparse(call.args[-1]) == "xh", call.lineno
        n_pred += 1
    assert n_pred == 1
    for fn in (tick_outputs, tick_laws):
        for call in _calls(src, fn.__name__):
            args = dict(zip(_params(fn), call.args))
            xp, lam = ast.unparse(args["xp"]), ast.unparse(args["lam_meas"])
            assert xp == "xp" or (xp, lam) == ("xh", "xh[4]"), (call.lineno, xp, lam)
            assert _signal(args["lam_meas"]).startswith("lam") or xp == "xh", (call.lineno, lam)
            n_ctl += 1
    assert n_ctl >= 5
    control = dict(feeding("plant", "controller"))
    n_pl = 0
    for fn in (plant_solve, plant_step):
        params = _params(fn)
        assert set(control) <= set(params)
        for call in _calls(src, fn.__name__):
            for name, arg in zip(params, call.args):
                if name in control:
                    assert _signal(arg) == control[name], (call.lineno, name, ast.unparse(arg))
            n_pl += 1
    assert n_pl >= 5


def test_a_swapped_argument_is_caught():
    """The comparison above fails on the loop with two exchanged signals swapped."""
    call = ast.parse("controller_outputs(t, xp[0], xp[1], xp[3], xp[2], lam_meas, z, Pc, NF, Rw, yc)").body[0].value
    sources = dict(feeding("controller", "plant"))
    from nfexp.models.controller import controller_outputs

    bad = [name for name, arg in zip(_params(controller_outputs), call.args)
           if name in sources and name in PLANT_STATES and _signal(arg) != f"plant.{sources[name]}"]
    assert bad == ["dq1", "dq2"]


def test_the_python_sides_exchange_is_the_declaration():
    """The Python sides of the co-simulation (nfexp/fmu/sides.py) call the models with their input
    vector u by position: u is in the order of the side's inputs, and each position passed is the
    input the model function's parameter names (the controller's q1 .. lam, the plant's u1, u2 and
    tau_d1, tau_d2 added to the torque events)."""
    from nfexp.layout import PLANT_INPUTS
    from nfexp.models.controller import controller_outputs, force_lowpass
    from nfexp.models.plant import plant_solve, plant_step

    src = PKG / "fmu" / "sides.py"

    def inputs_in(arg) -> list[int]:
        return [n.slice.value for n in ast.walk(arg) if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name)
                and n.value.id == "u" and isinstance(n.slice, ast.Constant)]

    seen = 0
    for fn, ins, alias in ((controller_outputs, CONTROLLER_INPUTS, {"lam_meas": "lam"}),
                           (force_lowpass, CONTROLLER_INPUTS, {"lam_meas": "lam"}),
                           (plant_solve, PLANT_INPUTS, {"td1": "tau_d1", "td2": "tau_d2"}),
                           (plant_step, PLANT_INPUTS, {"tdh1": "tau_d1", "tdh2": "tau_d2"})):
        for call in _calls(src, fn.__name__):
            for name, arg in zip(_params(fn), call.args):
                for j in inputs_in(arg):
                    assert ins.names[j] == alias.get(name, name), (call.lineno, name, ast.unparse(arg))
                    seen += 1
    # the controller's measured force: its input lam as read, or through the force filter
    # (controller.force_filter), into self.lam_now, which controller_outputs takes as lam_meas
    lam_reads = [n for n in ast.walk(ast.parse(src.read_text())) if isinstance(n, ast.Assign)
                 and any(ast.unparse(t) == "self.lam_now" for t in n.targets) and inputs_in(n.value)]
    assert len(lam_reads) == 2                      # as read, and filtered
    assert all(inputs_in(n.value) == [CONTROLLER_INPUTS.position("lam")] for n in lam_reads)
    assert seen == 4 + 1 + 4 + 4
