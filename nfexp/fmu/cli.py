"""The ``nfexp fmu`` and ``nfexp cosim`` commands: a thin layer over :mod:`nfexp.fmu`.

Exit codes as ``nfexp run``: 0 done, 1 the co-simulation failed or diverged (what was computed is
kept), 2 bad input or no C compiler (one ``error:`` line each, nothing written), 130 / 143
/ 129 interrupted by SIGINT / SIGTERM / SIGHUP between chunks (the rows so far are kept).
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..runs import frontdoor

fmu_app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                      help="Export the controller, the plant or the loop as FMI co-simulation FMUs / SSP.")

SET_HELP = "Override a setting: path.to.key=value (as nfexp run); repeatable."


def _load(file: str, sets, notice: bool = True):
    """The resolved experiment, checked as ``nfexp run`` checks it (the front door), or exit 2."""
    exp, _ = frontdoor.prepare(file, sets or [], notice=notice)
    return exp


def _packing_cold() -> list:
    """The kernels an export calls (the packing of the parameters) that are not compiled yet."""
    from ..jit import uncached
    from ..models.controller import controller_calculated_parameters
    from ..models.plant import plant_calculated_parameters
    from ..models.reference import path_ref

    return uncached(path_ref, controller_calculated_parameters, plant_calculated_parameters)


def _fmi(v: int) -> int:
    if v not in (2, 3):
        raise frontdoor.error(f"--fmi {v}: use 2 or 3")
    return v


@fmu_app.command("export")
def export(model: str = typer.Argument(..., metavar="MODEL", help="controller, plant or system (both as SSP)"),
           file: str = typer.Argument(..., metavar="CONFIG", help="experiment YAML file"),
           out: str = typer.Option(..., "-o", "--out", metavar="PATH", help="the .fmu (or .ssp for system) to write"),
           fmi: int = typer.Option(2, "--fmi", metavar="2|3", help="FMI version"),
           kind: Optional[str] = typer.Option(None, "--kind", metavar="cs|me|both",
                                              help="the FMI interfaces: co-simulation, model exchange or both in one "
                                                   "archive (default: both for the plant; cs for the controller)"),
           set_: Optional[List[str]] = typer.Option(None, "--set", metavar="PATH=VALUE", help=SET_HELP),
           build_dir: Optional[str] = typer.Option(None, "--build-dir", metavar="DIR",
                                                   help="keep the unzipped FMU tree (generated header, XML) here"),
           dry_run: bool = typer.Option(False, "--dry-run", help="check the experiment and the places as the "
                                                                 "export would; build nothing")):
    """Build a native C FMI co-simulation FMU of the experiment's controller or plant, or the loop as SSP."""
    from ..runs.files import output_problem
    from .compile import FmuBuildError, build_dir_problem, compiler
    from .export import default_kind, kind_problem

    problems = []
    if model not in ("controller", "plant", "system"):
        problems.append(f"MODEL {model!r}: use controller, plant or system")
    if fmi not in (2, 3):
        problems.append(f"--fmi {fmi}: use 2 or 3")
    if kind is not None and model in ("controller", "plant", "system"):
        why = kind_problem("controller" if model == "controller" else "plant", kind)
        if why:
            problems.append(f"--kind {kind}: {why}")
        elif model == "system" and kind != "both":
            problems.append(f"--kind {kind}: the system's FMUs are the controller (cs) and the plant (both); "
                            f"leave --kind out")
    why = output_problem(out)
    if why:
        problems.append(f"-o {out}: {why}")
    if build_dir is not None:
        why = build_dir_problem(Path(build_dir), Path(out) if out else None)
        if why:
            problems.append(f"--build-dir {build_dir}: {why}")
    if problems:
        raise frontdoor.errors(problems)
    exp = _load(file, set_, notice=False)     # an export compiles no loop: only the packing's kernels
    if not dry_run and _packing_cold():
        typer.echo("compiling the model kernels once (a few seconds); later exports start at once", err=True)
    if dry_run:
        typer.echo(f"ok: {file} ({exp.name}): would write {out} ({model}, FMI {fmi}, "
                   f"{kind or ('both' if model == 'system' else default_kind(model))})")
        raise typer.Exit(0)
    try:
        compiler()
        if model == "system":
            from .ssp import export_system

            path = export_system(exp, out, fmi)
            typer.echo(f"wrote {path} (SSP 1.0: controller + plant, FMI {fmi})")
            return
        from .export import export_fmu

        e = export_fmu(exp, model, out, fmi, build_dir=build_dir, kind=kind)
    except FmuBuildError as ex:
        raise frontdoor.error(str(ex).splitlines()[0] if "compil" not in str(ex) else str(ex))
    except OSError as ex:
        raise frontdoor.error(f"-o {out}: cannot write ({ex.strerror or ex})")
    kinds = " + ".join({"cs": "co-simulation", "me": "model exchange"}[k] for k in e.spec.kinds)
    typer.echo(f"wrote {e.path} ({e.spec.identifier}, FMI {fmi}.0 {kinds}, "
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
          quiet: bool = typer.Option(False, "--quiet", "-q", help="print only the run folder"),
          dry_run: bool = typer.Option(False, "--dry-run", help="check the file, the sides and the results folder "
                                                                "and print what the run would cost; run nothing")):
    """Co-simulate the controller and the plant (FMUs or Python) with a fixed-step master; write a run folder."""
    if fmi is not None:
        _fmi(fmi)
    exp = _load(file, set_, notice=False)        # the notice of the cosim's own kernels, after the checks
    from ..review import after_hooks             # (imported once the file is valid: a bad one is refused at once)
    from .checks import check_sides
    from .compile import FmuBuildError, compiler
    from .cosim import CosimSimulation, cold_kernels
    from .scheme import force_loop_warnings
    from .sides import CosimError

    for w in force_loop_warnings(exp, cosim=True):
        frontdoor.warn(w)
    try:
        needs_build = check_sides(exp, controller, plant)
        if needs_build:
            compiler()
    except (CosimError, FmuBuildError) as ex:
        raise frontdoor.error(str(ex))
    base = frontdoor.results_base(exp, out, file, create=not dry_run)
    if dry_run:
        raise frontdoor.dry_run(exp, base)
    if cold_kernels(exp, controller, plant):
        typer.echo("compiling the co-simulation kernels once (about 15 s); later runs start at once", err=True)
    extra: dict = {}

    def simulation(res, folder):
        return CosimSimulation(res, controller, plant, fmi, folder=folder, record=extra)

    raise frontdoor.execute(exp, base, quiet=quiet, simulation=simulation, extra=extra, after=after_hooks())


def register(app: typer.Typer) -> None:
    """Add ``fmu`` and ``cosim`` to the nfexp command."""
    app.add_typer(fmu_app, name="fmu")
    app.command("cosim")(cosim)
