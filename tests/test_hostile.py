"""A corpus of hostile or surprising input: each is refused with exit 2, one located line per
problem, no traceback, nothing written, in bounded memory; and what validates, runs."""
from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

import pytest

import _forkcli
from conftest import EXPERIMENTS, ROOT

HEADLINE = EXPERIMENTS / "headline.yaml"

BOMB = ("a: &a [1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
        "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n"
        "g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\nseed: [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n")

#: (id, file text, expected fragments of the one problem line, its line number or None)
FILES = [
    ("alias-bomb", BOMB, "more than 100000 values", 1),
    ("recursive-alias", "seed: &a [*a]\n", "recursive alias", 1),
    ("nested-500", "seed: " + "[" * 500 + "]" * 500 + "\n", "nested too deeply", None),
    ("nested-100", "seed: " + "[" * 100 + "]" * 100 + "\n", "nested more than 64 levels", 1),
    ("duplicate-section", "plant: {m1: 1.0}\nname: x\nplant: {m1: 2.0}\n", "lines 1 and 3", 3),
    ("sexagesimal", "simulation:\n  t_end: 1:30\n", "base-60", 2),
    ("octal", "seed: 010\n", "leading zero", 1),
    ("multi-document", "name: a\n---\nname: b\n", "single document", 2),
    ("not-text", b"\xff\xfe\x00name: x".decode("latin-1"), "not a text file", None),
    ("top-level-scalar", "42\n", "mapping of sections", 1),
    ("empty", "", "empty", None),
    ("derived-overflow", "plant: {l1: 1.0e+308}\n", "overflow", 1),
    ("reference-too-fast", "reference: {path: {duration: 1.0e-300}}\n", "too fast", 1),
    ("K_D-zero-force-law", "controller: {gains: {K_D: [0, 0]}, adaptation: {force_gain: 30}}\n", "mean K_D", 1),
    ("noise-drift", "disturbances: [{type: torque_noise, joint: 1, rms: 0.1, bandwidth: 1.0e-9}]\n", "a drift", 1),
    ("huge-every", "output: {every: 1000000000000000000000}\n", "less than or equal", 1),
    ("long-name", "name: " + "x" * 300 + "\n", "at most 100 characters", 1),
    ("too-many-steps", "simulation: {t_end: 1.0e+9, dt: 1.0e-6}\n", "1e10 steps", 1),
    ("too-many-rules", "controller: {compensator: {subsystems: [" + ", ".join(
        ["{target: g1, output: 1, inputs: [{signal: theta, n: 15}, {signal: dv, n: 15}]}"] * 100) + "]}}\n",
     "more than 20000 rules", 1),
]


def _run_cli(args, tmp_path, limit_mib=None):
    def limit():
        if limit_mib:
            resource.setrlimit(resource.RLIMIT_DATA, (limit_mib * 2 ** 20, limit_mib * 2 ** 20))
    run = subprocess.run if limit_mib else _forkcli.run      # a limit: a process of its own size
    out = run([sys.executable, "-m", "nfexp.cli", *map(str, args)], cwd=ROOT, capture_output=True,
              text=True, timeout=300, **({"preexec_fn": limit} if limit_mib else {}))
    return out


@pytest.mark.parametrize("text,fragment,line", [f[1:] for f in FILES], ids=[f[0] for f in FILES])
def test_hostile_file_is_refused_with_one_located_line(tmp_path, text, fragment, line):
    f = tmp_path / "exp.yaml"
    f.write_text(text, encoding="latin-1") if "\xff" in text else f.write_text(text)
    out_dir = tmp_path / "out" / "deeper"
    p = _run_cli(["run", f, "--out", out_dir], tmp_path, limit_mib=1500)
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert p.stdout == "" and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert fragment in lines[0], lines[0]
    assert lines[0].startswith(f"error: {f}:{line}: " if line else f"error: {f}: "), lines[0]
    assert not (tmp_path / "out").exists()              # nothing written, no parent folder created


