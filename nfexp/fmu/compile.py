"""Compiling an FMU: the C sources of ``fmu/`` and the generated headers, against fmpy's FMI headers.

``build_fmu(spec, fmi_version, out, build_dir)`` writes the FMU's folder tree in ``build_dir``
(modelDescription.xml, documentation/index.html, sources/ with the C files, the generated headers and, for FMI 3,
buildDescription.xml; binaries/<platform>/<id>.<so|dll|dylib>), compiles one binary per platform
of :data:`PLATFORMS` (linux64, win64, darwin64, aarch64-darwin; FMI 3: x86_64-linux, ...) and
zips it to ``out``.  The host's binary is built by the system C compiler ($CC, cc, gcc, clang), the
others - and the host's too when the machine has no C compiler - by zig's clang (the ``ziglang``
package, a dependency: ``zig cc -target x86_64-windows-gnu``).  The flags (:data:`CFLAGS`:
``-O2 -ffp-contract=off``, no fast-math, C99) make the results agree with the numba kernels to
round-off.  No compiler at all -> :class:`FmuBuildError` naming what to install.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..runs.files import check_output
from . import buildcache
from .cgen import config_header, layout_header
from .describe import HEADERS, MODEL_SOURCES, build_description, glue, model_description
from .htmldoc import documentation_html
from .interface import ModelSpec

#: compile flags of every binary (``-ffp-contract=off``, no fast-math: the results must agree with
#: the numba kernels to round-off); only the fmi2* / fmi3* functions are exported (model.h)
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c99", "-Wall", "-Wextra", "-pedantic",
          "-fvisibility=hidden"]
#: what the sources must also compile cleanly with (a test does)
STRICT = ["-Werror"]


@dataclass(frozen=True)
class Platform:
    """One binary of an FMU: its folder under binaries/ (FMI 2, FMI 3), zig's target, the suffix."""

    name: str
    fmi2: str
    fmi3: str
    zig: str
    suffix: str

    def folder(self, fmi_version: int) -> str:
        return self.fmi2 if fmi_version == 2 else self.fmi3


#: every platform an exported FMU carries (FMI 2.0.4 names linux64, win64, darwin64; aarch64-darwin
#: for Apple silicon has no FMI 2 name, so it takes the FMI 3 one)
PLATFORMS = {p.name: p for p in (
    Platform("x86_64-linux", "linux64", "x86_64-linux", "x86_64-linux-gnu", ".so"),
    Platform("x86_64-windows", "win64", "x86_64-windows", "x86_64-windows-gnu", ".dll"),
    Platform("x86_64-darwin", "darwin64", "x86_64-darwin", "x86_64-macos", ".dylib"),
    Platform("aarch64-darwin", "aarch64-darwin", "aarch64-darwin", "aarch64-macos", ".dylib"),
)}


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


def zig() -> Path | None:
    """The zig executable of the ``ziglang`` package (a dependency), or None when it is not installed."""
    spec = importlib.util.find_spec("ziglang")
    if spec is None or not spec.origin:
        return None
    exe = Path(spec.origin).parent / ("zig.exe" if os.name == "nt" else "zig")
    return exe if exe.is_file() else None


def _system_cc() -> str | None:
    for cand in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(cand)
        if path:
            return path
    return None


def compiler() -> str:
    """The host C compiler: $CC, else cc, gcc or clang on PATH, else zig's (``ziglang``)."""
    cc = _system_cc()
    if cc:
        return cc
    z = zig()
    if z is not None:
        return f"{z} cc"
    raise FmuBuildError("no C compiler found: install gcc (Debian/Ubuntu: apt-get install gcc) or the ziglang "
                        "package (pip install ziglang), or set CC")


