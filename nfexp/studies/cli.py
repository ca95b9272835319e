"""The study commands of ``nfexp``: ``sweep``, ``tune``, ``disturb`` (registered by :func:`register`).

Each is a thin layer over :mod:`nfexp.studies`.  Exit codes:

* 0 - every run finished (a diverged run is a result, recorded with its status);
* 1 - finished, but some run failed (raised), or ``--fail-fast`` stopped at a failed or diverged
  run, or a worker process died (the finished runs are kept: resume to run the rest);
* 2 - bad input: one ``error:`` line per problem (file and line, the config path, the value, the
  reason), nothing run, nothing written; also a folder that holds another study;
* 130 / 143 / 129 - stopped by SIGINT / SIGTERM / SIGHUP: the finished runs are in the table, the running ones
  stopped at their next chunk (their run.json says interrupted), the rest not started.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ..metricdefs import DEFAULT_RANK
from ..text import escape

JOBS_HELP = "worker processes (default: the cores)"
DASK_HELP = ("run on Dask: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster of --jobs "
             "worker processes")
FILES_HELP = ("with --dask: 'shared' (workers write the run folders into the study folder: a filesystem "
              "every worker sees at the same path) or 'return' (workers send the files back to this process)")
SET_HELP = "override every run's config: path.to.key=value (as nfexp run --set); repeatable"


def _bad(problems) -> typer.Exit:
    for p in problems:
        typer.echo(escape(f"error: {p}"), err=True)
    return typer.Exit(2)


class _Bar:
    """A rich progress bar on stderr: done / total, ok, diverged, failed, running, ETA."""

    def __init__(self, show: bool, total: int, label: str):
        self.show, self.total, self.label = show, total, label
        self.bar = None
        self.started = False

    def __enter__(self):
        if not self.show:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        # no refresh thread: the bar is redrawn from the study's own loop (workers are forked)
        self.bar = Progress(TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[counts]}", markup=False), TimeElapsedColumn(), TextColumn("ETA"),
                            TimeRemainingColumn(), console=Console(stderr=True), auto_refresh=False, transient=False)
        self.bar.__enter__()
        self.task = None
        return self.update

    def update(self, counts) -> None:
        text = (f"ok {counts.ok}  diverged {counts.diverged}  failed {counts.failed}  running {counts.running}"
                + (f"  elsewhere {counts.elsewhere}" if counts.elsewhere else ""))
        if self.task is None:           # runs found finished count from the start (no speed sample)
            self.task = self.bar.add_task(self.label, total=counts.total, completed=counts.finished, counts=text)
        else:
            self.bar.update(self.task, completed=counts.finished, counts=text)
        self.bar.refresh()

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


class _Checking:
    """A progress bar on stderr while many runs are built and checked (only on a terminal, and
    only for more than 200 runs)."""

    def __init__(self, show: bool):
        self.show, self.bar, self.task, self.shown = show, None, None, 0

    def __call__(self, k: int, n: int) -> None:
        if not self.show or n <= 200:
            return
        if self.bar is None:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("checking runs"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                                console=Console(stderr=True), auto_refresh=False, transient=True)
            self.bar.__enter__()
            self.task = self.bar.add_task("", total=n)
        self.bar.update(self.task, completed=k)
        if k - self.shown >= 50 or k == n:         # (a parallel plan reports a chunk of runs at a time)
            self.bar.refresh()
            self.shown = k
        if k == n:
            self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _show_progress(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


def _exit_code(outcome, signals) -> int:
    if outcome.state == "interrupted":
        return signals.exit_code
    if outcome.state in ("fail-fast", "worker-died"):
        return 1
    return 1 if outcome.counts.failed else 0


def _report_end(outcome, folder: Path, quiet: bool) -> None:
    c = outcome.counts
    if quiet:
        typer.echo(str(folder))
    else:
        typer.echo(escape(f"{c.finished} of {c.total} runs finished (ok {c.ok}, diverged {c.diverged}, failed {c.failed}"
                          + (f"; {c.reused} found finished" if c.reused else "") + f"): {folder}"))
    if outcome.state == "interrupted":
        typer.echo(escape(f"interrupted ({outcome.reason}): the finished runs are in the table, the rest not run; "
                          f"run the same command again (or --resume {folder}) to complete it"), err=True)
    elif outcome.state == "fail-fast":
        typer.echo(escape(f"stopped (--fail-fast): {outcome.reason}"), err=True)
    elif outcome.state == "worker-died":
        typer.echo(escape(f"stopped: {outcome.reason}; resume to run the rest"), err=True)


def _print_best(table, metric: str, columns: list[str], top: int, title: str, metrics=None, info=None) -> None:
    from rich.console import Console

    from .tables import best_table, rich_table

    header, rows, right = best_table(table, metric, columns, top, metrics, info)
    if not rows:
        return
    Console().print(rich_table(title, header, rows, right=right))


def _metrics_option(metrics: Optional[str]) -> Optional[list]:
    """``--metrics a,b``: the metrics of the table, each one of nfexp's (exit 2 otherwise)."""
    from .schemas import METRICS

    if metrics is None:
        return None
    chosen = [m.strip() for m in metrics.split(",") if m.strip()]
    bad = [m for m in chosen if m not in METRICS]
    if not chosen or bad:
        raise _bad([f"--metrics {metrics}: give metric names, each one of {', '.join(METRICS)}"])
    return chosen


