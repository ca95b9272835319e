"""A third-party FMU and the ``cosim:`` section that maps it, checked before anything runs: the
archive (no escaping entry, no link, no zip bomb, a binary of this platform built for its own
description), the variables the master exchanges (real, the right causality), the parameter map
and the events the plant must take.  :class:`~nfexp.fmu.sides.CosimError` names the problem."""
from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

from ..prepare.pack import pack
from ..layout import CONTROLLER_INPUTS, PLANT_INPUTS
from .interface import controller_spec, noise_table, plant_spec
from ..wiring import feeding
from .sides import CONTROL, MEASURED, PLANT_READ, REQUIRED_PLANT, CosimError

#: the plant's inputs the disturbances feed (tau_d1, tau_d2; the declared connections)
EXOGENOUS = tuple(i for i, _ in feeding("plant", "disturbances"))

#: bounds of an FMU archive read by the master (a zip bomb or a flood of entries is refused)
MAX_ENTRIES = 10_000
MAX_UNZIPPED = 512 * 2 ** 20
MAX_RATIO = 200


def check_archive(p: Path, src: str) -> None:
    """Check an FMU archive before anything runs: a zip whose entries stay inside the extraction
    folder (no absolute path, no ``..``, no link), at most :data:`MAX_ENTRIES` entries and
    :data:`MAX_UNZIPPED` bytes unzipped, no entry compressed more than :data:`MAX_RATIO`:1, room
    in the temporary folder, a modelDescription.xml.  :class:`CosimError` names the problem."""
    import os
    import stat
    import zipfile

    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError) as ex:
        raise CosimError(f"{src}: not an FMU archive (a zip file: {ex})") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ENTRIES:
            raise CosimError(f"{src}: {len(infos)} entries (at most {MAX_ENTRIES})")
        total = 0
        for i in infos:
            name = i.filename
            parts = name.replace("\\", "/").split("/")
            if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in parts:
                raise CosimError(f"{src}: the entry {name!r} leaves the extraction folder")
            if stat.S_ISLNK(i.external_attr >> 16):
                raise CosimError(f"{src}: the entry {name!r} is a symbolic link (not followed)")
            if i.file_size > 2 ** 20 and i.file_size > MAX_RATIO * max(1, i.compress_size):
                raise CosimError(f"{src}: the entry {name!r} is compressed {i.file_size // max(1, i.compress_size)}:1 "
                                 f"(at most {MAX_RATIO}:1)")
            total += i.file_size
        if total > MAX_UNZIPPED:
            raise CosimError(f"{src}: {total / 2 ** 20:.0f} MiB unzipped (at most {MAX_UNZIPPED // 2 ** 20} MiB)")
        try:
            free = shutil.disk_usage(tempfile.gettempdir()).free
        except OSError:
            free = None
        if free is not None and total > free:
            raise CosimError(f"{src}: needs {total / 2 ** 20:.0f} MiB unzipped, {free / 2 ** 20:.0f} MiB free in "
                             f"{tempfile.gettempdir()}")
        names = {i.filename for i in infos}
        if "modelDescription.xml" not in names:
            raise CosimError(f"{src}: no modelDescription.xml in the archive")
        os.fspath(p)


def binary_entry(md) -> str:
    """The archive entry of the FMU's binary for this platform."""
    import fmpy

    fmi = int(str(md.fmiVersion).split(".")[0])
    plat = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    return f"binaries/{plat}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"


#: a GUID as FMI tools write it (ours: cgen's INSTANTIATION_TOKEN, compiled into the binary as a string)
GUID_BYTES = re.compile(rb"\{[0-9A-Fa-f]{8}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{12}\}")


def check_token(p: Path, src: str, md) -> None:
    """The binary was built for the GUID (FMI 3: instantiation token) of its modelDescription.xml.

    Read without running anything: the binary's strings are searched for the description's token.
    An FMU's ``fmi2Instantiate`` compares the token it is given with the one it was compiled with
    (ours do: fmu/fmi2.c, fmu/fmi3.c) and refuses another; an archive that mixes two builds would
    only fail there, after the run folder is made.  Refused here when the description's token is
    not in the binary but a GUID-shaped string is: any, for an FMU nfexp generated (its binary
    always holds its token); exactly one, for another tool's (a binary holding several may use them
    for something else).  A binary holding no GUID-shaped string is left to the FMU's own check."""
    import zipfile

    token = str(md.guid or "").encode()
    entry = binary_entry(md)
    found: set[bytes] = set()
    with zipfile.ZipFile(p) as zf, zf.open(entry) as f:
        tail = b""
        while True:
            chunk = f.read(1 << 22)
            if not chunk:
                break
            buf = tail + chunk
            if token and token in buf:
                return
            found.update(GUID_BYTES.findall(buf))
            tail = buf[-64:]
    ours = str(getattr(md, "generationTool", "") or "").startswith("nfexp")
    if found and (ours or len(found) == 1):
        built = ", ".join(sorted(g.decode() for g in found)[:3])
        what = "GUID" if int(str(md.fmiVersion).split(".")[0]) == 2 else "instantiation token"
        raise CosimError(f"{src}: the binary {entry} was built for the {what} {built} but modelDescription.xml "
                         f"says {md.guid} (the archive mixes two builds: export the FMU again)")


