"""Stopping a run (or a study) cleanly on SIGINT and SIGTERM.

:class:`StopFlag` is the ``stop`` callable that :func:`nfexp.runs.run_to_folder` and the study
campaigns ask between chunks: inside ``with StopFlag() as stop:`` the first SIGINT or SIGTERM sets
it (the run stops at its next chunk, keeping what it computed); a second SIGINT raises
KeyboardInterrupt at once.  The exit code of a stopped command is 128 + ``stop.signum``.
"""
from __future__ import annotations

import signal


class StopFlag:
    """Asks a run to stop at its next chunk on SIGINT or SIGTERM; a second SIGINT aborts at once."""

    def __init__(self):
        self.signum: int | None = None
        self._old = {}

    def __call__(self) -> str | None:
        return signal.Signals(self.signum).name if self.signum is not None else None

    def _handler(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:          # not the main thread (e.g. called from a test harness)
                pass
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False