def _on_event(quiet: bool):
    def event(kind, spec, res):
        if not quiet and res.get("status") == "failed":
            typer.echo(escape(f"failed: run {spec.run_id} ({', '.join(f'{k}={v}' for k, v in spec.labels.items())}): "
                              f"{res.get('message', '')}"), err=True)
    return event


RETRY_HELP = ("run again the runs the folder holds as failed (a resume always retries a run that failed for "
              "its surroundings: a full disk, memory, a killed worker; this retries the others too); the "
              "finished runs are kept")


def _options(jobs, dask, dask_files, fail_fast, force, stale_after, retry_failed=False):
    from .runner import Options

    if dask_files not in ("shared", "return"):
        raise _bad([f"--dask-files {dask_files!r}: one of shared, return"])
    if jobs is not None and jobs < 1:
        raise _bad([f"--jobs {jobs}: must be at least 1"])
    if dask is not None:
        from .executors import dask_problem

        why = dask_problem(dask)            # within seconds, before anything is written
        if why:
            raise _bad([f"--dask {dask}: {why}"])
    if retry_failed and force:
        raise _bad(["--retry-failed with --force: --force starts over (every run is done again); give one of them"])
    return Options(jobs=jobs, dask=dask, dask_files=dask_files, fail_fast=fail_fast, force=force,
                   stale_after=stale_after, retry_failed=retry_failed)


def _status_cmd(folder: str, rank: Optional[str], top: int, metrics=None) -> None:
    from .store import DamagedFile
    from .sweep import status

    try:
        st = status(Path(folder))
    except (FileNotFoundError, DamagedFile) as ex:
        raise _bad([str(ex)])
    info = st["info"]
    running = ("being run now" if st["busy"] else "not running now") + (
        f" (last by pid {info.get('pid')} on {info.get('host')})" if info.get("host") else "")
    typer.echo(escape(f"{st['kind']} {info.get('name', Path(folder).name)}: {info.get('state', 'state unknown')}, "
                      f"{running}" + (f"; updated {info['updated_utc']}" if info.get("updated_utc") else "")))
    tab = st["table"]
    parts = [f"{k} {v}" for k, v in sorted(st["by_status"].items())] + [f"{k} {v}" for k, v in st["states"].items() if v]
    typer.echo(escape(f"{len(tab)} of {st['planned'] or '?'} runs finished; " + ", ".join(parts)))
    metric = rank or info.get("rank") or ("objective" if st["kind"] == "tune" else DEFAULT_RANK)
    cols = [a if isinstance(a, str) else a.get("name") or a.get("path") for a in info.get("axes", [])
            if isinstance(a, (str, dict))] or \
        [c for c in ("scenario", "controller", "trial") if c in tab.columns]
    if len(tab) and metric in tab.columns:
        _print_best(tab, metric, cols, top, f"best {min(top, len(tab))} by {metric}", metrics, info)
    elif len(tab):
        typer.echo(escape(f"no column {metric} in the table"))


