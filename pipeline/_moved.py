"""Old import paths of the modules moved in 0.2 (issue 18), kept for one release.

``import pipeline.beads`` (and the other names in :data:`MOVED`) still works:
it returns the module at its new home (the same module object, so attributes
patched through either name are shared) and emits a
:class:`DeprecationWarning`. The shims are an import hook rather than files at
the old paths so that the moves stay pure renames in git. To be removed in the
next release.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings

#: Old module name -> new module name.
MOVED = {
    "pipeline.registration": "pipeline.stages.registration",
    "pipeline.beads": "pipeline.stages.beads",
    "pipeline.mask": "pipeline.stages.mask",
    "pipeline.piv": "pipeline.stages.piv",
    "pipeline.projection": "pipeline.stages.projection",
    "pipeline.figures": "pipeline.report.figures",
}


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self) -> None:
        self._specs: dict[str, importlib.machinery.ModuleSpec] = {}

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        new = MOVED[spec.name]
        warnings.warn(
            f"{spec.name} moved to {new}; the old name goes in the next release", DeprecationWarning, stacklevel=2
        )
        module = importlib.import_module(new)
        self._specs[new] = module.__spec__
        return module

    def exec_module(self, module) -> None:
        # already executed at its new home; the import system has just set
        # its __spec__ to the alias's: give it back its own
        module.__spec__ = self._specs[module.__name__]


def install() -> None:
    """Put the finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedModuleFinder())  # before an editable install's finder
