"""``nfexp fmu export``: a resolved experiment's controller or plant as an FMU, or the loop as SSP."""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..prepare import pack, resolve
from .compile import build_fmu, sha256
from .interface import KINDS, ModelSpec, controller_spec, plant_spec

MODELS = ("controller", "plant")
#: ``--kind``: the FMI interfaces of an export (the plant: co-simulation and model exchange in one
#: archive by default; the controller, a sampled controller, is co-simulation only)
KIND_CHOICES = {"cs": ("cs",), "me": ("me",), "both": KINDS}


def default_kind(model: str) -> str:
    """The plant: both (with a force-sensor model, constraint.sensor_bandwidth > 0, the model-exchange
    plant has the sensor's low-pass as a fifth state); the controller: cs."""
    return "both" if model == "plant" else "cs"


def kind_problem(model: str, kind: str) -> str | None:
    """Why ``--kind`` cannot be used for ``model``, or None."""
    if kind not in KIND_CHOICES:
        return f"use one of {', '.join(KIND_CHOICES)}"
    if model == "controller" and kind != "cs":
        return ("the controller is a sampled controller with its own period: co-simulation only "
                "(use --kind cs, or export the plant for model exchange)")
    return None


@dataclass
class Exported:
    path: Path
    spec: ModelSpec
    fmi_version: int
    sha256: str


def model_spec(exp, model: str, rename: dict | None = None, kind: str | None = None) -> ModelSpec:
    """The interface of ``model`` (controller | plant) for an experiment (resolved here); ``kind``:
    cs, me or both (:data:`KIND_CHOICES`; default :func:`default_kind`)."""
    kind = kind or default_kind(model)
    why = kind_problem(model, kind)
    if why:
        raise ValueError(f"--kind {kind}: {why}")
    res = resolve(exp)
    pk = pack(res)
    if model == "controller":
        return controller_spec(res, pk, rename)
    if model == "plant":
        return plant_spec(res, pk, rename, kinds=KIND_CHOICES[kind])
    raise ValueError(f"model {model!r}: use one of {', '.join(MODELS)}")


def export_fmu(exp, model: str, out, fmi_version: int = 2, rename: dict | None = None,
               build_dir=None, platforms: tuple[str, ...] | None = None, kind: str | None = None) -> Exported:
    """Build ``out`` (.fmu) for ``model`` of the experiment; the unzipped tree goes to ``build_dir``
    (default: a temporary folder, removed afterwards).  ``platforms``: the binaries it carries
    (default every one of :data:`nfexp.fmu.compile.PLATFORMS`; ``("host",)``: this machine's only);
    ``kind``: cs, me or both (the plant's default: both in one archive)."""
    spec = model_spec(exp, model, rename, kind)
    out = Path(out)
    if build_dir is not None:
        build_fmu(spec, fmi_version, out, Path(build_dir), platforms)
    else:
        with tempfile.TemporaryDirectory(prefix="nfexp-fmu-") as tmp:
            build_fmu(spec, fmi_version, out, Path(tmp) / spec.identifier, platforms,
                      where=f"the temporary folder {tmp}")
    return Exported(out, spec, fmi_version, sha256(out))
