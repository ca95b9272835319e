"""Issue 14: hostile inputs -- nothing lost, nothing destroyed, nothing half-said.

Grouped by the issue's sections.  Each case failed on the main of the issue (the docstring says
how); the commands run as a user runs them (a subprocess), and the check is on the file system
(what is left, what is gone) and on the one ``error:`` line.  No device is ever used as a target
(a fifo shows the same defect without risking ``/dev/*`` when the tests run as root).
"""
from __future__ import annotations

import json
import os
import shutil
import stat
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import _forkcli
from conftest import EXPERIMENTS, ROOT

HEADLINE = EXPERIMENTS / "headline.yaml"
SHORT = ["--set", "simulation.t_end=0.01"]


def cli(*args, cwd=ROOT, env=None, timeout=300):
    e = dict(os.environ, PYTHONPATH=str(ROOT))
    e.update(env or {})
    return _forkcli.run([sys.executable, "-m", "nfexp.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=e)


def one_error(p, *fragments, code=2):
    """Exit ``code``, exactly one ``error:`` line holding every fragment, no traceback."""
    assert p.returncode == code, (p.returncode, p.stdout[-1000:], p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr[-2000:]
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def a_run(tmp_path_factory) -> Path:
    """One short real run folder (made by ``nfexp run``)."""
    base = tmp_path_factory.mktemp("runs")
    p = cli("run", HEADLINE, "--out", base, "-q", *SHORT)
    assert p.returncode == 0, p.stderr
    return Path(p.stdout.strip())


def _sweep_folder(where: Path, run_dirs: dict[str, str]) -> Path:
    """A minimal sweep folder: sweep.json and summary.parquet with one axis and the given run_dir
    values (row label -> run_dir)."""
    import pandas as pd

    where.mkdir(parents=True)
    (where / "sweep.json").write_text(json.dumps({"name": "s", "axes": ["plant.m1"]}))
    df = pd.DataFrame({"plant.m1": [1.0 + i for i in range(len(run_dirs))], "e_rms": [0.1] * len(run_dirs),
                       "status": ["ok"] * len(run_dirs), "run_dir": list(run_dirs.values())})
    df.to_parquet(where / "summary.parquet")
    return where


# ============================================================================ 1. never destroy what is not ours


def test_export_never_empties_a_users_build_dir(tmp_path):
    """Was: ``shutil.rmtree(build_dir)`` -- thesis.tex and notes.txt deleted, exit 0."""
    mine = tmp_path / "mywork"
    mine.mkdir()
    (mine / "thesis.tex").write_text("\\documentclass{article}")
    (mine / "notes.txt").write_text("notes")
    p = cli("fmu", "export", "plant", HEADLINE, "-o", tmp_path / "p.fmu", "--build-dir", mine)
    one_error(p, f"--build-dir {mine}", "did not make")
    assert sorted(os.listdir(mine)) == ["notes.txt", "thesis.tex"]
    assert (mine / "thesis.tex").read_text() == "\\documentclass{article}"
    assert not (tmp_path / "p.fmu").exists()


def test_export_reuses_its_own_build_dir_and_marker_stays_out_of_the_fmu(tmp_path):
    """A folder nfexp made is emptied and rebuilt by the next export; the FMU holds no marker."""
    import zipfile

    bd = tmp_path / "bd"
    for _ in range(2):
        p = cli("fmu", "export", "plant", HEADLINE, "-o", tmp_path / "p.fmu", "--build-dir", bd)
        assert p.returncode == 0, p.stderr
    assert (bd / "modelDescription.xml").is_file()
    names = zipfile.ZipFile(tmp_path / "p.fmu").namelist()
    assert "modelDescription.xml" in names and not any(".nfexp" in n or n.endswith(".part") for n in names)


@pytest.mark.parametrize("verb", ["fmu-export", "report"])
def test_an_output_onto_a_fifo_never_replaces_it(tmp_path, a_run, verb):
    """Was: exit 0 and the fifo (as root once /dev/full) became a regular file."""
    target = tmp_path / "target"
    os.mkfifo(target)
    if verb == "report":
        p = cli("report", a_run, "-o", target)
    else:
        p = cli("fmu", "export", "plant", HEADLINE, "-o", target)
    one_error(p, f"-o {target}", "not a regular file")
    assert stat.S_ISFIFO(os.lstat(target).st_mode)
    assert sorted(os.listdir(tmp_path)) == ["target"]


def test_a_screenshot_onto_a_fifo_is_refused_before_anything(tmp_path, a_run):
    """Was: the target was unlinked before the viewer saved (as root, a device would go); without a
    Vulkan driver the refusal used to come only as exit 1 'no Vulkan driver'."""
    target = tmp_path / "shot.png"
    os.mkfifo(target)
    p = cli("screenshot", a_run, "-o", target)
    one_error(p, f"-o {target}", "not a regular file")
    assert stat.S_ISFIFO(os.lstat(target).st_mode)


def test_a_relative_run_dir_is_read_inside_the_study_folder(tmp_path, a_run, monkeypatch):
    """Was: the run_dir 'runs/r1' was looked up in the current folder first (a decoy was reported)."""
    from nfexp.review.folders import TableFolder

    sweep = _sweep_folder(tmp_path / "sweep", {"a": "runs/r1"})
    shutil.copytree(a_run, sweep / "runs" / "r1")
    decoy = tmp_path / "cwd" / "runs" / "r1"
    shutil.copytree(a_run, decoy)
    monkeypatch.chdir(tmp_path / "cwd")
    assert TableFolder.read(sweep).run_paths() == [sweep / "runs" / "r1"]


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink"])
def test_rerun_never_writes_outside_a_crafted_study(tmp_path, a_run, how):
    """Was: ``nfexp rerun SWEEP`` wrote run.rrd into the folder the summary pointed at, outside."""
    outside = tmp_path / "outside"
    shutil.copytree(a_run, outside)
    sweep_path = tmp_path / "sweep"
    if how == "dotdot":
        sweep = _sweep_folder(sweep_path, {"a": "../outside"})
    elif how == "absolute":
        sweep = _sweep_folder(sweep_path, {"a": str(outside)})
    else:
        sweep = _sweep_folder(sweep_path, {"a": "link"})
        (sweep / "link").symlink_to(outside)
    p = cli("rerun", sweep)
    if how == "absolute":          # an absolute path falls back to its last part inside: not there
        assert p.returncode in (0, 2), p.stderr
    else:
        one_error(p, "leaves the folder")
    assert not (outside / "run.rrd").exists()
    assert not any(outside.glob("*.partial"))


# ============================================================================ 7. one line, never a traceback


@pytest.mark.parametrize("verb", ["fmu-export", "report"])
def test_an_empty_output_path_is_one_line(tmp_path, a_run, verb):
    """Was: a traceback "PosixPath('.') has an empty name"."""
    p = cli("report", a_run, "-o", "") if verb == "report" else cli("fmu", "export", "plant", HEADLINE, "-o", "")
    one_error(p, "-o ", "empty path")


def test_report_onto_a_folder_leaves_no_partial(tmp_path, a_run):
    """Was: exit 2 and EXISTING_DIR.partial left behind."""
    d = tmp_path / "existing"
    d.mkdir()
    p = cli("report", a_run, "-o", d)
    one_error(p, f"-o {d}", "is a folder")
    assert sorted(os.listdir(tmp_path)) == ["existing"] and not any(d.iterdir())


def test_export_onto_a_folder_leaves_no_part(tmp_path):
    """Was: an export to a folder path left ``<folder>.part``."""
    d = tmp_path / "existing"
    d.mkdir()
    p = cli("fmu", "export", "plant", HEADLINE, "-o", d)
    one_error(p, f"-o {d}", "is a folder")
    assert sorted(os.listdir(tmp_path)) == ["existing"]


def test_output_inside_the_build_dir_is_refused(tmp_path):
    """Was: ``-o BD/x.fmu --build-dir BD`` zipped its own .part file into the FMU."""
    bd = tmp_path / "bd"
    p = cli("fmu", "export", "plant", HEADLINE, "-o", bd / "x.fmu", "--build-dir", bd)
    one_error(p, f"--build-dir {bd}", "holds the output")
    assert not bd.exists()


def test_a_build_dir_problem_names_build_dir(tmp_path):
    """Was: a --build-dir that cannot be made was blamed on -o."""
    f = tmp_path / "afile"
    f.write_text("mine")
    p = cli("fmu", "export", "plant", HEADLINE, "-o", tmp_path / "p.fmu", "--build-dir", f)
    line = one_error(p, f"--build-dir {f}", "not a folder")
    assert not line.startswith("error: -o ")
    assert f.read_text() == "mine" and not (tmp_path / "p.fmu").exists()


@pytest.mark.parametrize("verb", ["fmu-export", "report"])
def test_a_very_long_output_name_is_one_line(tmp_path, a_run, verb):
    """Was: ENAMETOOLONG as a traceback (report) or a half-done build (export)."""
    target = tmp_path / ("x" * 5000)
    p = cli("report", a_run, "-o", target) if verb == "report" else cli("fmu", "export", "plant", HEADLINE, "-o", target)
    one_error(p, "too long")
    assert os.listdir(tmp_path) == []


def test_a_compiler_that_writes_nothing_makes_no_fmu(tmp_path):
    """Was: ``CC=/bin/echo`` exit 0 with an FMU that has no binary."""
    p = cli("fmu", "export", "plant", HEADLINE, "-o", tmp_path / "p.fmu", env={"CC": "/bin/echo"})
    one_error(p, "no shared library")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("verb", ["run", "cosim"])
@pytest.mark.parametrize("how", ["long-name", "long-path", "empty"])
def test_an_unusable_results_folder_is_one_line(tmp_path, verb, how):
    """Was: ``run --out`` of 5000 characters a traceback (ENAMETOOLONG); ``cosim --out ''`` wrote
    into the current folder."""
    out = {"long-name": str(tmp_path / ("x" * 5000)), "long-path": str(tmp_path / "/".join(["y" * 200] * 25)),
           "empty": ""}[how]
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    extra = ["--controller", "python", "--plant", "python"] if verb == "cosim" else []
    p = cli(verb, EXPERIMENTS / "headline-cosim.yaml" if verb == "cosim" else HEADLINE, "--out", out, *SHORT,
            *extra, cwd=cwd)
    one_error(p, "--out", "cannot write runs there")
    assert sorted(os.listdir(tmp_path)) == ["cwd"] and os.listdir(cwd) == []


def test_a_huge_range_axis_is_one_line(tmp_path):
    """Was: ``-p 'seed=range(0,1e19)'`` an OverflowError traceback (len(range) past 2**63)."""
    p = cli("sweep", HEADLINE, "-p", "seed=range(0,1e19)", "--dry-run", "--out", tmp_path / "s")
    one_error(p, "-p seed=range(0,1e19)", "10000000000000000000 values")
    assert not (tmp_path / "s").exists()


def test_a_descending_range_counts_right():
    """The arithmetic count agrees with Python's range (independent: len(range()) where it works)."""
    from nfexp.studies.schemas import values_expression

    for a, b, step in [(10, 0, -3), (0, 10, 3), (0, 0, 1), (5, 0, 1), (0, 7, 7), (-4, 9, 2)]:
        assert values_expression(f"range({a},{b},{step})") == list(range(a, b, step))


def test_too_many_repeats_is_one_line(tmp_path):
    """Was: ``--repeats 100001`` a pydantic ValidationError traceback."""
    p = cli("sweep", HEADLINE, "--repeats", "100001", "--dry-run", "--out", tmp_path / "s")
    one_error(p, "--repeats 100001", "at most 100,000")
    assert not (tmp_path / "s").exists()


@pytest.fixture(scope="module")
def a_sweep(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("sweeps")
    p = cli("sweep", HEADLINE, "-p", "seed=1,2", *SHORT, "--keep", "full", "--out", base / "s", "-j", "1", "-q")
    assert p.returncode == 0, p.stderr
    return base / "s"


def test_status_of_a_truncated_summary_is_one_line_with_the_way_out(tmp_path, a_sweep):
    """Was: ``sweep --status`` on a truncated summary.parquet an ArrowInvalid traceback."""
    s = tmp_path / "s"
    shutil.copytree(a_sweep, s)
    f = s / "summary.parquet"
    os.truncate(f, f.stat().st_size // 2)
    p = cli("sweep", "--status", s)
    one_error(p, f"{f}: not a readable Parquet file", f"--resume {s}")
    p = cli("sweep", "--resume", s, "-q")                 # the way out works: the table is written again
    assert p.returncode == 0, p.stderr
    import pandas as pd

    assert len(pd.read_parquet(f)) == 2


def test_a_deeply_nested_resolved_config_is_one_line(tmp_path, a_run):
    """Was: a config.resolved.yaml of 20 000 nested brackets a RecursionError traceback."""
    r = tmp_path / "r"
    shutil.copytree(a_run, r)
    (r / "config.resolved.yaml").write_text("name: " + "[" * 20000 + "]" * 20000 + "\n")
    p = cli("report", r, "-o", tmp_path / "r.html")
    one_error(p, "config.resolved.yaml", "nested too deeply")
    assert not (tmp_path / "r.html").exists() and not list(tmp_path.glob("*.partial"))


def test_a_diverged_time_series_plots_without_an_error_or_warnings(tmp_path, a_run):
    """Was: an infinite angle in ``plot``: "math domain error" (math.cos), numpy RuntimeWarnings with
    source lines on stderr before it."""
    import numpy as np
    import pandas as pd

    r = tmp_path / "r"
    shutil.copytree(a_run, r)
    df = pd.read_parquet(r / "timeseries.parquet")
    df.loc[:, [c for c in df.columns if c != "t"]] = np.inf
    df.iloc[len(df) // 2:, 1:] = np.nan
    df.to_parquet(r / "timeseries.parquet")
    p = cli("plot", r, "-o", tmp_path / "fig")
    assert p.returncode == 0 and p.stderr == "", p.stderr[-2000:]
    assert (tmp_path / "fig" / "arm_path.png").stat().st_size > 0


@pytest.mark.parametrize("args", [["validate", HEADLINE], ["schema"]])
def test_stdout_on_a_full_device_is_one_line(args):
    """Was: stdout on /dev/full an OSError traceback (and 'Exception ignored' at exit)."""
    with open("/dev/full", "w") as full:              # opened for writing only: nothing is replaced
        e = dict(os.environ, PYTHONPATH=str(ROOT))
        p = _forkcli.run([sys.executable, "-m", "nfexp.cli", *map(str, args)], cwd=ROOT, stdout=full,
                         stderr=subprocess.PIPE, text=True, timeout=120, env=e)
    one_error(p, "cannot write to the standard output", "No space left", code=1)


def test_outside_text_is_never_read_as_markup(capsys):
    """Was: a message holding ``[/]`` (an FMU's GUID) raised MarkupError; "[errno 28]" was silently
    dropped from the summary."""
    from types import SimpleNamespace

    from nfexp.runs.frontdoor import summary
    from nfexp.studies.tables import rich_table
    from rich.console import Console

    msg = "write failed ([errno 28] No space left on device); GUID [/] [bold]x"
    summary("n[/]", SimpleNamespace(status="failed", message=msg, folder="/r/[red]f", metrics={}))
    out = capsys.readouterr().out
    assert msg in out and "n[/]" in out and "/r/[red]f" in out
    con = Console(record=True, width=200)
    con.print(rich_table("t[/]", ["status", "message"], [["failed", msg]]))
    text = con.export_text()
    assert msg in text and "t[/]" in text


class _FullFile:
    """A file whose writes fail with ENOSPC after a few bytes (a disk that fills up meanwhile)."""

    def __init__(self, f):
        self._f = f

    def write(self, data):
        self._f.write(data[:8])
        raise OSError(28, "No space left on device")

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()
        return False


def _disk_fills_for(monkeypatch, *suffixes):
    """Writes to files named ``*<suffix>`` fail with ENOSPC (``open`` and ``io.open`` both)."""
    import builtins
    import io

    real = builtins.open

    def fake(file, mode="r", *args, **kwargs):
        f = real(file, mode, *args, **kwargs)
        if any(c in mode for c in "wax") and str(file).endswith(suffixes):
            return _FullFile(f)
        return f

    monkeypatch.setattr(builtins, "open", fake)
    monkeypatch.setattr(io, "open", fake)


def test_a_report_on_a_full_disk_leaves_nothing(tmp_path, a_run, monkeypatch):
    """Was: a report on a full disk left ``r.html.partial``."""
    from nfexp.review.report import write_report

    _disk_fills_for(monkeypatch, ".partial")
    with pytest.raises(OSError):
        write_report(a_run, tmp_path / "r.html")
    assert os.listdir(tmp_path) == []


def test_an_export_on_a_full_disk_leaves_no_part(tmp_path, monkeypatch):
    """Was: an export onto a full disk left ``p.fmu.part``."""
    from nfexp.config import load_experiment
    from nfexp.fmu.export import export_fmu

    exp = load_experiment(HEADLINE)
    _disk_fills_for(monkeypatch, ".part")
    with pytest.raises(OSError):
        export_fmu(exp, "plant", tmp_path / "p.fmu")
    assert os.listdir(tmp_path) == []


def test_a_battery_files_item_problems_name_the_file(tmp_path):
    """Was: an item of a battery that the loader could not parse was labelled ``--set``."""
    bat = tmp_path / "bat.yaml"
    bat.write_text("scenarios:\n  a:\n    - plant.m1\n  b:\n    - \"plant.m2=[1\"\n")
    p = cli("disturb", HEADLINE, "--scenarios", bat, "--dry-run", "--out", tmp_path / "st")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 2, lines
    assert all(ln.startswith(f"error: {bat}:") and "--set" not in ln for ln in lines), lines
    assert "(scenarios.a)" in lines[0] and "(scenarios.b)" in lines[1]


# ============================================================================ 6. validation before the run


@pytest.mark.parametrize("sets,fragment", [
    (["simulation.controller=sampled", "simulation.controller_dt=1e300"], "simulation.controller_dt"),
    (["simulation.t_end=1e-10"], "shorter than one step"),
    (["plant.йm1=5"], "not a valid path"),
])
def test_validate_finds_it_before_the_run(sets, fragment):
    """Was: controller_dt 1e300 validated and the run failed in numba (raw ESC codes in run.json);
    t_end 1e-10 a 0-step run reported ok; ``plant.йm1`` silently set plant.m1."""
    args = [a for s in sets for a in ("--set", s)]
    p = cli("validate", HEADLINE, *args)
    one_error(p, fragment)


def test_an_ascii_path_still_sets():
    """The ASCII-only path keeps every path of the README working (independent: the value lands)."""
    from nfexp.config import load_experiment

    exp = load_experiment(HEADLINE, sets=["plant.m1=5", "controller.gains.K_D[1]=7"])
    assert exp.plant.m1 == 5 and exp.controller.gains.K_D[1] == 7


def test_a_run_message_has_no_terminal_escapes():
    """An error text with colour sequences (numba's) is stored plain in run.json."""
    from nfexp.runs.folder import _plain

    assert _plain("\x1b[1m\x1b[31mInt value is too large\x1b[0m\nline 2") == "Int value is too large line 2"
    assert "\x1b" not in _plain("\x1b]0;title\x07")


def test_a_battery_baseline_that_is_no_controller_is_refused(tmp_path):
    """Was: ``baseline: nosuch`` silently ignored, exit 0."""
    bat = tmp_path / "bat.yaml"
    bat.write_text("baseline: nosuch\nscenarios:\n  none: {}\ncontrollers:\n  pd: {controller: {compensator: {type: none}}}\n")
    p = cli("disturb", HEADLINE, "--scenarios", bat, "--dry-run", "--out", tmp_path / "st")
    one_error(p, f"{bat}:1: baseline", "nosuch", "no such controller")
    assert not (tmp_path / "st").exists()


TUNE = EXPERIMENTS / "sweeps" / "tune-sampled.yaml"


def test_tune_trials_over_the_cap_is_refused(tmp_path):
    """Was: ``tune --trials 1000000000000 --dry-run`` accepted (the file format caps trials at 100 000)."""
    p = cli("tune", TUNE, "--trials", "1000000000000", "--dry-run", "--out", tmp_path / "t")
    one_error(p, "--trials 1000000000000", "100,000")


def test_a_tuning_objective_no_trial_can_have_is_refused(tmp_path):
    """Was: the force error with t_end before force_from: every trial null, exit 0, no best.yaml."""
    p = cli("tune", TUNE, "--set", "simulation.t_end=1", "--dry-run", "--out", tmp_path / "t")
    one_error(p, "objective.force_err_rms_pct", "never defined")
    assert not (tmp_path / "t").exists()


def test_schema_refuses_two_schemas_at_once():
    """Was: ``schema --sweep --tune`` printed only one."""
    p = cli("schema", "--sweep", "--tune")
    one_error(p, "--sweep --tune")
    assert p.stdout == ""


# ============================================================================ 2. never lose what a run wrote

LONG = ["--set", "simulation.t_end=3000", "--set", "output.every=10", "--set", "output.rulebase_every=1000",
        "--set", "output.flush_seconds=0.5"]          # its first rows on disk within half a second


def _start_long_run(out: Path):
    """A long run in the background; returns (process, its folder) once its first rows are on disk."""
    import time

    e = dict(os.environ, PYTHONPATH=str(ROOT))
    p = _forkcli.Popen([sys.executable, "-m", "nfexp.cli", "run", HEADLINE, "--out", out, "-q", *LONG], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=e, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        found = list(out.glob("*/*/timeseries.parquet.parts/part-*.parquet"))
        if found:
            return p, found[0].parent.parent
        if p.poll() is not None:
            break
        time.sleep(0.1)
    p.kill()
    pytest.fail(f"the run wrote no rows in time: {p.communicate()[1][-2000:]}")


def _consecutive(ts, dt=1e-2):
    import numpy as np

    assert len(ts) > 0
    np.testing.assert_allclose(ts["t"].to_numpy(), np.arange(len(ts)) * dt, atol=1e-9)


def test_sighup_stops_a_run_as_sigterm_and_keeps_the_rows(tmp_path):
    """Was: SIGHUP (a closed terminal) killed the run: no timeseries.parquet, run.json 'running'."""
    import signal

    import pandas as pd

    p, folder = _start_long_run(tmp_path / "out")
    p.send_signal(signal.SIGHUP)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 129, err[-2000:]
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "interrupted" and "SIGHUP" in rec["message"]
    ts = pd.read_parquet(folder / "timeseries.parquet")
    _consecutive(ts)
    assert len(ts) == rec["rows"]


def test_after_sigkill_the_written_rows_are_readable_and_the_stale_run_is_said(tmp_path):
    """Was: after SIGKILL no rows at all (16 MB buffered, the partial file without a footer), and a
    later command did not say the run was dead."""
    import pandas as pd

    import signal

    p, folder = _start_long_run(tmp_path / "out")
    os.killpg(p.pid, signal.SIGKILL)          # the run and its watchdog (as a power cut would)
    p.communicate(timeout=60)
    ts = pd.read_parquet(folder / "timeseries.parquet.parts")
    _consecutive(ts)
    q = cli("plot", folder, "-o", tmp_path / "fig")
    assert q.returncode == 0, q.stderr[-2000:]
    (line,) = q.stderr.splitlines()
    assert line.startswith("warning: ") and f"pid {p.pid}" in line and "killed" in line
    assert (tmp_path / "fig" / "fig5_control.png").stat().st_size > 0


def test_a_run_killed_before_its_first_rule_base_part_plots(tmp_path):
    """Was (found under load: the kill came before the rule base's first part): an empty
    rulebase.parquet.parts folder made `plot` exit 2 ("columns are not nfexp's rule-base layout")."""
    r = cli("run", HEADLINE, "--out", tmp_path / "out", "-q", *SHORT)
    assert r.returncode == 0, r.stderr
    (folder,) = [p.parent for p in (tmp_path / "out").glob("*/*/run.json") if not p.parent.is_symlink()]
    (folder / "rulebase.parquet").unlink()
    (folder / "rulebase.parquet.parts").mkdir()          # the parts folder of a killed run, no part yet
    q = cli("plot", folder, "-o", tmp_path / "fig")
    assert q.returncode == 0, q.stderr[-2000:]
    assert (tmp_path / "fig" / "fig5_control.png").stat().st_size > 0


def _record_once_settled(folder: Path, timeout: float = 60.0) -> dict:
    import time

    deadline = time.time() + timeout
    while True:
        rec = json.loads((folder / "run.json").read_text())
        if rec["status"] != "running" or time.time() > deadline:
            return rec
        time.sleep(0.1)


def test_a_run_whose_process_is_killed_says_so_in_its_record(tmp_path):
    """Was: a SIGKILL of the run's process alone (the out-of-memory killer) left run.json 'running'."""
    import pandas as pd

    p, folder = _start_long_run(tmp_path / "out")
    p.kill()
    p.communicate(timeout=60)
    rec = _record_once_settled(folder)
    assert rec["status"] == "failed", rec
    assert f"pid {p.pid}" in rec["message"] and "died without writing its status" in rec["message"]
    assert "parts are kept" in rec["message"]
    _consecutive(pd.read_parquet(folder / "timeseries.parquet.parts"))
    from nfexp.studies.store import environmental

    assert environmental(rec)              # a study's resume runs it again


def test_a_run_aborted_under_a_memory_cap_never_stays_running(tmp_path):
    """Was: under a 700 MB address-space cap a run aborted inside pyarrow (std::bad_alloc, or glibc's
    "cannot allocate memory for thread-local data") and its run.json said 'running' for ever.  Where
    the abort falls varies from one try to the next; whatever it is, the record says how it ended."""
    import resource

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (700 * 2 ** 20, 700 * 2 ** 20))

    e = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "nfexp.cli", "run", HEADLINE, "--out", out, "-q",
                        "--set", "simulation.t_end=0.5"], cwd=ROOT, capture_output=True, text=True, env=e,
                       preexec_fn=cap, timeout=300)
    recs = [_record_once_settled(f.parent) for f in out.glob("*/2*/run.json")]
    assert len(recs) <= 1
    for rec in recs:
        assert rec["status"] in ("ok", "failed"), (p.returncode, rec)
        assert (rec["status"] == "ok") == (p.returncode == 0), (p.returncode, rec["message"], p.stderr[-1000:])


def test_a_second_ctrl_c_during_the_final_write_deletes_nothing(tmp_path, monkeypatch):
    """Was: a second SIGINT while the tables were being finished deleted the whole timeseries.parquet."""
    import signal

    import pandas as pd

    from nfexp.prepare import prepare
    from nfexp.runs import files, run_to_folder
    from nfexp.runs.stop import StopFlag

    real = files.ParquetStream.close

    def close(self):
        os.kill(os.getpid(), signal.SIGINT)       # the second Ctrl-C, at the start of the final write
        return real(self)

    monkeypatch.setattr(files.ParquetStream, "close", close)
    # long enough that the fifth chunk (0.1 s of wall time each) comes however fast the machine is
    # (100 s simulated ended in fewer chunks on an idle one)
    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=3000", "output.rulebase_every=1000"])
    chunks = [0]

    def progress(sim):
        chunks[0] += 1
        if chunks[0] == 5:
            os.kill(os.getpid(), signal.SIGINT)   # the first Ctrl-C: stop at the next chunk

    with StopFlag() as stop:
        try:
            r = run_to_folder(exp, tmp_path, stop=stop, progress=progress)
        except KeyboardInterrupt:
            pytest.fail("the second Ctrl-C aborted the final write")
    assert r.status == "interrupted", r.message
    ts = pd.read_parquet(r.folder / "timeseries.parquet")
    _consecutive(ts, 1e-3)
    assert len(ts) == r.record["rows"] > 0
    assert not list(r.folder.glob("*.partial")) and not list(r.folder.glob("*.parts"))


def test_a_failed_final_write_keeps_the_complete_parts(tmp_path, monkeypatch):
    """A failure while the parts are joined (a full disk at the very end) keeps every row already on
    disk, as a folder of complete parts that pandas reads as the file."""
    import pandas as pd

    from nfexp.prepare import prepare
    from nfexp.runs import files, run_to_folder

    real = files.finish

    def finish(tmp, final):
        if Path(final).name == "timeseries.parquet":            # the joined file's rename, at the very end
            raise OSError(28, "No space left on device")
        return real(tmp, final)

    monkeypatch.setattr(files, "JOIN_BYTES", 2 ** 40)             # join the parts, then fail
    monkeypatch.setattr(files, "finish", finish)
    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=60"])
    r = run_to_folder(exp, tmp_path)
    assert r.status == "failed" and "No space left" in r.message and "rows kept" in r.message
    ts = pd.read_parquet(r.folder / "timeseries.parquet")
    assert (r.folder / "timeseries.parquet").is_dir()
    _consecutive(ts, 1e-3)


def test_a_failed_runs_parts_come_back_with_dask_files_return(tmp_path, monkeypatch):
    """Was: with ``--dask-files return`` only a run folder's plain files were sent back: a failed
    run's timeseries.parquet.parts (the rows it kept) was lost with the worker's temporary folder."""
    import pandas as pd

    from nfexp.prepare import prepare
    from nfexp.runs import files
    from nfexp.studies.plan import loop_mode, run_id
    from nfexp.studies.store import StudyFolder, write_returned
    from nfexp.studies.worker import execute

    real = files.finish

    def finish(tmp, final):
        if Path(final).name == "timeseries.parquet":
            raise OSError(28, "No space left on device")
        return real(tmp, final)

    monkeypatch.setattr(files, "JOIN_BYTES", 2 ** 40)
    monkeypatch.setattr(files, "finish", finish)
    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=20"])
    rid = run_id(exp)
    res = execute({"index": 0, "run_id": rid, "config": exp.model_dump_json(), "mode": loop_mode(exp),
                   "runs_dir": str(tmp_path / "unused"), "return_files": True})
    assert res["status"] == "failed" and "No space left" in res["message"], res["message"]
    assert any(k.startswith("timeseries.parquet/") or k.startswith("timeseries.parquet.parts/") for k in res["files"])
    store = StudyFolder(tmp_path / "s", "sweep")
    folder = write_returned(store, exp.name, rid, res["files"])
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "failed"
    kept = folder / "timeseries.parquet"
    _consecutive(pd.read_parquet(kept if kept.exists() else folder / "timeseries.parquet.parts"), 1e-3)


def test_returned_files_never_leave_their_run_folder(tmp_path):
    from nfexp.studies.store import StudyFolder, write_returned

    store = StudyFolder(tmp_path / "s", "sweep")
    folder = write_returned(store, "x", "abc", {"run.json": b"{}", "../evil": b"x", "a/../../evil": b"x",
                                                "a/b/c": b"x", "/abs": b"x", "p/part-0.parquet": b"y"})
    assert sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) == ["p", "p/part-0.parquet", "run.json"]
    assert not list(tmp_path.rglob("evil"))


def test_row_groups_are_bounded_by_bytes_whatever_the_width(tmp_path):
    """Was: at least 256 rows a row group: ~200 MB groups for a 99 001-column rule base."""
    import numpy as np
    import pyarrow.parquet as pq

    from nfexp.runs.files import ParquetStream

    # 1000 columns with a 32 KiB bound: the old minimum of 256 rows a group would be 2 MB, 64x over
    # (the same ratio as 99 001 columns against 16 MB, at a cost a test can pay: the writer's time
    # grows with groups x columns)
    cols = [f"c{i}" for i in range(1000)]
    s = ParquetStream(tmp_path / "w.parquet", cols, group_bytes=2 ** 15, min_rows=1)
    x = np.arange(60 * len(cols), dtype=float).reshape(60, len(cols))
    s.write(x[:30])
    s.write(x[30:])
    out = s.close()
    f = pq.ParquetFile(out) if out.is_file() else None
    groups = ([f.metadata.row_group(i).num_rows for i in range(f.num_row_groups)] if f is not None else
              [pq.ParquetFile(q).metadata.num_rows for q in sorted(out.glob("part-*.parquet"))])
    assert max(groups) * len(cols) * 8 <= 2 ** 15 and sum(groups) == 60 and len(groups) >= 15
    np.testing.assert_array_equal(pq.read_table(out).to_pandas().to_numpy(), x)


def _groups(out: Path) -> list[int]:
    import pyarrow.parquet as pq

    if out.is_file():
        f = pq.ParquetFile(out)
        return [f.metadata.row_group(i).num_rows for i in range(f.num_row_groups)]
    return [pq.ParquetFile(q).metadata.num_rows for q in sorted(out.glob("part-*.parquet"))]


@pytest.mark.parametrize("max_bytes, want", [(2 ** 20, 16), (2 ** 16, 8)])
def test_a_wide_tables_row_groups_have_a_minimum_of_rows_within_the_memory_cap(tmp_path, max_bytes, want):
    """Was: bounded by bytes alone, a 99 001-column rule base had 21-row parts, each paying a footer
    of its width (16 MB): a 0.3 s run took 175 s.  Now at least ``min_rows`` rows a group, unless
    that would exceed ``max_bytes`` (the same ratios on 1000 columns, scaled down)."""
    import numpy as np
    import pyarrow.parquet as pq

    from nfexp.runs.files import ParquetStream

    cols = [f"c{i}" for i in range(1000)]
    s = ParquetStream(tmp_path / "w.parquet", cols, group_bytes=2 ** 15, min_rows=16, max_bytes=max_bytes)
    x = np.arange(60 * len(cols), dtype=float).reshape(60, len(cols))
    for i in range(0, 60, 5):
        s.write(x[i:i + 5])
    out = s.close()
    g = _groups(out)
    assert g[:-1] == [want] * (len(g) - 1) and sum(g) == 60 and g[-1] <= want
    assert max(g) * len(cols) * 8 <= max_bytes
    np.testing.assert_array_equal(pq.read_table(out).to_pandas().to_numpy(), x)


@pytest.mark.parametrize("wide", [False, True])
def test_the_time_flush_of_a_wide_table_waits_for_its_minimum_of_rows(tmp_path, monkeypatch, wide):
    """A narrow table is flushed by time whatever its rows (the rows of the last seconds on disk);
    a wide one only once it holds its minimum (else a slow wide run writes nothing but footers)."""
    import numpy as np

    from nfexp.runs import files

    monkeypatch.setattr(files, "WIDE_COLUMNS", 100 if wide else 10 ** 9)
    cols = [f"c{i}" for i in range(200)]
    s = files.ParquetStream(tmp_path / "w.parquet", cols, group_bytes=2 ** 30, min_rows=10,
                            flush_seconds=0.0)                           # every write is "late"
    x = np.arange(40 * len(cols), dtype=float).reshape(40, len(cols))
    for i in range(0, 40, 2):
        s.write(x[i:i + 2])
    out = s.close()
    assert s.n_parts == (4 if wide else 20)           # the parts as written (the close may join them)
    assert sum(_groups(out)) == 40


def test_a_disk_full_at_the_start_leaves_nothing(tmp_path, monkeypatch):
    """Was: exit 1 and an empty run folder with no run.json (the disk full before the first file)."""
    from nfexp.prepare import prepare
    from nfexp.runs import run_to_folder

    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=0.01"])
    _disk_fills_for(monkeypatch, ".partial")
    with pytest.raises(OSError):
        run_to_folder(exp, tmp_path / "base")
    assert os.listdir(tmp_path) == []


# ============================================================================ 4. FMU archives checked first

COSIM = EXPERIMENTS / "headline-cosim.yaml"


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("fmu")
    p = cli("fmu", "export", "plant", COSIM, "-o", d / "plant.fmu")
    assert p.returncode == 0, p.stderr
    return d / "plant.fmu"


def _crafted(src: Path, dest: Path, edit) -> Path:
    """A copy of the FMU ``src`` with its entries passed through ``edit(name, data) -> [(name, data)]``."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for i in zin.infolist():
            for name, data in edit(i.filename, zin.read(i)):
                zout.writestr(name, data)
    return dest


def _vr_too_big(name, data):
    if name == "modelDescription.xml":
        data = data.replace(b'valueReference="11"', b'valueReference="4294967307"', 1)
    return [(name, data)]


CRAFTED = {
    "absolute-entry": (lambda n, d: [(n, d)] + ([("/tmp/nfexp-evil.txt", b"x")] if n == "modelDescription.xml" else []),
                       "leaves the extraction folder"),
    "no-binaries": (lambda n, d: [] if n.startswith("binaries/") else [(n, d)], "no binaries"),
    "win64-only": (lambda n, d: [(n.replace("linux64", "win64").replace(".so", ".dll"), d)] if n.startswith("binaries/")
                   else [(n, d)], "win64"),
    "garbage-so": (lambda n, d: [(n, b"not a library" * 10)] if n.endswith(".so") else [(n, d)],
                   "not a shared library"),
    "zip-bomb": (lambda n, d: [(n, d)] + ([("resources/zeros.bin", bytes(64 * 2 ** 20))] if n == "modelDescription.xml"
                                          else []), "compressed"),
    "value-reference": (_vr_too_big, "4294967307"),
    "guid-mismatch": (lambda n, d: [(n, _other_guid(d) if n == "modelDescription.xml" else d)],
                      "was built for the GUID"),
}


def _other_guid(xml: bytes) -> bytes:
    import re

    return re.sub(rb'guid="[^"]*"', b'guid="{00000000-1111-2222-3333-444444444444}"', xml, count=1)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_binary_refuses_another_guid(tmp_path, fmi):
    """The C glue compares the GUID (FMI 3: instantiation token) it is given with its own: another
    one is refused at instantiation (the archive check above finds it before anything runs)."""
    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path = tmp_path / "p.fmu"
    p = cli("fmu", "export", "plant", COSIM, "-o", path, "--fmi", fmi)
    assert p.returncode == 0, p.stderr
    md = read_model_description(str(path))
    unzip = extract(str(path))
    try:
        for guid, ok in ((md.guid, True), ("{00000000-1111-2222-3333-444444444444}", False)):
            cls = FMU2Slave if fmi == 2 else FMU3Slave
            s = cls(guid=guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
            if ok:
                s.instantiate()
                s.terminate() if False else None
                s.freeInstance()
            else:
                with pytest.raises(Exception):
                    s.instantiate()
            s.freeLibrary()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    assert fmpy is not None


@pytest.mark.parametrize("case", list(CRAFTED) + ["bare-xml", "plant-as-controller"])
def test_a_bad_fmu_is_refused_before_anything_runs(tmp_path, plant_fmu, case):
    """Was: exit 1 and a failed run folder (or a value reference of 2**32 + 11 silently read as 11)."""
    import zipfile

    if case == "bare-xml":
        fmu = tmp_path / "modelDescription.xml"
        fmu.write_bytes(zipfile.ZipFile(plant_fmu).read("modelDescription.xml"))
        sides, fragment = ["--plant", fmu, "--controller", "python"], "not an FMU archive"
    elif case == "plant-as-controller":
        sides, fragment = ["--controller", plant_fmu, "--plant", "python"], "must take it as an input"
    else:
        edit, fragment = CRAFTED[case]
        fmu = _crafted(plant_fmu, tmp_path / "bad.fmu", edit)
        sides = ["--plant", fmu, "--controller", "python"]
    out = tmp_path / "out"
    p = cli("cosim", COSIM, *sides, "--out", out, *SHORT)
    one_error(p, fragment)
    assert not out.exists()
    assert not Path("/tmp/nfexp-evil.txt").exists()


# ============================================================================ 5. clusters that fail fast


@pytest.mark.parametrize("what", ["nothing", "http"])
def test_an_address_that_is_no_dask_scheduler_fails_fast(tmp_path, what):
    """Was: nothing listening reported after 22 s; an HTTP server there: the error printed, then the
    sweep never exited (a 3 EiB 'frame' read from "HTTP/1.1")."""
    import socket
    import time

    srv = None
    sk = socket.socket()
    sk.bind(("127.0.0.1", 0))
    port = sk.getsockname()[1]
    if what == "nothing":
        sk.close()
    else:
        sk.close()
        srv = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 20
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.1)
    try:
        t0 = time.time()
        p = cli("sweep", HEADLINE, "-p", "seed=1,2", *SHORT, "--keep", "full", "--out", tmp_path / "s", "--dask",
                f"tcp://127.0.0.1:{port}", timeout=60)
        took = time.time() - t0
    finally:
        if srv is not None:
            srv.kill()
            srv.wait()
    one_error(p, f"no Dask scheduler at tcp://127.0.0.1:{port}")
    assert took < 15 and not (tmp_path / "s").exists()


# ============================================================================ 3. studies that recover


def test_a_damaged_sweep_json_is_reported_and_force_starts_over(tmp_path, a_sweep):
    """Was: a damaged sweep.json made the folder unusable: re-running the file and --force refused."""
    s = tmp_path / "s"
    shutil.copytree(a_sweep, s)
    (s / "sweep.json").write_text('{"broken')
    args = ["sweep", HEADLINE, "-p", "seed=1,2", *SHORT, "--keep", "full", "--out", s, "-j", "1", "-q"]
    one_error(cli(*args), f"{s / 'sweep.json'}: damaged", "--force starts over")
    p = cli(*args, "--force")
    assert p.returncode == 0, p.stderr
    assert json.loads((s / "sweep.json").read_text())["state"] == "complete"


def test_force_still_refuses_a_folder_holding_other_things(tmp_path):
    """--force starts over only in a folder of nfexp's: a damaged sweep.json beside a user's file is refused."""
    s = tmp_path / "s"
    s.mkdir()
    (s / "sweep.json").write_text('{"broken')
    (s / "thesis.tex").write_text("mine")
    p = cli("sweep", HEADLINE, "-p", "seed=1,2", *SHORT, "--keep", "full", "--out", s, "-q", "--force")
    one_error(p, "not a sweep folder")
    assert (s / "thesis.tex").read_text() == "mine"


def test_a_resume_retries_a_run_that_failed_for_lack_of_disk_space(tmp_path, a_sweep):
    """Was: a run that failed on a full disk was final: a resume after freeing space did not retry it."""
    import pandas as pd

    s = tmp_path / "s"
    shutil.copytree(a_sweep, s)
    recs = sorted(s.glob("runs/*/*/run.json"))
    assert len(recs) == 2
    rec = json.loads(recs[0].read_text())
    rec.update(status="failed", message="OSError: [Errno 28] No space left on device; the tables could not be completed")
    recs[0].write_text(json.dumps(rec))
    p = cli("sweep", "--resume", s, "-q")
    assert p.returncode == 0, p.stderr
    t = pd.read_parquet(s / "summary.parquet")
    assert sorted(t["status"]) == ["ok", "ok"]
    assert len(list(s.glob("runs/*/*/run.json"))) == 3         # the failed attempt is kept beside the retry


def _with_first_run_failed_for_its_input(tmp_path, a_sweep):
    """A copy of the sweep whose first run's record says it failed for its input (not its surroundings)."""
    s = tmp_path / "s"
    shutil.copytree(a_sweep, s)
    recs = sorted(s.glob("runs/*/*/run.json"))
    rec = json.loads(recs[0].read_text())
    rec.update(status="failed", message="ValueError: something in the model")
    recs[0].write_text(json.dumps(rec))
    return s, recs


def test_a_resume_does_not_retry_a_run_that_failed_for_its_input(tmp_path, a_sweep):
    """Only failures of the surroundings are retried: another failure stays final."""
    import pandas as pd

    s, _ = _with_first_run_failed_for_its_input(tmp_path, a_sweep)
    p = cli("sweep", "--resume", s, "-q")
    assert p.returncode == 1, p.stderr
    assert sorted(pd.read_parquet(s / "summary.parquet")["status"]) == ["failed", "ok"]


def test_retry_failed_reruns_only_the_failed_runs(tmp_path, a_sweep):
    """``--retry-failed`` runs a failed run again (whatever its reason) and keeps the others as they are."""
    import pandas as pd

    s, recs = _with_first_run_failed_for_its_input(tmp_path, a_sweep)
    kept = recs[1].read_bytes(), recs[1].stat().st_mtime_ns
    p = cli("sweep", "--resume", s, "--retry-failed")
    assert p.returncode == 0, p.stderr
    assert "1 found finished" in p.stdout, p.stdout
    assert sorted(pd.read_parquet(s / "summary.parquet")["status"]) == ["ok", "ok"]
    after = sorted(s.glob("runs/*/*/run.json"))
    assert len(after) == 3                                  # the failed attempt is kept beside the retry
    assert json.loads(recs[0].read_text())["status"] == "failed"
    assert (recs[1].read_bytes(), recs[1].stat().st_mtime_ns) == kept    # the ok run is not recomputed
    p = cli("sweep", "--resume", s, "--retry-failed", "-q")              # nothing failed: nothing runs again
    assert p.returncode == 0 and len(list(s.glob("runs/*/*/run.json"))) == 3, p.stderr
    one_error(cli("sweep", "--resume", s, "--retry-failed", "--force"), "--retry-failed with --force")


@pytest.mark.parametrize("verb", ["sweep", "disturb"])
def test_status_with_retry_failed_is_refused_not_ignored(tmp_path, verb):
    one_error(cli(verb, "--status", tmp_path, "--retry-failed"), "--status DIR", "--retry-failed")


def test_retry_failed_is_refused_for_a_dataset_study(tmp_path):
    """A dataset's rows are committed once (issue 17): --retry-failed cannot replace one, so it is
    refused before anything is written, pointing at --full-run."""
    one_error(cli("sweep", HEADLINE, "-p", "controller.gains.K_F=1,2", *SHORT, "--keep", "summary",
                  "--out", tmp_path / "s", "--retry-failed"), "--retry-failed", "keep: summary", "--full-run")
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


def test_an_interrupted_cosimulation_removes_the_unzipped_fmu(tmp_path, plant_fmu, monkeypatch):
    """Was: the unzipped FMU stayed in $TMPDIR after SIGINT/SIGTERM of a co-simulation."""
    import tempfile

    from nfexp.prepare import prepare
    from nfexp.fmu.cosim import CosimSimulation
    from nfexp.runs import run_to_folder

    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    exp, _ = prepare(COSIM, sets=["simulation.t_end=100"])
    asked = [0]

    def stop():
        asked[0] += 1
        return "SIGTERM" if asked[0] > 1 else None      # after the first chunk

    seen = []

    def simulation(res, folder):
        sim = CosimSimulation(res, "python", str(plant_fmu), None, folder=folder, record={})
        seen.extend(os.listdir(tmpdir))
        return sim

    r = run_to_folder(exp, tmp_path / "out", simulation=simulation, stop=stop)
    assert r.status == "interrupted", r.message
    assert seen, "the FMU was not unzipped into the temporary folder"
    assert os.listdir(tmpdir) == []


# ============================================================================ the held-out pass, again

_SIGINT_ON_IMPORT = """
import os, signal, sys
class Hook:
    def find_spec(self, name, path=None, target=None):
        if name == "typer":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)        # Ctrl-C while the command line loads
        return None
sys.meta_path.insert(0, Hook())
from nfexp.cli import main
sys.argv = ["nfexp", "--help"]
main()
"""


def test_a_ctrl_c_while_the_command_line_loads_is_one_line():
    """Was: a Ctrl-C in the first second of any command (typer loading) printed an import's traceback
    and the process died of SIGINT."""
    e = dict(os.environ, PYTHONPATH=str(ROOT))
    # as from a terminal: a Ctrl-C-able start (a worker that ignores SIGINT would hand its children an
    # ignored SIGINT, and then there is nothing to catch: CI saw exit 0 with the help printed)
    p = subprocess.run([sys.executable, "-c", _SIGINT_ON_IMPORT], capture_output=True, text=True, env=e, timeout=60,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.returncode == 130 and p.stderr == "interrupted\n", (p.returncode, p.stderr[-2000:])
    q = subprocess.run([sys.executable, "-c", "import signal, nfexp.cli; "
                        "assert signal.getsignal(signal.SIGINT) is signal.default_int_handler"],
                       capture_output=True, text=True, env=e, timeout=60,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert q.returncode == 0, q.stderr                 # a library importing the CLI keeps its Ctrl-C


@pytest.mark.parametrize("args, fragment", [
    (["--scenarios", ""], "--scenarios : give a battery file or scenario names"),
    (["--controllers", " , "], "--controllers  , : give a battery file or controller names"),
    (["--controllers", "pd,nf-force,pd"], "controller pd given more than once"),
])
def test_a_battery_selection_that_is_empty_or_duplicated_is_refused(args, fragment):
    """Was: ``--scenarios ''`` read the current folder as the battery file ("error: .: is a folder");
    ``--controllers pd,pd`` silently ran one controller."""
    one_error(cli("disturb", HEADLINE, *args, "--dry-run"), fragment)
