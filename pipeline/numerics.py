"""Numerical helpers shared by the stages and the model (no I/O, no settings).

- :func:`robust_sd`: the normal-consistent median absolute deviation;
- :func:`normalised_median_residuals`: the normalised median test of PIV
  vector fields (Westerweel & Scarano 2005), used by the actin PIV and by the
  correlation that predicts bead displacements;
- :func:`mutual_nearest`: mutual nearest-neighbour matching of two point
  sets, used to link beads and to refine the registration;
- :func:`gaussian_filter`: scipy's ``ndimage.gaussian_filter`` (reflect
  mode, truncate 4) on 2-D images, computed by OpenCV,
  :func:`gaussian_reach`, the pixels it reads on either side, and
  :func:`coarse_gaussian_filter`, a wide Gaussian smoothing computed on a
  binned image;
- :func:`bounding_box`, :func:`grown_box`: a mask's bounding box grown by a
  margin, clipped to the image (the stages compute on such crops);
- :func:`gauss_legendre`: Gauss-Legendre nodes and weights on an interval;
- :func:`gauss_jacobi`: Gauss-Jacobi rules accurate to a few ulps (tested
  against mpmath), :func:`jacobi_table` (Jacobi polynomials by recurrence);
- :func:`graded_rule`, :func:`graded_rule_offsets`: composite Gauss-Legendre
  rules graded toward both ends (end-point singularities).
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
from scipy import special
from scipy.spatial import cKDTree

__all__ = [
    "MAD_TO_SD",
    "bounding_box",
    "coarse_gaussian_filter",
    "gauss_jacobi",
    "gauss_legendre",
    "gaussian_filter",
    "gaussian_reach",
    "graded_rule",
    "graded_rule_offsets",
    "grown_box",
    "jacobi_table",
    "mutual_nearest",
    "normalised_median_residuals",
    "robust_sd",
]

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


def gaussian_filter(image: np.ndarray, sigma: float) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(image, sigma)`` of a 2-D image, in float64, computed by OpenCV.

    The same kernel (scipy's: the Gaussian sampled at integer offsets up to
    ``int(4 sigma + 0.5)`` px, normalised to sum 1) and the same border
    (scipy's ``reflect`` is OpenCV's ``BORDER_REFLECT``), so the values agree
    with scipy's to rounding (~1e-16 relative); OpenCV's separable filter is
    vectorised and about twice as fast on the wide kernels of the
    segmentation's local means.

    Parameters
    ----------
    image : ndarray, shape (Y, X)
    sigma : float
        Standard deviation (px); 0 returns a float64 copy.

    Returns
    -------
    ndarray, shape (Y, X), float64

    Examples
    --------
    >>> from scipy import ndimage
    >>> im = np.random.default_rng(0).normal(size=(20, 30))
    >>> bool(np.allclose(gaussian_filter(im, 3.0), ndimage.gaussian_filter(im, 3.0), rtol=0, atol=1e-14))
    True
    """
    import cv2

    image = np.ascontiguousarray(image, dtype=np.float64)
    if image.ndim != 2:
        raise ValueError(f"gaussian_filter takes a 2-D image, not shape {image.shape}")
    if sigma <= 0:
        return image.copy()
    radius = gaussian_reach(sigma)
    x = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 / (float(sigma) * float(sigma)) * x**2)  # as scipy's _gaussian_kernel1d
    kernel /= kernel.sum()
    return cv2.sepFilter2D(image, cv2.CV_64F, kernel, kernel, borderType=cv2.BORDER_REFLECT)


