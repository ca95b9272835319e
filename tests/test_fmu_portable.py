"""FMUs for other people's tools (issue 15, sections 1-2): binaries for Linux, Windows and macOS
built here by zig's cross compiler, the Windows one run under Wine against the Linux one, sources
clean under strict C99 flags, and symbols that cannot collide (only fmi2* / fmi3* exported).

The references are independent of the code under test: the exported names are those the FMI
headers declare; the binaries' formats are read by small parsers here (Mach-O, PE) or by nm;
the Windows build is compared with the Linux build of the same master and sources.
"""
from __future__ import annotations

import ctypes
import os
import re
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import experiment

HERE = Path(__file__).parent
MASTER_C = HERE / "c" / "fmi2_pair_master.c"
SAMPLED0 = ["simulation.controller=sampled", "simulation.delay=0"]


def _need(tool: str, package: str):
    """The path of ``tool`` (an executable, or "zig" for the ziglang package's); skip naming the
    package that brings it when it is missing, but fail when CI=true (conftest.need)."""
    if tool == "zig":
        from nfexp.fmu.compile import zig

        found = zig()
    elif tool == "wine64":
        found = shutil.which("wine64") or next((p for p in ("/usr/lib/wine/wine64",) if os.access(p, os.X_OK)), None)
    else:
        found = shutil.which(tool)
    if found is None:
        from conftest import need

        need(lambda: False, f"install {package}", name=tool)
    return str(found)


