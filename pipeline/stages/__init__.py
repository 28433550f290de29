"""The image stages, in the order a sequence goes through them.

:mod:`~pipeline.stages.mask` (the cell on the actin channel),
:mod:`~pipeline.stages.registration` (drift of the stacks and of the rest
image), :mod:`~pipeline.stages.beads` (bead displacements from rest),
:mod:`~pipeline.stages.piv` (actin flow) and
:mod:`~pipeline.stages.projection` (everything on the cell's axis). Stages
compute on arrays and never read or write files.
"""
