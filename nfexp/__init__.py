"""nfexp: adaptive neuro-fuzzy hybrid position/force control of a constrained two-link arm.

The method is "Neuro-fuzzy control of a robotic manipulator" (Int. J. of Applied Mechanics and
Engineering, 2014).  Python entry points (loaded on first use, so ``import nfexp`` is cheap):

>>> from nfexp import load_experiment, resolve, simulate
>>> exp = resolve(load_experiment("experiments/headline.yaml"))
>>> result = simulate(exp)                   # in memory: result.signals, result.rulebase (pandas)
>>> from nfexp import run_to_folder
>>> run = run_to_folder(exp, "results")      # the same, written to a run folder

Layers, importing downwards only: :mod:`nfexp.layout` (declarations) -> :mod:`nfexp.config`
(schema, loading) and :mod:`nfexp.models` (the compiled models) -> :mod:`nfexp.prepare`
(resolution, packing) -> :mod:`nfexp.sim` (loops) -> :mod:`nfexp.runs` (run folders) -> CLI.
"""
from .version import __version__

_LAZY = {
    "load_experiment": ("nfexp.config", "load_experiment"),
    "dump_yaml": ("nfexp.config", "dump_yaml"),
    "Experiment": ("nfexp.config", "Experiment"),
    "ConfigError": ("nfexp.config", "ConfigError"),
    "resolve": ("nfexp.prepare", "resolve"),
    "simulate": ("nfexp.sim", "simulate"),
    "run_to_folder": ("nfexp.review", "run_to_folder"),  # nfexp.runs' own, with the run.rrd hook registered
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'nfexp' has no attribute {name!r}")
