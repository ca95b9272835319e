"""The one front door of every command that takes an experiment (``nfexp run``, ``nfexp cosim``,
``nfexp fmu export``): the same preparation and checks, the same results folder rules, the same
run loop with its stop flag, progress bar, summary and exit codes, written once.

* :func:`prepare`: the file and its ``--set`` overrides read, validated, resolved and packed, every
  derived number checked (:func:`nfexp.prepare.prepare`, what ``nfexp validate`` does; a file that
  does not validate is refused before the models and numba are imported), the one line before a
  first compile; any problem is exit 2 with one ``error:`` line each, nothing written.
* :func:`results_base`: where runs go (``--out`` or ``output.dir``) checked and made, or exit 2.
* :func:`execute`: the run streamed to its folder (:func:`nfexp.runs.run_to_folder`, any
  :class:`nfexp.sim.chunked.ChunkedSimulation` ``simulation``), stopped by SIGINT / SIGTERM / SIGHUP at its
  next chunk; exits 0 (ok), 1 (failed or diverged), 130 / 143 / 129 (interrupted).

Exits are ``SystemExit`` with the code (the command line's framework passes them through), so this
module needs no CLI library; what it prints to the terminal is escaped and never read as markup.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..text import escape

#: the command line as typed, when nfexp runs as the ``nfexp`` program (set once by
#: :func:`nfexp.cli.main`; recorded in run.json), else None (called from Python or a test runner)
COMMAND: list[str] | None = None


def error(msg: str) -> SystemExit:
    """Print ``error: msg`` on stderr; the exit (code 2) to raise."""
    return errors([msg])


def errors(msgs) -> SystemExit:
    """Print ``error: msg`` on stderr for each of ``msgs`` (one line each, in order); the exit (code 2)."""
    for msg in msgs:
        print(escape(f"error: {msg}"), file=sys.stderr)
    return SystemExit(2)


def warn(msg: str) -> None:
    print(escape(f"warning: {msg}"), file=sys.stderr)


def aborted(then: str | None = None) -> SystemExit:
    """A second Ctrl-C aborted the command at once: say so (``then``: how to go on); the exit (130)."""
    print("interrupted: aborted at once (a second Ctrl-C)" + (f"; {then}" if then else ""), file=sys.stderr)
    return SystemExit(130)


def unwritable(what: str, where, ex: OSError) -> SystemExit:
    """The ``what`` cannot be written under ``where``: say why; the exit (1)."""
    print(escape(f"error: cannot write the {what} under {where} ({ex})"), file=sys.stderr)
    return SystemExit(1)


def prepare(file: str, sets: list[str] | None = None, notice: bool = True):
    """``(resolved experiment, packed blocks)`` of ``file`` with ``sets``, or exit 2 with every problem.
    ``notice``: say so on stderr before the kernels compile for the first time."""
    from ..config.errors import ConfigError
    from ..config.loader import read_experiment

    r = read_experiment(file, list(sets or []))
    if r.problems:                    # a file that does not validate is refused before the models
        raise errors(r.problems)      # (and numba) are imported: in half the time
    if notice:
        compile_notice(r.experiment)
    from ..prepare import prepare_read

    try:
        return prepare_read(r)
    except ConfigError as err:
        raise errors(err.problems) from None


def compile_notice(exp) -> None:
    """One line on stderr when the kernels this experiment needs are not compiled yet (the first
    run after an install or an upgrade), so the wait that follows is not a blank terminal."""
    from ..sim.loops import cold_kernels

    if cold_kernels(exp):
        print("compiling the simulation kernels once (about 15 s); later runs start at once", file=sys.stderr)


def results_base(exp, out: str | None, file: str, create: bool = True) -> Path:
    """The base folder of the runs (``--out`` or the file's ``output.dir``): checked (a place that
    cannot be written is exit 2, naming the option or the field) and, with ``create``, made."""
    from .files import base_problem

    where = out if out is not None else exp.output.dir
    blame = f"--out {out!r}" if out is not None else f"{file}: output.dir = {exp.output.dir!r}"
    why = base_problem(where)
    if why:
        raise error(f"{blame}: cannot write runs there ({why})")
    if create:
        try:
            Path(where).mkdir(parents=True, exist_ok=True)
        except OSError as ex:
            raise error(f"{blame}: cannot write runs there ({ex.strerror or ex})")
    return Path(where)


def cost_table(est: dict, free: int | None) -> str:
    """What a run would cost (:func:`nfexp.runs.folder.estimate`), as ``--dry-run`` prints it."""
    mb = est["disk_bytes"] / 1e6
    lines = [f"steps            {est['steps']:,}",
             f"signal table     {est['rows']:,} rows x {est['columns']} columns",
             f"rule-base table  {est['rulebase_rows']:,} rows x {est['rulebase_columns']} columns",
             f"disk             about {mb:,.1f} MB (uncompressed float64; Parquet is usually smaller)",
             f"time             about {est['seconds']:,.1f} s on the reference 2-core machine"]
    if free is not None and est["disk_bytes"] > free:
        lines.append(f"warning          only {free / 1e6:,.1f} MB free where it would be written")
    return "\n".join(lines)


def dry_run(exp, base: Path) -> SystemExit:
    """Print the cost table of a run of ``exp`` under ``base``; the exit (code 0) to raise."""
    from .folder import estimate, free_bytes

    print(cost_table(estimate(exp), free_bytes(base)))
    return SystemExit(0)


def execute(exp, base: Path, *, quiet: bool = False, simulation=None, extra: dict | None = None,
            after: dict | None = None, run_id: str | None = None) -> SystemExit:
    """Run ``exp`` into a new folder under ``base`` and print what happened; the exit to raise
    (0 ok, 1 failed or diverged, 130 / 143 / 129 interrupted by SIGINT / SIGTERM / SIGHUP).

    ``simulation(resolved, folder)``: another :class:`~nfexp.sim.chunked.ChunkedSimulation` (the co-simulation
    master); ``extra``: what goes into run.json; ``after``: the steps after the run
    (:func:`nfexp.review.after_hooks`); ``run_id``: the run folder's name instead of a time stamp
    (``sweep --full-run``: the run's next attempt; one taken meanwhile is an error, exit 1)."""
    from .folder import estimate, free_bytes, run_to_folder
    from .stop import StopFlag

    est = estimate(exp)
    free = free_bytes(base)
    if free is not None and est["disk_bytes"] > free and not quiet:
        warn(f"the run may need about {est['disk_bytes'] / 1e6:,.0f} MB; {free / 1e6:,.0f} MB are free under {base}")
    show = not quiet and sys.stderr.isatty() and est["seconds"] > 2.0
    with StopFlag() as stop, Progress(show, exp.simulation.t_end) as progress:
        try:
            r = run_to_folder(exp, base, command=COMMAND, stop=stop, progress=progress, simulation=simulation,
                              extra=extra, after=after, run_id=run_id)
        except KeyboardInterrupt:
            return aborted()
        except OSError as ex:
            return unwritable("run", base, ex)
    if r.status == "interrupted":
        print(escape(f"interrupted: {r.message}; run folder: {r.folder}"), file=sys.stderr)
        return SystemExit(stop.exit_code)
    if quiet:
        print(str(r.folder))
    else:
        summary(exp.name, r)
    return SystemExit(0 if r.status == "ok" else 1)


class Progress:
    """A rich progress bar on stderr (simulated time against t_end), or nothing."""

    def __init__(self, show: bool, t_end: float):
        self.show, self.t_end = show, t_end
        self.bar = None

    def __enter__(self):
        if not self.show:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, Progress as _Bar, TextColumn, TimeRemainingColumn

        self.bar = _Bar(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[t]}"),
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


def summary(name: str, r) -> None:
    """The table a finished run prints (its metrics in display units, its status, its folder)."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from ..metricdefs import SUMMARY, metric_scale, metric_unit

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