def _check_keep(keep: str | None, decimate_hz: float | None) -> None:
    """``--keep`` and ``--decimate-hz`` of any study command, checked as the study files' ``keep``
    and ``decimate_hz`` fields are (:data:`nfexp.studies.schemas.KeepSpec`: the one definition)."""
    from pydantic import ValidationError

    from .schemas import KeepSpec

    given = {k: v for k, v in (("keep", keep), ("decimate_hz", decimate_hz)) if v is not None}
    try:
        KeepSpec.model_validate(given)
    except ValidationError as err:
        shown = {k: f"{v:g}" if isinstance(v, float) else repr(v) for k, v in given.items()}
        raise _bad([f"--{str(e['loc'][0]).replace('_', '-')} {shown[e['loc'][0]]}: {e['msg']}"
                    for e in err.errors()]) from None


def _keep_option(default: str):
    return typer.Option(None, "--keep", metavar="summary|decimated|full",
                        help=f"what a run leaves (default: {default}): full, a run folder each; decimated, one "
                             f"dataset of the summary and the time series at --decimate-hz; summary, the summary only")


DECIMATE_HELP = "with keep decimated: the rate of the stored time series [Hz] (default 100)"


def sweep_cmd(
        file: Optional[str] = typer.Argument(None, metavar="SWEEP.yaml|EXPERIMENT.yaml",
                                             help="a sweep file, or with -p a base experiment (with --full-run: "
                                                  "a sweep folder)"),
        param: Optional[List[str]] = typer.Option(None, "-p", "--param", metavar="PATH=VALUES",
                                                  help="a grid axis: values a,b,c (YAML) or linspace(a,b,n), "
                                                       "logspace(a,b,n), geomspace(a,b,n), range(a,b[,step]); repeatable"),
        zip_: Optional[List[str]] = typer.Option(None, "-z", "--zip", metavar="PATH=VALUES",
                                                 help="quick form: the -z lists are one zip axis, advanced together "
                                                      "(equal lengths; values as -p); repeatable"),
        repeats: Optional[int] = typer.Option(None, "--repeats", metavar="N",
                                              help="quick form: N repeats with seeds derived from the base seed"),
        set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR",
                                          help="the sweep folder (default: <output.dir>/sweeps/<name>)"),
        jobs: Optional[int] = typer.Option(None, "--jobs", "-j", metavar="N", help=JOBS_HELP),
        dask: Optional[str] = typer.Option(None, "--dask", metavar="ADDRESS|local", help=DASK_HELP),
        dask_files: str = typer.Option("shared", "--dask-files", metavar="shared|return", help=FILES_HELP),
        resume: Optional[str] = typer.Option(None, "--resume", metavar="DIR",
                                             help="resume the sweep in DIR from the definition it stores"),
        force: bool = typer.Option(False, "--force", help="start over: clear a folder that holds another (or the same) sweep"),
        fail_fast: bool = typer.Option(False, "--fail-fast", help="stop at the first failed or diverged run"),
        retry_failed: bool = typer.Option(False, "--retry-failed", help=RETRY_HELP),
        rank: Optional[str] = typer.Option(None, "--rank", metavar="METRIC", help="rank the best runs by this metric "
                                           f"(default: the file's rank, {DEFAULT_RANK})"),
        top: int = typer.Option(10, "--top", min=0, metavar="N", help="rows of the table of best runs"),
        metrics: Optional[str] = typer.Option(None, "--metrics", metavar="M1,M2,...",
                                              help="the metrics of the table besides the rank (default: force error, "
                                                   "tip error, effort)"),
        status_dir: Optional[str] = typer.Option(None, "--status", metavar="DIR",
                                                 help="show the progress and best runs of the study in DIR (it may run elsewhere)"),
        stale_after: float = typer.Option(3600.0, "--stale-after", metavar="SECONDS", min=0.0,
                                          help="a run another host says is running is taken as killed after this long"),
        dry_run: bool = typer.Option(False, "--dry-run", help="build and check every run, print the count; run nothing"),
        keep: Optional[str] = _keep_option("the file's keep, decimated"),
        decimate_hz: Optional[float] = typer.Option(None, "--decimate-hz", metavar="HZ",
                                                    help=DECIMATE_HELP.replace("(default 100)",
                                                                               "(default: the file's decimate_hz, 100)")),
        full_run: Optional[str] = typer.Option(None, "--full-run", metavar="RUN_ID",
                                               help="with a sweep folder DIR as the argument: run RUN_ID (or a "
                                                    "unique prefix) again from its stored config, in full "
                                                    "(DIR/runs/<name>/<id>: every table and the record)"),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the sweep folder")):
    """Run a parameter sweep: every run's config built and checked first, then run in parallel
    (local processes or Dask), resumable, into one sweep folder with summary.parquet (keep: full)
    or one Parquet dataset (keep: summary | decimated)."""
    from ..config import ConfigError
    from .schemas import METRICS
    from .sweep import default_folder, from_definition, load_quick, run_sweep

    if full_run is not None:
        if not file or param or zip_ or resume or status_dir or keep or decimate_hz is not None:
            raise _bad([f"--full-run {full_run}: give the sweep folder as the only argument (nfexp sweep --full-run "
                        f"RUN_ID DIR), and no -p, --resume, --status, --keep or --decimate-hz"])
        _full_run(file, full_run, quiet)
        return
    _check_keep(keep, decimate_hz)
    if status_dir is not None:
        if file or param or zip_ or resume or retry_failed:
            raise _bad(["--status DIR: give no sweep file, -p, --resume or --retry-failed with it"])
        _status_cmd(status_dir, rank, top, _metrics_option(metrics))
        return
    shown = _metrics_option(metrics)
    if rank is not None and rank not in METRICS:
        raise _bad([f"--rank {rank!r}: one of {', '.join(METRICS)}"])
    opts = _options(jobs, dask, dask_files, fail_fast, force, stale_after, retry_failed)
    try:
        if resume is not None:
            if file or param or repeats is not None or set_ or keep or decimate_hz is not None:
                raise _bad(["--resume DIR: give no sweep file, -p, --repeats, --set, --keep or --decimate-hz with it "
                            "(the folder holds the definition)"])
            from .store import _read_json

            info = _read_json(Path(resume) / "sweep.json")
            if not info or info.get("kind") != "sweep" or "definition" not in info:
                raise _bad([f"--resume {resume}: not a sweep folder (no readable sweep.json with its definition)"])
            sw = from_definition(info["definition"], str(Path(resume) / "sweep.json"))
            folder = Path(resume)
        else:
            if file is None:
                raise _bad(["give a sweep file, or a base experiment with -p PATH=VALUES (or --status DIR, --resume DIR)"])
            checking = _Checking(_show_progress(quiet))
            try:
                if param or zip_ or repeats is not None:
                    sw = load_quick(Path(file), param or [], repeats, set_ or [], progress=checking, zips=zip_ or [])
                else:
                    sw = _load_sweep_or_explain(Path(file), set_ or [], progress=checking)
            finally:
                checking.close()
            if keep is not None:
                sw.keep = keep
            if decimate_hz is not None:
                sw.decimate_hz = float(decimate_hz)
            folder = Path(out) if out is not None else default_folder(sw)
    except ConfigError as err:
        raise _bad([str(p) for p in err.problems])
    metric = rank or sw.rank
    if dry_run:
        typer.echo(escape(f"ok: {len(sw.runs)} runs ({', '.join(sw.label_columns)}); sweep folder {folder}"))
        return
    signals, (outcome, rows) = _campaign(run_sweep, sw, folder, opts, quiet, len(sw.runs), sw.name,
                                         "sweep", "resume to complete the sweep")
    _report_end(outcome, folder, quiet)
    if not quiet and top:
        from .store import StudyFolder

        _print_best(StudyFolder(folder, "sweep").read_table(), metric, sw.label_columns, top,
                    f"best {min(top, outcome.counts.finished)} by {metric}", shown)
    raise typer.Exit(_exit_code(outcome, signals))


