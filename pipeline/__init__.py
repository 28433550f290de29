"""Cell-substrate friction on compliant tracks.

Layers, bottom up (docs/architecture.md): :mod:`pipeline.errors` and
:mod:`pipeline.config` (settings); the physics in :mod:`pipeline.model`; the
image stages in :mod:`pipeline.stages` (mask, registration, beads, piv,
projection); files in :mod:`pipeline.io`; the run of a whole experiment in
:mod:`pipeline.run`; figures in :mod:`pipeline.report`; synthetic data in
:mod:`pipeline.synth`; the command line in :mod:`pipeline.cli`.
"""

from . import _moved

__version__ = "0.1.0"

_moved.install()  # old module paths (pipeline.beads, ...) for one release
