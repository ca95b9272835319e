"""Shared helpers of the test suite (paths, loading and running experiments)."""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"
TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:          # so that the tests can import the independent model _arm
    sys.path.insert(0, str(TESTS))


def pytest_configure(config):
    """In the controller process (not in an xdist worker), before any worker starts: compile the
    simulation kernels once when numba's cache lacks them (tests/warm_kernels.py says why)."""
    if hasattr(config, "workerinput") or os.environ.get("NFEXP_JIT") == "0":
        return
    import warm_kernels

    if not warm_kernels.cached():
        print(f"tests: simulation kernels compiled in {warm_kernels.warm():.0f} s (once; cached from now on)",
              file=sys.stderr)


def in_ci() -> bool:
    """True under CI (``CI=true``, as .ci/run and every CI service set it)."""
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def need(what, package: str, name: str | None = None) -> None:
    """Skip the calling test when ``what`` is missing, saying which package brings it; under CI
    (``CI=true``) fail instead, so nothing is silently untested there.

    ``what``: a program on PATH (``"chromium"``), a Python module (``"module:ecospy"``), or a
    callable returning true when the thing is there (e.g. a Vulkan driver probe).
    ``package``: what to install, e.g. ``"Debian: apt-get install -y chromium"``; ``name`` what the
    message calls the missing thing (default: the program, module or function name).
    """
    if callable(what):
        ok, name = bool(what()), name or getattr(what, "__name__", str(what))
    elif what.startswith("module:"):
        name = name or what.split(":", 1)[1]
        ok = importlib.util.find_spec(what.split(":", 1)[1]) is not None
    else:
        ok, name = shutil.which(what) is not None, name or what
    if ok:
        return
    msg = f"needs {name}: {package}"
    if in_ci():
        pytest.fail(f"{msg} (CI=true: a missing system package fails the suite)", pytrace=False)
    pytest.skip(msg)


def experiment(name: str, sets=(), text: str | None = None):
    """Load and resolve experiments/<name>.yaml (or YAML text) with --set style overrides."""
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment

    if text is not None:
        return resolve(load_experiment(text=text, sets=list(sets)))
    return resolve(load_experiment(EXPERIMENTS / f"{name}.yaml", sets=list(sets)))


def run(name: str, sets=(), text: str | None = None):
    """Simulate in memory; fails the test if the run did not finish."""
    from nfexp.sim import simulate

    r = simulate(experiment(name, sets, text))
    assert r.status == "ok", r.message
    return r


@pytest.fixture
def tmp_results(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    return d


def fmu2_initialises(fmu, name: str, value: float) -> bool:
    """Whether an FMI 2 co-simulation FMU (a path) leaves initialisation with its real ``name`` set to
    ``value`` in initialisation mode (its own parameter checks), with fmpy."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}[name]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="c")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr], [value])
    try:
        s.exitInitializationMode()
        return True
    except Exception:
        return False
    finally:
        s.freeInstance()


def packed(name: str = "headline", sets=(), text: str | None = None):
    """The numeric blocks (nfexp.prepare.pack) of an experiment."""
    from nfexp.prepare import pack

    return pack(experiment(name, sets, text))


def theta_ref_of(P):
    """theta_d, theta_d', theta_d'' of the controller block P at time t (phi_d + the IK offset)."""
    from nfexp.layout import PC
    from nfexp.models.reference import path_ref

    def theta_ref(t):
        phi, dphi, ddphi = path_ref(float(t), P)
        return phi + P[PC.theta_offset], dphi, ddphi

    return theta_ref


def rule_base(z0, NR):
    """W (NR,), C (NR, 2), R (NR, 2) from a controller state z = [W, c1, c2, r1, r2]."""
    import numpy as np

    W = z0[:NR]
    C = np.stack([z0[NR:2 * NR], z0[2 * NR:3 * NR]], axis=1)
    R = np.stack([z0[3 * NR:4 * NR], z0[4 * NR:5 * NR]], axis=1)
    return W, C, R


#: the files of the slow tests (studies, review, FMUs and co-simulation, signals and kills, the docs'
#: commands): every test in them is marked ``slow``, so ``./tests/run -m "not slow"`` is the quick loop
#: (the models, the physics, the configuration, the command line); CI runs everything.
SLOW_FILES = ("test_studies_", "test_review_", "test_cosim.py", "test_cosim_grid.py", "test_cosim_mapping.py",
              "test_cosim_convention.py", "test_fmu.py", "test_robust.py", "test_docs.py", "test_hostile",
              "test_differential.py", "test_hooks.py", "test_fmu_portable.py", "test_mutants.py", "test_fmu_describe.py")


#: pytest's cache key of each test file's time in the last run that ran it (seconds, every phase)
FILE_TIMES = "nfexp/file-seconds"


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = Path(str(item.fspath)).name
        if any(name.startswith(s) if s.endswith("_") else name == s or name.startswith(s) for s in SLOW_FILES):
            item.add_marker(pytest.mark.slow)
    # The longest files first (a file whose time is not known yet before them): xdist's loadfile
    # hands out whole files in this order, so the short ones fill in at the end and neither worker
    # waits long for the other (the makespan of longest-first). Each worker reads the same cache,
    # so all collect the same order; the tests of a file keep theirs.
    cache = getattr(config, "cache", None)
    seconds = cache.get(FILE_TIMES, {}) if cache is not None else {}
    if seconds:
        items.sort(key=lambda item: -seconds.get(item.nodeid.split("::")[0], float("inf")))


_file_seconds: dict[str, float] = {}


def pytest_runtest_logreport(report):
    """Sum each file's time (in the process that sees every report: the xdist controller, or the
    only process)."""
    f = report.nodeid.split("::")[0]
    _file_seconds[f] = _file_seconds.get(f, 0.0) + report.duration


def pytest_sessionfinish(session):
    cache = getattr(session.config, "cache", None)
    if cache is None or hasattr(session.config, "workerinput") or not _file_seconds:
        return
    cache.set(FILE_TIMES, {**cache.get(FILE_TIMES, {}), **{f: round(t, 2) for f, t in _file_seconds.items()}})
