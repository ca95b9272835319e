"""Every field of the study files changes what a study does, and the folder guards (lock, an
unwritable place, a Dask scheduler that does not answer, too many workers) refuse before writing.
The fields the other study tests observe are named in COVERED; the rest are observed here."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from nfexp.cli import app
from nfexp.studies.schemas import Battery, RandomAxis, SweepSpec, TuneParam, TuneSpec

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
TINY = ["simulation.t_end=0.3", "metrics.force_from=0.1", "metrics.last_window=0.1", "reference.force.rise_time=0.2"]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def dump(tmp: Path, body: dict, name: str) -> Path:
    f = tmp / name
    f.write_text(yaml.safe_dump(body, sort_keys=False))
    return f


#: fields observed by the other study tests (file: what)
COVERED = {
    "SweepSpec.name": "plan: the sweep's name", "SweepSpec.base": "plan", "SweepSpec.set": "plan: fixed overrides",
    "SweepSpec.axes": "plan", "GridAxis.type": "plan", "GridAxis.path": "plan: several paths",
    "GridAxis.name": "plan: the column", "GridAxis.values": "plan: lists and expressions", "ZipAxis.type": "plan",
    "ZipAxis.axes": "plan", "RandomAxis.type": "plan", "RandomAxis.n": "plan", "RandomAxis.params": "plan",
    "RandomParam.low": "plan", "RandomParam.high": "plan", "RandomParam.scale": "plan: log-uniform",
    "RandomParam.integer": "plan", "RandomParam.path": "plan", "RandomParam.name": "plan",
    "RepeatsAxis.type": "plan", "RepeatsAxis.n": "plan: seeds",
    "TuneSpec.name": "tune: the Optuna study's name", "TuneSpec.base": "tune", "TuneSpec.set": "tune: 200 Hz",
    "TuneSpec.params": "tune", "TuneSpec.objective": "tune: objective_of", "TuneSpec.require_ok": "tune",
    "TuneSpec.limits": "tune", "TuneSpec.trials": "tune: resume to more trials",
    "TuneSpec.start_from_base": "tune: the first trial", "TuneParam.low": "tune", "TuneParam.high": "tune",
    "TuneParam.scale": "tune", "TuneParam.path": "tune", "TuneParam.name": "shipped tune-sampled.yaml (K_D)",
    "Battery.scenarios": "disturb", "Battery.controllers": "disturb", "Battery.baseline": "disturb and here",
    "ZipMember.path": "plan", "ZipMember.values": "plan",
    "SweepSpec.keep": "dataset: decimated and summary against full", "SweepSpec.decimate_hz": "dataset: every k-th row",
    "SweepSpec.batch_runs": "dataset: parts per batch, kill -9 mid-study",
    "TuneSpec.keep": "tune: a dataset, each run once", "TuneSpec.decimate_hz": "tune: rows 1/50 s apart",
    "TuneSpec.batch_runs": "tune: a batch per run, a lost batch run again",
}
OBSERVED_HERE = {"SweepSpec.description", "SweepSpec.rank", "RandomAxis.seed", "TuneSpec.description",
                 "TuneSpec.seed", "TuneSpec.startup_trials", "TuneParam.integer", "TuneParam.choices",
                 "Battery.description", "ZipMember.name"}


def test_every_field_is_observed_somewhere():
    from nfexp.studies.schemas import GridAxis, RandomParam, RepeatsAxis, ZipAxis, ZipMember

    fields = {f"{m.__name__}.{k}" for m in (SweepSpec, GridAxis, ZipAxis, ZipMember, RandomAxis, RandomParam,
                                            RepeatsAxis, TuneSpec, TuneParam, Battery) for k in m.model_fields}
    missing = fields - set(COVERED) - OBSERVED_HERE
    assert not missing, missing


def test_sweep_description_and_rank(tmp_path):
    f = dump(tmp_path, {"description": "what this sweep asks", "base": str(HEADLINE), "set": TINY, "rank": "e_rms",
                        "keep": "full", "axes": [{"path": "controller.gains.Lambda", "values": [1.0, 8.0]}]}, "s.yaml")
    out = tmp_path / "o"
    r = invoke("sweep", f, "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    info = json.loads((out / "sweep.json").read_text())
    assert info["description"] == "what this sweep asks" and info["rank"] == "e_rms"
    t = pd.read_parquet(out / "summary.parquet").sort_values("e_rms")
    assert "best 2 by e_rms" in r.stdout
    first = next(ln for ln in r.stdout.splitlines() if ln.startswith("│"))
    assert t["run_id"].iloc[0][:8] in first


def test_zip_member_names_name_the_columns(tmp_path):
    f = dump(tmp_path, {"base": str(HEADLINE), "set": TINY, "axes": [{"type": "zip", "axes": [
        {"path": "controller.gains.K_F", "name": "kf", "values": [0.5, 1.0]},
        {"path": "controller.gains.Lambda", "name": "lam", "values": [2.0, 4.0]}]}]}, "s.yaml")
    r = invoke("sweep", f, "--dry-run")
    assert r.exit_code == 0 and "(kf, lam)" in r.stdout


def test_random_seed_defaults_to_the_base_experiments():
    from nfexp.studies.expand import expand, random_samples

    ax = RandomAxis(type="random", n=4, params=[{"path": "plant.m1", "low": 0.5, "high": 1.5}])
    _, pts, _ = expand([ax], 5)
    assert [p.labels["plant.m1"] for p in pts] == random_samples(ax.params[0], 4, 5)
    _, pts7, _ = expand([RandomAxis(type="random", n=4, seed=7, params=ax.params)], 5)
    assert [p.labels["plant.m1"] for p in pts7] == random_samples(ax.params[0], 4, 7)


TUNE = {"base": str(HEADLINE), "set": TINY + ["output.rulebase_every=30"], "objective": {"force_err_rms_pct": 1.0},
        "params": [{"path": "controller.gains.K_F", "low": 0.2, "high": 1.0},
                   {"path": "controller.gains.Lambda", "low": 1.0, "high": 8.0, "scale": "log"}],
        "trials": 3, "start_from_base": False}


def _random_draws(seed: int, n: int) -> list[tuple]:
    """What Optuna's RandomSampler with this seed draws for the two parameters, n trials."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed))
    out = []
    for _ in range(n):
        t = st.ask()
        out.append((t.suggest_float("controller.gains.K_F", 0.2, 1.0),
                    t.suggest_float("controller.gains.Lambda", 1.0, 8.0, log=True)))
        st.tell(t, 0.0)
    return out


