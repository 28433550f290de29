"""Actin flow between consecutive (registered) actin frames.

Default method: multi-pass PIV with window deformation built from OpenPIV's
pieces (``pyprocess.extended_search_area_piv`` for the correlation,
``windef.create_deformation_field`` for the predictor, ``validation`` and
``filters.replace_outliers`` for the validation with replacement).  The passes
are driven here rather than by ``windef.simple_multipass`` because:

* everything stays in image axes: ``u`` along +x (column), ``v`` along +y (row,
  DOWN); ``simple_multipass`` flips ``v`` and ``y`` to "physical" axes on
  return, and ``multipass_img_deform`` fills a masked predictor with zeros;
* vectors outside the cell are treated as missing and in-painted from the
  cell's own vectors at every pass, so the background's noise vectors do not
  enter the deformation of the windows at the cell edge;
* OpenPIV puts the window centre at ``start + w/2``; with pixel centres at
  integer coordinates the centre is ``start + (w - 1)/2``: positions here are
  corrected by -0.5 px.

The symmetric deformation makes the displacement centred in time between the
two frames.  Alternatives: OpenCV's Farneback (``method="farneback"``) and DIS
(``method="dis"``) dense optical flow, sampled on the same kind of grid.
"""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import ndimage as ndi

from ..config import PIVSettings
from ..errors import AnalysisError, InputError
from ..numerics import bounding_box, normalised_median_residuals

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PIVField:
    """A displacement field between two frames, on a regular grid.

    Attributes
    ----------
    x, y : ndarray, shape (ny, nx)
        Vector positions (px, image axes, pixel centres at integers): the
        window centres on a regular grid, except that with a mask the position
        of a window partly outside it is the centroid of its squared weight
        (the mask or the edge taper: the part of the window that carries the
        moving texture, as the correlation weighs it), where its displacement,
        the weighted mean of the flow over the window, belongs.
    u, v : ndarray, shape (ny, nx)
        Displacement from the first to the second frame (px per frame interval)
        along +x (column) and +y (row, down).
    valid : ndarray of bool, shape (ny, nx)
        True where the vector passed validation (False: replaced/interpolated).
    inside : ndarray of bool, shape (ny, nx)
        True where the position is inside the mask given (all True without one).
    windows : tuple of int
        Window sizes of the passes (px) (OpenCV methods: the averaging window).
    method : str
    support_cov : ndarray, shape (ny, nx, 3), or None
        Second central moments ``(sxx, sxy, syy)`` (px^2) of the squared weight
        (the mask or the edge taper) inside each final window, about the vector's
        position: the extent of the texture the vector averages (``w^2/12``
        on the diagonal for a window wholly inside).  None without a mask or
        for the OpenCV methods.
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    inside: np.ndarray
    windows: tuple[int, ...]
    method: str
    support_cov: np.ndarray | None = None


def _pow2_ceil(n: float) -> int:
    return int(2 ** np.ceil(np.log2(max(n, 1.0))))


def choose_windows(
    max_displacement_px: float,
    cell_width_px: float | None = None,
    *,
    final_passes: int = 3,
) -> tuple[int, ...]:
    """Interrogation windows of the passes, from the displacement and cell size.

    The first window holds at least 4 times the largest displacement (the
    one-quarter rule of Keane & Adrian, so the first correlation finds the
    peak) and at least 64 px; windows then halve down to the final one, which
    is 32 px (16 px for cells narrower than 32 px, so that the vectors sample
    the cell and not the background), repeated ``final_passes`` times: repeated
    passes at the final size converge the window deformation (a single pass
    per size under-resolves a 64 px wave by half).

    Parameters
    ----------
    max_displacement_px : float
        Largest expected displacement between the two frames (px).
    cell_width_px : float, optional
        Width of the cell (px).
    final_passes : int
        Passes at the final window size.

    Returns
    -------
    tuple of int
        Window sizes (px), e.g. ``(64, 32, 32, 32)``.
    """
    final = 32 if cell_width_px is None or cell_width_px >= 32 else 16
    first = max(64, _pow2_ceil(4 * max_displacement_px))
    sizes = []
    w = first
    while w > final:
        sizes.append(w)
        w //= 2
    sizes += [final] * max(1, final_passes)
    return tuple(sizes)


def _grid_interp(yg, xg, f, yq, xq):
    """Spline of a field on a grid (rows yg, columns xg) at the grid yq x xq;
    the degree drops with the nodes available (constant along a 1-node axis)."""
    from scipy.interpolate import RectBivariateSpline

    f = np.asarray(f, dtype=float)
    if len(yg) == 1:
        f, yg = np.vstack([f, f]), np.array([yg[0] - 1.0, yg[0] + 1.0])
    if len(xg) == 1:
        f, xg = np.hstack([f, f]), np.array([xg[0] - 1.0, xg[0] + 1.0])
    spline = RectBivariateSpline(yg, xg, f, kx=min(3, len(yg) - 1), ky=min(3, len(xg) - 1))
    return spline(yq, xq)


def _fill_nearest(a: np.ndarray) -> np.ndarray:
    """Replace NaNs by the nearest finite value (zeros if none)."""
    bad = ~np.isfinite(a)
    if not bad.any():
        return a
    if bad.all():
        return np.zeros_like(a)
    idx = ndi.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return a[tuple(idx)]


def _openpiv_pair(a, b, windows, settings, mask, weight, static=None, taper=None):
    """Multi-pass OpenPIV with window deformation: ``(x, y, u, v, valid, inside, support_cov)`` on the
    last grid (``support_cov`` as in :class:`PIVField`).

    ``static``: the camera's fixed pattern in frames a and b (see
    :func:`piv_pair`), deformed and correlated like them; its correlation is
    subtracted from theirs at every pass.

    ``taper`` (:func:`_edge_taper`) multiplies the frames of every pass
    *after* their deformation, the same weight on both (tapers applied
    before it would be shifted by -d/2 and +d/2: a static envelope pulling
    the cell ends towards zero). The correlation then weighs each pixel by
    ``weight**2`` (the product of the two tapered frames), and at
    convergence a window's displacement is the ``weight**2``-mean of the
    true flow over the window, not its value at the node: the last pass
    reports that mean (residual plus the mean of the dense predictor over
    the window) at the ``weight**2`` centroid (:func:`_alignment_means`).

    Only the windows whose vector is kept (centre inside the mask) are
    deformed and correlated: the others are set missing and in-painted from
    these at every pass anyway, so computing them would change nothing.
    """
    from openpiv import pyprocess

    overlaps = [int(round(w * settings.overlap)) for w in windows]
    images = [a, b] + ([] if static is None else list(static))
    splines = None  # the images' spline coefficients, computed once for every deformation pass
    u = v = None
    x_old = y_old = None
    for k, (w, ov) in enumerate(zip(windows, overlaps)):
        if min(a.shape) < w:
            raise AnalysisError(f"the image ({a.shape[1]}x{a.shape[0]} px) is smaller than the {w} px PIV window")
        x, y = pyprocess.get_rect_coordinates(a.shape, w, ov)  # OpenPIV centres (start + w/2)
        inside = _inside(mask, x, y, a.shape)
        if k == 0:
            u_pre, v_pre, deformed, dense = np.zeros(x.shape), np.zeros(x.shape), images, None
        else:
            splines = splines or [_spline_coefficients(im) for im in images]
            need = _covered(inside, w, w - ov, a.shape)
            u_pre, v_pre, deformed, dense = _deformed_pair(splines, need, x, y, x_old, y_old, u, v)
        if taper is not None:
            deformed = [im * taper for im in deformed]
        if k == len(windows) - 1 and dense is not None and weight is not None:
            u_pre, v_pre = _alignment_means(weight**2, dense, inside, u_pre, v_pre, w, w - ov)
        du, dv, s2n = _correlate(*deformed[:2], w, ov, settings, tuple(deformed[2:]) or None, selected=inside)
        shape = x.shape
        u = np.reshape(du, shape) + u_pre
        v = np.reshape(dv, shape) + v_pre
        u, v, valid, flags = _validated(u, v, np.reshape(s2n, shape), inside, settings)
        x_old, y_old = x, y
        log.debug(
            "pass %d (window %d): %d/%d vectors inside, %d replaced",
            k,
            w,
            inside.sum(),
            inside.size,
            (flags & inside).sum(),
        )
    x, y = x - 0.5, y - 0.5
    cov = None
    if weight is not None:
        x, y, cov = _mask_centroids(weight**2, x, y, windows[-1])
    return x, y, u, v, valid, inside, cov


def _alignment_means(w2, dense, inside, u_pre, v_pre, w, step):
    """The ``w2``-weighted mean of the dense predictor ``dense = (u, v)`` (px, on the frame) over each
    kept w x w window (grid ``step`` px, OpenPIV's layout): what the last pass's residual is added to.

    A window partly outside the cell sees the flow only where ``w2`` is not
    zero; at convergence the correlation aligns the frames there, so the
    measured displacement is the ``w2``-mean of the true flow, which the
    residual plus this mean estimates, whatever the predictor does outside
    (in-painted vectors, a flat extrapolation beyond the cell ends).
    Windows with no weight keep the node's predictor.
    """
    # integral images: exact window sums at OpenPIV's window starts
    sums = [np.pad(np.cumsum(np.cumsum(f, 0), 1), ((1, 0), (1, 0))) for f in (w2, w2 * dense[0], w2 * dense[1])]
    r, c = np.nonzero(inside)
    r0, c0 = r * step, c * step

    def box(S):
        return S[r0 + w, c0 + w] - S[r0, c0 + w] - S[r0 + w, c0] + S[r0, c0]

    total, su, sv = (box(S) for S in sums)
    ok = total > 1e-9
    u, v = u_pre.copy(), v_pre.copy()
    u[r[ok], c[ok]] = su[ok] / total[ok]
    v[r[ok], c[ok]] = sv[ok] / total[ok]
    return u, v


#: Padding of scipy's ``map_coordinates(mode="nearest")`` before its spline prefilter (its
#: ``_prepad_for_spline_filter``): the same padding here gives the same coefficients.
_SPLINE_PAD = 12


def _spline_coefficients(image):
    """Cubic B-spline coefficients of an image, edge-padded as ``map_coordinates(mode="nearest")``
    pads it: computed once and sampled at every pass (:func:`_sampled`) with identical values."""
    padded = np.pad(np.asarray(image, dtype=float), _SPLINE_PAD, mode="edge")
    return ndi.spline_filter(padded, order=3, output=np.float64, mode="nearest")


def _sampled(coefficients, rows, cols):
    """The image of :func:`_spline_coefficients` at (rows, cols) (px, unpadded frame)."""
    at = np.stack([rows + _SPLINE_PAD, cols + _SPLINE_PAD])
    return ndi.map_coordinates(coefficients, at, order=3, mode="nearest", prefilter=False)


def _inside(mask, x, y, image_shape):
    """The grid points whose vector is kept: centre (OpenPIV's, ``start + w/2``) in the mask."""
    if mask is None:
        return np.ones(x.shape, bool)
    # The centre (y - 0.5) is a half-integer for even windows: take the pixel
    # below/right of it, consistently (floor(y)).
    return mask[
        np.clip(np.floor(y).astype(int), 0, image_shape[0] - 1),
        np.clip(np.floor(x).astype(int), 0, image_shape[1] - 1),
    ]


def _covered(selected, w, step, image_shape):
    """The pixels of the w x w windows (grid ``step`` px, OpenPIV's layout) at the selected grid points."""
    need = np.zeros(image_shape, bool)
    for r, c in zip(*np.nonzero(selected)):
        need[r * step : r * step + w, c * step : c * step + w] = True
    return need


def _deformed_pair(splines, need, x, y, x_old, y_old, u, v):
    """The predictor of a pass on its grid and the images deformed by it at the ``need`` pixels.

    ``splines``: the coefficients of frames a, b (and of the static pair, if
    any) from :func:`_spline_coefficients`. Returns ``(u_pre, v_pre, [a', b']
    + [static a', static b'])``; the deformed images are zero outside
    ``need``, and ``dense = (u, v)``: the predictor at every ``need`` pixel
    (zero elsewhere).
    """
    # Predictor interpolated from the previous grid (spline, as OpenPIV).
    u_pre = _grid_interp(y_old[:, 0], x_old[0, :], u, y[:, 0], x[0, :])
    v_pre = _grid_interp(y_old[:, 0], x_old[0, :], v, y[:, 0], x[0, :])
    # Symmetric deformation: sample a at p - d/2 and b at p + d/2, with d
    # the dense predictor (OpenPIV's 'symmetric' scheme; the bicubic spline
    # of its create_deformation_field, evaluated on the needed rows and
    # columns only, with the degree dropping on grids of < 4 nodes).
    rows, cols = np.nonzero(need)
    r0, c0 = (rows.min(), cols.min()) if len(rows) else (0, 0)
    r_axis = np.arange(r0, rows.max() + 1 if len(rows) else 0, dtype=float)
    c_axis = np.arange(c0, cols.max() + 1 if len(cols) else 0, dtype=float)
    ut = _grid_interp(y[:, 0], x[0, :], u_pre, r_axis, c_axis)[rows - r0, cols - c0]
    vt = _grid_interp(y[:, 0], x[0, :], v_pre, r_axis, c_axis)[rows - r0, cols - c0]
    back, ahead = (rows - vt / 2, cols - ut / 2), (rows + vt / 2, cols + ut / 2)
    out = []
    for i, coefficients in enumerate(splines):
        image = np.zeros(need.shape)
        image[rows, cols] = _sampled(coefficients, *(back if i % 2 == 0 else ahead))
        out.append(image)
    dense = (np.zeros(need.shape), np.zeros(need.shape))
    dense[0][rows, cols], dense[1][rows, cols] = ut, vt
    return u_pre, v_pre, out, dense


def _window_correlation(fa, fb, w, ov, normalized, selected=None):
    """OpenPIV's FFT cross-correlation of every w x w window pair (circular), as in its
    ``extended_search_area_piv`` with the search area equal to the window; only the
    ``selected`` windows (bool, the grid's shape) when given, in C order."""
    from openpiv import pyprocess

    if selected is None:
        aa = pyprocess.sliding_window_array(fa, (w, w), (ov, ov), backend="auto")
        bb = pyprocess.sliding_window_array(fb, (w, w), (ov, ov), backend="auto")
    else:
        # OpenPIV's sliding_window_array at the selected windows only (the same pixels)
        r, c = np.nonzero(selected)
        step = w - ov
        win_y = np.arange(w)[None, :, None] + (r * step)[:, None, None]
        win_x = np.arange(w)[None, None, :] + (c * step)[:, None, None]
        aa, bb = fa[win_y, win_x], fb[win_y, win_x]
    return pyprocess.fft_correlate_images(
        aa, bb, correlation_method="circular", normalized_correlation=normalized, backend="auto"
    )


def _correlate(fa, fb, w, ov, settings, static=None, selected=None):
    """One pass's correlation peaks: displacements and signal-to-noise, flat.

    OpenPIV's pieces, in the order of its ``extended_search_area_piv``
    (identical results without ``static``). With ``static`` (the fixed
    pattern's two frames, processed like ``fa, fb``), its correlation is
    subtracted from the frames' before the peak search: a static pattern
    correlates at its own (near-zero) displacement and pulls the texture's
    peak towards it; what is subtracted is its expected contribution, so the
    texture's peak is left where it is. ``selected`` (bool, the grid's
    shape): only those windows are correlated, the others get NaN
    displacements and signal-to-noise 0.
    """
    from openpiv import pyprocess

    # Without the high-pass the windows keep their mean, whose flat
    # correlation swamps the texture's peak: normalise.
    normalized = settings.highpass_px is None
    n_rows, n_cols = pyprocess.get_field_shape(fa.shape, (w, w), (ov, ov))
    if selected is not None and selected.all():
        selected = None
    u = np.full(n_rows * n_cols, np.nan)
    v = np.full(n_rows * n_cols, np.nan)
    s2n = np.zeros(n_rows * n_cols)
    at = slice(None) if selected is None else np.flatnonzero(selected)
    if selected is not None and not selected.any():
        return u, v, np.reshape(s2n, (n_rows, n_cols))
    corr = _window_correlation(fa, fb, w, ov, normalized, selected)
    if static is not None:
        corr = corr - _window_correlation(static[0], static[1], w, ov, normalized, selected)
    u[at], v[at], s2n[at] = _peaks(corr, settings.sig2noise_method, max(1, int(round(settings.sig2noise_width_px))))
    return u, v, np.reshape(s2n, (n_rows, n_cols))


def _peaks(corr, method, width):
    """Displacements (px) and signal-to-noise (second peak ``width`` px away) of the correlation maps
    ``corr`` (n, w, w), flat."""
    from openpiv import pyprocess

    with _quiet():
        try:
            u, v = pyprocess.vectorized_correlation_to_displacements(corr, None, None, subpixel_method="gaussian")
            s2n = pyprocess.vectorized_sig2noise_ratio(corr, sig2noise_method=method, width=width)
        except ValueError:
            # OpenPIV 0.26's vectorised peak finder counts a corner peak
            # twice and, when the count reaches the number of windows
            # (many blank windows outside the tapered cell), returns an
            # array of the wrong shape; the scalar path is robust.
            u, v = pyprocess.correlation_to_displacement(corr, 1, len(corr), subpixel_method="gaussian", backend="auto")
            s2n = pyprocess.sig2noise_ratio(corr, sig2noise_method=method, width=width, backend="auto")
    return np.ravel(u), np.ravel(v), np.ravel(s2n)


def _validated(u, v, s2n, inside, settings):
    """Vectors of one pass validated and the rejected ones replaced: ``(u, v, valid, flags)``
    (``inside``: the kept grid points, :func:`_inside`)."""
    u_in = np.where(inside, u, np.nan)
    v_in = np.where(inside, v, np.nan)
    # OpenPIV returns s2n = 0 when the first or the *second* peak lies on
    # the correlation map's border, common for good vectors after the
    # high-pass: 0 means "not measured", left to the median test (OpenPIV's
    # validation.sig2noise_val is s2n < threshold).
    flags = (s2n < settings.sig2noise_threshold) & (s2n > 0)
    flags |= ~np.isfinite(u) | ~np.isfinite(v)
    flags |= _median_outliers_inside(u_in, v_in, inside, settings.median_threshold)
    invalid = flags | ~inside
    # filters.replace_outliers(method="localmean", max_iter=10, kernel_size=2) without its
    # masked-array round trip: OpenPIV's in-painting (computed as :func:`_local_mean_inpainted`)
    filled = [_fill_nearest(_local_mean_inpainted(np.where(invalid, np.nan, c))) for c in (u_in, v_in)]
    return filled[0], filled[1], ~flags & inside, flags


def _local_mean_inpainted(array: np.ndarray, max_iter: int = 10, tol: float = 1e-3, k: int = 2) -> np.ndarray:
    """``openpiv.lib.replace_nans(array, max_iter, tol, kernel_size=k, method="localmean")`` of a 2-D
    field, value for value: every NaN replaced by the mean of the finite values in its
    (2k + 1)^2 neighbourhood, all at once, repeated until the mean square change of the
    replaced values is below ``tol``.

    OpenPIV forms the (rows, cols, 2k + 1, 2k + 1) window array of the whole field at every
    iteration; here the window sums are 25 shifted adds, each kernel row summed first as numpy
    sums OpenPIV's windows (the same order, so the same floats: tested against OpenPIV), 4-5
    times faster.
    """
    nan = np.isnan(array)
    if not nan.any():
        return array.copy()
    filled = array.copy()
    rows, cols = array.shape
    old = np.zeros(int(nan.sum()))
    for _ in range(max_iter):
        padded = np.pad(filled, k, mode="constant", constant_values=np.nan)
        ok = ~np.isnan(padded)
        values = np.where(ok, padded, 0.0)
        total = np.zeros((rows, cols))
        count = np.zeros((rows, cols), np.int64)
        for i in range(2 * k + 1):
            row = np.zeros((rows, cols))
            for j in range(2 * k + 1):
                row += values[i : i + rows, j : j + cols]
                count += ok[i : i + rows, j : j + cols]
            total += row
        new = np.divide(total, count, out=np.full((rows, cols), np.nan), where=count > 0)[nan]
        filled[nan] = new
        if np.mean((new - old) ** 2) < tol:
            break
        old = new
    return filled


def _median_outliers_inside(u_in, v_in, inside, threshold):
    """:func:`normalized_median_outliers` at the ``inside`` points (False elsewhere), computed
    on their bounding box plus one ring only: the neighbours beyond it are all missing."""
    flags = np.zeros(inside.shape, bool)
    box = bounding_box(inside, 1)
    if box is not None:
        flags[box] = normalized_median_outliers(u_in[box], v_in[box], threshold) & inside[box]
    return flags


def normalized_median_outliers(u: np.ndarray, v: np.ndarray, threshold: float, eps: float = 0.1) -> np.ndarray:
    """Universal outlier detection (Westerweel & Scarano 2005, eq. 2).

    ``r = |u0 - um| / (rm + eps)`` with ``um`` the median of the 8 neighbours
    and ``rm`` the median of their residuals ``|ui - um|``, per component;
    outlier where ``sqrt(r_u^2 + r_v^2) > threshold``.  NaN (missing)
    neighbours are ignored; NaN vectors are not flagged.  Vectorised: OpenPIV
    0.26's ``local_norm_median_val`` calls Python once per vector (40% of
    the PIV time here) and includes the centre in ``um``.

    Parameters
    ----------
    u, v : ndarray, shape (ny, nx)
        Displacements (px), NaN where missing.
    threshold : float
        Typically 2-3.
    eps : float
        Noise level of the displacement (px), 0.1 as recommended.

    Returns
    -------
    ndarray of bool
    """
    r, _ = normalised_median_residuals(np.stack([u, v], axis=-1), eps)
    return np.nan_to_num(np.sqrt(np.sum(r**2, axis=-1)), nan=0.0) > threshold


@contextlib.contextmanager
def _quiet():
    """Silence OpenPIV's prints ("Found 0 bad peak(s)") and NaN-slice warnings."""
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _mask_centroids(weight, x, y, w):
    """Weighted centroid (weight: the mask or the edge taper) of each w x w
    window centred at (x, y), and the weight's second central moments
    ``(sxx, sxy, syy)`` (px^2) in the window about the returned position."""
    m = np.asarray(weight, dtype=float)
    yy, xx = np.mgrid[: m.shape[0], : m.shape[1]]
    frac = ndi.uniform_filter(m, w, mode="constant")
    cx = ndi.uniform_filter(m * xx, w, mode="constant")
    cy = ndi.uniform_filter(m * yy, w, mode="constant")
    # second moments about each window's own centre (small numbers: no cancellation)
    dx, dy = xx - np.round(xx.mean()), yy - np.round(yy.mean())
    cxx = ndi.uniform_filter(m * dx * dx, w, mode="constant")
    cxy = ndi.uniform_filter(m * dx * dy, w, mode="constant")
    cyy = ndi.uniform_filter(m * dy * dy, w, mode="constant")
    # Window centres sit at half-integers for even w; scipy's even-size box at
    # output index i covers [i - w/2, i + w/2 - 1], centred at i - 1/2.
    off = 0.5 if w % 2 == 0 else 0.0
    r = np.clip(np.round(y + off).astype(int), 0, m.shape[0] - 1)
    c = np.clip(np.round(x + off).astype(int), 0, m.shape[1] - 1)
    f = frac[r, c]
    ok = f > 1e-6
    xc = np.where(ok, cx[r, c] / np.where(ok, f, 1), x)
    yc = np.where(ok, cy[r, c] / np.where(ok, f, 1), y)
    full = f > 1 - 1e-6  # windows wholly inside: keep the exact centre
    xo, yo = np.where(full, x, xc), np.where(full, y, yc)
    fs = np.where(ok, f, 1.0)
    # moments about the position (xo, yo), from those about the image's fixed origin
    mx, my = cx[r, c] / fs - np.round(xx.mean()), cy[r, c] / fs - np.round(yy.mean())
    ax, ay = xo - np.round(xx.mean()), yo - np.round(yy.mean())
    sxx = cxx[r, c] / fs - 2 * ax * mx + ax * ax
    sxy = cxy[r, c] / fs - ax * my - ay * mx + ax * ay
    syy = cyy[r, c] / fs - 2 * ay * my + ay * ay
    cov = np.stack([sxx, sxy, syy], axis=-1)
    box = (w * w - 1) / 12.0  # a full window of w pixels: the discrete variance
    cov[full] = (box, 0.0, box)
    cov[~ok] = np.nan
    return xo, yo, cov


def _opencv_pair(a, b, settings, method, grid_step):
    import cv2

    # 0-255 floats: Farneback's thresholds assume that range (on [0, 1]
    # images it silently returns ~zero flow); DIS wants 8-bit.
    lo, hi = np.percentile(np.concatenate([a.ravel(), b.ravel()]), [0.1, 99.9])
    scale = 255.0 / (hi - lo) if hi > lo else 1.0
    fa = np.clip((a - lo) * scale, 0, 255).astype(np.float32)
    fb = np.clip((b - lo) * scale, 0, 255).astype(np.float32)
    if method == "farneback":
        flow = cv2.calcOpticalFlowFarneback(
            fa,
            fb,
            None,
            pyr_scale=0.5,
            levels=3,
            winsize=settings.farneback_window,
            iterations=5,
            poly_n=7,
            poly_sigma=1.5,
            flags=cv2.OPTFLOW_FARNEBACK_GAUSSIAN,
        )
        window = settings.farneback_window
    else:
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        flow = dis.calc(np.round(fa).astype(np.uint8), np.round(fb).astype(np.uint8), None)
        window = 8
    # flow[..., 0] is dx (columns), flow[..., 1] dy (rows, down), a(p) ~ b(p + d).
    half = grid_step // 2
    ys = np.arange(half, a.shape[0] - half, grid_step)
    xs = np.arange(half, a.shape[1] - half, grid_step)
    x, y = np.meshgrid(xs, ys)
    u = flow[y, x, 0].astype(float)
    v = flow[y, x, 1].astype(float)
    return x.astype(float), y.astype(float), u, v, np.ones(x.shape, bool), (window,)


def _pair_windows(shape, mask, settings: PIVSettings, max_displacement_px) -> tuple[int, ...]:
    """The interrogation windows of the passes (px): the settings' or :func:`choose_windows`'."""
    if settings.windows is not None:
        return tuple(int(w) for w in settings.windows)
    width = None if mask is None else cell_width_px(mask)
    windows = choose_windows(
        4.0 if max_displacement_px is None else max_displacement_px,
        width,
        final_passes=settings.final_passes,
    )
    # A small frame cannot hold the large first windows: drop them (the
    # displacement must then be small enough for the remaining ones).
    fitting = tuple(w for w in windows if w <= min(shape))
    if fitting and fitting != windows:
        log.warning("frames of %dx%d px: PIV windows %s reduced to %s", shape[1], shape[0], windows, fitting)
        windows = fitting
    return windows


def cell_width_px(mask: np.ndarray) -> float:
    """The cell's width as the window choice (:func:`choose_windows`) takes it: twice the largest
    distance (px) from a mask pixel to the mask's edge.

    Computed on the mask's bounding box plus a one-pixel ring (the nearest
    edge pixel is in it): the same value as on the whole frame. 0 for an empty mask.
    """
    box = bounding_box(mask, 1)
    if box is None:
        return 0.0
    return 2 * float(ndi.distance_transform_edt(mask[box]).max())


def _filtered(images, settings: PIVSettings):
    """The high- and low-pass filters of the settings applied to each image."""
    out = []
    for im in images:
        if settings.highpass_px:
            im = im - ndi.gaussian_filter(im, settings.highpass_px)
        if settings.lowpass_px:
            im = ndi.gaussian_filter(im, settings.lowpass_px)
        out.append(im)
    return out


def _edge_taper(mask_c, settings: PIVSettings):
    """Weight that tapers the images to zero over ``edge_margin_px`` inside the cell edge, or None.

    The cell's edge is static while its texture moves: in a window that
    holds both, the edge pulls the correlation peak towards zero (-6% at the
    cell ends). Only on high-passed images: tapering an image that keeps its
    mean would draw a new static edge.
    """
    if mask_c is None or not settings.edge_margin_px or not settings.highpass_px:
        return None
    inner = ndi.binary_erosion(mask_c, iterations=int(round(settings.edge_margin_px)))
    return ndi.gaussian_filter(inner.astype(float), 1.0) if inner.any() else None


def _prepared_pair(a, b, mask, largest_window: int, settings: PIVSettings, static=None):
    """The frames cropped and filtered for the PIV, and their edge taper: ``(a, b, mask, taper, (y0, x0), static)``.

    Cropped to the cell plus one first window (the background far from the
    cell is never needed and costs most of the time); ``(y0, x0)`` is the
    crop's origin in the frame, ``taper`` the edge taper (:func:`_edge_taper`,
    or None), not yet applied. ``static`` (a pair or None) is processed
    exactly like ``a, b``.
    """
    images = [a, b] + ([] if static is None else list(static))
    y0, x0, mask_c = 0, 0, None
    if mask is not None:
        box = bounding_box(mask, largest_window)
        y0, x0 = box[0].start, box[1].start
        images, mask_c = [im[box] for im in images], mask[box]
    images = _filtered(images, settings)
    return images[0], images[1], mask_c, _edge_taper(mask_c, settings), (y0, x0), (tuple(images[2:]) or None)


def piv_pair(
    a: np.ndarray,
    b: np.ndarray,
    *,
    settings: PIVSettings = PIVSettings(),
    mask: np.ndarray | None = None,
    max_displacement_px: float | None = None,
    static: tuple[np.ndarray, np.ndarray] | None = None,
) -> PIVField:
    """Displacement field from frame ``a`` to frame ``b``.

    Parameters
    ----------
    a, b : ndarray, shape (Y, X)
        Consecutive, registered actin frames.
    settings : PIVSettings
        Method, windows (None: :func:`choose_windows`), validation thresholds.
    mask : ndarray of bool, shape (Y, X), optional
        The cell: the images are cropped to it (plus one first window) and
        vectors outside it are in-painted from the inside ones between passes;
        ``inside`` flags the vectors in it.
    max_displacement_px : float, optional
        Largest expected displacement (px) for the window choice; default 4 px.
    static : pair of ndarray, shape (Y, X), optional
        A model of the camera's fixed pattern as it appears in ``a`` and
        ``b`` (intensity units of the frames; registered like them), e.g.
        white noise of the pattern's variance (see :func:`actin_flow`):
        filtered and deformed like the frames, its correlation is
        subtracted from theirs (OpenPIV method only).

    Returns
    -------
    PIVField
        ``u, v`` in px per frame interval along image +x and +y (down).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2:
        raise InputError(f"PIV needs two 2-D frames of one shape, got {a.shape} and {b.shape}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != a.shape:
            raise InputError(f"the PIV mask has shape {mask.shape}, the frames {a.shape}")
        if not mask.any():
            raise AnalysisError("the PIV mask is empty: no cell to measure the flow in")
    if static is not None:
        static = tuple(np.asarray(z, dtype=float) for z in static)
        if len(static) != 2 or any(z.shape != a.shape for z in static):
            raise InputError(f"the PIV's static pattern needs two frames of shape {a.shape}")
    windows = _pair_windows(a.shape, mask, settings, max_displacement_px)
    a, b, mask_c, taper, (y0, x0), static = _prepared_pair(a, b, mask, max(windows), settings, static)
    weight = mask_c if taper is None else taper
    cov = None
    if settings.method == "openpiv":
        x, y, u, v, valid, inside, cov = _openpiv_pair(a, b, windows, settings, mask_c, weight, static, taper)
    else:
        if taper is not None:  # no window deformation here: the taper goes on the frames
            a, b = a * taper, b * taper
        step = max(1, int(round(windows[-1] * (1 - settings.overlap))))
        x, y, u, v, valid, windows = _opencv_pair(a, b, settings, settings.method, step)
        if mask_c is not None:
            inside = mask_c[np.round(y).astype(int), np.round(x).astype(int)]
        else:
            inside = np.ones(x.shape, bool)
    return PIVField(
        x=x + x0,
        y=y + y0,
        u=u,
        v=v,
        valid=valid,
        inside=inside,
        windows=tuple(windows),
        method=settings.method,
        support_cov=cov,
    )


def actin_flow(
    stack: np.ndarray,
    masks: list,
    *,
    frame_interval_s: float,
    pixel_size_um: float,
    settings: PIVSettings = PIVSettings(),
    static: np.ndarray | None = None,
) -> pd.DataFrame:
    """Actin flow vectors inside the cell for consecutive frame pairs.

    Every pair (k, k+n) (n = ``settings.frame_separation``, 1 by default),
    or every ``settings.pair_step``-th one (fewer pairs
    to average v1 over, for speed).

    Parameters
    ----------
    stack : ndarray, shape (T, Y, X)
        Registered actin frames.
    masks : list of CellMask or of bool arrays (Y, X), length T
        The cell in every frame.
    frame_interval_s : float
        Time between frames (s).
    pixel_size_um : float
        Pixel size (um).
    settings : PIVSettings
    static : ndarray, shape (T, Y, X), optional
        The camera's static per-pixel pattern as it appears in each
        registered frame: one image of white noise with the pattern's
        variance (ADU^2, :func:`pipeline.stages.preprocess.fixed_pattern_variance`)
        shifted by each frame's registration. A pattern fixed to the camera
        moves with the opposite of the drift in registered frames, and its
        correlation peak pulls the texture's towards that near-zero
        displacement (v1 5-10 % low on dim texture with a 3 ADU pattern,
        docs/actin.md); its expected correlation is subtracted in every
        window (:func:`piv_pair`).

    Returns
    -------
    pandas.DataFrame
        Columns ``frame`` (k for the pair k, k+n), ``x_px``, ``y_px`` (vector
        position), ``vx_um_per_s``, ``vy_um_per_s`` (image axes, y down),
        ``valid`` (passed validation), ``window_px`` (final window), ``support_sxx_px2``,
        ``support_sxy_px2``, ``support_syy_px2`` (second moments of the window's weight, see
        :class:`PIVField`; OpenPIV with a mask only); only vectors inside the mask of frame k
        (``mask_mode="first"``) or of frames k and k+1 (``"intersection"``).
    """
    stack = np.asarray(stack)
    if stack.ndim != 3 or len(stack) < 2:
        raise InputError(f"actin flow needs a (T >= 2, Y, X) stack, got shape {stack.shape}")
    if len(masks) != len(stack):
        raise InputError(f"{len(masks)} masks for {len(stack)} actin frames")
    if static is not None and np.shape(static) != stack.shape:
        raise InputError(f"the static pattern has shape {np.shape(static)}, the actin stack {stack.shape}")
    arrays = [np.asarray(getattr(m, "mask", m), dtype=bool) for m in masks]
    max_disp_px = settings.max_displacement_um / pixel_size_um
    gap = settings.frame_separation
    if len(stack) <= gap:
        raise InputError(f"actin flow with frame_separation {gap} needs more than {gap} frames, got {len(stack)}")
    to_um_per_s = pixel_size_um / (gap * frame_interval_s)
    tables = []
    for k in range(0, len(stack) - gap, settings.pair_step):
        m = arrays[k] & arrays[k + gap] if settings.mask_mode == "intersection" else arrays[k]
        if not m.any():
            raise AnalysisError(f"actin frames {k} and {k + 1}: the cell masks do not overlap")
        pattern = None if static is None else (static[k], static[k + gap])
        field = piv_pair(
            stack[k], stack[k + gap], settings=settings, mask=m, max_displacement_px=gap * max_disp_px, static=pattern
        )
        sel = field.inside
        tables.append(
            pd.DataFrame(
                {
                    "frame": k,
                    "x_px": field.x[sel],
                    "y_px": field.y[sel],
                    "vx_um_per_s": field.u[sel] * to_um_per_s,
                    "vy_um_per_s": field.v[sel] * to_um_per_s,
                    "valid": field.valid[sel],
                    "window_px": field.windows[-1],  # final window: the model flow is averaged over it
                    # the extent of the texture each vector averages (px^2): a crawling cell's
                    # model flow is averaged over the same support (pipeline.model.motile)
                    **(
                        {}
                        if field.support_cov is None
                        else {
                            f"support_{k}_px2": field.support_cov[..., i][sel]
                            for i, k in enumerate(("sxx", "sxy", "syy"))
                        }
                    ),
                }
            )
        )
        log.info(
            "actin frames %d-%d: %d vectors in the cell (%d replaced), windows %s",
            k,
            k + 1,
            sel.sum(),
            (~field.valid[sel]).sum(),
            field.windows,
        )
    return pd.concat(tables, ignore_index=True)
