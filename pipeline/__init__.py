"""Cell-substrate friction on compliant tracks.

Stages of the image pipeline (one module each): :mod:`pipeline.registration`,
:mod:`pipeline.beads`, :mod:`pipeline.mask`, :mod:`pipeline.piv`,
:mod:`pipeline.projection`; the science in :mod:`pipeline.model`; the run of a
whole experiment in :mod:`pipeline.run`; synthetic data in :mod:`pipeline.synth`.
"""

__version__ = "0.1.0"