def coarse_gaussian_filter(image: np.ndarray, sigma: float, factor: int) -> np.ndarray:
    """A Gaussian smoothing of SD ``sigma`` (px) computed on the image binned ``factor`` x ``factor``.

    The block means, then :func:`gaussian_filter` at the SD that, with the
    binning's and the bilinear upsampling's own spread ((factor^2 - 1) / 12
    and (factor^2 - 1) / 6 px^2 per axis), makes ``sigma``, then OpenCV's
    bilinear resize back onto the pixel grid (the block centres stay in
    place). For a smoothing several blocks wide this is the smoothing of
    :func:`gaussian_filter` to a small fraction of the image's range (sharp
    edges deviate most) at a fraction of its cost. The border is scipy's
    ``reflect`` where the image ends on a whole block (always at the first
    row and column); where it does not, the image is reflected about the
    last block's edge, up to ``factor - 1`` px beyond its own, and values
    within the filter's reach (4 sigma) of that border differ more.

    Parameters
    ----------
    image : ndarray, shape (Y, X)
    sigma : float
        Standard deviation (px); at least ``factor`` (else the binning alone blurs more).
    factor : int
        Binning (px); 1 is :func:`gaussian_filter` itself.

    Returns
    -------
    ndarray, shape (Y, X), float64

    Examples
    --------
    >>> im = np.zeros((60, 70)); im[20:40, 25:50] = 1.0
    >>> bool(np.abs(coarse_gaussian_filter(im, 9.0, 3) - gaussian_filter(im, 9.0)).max() < 0.01)
    True
    """
    import cv2

    factor = int(factor)
    if factor <= 1:
        return gaussian_filter(image, sigma)
    if sigma < factor:
        raise ValueError(f"coarse_gaussian_filter: sigma {sigma} px is below the binning {factor} px")
    image = np.asarray(image, dtype=np.float64)
    ny, nx = image.shape
    # to whole blocks by reflection at the far edges; the smoothed blocks get one more reflected
    # block on each side so that the resize's flat edge half-blocks fall outside the image
    padded = np.pad(image, ((0, -ny % factor), (0, -nx % factor)), mode="symmetric")
    blocks = padded.reshape(padded.shape[0] // factor, factor, padded.shape[1] // factor, factor).mean(axis=(1, 3))
    coarse_sd = math.sqrt(float(sigma) ** 2 - (factor**2 - 1) / 4.0) / factor
    smooth = np.pad(gaussian_filter(blocks, coarse_sd), 1, mode="symmetric")
    fine = cv2.resize(smooth, (smooth.shape[1] * factor, smooth.shape[0] * factor), interpolation=cv2.INTER_LINEAR)
    return fine[factor : factor + ny, factor : factor + nx]


def gaussian_reach(sigma: float) -> int:
    """Pixels on either side of a pixel that :func:`gaussian_filter` (scipy's truncate 4) reads; 0 for sigma <= 0.

    Examples
    --------
    >>> gaussian_reach(3.0), gaussian_reach(0.0)
    (12, 0)
    """
    return int(4.0 * float(sigma) + 0.5) if sigma > 0 else 0


def grown_box(box: tuple[slice, slice], margin: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    """A box (two slices with explicit starts and stops, in px) grown by ``margin`` px on every side, clipped to ``shape``.

    Examples
    --------
    >>> grown_box((slice(2, 5), slice(0, 3)), 2, (6, 10))
    (slice(0, 6, None), slice(0, 5, None))
    """
    return tuple(slice(max(b.start - margin, 0), min(b.stop + margin, n)) for b, n in zip(box, shape))


def bounding_box(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice] | None:
    """The rows and columns of a 2-D mask's True pixels, grown by ``margin`` px and clipped to the mask; None if it is empty.

    Examples
    --------
    >>> m = np.zeros((5, 6), bool)
    >>> m[1:3, 2] = True
    >>> bounding_box(m, 1)
    (slice(0, 4, None), slice(1, 4, None))
    >>> bounding_box(np.zeros((3, 3), bool)) is None
    True
    """
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    box = (slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
    return grown_box(box, margin, mask.shape)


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
    nb = np.stack(
        [
            pad[1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]
            for dy in (-1, 0, 1)
            for dx in (-1, 0, 1)
            if (dy, dx) != (0, 0)
        ],
        axis=2,
    )  # (ny, nx, 8, k)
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


# -- Jacobi polynomials and Gauss-Jacobi rules ----------------------------------


def _jacobi_coefficients(n: int, a: float, b: float) -> tuple:
    """Constants of the three-term recurrence for k < n, in the operations the per-point loop used
    (so the values of the polynomials are unchanged to the bit): computed once per call, not per point."""
    k = np.arange(max(n, 2), dtype=float)
    c = 2 * k + a + b
    return c - 1, c * (c - 2), a * a, b * b, 2 * (k + a - 1) * (k + b - 1) * c, 2 * k * (k + a + b) * (c - 2)


def _jacobi_table_py(n, a, b, x, c1, c2, aa, bb, c3, den):
    m = x.size
    P = np.empty((n, m))
    for j in range(m):
        p0 = 1.0
        p1 = (a + 1) + (a + b + 2) * (x[j] - 1) / 2
        if n > 0:
            P[0, j] = p0
        if n > 1:
            P[1, j] = p1
        for k in range(2, n):
            p2 = (c1[k] * (c2[k] * x[j] + aa - bb) * p1 - c3[k] * p0) / den[k]
            P[k, j] = p2
            p0, p1 = p1, p2
    return P


def _jacobi_moments_py(n, a, b, x, v, ca, cb, cc):
    # out[i, k] = sum_j v[i, j] P_k(x[i, j]), the recurrence run over a whole row at once (the
    # inner loop over points vectorises): the table is never stored (the composite R1 rule of the
    # crawling solver has ~1e6 points per assembly; storing P and contracting it was 4/5 of the time)
    rows, cols = x.shape
    out = np.zeros((rows, n))
    p0 = np.empty(cols)
    p1 = np.empty(cols)
    for i in range(rows):
        xi = x[i]
        vi = v[i]
        s0 = 0.0
        s1 = 0.0
        for j in range(cols):
            p0[j] = 1.0
            p1[j] = (a + 1) + (a + b + 2) * (xi[j] - 1) / 2
            s0 += vi[j]
            s1 += vi[j] * p1[j]
        if n > 0:
            out[i, 0] = s0
        if n > 1:
            out[i, 1] = s1
        for k in range(2, n):
            s = 0.0
            ak, bk, ck = ca[k], cb[k], cc[k]
            for j in range(cols):
                q = (ak * xi[j] + bk) * p1[j] - ck * p0[j]
                p0[j] = p1[j]
                p1[j] = q
                s += vi[j] * q
            out[i, k] = s
    return out


def _jacobi_pair_py(n, a, b, x):
    # the recurrence coefficients depend on k only: computed once, not per point (2.5x faster
    # at 125 points and degree 125, where Gauss-Jacobi's Newton steps spend their time)
    m = x.size
    pn = np.empty(m)
    pm = np.empty(m)
    ca = np.empty(n + 1)
    cb = np.empty(n + 1)
    cc = np.empty(n + 1)
    for k in range(2, n + 1):
        c = 2 * k + a + b
        den = 2 * k * (k + a + b) * (c - 2)
        ca[k] = (c - 1) * c * (c - 2) / den
        cb[k] = (c - 1) * (a * a - b * b) / den
        cc[k] = 2 * (k + a - 1) * (k + b - 1) * c / den
    for j in range(m):
        p0 = 1.0
        p1 = (a + 1) + (a + b + 2) * (x[j] - 1) / 2
        if n == 0:
            pn[j], pm[j] = 1.0, 0.0
            continue
        for k in range(2, n + 1):
            p2 = (ca[k] * x[j] + cb[k]) * p1 - cc[k] * p0
            p0, p1 = p1, p2
        pn[j], pm[j] = p1, p0
    return pn, pm


@functools.cache
def _compiled(name: str):
    """The numba-compiled recurrence ``name`` (numba is imported on first use: it costs ~1 s)."""
    import numba

    return numba.njit(cache=True)(
        {"table": _jacobi_table_py, "pair": _jacobi_pair_py, "moments": _jacobi_moments_py}[name]
    )


def jacobi_table(n: int, a: float, b: float, x: np.ndarray) -> np.ndarray:
    """P_k^(a, b)(x) for k < n, shape (n, x.size), by the three-term recurrence.

    Compiled (numba, on first use): the recurrence is sequential in k, and
    numpy's per-call overhead dominated the crawling solver's assembly.
    """
    x = np.ascontiguousarray(np.asarray(x, dtype=float).ravel())
    n, a, b = int(n), float(a), float(b)
    return _compiled("table")(n, a, b, x, *_jacobi_coefficients(n, a, b))


def jacobi_moments(n: int, a: float, b: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row sums ``out[i, k] = sum_j v[i, j] P_k^(a, b)(x[i, j])`` for k < n, shape (rows, n).

    The same as contracting :func:`jacobi_table` with ``v`` row by row, with
    the table never stored (compiled).

    Examples
    --------
    >>> x = np.array([[0.5, -0.25]]); v = np.array([[2.0, 1.0]])
    >>> np.allclose(jacobi_moments(3, 0.3, -0.3, x, v), jacobi_table(3, 0.3, -0.3, x.ravel()) @ v.ravel())
    True
    """
    x = np.ascontiguousarray(np.asarray(x, dtype=float))
    v = np.ascontiguousarray(np.asarray(v, dtype=float))
    if x.ndim != 2 or x.shape != v.shape:
        raise ValueError(f"x and v must be 2-D arrays of one shape, got {x.shape} and {v.shape}")
    n, a, b = int(n), float(a), float(b)
    c1, c2, aa, bb, c3, den = _jacobi_coefficients(n, a, b)
    den[:2] = 1.0  # k < 2 does not use the recurrence
    # divisions out of the inner loop (as in _jacobi_pair_py): rounding differs from the table's by ulps
    return _compiled("moments")(n, a, b, x, v, c1 * c2 / den, c1 * (aa - bb) / den, c3 / den)


def _jacobi_pair(n: int, a: float, b: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P_n^(a,b)(x) and P_{n-1}^(a,b)(x) by the recurrence."""
    return _compiled("pair")(int(n), float(a), float(b), np.ascontiguousarray(x, dtype=float))


def _jacobi_derivative(n: int, a: float, b: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P_n^(a,b)(x) and its derivative (from P_n, P_{n-1} and the standard identity)."""
    pn, pm = _jacobi_pair(n, a, b, x)
    c = 2 * n + a + b
    # (2n+a+b)(1-x^2) P_n' = n (a - b - c x) P_n + 2 (n+a)(n+b) P_{n-1}
    dp = (n * (a - b - c * x) * pn + 2 * (n + a) * (n + b) * pm) / (c * (1 - x) * (1 + x))
    return pn, dp


def gauss_jacobi(n: int, a: float, b: float, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss rule for int (1-x)^a (1+x)^b g(x) dx (a, b > -1).

    Nodes from ``x0`` (the nodes of a nearby rule, e.g. the previous
    iterate's theta), else from the Gatteschi-Pittaluga asymptotic formula
    (|a|, |b| <= 1/2), else from ``scipy.special.roots_jacobi``, polished by
    Newton steps; weights proportional to 1 / ((1 - x_i^2) P_n'(x_i)^2),
    scaled to the exact zeroth moment 2^(a+b+1) B(a+1, b+1).
    Returns nodes in increasing order and weights.
    """
    if n < 1:
        raise ValueError(f"a Gauss rule needs n >= 1 nodes, got {n}")
    polished = None
    if x0 is not None and len(x0) == n:
        polished = _newton_polish(n, a, b, np.array(x0, dtype=float), 4)
    if polished is None and max(abs(a), abs(b)) <= 0.5:
        # the asymptotic nodes are within ~1.3e-3 of the local spacing: Newton converges
        # in 3-4 steps, ~15x cheaper than roots_jacobi's banded eigenproblem at 125 nodes
        polished = _newton_polish(n, a, b, _gatteschi_pittaluga(n, a, b), 6)
    if polished is None:
        polished = _newton_polish(n, a, b, np.sort(np.asarray(special.roots_jacobi(n, a, b)[0], dtype=float)), 2)
    if polished is None:
        raise ArithmeticError(f"Gauss-Jacobi nodes did not converge (n={n}, a={a}, b={b})")
    x, dp = polished
    w = 1.0 / ((1 - x) * (1 + x) * dp**2)
    # the classical constant from log-gammas of size ~n log n carries their
    # rounding (4e-13 at n = 400); the weights are positive, so scaling them
    # to the exact zeroth moment fixes it to a few ulps
    mu0 = 2.0 ** (a + b + 1) * math.exp(special.gammaln(a + 1) + special.gammaln(b + 1) - special.gammaln(a + b + 2))
    return x, w * (mu0 / math.fsum(w))


def _gatteschi_pittaluga(n: int, a: float, b: float) -> np.ndarray:
    """Approximate zeros of P_n^(a,b), |a|, |b| <= 1/2, increasing (Gatteschi and Pittaluga's formula,
    as used by Hale and Townsend, SIAM J. Sci. Comput. 35, 2013; within 1.3e-3 of the local node
    spacing for n = 2..640, |a| = |b| < 1/2)."""
    k = np.arange(1, n + 1)
    rho = n + (a + b + 1) / 2
    phi = (k + a / 2 - 0.25) * np.pi / rho
    t = phi + ((0.25 - a * a) / np.tan(phi / 2) - (0.25 - b * b) * np.tan(phi / 2)) / (4 * rho * rho)
    return np.cos(t)[::-1]


def _newton_polish(n: int, a: float, b: float, x: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Newton steps on P_n^(a,b) from x: (nodes, P_n' there), or None if they do not converge to ordered zeros."""
    for _ in range(steps + 1):
        pn, dp = _jacobi_derivative(n, a, b, x)
        step = pn / dp
        if np.max(np.abs(step)) < 4e-16:
            # the last sub-ulp step still matters next to the ends (the weight moves by ~n^2
            # ulps per ulp of a node there): applied, and P_n' evaluated at the final nodes
            x = x - step
            pn, dp = _jacobi_derivative(n, a, b, x)
            break
        x = x - step
    else:
        pn, dp = _jacobi_derivative(n, a, b, x)
        if not np.max(np.abs(pn / dp)) <= 1e-14:
            return None
    if np.any(np.diff(x) <= 0) or x[0] <= -1 or x[-1] >= 1:
        return None
    return x, dp


def graded_rule(
    a: float, b: float, *, sigma: float = 0.3, levels: int = 30, order: int = 12
) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre rule on [a, b] graded geometrically toward both ends.

    Exponentially convergent (in ``levels``) for integrands with algebraic or
    logarithmic end-point singularities.
    """
    x, w, _, _ = graded_rule_offsets(a, b, sigma=sigma, levels=levels, order=order)
    return x, w


def graded_rule_offsets(
    a: float, b: float, *, sigma: float = 0.3, levels: int = 30, order: int = 12
) -> tuple[np.ndarray, ...]:
    """:func:`graded_rule` plus the exact distances ``x - a`` and ``b - x`` of its nodes.

    Near a singular end the integrand must be evaluated from the distance,
    not from ``x - a`` of a rounded node.
    """
    h = (b - a) / 2
    r = sigma ** np.arange(levels, 0, -1)
    br = np.concatenate(([0.0], h * r, [h]))  # offsets of the left half from a
    lo, hi = br[:-1], br[1:]
    g, gw = _leggauss(int(order))
    half = (hi - lo)[:, None] / 2
    off = (lo[:, None] + half * (g + 1)).ravel()  # distance from the nearer end
    wt = (half * gw).ravel()
    da = np.concatenate((off, 2 * h - off[::-1]))  # x - a
    db = np.concatenate((2 * h - off, off[::-1]))  # b - x
    x = np.concatenate((a + off, b - off[::-1]))
    return x, np.concatenate((wt, wt[::-1])), da, db