def check_binary(p: Path, src: str, md) -> None:
    """The FMU has a binary for this platform (binaries/<platform>/<modelIdentifier>.so), and it is
    a shared library of this system (not a garbage file)."""
    import zipfile

    import fmpy

    entry = binary_entry(md)
    with zipfile.ZipFile(p) as zf:
        names = zf.namelist()
        if entry not in names:
            have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise CosimError(f"{src}: no binary for this platform ({entry}; the FMU has "
                             f"{', '.join(have) if have else 'no binaries'})")
        with zf.open(entry) as f:
            head = f.read(4)
    magic = {".so": b"\x7fELF", ".dylib": None, ".dll": b"MZ"}.get(fmpy.sharedLibraryExtension)
    if magic is not None and not head.startswith(magic):
        raise CosimError(f"{src}: {entry} is not a shared library of this system")


def check_variables(md, src: str, which: str, mapping: dict, write: list[str], read: list[str]) -> None:
    """Value references in range (FMI: 32-bit unsigned) and causality: what the master writes is an
    input of the FMU, what it reads an output (a plant given as the controller is refused here)."""
    for v in md.modelVariables:
        vr = v.valueReference
        if not isinstance(vr, int) or not 0 <= vr < 2 ** 32:
            raise CosimError(f"{src}: variable {v.name!r} has valueReference {vr} (outside 0 .. 4294967295)")
    by = {v.name: v for v in md.modelVariables}
    for ours, want in [(o, "input") for o in write] + [(o, "output") for o in read]:
        theirs = mapping.get(ours, ours)
        v = by.get(theirs)
        if v is None:
            continue
        if v.type not in _REAL:
            raise CosimError(f"{src}: {theirs!r} is a {v.type} in the FMU but the {which} exchanges {ours} as a Real")
        cz = str(getattr(v, "causality", "") or "")
        ok = cz == want or (want == "output" and cz in ("output", "local"))
        if not ok:
            raise CosimError(f"{src}: {theirs!r} is {cz or 'without causality'} in the FMU but the {which} must take "
                             f"it as {'an' if want == 'input' else 'an'} {want} ({ours})")


def check_sides(res, controller=None, plant=None) -> bool:
    """Check the two choices before anything is written: FMU files exist and are readable, mapped
    names exist.  Returns whether an FMU of ours must be built (a C compiler is needed)."""
    from fmpy import read_model_description

    build = False
    for which, choice in (("controller", controller), ("plant", plant)):
        m = getattr(res.cosim, which)
        choice = choice if choice is not None else (m.fmu or "fmu")
        if choice == "fmu":
            build = True
            continue
        if choice == "python":
            continue
        src = f"--{which} {choice}" if (controller if which == "controller" else plant) is not None else \
            f"cosim.{which}.fmu = {choice!r}"
        p = Path(choice)
        if not p.is_file():
            raise CosimError(f"{src}: no such FMU file")
        check_archive(p, src)
        try:
            md = read_model_description(str(p), validate=False)
        except Exception as ex:  # noqa: BLE001 - any unreadable file is bad input
            raise CosimError(f"{src}: not a readable FMU ({ex})") from None
        if md.coSimulation is None:
            raise CosimError(f"{src}: the FMU has no co-simulation interface")
        check_binary(p, src, md)
        check_token(p, src, md)
        names = {v.name for v in md.modelVariables}
        mapping = dict(m.variables)
        if which == "controller" and int(res.simulation.delay) == 0:
            u1 = mapping.get(CONTROL[0], CONTROL[0])
            outs = [u for u in (md.outputs or []) if u.variable.name == u1]
            if outs and outs[0].dependencies is not None and len(outs[0].dependencies) == 0:
                raise CosimError(f"{src}: this controller holds its outputs over a step (exported with "
                                 "simulation.delay: 1) and cannot give delay 0; export it with delay 0 or set "
                                 "simulation.delay: 1")
        need = (list(REQUIRED_PLANT) if mapping else
                (list(PLANT_READ) + list(PLANT_INPUTS.names) if which == "plant" else
                 list(CONTROLLER_INPUTS.names) + list(CONTROL)))
        for ours in need + [x for x in mapping if x not in need]:
            theirs = mapping.get(ours, ours) if not mapping else mapping.get(ours)
            if theirs is None:
                raise CosimError(f"cosim.{which}.variables: {ours!r} is not mapped to a variable of {p.name}")
            if theirs not in names:
                raise CosimError(f"cosim.{which}.variables.{ours} = {theirs!r}: {p.name} has no such variable")
        sensed, acted = list(MEASURED), list(CONTROL)
        if which == "plant":
            acted, sensed = acted + [x for x in EXOGENOUS if x in mapping], \
                sensed + [x for x in PLANT_READ[len(MEASURED):] if x in mapping]
        check_variables(md, src, which, mapping, *((sensed, acted) if which == "controller" else (acted, sensed)))
        for ours, theirs in m.parameters.items():
            if theirs not in names:
                raise CosimError(f"cosim.{which}.parameters.{ours} = {theirs!r}: {p.name} has no such parameter")
        for theirs in m.values:
            if theirs not in names:
                raise CosimError(f"cosim.{which}.values: {p.name} has no parameter {theirs!r}")
        _check_parameter_map(res, which, m, md, p.name)
        if which == "plant" and mapping and has_torques(res) and not set(EXOGENOUS) <= set(mapping):
            raise CosimError("cosim.plant.variables: the experiment has disturbance torques but tau_d1 and "
                             f"tau_d2 are not both mapped to inputs of {p.name}")
        if which == "plant":
            _check_events(res, m, names, p.name)
            for ours in m.signals:
                if mapping and ours not in mapping:
                    raise CosimError(f"cosim.plant.signals.{ours}: {ours} is not mapped in cosim.plant.variables")
            if m.angles == "relative" and "ddq2" in mapping and "ddq1" not in mapping:
                raise CosimError("cosim.plant.angles: relative: ddq2 = ddq1 + ddq_rel2 needs ddq1 mapped too")
    return build


