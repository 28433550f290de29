"""Cell-substrate friction on compliant tracks.

Layers, bottom up (docs/architecture.md): :mod:`pipeline.errors` and
:mod:`pipeline.config` (settings); the physics in :mod:`pipeline.model`; the
image stages in :mod:`pipeline.stages` (mask, registration, beads, piv,
projection); files in :mod:`pipeline.io`; the run of a whole experiment in
:mod:`pipeline.run`; figures in :mod:`pipeline.report`; synthetic data in
:mod:`pipeline.synth`; the command line in :mod:`pipeline.cli`.
"""

from importlib import metadata

from . import _moved

try:
    __version__ = metadata.version("pipeline")  # single source: pyproject.toml
except metadata.PackageNotFoundError:  # a checkout that is not installed
    __version__ = "0+unknown"

_moved.install()  # old module paths (pipeline.beads, ...) for one release
