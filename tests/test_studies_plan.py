"""Sweep definitions before anything runs: expansion (grid, zip, random, repeats), seeds, run ids,
every class of bad input (exit 2, one line per problem, nothing written), the sweep JSON Schema.

Expected values are computed here independently (itertools, numpy, SeedSequence, the loader on
the same overrides), never read back from the code under test.
"""
from __future__ import annotations

import copy
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from nfexp.cli import app
from nfexp.config import load_experiment
from nfexp.prepare import resolve
from nfexp.studies.expand import expand, random_samples, repeat_seeds
from nfexp.studies.plan import run_id
from nfexp.studies.schemas import GridAxis, RandomAxis, RepeatsAxis, SweepSpec, ZipAxis, values_expression
from nfexp.studies.sweep import load_quick, load_sweep_file

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def write_sweep(tmp_path: Path, body: dict, name: str = "s.yaml") -> Path:
    body = {"base": str(HEADLINE), **body}
    p = tmp_path / name
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


def assert_bad(result, out: Path | None = None, n: int | None = 1) -> list[str]:
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    if n is not None:
        assert len(lines) == n, lines
    assert lines and all(ln.startswith("error: ") for ln in lines), lines
    if out is not None:
        assert not out.exists(), list(out.rglob("*"))
    return lines


# ----------------------------------------------------------------------------- expansion


def test_grid_is_the_cartesian_product_last_axis_fastest():
    a = GridAxis(path="controller.gains.K_F", values=[0.5, 1.0, 2.0])
    b = GridAxis(path="controller.gains.Lambda", values="linspace(1, 5, 3)")
    cols, pts, probs = expand([a, b], 0)
    assert not probs
    want = list(itertools.product([0.5, 1.0, 2.0], [1.0, 3.0, 5.0]))
    assert [(p.labels["controller.gains.K_F"], p.labels["controller.gains.Lambda"]) for p in pts] == want
    assert pts[4].sets == ["controller.gains.K_F=1.0", "controller.gains.Lambda=3.0"]
    assert [c.name for c in cols] == ["controller.gains.K_F", "controller.gains.Lambda"]


def test_zip_advances_its_lists_together_and_checks_lengths():
    z = ZipAxis(type="zip", axes=[{"path": "controller.gains.K_F", "values": [0.5, 1.0]},
                                  {"path": "controller.gains.Lambda", "values": [2.0, 4.0]}])
    g = GridAxis(path="seed", values=[1, 2, 3])
    _, pts, probs = expand([z, g], 0)
    assert not probs and len(pts) == 6
    assert {(p.labels["controller.gains.K_F"], p.labels["controller.gains.Lambda"]) for p in pts} == {(0.5, 2.0), (1.0, 4.0)}
    bad = ZipAxis(type="zip", axes=[{"path": "controller.gains.K_F", "values": [0.5, 1.0]},
                                    {"path": "controller.gains.Lambda", "values": [2.0]}])
    _, pts, probs = expand([bad], 0)
    assert not pts and "same number of values (got 2, 1)" in probs[0].reason


@pytest.mark.parametrize("text,want", [
    ("linspace(0, 1, 5)", np.linspace(0, 1, 5)),
    ("logspace(0, 2, 5)", np.logspace(0, 2, 5)),
    ("geomspace(1, 1000, 4)", np.geomspace(1, 1000, 4)),
    ("range(2, 11, 3)", np.arange(2, 11, 3)),
])
def test_value_expressions_match_numpy(text, want):
    got = values_expression(text)
    assert got == [type(got[0])(v) for v in want]
    assert all(isinstance(v, int) for v in got) == text.startswith("range")


@pytest.mark.parametrize("text", ["logspace(0, 2)", "linspace(0, 1, 2.5)", "range(0, 1, 0)", "geomspace(0, 1, 3)",
                                  "expspace(1, 2, 3)", "linspace(a, b, 3)", "linspace(0, 1, 100001)"])
def test_bad_value_expressions_say_why(text):
    with pytest.raises(ValueError) as ex:
        values_expression(text)
    assert str(ex.value)


