"""Numerical helpers shared by the stages and the model (no I/O, no settings).

- :func:`robust_sd`: the normal-consistent median absolute deviation;
- :func:`normalised_median_residuals`: the normalised median test of PIV
  vector fields (Westerweel & Scarano 2005), used by the actin PIV and by the
  correlation that predicts bead displacements;
- :func:`mutual_nearest`: mutual nearest-neighbour matching of two point
  sets, used to link beads and to refine the registration;
- :func:`gauss_legendre`: Gauss-Legendre nodes and weights on an interval.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["MAD_TO_SD", "gauss_legendre", "mutual_nearest", "normalised_median_residuals", "robust_sd"]

#: The median absolute deviation of a normal sample times this is its SD
#: (1 / Phi^-1(3/4), to the 5 digits the stages have always used).
MAD_TO_SD = 1.4826


def robust_sd(values, axis=None):
    """Robust standard deviation: ``MAD_TO_SD * median(|x - median(x)|)``.

    Parameters
    ----------
    values : array_like
    axis : int, optional
        Axis along which to compute (default: all values).

    Returns
    -------
    float or ndarray
        In the units of ``values``; NaN propagates (use finite values).

    Examples
    --------
    >>> round(float(robust_sd([1.0, 2.0, 3.0, 4.0, 100.0])), 4)
    1.4826
    """
    x = np.asarray(values, dtype=float)
    med = np.median(x, axis=axis, keepdims=axis is not None)
    return MAD_TO_SD * np.median(np.abs(x - med), axis=axis)


def normalised_median_residuals(field: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-component normalised residuals of the median test of a gridded vector field.

    For each grid point and component, ``r = |u0 - um| / (rm + eps)`` with
    ``um`` the median of the 8 neighbours (the point itself excluded) and
    ``rm`` the median of their residuals ``|ui - um|`` (Westerweel & Scarano
    2005, Exp. Fluids 39:1096, eq. 2). Missing (NaN) neighbours are ignored;
    grid edges have fewer neighbours.

    Parameters
    ----------
    field : ndarray, shape (ny, nx, k)
        The vector field (k components, e.g. displacements in px), NaN where
        missing.
    eps : float
        Noise level of the field (its units): keeps a uniform field's
        residuals finite.

    Returns
    -------
    r : ndarray, shape (ny, nx, k)
        NaN where the point or all its neighbours are missing. Callers
        combine the components (any above a threshold, or their norm).
    um : ndarray, shape (ny, nx, k)
        The neighbour medians (the usual replacement of an outlier).

    Examples
    --------
    >>> f = np.zeros((3, 3, 1)); f[1, 1, 0] = 5.0
    >>> r, um = normalised_median_residuals(f, eps=0.1)
    >>> float(r[1, 1, 0]), float(um[1, 1, 0])
    (50.0, 0.0)
    """
    d = np.asarray(field, dtype=float)
    ny, nx, _ = d.shape
    pad = np.pad(d, ((1, 1), (1, 1), (0, 0)), mode="constant", constant_values=np.nan)
    nb = np.stack([pad[1 + dy: 1 + dy + ny, 1 + dx: 1 + dx + nx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)
                   if (dy, dx) != (0, 0)], axis=2)  # (ny, nx, 8, k)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN neighbourhoods
        med = np.nanmedian(nb, axis=2)
        res_nb = np.nanmedian(np.abs(nb - med[:, :, None, :]), axis=2)
    return np.abs(d - med) / (res_nb + eps), med


def mutual_nearest(src: np.ndarray, dst: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of points of ``src`` and ``dst`` that are each other's nearest neighbour within ``radius``.

    Parameters
    ----------
    src, dst : ndarray, shape (n, 2) and (m, 2)
        Point coordinates (same units as ``radius``).
    radius : float
        Largest distance of a pair.

    Returns
    -------
    i, j : ndarray of int
        ``src[i[k]]`` and ``dst[j[k]]`` are a pair; ``i`` ascending. A point
        whose nearest neighbour prefers another point is left unmatched
        (crowded pairs are ambiguous).

    Examples
    --------
    >>> mutual_nearest(np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[0.2, 0.0], [0.4, 0.0]]), 1.0)
    (array([0]), array([0]))
    """
    src = np.asarray(src, dtype=float).reshape(-1, 2)
    dst = np.asarray(dst, dtype=float).reshape(-1, 2)
    if len(src) == 0 or len(dst) == 0:
        return np.empty(0, int), np.empty(0, int)
    d1, j = cKDTree(dst).query(src, distance_upper_bound=radius)
    ok = np.isfinite(d1)
    src_idx = np.nonzero(ok)[0]
    dst_idx = j[ok]
    # the nearest src of a matched dst is within radius (src itself is)
    _, back = cKDTree(src).query(dst[dst_idx])
    mutual = back == src_idx
    return src_idx[mutual], dst_idx[mutual]


@functools.lru_cache(maxsize=64)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    t, w = np.polynomial.legendre.leggauss(n)
    t.flags.writeable = False
    w.flags.writeable = False
    return t, w


def gauss_legendre(n: int, a: float = -1.0, b: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the ``n``-point Gauss-Legendre rule on ``[a, b]``.

    Exact for polynomials of degree ``2n - 1``; the rule on [-1, 1] is
    computed once per ``n`` (cached, read-only).

    Examples
    --------
    >>> x, w = gauss_legendre(3, 0.0, 2.0)
    >>> round(float(np.sum(w * x**5)), 12)  # int_0^2 x^5 dx = 64/6
    10.666666666667
    """
    t, w = _leggauss(int(n))
    half = 0.5 * (b - a)
    return half * t + 0.5 * (a + b), half * w
