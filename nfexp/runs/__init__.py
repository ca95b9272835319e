"""Run records: run folders (:mod:`.folder`), metrics (:mod:`.metrics`), provenance (:mod:`.provenance`)."""
from .folder import Run, run_to_folder

__all__ = ["Run", "run_to_folder"]
