"""Run records: run folders (:mod:`.folder`), metrics (:mod:`.metrics`), provenance (:mod:`.provenance`),
the command line's front door (:mod:`.frontdoor`).

``Run`` and ``run_to_folder`` load on first use, so importing a light submodule (``stop``,
``frontdoor``, ``display``) does not load the kernels.
"""
__all__ = ["Run", "run_to_folder"]


def __getattr__(name):
    if name in __all__:
        from . import folder

        return getattr(folder, name)
    raise AttributeError(f"module 'nfexp.runs' has no attribute {name!r}")