def test_random_samples_uniform_and_log_uniform():
    u = RandomAxis(type="random", n=4000, seed=7, params=[{"path": "plant.m2", "low": 0.5, "high": 2.0}]).params[0]
    lg = RandomAxis(type="random", n=4000, seed=7,
                    params=[{"path": "plant.b1", "low": 0.01, "high": 1.0, "scale": "log"}]).params[0]
    x = np.array(random_samples(u, 4000, 7))
    y = np.array(random_samples(lg, 4000, 7))
    assert x.min() >= 0.5 and x.max() <= 2.0 and y.min() >= 0.01 and y.max() <= 1.0
    # uniform: a quarter of the mass below low + (high - low) / 4; log-uniform: half below the geometric mean
    assert abs(np.mean(x < 0.875) - 0.25) < 0.03
    assert abs(np.mean(y < 0.1) - 0.5) < 0.03
    assert abs(np.mean(np.log(y)) - 0.5 * (math.log(0.01) + math.log(1.0))) < 0.05
    assert random_samples(u, 10, 7) == list(x[:10])                 # reproducible, a prefix of a longer draw
    assert random_samples(u, 10, 8) != list(x[:10])                 # another seed, other samples


def test_random_streams_depend_on_the_path_not_the_order():
    p = [{"path": "plant.m1", "low": 0.8, "high": 1.2}, {"path": "plant.m2", "low": 0.6, "high": 1.0}]
    a = RandomAxis(type="random", n=5, seed=3, params=p)
    b = RandomAxis(type="random", n=5, seed=3, params=p[::-1])
    _, pa, _ = expand([a], 0)
    _, pb, _ = expand([b], 0)
    assert [x.labels for x in pa] == [x.labels for x in pb]
    assert len({x.labels["plant.m1"] for x in pa}) == 5


def test_random_integer_parameters_stay_in_range():
    p = RandomAxis(type="random", n=200, seed=1, params=[{"path": "output.every", "low": 1, "high": 4,
                                                         "integer": True}]).params[0]
    v = random_samples(p, 200, 1)
    assert set(v) == {1, 2, 3, 4} and all(isinstance(k, int) for k in v)


def test_repeat_seeds_are_seedsequence_children_reproducible_and_distinct():
    want = [int(np.random.SeedSequence(42, spawn_key=(i,)).generate_state(1, np.uint32)[0]) for i in range(6)]
    assert repeat_seeds(42, 6) == want
    assert repeat_seeds(42, 3) == want[:3]                       # more repeats keep the first ones
    assert len(set(repeat_seeds(42, 200))) == 200
    assert repeat_seeds(43, 3) != want[:3]
    _, pts, _ = expand([RepeatsAxis(type="repeats", n=3)], 42)
    assert [p.labels["repeat"] for p in pts] == [0, 1, 2]
    assert [p.sets for p in pts] == [[f"seed={s}"] for s in want[:3]]


def test_repeats_reach_the_runs_and_derive_from_the_base_seed(tmp_path):
    sw = load_quick(HEADLINE, [], repeats=3, extra_sets=["seed=42", "simulation.t_end=0.1"])
    assert [r.seed for r in sw.runs] == repeat_seeds(42, 3)
    assert len({r.run_id for r in sw.runs}) == 3


# ----------------------------------------------------------------------------- runs and ids


def resolved(sets):
    return resolve(load_experiment(HEADLINE, sets=list(sets)))


def test_each_run_is_the_base_with_its_overrides():
    sw = load_quick(HEADLINE, ["controller.gains.K_F=0.5,2", "controller.adaptation.F_W=logspace(0,1,2)"],
                    extra_sets=["simulation.t_end=0.5"])
    assert len(sw.runs) == 4
    for r in sw.runs:
        want = resolved(["simulation.t_end=0.5", f"controller.gains.K_F={r.labels['controller.gains.K_F']}",
                         f"controller.adaptation.F_W={r.labels['controller.adaptation.F_W']}"])
        assert json.loads(r.config) == want.model_dump(mode="json")
        assert r.run_id == run_id(want)


