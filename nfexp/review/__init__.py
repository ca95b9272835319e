"""Review: Rerun recordings, paper-style figures and HTML reports of run, sweep and study folders.

Everything here reads what a run wrote (never re-simulating): :mod:`.folders` (reading run, sweep
and study folders), :mod:`.rerun` (``run.rrd``), :mod:`.blueprint` (the viewer layout),
:mod:`.figures` (matplotlib, style file ``paper.mplstyle``), :mod:`.report` (the HTML page),
:mod:`.viewer` (opening the viewer, headless screenshots), :mod:`.cli` (the commands).

Importing this package registers the recording hook of ``output.rerun`` with
:data:`nfexp.runs.folder.AFTER_WRITE` (runs sits below review and cannot import it); ``nfexp``'s
``run_to_folder`` and the CLI load it.
"""
from ..runs.folder import AFTER_WRITE, run_to_folder
from .rerun import record_hook, write_recording

AFTER_WRITE["recording"] = record_hook

__all__ = ["run_to_folder", "write_recording"]
