"""The manual's generated references match the code, its commands (and the README's) are run, it builds;
CI runs the README's set-up; the lock pins everything."""
import re
from pathlib import Path

from nfexp.docs import PAGES, render

ROOT = Path(__file__).resolve().parents[1]


def test_the_manual_references_are_current():
    for page, names in PAGES.items():
        text = (ROOT / page).read_text()
        assert render(text, names) == text, f"{page}: generated references are stale: run `python -m nfexp.docs`"


def test_the_readme_is_a_landing_page():
    """At most 12 KB, every manual page linked from it, and every link to a file of the repository alive."""
    import re

    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) <= 12 * 1024
    targets = {m.split("#")[0] for m in re.findall(r"\]\(([^)\s]+)\)", text) if "://" not in m}
    assert all((ROOT / t).exists() for t in targets), sorted(t for t in targets if not (ROOT / t).exists())
    pages = {f"docs/{f.name}" for f in (ROOT / "docs").glob("*.md")} - {"docs/index.md"}
    assert pages <= targets, sorted(pages - targets)


def readme_setup() -> tuple[str, str]:
    """The README's two set-up commands: (install and run the default experiment, run the tests)."""
    text = (ROOT / "README.md").read_text()
    part = text[text.index("## Set up and run"):text.index("## Quick tour")]
    blocks = [b.strip() for b in re.findall(r"```bash\n(.*?)```", part, re.S)]
    assert len(blocks) == 2 and all("\n" not in b for b in blocks), blocks
    return blocks[0], blocks[1]


def test_ci_runs_the_readme_commands():
    """.ci/run makes a fresh venv and runs the README's two commands verbatim (from the lock), then
    the tests again with the newest versions the ranges allow."""
    install, tests = readme_setup()
    assert "pip install -c constraints.txt" in install and install.endswith("nfexp run experiments/headline.yaml")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert install in ci and tests in ci
    assert ci.index("rm -rf .venv") < ci.index(install) < ci.index(tests)
    assert any(line.startswith("pip install --upgrade -e") for line in ci)
    assert ci[-1] == tests                      # the closing lines CI reads are the newest run's pytest


def test_the_lock_pins_every_dependency():
    """constraints.txt pins (==) every package pyproject names, and says how to regenerate it."""
    import tomllib

    lock = (ROOT / "constraints.txt").read_text()
    assert "uv pip compile pyproject.toml" in lock.splitlines()[1]
    pinned = {re.sub(r"[-_.]+", "-", m).lower() for m in re.findall(r"^([A-Za-z0-9_.\-]+)==", lock, re.M)}
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = meta["dependencies"] + [r for extra in meta["optional-dependencies"].values() for r in extra]
    names = {re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.\-]+", r).group()).lower() for r in reqs}
    assert names <= pinned, sorted(names - pinned)


# ----------------------------------------------------------------------------- every command the docs show

import os  # noqa: E402
import re  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import pytest  # noqa: E402

import _forkcli  # noqa: E402
from _review import runs, study, sweep, _rerun_home  # noqa: E402,F401  (fixtures)


SEQUENCE = "<!-- sequence -->"          # put before a shell block: its commands run in order, in one folder


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def shell_blocks() -> list[tuple[str, bool, list[str]]]:
    """(file, is a sequence, its `nfexp ...` lines, comments stripped) for every shell block of the docs."""
    out = []
    for f in doc_files():
        text = f.read_text()
        for m in re.finditer(r"```(?:bash|sh)\n(.*?)```", text, re.S):
            lines = [line.split("  #")[0].strip() for line in m.group(1).splitlines()]
            lines = [line for line in lines if line.startswith("nfexp ")]
            seq = text[:m.start()].rstrip().endswith(SEQUENCE)
            out.append((str(f.relative_to(ROOT)), seq, lines))
    return out


def readme_commands() -> list[str]:
    """Every `nfexp ...` line of the README's and the manual's shell blocks, once each (not the sequences')."""
    out = []
    for _, seq, lines in shell_blocks():
        out += [line for line in lines if not seq and line not in out]
    return out


def sequences() -> list[tuple[str, list[str]]]:
    return [(f, lines) for f, seq, lines in shell_blocks() if seq]