def test_a_parallel_plan_builds_the_serial_plans_runs_and_reports_its_problems(monkeypatch):
    """A large plan is built by forked processes in chunks: the same runs in the same order as one
    process builds them, and a plan with a bad value the same messages (it is built again serially)."""
    from nfexp.config import ConfigError
    from nfexp.studies import plan

    axes = ["controller.gains.K_F=0.5,1,2", "controller.adaptation.F_W=10,20,30"]
    monkeypatch.setattr(plan, "PARALLEL_FROM", 10 ** 9)
    serial = load_quick(HEADLINE, axes, extra_sets=["simulation.t_end=0.5"]).runs
    with pytest.raises(ConfigError) as bad_serial:
        load_quick(HEADLINE, axes + ["plant.m1=1,-1"])
    monkeypatch.setattr(plan, "PARALLEL_FROM", 4)
    monkeypatch.setattr(plan, "PLAN_CHUNK", 2)
    assert plan.plan_jobs(9) == min(5, len(__import__("os").sched_getaffinity(0)))    # the cores, at most a chunk each
    assert plan.plan_jobs(3) == 1
    seen = []
    par = load_quick(HEADLINE, axes, extra_sets=["simulation.t_end=0.5"], progress=lambda k, n: seen.append((k, n)))
    assert par.runs == serial and len(serial) == 9
    if plan.plan_jobs(9) > 1:
        assert seen[-1] == (9, 9) and [k for k, _ in seen] == sorted(k for k, _ in seen)
    with pytest.raises(ConfigError) as bad_par:
        load_quick(HEADLINE, axes + ["plant.m1=1,-1"])
    assert [str(p) for p in bad_par.value.problems] == [str(p) for p in bad_serial.value.problems]
    assert len(bad_par.value.problems) == 1


def test_the_rule_base_is_built_once_per_compensator_and_model():
    """The plan and every run pack a rule base; a sweep of gains reuses one, but a fitted rule base
    depends on the controller's model (P) too, and each caller gets its own arrays."""
    from nfexp.prepare import rulebase
    from nfexp.prepare.pack import controller_params, controller_structure

    pre = ROOT / "experiments" / "paper-pretrained.yaml"
    a, b = (resolve(load_experiment(pre, sets=s)) for s in ([], ["controller.model.m2=3.5"]))
    assert a.controller.compensator.initial_weights == "fit"
    for exp in (a, b, a):
        NF, P = controller_structure(exp), controller_params(exp)
        got = rulebase.initial_rule_base(exp, NF, P)
        want = rulebase._build_rule_base(exp.controller.compensator, NF, P)
        assert all(np.array_equal(g, w) for g, w in zip(got, want))
        got[0][:] = np.nan                         # the caller's copy
    NFa, Pa, NFb, Pb = controller_structure(a), controller_params(a), controller_structure(b), controller_params(b)
    assert not np.array_equal(rulebase.initial_rule_base(a, NFa, Pa)[0], rulebase.initial_rule_base(b, NFb, Pb)[0])


def test_the_resolved_rule_base_is_memoised_and_equals_a_fresh_resolution():
    """resolve memoises the resolved compensator on its section and the reference's spans: every
    shipped experiment, resolved from the memo (a second time, a swept gain), is the experiment
    its dump validates to as a whole (resolve without the memo) and has the same run id; a changed
    path or rule base misses the memo and gets its own spans and rules."""
    import importlib

    from nfexp.config import Experiment

    rmod = importlib.import_module("nfexp.prepare.resolve")      # (nfexp.prepare.resolve is also the function)
    rmod._RESOLVED.clear()
    for f in sorted((ROOT / "experiments").glob("*.yaml")):
        for sets in ([], ["controller.gains.K_F=0.7"]):
            exp = load_experiment(f, sets=sets)
            open_ = rmod.signal_ranges(exp) if exp.controller.compensator.subsystems is None or any(
                i.range is None and i.centres is None for s in exp.controller.compensator.subsystems
                for i in s.inputs) else None
            fresh = rmod._resolve(exp, open_, None)
            got = resolve(exp)
            assert got.model_dump_json() == fresh.model_dump_json() == Experiment.model_validate(
                fresh.model_dump()).model_dump_json(), f
            assert run_id(got) == run_id(fresh)
    n = len(rmod._RESOLVED)
    base = resolve(load_experiment(HEADLINE))
    moved = resolve(load_experiment(HEADLINE, sets=["reference.path.end_deg=60"]))
    three = resolve(load_experiment(HEADLINE, sets=["controller.compensator.subsystems[0].inputs[0].n=4"]))
    assert len(rmod._RESOLVED) == n + 2
    ranges = lambda e: [i.range for s in e.controller.compensator.subsystems for i in s.inputs]  # noqa: E731
    assert ranges(moved) != ranges(base) and three.controller.compensator.subsystems[0].inputs[0].n == 4


