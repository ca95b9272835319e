"""modelDescription.xml (FMI 2.0 and 3.0; co-simulation, and model exchange for the plant) and
buildDescription.xml, from a :class:`ModelSpec`.

Units are written as Modelica tools expect them (``N.m``, ``kg.m2``, ``rad/s2``, ``N.m.s/rad``:
:func:`nfexp.fmu.units.modelica`) and defined in UnitDefinitions (SI base-unit exponents), angles and
angular rates with the display unit ``deg`` / ``deg/s``; every variable carries its layout
description, causality, variability and initial; the codes are Integers with their range; the
ModelStructure lists each output (and, with model exchange, each state derivative) with the knowns
it depends on directly, in ascending order (:data:`nfexp.fmu.interface.CONTROLLER_DEPENDS`,
:data:`~nfexp.fmu.interface.PLANT_DEPENDS`, :data:`~nfexp.fmu.interface.PLANT_STATE_DEPENDS`); the
log categories the C glue uses (:data:`LOG_CATEGORIES`) are declared; version, author, license and
generation tool are filled (:data:`META`).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from ..version import __version__
from .interface import PLANT_SENSOR_STATE_DEPENDS, PLANT_STATE_DEPENDS, ModelSpec
from .units import DISPLAY, exponents, modelica

#: the log categories of the FMI glue, fmu/instance.h (a master enables them with fmi2SetDebugLogging)
LOG_CATEGORIES = (("logAll", "information: instantiation, initialisation, termination"),
                  ("logStatusError", "every error status, with its reason (on by default)"))
#: the description's metadata (FMI 2 and 3 attributes of fmiModelDescription)
META = {"author": "the nfexp developers", "version": __version__, "license": "MIT",
        "copyright": "the nfexp developers (MIT license)", "generationTool": f"nfexp {__version__}"}

#: the C sources of each model (in fmu/), besides the FMI glue of its version
MODEL_SOURCES = {"controller": ["controller.c"], "plant": ["plant.c"]}
HEADERS = ["model.h", "model_base.h", "instance.h", "geometry.h", "arm.h"]
GENERATED = ["nfexp_layout.h", "config.h"]


def glue(fmi_version: int) -> str:
    return f"fmi{fmi_version}.c"


def source_files(spec: ModelSpec, fmi_version: int) -> list[str]:
    return [glue(fmi_version)] + MODEL_SOURCES[spec.model]


def _num(x: float) -> str:
    return repr(float(x))


def _units(spec: ModelSpec) -> ET.Element:
    ud = ET.Element("UnitDefinitions")
    for u in sorted({v.unit for v in spec.vars if v.unit and v.type == "Real"}, key=modelica):
        el = ET.SubElement(ud, "Unit", name=modelica(u))
        exps = exponents(u)
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in exps.items()})
        if u in DISPLAY:
            name, factor = DISPLAY[u]
            ET.SubElement(el, "DisplayUnit", name=name, factor=_num(factor))
    return ud


def _unit_attrs(v) -> dict:
    """unit (Modelica syntax) and displayUnit of a Real variable."""
    if v.type != "Real" or not v.unit:
        return {}
    out = {"unit": modelica(v.unit)}
    if v.unit in DISPLAY:
        out["displayUnit"] = DISPLAY[v.unit][0]
    return out


def _log_categories() -> ET.Element:
    lc = ET.Element("LogCategories")
    for name, desc in LOG_CATEGORIES:
        ET.SubElement(lc, "Category", name=name, description=desc)
    return lc


def _experiment(spec: ModelSpec) -> ET.Element:
    e = spec.experiment
    return ET.Element("DefaultExperiment", startTime=_num(e["startTime"]), stopTime=_num(e["stopTime"]),
                      stepSize=_num(e["stepSize"]))


def depends(spec: ModelSpec, v) -> list[str]:
    """The knowns ``v`` (an output or a state derivative) depends on directly: inputs, and with model
    exchange the continuous states."""
    deps = set(v.depends or ())
    if spec.me:
        ours = {x.ours: x.name for x in spec.vars}
        states = {x.ours for x in spec.states}
        table = PLANT_SENSOR_STATE_DEPENDS if "lam_sensor" in states else PLANT_STATE_DEPENDS
        deps |= {ours[d] for d in table[v.ours]}
    return sorted(deps)


def _deps(spec: ModelSpec, v, index_of) -> dict:
    """dependencies (ascending: the FMI 2 schema's order of the knowns) and their kinds."""
    deps = sorted(index_of(spec.by_name(d)) for d in depends(spec, v))
    return {"dependencies": " ".join(map(str, deps)), "dependenciesKind": " ".join(["dependent"] * len(deps))}


def _tostring(root: ET.Element) -> str:
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def model_description(spec: ModelSpec, fmi_version: int) -> str:
    """The modelDescription.xml text of the FMU (FMI 2.0 or 3.0 co-simulation)."""
    if fmi_version == 2:
        return _md2(spec)
    if fmi_version == 3:
        return _md3(spec)
    raise ValueError(f"FMI version {fmi_version}: use 2 or 3")


def _var_attrs(v) -> dict:
    """The attributes a variable has in both FMI 2 and FMI 3: name, reference, description,
    causality, variability and (but for inputs) initial."""
    attrs = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        attrs["description"] = v.description
    attrs["causality"] = v.causality
    attrs["variability"] = v.variability
    if v.initial and v.causality != "input":
        attrs["initial"] = v.initial
    return attrs


def _variable_step(spec: ModelSpec) -> str:
    """The controller is a sampled controller with a fixed period (DefaultExperiment stepSize; FMI 3:
    also fixedInternalStepSize): a doStep of n periods runs n of them, any other length is refused.
    The plant integrates any step (RK4 steps of its parameter dt, or ceil(h / dt) equal ones)."""
    return "false" if spec.model == "controller" else "true"


def _md2(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=spec.identifier, guid=spec.token,
                      description=spec.description, **META,
                      variableNamingConvention="structured", numberOfEventIndicators="0")
    if spec.me:
        me = ET.SubElement(root, "ModelExchange", modelIdentifier=spec.identifier,
                           completedIntegratorStepNotNeeded="false", canBeInstantiatedOnlyOncePerProcess="false",
                           canNotUseMemoryManagementFunctions="true", canGetAndSetFMUstate="true",
                           canSerializeFMUstate="true", providesDirectionalDerivative="false")
        sf = ET.SubElement(me, "SourceFiles")
        for f in source_files(spec, 2):
            ET.SubElement(sf, "File", name=f)
    if "cs" not in spec.kinds:
        return _md2_rest(spec, root)
    cs = ET.SubElement(root, "CoSimulation", modelIdentifier=spec.identifier,
                       canHandleVariableCommunicationStepSize=_variable_step(spec), canInterpolateInputs="false",
                       canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="true",
                       canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                       providesDirectionalDerivative="false")
    sf = ET.SubElement(cs, "SourceFiles")
    for f in source_files(spec, 2):
        ET.SubElement(sf, "File", name=f)
    return _md2_rest(spec, root)


def _md2_rest(spec: ModelSpec, root: ET.Element) -> str:
    root.append(_units(spec))
    root.append(_log_categories())
    root.append(_experiment(spec))
    mv = ET.SubElement(root, "ModelVariables")
    # FMI 2 makes the independent variable optional; FMI Library (libcosim) rejects one without
    # a start value, so time (value reference 0) is not listed
    listed = [v for v in spec.vars if v.causality != "independent"]
    position = {v.vr: i + 1 for i, v in enumerate(listed)}
    for v in listed:
        attrs = _var_attrs(v)
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ta = _unit_attrs(v)
        if v.derivative:
            ta["derivative"] = str(position[spec.by_name(v.derivative).vr])
        if v.range is not None:
            ta["min"], ta["max"] = (_num(v.range[0]), _num(v.range[1])) if v.type == "Real" else \
                (str(int(v.range[0])), str(int(v.range[1])))
        if v.start is not None:
            ta["start"] = _num(v.start) if v.type == "Real" else str(int(v.start))
        ET.SubElement(sv, v.type, ta)
    ms = ET.SubElement(root, "ModelStructure")
    index_of = lambda var: position[var.vr]  # noqa: E731 - 1-based position in ModelVariables
    outs = ET.SubElement(ms, "Outputs")
    for v in spec.of("output"):
        ET.SubElement(outs, "Unknown", {"index": str(index_of(v)), **_deps(spec, v, index_of)})
    ders = [v for v in listed if v.derivative]
    if ders:
        dl = ET.SubElement(ms, "Derivatives")
        for v in ders:
            ET.SubElement(dl, "Unknown", {"index": str(index_of(v)), **_deps(spec, v, index_of)})
    ini = ET.SubElement(ms, "InitialUnknowns")
    for v in listed:
        if v.causality in ("output", "calculatedParameter") or v.derivative:
            ET.SubElement(ini, "Unknown", index=str(index_of(v)))
    return _tostring(root)


def _md3(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=spec.identifier,
                      instantiationToken=spec.token, description=spec.description, **META,
                      variableNamingConvention="structured")
    if spec.me:
        ET.SubElement(root, "ModelExchange", modelIdentifier=spec.identifier, canGetAndSetFMUState="true",
                      canSerializeFMUState="true", providesDirectionalDerivatives="false",
                      providesAdjointDerivatives="false", providesEvaluateDiscreteStates="false",
                      needsCompletedIntegratorStep="true")
    if "cs" in spec.kinds:
        fixed = {"fixedInternalStepSize": _num(spec.experiment["stepSize"])} if spec.model == "controller" else {}
        ET.SubElement(root, "CoSimulation", modelIdentifier=spec.identifier,
                      canHandleVariableCommunicationStepSize=_variable_step(spec), **fixed,
                      canGetAndSetFMUState="true", canSerializeFMUState="true", providesDirectionalDerivatives="false",
                      providesAdjointDerivatives="false", providesIntermediateUpdate="false",
                      hasEventMode="false", canReturnEarlyAfterIntermediateUpdate="false",
                      providesEvaluateDiscreteStates="false")
    root.append(_units(spec))
    root.append(_log_categories())
    root.append(_experiment(spec))
    mv = ET.SubElement(root, "ModelVariables")
    for v in spec.vars:
        attrs = _var_attrs(v)
        if v.start is not None:
            attrs["start"] = _num(v.start) if v.type == "Real" else str(int(v.start))
        attrs.update(_unit_attrs(v))
        if v.derivative:
            attrs["derivative"] = str(spec.by_name(v.derivative).vr)
        if v.range is not None:
            attrs["min"], attrs["max"] = (_num(v.range[0]), _num(v.range[1])) if v.type == "Real" else \
                (str(int(v.range[0])), str(int(v.range[1])))
        ET.SubElement(mv, "Float64" if v.type == "Real" else "Int32", attrs)
    ms = ET.SubElement(root, "ModelStructure")
    index_of = lambda var: var.vr  # noqa: E731 - FMI 3 lists value references
    for v in spec.of("output"):
        ET.SubElement(ms, "Output", {"valueReference": str(v.vr), **_deps(spec, v, index_of)})
    for v in spec.vars:
        if v.derivative:
            ET.SubElement(ms, "ContinuousStateDerivative", {"valueReference": str(v.vr), **_deps(spec, v, index_of)})
    for v in spec.vars:
        if v.causality in ("output", "calculatedParameter") or v.derivative:
            ET.SubElement(ms, "InitialUnknown", valueReference=str(v.vr))
    return _tostring(root)


def build_description(spec: ModelSpec) -> str:
    """sources/buildDescription.xml of an FMI 3 FMU (what ``fmpy compile`` reads)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=spec.identifier)
    sfs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for f in source_files(spec, 3):
        ET.SubElement(sfs, "SourceFile", name=f)
    ET.SubElement(sfs, "IncludeDirectory", name=".")
    return _tostring(root)
