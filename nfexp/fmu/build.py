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

from ..runs.files import check_output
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


#: the file that marks a build folder as nfexp's own (only such a folder is ever emptied)
MARKER = ".nfexp-fmu-build"


def build_dir_problem(build_dir: Path, out: Path | None = None) -> str | None:
    """Why ``build_dir`` cannot hold an FMU's tree, or None.  A folder that exists must be empty or
    carry :data:`MARKER` (nfexp made it: its contents are replaced); any other folder is the user's
    and is never emptied.  ``out`` must not lie inside it (it would be zipped into the FMU and
    deleted by the next build)."""
    bd = Path(build_dir)
    if str(build_dir) == "":
        return "an empty path (give a folder)"
    if bd.is_symlink():
        return "a symbolic link (give a real folder)"
    if bd.exists():
        if not bd.is_dir():
            return "exists and is not a folder"
        try:
            entries = [e.name for e in os.scandir(bd)]
        except OSError as ex:
            return f"cannot be read ({ex.strerror or ex})"
        if entries and MARKER not in entries:
            return (f"a folder that nfexp did not make and is not empty ({len(entries)} entries); "
                    f"give a new or empty folder (nothing in it was touched)")
    if out is not None:
        o, b = Path(os.path.abspath(out)), Path(os.path.abspath(bd))
        if o == b or b in o.parents:
            return f"holds the output {out} (give -o outside the build folder)"
    return None


def _fresh_build_dir(build_dir: Path, out: Path, where: str) -> None:
    why = build_dir_problem(build_dir, out)
    if why:
        raise FmuBuildError(f"{where}: {why}")
    if build_dir.exists():
        for e in os.scandir(build_dir):           # ours (the marker): empty it
            if e.is_dir(follow_symlinks=False):
                shutil.rmtree(e.path)
            else:
                os.unlink(e.path)
    build_dir.mkdir(parents=True, exist_ok=True)
    (build_dir / MARKER).write_text("made by nfexp fmu export; emptied by the next build into this folder\n")


def build_fmu(spec: ModelSpec, fmi_version: int, out: Path, build_dir: Path, where: str | None = None) -> Path:
    """Write, compile and zip the FMU ``out`` (its unzipped tree stays in ``build_dir``).

    ``build_dir`` is created, or must be empty or a folder an earlier build made (see
    :func:`build_dir_problem`); ``out`` must be absent or a regular file (a device is never replaced).
    Problems with the build folder raise :class:`FmuBuildError` naming ``where`` (default
    ``--build-dir <build_dir>``), problems with ``out`` an ``OSError``.
    """
    out, build_dir = Path(out), Path(build_dir)
    where = where or f"--build-dir {build_dir}"
    check_output(out)
    try:
        _fresh_build_dir(build_dir, out, where)
        (build_dir / "modelDescription.xml").write_text(model_description(spec, fmi_version))
        cfiles = write_sources(spec, fmi_version, build_dir / "sources")
    except OSError as ex:
        raise FmuBuildError(f"{where}: cannot write ({ex.strerror or ex})") from ex
    lib = build_dir / "binaries" / platform_dir(fmi_version) / (spec.identifier + shared_suffix())
    compile_library(build_dir / "sources", cfiles, lib)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not lib.is_file() or lib.stat().st_size == 0:
        raise FmuBuildError(f"the C compiler {compiler()} wrote no shared library {lib.name} (is CC a compiler?)")
    tmp = out.with_name(out.name + ".part")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(build_dir.rglob("*")):
                if p.is_file() and p.name != MARKER:
                    zf.write(p, p.relative_to(build_dir).as_posix())
        check_output(out)
        tmp.replace(out)
    except BaseException:
        _unlink(tmp)
        raise
    return out


def _unlink(p: Path) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