def test_ids_do_not_depend_on_axis_order_name_or_output_dir_or_flush():
    a = load_quick(HEADLINE, ["controller.gains.K_F=0.5,2", "controller.gains.Lambda=2,5"])
    b = load_quick(HEADLINE, ["controller.gains.Lambda=2,5", "controller.gains.K_F=0.5,2"],
                   extra_sets=["name=other", "output.dir=/tmp/elsewhere", "description=x", "output.flush_seconds=0.5"])
    assert {r.run_id for r in a.runs} == {r.run_id for r in b.runs}
    assert len({r.run_id for r in a.runs}) == 4
    assert run_id(resolved([])) != run_id(resolved(["controller.gains.K_F=1.0000001"]))
    assert run_id(resolved([])) != run_id(resolved(["output.every=2"]))      # changes what is written


def test_the_id_is_the_documented_hash_of_the_canonical_json():
    """The run id, built section by section with memoised sections, is the sha256 of the resolved
    config as one canonical JSON (``json.dumps(model_dump(mode="json"), sort_keys=True)``, name,
    description, output.dir and output.flush_seconds left out), written again here; for every
    shipped experiment, a disturbance list and the same sections twice (the memo's hits)."""
    import hashlib
    import json

    def documented(exp):
        d = exp.model_dump(mode="json")
        d.pop("name"), d.pop("description"), d["output"].pop("dir"), d["output"].pop("flush_seconds")
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    for f in sorted((ROOT / "experiments").glob("*.yaml")):
        for sets in ([], ["controller.gains.K_F=0.7"], ["output.dir=elsewhere", "name=x", "output.flush_seconds=1"]):
            exp = resolve(load_experiment(f, sets=sets))
            assert run_id(exp) == documented(exp), (f.name, sets)
            assert run_id(exp) == run_id(exp)


