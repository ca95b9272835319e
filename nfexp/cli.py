"""The ``nfexp`` command line: a thin layer over :mod:`nfexp.config` and :mod:`nfexp.results`.

Exit codes: 0 done, 1 the run failed or diverged, 2 bad input (one line per problem on stderr,
naming the config path, the value and the reason; nothing is written).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import List, Optional

import typer

from .config import ConfigError, Experiment, load_experiment, schema_markdown

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Adaptive neuro-fuzzy force/position control of a constrained two-link arm: "
                       "experiments from YAML, results to Parquet.")

SET_HELP = ("Override a setting: path.to.key=value (value parsed as YAML, e.g. "
            "--set controller.gains.K_F=0.5 --set controller.gains.K_D=[5,5]); repeatable.")


def _bad_input(err: ConfigError) -> typer.Exit:
    for p in err.problems:
        typer.echo(f"error: {p}", err=True)
    return typer.Exit(2)


def _load(file: str, sets: list[str]) -> Experiment:
    try:
        return load_experiment(file, sets=sets)
    except ConfigError as err:
        raise _bad_input(err)


@app.command()
def run(file: str = typer.Argument(..., metavar="FILE", help="experiment YAML file"),
        set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR", help="base results folder (default: output.dir of the file)"),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the run folder"),
        rerun: bool = typer.Option(False, "--rerun", help="also write run.rrd, the Rerun recording (output.rerun)")):
    """Simulate an experiment; write results/<name>/<run-id>/ and print a summary."""
    from .build import resolve
    from .runs import run_to_folder

    exp = _load(file, (set_ or []) + (["output.rerun=true"] if rerun else []))
    try:
        exp = resolve(exp)  # every problem is reported before anything is written
    except ConfigError as err:
        raise _bad_input(err)
    base = Path(out if out is not None else exp.output.dir)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as ex:
        where = f"--out {out}" if out is not None else f"{file}: output.dir = {exp.output.dir!r}"
        typer.echo(f"error: {where}: cannot create the results folder ({ex.strerror})", err=True)
        raise typer.Exit(2)
    try:
        r = run_to_folder(exp, base, command=_COMMAND)
    except OSError as ex:
        typer.echo(f"error: cannot write the run under {base} ({ex})", err=True)
        raise typer.Exit(1)
    if quiet:
        typer.echo(str(r.folder))
    else:
        _summary(exp.name, r)
    raise typer.Exit(0 if r.status == "ok" else 1)


def _summary(name: str, r) -> None:
    from rich.console import Console
    from rich.table import Table

    m = r.metrics
    con = Console()
    tab = Table(title=f"{name}: {r.status}", show_header=True)
    tab.add_column("metric")
    tab.add_column("value", justify="right")
    tab.add_column("unit")
    rows = [("e_rms", 1e3, "mrad"), ("e_max", 1e3, "mrad"), ("e_rms_last", 1e3, "mrad"),
            ("e_max_last", 1e3, "mrad"), ("force_err_rms_pct", 1, "%"), ("force_err_max_pct", 1, "%"),
            ("h_max", 1, "m^2"), ("effort_rms", 1, "N m"), ("sim_s", 1, "s"), ("wall_s", 1, "s"),
            ("realtime_factor", 1, "x")]
    for key, scale, unit in rows:
        v = m.get(key)
        tab.add_row(key, "-" if v is None else f"{v * scale:.4g}", unit)
    con.print(tab)
    if r.status != "ok":
        con.print(f"[bold red]{r.status}[/]: {r.message}")
    con.print(f"run folder: {r.folder}")


@app.command()
def validate(file: str = typer.Argument(..., metavar="FILE", help="experiment YAML file"),
             set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
             resolved: bool = typer.Option(False, "--resolved", help="print the resolved experiment as YAML")):
    """Check an experiment file (and overrides) without running it."""
    from .build import resolve
    from .config import dump_yaml

    exp = _load(file, set_ or [])
    if resolved:
        try:
            typer.echo(dump_yaml(resolve(exp)), nl=False)
        except ConfigError as err:
            raise _bad_input(err)
    else:
        typer.echo(f"ok: {file} ({exp.name})")


@app.command()
def schema(markdown: bool = typer.Option(False, "--markdown", help="the config reference table instead of JSON Schema")):
    """Print the experiment JSON Schema (for editors) or the Markdown reference."""
    if markdown:
        typer.echo(schema_markdown(), nl=False)
    else:
        typer.echo(json.dumps(Experiment.model_json_schema(), indent=2))


from .review.cli import register as _register_review  # noqa: E402  (rerun, view, screenshot, plot, report)

_register_review(app)

_COMMAND: list[str] | None = None
"""The command line the user typed, when run as the ``nfexp`` program (recorded in run.json)."""


def main() -> None:
    """The ``nfexp`` program: records the command line, then runs the app."""
    global _COMMAND
    _COMMAND = ["nfexp", *sys.argv[1:]]
    app()


if __name__ == "__main__":
    main()
