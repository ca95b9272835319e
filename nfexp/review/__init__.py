"""Review: Rerun recordings, paper-style figures and HTML reports of run, sweep and study folders.

Everything here reads what a run wrote (never re-simulating): :mod:`.folders` (reading run, sweep
and study folders), :mod:`.rerun` (``run.rrd``), :mod:`.blueprint` (the viewer layout),
:mod:`.figures` (matplotlib, style file ``paper.mplstyle``), :mod:`.report` (the HTML page),
:mod:`.viewer` (opening the viewer, headless screenshots), :mod:`.cli` (the commands).

``run_to_folder`` (from here, or ``nfexp.run_to_folder``) is :func:`nfexp.runs.run_to_folder` given
the steps of :func:`after_hooks` explicitly (the recording of ``output.rerun``; runs sits below
review and cannot import it).  The package loads nothing heavy until asked, so the CLI starts
quickly.
"""
__all__ = ["after_hooks", "run_to_folder", "write_recording"]


def after_hooks() -> dict:
    """The steps after a run that review provides, for :func:`nfexp.runs.run_to_folder`'s ``after``:
    ``recording`` writes run.rrd when ``output.rerun`` asks for it."""
    from .rerun import record_hook

    return {"recording": record_hook}


def run_to_folder(exp, base=None, **kw):
    """:func:`nfexp.runs.run_to_folder` with :func:`after_hooks` (the run.rrd of ``output.rerun``)."""
    from ..runs.folder import run_to_folder as _run_to_folder

    kw.setdefault("after", after_hooks())
    return _run_to_folder(exp, base, **kw)


def __getattr__(name):
    if name == "write_recording":
        from .rerun import write_recording

        return write_recording
    raise AttributeError(f"module 'nfexp.review' has no attribute {name!r}")
