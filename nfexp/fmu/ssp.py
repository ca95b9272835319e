"""``nfexp fmu export system``: the loop as an SSP 1.0 archive.

``loop.ssp`` holds SystemStructure.ssd and resources/NFController.fmu, resources/NFPlant.fmu:
both components with their connectors (inputs, outputs, parameters, with units), every
connection (the loop's declared connections, :mod:`nfexp.wiring`: each controller input from a plant
output, u1 and u2 back) and
the experiment's parameter values as parameter bindings, so a tool that reads SSP gets the whole
closed loop in one file.  Every unit a connector names is defined in ``ssd:Units`` (SI base-unit
exponents; the same Modelica unit strings as the FMUs' descriptions).
"""
from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from ..runs.files import check_output
from ..wiring import model_pairs
from .compile import write_zip
from .export import export_fmu
from .interface import ModelSpec
from .units import exponents, modelica

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def connections(cspec: ModelSpec, pspec: ModelSpec) -> list[tuple[str, str, str, str]]:
    """(start element, connector, end element, connector): the declared connections between the two
    models (:func:`nfexp.wiring.model_pairs`), each checked against the components' connectors."""
    kinds = {"controller": {v.name: v.causality for v in cspec.vars}, "plant": {v.name: v.causality for v in pspec.vars}}
    out = model_pairs()
    for src, a, sink, b in out:
        if kinds[src].get(a) != "output" or kinds[sink].get(b) != "input":
            raise ValueError(f"the components do not have the declared connection {src}.{a} -> {sink}.{b}")
    return out


def _component(system, name: str, spec: ModelSpec, source: str, set_name: str):
    comp = ET.SubElement(system, _q("ssd", "Component"), name=name, type="application/x-fmu-sharedlibrary",
                         source=source)
    cons = ET.SubElement(comp, _q("ssd", "Connectors"))
    for v in spec.vars:
        if v.causality not in ("input", "output", "parameter"):
            continue
        c = ET.SubElement(cons, _q("ssd", "Connector"), name=v.name, kind=v.causality)
        attrs = {"unit": modelica(v.unit)} if (v.unit and v.type == "Real") else {}
        ET.SubElement(c, _q("ssc", "Real" if v.type == "Real" else "Integer"), attrs)
    pb = ET.SubElement(ET.SubElement(comp, _q("ssd", "ParameterBindings")), _q("ssd", "ParameterBinding"))
    pv = ET.SubElement(pb, _q("ssd", "ParameterValues"))
    ps = ET.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=set_name)
    params = ET.SubElement(ps, _q("ssv", "Parameters"))
    for v in spec.vars:
        if v.causality == "parameter":
            p = ET.SubElement(params, _q("ssv", "Parameter"), name=v.name)
            if v.type == "Real":
                ET.SubElement(p, _q("ssv", "Real"), value=repr(float(v.start)))
            else:
                ET.SubElement(p, _q("ssv", "Integer"), value=str(int(v.start)))
    return comp


def system_structure(name: str, cspec: ModelSpec, pspec: ModelSpec) -> str:
    """SystemStructure.ssd of the loop."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    system = ET.SubElement(root, _q("ssd", "System"), name=name,
                           description="nfexp closed loop: controller and constrained arm")
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    _component(elements, "controller", cspec, f"resources/{cspec.identifier}.fmu", name)
    _component(elements, "plant", pspec, f"resources/{pspec.identifier}.fmu", name)
    conns = ET.SubElement(system, _q("ssd", "Connections"))
    for a, ac, b, bc in connections(cspec, pspec):
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=a, startConnector=ac, endElement=b,
                      endConnector=bc)
    used = sorted({v.unit for spec in (cspec, pspec) for v in spec.vars
                   if v.causality in ("input", "output", "parameter") and v.unit and v.type == "Real"}, key=modelica)
    if used:
        units = ET.SubElement(root, _q("ssd", "Units"))
        for u in used:
            el = ET.SubElement(units, _q("ssc", "Unit"), name=modelica(u))
            ET.SubElement(el, _q("ssc", "BaseUnit"), {k: str(e) for k, e in exponents(u).items()})
    e = cspec.experiment
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(e["startTime"]), stopTime=repr(e["stopTime"]))
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def export_system(exp, out, fmi_version: int = 2) -> Path:
    """Build both FMUs and write the SSP archive ``out``."""
    out = Path(out)
    check_output(out)
    with tempfile.TemporaryDirectory(prefix="nfexp-ssp-") as tmp:
        c = export_fmu(exp, "controller", Path(tmp) / "NFController.fmu", fmi_version)
        p = export_fmu(exp, "plant", Path(tmp) / "NFPlant.fmu", fmi_version)
        ssd = system_structure(exp.name, c.spec, p.spec)
        out.parent.mkdir(parents=True, exist_ok=True)
        part = out.with_name(out.name + ".part")
        try:
            write_zip(part, [("SystemStructure.ssd", ssd.encode()),
                             (f"resources/{c.spec.identifier}.fmu", c.path.read_bytes()),
                             (f"resources/{p.spec.identifier}.fmu", p.path.read_bytes())])
            check_output(out)
            part.replace(out)
        except BaseException:
            part.unlink(missing_ok=True)
            raise
    return out
