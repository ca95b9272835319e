"""The review commands of ``nfexp``: ``rerun``, ``view``, ``screenshot``, ``plot``, ``report``.

Each is a thin layer over :mod:`nfexp.review` (registered on the main app by :func:`register`).
Exit codes: 0 done; 1 a tool is missing or failed (the message says what to install); 2 bad
input (a path that is not a run, sweep or study folder, a bad option), one ``error:`` line per
problem, nothing written.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .errors import ReviewError


def _fail(err: ReviewError) -> typer.Exit:
    from .viewer import ToolMissing

    for p in err.problems:
        typer.echo(f"error: {p}", err=True)
    return typer.Exit(1 if isinstance(err, ToolMissing) else 2)


def _check_paths(paths: list[str]) -> list[Path]:
    from .folders import kind_of

    from .folders import RunFolder

    problems = []
    for p in paths:
        try:
            if kind_of(Path(p)) == "run":
                stale = RunFolder(Path(p)).stale        # a killed run: said once, then read as it is
                if stale:
                    typer.echo(f"warning: {stale}", err=True)
        except ReviewError as err:
            problems += err.problems
    if problems:
        raise _fail(ReviewError(problems))
    return [Path(p) for p in paths]


def rerun_cmd(paths: List[str] = typer.Argument(..., metavar="RUN_DIR|SWEEP_DIR|STUDY_DIR...",
                                                help="run folders, or sweep/study folders (every run inside)"),
              out: Optional[str] = typer.Option(None, "-o", "--out", metavar="FILE.rrd",
                                                help="where to write (one run only; default RUN_DIR/run.rrd)")):
    """Make the Rerun recording run.rrd of existing runs from their Parquet files."""
    from .folders import TableFolder, kind_of
    from .rerun import write_recording

    folders = []
    for p in _check_paths(paths):
        kind = kind_of(p)
        if kind == "rrd":
            raise _fail(ReviewError(f"{p}: already a recording; give the run folder"))
        try:
            folders += [p] if kind == "run" else TableFolder.read(p).run_paths()
        except ReviewError as err:
            raise _fail(err)
    if out is not None and len(folders) != 1:
        raise _fail(ReviewError(f"-o {out}: only with a single run ({len(folders)} given)"))
    for f in folders:
        try:
            typer.echo(str(write_recording(f, out)))
        except ReviewError as err:
            raise _fail(err)


def view_cmd(paths: List[str] = typer.Argument(..., metavar="RUN_DIR|RRD|SWEEP_DIR...",
                                               help="runs, recordings, sweeps or studies (all in one viewer)"),
             web: bool = typer.Option(False, "--web", help="serve the web viewer and open it in the browser"),
             port: Optional[int] = typer.Option(None, "--port", min=0, max=65535, metavar="N",
                                                help="with --web: the HTTP port of the web viewer (default 9090)"),
             print_only: bool = typer.Option(False, "--print", help="print the viewer command instead of running it")):
    """Open recordings in the Rerun viewer (making missing run.rrd files first)."""
    import shlex
    import subprocess

    from .viewer import recordings, viewer_command

    try:
        files = recordings(_check_paths(paths))
        cmd = viewer_command(files, web=web, port=port)
    except ReviewError as err:
        raise _fail(err)
    if print_only:
        typer.echo(shlex.join(cmd))
        return
    raise typer.Exit(subprocess.call(cmd))


def screenshot_cmd(path: str = typer.Argument(..., metavar="RUN_DIR|RRD", help="a run folder or a recording"),
                   out: str = typer.Option(..., "-o", "--out", metavar="PNG", help="the PNG to write"),
                   size: str = typer.Option("1600x900", "--size", metavar="WxH", help="viewer size in points"),
                   wait: float = typer.Option(1.0, "--wait", min=0, max=60, help="seconds to let the views settle"),
                   at: Optional[float] = typer.Option(None, "--at", metavar="T",
                                                      help="time cursor [s] (default: the end of the run)")):
    """Render the viewer's default layout headless to a PNG (needs a Vulkan driver)."""
    from ..runs.files import output_problem
    from .viewer import recordings, screenshot

    why = output_problem(out)
    if why:                    # before the recording is made: nothing written for a bad -o
        raise _fail(ReviewError(f"-o {out}: {why}"))
    try:
        w, h = (int(v) for v in size.lower().split("x"))
        if not (200 <= w <= 8000 and 200 <= h <= 8000):
            raise ValueError
    except ValueError:
        raise _fail(ReviewError(f"--size {size}: expected WxH with 200 <= W, H <= 8000, e.g. 1600x900"))
    try:
        rrd = recordings(_check_paths([path]))
        if len(rrd) != 1:
            raise ReviewError(f"{path}: a screenshot shows one run ({len(rrd)} found)")
        typer.echo(str(screenshot(rrd[0], out, (w, h), wait=wait, time_s=at)))
    except ReviewError as err:
        raise _fail(err)