@pytest.mark.parametrize("seed,startup", [(11, 3), (11, 0)])
def test_tune_seed_and_startup_trials(tmp_path, seed, startup):
    f = dump(tmp_path, {**TUNE, "name": "fields", "description": "a described study", "seed": seed,
                        "startup_trials": startup}, "t.yaml")
    out = tmp_path / "o"
    r = invoke("tune", f, "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    t = pd.read_parquet(out / "summary.parquet").sort_values("trial")
    got = list(zip(t["controller.gains.K_F"], t["controller.gains.Lambda"]))
    if startup == 3:                 # the random start: Optuna's RandomSampler with the study's seed
        assert got == _random_draws(seed, 3) != _random_draws(seed + 1, 3)
    else:                            # TPE from the first trial on: not the random draws
        assert got != _random_draws(seed, 3)
    assert json.loads((out / "sweep.json").read_text())["description"] == "a described study"


def test_tune_choices_and_integers(tmp_path):
    body = {**TUNE, "name": "cat", "set": TINY, "trials": 4, "startup_trials": 4, "params": [
        {"path": "controller.compensator.initial_weights", "choices": ["zeros", "fit"]},
        {"path": "output.rulebase_every", "low": 5, "high": 50, "integer": True},
        {"path": "controller.gains.K_D", "name": "K_D", "choices": [[10.0, 10.0], [20.0, 20.0]]}]}
    out = tmp_path / "o"
    r = invoke("tune", dump(tmp_path, body, "t.yaml"), "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    t = pd.read_parquet(out / "summary.parquet")
    assert set(t["controller.compensator.initial_weights"]) <= {"zeros", "fit"}
    assert t["output.rulebase_every"].dtype == np.int64 and t["output.rulebase_every"].between(5, 50).all()
    assert set(t["K_D"]) <= {"[10.0, 10.0]", "[20.0, 20.0]"}              # lists as JSON text
    for _, row in t.iterrows():
        cfg = yaml.safe_load((out / row["run_dir"] / "config.resolved.yaml").read_text())
        assert cfg["controller"]["compensator"]["initial_weights"] == row["controller.compensator.initial_weights"]
        assert cfg["output"]["rulebase_every"] == row["output.rulebase_every"]
        assert json.dumps(cfg["controller"]["gains"]["K_D"]) == row["K_D"]
        rb = pd.read_parquet(out / row["run_dir"] / "rulebase.parquet")
        assert len(rb) == 300 // row["output.rulebase_every"] + 1
    info = json.loads((out / "sweep.json").read_text())
    assert info["axes"][0]["choices"] == ["zeros", "fit"] and info["axes"][1]["integer"] is True


def test_battery_description_and_baseline(tmp_path):
    f = dump(tmp_path, {"description": "my battery", "baseline": "nf", "scenarios": {"none": {}},
                        "controllers": {"pd": {"controller": {"compensator": {"type": "none"}, "robust": {"K_z": 0.0}}},
                                        "nf": {}}}, "b.yaml")
    out = tmp_path / "o"
    r = invoke("disturb", HEADLINE, "--scenarios", f, *[x for s in TINY for x in ("--set", s)], "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    info = json.loads((out / "study.json").read_text())
    assert info["description"] == "my battery" and info["baseline"] == "nf"
    t = pd.read_parquet(out / "study.parquet").set_index("controller")
    md = (out / "study.md").read_text().split("## force error RMS [%]")[1]
    row = next(ln for ln in md.splitlines() if ln.startswith("| none |"))
    ratio = t.loc["pd", "force_err_rms_pct"] / t.loc["nf", "force_err_rms_pct"]
    assert f"({ratio:.2g}x)" in row.split("|")[2] and "x)" not in row.split("|")[3]


# ----------------------------------------------------------------------------- folder guards


def test_a_folder_being_run_is_refused(tmp_path):
    from nfexp.studies.store import StudyFolder

    out = tmp_path / "o"
    other = StudyFolder(out, "sweep")
    other.lock()
    try:
        r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=1", *[x for s in TINY for x in ("--set", s)],
                   "--out", out)
        assert r.exit_code == 2 and "being run by another process" in r.stderr, r.output
        assert sorted(p.name for p in out.iterdir()) == [".lock"]
    finally:
        other.unlock()


@pytest.mark.parametrize("args,needle", [
    (["--out", "FILE/sub"], "is not a folder"),
    (["--dask", "nonsense://here"], "--dask nonsense://here: cannot start or reach the Dask scheduler"),
    (["--jobs", "100000"], "--jobs 100000: more than 4 worker processes per core"),
])
def test_guards_refuse_before_writing(tmp_path, args, needle):
    (tmp_path / "FILE").write_text("x")
    args = [a.replace("FILE", str(tmp_path / "FILE")) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "o")]
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=1", *args)
    assert r.exit_code == 2, r.output
    assert needle in r.stderr and len(r.stderr.splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()
