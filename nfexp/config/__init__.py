"""Experiment files: the schema, loading with ``--set`` overrides, located problems, the reference.

* :mod:`.schema`    - the pydantic models (imports no kernel);
* :mod:`.loader`    - YAML in, overrides, validation; :func:`load_experiment`, :func:`dump_yaml`;
* :mod:`.errors`    - :class:`ConfigProblem`, :class:`ConfigError` (one line per problem);
* :mod:`.reference_doc` - the Markdown config reference (``nfexp schema --markdown``).

Resolution (defaults that need the models, such as the rule base's centre spans) is
:func:`nfexp.prepare.resolve`, one layer up.
"""
from .errors import ConfigError, ConfigProblem
from .loader import dump_yaml, load_experiment
from .reference_doc import schema_markdown
from .schema import Experiment

__all__ = ["ConfigError", "ConfigProblem", "Experiment", "dump_yaml", "load_experiment", "schema_markdown"]
