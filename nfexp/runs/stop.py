"""Stopping a run (or a study) cleanly on SIGINT, SIGTERM and SIGHUP.

:class:`StopFlag` is the ``stop`` callable that :func:`nfexp.runs.run_to_folder` and the study
campaigns ask between chunks: inside ``with StopFlag() as stop:`` the first SIGINT, SIGTERM or
SIGHUP (a closed terminal or ssh session: treated as SIGTERM) sets it (the run stops at its next
chunk, keeping what it computed); a second SIGINT raises KeyboardInterrupt at once -- except
inside :func:`protected` (the final write of a run's files), where it is only noted, so that no
signal at any moment deletes data already written.  The exit code of a stopped command is
128 + ``stop.signum`` (130 SIGINT, 143 SIGTERM, 129 SIGHUP): ``stop.exit_code``.
"""
from __future__ import annotations

import signal
from contextlib import contextmanager

#: the signals that ask a run to stop at its next chunk
STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)

_protected = [0]


@contextmanager
def protected():
    """A section (writing the final files) that a second Ctrl-C does not abort: it completes."""
    _protected[0] += 1
    try:
        yield
    finally:
        _protected[0] -= 1


class StopFlag:
    """Asks a run to stop at its next chunk on SIGINT, SIGTERM or SIGHUP; a second SIGINT aborts at
    once (outside :func:`protected`)."""

    def __init__(self):
        self.signum: int | None = None
        self.aborts = 0                 # second interrupts that came inside a protected section
        self._old = {}

    def __call__(self) -> str | None:
        return signal.Signals(self.signum).name if self.signum is not None else None

    @property
    def exit_code(self) -> int:
        """The exit code of a command this flag stopped: 128 + the signal (130 if none came)."""
        return 128 + (self.signum or signal.SIGINT)

    def _handler(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            if _protected[0]:
                self.aborts += 1        # the final write goes on: nothing written is deleted
                return
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self):
        for sig in STOP_SIGNALS:
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:          # not the main thread (e.g. called from a test harness)
                pass
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False
