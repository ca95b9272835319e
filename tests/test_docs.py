"""The README's generated references match the code, and its commands are the CI's."""
from pathlib import Path

from nfexp.docs import render

ROOT = Path(__file__).resolve().parents[1]


def test_readme_references_are_current():
    text = (ROOT / "README.md").read_text()
    assert render(text) == text, "README references are stale: run `python -m nfexp.docs`"


def test_ci_runs_the_readme_commands():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    install = 'pip install -e ".[test]" && nfexp run experiments/headline.yaml'
    assert install in readme and install in ci
    assert "python -m pytest" in readme and "python -m pytest" in ci


# ----------------------------------------------------------------------------- every command the README shows

import os  # noqa: E402
import re  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import pytest  # noqa: E402

from _review import runs, study, sweep, _rerun_home  # noqa: E402,F401  (fixtures)


def readme_commands() -> list[str]:
    """Every `nfexp ...` line of the README's shell blocks (comments stripped)."""
    text = (ROOT / "README.md").read_text()
    out = []
    for block in re.findall(r"```(?:bash|sh)\n(.*?)```", text, re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("nfexp "):
                out.append(line)
    return out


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
    (r"^nfexp sweep ", ["W/**/summary.parquet"], None),
    (r"^nfexp tune ", ["W/**/optuna.db", "W/**/best.yaml"], None),
    (r"^nfexp disturb ", ["W/**/study.parquet|W/**/summary.parquet"], None),
]


def _files(roots) -> dict:
    return {p: p.stat().st_mtime_ns for r in roots for p in Path(r).rglob("*") if p.is_file()}


def _check_produced(line, roots, before, after, stdout):
    """The files the command had to write are new (or rewritten), and its stdout says what it must."""
    rule = next((r for r in PRODUCES if re.search(r[0], line)), None)
    assert rule is not None, f"no expectation for the README command {line!r}: add one to PRODUCES"
    _, globs, out = rule
    changed = {p for p, m in after.items() if before.get(p) != m}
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


@pytest.mark.parametrize("cmd", readme_commands())
def test_readme_command_runs(cmd, tmp_path, runs, sweep, study):
    """Each command shown, run as written (in a copy of the project's experiments), exits 0 and
    produces what it must (:data:`PRODUCES`)."""
    shutil.copytree(ROOT / "experiments", tmp_path / "experiments")
    line = concrete(cmd, runs[0], sweep, study)
    roots = {"W": tmp_path, "RUN": runs[0], "SWEEP": sweep, "STUDY": study}
    before = _files(roots.values())
    py = shlex.quote(sys.executable)
    shell = re.sub(r"^nfexp\b", f"{py} -m nfexp.cli", line)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.run(shell, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                       env=env)                    # this tree's nfexp, not whichever is installed
    assert p.returncode == 0, (line, p.stdout[-1500:], p.stderr[-1500:])
    assert "Traceback" not in p.stderr
    _check_produced(line, roots, before, _files(roots.values()), p.stdout)
