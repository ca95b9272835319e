"""The ``nfexp`` command line: a thin layer over :mod:`nfexp.build`, :mod:`nfexp.runs` and friends.

Exit codes: 0 done; 1 the run failed or diverged (what was computed is kept and run.json says so);
2 bad input (one line per problem on stderr, naming the file and line or the --set, the config
path, the value and the reason; nothing is written); 130 / 143 / 129 the run was interrupted by SIGINT /
SIGTERM / SIGHUP (a closed terminal or ssh session is treated as SIGTERM; the rows so far are kept,
run.json says "interrupted").
"""
from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import List, Optional

import typer

from .text import escape

# Nothing heavy is imported here or by the commands' registration (numba, pandas, pyarrow, scipy,
# matplotlib, dask, optuna, fmpy, rerun, even pydantic): each command imports what it needs when it
# runs, so `nfexp --help` starts as fast as typer itself (tests/test_startup.py checks it).

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Adaptive neuro-fuzzy force/position control of a constrained two-link arm: "
                       "experiments from YAML, results to Parquet.")

def _versions(verbose: bool) -> str:
    """``nfexp X.Y.Z``; with ``verbose`` also Python's and the versions of the packages whose APIs
    nfexp follows (read from the installed metadata: nothing is imported)."""
    import platform
    from importlib import metadata

    from .version import __version__

    lines = [f"nfexp {__version__}"]
    if verbose:
        lines.append(f"python {platform.python_version()} ({sys.executable})")
        for dist in ("numba", "llvmlite", "numpy", "rerun-sdk", "fmpy", "pydantic", "typer", "pyarrow", "pandas"):
            try:
                lines.append(f"{dist} {metadata.version(dist)}")
            except metadata.PackageNotFoundError:
                lines.append(f"{dist} not installed")
    return "\n".join(lines)


def _version_option(value: bool) -> None:
    if value:
        verbose = any(a in ("-v", "--verbose") for a in sys.argv[1:])
        typer.echo(_versions(verbose))
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version_option,
                                       help="print the version and exit (with -v: also numba's, rerun-sdk's, "
                                            "fmpy's and the other core packages')"),
          verbose: bool = typer.Option(False, "--verbose", "-v", help="with --version: the packages' versions too")):
    """Adaptive neuro-fuzzy force/position control of a constrained two-link arm: experiments from
    YAML, results to Parquet."""


SET_HELP = ("Override a setting: path.to.key=value (value parsed as YAML, e.g. "
            "--set controller.gains.K_F=0.5 --set controller.gains.K_D=[5,5]); repeatable.")


def _bad_input(err) -> typer.Exit:
    """Exit 2 with one ``error:`` line per problem of a :class:`nfexp.config.ConfigError`."""
    for p in err.problems:
        typer.echo(f"error: {p}", err=True)
    return typer.Exit(2)


def _prepare(file: str, sets: list[str]):
    """The resolved experiment and its blocks, or exit 2 with every problem."""
    from .build import prepare
    from .config import ConfigError

    try:
        return prepare(file, sets=sets, on_read=compile_notice)
    except ConfigError as err:
        raise _bad_input(err)


def _plain_models() -> None:
    """Load the models uncompiled (as ``NFEXP_JIT=0``) if nothing has loaded them yet: ``validate``
    evaluates them a few hundred times, far less than numba's compile or cache load costs.  The
    environment is left as it was (a child process still compiles)."""
    if "nfexp.jit" in sys.modules:
        return
    old = os.environ.get("NFEXP_JIT")
    os.environ["NFEXP_JIT"] = "0"
    try:
        import nfexp.jit  # noqa: F401  (reads the switch once, at import)
    finally:
        if old is None:
            del os.environ["NFEXP_JIT"]
        else:
            os.environ["NFEXP_JIT"] = old


def compile_notice(exp) -> None:
    """One line on stderr when the kernels this experiment needs are not compiled yet (the first
    run after an install or an upgrade), so the wait that follows is not a blank terminal."""
    from .sim.loops import cold_kernels

    if cold_kernels(exp):
        typer.echo("compiling the simulation kernels once (about 15 s); later runs start at once", err=True)


def writable_base(base: str) -> str | None:
    """Why runs cannot be written under ``base`` (None if they can); creates nothing."""
    from .runs.files import base_problem

    return base_problem(base)


