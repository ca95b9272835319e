"""modelDescription.xml (FMI 2.0 and 3.0 co-simulation) and buildDescription.xml, from a :class:`ModelSpec`.

Units go to UnitDefinitions (SI base-unit exponents of the layout's unit strings), every variable
carries its layout description, causality, variability and initial, and the ModelStructure lists
each output with the inputs it depends on directly (:data:`nfexp.fmu.interface.CONTROLLER_DEPENDS`).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from ..version import __version__
from .interface import ModelSpec
from .units import exponents

#: the C sources of each model (in fmu/), besides the FMI glue of its version
MODEL_SOURCES = {"controller": ["controller.c"], "plant": ["plant.c"]}
HEADERS = ["model.h", "geometry.h", "arm.h"]
GENERATED = ["nfexp_layout.h", "config.h"]


def glue(fmi_version: int) -> str:
    return f"fmi{fmi_version}.c"


def source_files(spec: ModelSpec, fmi_version: int) -> list[str]:
    return [glue(fmi_version)] + MODEL_SOURCES[spec.model]


def _num(x: float) -> str:
    return repr(float(x))


def _units(spec: ModelSpec) -> ET.Element:
    ud = ET.Element("UnitDefinitions")
    for u in sorted({v.unit for v in spec.vars if v.unit}):
        el = ET.SubElement(ud, "Unit", name=u)
        exps = exponents(u)
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in exps.items()})
    return ud


def _experiment(spec: ModelSpec) -> ET.Element:
    e = spec.experiment
    return ET.Element("DefaultExperiment", startTime=_num(e["startTime"]), stopTime=_num(e["stopTime"]),
                      stepSize=_num(e["stepSize"]))


def _deps(spec: ModelSpec, v, index_of) -> dict:
    deps = [index_of(spec.by_name(d)) for d in v.depends]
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
    The plant integrates any step (its RK4 substeps divide it)."""
    return "false" if spec.model == "controller" else "true"


def _md2(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=spec.identifier, guid=spec.token,
                      description=spec.description, generationTool=f"nfexp {__version__}",
                      variableNamingConvention="structured", numberOfEventIndicators="0")
    cs = ET.SubElement(root, "CoSimulation", modelIdentifier=spec.identifier,
                       canHandleVariableCommunicationStepSize=_variable_step(spec), canInterpolateInputs="false",
                       canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="true",
                       canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                       providesDirectionalDerivative="false")
    sf = ET.SubElement(cs, "SourceFiles")
    for f in source_files(spec, 2):
        ET.SubElement(sf, "File", name=f)
    root.append(_units(spec))
    root.append(_experiment(spec))
    mv = ET.SubElement(root, "ModelVariables")
    # FMI 2 makes the independent variable optional; FMI Library (libcosim) rejects one without
    # a start value, so time (value reference 0) is not listed
    listed = [v for v in spec.vars if v.causality != "independent"]
    position = {v.vr: i + 1 for i, v in enumerate(listed)}
    for v in listed:
        attrs = _var_attrs(v)
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ta = {}
        if v.type == "Real" and v.unit:
            ta["unit"] = v.unit
        if v.range is not None:
            ta["min"], ta["max"] = _num(v.range[0]), _num(v.range[1])
        if v.start is not None:
            ta["start"] = _num(v.start) if v.type == "Real" else str(int(v.start))
        ET.SubElement(sv, v.type, ta)
    ms = ET.SubElement(root, "ModelStructure")
    index_of = lambda var: position[var.vr]  # noqa: E731 - 1-based position in ModelVariables
    outs = ET.SubElement(ms, "Outputs")
    for v in spec.of("output"):
        ET.SubElement(outs, "Unknown", {"index": str(index_of(v)), **_deps(spec, v, index_of)})
    ini = ET.SubElement(ms, "InitialUnknowns")
    for v in listed:
        if v.causality in ("output", "calculatedParameter"):
            ET.SubElement(ini, "Unknown", index=str(index_of(v)))
    return _tostring(root)


def _md3(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=spec.identifier,
                      instantiationToken=spec.token, description=spec.description,
                      generationTool=f"nfexp {__version__}", variableNamingConvention="structured")
    fixed = {"fixedInternalStepSize": _num(spec.experiment["stepSize"])} if spec.model == "controller" else {}
    ET.SubElement(root, "CoSimulation", modelIdentifier=spec.identifier,
                  canHandleVariableCommunicationStepSize=_variable_step(spec), **fixed, canGetAndSetFMUState="true",
                  canSerializeFMUState="true", providesDirectionalDerivatives="false",
                  providesAdjointDerivatives="false", providesIntermediateUpdate="false",
                  hasEventMode="false", canReturnEarlyAfterIntermediateUpdate="false",
                  providesEvaluateDiscreteStates="false")
    root.append(_units(spec))
    root.append(_experiment(spec))
    mv = ET.SubElement(root, "ModelVariables")
    for v in spec.vars:
        attrs = _var_attrs(v)
        if v.start is not None:
            attrs["start"] = _num(v.start) if v.type == "Real" else str(int(v.start))
        if v.type == "Real" and v.unit:
            attrs["unit"] = v.unit
        if v.range is not None:
            attrs["min"], attrs["max"] = _num(v.range[0]), _num(v.range[1])
        ET.SubElement(mv, "Float64" if v.type == "Real" else "Int32", attrs)
    ms = ET.SubElement(root, "ModelStructure")
    index_of = lambda var: var.vr  # noqa: E731 - FMI 3 lists value references
    for v in spec.of("output"):
        ET.SubElement(ms, "Output", {"valueReference": str(v.vr), **_deps(spec, v, index_of)})
    for v in spec.vars:
        if v.causality in ("output", "calculatedParameter"):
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