def test_ids_are_stable_across_processes():
    code = ("from nfexp.config import load_experiment; from nfexp.prepare import resolve; "
            "from nfexp.studies.plan import run_id; "
            f"print(run_id(resolve(load_experiment({str(HEADLINE)!r}, sets=['controller.gains.K_F=0.7']))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == run_id(resolved(["controller.gains.K_F=0.7"]))


def test_sweep_file_axes_with_several_paths_and_a_name(tmp_path):
    f = write_sweep(tmp_path, {"name": "kd", "axes": [
        {"name": "K_D", "path": ["controller.gains.K_D[0]", "controller.gains.K_D[1]"], "values": [5.0, 7.0]}]})
    sw = load_sweep_file(f)
    assert sw.name == "kd" and sw.label_columns == ["K_D"]
    assert [json.loads(r.config)["controller"]["gains"]["K_D"] for r in sw.runs] == [[5.0, 5.0], [7.0, 7.0]]


def test_default_sweep_name_is_the_file_name(tmp_path):
    f = write_sweep(tmp_path, {"axes": [{"path": "controller.gains.K_F", "values": [1.0]}]}, "my-sweep.yaml")
    assert load_sweep_file(f).name == "my-sweep"


def test_fixed_set_of_the_file_applies_to_every_run(tmp_path):
    f = write_sweep(tmp_path, {"set": ["simulation.t_end=0.25"], "axes": [
        {"path": "controller.gains.K_F", "values": [0.5, 1.0]}]})
    assert {json.loads(r.config)["simulation"]["t_end"] for r in load_sweep_file(f).runs} == {0.25}


def test_shipped_sweeps_are_valid():
    for f in sorted((ROOT / "experiments" / "sweeps").glob("*.yaml")):
        if f.name.startswith("tune"):
            continue
        r = invoke("sweep", f, "--dry-run")
        assert r.exit_code == 0, (f, r.output)
        assert r.stdout.startswith("ok: "), r.stdout


# ----------------------------------------------------------------------------- bad input


BAD_QUICK = [
    (["-p", "controller.gains.K_X=1,2"], "controller.gains.K_X = 1: no such setting"),
    (["-p", "controller.gains.K_F=-1,1"], "controller.gains.K_F = -1: Input should be greater than or equal to 0"),
    (["-p", "controller.gains.K_F=1,1.0"], "are the same experiment"),
    (["-p", "controller.gains.K_F=logspace(0,2)"], "logspace(a, b, n) takes three numbers"),
    (["-p", "controller.gains.K_F=1", "-p", "controller.gains.K_F=2"], "also set by axes[0]"),
    (["-p", "controller.gains.K_D=[1,1],[2,2]", "-p", "controller.gains.K_D[0]=3"], "also set by axes[0]"),
    (["-p", "controller.gains.K_F"], "expected PATH=VALUES"),
    (["-p", "controller.gains.K_F="], "no values"),
    (["-p", "controller..K_F=1"], "not a valid path"),
    (["-p", "controller.gains.K_F=010"], "010"),
    (["-p", "controller.gains.K_F=1", "--set", "controller.gains.K_F=2"], "also set by"),
    (["-p", "controller.gains.K_F=1", "--rank", "speed"], "--rank 'speed'"),
    (["-p", "controller.gains.K_F=1", "--jobs", "0"], "--jobs 0"),
    (["-p", "controller.gains.K_F=1", "--repeats", "0"], "--repeats"),
    (["-z", "controller.gains.K_F=1,2", "-z", "controller.gains.Lambda=1,2,3"], "the -z lists must have the same length"),
    (["-z", "controller.gains.K_X=1,2"], "-z controller.gains.K_X=1,2: controller.gains.K_X = 1: no such setting"),
]


@pytest.mark.parametrize("args,needle", BAD_QUICK, ids=[" ".join(a) for a, _ in BAD_QUICK])
def test_bad_quick_sweeps_exit_2_and_write_nothing(tmp_path, args, needle):
    out = tmp_path / "sweep"
    lines = assert_bad(invoke("sweep", HEADLINE, *args, "--out", out), out)
    assert needle in lines[0], lines


def test_one_line_per_problem(tmp_path):
    out = tmp_path / "sweep"
    lines = assert_bad(invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=-1,-2,1", "-p", "plant.m1=0,1",
                              "--out", out), out, n=3)
    assert sorted(ln.split(": ", 2)[2].split(":")[0] for ln in lines) == [
        "controller.gains.K_F = -1", "controller.gains.K_F = -2", "plant.m1 = 0"]