def _header_functions(fmi: int) -> set[str]:
    """Every function the standard's header declares (fmi2Functions.h / fmi3Functions.h)."""
    from nfexp.fmu.compile import fmi_headers

    text = (fmi_headers() / f"fmi{fmi}Functions.h").read_text()
    return set(re.findall(rf"FMI{fmi}_Export\s+fmi{fmi}\w+TYPE\s+(fmi{fmi}\w+)\s*;", text))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The headline pair (sampled, delay 0) exported with every platform: (model, fmi) -> (fmu, tree)."""
    _need("zig", "the ziglang PyPI package (pip install ziglang)")
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("portable")
    exp = experiment("headline", SAMPLED0)
    out = {}
    for model in ("controller", "plant"):
        for v in (2, 3):
            e = export_fmu(exp, model, d / f"{model}{v}.fmu", v, build_dir=d / f"{model}{v}")
            out[(model, v)] = (e.path, d / f"{model}{v}")
    return out


# ----------------------------------------------------------------------------- binary formats


def _macho(path: Path) -> tuple[int, set[str]]:
    """(cputype, externally visible defined symbols) of a 64-bit Mach-O dylib, from its LC_SYMTAB."""
    b = path.read_bytes()
    magic, cputype, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", b, 0)
    assert magic == 0xFEEDFACF and filetype == 6, (hex(magic), filetype)   # MH_MAGIC_64, MH_DYLIB
    off, names = 32, set()
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", b, off)
        if cmd == 0x2:   # LC_SYMTAB
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", b, off + 8)
            for i in range(nsyms):
                strx, ntype, sect, _, _ = struct.unpack_from("<IBBHQ", b, symoff + 16 * i)
                if ntype & 0x01 and not ntype & 0x10 and (ntype & 0x0E) == 0x0E:   # N_EXT, not N_PEXT, N_SECT
                    end = b.index(b"\0", stroff + strx)
                    names.add(b[stroff + strx:end].decode().removeprefix("_"))
        off += size
    return cputype, names - LINKER_SYMBOLS


#: what ld64 puts into every dylib (the image header, the DSO handle)
LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}


def _pe_exports(path: Path) -> tuple[int, set[str]]:
    """(machine, exported names) of a PE32+ DLL, from its export directory."""
    b = path.read_bytes()
    pe = struct.unpack_from("<I", b, 0x3C)[0]
    assert b[pe:pe + 4] == b"PE\0\0"
    machine, nsec, _, _, _, opt_size, _ = struct.unpack_from("<HHIIIHH", b, pe + 4)
    opt = pe + 24
    assert struct.unpack_from("<H", b, opt)[0] == 0x20B   # PE32+
    exp_rva, _ = struct.unpack_from("<II", b, opt + 112)
    secs = [struct.unpack_from("<8sIIII", b, opt + opt_size + 40 * i) for i in range(nsec)]

    def at(rva):
        for _, vsize, va, rawsize, raw in secs:
            if va <= rva < va + max(vsize, rawsize):
                return raw + rva - va
        raise AssertionError(rva)

    d = at(exp_rva)
    n_names = struct.unpack_from("<I", b, d + 24)[0]        # NumberOfNames
    names_rva = struct.unpack_from("<I", b, d + 32)[0]      # AddressOfNames
    names = set()
    for i in range(n_names):
        p = at(struct.unpack_from("<I", b, at(names_rva) + 4 * i)[0])
        names.add(b[p:b.index(b"\0", p)].decode())
    return machine, names


def _elf_exports(path: Path) -> set[str]:
    nm = _need("nm", "the Debian package binutils")
    out = subprocess.run([nm, "-D", "--defined-only", str(path)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", ["controller", "plant"])
def test_every_fmu_carries_linux_windows_and_macos_binaries_exporting_fmi_only(built, model, fmi):
    ident = "NFController" if model == "controller" else "NFPlant"
    folders = {2: ("linux64", "win64", "darwin64", "aarch64-darwin"),
               3: ("x86_64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin")}[fmi]
    path, tree = built[(model, fmi)]
    with zipfile.ZipFile(path) as zf:
        bins = sorted(n for n in zf.namelist() if n.startswith("binaries/"))
    want = sorted([f"binaries/{folders[0]}/{ident}.so", f"binaries/{folders[1]}/{ident}.dll",
                   f"binaries/{folders[2]}/{ident}.dylib", f"binaries/{folders[3]}/{ident}.dylib"])
    assert bins == want
    api = _header_functions(fmi)
    b = tree / "binaries"
    elf = _elf_exports(b / folders[0] / f"{ident}.so")
    # the standard's functions only (FMI 2 CS: not the model-exchange ones), at least the CS set
    cs = ("Instantiate", "GetFMUstate") if fmi == 2 else ("InstantiateCoSimulation", "GetFMUState")
    must = {f"fmi{fmi}{n}" for n in cs + ("FreeInstance", "DoStep", "Terminate", "Reset", "EnterInitializationMode",
                                          "ExitInitializationMode")}
    assert must <= elf <= api, (elf - api, must - elf)
    api = elf
    machine, names = _pe_exports(b / folders[1] / f"{ident}.dll")
    assert machine == 0x8664 and names == api                    # IMAGE_FILE_MACHINE_AMD64
    cpu, names = _macho(b / folders[2] / f"{ident}.dylib")
    assert cpu == 0x01000007 and names == api                    # CPU_TYPE_X86_64
    cpu, names = _macho(b / folders[3] / f"{ident}.dylib")
    assert cpu == 0x0100000C and names == api                    # CPU_TYPE_ARM64


def test_sources_compile_cleanly_under_strict_c99_for_every_platform(built, tmp_path):
    """-std=c99 -Wall -Wextra -Werror -pedantic, with gcc for Linux and zig for Windows and macOS.

    Through the build cache as every build: its key holds each source byte, the flags (-Werror among
    them) and the compiler's version, and it keeps only what compiled, so a binary found there is a
    clean compile of these very inputs; a changed source, flag or compiler is compiled here again
    (test_the_cache_key_is_every_input_of_the_compile_and_no_folder)."""
    from nfexp.fmu.compile import PLATFORMS, STRICT, compile_libraries, host_platform

    gcc = _need("gcc", "the Debian package gcc")
    jobs = []
    for (model, fmi), (_, tree) in built.items():
        spec_files = ["fmi%d.c" % fmi, "controller.c" if model == "controller" else "plant.c"]
        for p in PLATFORMS.values():
            jobs.append((tree / "sources", spec_files, tmp_path / f"{model}{fmi}-{p.name}{p.suffix}", p, tuple(STRICT)))
    assert host_platform().name == "x86_64-linux" and gcc
    compile_libraries(jobs)     # raises FmuBuildError with the compiler's message on any warning
    assert all(j[2].is_file() for j in jobs)


def test_the_export_macro_is_msvc_compatible(built, tmp_path):
    """Preprocessed as MSVC sees it (_WIN32, no __GNUC__), the macros give __declspec(dllexport) or
    nothing, never a GCC attribute; as GCC on Linux sees it, visibility attributes."""
    gcc = _need("gcc", "the Debian package gcc")
    src = tmp_path / "probe.c"
    src.write_text('#include "config.h"\nNFEXP_EXPORT void e_(void);\nNFEXP_INTERNAL void i_(void);\n'
                   'NFEXP_API void a_(void);\nvoid model_new(void);\n')
    inc = built[("controller", 2)][1] / "sources"
    msvc = subprocess.run([gcc, "-E", "-P", "-U__GNUC__", "-D_WIN32", f"-I{inc}", str(src)], capture_output=True,
                          text=True, check=True).stdout
    tail = [x.strip() for x in msvc[msvc.rindex("VarInfo VARS["):].splitlines()]
    assert tail[-4:] == ["__declspec(dllexport) void e_(void);", "void i_(void);", "void a_(void);",
                         "void NFController_model_new(void);"]
    assert "__attribute__" not in msvc
    gnu = subprocess.run([gcc, "-E", "-P", f"-I{inc}", str(src)], capture_output=True, text=True, check=True).stdout
    tail = [x.strip() for x in gnu[gnu.rindex("VarInfo VARS["):].splitlines()]
    assert tail[-4:-1] == ['__attribute__((visibility("default"))) void e_(void);',
                           '__attribute__((visibility("hidden"))) void i_(void);',
                           '__attribute__((visibility("hidden"))) void a_(void);']


# ----------------------------------------------------------------------------- Windows under Wine


def _master_args(built, model_dirs):
    from fmpy import read_model_description

    c = read_model_description(str(built[("controller", 2)][0]))
    p = read_model_description(str(built[("plant", 2)][0]))
    vc = {v.name: v.valueReference for v in c.modelVariables}
    vp = {v.name: v.valueReference for v in p.modelVariables}
    io = ("q1", "q2", "dq1", "dq2", "lam")
    return [model_dirs[0], c.guid, model_dirs[1], p.guid, "1000", repr(float(c.defaultExperiment.stepSize)),
            ",".join(str(vp[x]) for x in io), f"{vp['u1']},{vp['u2']}", ",".join(str(vc[x]) for x in io),
            f"{vc['u1']},{vc['u2']}"]


def _rows(text: str) -> np.ndarray:
    return np.array([[struct.unpack("<Q", bytes.fromhex(x)[::-1])[0] for x in line.split()]
                     for line in text.splitlines() if line.strip()], dtype=np.uint64).view(np.float64)


def test_the_windows_binary_runs_under_wine_and_matches_linux(built, tmp_path):
    """One C master (tests/c/fmi2_pair_master.c), compiled for Windows by zig and for Linux, runs the
    headline controller + plant 1000 steps on each build; every output agrees to 1e-12."""
    from nfexp.fmu.compile import CFLAGS, fmi_headers

    wine = _need("wine64", "the Debian package wine64")
    z = _need("zig", "the ziglang PyPI package (pip install ziglang)")
    flags = [f for f in CFLAGS if f not in ("-pedantic", "-fvisibility=hidden")] + ["-isystem", str(fmi_headers())]
    exe = tmp_path / "master.exe"
    subprocess.run([z, "cc", "-target", "x86_64-windows-gnu", *flags, "-o", str(exe), str(MASTER_C)], check=True,
                   capture_output=True, timeout=900)
    lin = tmp_path / "master"
    subprocess.run([z, "cc", "-target", "x86_64-linux-gnu", *flags, "-o", str(lin), str(MASTER_C), "-ldl"],
                   check=True, capture_output=True, timeout=900)
    c_tree, p_tree = built[("controller", 2)][1], built[("plant", 2)][1]
    win_paths = ["Z:" + str(t / "binaries" / "win64" / f"{i}.dll").replace("/", "\\")
                 for t, i in ((c_tree, "NFController"), (p_tree, "NFPlant"))]
    lin_paths = [str(t / "binaries" / "linux64" / f"{i}.so") for t, i in ((c_tree, "NFController"), (p_tree, "NFPlant"))]
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "wineprefix"), "WINEDEBUG": "-all"}
    rw = subprocess.run([wine, str(exe), *_master_args(built, win_paths)], capture_output=True, text=True,
                        timeout=600, env=env)
    assert rw.returncode == 0, rw.stderr[-2000:]
    rl = subprocess.run([str(lin), *_master_args(built, lin_paths)], capture_output=True, text=True, timeout=300)
    assert rl.returncode == 0, rl.stderr
    w, li = _rows(rw.stdout), _rows(rl.stdout)
    assert w.shape == li.shape == (1001, 8) and np.all(np.isfinite(w))
    diff = np.abs(w - li).max(axis=0)
    print("max |windows - linux| per column (t, q1, q2, dq1, dq2, lam, u1, u2):", diff)
    assert np.array_equal(w[:, 0], li[:, 0]) and diff.max() <= 1e-12, diff
    # and the Linux master is the exchange of nfexp's own master: its lam is `nfexp run`'s (sampled, delay 0)
    from nfexp.sim import simulate

    ref = simulate(experiment("headline", SAMPLED0 + ["simulation.t_end=1.0"])).signals
    assert np.max(np.abs(li[:, 5] - ref["lam"].to_numpy())) <= 1e-9
    assert np.max(np.abs(li[:, 1] - ref["q1"].to_numpy())) <= 1e-9


# ----------------------------------------------------------------------------- symbols that cannot collide


_GLOBAL_RUN = r"""
import ctypes, sys
import numpy as np
for lib in sys.argv[1:3]:
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
sys.path.insert(0, sys.argv[5])
from conftest import experiment
from nfexp.fmu.cosim import cosimulate
res = experiment("headline", ["simulation.controller=sampled", "simulation.delay=0", "simulation.t_end=1.0"])
r = cosimulate(res, sys.argv[3], sys.argv[4], fmi_version=2)
print(r.status, r.message)
np.save(sys.argv[6], r.signals[["q1", "lam"]].to_numpy())
"""


def test_both_fmus_loaded_rtld_global_in_one_process_run_the_pair(built, tmp_path):
    """Some masters load every FMU binary with RTLD_GLOBAL: then a symbol the controller exports
    would replace the plant's (before: "a6 = nan is not finite").  Both loaded so, the pair runs as
    `nfexp run` does."""
    from nfexp.sim import simulate

    libs = [str(built[("controller", 2)][1] / "binaries" / "linux64" / "NFController.so"),
            str(built[("plant", 2)][1] / "binaries" / "linux64" / "NFPlant.so")]
    out = tmp_path / "sig.npy"
    r = subprocess.run([sys.executable, "-c", _GLOBAL_RUN, *libs, str(built[("controller", 2)][0]),
                        str(built[("plant", 2)][0]), str(HERE), str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and r.stdout.startswith("ok"), r.stdout + r.stderr[-2000:]
    got = np.load(out)
    ref = simulate(experiment("headline", SAMPLED0 + ["simulation.t_end=1.0"])).signals[["q1", "lam"]].to_numpy()
    assert got.shape == ref.shape == (1001, 2)
    assert np.max(np.abs(got[:, 0] - ref[:, 0])) <= 1e-9 and np.max(np.abs(got[:, 1] - ref[:, 1])) <= 1e-9


def test_both_models_link_into_one_shared_object(built, tmp_path):
    """The controller's and the plant's sources, each with its FMI glue under the standard's
    FMI2_FUNCTION_PREFIX, link into one library (before: "multiple definition of `model_new`"),
    which exports the two prefixed APIs only; both instances start as the separate FMUs do."""
    from fmpy import read_model_description

    from nfexp.fmu.compile import CFLAGS, fmi_headers

    gcc = _need("gcc", "the Debian package gcc")
    objcopy = _need("objcopy", "the Debian package binutils")
    api = _header_functions(2)
    objs, models = [], []
    for model, ident, src in (("controller", "NFController", "controller.c"), ("plant", "NFPlant", "plant.c")):
        s = built[(model, 2)][1] / "sources"
        for f in ("fmi2.c", src):
            o = tmp_path / f"{ident}-{f}.o"
            subprocess.run([gcc, "-c", "-fPIC", *CFLAGS, "-Werror", "-isystem", str(fmi_headers()), f"-I{s}",
                            "-o", str(o), str(s / f)], check=True, capture_output=True)
            (objs if f == "fmi2.c" else models).append(o)
    # the two models alone: their own symbols do not collide
    r = subprocess.run([gcc, "-shared", "-o", str(tmp_path / "models.so"), *map(str, models), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # with both FMI glues, each API renamed as FMI2_FUNCTION_PREFIX would (fmpy's copy of
    # fmi2Functions.h ignores that macro, so the objects are renamed after compiling)
    for o, ident in zip(objs, ("NFController", "NFPlant")):
        table = tmp_path / f"{ident}.map"
        table.write_text("".join(f"{f} {ident}_{f}\n" for f in sorted(api)))
        subprocess.run([objcopy, f"--redefine-syms={table}", str(o)], check=True, capture_output=True)
    so = tmp_path / "both.so"
    r = subprocess.run([gcc, "-shared", "-o", str(so), *map(str, objs + models), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names = _elf_exports(so)
    for ident in ("NFController", "NFPlant"):
        mine = {n.removeprefix(f"{ident}_") for n in names if n.startswith(f"{ident}_")}
        assert f"fmi2DoStep" in mine and mine <= api
    assert all(n.startswith(("NFController_fmi2", "NFPlant_fmi2")) for n in names), names
    lib = ctypes.CDLL(str(so))
    vals = {}
    for model, ident, name in (("controller", "NFController", "u1"), ("plant", "NFPlant", "lam")):
        md = read_model_description(str(built[(model, 2)][0]))
        vr = {v.name: v.valueReference for v in md.modelVariables}[name]
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
        inst = getattr(lib, f"{ident}_fmi2Instantiate")
        inst.restype = ctypes.c_void_p
        inst.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                         ctypes.c_int, ctypes.c_int]
        comp = ctypes.c_void_p(inst(ident.encode(), 1, md.guid.encode(), b"", ctypes.addressof(cb), 0, 0))
        assert comp.value
        for fn, args in (("SetupExperiment", (0, ctypes.c_double(0), ctypes.c_double(0), 0, ctypes.c_double(0))),
                         ("EnterInitializationMode", ()), ("ExitInitializationMode", ())):
            assert getattr(lib, f"{ident}_fmi2{fn}")(comp, *args) == 0, fn
        v = (ctypes.c_double * 1)()
        assert getattr(lib, f"{ident}_fmi2GetReal")(comp, (ctypes.c_uint32 * 1)(vr), 1, v) == 0
        vals[name] = v[0]
        getattr(lib, f"{ident}_fmi2FreeInstance")(comp)
    # the same values from the separate FMUs, through fmpy
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    for model, ident, name in (("controller", "NFController", "u1"), ("plant", "NFPlant", "lam")):
        path = built[(model, 2)][0]
        md = read_model_description(str(path))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=ident, instanceName="x")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        assert s.getReal([{v.name: v.valueReference for v in md.modelVariables}[name]])[0] == vals[name]
        s.freeInstance()


# ----------------------------------------------------------------------------- reproducible exports


def test_an_export_is_byte_reproducible(built, tmp_path, monkeypatch):
    """The same experiment and sources give the same .fmu bytes (every platform's binary, fixed zip
    time stamps and order) wherever it is built, so the sha256 in run.json identifies the FMU;
    another parameter value gives another file.  The first build of each pair is the module's
    (``built``: other file names, other build folders), so only the second is built here; the SSP
    archive holds those same FMU bytes and the loop's SystemStructure.ssd, with fixed time stamps.
    The second build compiles (the build cache off); the module's may have come from the cache, so
    this also checks that a cached binary is what compiling gives."""
    _need("zig", "the ziglang PyPI package (pip install ziglang)")
    from nfexp.fmu.compile import sha256
    from nfexp.fmu.export import export_fmu, model_spec
    from nfexp.fmu.ssp import export_system, system_structure

    exp = experiment("headline", SAMPLED0)
    a = built[("controller", 3)][0]
    with monkeypatch.context() as m:
        m.setenv("NFEXP_FMU_CACHE", "off")
        b = export_fmu(exp, "controller", tmp_path / "b" / "other-name.fmu", 3, build_dir=tmp_path / "elsewhere" / "t")
    assert sha256(a) == b.sha256 and a.read_bytes() == b.path.read_bytes()
    with zipfile.ZipFile(a) as zf:
        infos = zf.infolist()
    assert [i.filename for i in infos] == sorted(i.filename for i in infos)
    assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)} and len(infos) >= 12
    c = export_fmu(experiment("headline", SAMPLED0 + ["controller.gains.K_F=0.7"]), "controller", tmp_path / "c.fmu", 3)
    assert c.sha256 != b.sha256
    s = export_system(exp, tmp_path / "s2" / "s2.ssp")
    cs, ps = model_spec(exp, "controller"), model_spec(exp, "plant")
    with zipfile.ZipFile(s) as zf:
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
        assert zf.read("SystemStructure.ssd").decode() == system_structure(exp.name, cs, ps)
        assert zf.read(f"resources/{cs.identifier}.fmu") == built[("controller", 2)][0].read_bytes()
        assert zf.read(f"resources/{ps.identifier}.fmu") == built[("plant", 2)][0].read_bytes()


# ----------------------------------------------------------------------------- the build cache


def _count_compiles(monkeypatch) -> list:
    """Every compiler process nfexp.fmu.compile starts from now on (its argv)."""
    import nfexp.fmu.compile as build

    started, real = [], subprocess.Popen

    def popen(cmd, *a, **k):
        started.append(cmd)
        return real(cmd, *a, **k)

    monkeypatch.setattr(build.subprocess, "Popen", popen)
    return started


def test_a_second_export_takes_the_cached_binaries_and_equals_a_fresh_build(tmp_path, monkeypatch):
    """The first export compiles the four binaries and keeps them; the next export of the same model
    (other folders, other file name) starts no compiler and gives the same bytes; with the cache off
    it compiles again, to the same bytes; another parameter value (another config.h) compiles again."""
    _need("zig", "the ziglang PyPI package (pip install ziglang)")
    from nfexp.fmu.compile import PLATFORMS
    from nfexp.fmu.export import export_fmu

    monkeypatch.setenv("NFEXP_FMU_CACHE", str(tmp_path / "cache"))
    exp = experiment("headline", SAMPLED0)
    started = _count_compiles(monkeypatch)
    a = export_fmu(exp, "plant", tmp_path / "a.fmu", 2)
    assert len(started) == len(PLATFORMS) and len(list((tmp_path / "cache").iterdir())) == len(PLATFORMS)
    b = export_fmu(exp, "plant", tmp_path / "x" / "b.fmu", 2, build_dir=tmp_path / "tree")
    assert len(started) == len(PLATFORMS) and b.path.read_bytes() == a.path.read_bytes()
    assert {p.name for p in (tmp_path / "tree" / "binaries").rglob("*.*")} == {
        "NFPlant" + p.suffix for p in PLATFORMS.values()}
    monkeypatch.setenv("NFEXP_FMU_CACHE", "off")
    c = export_fmu(exp, "plant", tmp_path / "c.fmu", 2)
    assert len(started) == 2 * len(PLATFORMS) and c.path.read_bytes() == a.path.read_bytes()
    monkeypatch.setenv("NFEXP_FMU_CACHE", str(tmp_path / "cache"))
    export_fmu(experiment("headline", SAMPLED0 + ["plant.m2=1.9"]), "plant", tmp_path / "d.fmu", 2,
               platforms=("host",))
    assert len(started) == 2 * len(PLATFORMS) + 1


def test_the_cache_key_is_every_input_of_the_compile_and_no_folder(tmp_path, monkeypatch):
    """The same sources in another folder (and another output folder) have the same key; one byte
    of one source, a flag, the target, an include-path variable or another compiler change it."""
    from nfexp.fmu import buildcache
    from nfexp.fmu.compile import PLATFORMS, fmi_headers, library_command, write_sources
    from nfexp.fmu.export import model_spec

    spec = model_spec(experiment("headline", SAMPLED0), "controller")
    keys = {}
    for where in ("one", "two"):
        cfiles = write_sources(spec, 2, tmp_path / where / "sources")
        cmd = library_command(tmp_path / where / "sources", cfiles, tmp_path / where / "bin" / "NFController.so")
        keys[where] = buildcache.key(cmd, tmp_path / where / "sources", tmp_path / where / "bin" / "NFController.so",
                                     fmi_headers())
    src, out = tmp_path / "two" / "sources", tmp_path / "two" / "bin" / "NFController.so"
    assert keys["one"] == keys["two"] and len(keys["one"]) == 64

    def key(extra=(), plat=None):
        return buildcache.key(library_command(src, cfiles, out, plat, extra), src, out, fmi_headers())

    changed = {"flag": key(("-DNFEXP_EXPORT_HELPERS",)), "target": key(plat=PLATFORMS["x86_64-windows"])}
    monkeypatch.setenv("CPATH", str(tmp_path))
    changed["CPATH"] = key()
    monkeypatch.delenv("CPATH")
    cc = tmp_path / "cc"                              # another compiler: the same gcc saying another version
    cc.write_text(f"#!/bin/sh\n[ \"$1\" = --version ] && echo 'other 1.0' && exit 0\nexec {shutil.which('gcc')} \"$@\"\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    changed["compiler"] = key()
    monkeypatch.delenv("CC")
    (src / "config.h").write_text((src / "config.h").read_text().replace(" ", "  ", 1))
    changed["config.h"] = key()
    assert key() != keys["one"] and len({keys["one"], *changed.values()}) == len(changed) + 1, changed


def test_the_cache_keeps_under_its_bound_trimming_the_least_recently_used(tmp_path, monkeypatch):
    """After a store the cache holds at most NFEXP_FMU_CACHE_MB; a binary just taken is trimmed
    last; a temporary file an hour old is removed; an unusable cache folder never fails a build."""
    import time

    from nfexp.fmu import buildcache
    from nfexp.fmu.export import export_fmu

    d = tmp_path / "cache"
    d.mkdir()
    monkeypatch.setenv("NFEXP_FMU_CACHE", str(d))
    now = time.time()
    for i, name in enumerate(["a", "b", "c"]):
        (d / f"{name}.so").write_bytes(bytes(1000))
        os.utime(d / f"{name}.so", (now - 300 + i, now - 300 + i))       # a oldest, c newest
    (d / ".x.1.part").write_bytes(bytes(10))
    os.utime(d / ".x.1.part", (now - 4000, now - 4000))
    assert buildcache.fetch("a", tmp_path / "got.so") and (tmp_path / "got.so").stat().st_size == 1000
    (tmp_path / "new.so").write_bytes(bytes(1000))
    monkeypatch.setenv("NFEXP_FMU_CACHE_MB", "0.0025")                 # room for two of the four
    buildcache.store("d", tmp_path / "new.so")
    assert sorted(p.name for p in d.iterdir()) == ["a.so", "d.so"]
    monkeypatch.setenv("NFEXP_FMU_CACHE", str(tmp_path / "new.so"))     # a file where the folder should be
    e = export_fmu(experiment("headline", SAMPLED0), "controller", tmp_path / "e.fmu", 2, platforms=("host",))
    assert zipfile.ZipFile(e.path).getinfo("binaries/linux64/NFController.so").file_size > 10_000
