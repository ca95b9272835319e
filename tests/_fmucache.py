"""One build per FMU content in a test process, for the test files whose FMUs are only the device
under test (the co-simulation grids): ``from _fmucache import fmu_builds_once  # noqa: F401`` in such
a file makes every ``export_fmu`` there -- the tests' own and ``nfexp cosim``'s (``make_setup``) --
build an FMU whose interface and files equal one built before in this process only once, and copy
that one's bytes.  Sound because an export is byte-reproducible (tests/test_fmu_portable.py: the
same model spec, FMI version and platforms give the same .fmu wherever it is built), and the key is
the whole spec (pickled) with the FMI version, the platforms and the interface kind.  Not for the
files that test the export itself (its build folder, its failures, its compilers)."""
from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import pytest

#: key -> the first .fmu built for it (in the session's temporary folder), and the counts
_BUILT: dict[bytes, Path] = {}
STATS = {"built": 0, "reused": 0}


@pytest.fixture(autouse=True, scope="module")
def fmu_builds_once(tmp_path_factory):
    import nfexp.fmu.export as export

    real = export.export_fmu
    store = tmp_path_factory.getbasetemp() / "fmu-builds-once"

    def once(exp, model, out, fmi_version=2, rename=None, build_dir=None, platforms=None, kind=None):
        if build_dir is not None:             # the caller reads the build tree: build it
            return real(exp, model, out, fmi_version, rename, build_dir, platforms, kind)
        spec = export.model_spec(exp, model, rename, kind)
        key = pickle.dumps((spec, int(fmi_version), tuple(platforms) if platforms else None))
        out = Path(out)
        if key not in _BUILT:
            e = real(exp, model, out, fmi_version, rename, build_dir, platforms, kind)
            store.mkdir(exist_ok=True)
            _BUILT[key] = store / f"{len(_BUILT)}.fmu"
            shutil.copyfile(e.path, _BUILT[key])
            STATS["built"] += 1
            return e
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(_BUILT[key], out)
        STATS["reused"] += 1
        return export.Exported(out, spec, int(fmi_version), export.sha256(out))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(export, "export_fmu", once)
        yield
