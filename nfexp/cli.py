"""The ``nfexp`` command line: a thin layer over :mod:`nfexp.prepare`, :mod:`nfexp.runs` and friends.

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


def _interrupted_while_loading(signum, frame):   # noqa: ARG001 - a signal handler's signature
    os.write(2, b"interrupted\n")
    os._exit(130)


# a Ctrl-C while the command line loads (typer, click: most of the start-up) ends as a Ctrl-C before
# a run starts (main: "interrupted", exit 130, nothing written), not with an import's traceback; the
# handler is the default again once this module is loaded (a library importing it keeps its Ctrl-C)
_SIGINT_BEFORE = signal.getsignal(signal.SIGINT)
_QUIET_LOAD = _SIGINT_BEFORE is signal.default_int_handler
if _QUIET_LOAD:
    try:
        signal.signal(signal.SIGINT, _interrupted_while_loading)
    except ValueError:            # not the main thread: leave it
        _QUIET_LOAD = False

import typer  # noqa: E402

from .text import escape  # noqa: E402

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


def _prepare(file: str, sets: list[str]):
    """The resolved experiment and its blocks, or exit 2 with every problem (the front door)."""
    from .runs import frontdoor

    return frontdoor.prepare(file, sets)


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
    from .fmu.scheme import force_loop_warnings
    from .review import after_hooks
    from .runs import frontdoor

    # every problem is reported before anything is written
    # (a dry run compiles no loop: no notice of a compile that does not come)
    exp, _ = frontdoor.prepare(file, (set_ or []) + (["output.rerun=true"] if rerun else []), notice=not dry_run)
    for w in force_loop_warnings(exp):
        frontdoor.warn(w)
    base = frontdoor.results_base(exp, out, file, create=not dry_run)
    if dry_run:
        raise frontdoor.dry_run(exp, base)
    raise frontdoor.execute(exp, base, quiet=quiet, after=after_hooks())


@app.command()
def validate(file: str = typer.Argument(..., metavar="FILE", help="experiment YAML file"),
             set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
             resolved: bool = typer.Option(False, "--resolved", help="print the resolved experiment as YAML")):
    """Check an experiment file (and overrides) as `run` would, and print what the run would cost."""
    _plain_models()                            # checking compiles nothing: the models run as plain Python
    from .config import dump_yaml
    from .runs.folder import estimate

    exp, _ = _prepare(file, set_ or [])
    if exp.cosim.controller.fmu not in (None, "fmu", "python") or exp.cosim.plant.fmu not in (None, "fmu", "python"):
        from .fmu.checks import check_sides   # the FMUs the cosim: section names, as cosim opens them
        from .fmu.sides import CosimError

        try:
            check_sides(exp)
        except CosimError as ex:
            typer.echo(escape(f"error: {ex}"), err=True)
            raise typer.Exit(2)
    if resolved:
        typer.echo(dump_yaml(exp), nl=False)
    else:
        typer.echo(escape(f"ok: {file} ({exp.name})"))
        from .runs.frontdoor import cost_table

        typer.echo(cost_table(estimate(exp), None))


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

_register_fmu(app)

from .studies.cli import register as _register_studies  # noqa: E402  (sweep, tune, disturb)

_register_studies(app)

if _QUIET_LOAD and signal.getsignal(signal.SIGINT) is _interrupted_while_loading:
    signal.signal(signal.SIGINT, _SIGINT_BEFORE)

def main() -> None:
    """The ``nfexp`` program: records the command line, then runs the app."""
    from .runs import frontdoor     # light: imports nothing until a command runs

    frontdoor.COMMAND = ["nfexp", *sys.argv[1:]]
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
