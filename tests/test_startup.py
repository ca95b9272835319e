"""A fast start: ``nfexp --help``, every verb's ``--help`` and ``nfexp schema`` load none of the heavy
packages; ``nfexp validate`` compiles nothing; ``--version``; the one line before a first compile.

Each check runs the real program in a fresh interpreter and reads ``sys.modules`` at its exit, so an
import added anywhere on the way (a command's registration, a package ``__init__``) is caught.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what the command line must not load before a command runs (pydantic is not here: typer >= 0.2x
#: loads it itself for a sub-command's help)
HEAVY = ("numba", "llvmlite", "pandas", "pyarrow", "scipy", "matplotlib", "dask", "distributed", "optuna",
         "fmpy", "rerun")

_PROBE = textwrap.dedent("""
    import atexit, json, sys
    heavy = {heavy!r}
    def report():
        loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set(heavy))
        sys.__stderr__.write("\\nLOADED=" + json.dumps(loaded) + "\\n")
    atexit.register(report)
    sys.argv = ["nfexp", *{args!r}]
    from nfexp.cli import main
    main()
""")


def loaded_by(*args: str) -> tuple[list[str], subprocess.CompletedProcess]:
    """The heavy top-level packages in sys.modules when ``nfexp ARGS`` exits (and the process)."""
    code = _PROBE.format(heavy=HEAVY, args=list(args))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("LOADED=")]
    assert line, p.stderr
    return json.loads(line[-1][len("LOADED="):]), p


def _verbs() -> list[list[str]]:
    from typer.main import get_command

    from nfexp.cli import app

    top = get_command(app)
    out = []
    for name, cmd in top.commands.items():
        out.append([name])
        for sub in getattr(cmd, "commands", {}):       # nfexp fmu export, ...
            out.append([name, sub])
    return out


def test_help_loads_nothing_heavy():
    loaded, p = loaded_by("--help")
    assert p.returncode == 0 and "Usage: nfexp" in p.stdout
    assert loaded == [], f"nfexp --help imported {loaded}"


@pytest.mark.parametrize("verb", _verbs(), ids=lambda v: " ".join(v))
def test_every_verbs_help_loads_nothing_heavy(verb):
    loaded, p = loaded_by(*verb, "--help")
    assert p.returncode == 0, p.stderr
    assert "Usage: nfexp " + " ".join(verb) in " ".join(p.stdout.split())
    assert loaded == [], f"nfexp {' '.join(verb)} --help imported {loaded}"


def test_schema_loads_nothing_heavy():
    loaded, p = loaded_by("schema")
    assert p.returncode == 0
    assert json.loads(p.stdout)["title"] == "Experiment"
    assert loaded == [], loaded


def test_validate_compiles_no_kernel():
    """validate does every check run does (it packs the numbers) with the models as plain Python."""
    loaded, p = loaded_by("validate", "experiments/headline.yaml")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ok: experiments/headline.yaml (headline)")
    assert "numba" not in loaded and "llvmlite" not in loaded, loaded


@pytest.mark.parametrize("verb", ["run", "cosim"])
def test_a_file_that_does_not_validate_is_refused_before_anything_heavy_loads(tmp_path, verb):
    """run and cosim refuse a file the schema refuses (every problem, exit 2) before the models,
    numba or the FMU tools are imported (in half the time); a file that validates does load them."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant: {m1: -1.0}\nsimulation: {t_end: fast}\n")
    loaded, p = loaded_by(verb, str(bad), "--out", str(tmp_path / "out"))
    assert p.returncode == 2 and "plant.m1" in p.stderr and "simulation.t_end" in p.stderr, p.stderr
    assert loaded == [], loaded
    assert not (tmp_path / "out").exists()
    if verb == "run":     # the check of the check: past validation the models load (a number the packing refuses)
        bad.write_text("reference: {path: {duration: 1.0e-300}}\n")
        loaded, p = loaded_by("run", str(bad))
        assert p.returncode == 2 and "too fast" in p.stderr and "numba" in loaded, (p.stderr, loaded)


def test_version_plain_and_verbose():
    from importlib import metadata

    from nfexp.version import __version__

    p = subprocess.run([sys.executable, "-m", "nfexp.cli", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == f"nfexp {__version__}"
    p = subprocess.run([sys.executable, "-m", "nfexp.cli", "--version", "-v"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0
    lines = dict(ln.split(" ", 1) for ln in p.stdout.strip().splitlines())
    for dist in ("numba", "rerun-sdk", "fmpy"):
        assert lines[dist] == metadata.version(dist)


def test_uncached_tells_a_cold_kernel_from_a_cached_one(tmp_path, monkeypatch):
    """numba's disk cache as nfexp.jit.uncached reads it: a new kernel is cold until its first call
    has compiled and cached it; a second interpreter then finds it cached."""
    pytest.importorskip("numba")
    mod = tmp_path / "coldmod.py"
    mod.write_text("import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1.0\n")
    code = ("import sys; sys.path.insert(0, %r); import coldmod; from nfexp.jit import uncached; "
            "print(len(uncached(coldmod.f))); coldmod.f(1.0); print(len(uncached(coldmod.f)))" % str(tmp_path))
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert first.stdout.split() == ["1", "0"], first.stderr
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert again.stdout.split() == ["0", "0"], again.stderr


def test_the_compile_line_comes_before_the_wait(tmp_path, monkeypatch):
    """With the run's kernels cold, `nfexp run` says so once, on stderr, before it packs and runs;
    with them cached (after this run) it says nothing."""
    from typer.testing import CliRunner

    import nfexp.sim.loops as loops
    from nfexp.cli import app

    seen = []
    real = loops.cold_kernels
    monkeypatch.setattr(loops, "cold_kernels", lambda exp: seen.append(exp.name) or ["k"])
    r = CliRunner().invoke(app, ["run", str(ROOT / "experiments/headline.yaml"), "--out", str(tmp_path),
                                 "--set", "simulation.t_end=0.05", "-q"])
    assert r.exit_code == 0, r.output
    assert r.stderr.count("compiling the simulation kernels once") == 1 and seen == ["headline"]
    monkeypatch.setattr(loops, "cold_kernels", real)
    r = CliRunner().invoke(app, ["run", str(ROOT / "experiments/headline.yaml"), "--out", str(tmp_path),
                                 "--set", "simulation.t_end=0.05", "-q"])
    assert r.exit_code == 0 and "compiling" not in r.stderr
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment

    assert real(resolve(load_experiment(ROOT / "experiments/headline.yaml"))) == []


def test_commands_that_run_no_loop_never_announce_its_compile(tmp_path, monkeypatch):
    """Was: `fmu export`, `run --dry-run` and `cosim` asked whether `nfexp run`'s loop kernel was
    compiled -- a kernel they never call -- so with it cold every one of them said "compiling the
    simulation kernels once", each time (and cosim before its one error line)."""
    from typer.testing import CliRunner

    import nfexp.sim.loops as loops
    from nfexp.cli import app

    monkeypatch.setattr(loops, "cold_kernels", lambda exp: ["k"])        # the run's loop: never compiled here
    cosim = str(ROOT / "experiments/headline-cosim.yaml")
    for args in (["run", str(ROOT / "experiments/headline.yaml"), "--dry-run"],
                 ["fmu", "export", "plant", cosim, "-o", str(tmp_path / "p.fmu")],
                 ["cosim", cosim, "--plant", "python", "--controller", "python", "--out", str(tmp_path / "c"),
                  "--set", "simulation.t_end=0.01", "-q"]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, (args, r.output)
        assert "compiling the simulation kernels" not in r.stderr, (args, r.stderr)
