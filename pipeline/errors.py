"""Errors meant for the user: each message names the file or the data at fault.

One vocabulary for the whole package:

- :class:`InputError` (a :class:`ValueError`): the input is wrong (files,
  metadata, settings, or arrays of the wrong shape handed to a stage);
- :class:`AnalysisError` (a :class:`RuntimeError`): valid input that cannot
  be analysed (no cell, too few beads, an incoherent displacement field).

Both derive from :class:`PipelineError`, which the command line and the run
report without a traceback (exit code 2 for an invalid experiment; a failed
sequence for an analysis error). The pure model modules (:mod:`pipeline.model`)
do not use these classes: they raise plain, documented exceptions.
"""

from __future__ import annotations

import numpy as np


class PipelineError(Exception):
    """Base of the errors that are reported to the user without a traceback."""


class InputError(PipelineError, ValueError):
    """The experiment's files, metadata, settings or a stage's arguments are invalid."""


class AnalysisError(PipelineError, RuntimeError):
    """The data are valid but cannot be analysed (no cell, too few beads, ...)."""


def check_ndim(array, ndim: int, what: str, *, dtype=None) -> np.ndarray:
    """``array`` as an ndarray, refused unless it has ``ndim`` dimensions.

    Parameters
    ----------
    array : array_like
    ndim : int
        Required number of dimensions (2: an image (Y, X); 3: a stack (T, Y, X)).
    what : str
        What the array is, for the message (e.g. ``"an actin frame"``).
    dtype : dtype, optional
        Convert to this type (``np.asarray`` semantics: no copy if it already is).

    Raises
    ------
    InputError
        ``"<what> must be a (Y, X) image, got shape (...)"``.

    Examples
    --------
    >>> check_ndim([[1, 2], [3, 4]], 2, "an actin frame").shape
    (2, 2)
    >>> check_ndim(np.zeros(3), 2, "an actin frame")
    Traceback (most recent call last):
    ...
    pipeline.errors.InputError: an actin frame must be a (Y, X) image, got shape (3,)
    """
    out = np.asarray(array, dtype=dtype)
    if out.ndim != ndim:
        want = {2: "a (Y, X) image", 3: "a (T, Y, X) stack"}.get(ndim, f"a {ndim}-D array")
        raise InputError(f"{what} must be {want}, got shape {out.shape}")
    return out