def concrete(cmd: str, run_dir: Path, sweep_dir: Path, study_dir: Path) -> str:
    """A README synopsis made runnable: optional [...] parts dropped, the first of a | b, real folders."""
    cmd = re.sub(r"\s*\[[^\[\]]*\]", "", cmd)
    cmd = re.sub(r"\b([A-Z_]+)(\|[A-Z_]+)+", r"\1", cmd)          # RUN_DIR|SWEEP_DIR -> RUN_DIR
    cmd = re.sub(r"(\S+)\s+\|\s+\S+", r"\1", cmd)                # a | b -> a
    cmd = (cmd.replace("RUN_DIR_OR_RRD", str(run_dir)).replace("RUN_DIR", str(run_dir))
           .replace("SWEEP_DIR", str(sweep_dir)).replace("STUDY_DIR", str(study_dir)))
    if cmd.startswith("nfexp view"):
        cmd += " --print"                    # open nothing: --print shows the viewer's command line
    return cmd


def test_the_readme_shows_commands():
    cmds = readme_commands()
    assert len(cmds) >= 8 and any(c.startswith("nfexp run") for c in cmds)
    assert set(DEEP_CHECKS) <= set(cmds), set(DEEP_CHECKS) - set(cmds)      # each deep check has its command


#: what each README command must produce: (regex on the concrete command line, files that must be
#: new or rewritten afterwards (globs under the working folder ``W/`` or the fixtures' ``RUN/``,
#: ``SWEEP/``, ``STUDY/``; ``a|b``: one of them), a regex stdout must match (None: anything)).
#: Commands that only look (validate, --dry-run, --status, view --print) must write nothing.
PRODUCES = [
    (r"^nfexp run experiments/headline\.yaml --dry-run", [], r"steps"),
    (r"^nfexp run .* --out /tmp/study -q$", [], r"^/tmp/study/headline/[^\n]+\n$"),
    (r"^nfexp run experiments/headline\.yaml --rerun$", ["W/results/headline/*/run.rrd"], r"run folder"),
    (r"^nfexp run experiments/paper\.yaml", ["W/results/paper/*/run.json", "W/results/paper/*/timeseries.parquet"],
     r"run folder"),
    (r"^nfexp run experiments/headline\.yaml$", ["W/results/headline/*/run.json", "W/results/headline/*/metrics.json",
                                                 "W/results/headline/*/timeseries.parquet"], r"run folder"),
    (r"^nfexp validate ", [], r"\S"),
    (r"^nfexp schema > nfexp\.schema\.json$", ["W/nfexp.schema.json"], None),
    (r"^nfexp schema --sweep > sweep\.schema\.json$", ["W/sweep.schema.json"], None),
    (r"^nfexp schema --markdown$", [], r"\| `controller\.gains\.K_F` \|"),
    (r"^nfexp fmu export controller .* -o out/NFController\.fmu$", ["W/out/NFController.fmu"], None),
    (r"^nfexp fmu export plant .* -o out/NFPlant\.fmu --fmi 3$", ["W/out/NFPlant.fmu"], None),
    (r"^nfexp fmu export system .* -o out/loop\.ssp$", ["W/out/loop.ssp"], None),
    (r"^nfexp cosim experiments/headline-cosim\.yaml", ["W/results/headline-cosim/*/run.json",
                                                       "W/results/headline-cosim/*/timeseries.parquet"], r"run folder"),
    (r"^nfexp cosim experiments/headline\.yaml", ["W/results/headline/*/run.json"], r"run folder"),
    (r"^nfexp rerun ", ["RUN/run.rrd"], None),
    (r"^nfexp view ", [], r"rerun"),
    (r"^nfexp screenshot .* -o shot\.png\b", ["W/shot.png"], None),
    (r"^nfexp plot ", ["RUN/**/*.png|SWEEP/**/*.png|STUDY/**/*.png|W/**/*.png"], None),
    (r"^nfexp report ", ["RUN/**/*.html|SWEEP/**/*.html|STUDY/**/*.html|W/**/*.html"], None),
    (r"^nfexp sweep --status ", [], r"\S"),
    (r"^nfexp sweep .*--keep full", ["W/**/summary.parquet"], None),
    (r"^nfexp sweep .*--keep summary", ["W/**/summary/part-*.parquet", "W/**/configs/part-*.parquet"], None),
    (r"^nfexp sweep ", ["W/**/summary/part-*.parquet", "W/**/timeseries/part-*.parquet",   # keep: decimated, the default
                        "W/**/configs/part-*.parquet"], None),
    (r"^nfexp tune ", ["W/**/optuna.db", "W/**/best.yaml"], None),
    (r"^nfexp disturb ", ["W/**/study.parquet|W/**/summary.parquet"], None),
    (r"^nfexp run \S+ .*-q$", ["W/results/*/*/run.json"], r"^results/[^\n]+\n$"),
]


def _files(roots) -> dict:
    return {p: p.stat().st_mtime_ns for r in roots for p in Path(r).rglob("*") if p.is_file()}


