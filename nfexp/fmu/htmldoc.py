"""``documentation/index.html`` of an FMU, from the same :class:`ModelSpec` as its modelDescription.xml.

Every variable with its unit (as the description writes it) and meaning, the exchange timing (the
controller's delay and period; the plant's held inputs, its RK4 step dt and, with model exchange, its
states), the conventions (absolute joint angles, generalised forces u1 = tau1 - tau2, lam in N/m with
the tip force F = 2 R lam) and a minimal wiring example.  Nothing in it depends on the time or the
machine of the export, so an export stays byte-reproducible.
"""
from __future__ import annotations

from html import escape

from .. import layout as L
from .describe import LOG_CATEGORIES, META
from .units import DISPLAY, modelica

_STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;text-align:left;"
          "vertical-align:top}th{background:#eee}code,pre{background:#f4f4f4}pre{padding:6px}")


def _start(v) -> str:
    if v.start is None:
        return ""
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))


def _range(v) -> str:
    if v.range is None:
        return ""
    lo, hi = v.range
    return f"{int(lo)} .. {int(hi)}" if v.type == "Integer" else f"{lo!r} .. {hi!r}"


def _table(spec, causalities: tuple[str, ...], fmi_version: int) -> str:
    rows = []
    for v in spec.vars:
        if v.causality not in causalities or (fmi_version == 2 and v.causality == "independent"):
            continue   # FMI 2: time is not listed (describe.py)
        unit = modelica(v.unit) if v.type == "Real" else ""
        if v.unit in DISPLAY and v.type == "Real":
            unit += f" (display {DISPLAY[v.unit][0]})"
        cells = [f"<code>{escape(v.name)}</code>", str(v.vr), escape(v.type), escape(v.causality),
                 escape(v.variability), escape(unit), escape(_start(v)), escape(_range(v)), escape(v.description)]
        rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    if not rows:
        return "<p>(none)</p>\n"
    head = "".join(f"<th>{h}</th>" for h in ("name", "value reference", "type", "causality", "variability", "unit",
                                             "start", "range", "meaning"))
    return f"<table>\n<tr>{head}</tr>\n" + "\n".join(rows) + "\n</table>\n"


def _timing(spec, fmi_version: int) -> str:
    h = spec.experiment["stepSize"]
    if spec.model == "controller":
        delay = int(spec.sizes.get("CONTROLLER_DELAY", 0))
        what = ("<b>delay 1</b>: <code>doStep(t_k, T)</code> computes the outputs from the inputs at t_k and "
                "holds them until the next step (one period of computational delay); no output depends "
                "directly on an input, so a Jacobi and a Gauss-Seidel master give the same result."
                if delay else
                "<b>delay 0</b>: the outputs are evaluated from the current inputs, state and time when read: "
                "u1, u2 depend directly on the measured lam (and q1, q2, dq1; eq. 3.5), as the ModelStructure "
                "declares. A Gauss-Seidel master (read the plant, set the controller, read u, set the plant) "
                "gets no delay; a Jacobi master applies u one step late.")
        fixed = ("FMI 3: <code>fixedInternalStepSize</code> = the period." if fmi_version == 3 else
                 "FMI 2: <code>canHandleVariableCommunicationStepSize=\"false\"</code>.")
        return (f"<p>A sampled controller with the period <b>T = {h!r} s</b> ({1.0 / h:g} Hz). {what}</p>\n"
                f"<p>A <code>doStep</code> whose length is an integer multiple n of T runs n controller periods "
                f"inside the step (the plant's outputs held over them); any other length is refused with an "
                f"error status and a logged message naming the period. {fixed}</p>\n")
    out = (f"<p><b>Co-simulation</b>: <code>doStep(t, h)</code> advances the arm over [t, t + h] with the inputs "
           f"u1, u2, tau_d1, tau_d2 held (the torque events <code>torque_j.*</code> evaluated at every RK4 stage), by "
           f"fixed RK4 steps of <code>dt</code> from t on (an h that is not a multiple of dt: in ceil(h / dt) equal "
           f"steps); any step length is accepted (the experiment's is {h!r} s). The outputs are evaluated from the current inputs, state and "
           f"time when read: ddq1, ddq2, lam and F_tip depend directly on the inputs (the KKT solve), so a "
           f"Gauss-Seidel master that reads the controller's u first sees lam under the u it applies.</p>\n")
    if spec.me:
        states = ", ".join(f"<code>{escape(v.name)}</code>" for v in spec.states)
        what = "absolute joint angles and rates" + (
            "; the force sensor's first-order low-pass, d lam_sensor/dt = 2 pi sensor_bandwidth (lam - lam_sensor)"
            if len(spec.states) > len(L.PLANT_STATES) else "")
        out += (f"<p><b>Model exchange</b>: the importer's solver integrates the continuous states {states} "
                f"({what}) from the derivatives "
                f"{', '.join('<code>' + escape(v.name) + '</code>' for v in spec.vars if v.derivative)}. The model "
                f"has no event indicators; a change of the true parameters (a payload, <code>change_k.*</code>) "
                f"is a time event (the next one is announced by the event update). Inputs are taken as given "
                f"at each evaluation.</p>\n")
    return out