def test_validate_refuses_what_run_refuses(tmp_path):
    """validate runs the same resolution as run: a reference too fast to follow fails both."""
    f = tmp_path / "exp.yaml"
    f.write_text("reference: {path: {duration: 1.0e-300}}\n")
    p = _run_cli(["validate", f], tmp_path)
    assert p.returncode == 2 and "too fast" in p.stderr and f"{f}:1:" in p.stderr


@pytest.mark.parametrize("what", ["/dev/zero", "folder", "big"])
def test_devices_folders_and_huge_files_are_never_read(tmp_path, what):
    if what == "folder":
        path = tmp_path
    elif what == "big":
        path = tmp_path / "big.yaml"
        path.write_text("seed: [" + "1, " * 9_000_000 + "1]\n")          # ~27 MB
    else:
        path = Path("/dev/zero")
    p = _run_cli(["validate", path], tmp_path, limit_mib=1500)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.splitlines()
    assert {"/dev/zero": "not a regular file", "folder": "is a folder", "big": "at most 1000000 bytes"}[what] in line


def test_control_characters_are_escaped(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text('"\\e[31mred\\a": 1\nname: "x\\e]0;owned\\a"\n')
    p = _run_cli(["validate", f], tmp_path)
    assert p.returncode == 2
    assert "\x1b" not in p.stderr and "\x07" not in p.stderr
    assert "\\x1b" in p.stderr


def test_every_problem_in_one_pass(tmp_path):
    """An unknown key, a bad --set and an unreachable radius: three lines, not one."""
    f = tmp_path / "exp.yaml"
    f.write_text("name: x\nplnt: {m1: 1}\nconstraint: {radius: 0.9}\n")
    p = _run_cli(["validate", f, "--set", "controller.gains.K_F=-1"], tmp_path)
    assert p.returncode == 2
    lines = p.stderr.splitlines()
    assert len(lines) == 3, lines
    assert any(f"{f}:2: plnt" in ln and "unknown key" in ln for ln in lines)
    assert any("--set controller.gains.K_F" in ln for ln in lines)
    assert any(f"{f}:3: constraint.radius = 0.9" in ln and "unreachable" in ln for ln in lines)


def test_a_broken_field_does_not_raise_false_alarms(tmp_path):
    """Setting a broken field aside to look further must not blame what depends on it."""
    f = tmp_path / "exp.yaml"
    f.write_text("plant: {l1: -1.0, l2: 0.3}\nconstraint: {radius: 0.65}\n")   # reachable only with l1 = 0.4
    p = _run_cli(["validate", f], tmp_path)
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and "plant.l1 = -1.0" in lines[0], lines


@pytest.mark.parametrize("out", ["", "afile", "/proc/nfexp-test"])
def test_every_unwritable_output_place_is_exit_2(tmp_path, out):
    target = out
    if out == "afile":
        target = tmp_path / "afile"
        target.write_text("")
    p = _run_cli(["run", HEADLINE, "--out", target, "--set", "simulation.t_end=0.01"], tmp_path)
    assert p.returncode == 2, p.stderr
    (line,) = p.stderr.splitlines()
    assert line.startswith("error: --out") and "cannot write runs there" in line


def test_what_validates_runs(tmp_path):
    """Inputs that once validated and then failed at run time now run: a move starting after the end."""
    p = _run_cli(["run", HEADLINE, "--out", tmp_path / "o", "-q", "--set", "simulation.t_end=0.05",
                  "--set", "reference.path.t_start=1.0e6"], tmp_path)
    assert p.returncode == 0, p.stderr
    rec = json.loads((Path(p.stdout.strip()) / "run.json").read_text())
    assert rec["status"] == "ok"


def test_set_reaches_into_the_default_rule_base():
    """The manual's example (docs/runs.md): an item of the paper's rule base, which the file leaves at null."""
    from nfexp.prepare import prepare

    for p in sorted(EXPERIMENTS.glob("*.yaml")):
        exp, pk = prepare(p, sets=["controller.compensator.subsystems[0].inputs[1].n=5"])
        assert exp.controller.compensator.subsystems[0].inputs[1].n == 5
        assert pk.controller.n_rules == 54 - 9 + 15