BAD_FILES = [
    # (id, sweep file body, what the message says, the text of the line it names or None)
    ("empty-axis", {"axes": [{"path": "controller.gains.K_F", "values": []}]}, "axes[0].values = []", "values: []"),
    ("unknown-key", {"axes": [{"path": "controller.gains.K_F", "values": [1], "vals": 2}]},
     "axes[0].vals = 2: unknown key", "vals: 2"),
    ("no-axes", {"axes": []}, "axes = []", "axes: []"),
    ("bad-type", {"axes": [{"type": "spiral", "path": "controller.gains.K_F"}]}, "unknown type", "type: spiral"),
    ("bad-path", {"axes": [{"path": "controller gains", "values": [1]}]}, "axes[0].path", "path: controller gains"),
    ("bad-value", {"axes": [{"path": "controller.gains.K_F", "values": [1, -3]}]},
     "controller.gains.K_F = -3: Input should be greater than or equal to 0 (axes[0])", "- -3"),
    ("bad-zip-value", {"axes": [{"type": "zip", "axes": [{"path": "controller.gains.K_F", "values": [1, 2]},
                                                        {"path": "plant.m1", "values": [1, -1]}]}]},
     "plant.m1 = -1: Input should be greater than 0 (axes[0])", "- -1"),
    ("bad-set", {"set": ["plant.m1=-1"], "axes": [{"path": "controller.gains.K_F", "values": [1]}]},
     "plant.m1 = -1: Input should be greater than 0 (set[0])", "- plant.m1=-1"),
    ("too-many", {"axes": [{"path": "controller.gains.K_F", "values": "linspace(0, 1, 1000)"},
                           {"path": "controller.gains.Lambda", "values": "linspace(1, 2, 1000)"}]}, "1,000,000 runs",
     "axes:"),
    ("random-range", {"axes": [{"type": "random", "n": 3, "params": [{"path": "plant.m1", "low": 2, "high": 1}]}]},
     "need low < high", "- path: plant.m1"),
    ("random-log", {"axes": [{"type": "random", "n": 3, "params": [{"path": "plant.b1", "low": 0, "high": 1,
                                                                    "scale": "log"}]}]}, "needs low > 0", "- path: plant.b1"),
    ("two-paths-no-name", {"axes": [{"path": ["controller.gains.K_D[0]", "controller.gains.K_D[1]"], "values": [1]}]},
     "several paths need a name", "- path:"),
    ("reserved-name", {"axes": [{"path": "controller.gains.K_F", "name": "status", "values": [1]}]},
     "taken by the summary", "- path: controller.gains.K_F"),
    ("bad-rank", {"rank": "speed", "axes": [{"path": "controller.gains.K_F", "values": [1]}]}, "rank = 'speed'",
     "rank: speed"),
    ("bool-number", {"axes": [{"type": "repeats", "n": True}]}, "true/false is not allowed", "n: true"),
    ("missing-base", {"base": "nowhere.yaml", "axes": [{"path": "controller.gains.K_F", "values": [1]}]},
     "base = 'nowhere.yaml'", "base: nowhere.yaml"),
]


