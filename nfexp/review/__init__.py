"""Review: Rerun recordings, paper-style figures and HTML reports of run, sweep and study folders.

Everything here reads what a run wrote (never re-simulating): :mod:`.folders` (reading run, sweep
and study folders), :mod:`.rerun` (``run.rrd``), :mod:`.blueprint` (the viewer layout),
:mod:`.figures` (matplotlib, style file ``paper.mplstyle``), :mod:`.report` (the HTML page),
:mod:`.viewer` (opening the viewer, headless screenshots), :mod:`.cli` (the commands).

``run_to_folder`` (from here, or ``nfexp.run_to_folder``) is :func:`nfexp.runs.run_to_folder` with
the recording hook of ``output.rerun`` registered in :data:`nfexp.runs.folder.AFTER_WRITE` (runs
sits below review and cannot import it).  The package loads nothing heavy until asked, so the
CLI starts quickly.
"""
__all__ = ["run_to_folder", "write_recording"]


def __getattr__(name):
    if name in __all__:
        from ..runs.folder import AFTER_WRITE, run_to_folder
        from .rerun import record_hook, write_recording

        AFTER_WRITE["recording"] = record_hook
        return {"run_to_folder": run_to_folder, "write_recording": write_recording}[name]
    raise AttributeError(f"module 'nfexp.review' has no attribute {name!r}")
