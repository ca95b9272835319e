"""The Dask path: a LocalCluster on loopback (its scheduler address given as --dask tcp://...) gives
the same summary as the local process pool, with the run folders written by the workers (shared
filesystem) or sent back to the client (--dask-files return)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from nfexp.cli import app

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
ARGS = ["-p", "controller.gains.K_F=0.5,1,2", "-p", "controller.adaptation.F_W=5,20", "--set", "simulation.t_end=0.5",
        "--set", "metrics.force_from=0.1", "--set", "metrics.last_window=0.2", "--set", "reference.force.rise_time=0.2"]
SAME = ["controller.gains.K_F", "controller.adaptation.F_W", "run_id", "seed", "e_rms", "e_max", "e_rms_last",
        "tip_err_rms_last", "force_err_rms_pct", "force_err_max_pct", "h_max", "effort_rms", "samples", "status",
        "message", "run_dir"]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as c:
        yield c.scheduler_address


@pytest.fixture(scope="module")
def pool_summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool") / "s"
    r = invoke("sweep", HEADLINE, *ARGS, "--keep", "full", "--out", out, "--jobs", 2)
    assert r.exit_code == 0, r.output
    return pd.read_parquet(out / "summary.parquet")


@pytest.mark.parametrize("files", ["shared", "return"])
def test_dask_gives_the_same_summary_as_the_pool(cluster, pool_summary, tmp_path, files):
    out = tmp_path / "s"
    assert cluster.startswith("tcp://127.0.0.1:")
    r = invoke("sweep", HEADLINE, *ARGS, "--keep", "full", "--out", out, "--dask", cluster, "--dask-files", files)
    assert r.exit_code == 0, (r.output, r.exception)
    got = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(got[SAME], pool_summary[SAME])
    info = json.loads((out / "sweep.json").read_text())
    assert info["executor"] == {"kind": "dask", "address": cluster, "workers": 2, "files": files}
    for d in got["run_dir"]:
        rec = json.loads((out / d / "run.json").read_text())
        assert rec["status"] == "ok"
        assert (out / d / "timeseries.parquet").exists() and (out / d / "metrics.json").exists()
    # the runs ran in the cluster's worker processes, not here
    import os

    pids = {json.loads((out / d / "run.json").read_text())["pid"] for d in got["run_dir"]}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def test_dask_gives_the_same_dataset_as_the_pool(cluster, tmp_path):
    """keep: decimated on the cluster: the dataset's summary and series equal the local pool's."""
    outs = {}
    for how, extra in (("pool", ["--jobs", 2]), ("dask", ["--dask", cluster])):
        outs[how] = tmp_path / how
        r = invoke("sweep", HEADLINE, *ARGS, "--keep", "decimated", "--out", outs[how], *extra)
        assert r.exit_code == 0, (r.output, r.exception)
    cols = [c for c in SAME if c != "run_dir"]
    a, b = (pd.read_parquet(outs[h] / "summary").sort_values("run_id").reset_index(drop=True) for h in ("pool", "dask"))
    assert len(a) == 6
    pd.testing.assert_frame_equal(a[cols], b[cols])
    sa, sb = (pd.read_parquet(outs[h] / "timeseries").sort_values(["run_id", "t"]).reset_index(drop=True)
              for h in ("pool", "dask"))
    pd.testing.assert_frame_equal(sa, sb)
    assert json.loads((outs["dask"] / "sweep.json").read_text())["executor"]["kind"] == "dask"
    assert not (outs["dask"] / "runs").exists()
