"""The ``nfexp fmu`` and ``nfexp cosim`` commands: a thin layer over :mod:`nfexp.fmu`.

Exit codes as ``nfexp run``: 0 done, 1 the co-simulation failed or diverged (what was computed is
kept), 2 bad input or no C compiler (one ``error:`` line each, nothing written), 130 / 143
/ 129 interrupted by SIGINT / SIGTERM / SIGHUP between chunks (the rows so far are kept).
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

fmu_app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                      help="Export the controller, the plant or the loop as FMI co-simulation FMUs / SSP.")

SET_HELP = "Override a setting: path.to.key=value (as nfexp run); repeatable."


def _err(msg: str) -> typer.Exit:
    typer.echo(f"error: {msg}", err=True)
    return typer.Exit(2)


def _load(file: str, sets):
    from ..build import resolve
    from ..config import ConfigError, load_experiment

    try:
        return resolve(load_experiment(file, sets=sets or []))
    except ConfigError as err:
        for p in err.problems:
            typer.echo(f"error: {p}", err=True)
        raise typer.Exit(2)


def _fmi(v: int) -> int:
    if v not in (2, 3):
        raise _err(f"--fmi {v}: use 2 or 3")
    return v


@fmu_app.command("export")
def export(model: str = typer.Argument(..., metavar="MODEL", help="controller, plant or system (both as SSP)"),
           file: str = typer.Argument(..., metavar="CONFIG", help="experiment YAML file"),
           out: str = typer.Option(..., "-o", "--out", metavar="PATH", help="the .fmu (or .ssp for system) to write"),
           fmi: int = typer.Option(2, "--fmi", metavar="2|3", help="FMI version"),
           set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
           build_dir: Optional[str] = typer.Option(None, "--build-dir", metavar="DIR",
                                                   help="keep the unzipped FMU tree (generated header, XML) here")):
    """Build a native C FMI co-simulation FMU of the experiment's controller or plant, or the loop as SSP."""
    from ..runs.files import output_problem
    from .compile import FmuBuildError, build_dir_problem, compiler

    problems = []
    if model not in ("controller", "plant", "system"):
        problems.append(f"MODEL {model!r}: use controller, plant or system")
    if fmi not in (2, 3):
        problems.append(f"--fmi {fmi}: use 2 or 3")
    why = output_problem(out)
    if why:
        problems.append(f"-o {out}: {why}")
    if build_dir is not None:
        why = build_dir_problem(Path(build_dir), Path(out) if out else None)
        if why:
            problems.append(f"--build-dir {build_dir}: {why}")
    if problems:
        for p in problems:
            typer.echo(f"error: {p}", err=True)
        raise typer.Exit(2)
    exp = _load(file, set_)
    try:
        compiler()
        if model == "system":
            from .ssp import export_system

            path = export_system(exp, out, fmi)
            typer.echo(f"wrote {path} (SSP 1.0: controller + plant, FMI {fmi})")
            return
        from .export import export_fmu

        e = export_fmu(exp, model, out, fmi, build_dir=build_dir)
    except FmuBuildError as ex:
        raise _err(str(ex).splitlines()[0] if "compil" not in str(ex) else str(ex))
    except OSError as ex:
        raise _err(f"-o {out}: cannot write ({ex.strerror or ex})")
    typer.echo(f"wrote {e.path} ({e.spec.identifier}, FMI {fmi}.0 co-simulation, "
               f"{len(e.spec.vars)} variables, sha256 {e.sha256[:12]})")


def cosim(file: str = typer.Argument(..., metavar="CONFIG", help="experiment YAML file"),
          controller: Optional[str] = typer.Option(None, "--controller", metavar="FMU|python",
                                                   help="an FMU file, 'python' (nfexp's model) or 'fmu' (ours, built "
                                                        "now; the default unless cosim.controller.fmu says otherwise)"),
          plant: Optional[str] = typer.Option(None, "--plant", metavar="FMU|python", help="the same for the plant"),
          fmi: Optional[int] = typer.Option(None, "--fmi", metavar="2|3", help="FMI version of the FMUs built "
                                                                                "(default cosim.fmi)"),
          set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
          out: Optional[str] = typer.Option(None, "--out", metavar="DIR", help="base results folder"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the run folder")):
    """Co-simulate the controller and the plant (FMUs or Python) with a fixed-step master; write a run folder."""
    from .compile import FmuBuildError, compiler
    from .master import CosimError, CosimSimulation, check_sides
    from .scheme import force_loop_warnings
    from ..review import run_to_folder     # runs.run_to_folder with the output.rerun hook registered

    if fmi is not None:
        _fmi(fmi)
    exp = _load(file, set_)
    for w in force_loop_warnings(exp, cosim=True):
        typer.echo(f"warning: {w}", err=True)
    try:
        needs_build = check_sides(exp, controller, plant)
        if needs_build:
            compiler()
    except (CosimError, FmuBuildError) as ex:
        raise _err(str(ex))
    from ..runs.files import base_problem

    where = out if out is not None else exp.output.dir
    why = base_problem(where)
    if why:
        blame = f"--out {out!r}" if out is not None else f"{file}: output.dir = {exp.output.dir!r}"
        raise _err(f"{blame}: cannot write runs there ({why})")
    base = Path(where)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as ex:
        raise _err(f"cannot create the results folder {base} ({ex.strerror})")
    extra: dict = {}

    def simulation(res, folder):
        return CosimSimulation(res, controller, plant, fmi, folder=folder, record=extra)

    with _HOOKS["stop"]() as stop:
        try:
            r = run_to_folder(exp, base, command=_HOOKS["command"](), simulation=simulation, extra=extra,
                              stop=stop)
        except KeyboardInterrupt:
            typer.echo("interrupted: aborted at once (a second Ctrl-C)", err=True)
            raise typer.Exit(130)
    if r.status == "interrupted":
        typer.echo(f"interrupted: {r.message}; run folder: {r.folder}", err=True)
        raise typer.Exit(128 + (getattr(stop, "signum", None) or 2))
    if quiet:
        typer.echo(str(r.folder))
    else:
        _HOOKS["summary"](exp.name, r)
    raise typer.Exit(0 if r.status == "ok" else 1)


class _NoStop:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


_HOOKS = {"command": lambda: None, "summary": lambda name, r: typer.echo(f"{name}: {r.status}: {r.folder}"),
          "stop": _NoStop}


def register(app: typer.Typer, summary=None, command=None, stop=None) -> None:
    """Add ``fmu`` and ``cosim`` to the nfexp command: ``summary(name, run)`` prints a run, ``command()``
    gives the command line, ``stop()`` a context manager whose value run_to_folder asks between chunks
    (nfexp.cli's SIGINT/SIGTERM flag)."""
    if summary is not None:
        _HOOKS["summary"] = summary
    if command is not None:
        _HOOKS["command"] = command
    if stop is not None:
        _HOOKS["stop"] = stop
    app.add_typer(fmu_app, name="fmu")
    app.command("cosim")(cosim)
