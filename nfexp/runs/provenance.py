"""Provenance of a run: versions, the source commit, the host.  Cheap: computed once a process."""
from __future__ import annotations

import functools
import platform
import subprocess
from pathlib import Path

from ..version import __version__

PACKAGES = ("numpy", "scipy", "numba", "pandas", "pyarrow", "pydantic", "typer", "pyyaml")


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the nfexp source tree (``-dirty`` when tracked files differ), or None.

    Asked of ``git`` once per process (a sweep's workers each ask once, not once per run).
    """
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if out.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


@functools.lru_cache(maxsize=1)
def package_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    vers = {"python": platform.python_version(), "nfexp": __version__}
    for p in PACKAGES:
        try:
            vers[p] = version(p)
        except PackageNotFoundError:
            vers[p] = None
    return vers
