"""Compiling an FMU: the C sources of ``fmu/`` and the generated headers, against fmpy's FMI headers.

``build_fmu(spec, fmi_version, out, build_dir)`` writes the FMU's folder tree in ``build_dir``
(modelDescription.xml, sources/ with the C files, the generated headers and, for FMI 3,
buildDescription.xml; binaries/<platform>/<id>.so), compiles it with the system C compiler
(``-O2 -ffp-contract=off``, no fast-math: the results must agree with the numba kernels to
round-off) and zips it to ``out``.  No C compiler -> :class:`FmuBuildError` naming what to install.
"""
from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import zipfile
from pathlib import Path

from .cgen import config_header, layout_header
from .describe import HEADERS, MODEL_SOURCES, build_description, glue, model_description
from .spec import ModelSpec

CFLAGS = ["-shared", "-fPIC", "-O2", "-ffp-contract=off", "-fno-fast-math", "-std=gnu99", "-Wall"]


class FmuBuildError(Exception):
    """An FMU cannot be built here (no compiler, no FMI headers, a compile error)."""


def sources_dir() -> Path:
    """The repository's ``fmu/`` folder (the C sources), beside the nfexp package.

    An editable install (the README's) finds it there; another install can point
    ``NFEXP_FMU_SOURCES`` at a copy of the folder.
    """
    env = os.environ.get("NFEXP_FMU_SOURCES")
    p = Path(env) if env else Path(__file__).resolve().parents[2] / "fmu"
    if not (p / "model.h").is_file():
        raise FmuBuildError(f"the FMU C sources are not at {p} (set NFEXP_FMU_SOURCES to the repository's fmu/ folder)")
    return p


def fmi_headers() -> Path:
    """fmpy's bundled FMI 2/3 headers (fmpy/c-code)."""
    try:
        import fmpy
    except ImportError as ex:  # pragma: no cover - fmpy is a dependency
        raise FmuBuildError("fmpy is not installed: pip install fmpy") from ex
    p = Path(fmpy.__file__).parent / "c-code"
    if not (p / "fmi2Functions.h").is_file():
        raise FmuBuildError(f"fmpy has no FMI headers at {p}")
    return p


def compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on PATH."""
    for cand in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(cand)
        if path:
            return path
    raise FmuBuildError("no C compiler found: install gcc (Debian/Ubuntu: apt-get install gcc) or set CC")


def platform_dir(fmi_version: int) -> str:
    """binaries/<this> of an FMU: linux64 (FMI 2) or x86_64-linux (FMI 3) here."""
    import fmpy

    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def shared_suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def write_sources(spec: ModelSpec, fmi_version: int, dest: Path) -> list[str]:
    """Copy the model's C sources and write the generated headers into ``dest``; returns the .c files."""
    src = sources_dir()
    dest.mkdir(parents=True, exist_ok=True)
    cfiles = [glue(fmi_version)] + MODEL_SOURCES[spec.model]
    for name in HEADERS + cfiles:
        shutil.copyfile(src / name, dest / name)
    (dest / "nfexp_layout.h").write_text(layout_header())
    (dest / "config.h").write_text(config_header(spec))
    if fmi_version == 3:
        (dest / "buildDescription.xml").write_text(build_description(spec))
    return cfiles


def compile_library(sources: Path, cfiles: list[str], out: Path) -> None:
    """cc -shared ... -o out <cfiles> -lm, against fmpy's FMI headers."""
    cc = compiler()
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, f"-I{fmi_headers()}", f"-I{sources}", "-o", str(out),
           *[str(sources / f) for f in cfiles], "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except OSError as ex:
        raise FmuBuildError(f"cannot run the C compiler {cc}: {ex}") from ex
    if res.returncode != 0:
        raise FmuBuildError(f"compiling {out.name} failed:\n{res.stderr.strip()}")


def build_fmu(spec: ModelSpec, fmi_version: int, out: Path, build_dir: Path) -> Path:
    """Write, compile and zip the FMU ``out`` (its unzipped tree stays in ``build_dir``)."""
    out, build_dir = Path(out), Path(build_dir)
    if build_dir.exists():
        shutil.rmtree(build_dir)
    build_dir.mkdir(parents=True)
    (build_dir / "modelDescription.xml").write_text(model_description(spec, fmi_version))
    cfiles = write_sources(spec, fmi_version, build_dir / "sources")
    lib = build_dir / "binaries" / platform_dir(fmi_version) / (spec.identifier + shared_suffix())
    compile_library(build_dir / "sources", cfiles, lib)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(build_dir.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(build_dir).as_posix())
    tmp.replace(out)
    return out


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