def _last(paths, last: bool) -> list:
    """``--last``: the latest run of the places given (experiment or results folders; default results)."""
    from .folders import latest_run

    if not last:
        if not paths:
            raise _fail(ReviewError("give a folder, or --last for the latest run"))
        return paths
    try:
        return [str(latest_run([Path(p) for p in paths or []]))]
    except ReviewError as err:
        raise _fail(err)


def plot_cmd(paths: Optional[List[str]] = typer.Argument(None, metavar="RUN_DIR...|SWEEP_DIR|STUDY_DIR",
                                                         help="one run, several runs (overlaid), one sweep or one "
                                                              "study; with --last: where to look"),
             out: Optional[str] = typer.Option(None, "-o", "--out", metavar="DIR",
                                               help="output folder (default: FOLDER/figures for one folder, "
                                                    "./figures for several)"),
             fmt: str = typer.Option("png", "--format", metavar="png|pdf|svg", help="file format"),
             metrics: Optional[str] = typer.Option(None, "--metrics", metavar="M1,M2,...",
                                                   help="sweep or study: the metrics to draw (default: force error, "
                                                        "tip error and effort for a sweep, the ratio tables' for a study)"),
             last: bool = typer.Option(False, "--last", help="the latest run (of the results folders given; "
                                                             "default ./results), so no run id is needed"),
             run: Optional[str] = typer.Option(None, "--run", metavar="RUN_ID",
                                               help="one sweep folder of keep summary or decimated: the figures of "
                                                    "this run (its id, or a unique prefix) from the dataset")):
    """Draw the paper's figures (runs), metric plots and heat maps (sweeps), ratios to the baseline (studies)."""
    from .figures import FORMATS, figures_for, save_figures
    from .folders import kind_of

    if fmt not in FORMATS:
        raise _fail(ReviewError(f"--format {fmt}: one of {', '.join(FORMATS)}"))
    ps = _check_paths(_last(paths, last))
    chosen = [m.strip() for m in metrics.split(",") if m.strip()] if metrics is not None else None
    if chosen is not None and (not chosen or all(kind_of(p) == "run" for p in ps)):
        raise _fail(ReviewError(f"--metrics {metrics}: give metric names, for a sweep or a study folder"))
    if run is not None and chosen is not None:
        raise _fail(ReviewError(f"--metrics {metrics}: not with --run (a run's figures)"))
    dest = Path(out) if out is not None else (ps[0] / "figures" if len(ps) == 1 else Path("figures"))
    try:
        if run is not None and out is None:          # figures/<the run's whole id>
            from .folders import DatasetRun

            dest = dest / DatasetRun(ps[0], run).run_id if kind_of(ps[0]) == "sweep" else dest
        figs = figures_for(ps, chosen, run)
        for f in save_figures(figs, dest, fmt):
            typer.echo(str(f))
    except ReviewError as err:
        raise _fail(err)
    except OSError as ex:
        raise _fail(ReviewError(f"{dest}: cannot write ({ex.strerror or ex})"))


def report_cmd(path: Optional[str] = typer.Argument(None, metavar="RUN_DIR|SWEEP_DIR|STUDY_DIR"),
               out: Optional[str] = typer.Option(None, "-o", "--out", metavar="FILE.html",
                                                 help="default: FOLDER/report.html"),
               last: bool = typer.Option(False, "--last", help="the latest run (of the results folder given; "
                                                               "default ./results)"),
               run: Optional[str] = typer.Option(None, "--run", metavar="RUN_ID",
                                                 help="a sweep folder of keep summary or decimated: the report of "
                                                      "this run (its id, or a unique prefix) from the dataset")):
    """Write one self-contained HTML page: metrics, configuration and figures."""
    from .report import write_report

    (p,) = _check_paths(_last([path] if path else [], last))
    try:
        typer.echo(str(write_report(p, out, run)))
    except ReviewError as err:
        raise _fail(err)
    except OSError as ex:
        raise _fail(ReviewError(f"{out or p}: cannot write ({ex.strerror or ex})"))


def register(app: typer.Typer) -> None:
    """Add the review commands to the ``nfexp`` app."""
    app.command("rerun")(rerun_cmd)
    app.command("view")(view_cmd)
    app.command("screenshot")(screenshot_cmd)
    app.command("plot")(plot_cmd)
    app.command("report")(report_cmd)