def _full_run(folder: str, run_id: str, quiet: bool) -> None:
    """``--full-run RUN_ID DIR``: the run again from its stored config, into a run folder of DIR,
    through ``nfexp run``'s front door (its summary, its exit codes: 0 ok, 1 diverged or failed,
    130 / 143 / 129 interrupted)."""
    from ..review import after_hooks
    from ..runs import frontdoor
    from .sweep import full_run_of

    try:
        exp, base, attempt = full_run_of(Path(folder), run_id)
    except LookupError as ex:
        raise _bad([f"--full-run {run_id}: {ex}"])
    raise frontdoor.execute(exp, base, quiet=quiet, run_id=attempt, after=after_hooks())


def _campaign(run, study, folder, opts, quiet, total, name, what, again):
    """Run a sweep, study or tuning (``run``) under the stop flag and a progress bar; map its failures
    to exit codes (2 refused, 130 aborted at once, 1 unwritable).  Returns (signals, its result)."""
    from ..runs import frontdoor
    from .campaign import Signals
    from .runner import Refused

    with Signals() as signals, _Bar(_show_progress(quiet), total, name) as progress:
        try:
            return signals, run(study, folder, opts, stop=signals, progress=progress, on_event=_on_event(quiet))
        except Refused as ex:
            raise _bad(ex.problems)
        except KeyboardInterrupt:
            raise frontdoor.aborted(again)
        except OSError as ex:
            raise frontdoor.unwritable(what, folder, ex)