@pytest.mark.parametrize("body,needle,at", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_bad_sweep_files_exit_2_located(tmp_path, body, needle, at):
    f = write_sweep(tmp_path, body)
    out = tmp_path / "sweep"
    lines = assert_bad(invoke("sweep", f, "--out", out), out)
    assert needle in lines[0], lines
    line = next(i + 1 for i, t in enumerate(f.read_text().splitlines()) if at in t)
    assert lines[0].startswith(f"error: {f}:{line}: "), (lines, line)


def test_an_experiment_given_as_a_sweep_file_gets_a_hint(tmp_path):
    lines = assert_bad(invoke("sweep", HEADLINE, "--out", tmp_path / "x"), tmp_path / "x")
    assert "an experiment, not a sweep file" in lines[0]


def test_unreadable_sweep_file(tmp_path):
    lines = assert_bad(invoke("sweep", tmp_path / "none.yaml", "--out", tmp_path / "x"), tmp_path / "x")
    assert "none.yaml" in lines[0]


def test_resume_of_a_folder_that_is_not_a_sweep(tmp_path):
    lines = assert_bad(invoke("sweep", "--resume", tmp_path))
    assert "not a sweep folder" in lines[0]


def test_status_of_a_folder_that_is_not_a_study(tmp_path):
    lines = assert_bad(invoke("sweep", "--status", tmp_path))
    assert "not a sweep, tuning or study folder" in lines[0]


def test_a_folder_with_other_content_is_refused(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    lines = assert_bad(invoke("sweep", HEADLINE, "-p", "simulation.t_end=0.1", "--out", out))
    assert "is not a sweep folder" in lines[0]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


# ----------------------------------------------------------------------------- schema


def test_schema_of_sweep_files_validates_the_shipped_ones():
    import jsonschema

    r = invoke("schema", "--sweep")
    assert r.exit_code == 0
    schema = json.loads(r.stdout)
    assert schema == SweepSpec.model_json_schema()
    for f in sorted((ROOT / "experiments" / "sweeps").glob("*.yaml")):
        if not f.name.startswith("tune"):
            jsonschema.validate(yaml.safe_load(f.read_text()), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"base": "x.yaml", "axes": [{"path": "a", "values": [1], "extra": 1}]}, schema)


@pytest.mark.parametrize("flag,key", [("--tune", "params"), ("--battery", "scenarios")])
def test_schema_of_tuning_and_battery_files(flag, key):
    r = invoke("schema", flag)
    assert r.exit_code == 0 and key in json.loads(r.stdout)["properties"]


def test_the_readme_examples_are_valid():
    """The sweep file and the battery the manual's studies page shows validate, and the sweep expands as it says."""
    import re

    from nfexp.studies.schemas import Battery

    sec = (ROOT / "docs" / "studies.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", sec, re.S)
    sweep = blocks[0]
    (battery,) = [b for b in blocks if b.startswith("baseline:")]
    (keep,) = [b for b in blocks if b.startswith("keep:")]        # the dataset's fields of a sweep file
    d = yaml.safe_load(sweep)
    for a in d["axes"]:
        a.setdefault("type", "grid")
    kept = SweepSpec.model_validate({**copy.deepcopy(d), **yaml.safe_load(keep)})
    assert (kept.keep, kept.decimate_hz, kept.batch_runs) == ("decimated", 100, 64)
    spec = SweepSpec.model_validate(d)
    cols, pts, probs = expand(spec.axes, 0)
    assert not probs and len(pts) == 4 * 4 * 2 * 32 * 5
    assert [c.name for c in cols][:2] == ["K_D", "controller.gains.Lambda"]
    assert Battery.model_validate(yaml.safe_load(battery)).baseline == "pd"


def test_command_line_set_overrides_the_files_set(tmp_path):
    f = write_sweep(tmp_path, {"set": ["simulation.t_end=0.25"], "axes": [{"path": "controller.gains.K_F", "values": [1.0]}]})
    sw = load_sweep_file(f, ["simulation.t_end=0.5"])
    assert json.loads(sw.runs[0].config)["simulation"]["t_end"] == 0.5


@pytest.mark.parametrize("cmd,needle", [
    (["tune", "experiments/sweeps/gains.yaml"], "a sweep file, not a tuning file: give it to nfexp sweep"),
    (["sweep", "experiments/sweeps/tune-sampled.yaml"], "a tuning file, not a sweep file: give it to nfexp tune"),
    (["disturb", "experiments/sweeps/gains.yaml"], "a sweep file, not an experiment: run it with nfexp sweep"),
    (["disturb", "experiments/headline.yaml", "--scenarios", "experiments/sweeps/gains.yaml"], "not a battery"),
    (["tune", "experiments/headline.yaml"], "an experiment, not a tuning file"),
])
def test_a_file_of_another_kind_gets_a_hint(tmp_path, cmd, needle):
    cmd = [str(ROOT / c) if c.endswith(".yaml") else c for c in cmd]
    lines = assert_bad(invoke(*cmd, "--out", tmp_path / "o"), tmp_path / "o")
    assert needle in lines[0], lines


@pytest.mark.parametrize("args", [["sweep", HEADLINE, "-p", "controller.gains.K_F=\x1b[31m"],
                                  ["run", HEADLINE, "--set", "controller.gains.K_F=\x1b[2J"]])
def test_a_control_character_is_one_error_line_not_a_crash(tmp_path, args):
    lines = assert_bad(invoke(*args, "--out", tmp_path / "o"), tmp_path / "o")
    assert "unacceptable character #x001b" in lines[0] and "\x1b" not in lines[0] and "\\x1b" in lines[0]


def test_quick_zip_axis_advances_its_lists_together():
    """-z items are one zip axis: run i takes the i-th value of each list (after the -p grid axes)."""
    from nfexp.studies.sweep import load_quick

    sw = load_quick(HEADLINE, ["controller.adaptation.F_W=10,20"], None, [],
                    zips=["controller.gains.K_F=0.5,1", "controller.gains.Lambda=2,5"])
    got = [(json.loads(r.config)["controller"]["adaptation"]["F_W"], json.loads(r.config)["controller"]["gains"]["K_F"],
            json.loads(r.config)["controller"]["gains"]["Lambda"]) for r in sw.runs]
    assert got == [(10, 0.5, 2), (10, 1, 5), (20, 0.5, 2), (20, 1, 5)]
    assert sw.label_columns == ["controller.adaptation.F_W", "controller.gains.K_F", "controller.gains.Lambda"]
