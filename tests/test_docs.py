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
