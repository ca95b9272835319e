"""The review commands' error (no heavy import: the command line loads it before anything else)."""
from __future__ import annotations


class ReviewError(Exception):
    """Problems reading a folder: ``problems`` holds one line each (``file: reason``)."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))