def _load_sweep_or_explain(path: Path, sets: list[str], progress=None):
    """A sweep file (an experiment or another study file given instead gets a hint)."""
    from .sweep import load_sweep_file

    return load_sweep_file(path, sets, progress=progress)


def _print_pivots(rows, scenarios, controllers, baseline) -> None:
    from rich.console import Console

    from .disturb import pivots
    from .tables import rich_table

    con = Console()
    for title, header, body in pivots(rows, scenarios, controllers, baseline):
        con.print(rich_table(f"{title} (ratio to {baseline})", header, body))


def disturb_cmd(
        base: Optional[str] = typer.Argument(None, metavar="BASE.yaml", help="the base experiment"),
        scenarios: Optional[str] = typer.Option(None, "--scenarios", metavar="FILE|NAMES",
                                                help="a battery file (scenarios: and optionally controllers:), or "
                                                     "comma-separated names of the battery's scenarios"),
        controllers: Optional[str] = typer.Option(None, "--controllers", metavar="FILE|NAMES",
                                                  help="a file with controllers:, or comma-separated names of the "
                                                       "battery's controllers (default: all)"),
        set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR",
                                          help="the study folder (default: <output.dir>/studies/<name>)"),
        jobs: Optional[int] = typer.Option(None, "--jobs", "-j", metavar="N", help=JOBS_HELP),
        dask: Optional[str] = typer.Option(None, "--dask", metavar="ADDRESS|local", help=DASK_HELP),
        dask_files: str = typer.Option("shared", "--dask-files", metavar="shared|return", help=FILES_HELP),
        force: bool = typer.Option(False, "--force", help="start over: clear a folder that holds another (or the same) study"),
        fail_fast: bool = typer.Option(False, "--fail-fast", help="stop at the first failed or diverged run"),
        retry_failed: bool = typer.Option(False, "--retry-failed", help=RETRY_HELP),
        status_dir: Optional[str] = typer.Option(None, "--status", metavar="DIR", help="show the progress of the study in DIR"),
        stale_after: float = typer.Option(3600.0, "--stale-after", metavar="SECONDS", min=0.0,
                                          help="a run another host says is running is taken as killed after this long"),
        keep: Optional[str] = _keep_option("full"),
        decimate_hz: Optional[float] = typer.Option(None, "--decimate-hz", metavar="HZ", help=DECIMATE_HELP),
        show_battery: bool = typer.Option(False, "--show-battery", help="print the default battery (YAML) and exit"),
        dry_run: bool = typer.Option(False, "--dry-run", help="build and check every run, print the count; run nothing"),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the study folder")):
    """Run the base experiment under a battery of disturbance scenarios for each controller; write
    study.parquet and study.md (each metric and its ratio to the PD baseline)."""
    from ..config import ConfigError
    from .disturb import DEFAULT_BATTERY, load_study, run_disturb
    from .sweep import default_folder

    if show_battery:
        typer.echo(DEFAULT_BATTERY.read_text(), nl=False)
        return
    if status_dir is not None:
        if base or retry_failed:
            raise _bad(["--status DIR: give no base experiment or --retry-failed with it"])
        _status_cmd(status_dir, None, 10)
        return
    if base is None:
        raise _bad(["give the base experiment (or --status DIR, --show-battery)"])
    _check_keep(keep, decimate_hz)
    opts = _options(jobs, dask, dask_files, fail_fast, force, stale_after, retry_failed)
    try:
        st = load_study(Path(base), scenarios, controllers, set_ or [])
    except ConfigError as err:
        raise _bad([str(p) for p in err.problems])
    if keep is not None:
        st.keep = keep
    if decimate_hz is not None:
        st.decimate_hz = float(decimate_hz)
    folder = Path(out) if out is not None else default_folder(st, "studies")
    if dry_run:
        typer.echo(escape(f"ok: {len(st.runs)} runs ({len(st.scenarios)} scenarios x {len(st.controllers)} "
                          f"controllers); study folder {folder}"))
        return
    signals, (outcome, rows) = _campaign(run_disturb, st, folder, opts, quiet, len(st.runs), st.name,
                                         "study", "run it again to complete the study")
    _report_end(outcome, folder, quiet)
    if not quiet:
        _print_pivots(rows, list(st.scenarios), list(st.controllers), st.baseline)
    raise typer.Exit(_exit_code(outcome, signals))


