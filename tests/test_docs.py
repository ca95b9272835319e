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


@pytest.mark.parametrize("cmd", readme_commands())
def test_readme_command_runs(cmd, tmp_path, runs, sweep, study):
    """Each command shown, run as written (in a copy of the project's experiments), exits 0."""
    shutil.copytree(ROOT / "experiments", tmp_path / "experiments")
    line = concrete(cmd, runs[0], sweep, study)
    py = shlex.quote(sys.executable)
    shell = re.sub(r"^nfexp\b", f"{py} -m nfexp.cli", line)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.run(shell, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                       env=env)                    # this tree's nfexp, not whichever is installed
    assert p.returncode == 0, (line, p.stdout[-1500:], p.stderr[-1500:])
    assert "Traceback" not in p.stderr