def host_platform() -> Platform:
    """The platform this machine runs (the binary a master here loads)."""
    import fmpy

    for p in PLATFORMS.values():
        if p.fmi3 == fmpy.platform_tuple:
            return p
    suffix = {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")
    return Platform(fmpy.platform_tuple, fmpy.platform, fmpy.platform_tuple, "native", suffix)


def compile_command(plat: Platform) -> list[str]:
    """The compiler command for ``plat``: the host's system compiler (else zig); zig for the others."""
    host = host_platform()
    if plat.name == host.name:
        cc = _system_cc()
        if cc:
            return [cc]
    z = zig()
    if z is None:
        if plat.name == host.name:
            compiler()   # raises, naming what to install
        raise FmuBuildError(f"the {plat.name} binary needs the zig cross compiler: pip install ziglang")
    # -g0 -s: no debug information or PDB (zig's default has them, with the build folder's paths
    # and a fresh GUID), so that an export is byte-reproducible
    return [str(z), "cc", "-g0", "-s"] + ([] if plat.zig == "native" else ["-target", plat.zig])


def platform_dir(fmi_version: int) -> str:
    """binaries/<this> of an FMU for this machine: linux64 (FMI 2) or x86_64-linux (FMI 3) here."""
    return host_platform().folder(fmi_version)


def shared_suffix() -> str:
    return host_platform().suffix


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


def library_command(sources: Path, cfiles: list[str], out: Path, plat: Platform | None = None,
                    extra: tuple[str, ...] = ()) -> list[str]:
    """cc -shared <CFLAGS> ... -o out <cfiles> -lm for ``plat`` (default: this machine), against fmpy's FMI headers
    (a system include: warnings of the standard's headers are not ours)."""
    plat = plat or host_platform()
    pic = [] if plat.suffix == ".dll" else ["-fPIC"]
    if plat.suffix == ".dylib":   # the install name, else the output path (a temporary folder)
        pic.append(f"-Wl,-install_name,@rpath/{Path(out).name}")
    return [*compile_command(plat), "-shared", *pic, *CFLAGS, *extra, "-isystem", str(fmi_headers()), f"-I{sources}",
            "-o", str(out), *[str(Path(sources) / f) for f in cfiles], "-lm"]


def _finish(proc: subprocess.Popen, cmd: list[str], out: Path) -> None:
    try:
        _, err = proc.communicate(timeout=900)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise FmuBuildError(f"compiling {out.name} timed out: {' '.join(cmd[:4])}")
    if proc.returncode != 0:
        raise FmuBuildError(f"compiling {out.name} ({' '.join(cmd[:4])}) failed:\n{err.strip()}")


def compile_libraries(jobs: list[tuple[Path, list[str], Path, Platform | None, tuple[str, ...]]]) -> None:
    """Compile several libraries at once (sources, cfiles, out, platform, extra flags); a library
    whose sources, compiler and flags were compiled before is copied from :mod:`.buildcache`."""
    procs, built = [], []
    cached = buildcache.cache_dir() is not None
    try:
        for sources, cfiles, out, plat, extra in jobs:
            out.parent.mkdir(parents=True, exist_ok=True)
            cmd = library_command(sources, cfiles, out, plat, extra)
            k = buildcache.key(cmd, sources, out, fmi_headers()) if cached else None
            if k is not None and buildcache.fetch(k, out):
                continue
            try:
                procs.append((subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
                              cmd, out))
            except OSError as ex:
                raise FmuBuildError(f"cannot run the C compiler {cmd[0]}: {ex}") from ex
            built.append((k, out))
        while procs:
            _finish(*procs.pop(0))
    finally:
        for proc, _, _ in procs:
            proc.kill()
            proc.communicate()
    for _, _, out, _, _ in jobs:   # zig leaves a .pdb and an import .lib beside a Windows DLL
        if out.suffix == ".dll":
            for junk in list(out.parent.glob("*.pdb")) + list(out.parent.glob("*.lib")):
                junk.unlink()
    for k, out in built:
        if k is not None and out.is_file() and out.stat().st_size > 0:
            buildcache.store(k, out)


def compile_library(sources: Path, cfiles: list[str], out: Path, plat: Platform | None = None,
                    extra: tuple[str, ...] = ()) -> None:
    """cc -shared ... -o out <cfiles> -lm, against fmpy's FMI headers
    (a system include: warnings of the standard's headers are not ours)."""
    compile_libraries([(Path(sources), cfiles, Path(out), plat, tuple(extra))])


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


def build_fmu(spec: ModelSpec, fmi_version: int, out: Path, build_dir: Path,
              platforms: tuple[str, ...] | None = None, where: str | None = None) -> Path:
    """Write, compile and zip the FMU ``out`` (its unzipped tree stays in ``build_dir``) with a binary
    for each of ``platforms`` (names of :data:`PLATFORMS`; default: all of them; "host": this machine's).

    ``build_dir`` is created, or must be empty or a folder an earlier build made (see
    :func:`build_dir_problem`); ``out`` must be absent or a regular file (a device is never replaced).
    Problems with the build folder raise :class:`FmuBuildError` naming ``where`` (default
    ``--build-dir <build_dir>``), problems with ``out`` an ``OSError``.
    """
    out, build_dir = Path(out), Path(build_dir)
    where = where or f"--build-dir {build_dir}"
    plats = [host_platform() if p == "host" else PLATFORMS[p] for p in (platforms or tuple(PLATFORMS))]
    check_output(out)
    try:
        _fresh_build_dir(build_dir, out, where)
        (build_dir / "modelDescription.xml").write_text(model_description(spec, fmi_version))
        (build_dir / "documentation").mkdir()
        (build_dir / "documentation" / "index.html").write_text(documentation_html(spec, fmi_version))
        cfiles = write_sources(spec, fmi_version, build_dir / "sources")
    except OSError as ex:
        raise FmuBuildError(f"{where}: cannot write ({ex.strerror or ex})") from ex
    libs = [build_dir / "binaries" / p.folder(fmi_version) / (spec.identifier + p.suffix) for p in plats]
    compile_libraries([(build_dir / "sources", cfiles, lib, p, ()) for lib, p in zip(libs, plats)])
    out.parent.mkdir(parents=True, exist_ok=True)
    for lib in libs:
        if not lib.is_file() or lib.stat().st_size == 0:
            raise FmuBuildError(f"the C compiler wrote no shared library {lib.relative_to(build_dir)} "
                                f"(is CC a compiler?)")
    tmp = out.with_name(out.name + ".part")
    try:
        write_zip(tmp, [(p.relative_to(build_dir).as_posix(), p.read_bytes())
                        for p in sorted(build_dir.rglob("*")) if p.is_file() and p.name != MARKER])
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


#: the time stamp of every zip entry (the zip format's earliest): an export is byte-reproducible
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def write_zip(path: Path, entries: list[tuple[str, bytes]]) -> None:
    """A zip of (name, bytes) in name order, with fixed time stamps and permissions, so that the same
    experiment and sources give the same bytes (and the sha256 in run.json names the FMU)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, data, compresslevel=6)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