def _cost_table(est: dict, free: int | None) -> str:
    mb = est["disk_bytes"] / 1e6
    lines = [f"steps            {est['steps']:,}",
             f"signal table     {est['rows']:,} rows x {est['columns']} columns",
             f"rule-base table  {est['rulebase_rows']:,} rows x {est['rulebase_columns']} columns",
             f"disk             about {mb:,.1f} MB (uncompressed float64; Parquet is usually smaller)",
             f"time             about {est['seconds']:,.1f} s on the reference 2-core machine"]
    if free is not None and est["disk_bytes"] > free:
        lines.append(f"warning          only {free / 1e6:,.1f} MB free where it would be written")
    return "\n".join(lines)


@app.command()
def run(file: str = typer.Argument(..., metavar="FILE", help="experiment YAML file"),
        set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR", help="base results folder (default: output.dir of the file)"),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the run folder (no progress bar)"),
        dry_run: bool = typer.Option(False, "--dry-run", help="check the file and print what the run would cost; run nothing"),
        rerun: bool = typer.Option(False, "--rerun", help="also write run.rrd, the Rerun recording (output.rerun)")):
    """Simulate an experiment; write results/<name>/<run-id>/ and print a summary.

    Ctrl-C, SIGTERM or SIGHUP stops the run at its next chunk (within about 0.2 s), keeps every row so far
    and marks it interrupted (exit 130 / 143 / 129); a second Ctrl-C aborts at once (but never
    during the final write of the files).
    """
    from .review import run_to_folder          # runs' own, with the run.rrd step (review.after_hooks)
    from .runs.folder import estimate, free_bytes
    from .runs.stop import StopFlag

    # every problem is reported before anything is written
    exp, _ = _prepare(file, (set_ or []) + (["output.rerun=true"] if rerun else []))
    from .fmu.scheme import force_loop_warnings

    for w in force_loop_warnings(exp):
        typer.echo(f"warning: {w}", err=True)
    where = out if out is not None else exp.output.dir
    why = writable_base(where)
    if why:
        blame = f"--out {out!r}" if out is not None else f"{file}: output.dir = {exp.output.dir!r}"
        typer.echo(escape(f"error: {blame}: cannot write runs there ({why})"), err=True)
        raise typer.Exit(2)
    est = estimate(exp)
    if dry_run:
        typer.echo(_cost_table(est, free_bytes(Path(where))))
        raise typer.Exit(0)
    try:
        Path(where).mkdir(parents=True, exist_ok=True)
    except OSError as ex:
        blame = f"--out {out!r}" if out is not None else f"{file}: output.dir = {exp.output.dir!r}"
        typer.echo(escape(f"error: {blame}: cannot write runs there ({ex.strerror})"), err=True)
        raise typer.Exit(2)
    free = free_bytes(Path(where))
    if free is not None and est["disk_bytes"] > free and not quiet:
        typer.echo(f"warning: the run may need about {est['disk_bytes'] / 1e6:,.0f} MB; "
                   f"{free / 1e6:,.0f} MB are free under {where}", err=True)
    show = not quiet and sys.stderr.isatty() and est["seconds"] > 2.0
    with StopFlag() as stop, _progress(show, exp.simulation.t_end) as progress:
        try:
            r = run_to_folder(exp, Path(where), command=_COMMAND, stop=stop, progress=progress)
        except KeyboardInterrupt:
            typer.echo("interrupted: aborted at once (a second Ctrl-C)", err=True)
            raise typer.Exit(130)
        except OSError as ex:
            typer.echo(escape(f"error: cannot write the run under {where} ({ex})"), err=True)
            raise typer.Exit(1)
    if r.status == "interrupted":
        typer.echo(escape(f"interrupted: {r.message}; run folder: {r.folder}"), err=True)
        raise typer.Exit(128 + (stop.signum or signal.SIGINT))
    if quiet:
        typer.echo(str(r.folder))
    else:
        _summary(exp.name, r)
    raise typer.Exit(0 if r.status == "ok" else 1)


class _progress:
    """A rich progress bar on stderr (simulated time against t_end), or nothing."""

    def __init__(self, show: bool, t_end: float):
        self.show, self.t_end = show, t_end
        self.bar = None

    def __enter__(self):
        if not self.show:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[t]}"),
                            TimeRemainingColumn(), console=Console(stderr=True), transient=True)
        self.bar.__enter__()
        self.task = self.bar.add_task("simulating", total=self.t_end, t="")

        def update(sim):
            self.bar.update(self.task, completed=sim.t_stop, t=f"{sim.t_stop:.4g} / {self.t_end:g} s")
        return update

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


