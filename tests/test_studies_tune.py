"""Tuning with Optuna: a short study at 200 Hz sampled control improves on its first trial (the
base gains, which ring), resumes from its SQLite file (nothing recomputed), retries a trial a killed
process left running, and writes best.yaml, which reproduces the best trial when run on its own."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from nfexp.cli import app
from nfexp.studies.schemas import TuneSpec
from nfexp.studies.tune import PENALTY, objective_of

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
runner = CliRunner()

TUNE = {
    "name": "t200",
    "description": "short test study",
    "base": str(HEADLINE),
    # at 200 Hz the headline gains ring from about 5 s on (the sampled force loop, K_F = 1)
    "set": ["simulation.controller=sampled", "simulation.controller_dt=0.005", "simulation.t_end=6.0",
            "metrics.force_from=2.0", "output.rulebase_every=100"],
    "params": [{"path": "controller.gains.K_F", "low": 0.05, "high": 1.0, "scale": "log"},
               {"path": "controller.adaptation.force_gain", "low": 0.0, "high": 60.0}],
    "objective": {"force_err_rms_pct": 1.0},
    "trials": 6,
    "startup_trials": 3,
    "seed": 3,
}


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def write(tmp: Path, body: dict) -> Path:
    f = tmp / "tune.yaml"
    f.write_text(yaml.safe_dump(body, sort_keys=False))
    return f


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    f = write(tmp, TUNE)
    out = tmp / "study"
    r = invoke("tune", f, "--out", out, "--jobs", 1)
    assert r.exit_code == 0, (r.output, r.exception)
    return f, out, r


def test_the_first_trial_is_the_base_and_the_study_improves_on_it(study):
    _, out, r = study
    t = pd.read_parquet(out / "summary.parquet").set_index("trial")
    assert list(t.index) == list(range(6))
    assert t.loc[0, "controller.gains.K_F"] == 1.0 and t.loc[0, "controller.adaptation.force_gain"] == 30.0
    assert t.loc[0, "force_err_rms_pct"] > 20                  # the default gains ring at 200 Hz
    assert t["objective"].min() < 0.5 * t.loc[0, "objective"]
    assert (t["objective"] == t["force_err_rms_pct"]).all()     # weight 1 on one metric
    for n, row in t.iterrows():
        cfg = yaml.safe_load((out / row["run_dir"] / "config.resolved.yaml").read_text())
        assert cfg["controller"]["gains"]["K_F"] == row["controller.gains.K_F"]
        assert 0.05 <= row["controller.gains.K_F"] <= 1.0 and 0 <= row["controller.adaptation.force_gain"] <= 60
        assert cfg["simulation"]["controller_dt"] == 0.005
    assert "best: trial" in r.stdout


def test_best_yaml_reproduces_the_best_trial(study, tmp_path):
    _, out, _ = study
    t = pd.read_parquet(out / "summary.parquet")
    best = t[t["feasible"]].sort_values("objective").iloc[0]
    info = json.loads((out / "sweep.json").read_text())
    assert info["best"]["trial"] == best["trial"] and info["kind"] == "tune"
    r = invoke("run", out / "best.yaml", "--out", tmp_path, "-q")
    assert r.exit_code == 0, r.output
    m = json.loads((Path(r.stdout.strip()) / "metrics.json").read_text())
    assert m["force_err_rms_pct"] == best["force_err_rms_pct"]
    assert "Best trial" in yaml.safe_load((out / "best.yaml").read_text())["description"]


def test_history_and_the_review_read_the_study(study):
    _, out, _ = study
    hist = (out / "history.md").read_text()
    assert hist.count("\n| ") == 7                              # header + 6 trials
    assert (out / "history.png").stat().st_size > 1000
    from nfexp.review.figures import sweep_figures
    from nfexp.review.folders import TableFolder

    figs = sweep_figures(TableFolder.read(out))
    assert sorted(figs) == ["sweep_controller_adaptation_force_gain", "sweep_controller_gains_K_F"]  # no heat map
    import matplotlib.pyplot as plt

    for f in figs.values():
        plt.close(f)

    tf = TableFolder.read(out)
    assert tf.axes == ["controller.gains.K_F", "controller.adaptation.force_gain"]
    assert "trial" not in tf.metrics and "objective" in tf.metrics


def test_the_study_resumes_from_its_sqlite_file(study, tmp_path):
    import shutil

    import optuna

    f, out0, _ = study
    out = tmp_path / "copy"
    shutil.copytree(out0, out)
    before = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/run.json")}
    t0 = pd.read_parquet(out / "summary.parquet")
    r = invoke("tune", f, "--out", out, "--jobs", 1, "--trials", 8)
    assert r.exit_code == 0, r.output
    assert "6 found finished" in r.stdout
    for p, mt in before.items():
        assert p.stat().st_mtime_ns == mt
    t = pd.read_parquet(out / "summary.parquet")
    assert list(t["trial"]) == list(range(8))
    pd.testing.assert_frame_equal(t.iloc[:6].reset_index(drop=True), t0)
    st = optuna.load_study(study_name="t200", storage=f"sqlite:///{out / 'optuna.db'}")
    assert [x.state.name for x in st.trials] == ["COMPLETE"] * 8
    assert [x.value for x in st.trials[:6]] == list(t0["objective"])


def test_a_trial_left_running_is_retried_and_not_recomputed(study, tmp_path):
    """A killed process leaves its trial RUNNING in the database: on resume it is told failed and
    its parameters are tried again, taking the run from its folder if it had finished."""
    import shutil

    import optuna

    f, out0, _ = study
    out = tmp_path / "copy"
    shutil.copytree(out0, out)
    st = optuna.load_study(study_name="t200", storage=f"sqlite:///{out / 'optuna.db'}")
    done = st.trials[2]
    st.enqueue_trial(done.params)
    stuck = st.ask()                                   # RUNNING, with the params of a finished run
    for name, dist in done.distributions.items():      # (as nfexp asks them: every parameter at once)
        stuck.suggest_float(name, dist.low, dist.high, log=dist.log)
    stuck.set_user_attr("run_id", done.user_attrs["run_id"])
    n_folders = len(list(out.glob("runs/*/*/run.json")))
    r = invoke("tune", f, "--out", out, "--jobs", 1, "--trials", 7)
    assert r.exit_code == 0, r.output
    st = optuna.load_study(study_name="t200", storage=f"sqlite:///{out / 'optuna.db'}")
    assert st.trials[stuck.number].state.name == "FAIL"
    retry = [x for x in st.trials if x.user_attrs.get("retry_of") == stuck.number]
    assert len(retry) == 1 and retry[0].state.name == "COMPLETE" and retry[0].value == done.value
    assert len(list(out.glob("runs/*/*/run.json"))) == n_folders      # the retry found the finished run


def test_the_same_study_by_a_relative_or_an_absolute_path_is_one_study(tmp_path, monkeypatch):
    """The folder's definition hash is keyed on content: the tuning file named relative to the
    working folder or absolutely (its base found through either) is the same study, resumable."""
    import shutil

    from nfexp.studies.tune import load_tune

    shutil.copy(HEADLINE, tmp_path / "base.yaml")
    f = write(tmp_path, {**TUNE, "base": "base.yaml"})
    monkeypatch.chdir(tmp_path)
    rel, ab = load_tune(Path("tune.yaml")), load_tune(f.resolve())
    assert rel.source != ab.source and rel.base.source != ab.base.source
    assert rel.definition_hash() == ab.definition_hash()
    other = load_tune(write(tmp_path, {**TUNE, "base": "base.yaml", "objective": {"e_rms": 1.0}}))
    assert other.definition_hash() != ab.definition_hash()
    # a folder made before (its hash with the paths as typed) is still this study, resumed
    from nfexp.studies.runner import Refused, open_folder
    from nfexp.studies.store import StudyFolder

    store = StudyFolder(tmp_path / "old", "tune")
    store.path.mkdir()
    store.write_info({"kind": "tune", "name": "t200", "definition_hash": ab.path_hash()})
    assert open_folder(store, ab.definition_hash(), False, "tuning study", also=(ab.path_hash(),)) is not None
    store.unlock()
    with pytest.raises(Refused):
        open_folder(store, other.definition_hash(), False, "tuning study", also=(other.path_hash(),))


#: a tuning study kept as a dataset: one parameter of two choices, so that trials share runs
TUNE_DATASET = {**TUNE, "name": "tds", "set": ["simulation.t_end=0.6", "metrics.force_from=0.2"],
                "params": [{"path": "controller.gains.K_F", "choices": [0.5, 1.0]}],
                "trials": 4, "startup_trials": 2, "keep": "decimated", "decimate_hz": 50.0, "batch_runs": 1}


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune-dataset")
    f = write(tmp, TUNE_DATASET)
    out = tmp / "study"
    r = invoke("tune", f, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 0, (r.output, r.exception)
    return f, out


def _check_trials_name_committed_runs(out: Path, n_trials: int):
    from nfexp.studies.dataset import read_summary

    trials = pd.read_parquet(out / "summary.parquet")
    runs = read_summary(out)
    assert list(trials["trial"]) == list(range(n_trials))
    assert runs["run_id"].is_unique and set(trials["run_id"]) == set(runs["run_id"])
    assert len(runs) < n_trials                                # trials shared runs; each run is stored once
    ts = pd.read_parquet(out / "timeseries", columns=["run_id"])
    assert set(ts["run_id"]) == set(runs["run_id"]) and ts.groupby("run_id").size().nunique() == 1
    by_id = runs.set_index("run_id")
    for _, t in trials.iterrows():                             # a trial's metrics are its run's
        assert t["force_err_rms_pct"] == by_id.loc[t["run_id"], "force_err_rms_pct"]
        assert t["controller.gains.K_F"] == by_id.loc[t["run_id"], "controller.gains.K_F"]
    assert not (out / "runs").exists()
    return trials, runs


def test_a_tuning_study_kept_as_a_dataset_stores_each_run_once(kept):
    _, out = kept
    trials, runs = _check_trials_name_committed_runs(out, 4)
    info = json.loads((out / "sweep.json").read_text())
    assert info["dataset"]["keep"] == "decimated" and info["dataset"]["batches"] == len(runs)   # batch_runs: 1
    from nfexp.studies.dataset import read_series

    t = read_series(out, str(runs["run_id"].iloc[0]))["t"].to_numpy()
    assert abs(t[-1] - 0.6) < 0.021 and np.allclose(np.diff(t), 1 / 50.0)       # decimate_hz: 50
    assert (out / "best.yaml").exists()


def test_a_tuning_dataset_resumes_a_batch_lost_to_a_kill(kept, tmp_path):
    """Killed after Optuna was told a trial but before its run's batch was committed: the resume
    makes that run again for the trial's row (Optuna is not told twice), each run once."""
    import shutil

    import optuna

    f, out0 = kept
    out = tmp_path / "copy"
    shutil.copytree(out0, out)
    parts = sorted((out / "summary").glob("part-*.parquet"))
    lost = pd.read_parquet(parts[-1])["run_id"].iloc[0]
    parts[-1].unlink()                                         # its timeseries part stays behind, uncommitted
    kept_mtimes = {p: p.stat().st_mtime_ns for p in parts[:-1]}
    r = invoke("tune", f, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 0, r.output
    trials, runs = _check_trials_name_committed_runs(out, 4)
    assert lost in set(runs["run_id"])
    assert all(p.stat().st_mtime_ns == mt for p, mt in kept_mtimes.items())
    st = optuna.load_study(study_name="tds", storage=f"sqlite:///{out / 'optuna.db'}")
    assert [x.state.name for x in st.trials] == ["COMPLETE"] * 4


def test_the_review_commands_read_a_tuning_dataset(kept, tmp_path):
    from nfexp.review.folders import TableFolder
    from nfexp.studies.dataset import read_series

    _, out = kept
    tf = TableFolder.read(out)
    assert "trial" in tf.table.columns and tf.axes == ["controller.gains.K_F"]
    rid = str(tf.table["run_id"].iloc[0])
    assert read_series(out, rid) is not None
    r = invoke("report", out, "-o", tmp_path / "s.html")
    assert r.exit_code == 0 and "controller.gains.K_F" in (tmp_path / "s.html").read_text(), r.output
    r = invoke("sweep", "--full-run", rid[:8], out, "-q")
    assert r.exit_code == 0, r.output
    assert (Path(r.stdout.strip()) / "timeseries.parquet").exists()


def test_a_recording_without_run_folders_is_refused_before_anything_is_written(tmp_path):
    f = write(tmp_path, TUNE_DATASET)
    r = invoke("tune", f, "--out", tmp_path / "st", "--set", "output.rerun=true", "--keep", "summary")
    assert r.exit_code == 2 and "output.rerun: true" in r.output and "--keep full" in r.output, r.output
    assert not (tmp_path / "st").exists()


def test_objective_constraints_and_penalty():
    spec = TuneSpec.model_validate({**TUNE, "objective": {"force_err_rms_pct": 2.0, "e_rms_last": 1000.0},
                                    "limits": {"e_rms_last": 0.001}})
    m = {"force_err_rms_pct": 3.0, "e_rms_last": 0.0005}
    obj, cons = objective_of(spec, "ok", m)
    assert obj == pytest.approx(2 * 3.0 + 1000 * 0.0005) and cons == [0.0, pytest.approx(-0.0005)]
    assert objective_of(spec, "diverged", m)[1][0] == 1.0           # require_ok: infeasible
    assert objective_of(spec, "ok", {**m, "e_rms_last": 0.002})[1][1] > 0
    assert objective_of(spec.model_copy(update={"require_ok": False}), "diverged", m)[1] == [pytest.approx(-0.0005)]
    assert objective_of(spec, "failed", {})[0] is None and PENALTY > 1e9


BAD = [
    ({"params": [{"path": "controller.gains.K_F", "low": 1.0, "high": 0.5}]}, "need low < high"),
    ({"params": [{"path": "controller.gains.K_F", "low": 0.0, "high": 1.0, "scale": "log"}]}, "needs low > 0"),
    ({"params": [{"path": "controller.gains.K_F", "low": -1.0, "high": 1.0}]}, "controller.gains.K_F = -1.0"),
    ({"params": [{"path": "controller.gains.K_X", "low": 0.1, "high": 1.0}]}, "no such setting"),
    ({"params": [{"path": "controller.gains.K_F", "choices": [1], "low": 0}]}, "not both"),
    ({"objective": {"speed": 1.0}}, "objective.speed"),
    ({"params": [{"path": "controller.gains.K_F", "low": 0.1, "high": 1.0},
                 {"path": "controller.gains.K_F", "low": 0.1, "high": 1.0}]}, "also set by params[0]"),
]


@pytest.mark.parametrize("change,needle", BAD, ids=[b[1] for b in BAD])
def test_bad_tuning_files_exit_2(tmp_path, change, needle):
    f = write(tmp_path, {**TUNE, **change})
    r = invoke("tune", f, "--out", tmp_path / "o")
    assert r.exit_code == 2, r.output
    lines = r.stderr.splitlines()
    assert lines and all(ln.startswith("error: ") for ln in lines) and needle in lines[0], lines
    assert not (tmp_path / "o").exists()
    assert "Traceback" not in r.output


def test_the_quick_form_needs_no_file():
    """nfexp tune BASE -p PATH=FORM: the forms map to the tuning file's parameters."""
    from conftest import EXPERIMENTS
    from nfexp.studies.tune import load_quick_tune

    tn = load_quick_tune(EXPERIMENTS / "headline.yaml", ["controller.gains.K_F=uniform(0,2)",
                                                         "controller.adaptation.F_W=loguniform(1,100)",
                                                         "controller.robust.K_z=int(0,3)",
                                                         "controller.compensator.type=choice(none,neuro_fuzzy)"], [], 7)
    p = {q.column: q for q in tn.spec.params}
    assert (p["controller.gains.K_F"].low, p["controller.gains.K_F"].high, p["controller.gains.K_F"].scale) == (0, 2, "uniform")
    assert p["controller.adaptation.F_W"].scale == "log" and p["controller.robust.K_z"].integer
    assert p["controller.compensator.type"].choices == ["none", "neuro_fuzzy"]
    assert tn.spec.trials == 7 and tn.spec.objective == {"force_err_rms_pct": 1.0} and tn.spec.require_ok
    assert tn.name.startswith("headline-tune-")


@pytest.mark.parametrize("item,needle", [
    ("controller.gains.K_F=gauss(1)", "expected PATH=FORM"),
    ("controller.gains.K_F=uniform(1)", "uniform(a, b) takes two numbers"),
    ("controller.gains.K_F=uniform(-1,2)", "-p controller.gains.K_F=uniform(-1,2): controller.gains.K_F = -1.0"),
    ("controller.gains.K_X=uniform(0,1)", "no such setting (did you mean controller.gains.K_F?)"),
    ("controller.gains.K_F=loguniform(0,2)", "log needs low > 0"),
])
def test_bad_quick_tuning_exit_2(tmp_path, item, needle):
    from conftest import EXPERIMENTS

    r = CliRunner().invoke(app, ["tune", str(EXPERIMENTS / "headline.yaml"), "-p", item, "--out", str(tmp_path / "t")])
    assert r.exit_code == 2 and needle in r.stderr, r.output
    assert not (tmp_path / "t").exists()