_REAL = ("Real", "Float64", "Float32")


def _our_parameters(res, which: str) -> list[str]:
    """The parameter names of our FMU of ``which`` for this experiment (what cosim.<which>.parameters
    may map), from its interface (:mod:`nfexp.fmu.interface`)."""
    pk = pack(res)
    NOISE = noise_table(pk, 1)
    spec = (plant_spec if which == "plant" else controller_spec)(res, pk, noise=NOISE)
    return [v.name for v in spec.vars if v.causality == "parameter"]


def _check_parameter_map(res, which: str, m, md, fmu_name: str) -> None:
    """cosim.<which>.parameters: each key one of our parameters, each value a parameter of the FMU
    that takes a number (a Real or an Integer); values: each a parameter of the FMU."""
    if not m.parameters and not m.values:
        return
    ours = _our_parameters(res, which)
    by = {v.name: v for v in md.modelVariables}
    for our, theirs in m.parameters.items():
        if our not in ours:
            hint = " (our plant takes the lumped a1 .. a7 of eq. 2.5, not masses)" if which == "plant" and \
                our in ("m1", "m2", "b1", "b2", "g") else ""
            raise CosimError(f"cosim.{which}.parameters.{our}: {our!r} is not a parameter of our {which}{hint}; "
                             f"one of {', '.join(ours)}")
    for theirs in list(m.parameters.values()) + list(m.values):
        v = by[theirs]
        cz = str(getattr(v, "causality", "") or "")
        if cz not in ("parameter", "input"):
            raise CosimError(f"cosim.{which}: {theirs!r} is {cz or 'without causality'} in {fmu_name}: a value can "
                             "be set on a parameter only")
        if v.type not in _REAL + ("Integer", "Int32", "Int64", "UInt32", "Int16", "UInt16", "Int8", "UInt8"):
            raise CosimError(f"cosim.{which}: {theirs!r} is a {v.type} in {fmu_name}: a number (Real or Integer) is set")


def _check_events(res, m, names: set, fmu_name: str) -> None:
    """A payload or parameter change reaches a plant FMU as the parameters change_<r>.t and
    change_<r>.a1 .. a7 (our plant's segment table): a plant that has them (by our names, or mapped
    in cosim.plant.parameters) takes the event; any other is refused, naming the event."""
    changes = sorted([(d.t, i, d) for i, d in enumerate(res.disturbances) if d.type in ("payload", "parameter_change")],
                     key=lambda z: (z[0], z[1]))
    mapped = bool(m.variables or m.parameters or m.values)
    for r, (t, i, d) in enumerate(changes, start=1):
        want = [f"change_{r}.t"] + [f"change_{r}.a{j}" for j in range(1, 8)]
        lack = [w for w in want if (m.parameters.get(w) if mapped else w) not in names]
        if lack:
            raise CosimError(f"disturbances[{i}] ({d.type} at t = {t:g} s): the plant FMU {fmu_name} cannot take it: "
                             f"it has no parameter for {', '.join(lack)} (the segment table of true lumped parameters "
                             "that switches a1 .. a7 at t); map them in cosim.plant.parameters, or co-simulate "
                             "with our plant")



def has_torques(res) -> bool:
    """Does the experiment have disturbance torques (which the plant's tau_d inputs must take)?"""
    return any(d.type in ("torque_step", "torque_sine", "torque_noise") for d in res.disturbances)

