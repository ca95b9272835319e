"""From a validated config to the numbers the models run on.

* :mod:`.resolve`  - defaults that need the models (the rule base and its centre spans);
* :mod:`.rulebase` - the controller's initial rule base (grid, offline fit to the nominal g_k);
* :mod:`.pack`     - the numeric blocks of the controller, the plant and the disturbances;
* :mod:`.prepare`  - all of it from a file, with every derived number checked (``validate`` and ``run``).
"""
from .pack import Packed, pack
from .fromfile import prepare, prepare_read
from .resolve import resolve

__all__ = ["Packed", "pack", "prepare", "prepare_read", "resolve"]