def _summary(name: str, r) -> None:
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from .metricdefs import SUMMARY, metric_scale, metric_unit

    m = r.metrics
    con = Console()
    tab = Table(title=Text(f"{name}: {r.status}"), show_header=True)      # Text: outside text, no markup
    tab.add_column("metric")
    tab.add_column("value", justify="right")
    tab.add_column("unit")
    for key in SUMMARY:
        v = m.get(key)
        tab.add_row(key, "-" if v is None else f"{v * metric_scale(key):.4g}", metric_unit(key))
    con.print(tab)
    if r.status != "ok":
        con.print(Text.assemble((str(r.status), "bold red"), f": {r.message}"))
    con.print(Text(f"run folder: {r.folder}"))


@app.command()
def validate(file: str = typer.Argument(..., metavar="FILE", help="experiment YAML file"),
             set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
             resolved: bool = typer.Option(False, "--resolved", help="print the resolved experiment as YAML")):
    """Check an experiment file (and overrides) as `run` would, and print what the run would cost."""
    _plain_models()                            # checking compiles nothing: the models run as plain Python
    from .config import dump_yaml
    from .runs.folder import estimate

    exp, _ = _prepare(file, set_ or [])
    if resolved:
        typer.echo(dump_yaml(exp), nl=False)
    else:
        typer.echo(escape(f"ok: {file} ({exp.name})"))
        typer.echo(_cost_table(estimate(exp), None))


@app.command()
def schema(markdown: bool = typer.Option(False, "--markdown", help="the config reference table instead of JSON Schema"),
           sweep: bool = typer.Option(False, "--sweep", help="the JSON Schema of sweep files (nfexp sweep)"),
           tune: bool = typer.Option(False, "--tune", help="the JSON Schema of tuning files (nfexp tune)"),
           battery: bool = typer.Option(False, "--battery", help="the JSON Schema of scenario/controller files (nfexp disturb)")):
    """Print the experiment JSON Schema (for editors) or the Markdown reference."""
    from .config import Experiment, schema_markdown

    given = [f for f, on in (("--markdown", markdown), ("--sweep", sweep), ("--tune", tune), ("--battery", battery)) if on]
    if len(given) > 1:
        typer.echo(f"error: {' '.join(given)}: give one of them (each prints one schema)", err=True)
        raise typer.Exit(2)
    if sweep or tune or battery:
        from .studies.schemas import schema_of

        typer.echo(json.dumps(schema_of("sweep" if sweep else "tune" if tune else "battery"), indent=2))
    elif markdown:
        typer.echo(schema_markdown(), nl=False)
    else:
        typer.echo(json.dumps(Experiment.model_json_schema(), indent=2))


from .review.cli import register as _register_review  # noqa: E402  (rerun, view, screenshot, plot, report)

_register_review(app)
from .fmu.cli import register as _register_fmu  # noqa: E402  (fmu export, cosim)

def _stop_flag(*a, **kw):
    from .runs.stop import StopFlag

    return StopFlag(*a, **kw)


_register_fmu(app, summary=lambda name, r: _summary(name, r), command=lambda: _COMMAND, stop=_stop_flag)

from .studies.cli import register as _register_studies  # noqa: E402  (sweep, tune, disturb)

_register_studies(app)

_COMMAND: list[str] | None = None
"""The command line the user typed, when run as the ``nfexp`` program (recorded in run.json)."""


def main() -> None:
    """The ``nfexp`` program: records the command line, then runs the app."""
    global _COMMAND
    _COMMAND = ["nfexp", *sys.argv[1:]]
    try:
        app()
    except KeyboardInterrupt:      # Ctrl-C before a run started (or while importing): nothing written
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except OSError as ex:
        if not _stdout_failed(ex):
            raise
        _silence_stdout()
        print(f"error: cannot write to the standard output ({ex.strerror or ex})", file=sys.stderr)
        sys.exit(1)


def _stdout_failed(ex: OSError) -> bool:
    """``ex`` was raised writing the standard output (a full disk, /dev/full, a closed pipe)."""
    tb = ex.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        if code.co_name == "echo" and "click" in code.co_filename and not tb.tb_frame.f_locals.get("err"):
            return True
        tb = tb.tb_next
    return False


def _silence_stdout() -> None:
    """Point the standard output at /dev/null so that the final flush at exit raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    main()