def _check_produced(line, roots, changed, stdout):
    """The files the command had to write are new (or rewritten: ``changed``), and its stdout says what it must."""
    rule = next((r for r in PRODUCES if re.search(r[0], line)), None)
    assert rule is not None, f"no expectation for the documented command {line!r}: add one to PRODUCES"
    _, globs, out = rule
    if not globs:
        assert not changed, (line, "wrote", sorted(map(str, changed))[:5])
    for alternatives in globs:
        hits = []
        for g in alternatives.split("|"):
            root, _, pat = g.partition("/")
            hits += [p for p in Path(roots[root]).glob(pat) if p in changed]
        assert hits, (line, f"wrote no {alternatives}", sorted(map(str, changed))[:8])
        for p in hits:
            assert p.stat().st_size > 0, p
            if p.suffix in (".fmu", ".ssp"):
                import zipfile

                names = zipfile.ZipFile(p).namelist()
                assert ("modelDescription.xml" if p.suffix == ".fmu" else "SystemStructure.ssd") in names, names
            elif p.suffix == ".json" and p.name.endswith("schema.json"):
                import json

                assert json.loads(p.read_text())["type"] == "object"
            elif p.name == "run.json":
                import json

                assert json.loads(p.read_text())["status"] == "ok", p
            elif p.suffix == ".png":
                assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p
    if out is not None:
        assert re.search(out, stdout, re.M), (line, stdout[-800:])


def _run_line(cmd, cwd, runs, sweep, study):
    """Run one documented command as written (this tree's nfexp), check it exits 0 with no traceback
    and produces what it must (:data:`PRODUCES`)."""
    line = concrete(cmd, runs[0], sweep, study)
    roots = {"W": cwd, "RUN": runs[0], "SWEEP": sweep, "STUDY": study}
    before = _files(roots.values())
    py = shlex.quote(sys.executable)
    shell = re.sub(r"^nfexp\b", f"{py} -m nfexp.cli", line)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    p = _forkcli.run_line(line, cwd=cwd, env=env, timeout=600)      # the shell's words, without its start-up
    if p is None:                                  # a line needing more of a shell than words and `> file`
        p = subprocess.run(shell, shell=True, cwd=cwd, capture_output=True, text=True, timeout=600,
                           env=env)                # this tree's nfexp, not whichever is installed
    assert p.returncode == 0, (line, p.stdout[-1500:], p.stderr[-1500:])
    assert "Traceback" not in p.stderr
    changed = {f for f, m in _files(roots.values()).items() if before.get(f) != m}
    _check_produced(line, roots, changed, p.stdout)
    return changed


#: documented commands whose product a test module checks in full, on the files the command wrote
#: as written here (the whole default battery is run once in the suite: this README command)
DEEP_CHECKS = {"nfexp disturb experiments/headline.yaml": ("test_studies_disturb", "check_default_battery")}


@pytest.mark.parametrize("cmd", readme_commands())
def test_readme_command_runs(cmd, tmp_path, runs, sweep, study):
    """Each command shown, run as written (in a copy of the project's experiments), exits 0 and
    produces what it must (:data:`PRODUCES`)."""
    shutil.copytree(ROOT / "experiments", tmp_path / "experiments")
    changed = _run_line(cmd, tmp_path, runs, sweep, study)
    if cmd in DEEP_CHECKS:
        import importlib

        module, check = DEEP_CHECKS[cmd]
        (table,) = [f for f in changed if f.name == "study.parquet"]
        getattr(importlib.import_module(module), check)(table.parent, tmp_path)


def test_the_docs_show_sequences():
    seqs = sequences()
    assert len(seqs) >= 3 and all(len(lines) >= 2 for _, lines in seqs)


@pytest.mark.parametrize("lines", [s[1] for s in sequences()], ids=[s[1][0][:60] for s in sequences()])
def test_sequence_runs(lines, tmp_path, runs, sweep, study):
    """A recipe: its commands, run in order in one folder (a copy of the experiments), each exits 0."""
    shutil.copytree(ROOT / "experiments", tmp_path / "experiments")
    for cmd in lines:
        _run_line(cmd, tmp_path, runs, sweep, study)


# ----------------------------------------------------------------------------- the manual builds

def test_mkdocs_build_strict(tmp_path):
    """`mkdocs build --strict` (broken links, anchors, pages left out of the nav are errors)."""
    import importlib.util

    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("mkdocs-material is not installed: pip install -e '.[test]'")
        pytest.skip("mkdocs-material is not installed (pip install -e '.[docs]')")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert (tmp_path / "site" / "config" / "index.html").exists()