def _wiring(spec, fmi_version: int) -> str:
    """Which variables connect to the other FMU, and a loop in fmpy."""
    name = {v.ours: v.name for v in spec.vars}
    if spec.model == "controller":
        links = [(f"NFPlant.{x}", f"NFController.{name.get(x, x)}") for x in L.CONTROLLER_INPUTS.names]
        links += [(f"NFController.{name.get(u, u)}", f"NFPlant.{u}") for u in ("u1", "u2")]
    else:
        links = [(f"NFPlant.{name.get(x, x)}", f"NFController.{x}") for x in L.CONTROLLER_INPUTS.names]
        links += [(f"NFController.{u}", f"NFPlant.{name.get(u, u)}") for u in ("u1", "u2")]
    rows = "\n".join(f"<tr><td><code>{escape(a)}</code></td><td><code>{escape(b)}</code></td></tr>" for a, b in links)
    get, put = ("getReal", "setReal") if fmi_version == 2 else ("getFloat64", "setFloat64")
    cls = "FMU2Slave" if fmi_version == 2 else "FMU3Slave"
    init = ("s.instantiate(); s.setupExperiment(startTime=0.0); s.enterInitializationMode(); "
            "s.exitInitializationMode()" if fmi_version == 2 else
            "s.instantiate(); s.enterInitializationMode(startTime=0.0); s.exitInitializationMode()")
    code = f"""from fmpy import extract, read_model_description
from fmpy.fmi{fmi_version} import {cls}

def load(path):
    md = read_model_description(path)
    s = {cls}(guid=md.guid, unzipDirectory=extract(path),
             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=md.modelName)
    {init}
    return s, {{v.name: v.valueReference for v in md.modelVariables}}

c, vc = load("NFController.fmu")
p, vp = load("NFPlant.fmu")
y = {list(L.CONTROLLER_INPUTS.names)!r}
T = {spec.experiment['stepSize']!r}                        # the controller's period [s]
for k in range(int({spec.experiment['stopTime']!r} / T)):
    c.{put}([vc[n] for n in y], p.{get}([vp[n] for n in y]))      # measured q, dq, lam
    p.{put}([vp["u1"], vp["u2"]], c.{get}([vc["u1"], vc["u2"]]))  # u = (tau1 - tau2, tau2)
    c.doStep(k * T, T)
    p.doStep(k * T, T)"""
    return (f"<table>\n<tr><th>from</th><th>to</th></tr>\n{rows}\n</table>\n"
            f"<p>tau_d1, tau_d2 of the plant are disturbance torques (0 unless a disturbance is wired). "
            f"A minimal Gauss-Seidel loop with fmpy (the start values of every input already make the first "
            f"exchange consistent):</p>\n<pre>{escape(code)}</pre>\n")


def documentation_html(spec, fmi_version: int) -> str:
    """The text of documentation/index.html for the FMU of ``spec`` (FMI ``fmi_version``)."""
    kinds = " and ".join({"cs": "co-simulation", "me": "model exchange"}[k] for k in spec.kinds)
    cats = "".join(f"<li><code>{n}</code>: {escape(d)}</li>" for n, d in LOG_CATEGORIES)
    parts = [
        "<!DOCTYPE html>",
        f'<html lang="en"><head><meta charset="utf-8"><title>{escape(spec.identifier)}</title>'
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>{escape(spec.identifier)}</h1>",
        f"<p>{escape(spec.description)}.</p>",
        f"<p>FMI {fmi_version}.0, {kinds}; {escape(META['generationTool'])}; license {META['license']}; "
        f"instantiation token <code>{escape(spec.token)}</code>.</p>",
        "<h2>Conventions</h2>",
        "<ul>"
        "<li>SI units throughout (the description writes them as Modelica tools do: <code>N.m</code>, "
        "<code>kg.m2</code>, <code>rad/s2</code>); angles and angular rates are shown in degrees by tools that "
        "honour <code>displayUnit</code>, but every value exchanged is in rad and rad/s.</li>"
        "<li><b>Absolute joint angles</b>: q1 is the angle of link 1 and q2 the angle of link 2, both from the "
        "x axis (not the relative elbow angle: q_rel2 = q2 - q1).</li>"
        "<li><b>Generalised forces</b> in these absolute coordinates: u1 = tau1 - tau2, u2 = tau2, with tau1, "
        "tau2 the motor torques at the shoulder and the elbow (N.m).</li>"
        "<li><b>Contact force</b>: lam is the Lagrange multiplier of the circular constraint "
        "h(q) = x^2 + y^2 - R^2 = 0, in N/m; the tip presses on the surface with F = 2 R lam (N; the output "
        "F_tip of the plant).</li>"
        "<li>Codes (compensator, profiles, constraint, the elbow branch) are Integer parameters whose values "
        "are named in their description; a value out of range is refused at initialisation.</li>"
        "</ul>",
        "<h2>Exchange timing</h2>",
        _timing(spec, fmi_version),
        "<h2>Inputs</h2>", _table(spec, ("input",), fmi_version),
        "<h2>Outputs</h2>", _table(spec, ("output",), fmi_version),
        "<h2>Parameters</h2>", _table(spec, ("parameter", "calculatedParameter"), fmi_version),
        "<h2>Other variables</h2>", _table(spec, ("independent", "local"), fmi_version),
        "<h2>Wiring</h2>", _wiring(spec, fmi_version),
        "<h2>Log categories</h2>",
        f"<ul>{cats}</ul><p>A master enables them with <code>fmi{fmi_version}SetDebugLogging</code> "
        "(no categories: all of them).</p>",
        "</body></html>", ""]
    return "\n".join(parts)