def tune_cmd(
        file: Optional[str] = typer.Argument(None, metavar="TUNE.yaml|EXPERIMENT.yaml",
                                             help="a tuning file, or with -p a base experiment"),
        param: Optional[List[str]] = typer.Option(None, "-p", "--param", metavar="PATH=FORM",
                                                  help="quick form: a searched parameter, FORM one of uniform(a,b), "
                                                       "loguniform(a,b), int(a,b), choice(a,b,...); repeatable"),
        trials: Optional[int] = typer.Option(None, "--trials", metavar="N", min=1,
                                             help="finished trials to reach (default: the file's)"),
        set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR",
                                          help="the study folder (default: <output.dir>/tune/<name>)"),
        jobs: Optional[int] = typer.Option(None, "--jobs", "-j", metavar="N", help="trials in flight: " + JOBS_HELP),
        dask: Optional[str] = typer.Option(None, "--dask", metavar="ADDRESS|local", help=DASK_HELP),
        dask_files: str = typer.Option("shared", "--dask-files", metavar="shared|return", help=FILES_HELP),
        force: bool = typer.Option(False, "--force", help="start over: clear a folder that holds another (or the same) study"),
        status_dir: Optional[str] = typer.Option(None, "--status", metavar="DIR", help="show the progress of the study in DIR"),
        stale_after: float = typer.Option(3600.0, "--stale-after", metavar="SECONDS", min=0.0,
                                          help="a run another host says is running is taken as killed after this long"),
        top: int = typer.Option(10, "--top", min=0, metavar="N", help="rows of the table of best trials"),
        metrics: Optional[str] = typer.Option(None, "--metrics", metavar="M1,M2,...",
                                              help="the metrics of the table besides the objective (default: force "
                                                   "error, tip error, effort)"),
        dry_run: bool = typer.Option(False, "--dry-run", help="check the file (each parameter at both ends); run nothing"),
        keep: Optional[str] = _keep_option("the file's keep, full"),
        decimate_hz: Optional[float] = typer.Option(None, "--decimate-hz", metavar="HZ", help=DECIMATE_HELP),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the study folder")):
    """Search gains and rates with Optuna (TPE, persistent in the folder's optuna.db): every trial
    an ordinary run; best.yaml is the best feasible trial as a ready experiment.  With keep summary
    or decimated the runs go into one dataset (a run once, however many trials ask for it) and
    summary.parquet has a row per trial naming its run."""
    from ..config import ConfigError
    from .tune import load_quick_tune, load_tune, run_tune

    if status_dir is not None:
        if file or param:
            raise _bad(["--status DIR: give no tuning file with it"])
        _status_cmd(status_dir, "objective", top, _metrics_option(metrics))
        return
    shown = _metrics_option(metrics)
    if file is None:
        raise _bad(["give a tuning file (or --status DIR)"])
    _check_keep(keep, decimate_hz)
    opts = _options(jobs, dask, dask_files, False, force, stale_after)
    try:
        tn = load_quick_tune(Path(file), param, set_ or [], trials) if param else load_tune(Path(file), set_ or [], trials)
    except ConfigError as err:
        raise _bad([str(p) for p in err.problems])
    given = {k: v for k, v in (("keep", keep), ("decimate_hz", decimate_hz)) if v is not None}
    if given:
        tn.spec = tn.spec.model_copy(update=given)
    from json import loads

    out_dir = loads(tn.base.prepare(tn.fixed, {})[0].model_dump_json())["output"]["dir"]
    folder = Path(out) if out is not None else Path(out_dir) / "tune" / tn.name
    if dry_run:
        typer.echo(escape(f"ok: {tn.spec.trials} trials over {', '.join(tn.columns)}; study folder {folder}"))
        return
    signals, (outcome, rows, best) = _campaign(run_tune, tn, folder, opts, quiet, tn.spec.trials, tn.name,
                                               "study", "run it again to resume the study")
    _report_end(outcome, folder, quiet)
    if not quiet:
        from .store import StudyFolder

        if best is None:
            typer.echo("no feasible trial yet", err=True)
        else:
            typer.echo(escape(f"best: trial {best['trial']}, objective {best['objective']:.6g} "
                              f"({', '.join(f'{c} = {best[c]!r}' for c in tn.columns)}); {folder / 'best.yaml'}"))
        if top:
            store = StudyFolder(folder, "tune")
            _print_best(store.read_table(), "objective", tn.columns, top, f"best {min(top, len(rows))} trials", shown,
                        store.info() or {})
    raise typer.Exit(_exit_code(outcome, signals))


def register(app: typer.Typer) -> None:
    """Add the study commands to the ``nfexp`` app."""
    app.command("sweep")(sweep_cmd)
    app.command("tune")(tune_cmd)
    app.command("disturb")(disturb_cmd)
