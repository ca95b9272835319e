"""nfexp: adaptive neuro-fuzzy hybrid position/force control of a constrained two-link arm.

The method is Gierlak/Hendzel-style neuro-fuzzy control ("Neuro-fuzzy control of a robotic
manipulator", Int. J. of Applied Mechanics and Engineering, 2014).  Python entry points:

>>> from nfexp import load_experiment, run_experiment
>>> exp = load_experiment("experiments/headline.yaml")
>>> result = run_experiment(exp)            # in memory; see nfexp.results for the run folder
"""
__version__ = "0.1.0"

from .config import ConfigError, Experiment, load_experiment, resolve  # noqa: E402,F401


def run_experiment(exp, **kw):
    """Resolve and simulate an experiment in memory (see :func:`nfexp.simulate.simulate`)."""
    from .simulate import simulate

    return simulate(resolve(exp), **kw)
