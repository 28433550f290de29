"""The experiment on disk: discovery, validation, loading and atomic writes.

Import the public names from here (``from pipeline.io import load_experiment``);
every public name defined in :mod:`pipeline.io.experiment` is re-exported, so
a name added there is available here at once.
"""

import types as _types

from . import experiment as _experiment
from .experiment import *  # noqa: F403

__all__ = [
    name
    for name, obj in vars(_experiment).items()
    if not name.startswith("_")
    and not isinstance(obj, _types.ModuleType)
    and getattr(obj, "__module__", _experiment.__name__) == _experiment.__name__
]
