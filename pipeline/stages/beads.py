"""Bead localisation and bead displacements from the trypsin rest image.

The substrate displacement under the cell is measured, as in the paper
(appendix B, "Tracking Beads"), from the beads embedded in the gel: every bead
is located in the rest image (taken after trypsin detached the cell) and in
every frame of the sequence, and linked with the rest image as frame 0 so that
every bead has a displacement from rest in every frame.

Localisation is trackpy's Crocker-Grier ``locate`` (one call per frame: trackpy
0.7's ``batch(..., meta=...)`` crashes with pandas >= 2), with the feature
diameter taken from the measured PSF and ``minmass`` from the measured noise.
An optional least-squares fit of pixel-integrated Gaussians (``refine=
"gaussian"``) then brings the positions to the Cramer-Rao bound and removes the
pull of close neighbours, which matters in the crowded fields of real gels.

Linking is guided: a multi-pass correlation of the rest and frame images
(coarse-to-fine windows, then window-deformation passes that follow
gradients of ~1 px/px) predicts the displacement field, every rest bead is
matched to the mutual nearest bead around its predicted position, and the
prediction is then corrected by a robust local quadratic fit of the matched
beads' departures from the correlation field and the match repeated
(iterative warping). Positions are corrected for drift (the images are never
resampled; only the correlation resamples the frame internally).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy import ndimage, special
from scipy.spatial import cKDTree

from ..config import BeadSettings
from ..errors import AnalysisError, check_ndim
from ..numerics import mutual_nearest, normalised_median_residuals, robust_sd

if TYPE_CHECKING:  # pragma: no cover
    from .registration import Drift

logger = logging.getLogger(__name__)

__all__ = [
    "render_spots",
    "estimate_noise",
    "estimate_psf_sigma",
    "default_diameter",
    "with_psf_of",
    "noise_minmass",
    "fit_gaussians",
    "locate_beads",
    "LocatedBeads",
    "locate_sequence",
    "localization_crlb",
    "drop_wide_beads",
    "predict_displacement_field",
    "link_to_rest",
    "bead_displacements",
]

_SQRT2 = np.sqrt(2.0)


# --------------------------------------------------------------------------
# Image model: pixel-integrated Gaussian spots
# --------------------------------------------------------------------------
def _edges_1d(coords: np.ndarray, centre: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Fraction of a 1-D Gaussian falling in the pixels ``coords`` (px centres).

    ``coords`` (..., M) broadcast against ``centre``/``sigma`` (..., 1).
    """
    s = _SQRT2 * sigma
    return 0.5 * (special.erf((coords + 0.5 - centre) / s) - special.erf((coords - 0.5 - centre) / s))


def render_spots(
    shape: tuple[int, int],
    xy: np.ndarray,
    amplitude: np.ndarray | float,
    sigma: float,
    background: float = 0.0,
    radius: int | None = None,
) -> np.ndarray:
    """Expected image of Gaussian spots integrated over the pixels.

    Parameters
    ----------
    shape : (int, int)
        Image shape (rows, cols).
    xy : (N, 2) array
        Spot centres (x, y) in px; pixel centres are at integer coordinates.
    amplitude : float or (N,) array
        Integrated intensity of each spot (image units, e.g. photons).
    sigma : float
        PSF standard deviation (px).
    background : float
        Uniform background added to every pixel (image units).
    radius : int, optional
        Half-width of the rendered patch (px); default ``ceil(5 sigma)``
        (misses < 1e-6 of the flux).

    Returns
    -------
    (rows, cols) float array
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (len(xy),))
    out = np.full(shape, float(background))
    if len(xy) == 0:
        return out
    r = int(np.ceil(5 * sigma)) if radius is None else int(radius)
    off = np.arange(-r, r + 1)
    cx = np.rint(xy[:, 0]).astype(int)
    cy = np.rint(xy[:, 1]).astype(int)
    cols = cx[:, None] + off[None, :]
    rows = cy[:, None] + off[None, :]
    ex = _edges_1d(cols.astype(float), xy[:, :1], np.asarray(sigma))
    ey = _edges_1d(rows.astype(float), xy[:, 1:], np.asarray(sigma))
    patch = amp[:, None, None] * ey[:, :, None] * ex[:, None, :]
    rr = np.broadcast_to(rows[:, :, None], patch.shape)
    cc = np.broadcast_to(cols[:, None, :], patch.shape)
    keep = (rr >= 0) & (rr < shape[0]) & (cc >= 0) & (cc < shape[1])
    np.add.at(out, (rr[keep], cc[keep]), patch[keep])
    return out


def localization_crlb(amplitude: float, sigma: float, background: float, read_noise: float = 0.0) -> float:
    """Cramer-Rao bound on the x (or y) position of an isolated Gaussian spot.

    Fisher information of the pixel-integrated Gaussian under Poisson noise
    plus Gaussian read noise, in the usual approximation that the variance of
    a pixel is its expectation plus the read-noise variance.

    Parameters
    ----------
    amplitude : float
        Integrated spot intensity (photons).
    sigma : float
        PSF standard deviation (px).
    background : float
        Background per pixel (photons).
    read_noise : float
        Read-noise SD (photons, i.e. ADU / gain).

    Returns
    -------
    float
        Standard deviation bound (px), averaged over sub-pixel positions.
    """
    r = int(np.ceil(6 * sigma))
    pix = np.arange(-r, r + 1, dtype=float)
    sds = []
    # The bound depends slightly on the sub-pixel phase: average the variance.
    for x0 in np.linspace(-0.5, 0.5, 9)[:-1]:
        s = _SQRT2 * sigma
        ex = 0.5 * (special.erf((pix + 0.5 - x0) / s) - special.erf((pix - 0.5 - x0) / s))
        dex = (
            np.exp(-((pix - 0.5 - x0) ** 2) / (2 * sigma**2)) - np.exp(-((pix + 0.5 - x0) ** 2) / (2 * sigma**2))
        ) / (np.sqrt(2 * np.pi) * sigma)
        ey = 0.5 * (special.erf((pix + 0.5) / s) - special.erf((pix - 0.5) / s))
        mu = background + amplitude * ey[:, None] * ex[None, :]
        dmu = amplitude * ey[:, None] * dex[None, :]
        info = np.sum(dmu**2 / (mu + read_noise**2))
        sds.append(1.0 / info)
    return float(np.sqrt(np.mean(sds)))


# --------------------------------------------------------------------------
# Measured image properties
# --------------------------------------------------------------------------
def estimate_noise(image: np.ndarray) -> float:
    """Robust SD of the pixel noise of an image (image units).

    The mixed second difference ``(I[i,j] - I[i,j+1] - I[i+1,j] + I[i+1,j+1]) / 2``
    has the variance of white pixel noise and almost none of the smooth
    content; its MAD ignores the bead peaks.
    """
    im = np.asarray(image, dtype=float)
    d = (im[:-1, :-1] - im[:-1, 1:] - im[1:, :-1] + im[1:, 1:]) / 2.0
    return float(robust_sd(d))


def estimate_psf_sigma(image: np.ndarray, max_lag: int = 8) -> float:
    """PSF standard deviation (px) from the autocorrelation of a bead image.

    For beads at random positions the autocorrelation of the image is, away
    from lag 0 (where the white pixel noise sits), the autocorrelation of the
    pixel-integrated PSF: a Gaussian of variance ``2 (sigma^2 + 1/12)``. It is
    fitted along rows and columns at lags 1..``max_lag`` with a constant for
    the smooth background. Unlike fits to "isolated" spots, this is not biased
    by blended neighbours in crowded fields, nor by noise.

    Raises
    ------
    AnalysisError
        If the image has no spot-like structure (empty bead channel).
    """
    from scipy.optimize import curve_fit

    im = np.asarray(image, dtype=float)
    im = im - im.mean()
    H, W = im.shape
    F = np.fft.rfft2(im, s=(2 * H, 2 * W))  # zero-padded: linear correlation
    ac = np.fft.irfft2(np.abs(F) ** 2, s=(2 * H, 2 * W))
    lags = np.arange(0, max_lag + 1)
    # Normalise by the number of overlapping pixels at each lag.
    along_x = ac[0, lags] / (H * (W - lags))
    along_y = ac[lags, 0] / ((H - lags) * W)
    prof = 0.5 * (along_x + along_y)
    noise = estimate_noise(im)
    lag = lags[1:].astype(float)
    y = prof[1:]
    if not np.isfinite(y).all() or y[0] - y[-1] < 0.05 * noise**2:
        raise AnalysisError(
            "bead image: no bead found (no spot-like structure to measure the PSF; is the bead channel empty?)"
        )
    model = lambda l, a, v, c: a * np.exp(-(l**2) / (2 * v)) + c  # noqa: E731
    try:
        (a, v, c), _ = curve_fit(
            model, lag, y, p0=(y[0] - y[-1], 4.0, y[-1]), bounds=([0, 0.2, -np.inf], [np.inf, 50, np.inf])
        )
    except (RuntimeError, ValueError):
        raise AnalysisError("bead image: the PSF could not be measured; give BeadSettings.psf_sigma_px") from None
    sigma2 = v / 2.0 - 1.0 / 12.0
    if not sigma2 > 0.05:
        raise AnalysisError(
            f"bead image: measured PSF too narrow (autocorrelation variance {v:.2f} px^2); give BeadSettings.psf_sigma_px"
        )
    return float(np.sqrt(sigma2))


def default_diameter(psf_sigma_px: float) -> int:
    """trackpy feature diameter (odd, px) for a PSF of SD ``psf_sigma_px``.

    About 6 sigma (the centroid then captures the spot's tails, within 1.05-1.2x
    of the Cramer-Rao bound on isolated beads; smaller diameters are worse).
    """
    d = int(np.rint(6.0 * psf_sigma_px))
    return max(5, d + 1 - d % 2)


def with_psf_of(settings: BeadSettings, located: pd.DataFrame, default: float | None = None) -> BeadSettings:
    """Bead settings with the PSF SD that ``located`` was found with, so every frame uses the same.

    :func:`locate_beads` records the PSF SD it used (given in the settings, or
    measured on the image) in ``located.attrs["psf_sigma_px"]``.

    Parameters
    ----------
    settings : BeadSettings
    located : DataFrame
        Beads located in the reference image (:func:`locate_beads`).
    default : float, optional
        PSF SD (px) when neither ``located`` nor ``settings`` gives one
        (otherwise the settings are returned as they are).

    Returns
    -------
    BeadSettings

    Examples
    --------
    >>> found = pd.DataFrame({"x": [3.0], "y": [4.0]})
    >>> found.attrs["psf_sigma_px"] = 1.8
    >>> with_psf_of(BeadSettings(), found).psf_sigma_px
    1.8
    """
    sigma = located.attrs.get("psf_sigma_px", settings.psf_sigma_px)
    if sigma is None:
        sigma = default
    if sigma is None or sigma == settings.psf_sigma_px:
        return settings
    return dataclasses.replace(settings, psf_sigma_px=float(sigma))


def noise_minmass(noise_sd: float, diameter: int, factor: float = 0.2) -> float:
    """trackpy ``minmass`` that rejects pure-noise features.

    On white noise of SD ``noise_sd`` the largest trackpy mass in a 512^2
    frame is 0.15-0.18 ``noise_sd * diameter**2`` (measured for diameters
    5-13); ``factor`` 0.2 stays above it, while a bead's mass does not grow
    with the diameter (false positives left are removed by the linking).
    """
    return float(factor * noise_sd * diameter**2)


# --------------------------------------------------------------------------
# Gaussian least-squares refinement (batched Gauss-Newton)
# --------------------------------------------------------------------------
def fit_gaussians(
    image: np.ndarray,
    xy: np.ndarray,
    sigma: float,
    *,
    fit_sigma: bool = False,
    radius: int | None = None,
    n_iter: int = 8,
    deblend: bool = True,
) -> pd.DataFrame:
    """Least-squares fit of pixel-integrated Gaussians at given start positions.

    Every spot has its own position, amplitude and background (and width if
    ``fit_sigma``), fitted on a (2 radius + 1)^2 patch by damped Gauss-Newton,
    all spots at once. With ``deblend``, the current model of the *other*
    spots is subtracted from each patch before every iteration, so that close
    neighbours do not pull the fit (a Jacobi iteration of the joint fit).

    Parameters
    ----------
    image : (rows, cols) array
    xy : (N, 2) array
        Start positions (x, y) px, within ~1 px of the spots.
    sigma : float
        PSF SD (px): fixed, or the start value if ``fit_sigma``.
    radius : int, optional
        Patch half-width (px); default ``ceil(2.5 sigma)``.

    Returns
    -------
    DataFrame with columns x, y, amplitude, background, sigma, converged.
    Positions that left their patch are NaN with ``converged`` False.
    """
    im = np.asarray(image, dtype=float)
    xy0 = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(xy0)
    r = int(np.ceil(2.5 * sigma)) if radius is None else int(radius)
    if n == 0:
        return pd.DataFrame(columns=["x", "y", "amplitude", "background", "sigma", "converged"])
    pt = _patches(im, xy0, r)
    # Start values: background from the patch border, amplitude from the sum.
    data = pt.data
    border = np.concatenate([data[:, 0, :], data[:, -1, :], data[:, :, 0], data[:, :, -1]], axis=1)
    bg = np.median(border, axis=1)
    amp = np.clip(np.sum((data - bg[:, None, None]) * pt.w, axis=(1, 2)), 1e-6, None)
    px = xy0[:, 0].copy()
    py = xy0[:, 1].copy()
    sg = np.full(n, float(sigma))
    lam = np.full(n, 1e-3)
    for it in range(n_iter):
        ex = _pixel_fractions(pt.col_edges, px, sg)
        ey = _pixel_fractions(pt.row_edges, py, sg)
        spot = amp[:, None, None] * ey[:, :, None] * ex[:, None, :]
        target = data - _other_spots(pt, im.shape, spot) if (deblend and n > 1) else data
        res = (target - bg[:, None, None] - spot) * pt.w
        step = _damped_step(*_normal_equations(pt, px, py, amp, sg, ex, ey, res, fit_sigma), lam)
        # Gauss-Newton steps larger than 1 px are clipped (start is within 1 px).
        step[:, :2] = np.clip(step[:, :2], -1.0, 1.0)
        px, py = px + step[:, 0], py + step[:, 1]
        amp = np.clip(amp + step[:, 2], 1e-6, None)
        bg = bg + step[:, 3]
        if fit_sigma:
            sg = np.clip(sg + np.clip(step[:, 4], -0.5, 0.5), 0.3, 10.0)
        if np.max(np.abs(step[:, :2])) < 1e-4:
            break
    converged = (np.abs(px - pt.cx) <= r - 1) & (np.abs(py - pt.cy) <= r - 1) & np.isfinite(px) & np.isfinite(py)
    px = np.where(converged, px, np.nan)
    py = np.where(converged, py, np.nan)
    return pd.DataFrame({"x": px, "y": py, "amplitude": amp, "background": bg, "sigma": sg, "converged": converged})


@dataclass(frozen=True)
class _Patches:
    """The (2r + 1)^2 pixel patches of N spots: centres, data, weights, pixel edges and indices."""

    cx: np.ndarray  # (N,) int: patch centre column
    cy: np.ndarray  # (N,) int: patch centre row
    data: np.ndarray  # (N, W, W)
    inside: np.ndarray  # (N, W, W) bool: pixel inside the image
    w: np.ndarray  # inside as float
    w_rows: np.ndarray  # (N, W) float: row inside the image (w is w_rows x w_cols)
    w_cols: np.ndarray
    col_edges: np.ndarray  # (N, W + 1) float: pixel edges, cols - 0.5 and the last + 0.5
    row_edges: np.ndarray
    flat: np.ndarray  # (N, W, W) int: the clipped pixels' index in the raveled image


def _patches(im: np.ndarray, xy0: np.ndarray, r: int) -> _Patches:
    off = np.arange(-r, r + 1)
    cx = np.rint(xy0[:, 0]).astype(int)
    cy = np.rint(xy0[:, 1]).astype(int)
    cols = (cx[:, None] + off).astype(float)  # (N, W)
    rows = (cy[:, None] + off).astype(float)
    ri = np.clip(rows.astype(int), 0, im.shape[0] - 1)
    ci = np.clip(cols.astype(int), 0, im.shape[1] - 1)
    data = im[ri[:, :, None], ci[:, None, :]]  # (N, W, W)
    row_in, col_in = (rows >= 0) & (rows < im.shape[0]), (cols >= 0) & (cols < im.shape[1])
    inside = row_in[:, :, None] & col_in[:, None, :]
    # (c + 0.5 and (c + 1) - 0.5 are the same float: one erf per edge gives the pixel fractions exactly)
    col_edges = np.concatenate([cols - 0.5, cols[:, -1:] + 0.5], axis=1)
    row_edges = np.concatenate([rows - 0.5, rows[:, -1:] + 0.5], axis=1)
    flat = ri[:, :, None] * im.shape[1] + ci[:, None, :]
    return _Patches(
        cx=cx,
        cy=cy,
        data=data,
        inside=inside,
        w=inside.astype(float),
        w_rows=row_in * 1.0,
        w_cols=col_in * 1.0,
        col_edges=col_edges,
        row_edges=row_edges,
        flat=flat,
    )


def _pixel_fractions(edges: np.ndarray, centre: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """:func:`_edges_1d` of the patch pixels from their edges (N, W + 1): the same values, half the erfs."""
    e = special.erf((edges - centre[:, None]) / (_SQRT2 * sigma[:, None]))
    return 0.5 * (e[:, 1:] - e[:, :-1])


def _other_spots(pt: _Patches, shape, spot) -> np.ndarray:
    """In each patch, the model of every *other* spot (rendered into the frame, then read back);
    ``spot`` (N, W, W) is every spot's model on its own patch."""
    # bincount adds in the same order as np.add.at (the same sums), several times faster
    full = np.bincount(pt.flat[pt.inside], weights=spot[pt.inside], minlength=shape[0] * shape[1])
    return full[pt.flat] - spot


def _normal_equations(pt: _Patches, px, py, amp, sg, ex, ey, res, fit_sigma: bool) -> tuple[np.ndarray, np.ndarray]:
    """``J^T J`` (N, npar, npar) and ``J^T res`` (N, npar) of every spot's patch model, by x0, y0,
    amplitude, background (and sigma), from the model's separable factors.

    Every column of ``J`` is a sum of outer products (row factor x column factor: ey x dex for x0, ...)
    and the pixel weights are too (rows inside x columns inside), so every entry of ``J^T J`` is a
    product of a row sum and a column sum and ``J^T res`` needs (N, 4, W) x (N, W, W) products only:
    the (N, W^2, npar) Jacobian is never formed.
    """
    s = sg[:, None]
    g = lambda c, p: np.exp(-((c - p[:, None]) ** 2) / (2 * s**2)) / (np.sqrt(2 * np.pi) * s)  # noqa: E731
    gx, gy = g(pt.col_edges, px), g(pt.row_edges, py)  # at the pixel edges (as cols -+ 0.5)
    rows = [ey, gy[:, :-1] - gy[:, 1:], np.ones_like(ey)]  # ey, d ey / d y0, 1
    cols = [ex, gx[:, :-1] - gx[:, 1:], np.ones_like(ex)]  # ex, d ex / d x0, 1
    one = np.ones_like(amp)
    # per parameter: (scale, row factor, column factor) terms
    terms = [[(amp, 0, 1)], [(amp, 1, 0)], [(one, 0, 0)], [(one, 2, 2)]]
    if fit_sigma:
        # d/ds of the pixel integral: -(u g(u)) evaluated at both pixel edges.
        h = lambda e, p: (e - p[:, None]) * np.exp(-((e - p[:, None]) ** 2) / (2 * s**2))  # noqa: E731
        hx, hy = h(pt.col_edges, px), h(pt.row_edges, py)
        rows.append((hy[:, :-1] - hy[:, 1:]) / (np.sqrt(2 * np.pi) * s**2))
        cols.append((hx[:, :-1] - hx[:, 1:]) / (np.sqrt(2 * np.pi) * s**2))
        terms.append([(amp, 3, 0), (amp, 0, 3)])
    R, C = np.stack(rows, axis=1), np.stack(cols, axis=1)  # (N, m, W)
    gram_r = (R * pt.w_rows[:, None, :]) @ np.swapaxes(R, 1, 2)  # (N, m, m): sums over the rows inside
    gram_c = (C * pt.w_cols[:, None, :]) @ np.swapaxes(C, 1, 2)
    proj = (R @ res) @ np.swapaxes(C, 1, 2)  # (N, m, m): row factor . res . column factor
    npar = len(terms)
    A = np.zeros((len(amp), npar, npar))
    b = np.zeros((len(amp), npar))
    for i, ti in enumerate(terms):
        for si, ri, ci in ti:
            b[:, i] += si * proj[:, ri, ci]
            for j, tj in enumerate(terms):
                for sj, rj, cj in tj:
                    A[:, i, j] += si * sj * gram_r[:, ri, rj] * gram_c[:, ci, cj]
    return A, b


def _damped_step(A: np.ndarray, b: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Levenberg-Marquardt step of every spot, ``(J^T J + lam diag) step = J^T res`` (``A = J^T J``,
    ``b = J^T res``)."""
    n, npar = b.shape
    A = A + lam[:, None, None] * np.eye(npar) * np.diagonal(A, axis1=1, axis2=2)[:, :, None]
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        step = np.zeros_like(b)
        for i in range(n):
            step[i] = np.linalg.lstsq(A[i], b[i], rcond=None)[0]
        return step


# --------------------------------------------------------------------------
# Localisation
# --------------------------------------------------------------------------
def locate_beads(
    image: np.ndarray,
    *,
    settings: BeadSettings = BeadSettings(),
    diameter: int | None = None,
    psf_sigma_px: float | None = None,
) -> pd.DataFrame:
    """Locate the beads of one bead-channel image.

    Parameters
    ----------
    image : (rows, cols) array
        Raw camera frame (any offset; trackpy's band-pass removes it).
    settings : BeadSettings
        ``diameter_px``, ``minmass``, ``max_iterations``, ``refine``,
        ``separation_px``, ``psf_sigma_px`` are used.
    diameter : int, optional
        Overrides ``settings.diameter_px``; default from the PSF (about 6 sigma).
    psf_sigma_px : float, optional
        PSF SD (px); default ``settings.psf_sigma_px`` or measured on the image.

    Returns
    -------
    DataFrame
        One row per bead: ``x, y`` (px), ``mass``, ``signal`` (trackpy) and,
        with ``refine="gaussian"``, ``amplitude, background`` of the fit.
        ``attrs`` records ``diameter``, ``minmass``, ``noise``, ``psf_sigma_px``.

    Raises
    ------
    AnalysisError
        If no bead is found.
    """
    im = check_ndim(image, 2, "a bead image", dtype=float)
    noise = estimate_noise(im)
    sigma = psf_sigma_px if psf_sigma_px is not None else settings.psf_sigma_px
    if sigma is None:
        sigma = estimate_psf_sigma(im)
    d = diameter if diameter is not None else settings.diameter_px
    if d is None:
        d = default_diameter(sigma)
    d = int(d) + 1 - int(d) % 2  # trackpy needs an odd diameter
    minmass = settings.minmass if settings.minmass is not None else noise_minmass(noise, d)
    separation = settings.separation_px
    if separation is None and settings.refine == "gaussian":
        # The Gaussian fit deblends neighbours, so let trackpy report maxima
        # closer than its diameter (it would otherwise merge them).
        separation = max(1.5, 2.0 * sigma)
    f = _trackpy_locate(im, d, minmass, separation, settings.max_iterations)
    if len(f) == 0:
        raise AnalysisError(
            f"bead image: no bead found (noise SD {noise:.3g}, minmass {minmass:.3g}, diameter {d} px); "
            "is the bead channel empty or out of focus?"
        )
    if settings.refine == "gaussian":
        f = _gaussian_refined(
            im,
            f,
            sigma,
            lambda residual: _trackpy_locate(residual, d, minmass, separation, settings.max_iterations),
            settings,
        )
    f.attrs.update(diameter=d, minmass=minmass, noise=noise, psf_sigma_px=float(sigma))
    return f


@dataclass(frozen=True)
class LocatedBeads:
    """The beads of every frame of a bead stack and of its rest image, located once.

    Attributes
    ----------
    frames : tuple of DataFrame
        :func:`locate_beads` of frames 0..T-1 (raw image coordinates).
    rest : DataFrame
        :func:`locate_beads` of the rest image.
    settings : BeadSettings
        The settings they were located with, the PSF measured on frame 0
        filled in (``psf_sigma_px``).
    """

    frames: tuple
    rest: pd.DataFrame
    settings: BeadSettings


def locate_sequence(beads: np.ndarray, rest: np.ndarray, settings: BeadSettings = BeadSettings()) -> LocatedBeads:
    """Locate the beads of every frame and of the rest image, with one PSF.

    The PSF (unless ``settings.psf_sigma_px`` is given) is measured on
    frame 0 and used for every image, so that all are located alike. Both
    the registration (far-field beads) and the bead stage (the displacements
    from rest) use the result: the costly localisation is done once.

    Parameters
    ----------
    beads : (T, rows, cols) array
        Bead channel of the sequence.
    rest : (rows, cols) array
        Bead image at rest (after trypsin).
    settings : BeadSettings

    Returns
    -------
    LocatedBeads

    Raises
    ------
    AnalysisError
        No bead in an image (the message names it).
    """

    stack = check_ndim(np.asarray(beads)[None] if np.ndim(beads) == 2 else beads, 3, "the bead stack")
    frames = []
    for t, frame in enumerate(stack):
        try:
            frames.append(locate_beads(frame, settings=settings))
        except AnalysisError as e:
            raise AnalysisError(f"bead frame {t}: {e}") from None
        if t == 0:
            settings = with_psf_of(settings, frames[0])
    try:
        found_rest = locate_beads(rest, settings=settings)
    except AnalysisError as e:
        raise AnalysisError(f"rest bead image (after trypsin): {e}") from None
    return LocatedBeads(tuple(frames), found_rest, settings)


def drop_wide_beads(image: np.ndarray, found: pd.DataFrame, sigma: float, max_ratio: float) -> pd.DataFrame:
    """The beads whose fitted PSF width is at most ``max_ratio`` times the typical one.

    Beads below the gel surface are out of focus (a wider, dimmer spot) and
    displaced less than the surface ones (the half-space field decays with
    depth): they would pull the measured displacement under the cell down.
    Each bead's Gaussian SD is fitted (:func:`fit_gaussians` with
    ``fit_sigma``) and compared with the median over the beads, the in-focus
    width when most beads lie in the surface layer. Pairs closer than ~2 PSF
    SDs, fitted as one wide spot, go too (they are located poorly anyway).

    Returns
    -------
    DataFrame
        ``found`` without the wide beads (``attrs`` kept, ``wide_beads``
        added: how many were dropped).
    """
    if len(found) < 3:
        return found
    fit = fit_gaussians(image, found[["x", "y"]].to_numpy(), sigma, fit_sigma=True, n_iter=10)
    width = fit["sigma"].to_numpy()
    ok = fit["converged"].to_numpy() & np.isfinite(width)
    if ok.sum() < 3:
        return found
    wide = ~ok | (width > max_ratio * np.median(width[ok]))
    kept = found[~wide].reset_index(drop=True)
    kept.attrs.update(found.attrs, wide_beads=int(wide.sum()))
    logger.info(
        "beads: %d of %d rest beads wider than %.2f x the median PSF SD (%.2f px) dropped",
        int(wide.sum()),
        len(found),
        max_ratio,
        float(np.median(width[ok])),
    )
    return kept


def _drop_duplicates(f: pd.DataFrame, tol: float) -> pd.DataFrame:
    xy = f[["x", "y"]].to_numpy()
    pairs = cKDTree(xy).query_pairs(tol, output_type="ndarray")
    if len(pairs) == 0:
        return f
    mass = f["mass"].to_numpy()
    drop = np.where(mass[pairs[:, 0]] < mass[pairs[:, 1]], pairs[:, 0], pairs[:, 1])
    return f.drop(index=f.index[np.unique(drop)]).reset_index(drop=True)


def _trackpy_locate(im: np.ndarray, diameter: int, minmass: float, separation, max_iterations: int) -> pd.DataFrame:
    """trackpy's Crocker-Grier ``locate`` (its info logging silenced): ``x, y, mass``."""
    import trackpy  # imported here: trackpy is slow to import and logs on import

    tp_logger = logging.getLogger("trackpy")
    old = tp_logger.level
    tp_logger.setLevel(logging.WARNING)
    try:
        # threshold=0: trackpy's default clips the band-passed float image at
        # 1/255 in absolute units, which erases every bead of an image scaled
        # to [0, 1]; minmass (from the noise) does the rejecting instead.
        f = trackpy.locate(
            im,
            diameter,
            minmass=minmass,
            separation=separation,
            max_iterations=max_iterations,
            characterize=False,
            engine="auto",
            threshold=0.0,
        )
    finally:
        tp_logger.setLevel(old)
    return f[["x", "y", "mass"]].reset_index(drop=True)


def _gaussian_refined(im: np.ndarray, f: pd.DataFrame, sigma: float, locate, settings: BeadSettings) -> pd.DataFrame:
    """trackpy's beads refined by the Gaussian fit, with the optional detection passes in its residual.

    ``locate(residual)`` finds beads in an image (trackpy, same parameters).
    """
    fit = fit_gaussians(im, f[["x", "y"]].to_numpy(), sigma, n_iter=settings.fit_iterations)
    for _ in range(settings.detection_passes - 1):
        # Beads hidden in a brighter neighbour's spot (closer than ~3
        # sigma: no local maximum of their own) stand out in the residual
        # of the fitted model; they are added and everything refitted.
        xy_fit = np.where(fit[["converged"]].to_numpy(), fit[["x", "y"]].to_numpy(), f[["x", "y"]].to_numpy())
        model = render_spots(im.shape, xy_fit, fit["amplitude"].to_numpy(), sigma, 0.0)
        extra = locate(im - model)
        if len(extra) == 0:
            break
        dist, _ = cKDTree(xy_fit).query(extra[["x", "y"]].to_numpy())
        extra = extra[["x", "y", "mass"]][dist > 1.0]
        if len(extra) == 0:
            break
        n_first = len(f)
        f = pd.concat([f, extra], ignore_index=True)
        fit = fit_gaussians(im, f[["x", "y"]].to_numpy(), sigma, n_iter=settings.fit_iterations)
        # Residual detections fainter than half the typical bead are
        # mostly the misfit of a blend, not a bead: dropped.
        amp = fit["amplitude"].to_numpy()
        faint = (np.arange(len(f)) >= n_first) & (amp < 0.5 * np.median(amp[:n_first]))
        if faint.any():
            f = f[~faint].reset_index(drop=True)
            fit = fit_gaussians(im, f[["x", "y"]].to_numpy(), sigma, n_iter=settings.fit_iterations)
    ok = fit["converged"].to_numpy()
    f.loc[ok, "x"] = fit.loc[ok, "x"].to_numpy()
    f.loc[ok, "y"] = fit.loc[ok, "y"].to_numpy()
    f["amplitude"] = fit["amplitude"].to_numpy()
    f["background"] = fit["background"].to_numpy()
    # Fits that ran away keep trackpy's centroid; fits that merged onto a
    # neighbour are dropped (the duplicate keeps the brighter one).
    return _drop_duplicates(f, 0.5)


# --------------------------------------------------------------------------
# Linking against the rest image
# --------------------------------------------------------------------------
#: Largest number of window pixels correlated at once (about 16 MB per float64 array): the
#: windows of a pass overlap 16-fold, so all at once would hold 16 copies of the frame per array.
_WINDOW_BATCH_PIXELS = 1 << 21


def _window_displacements(a, b, centres, offsets, window, lim):
    """Displacement (dx, dy) of the content of ``b`` relative to ``a`` in
    windows centred at ``centres`` (n, 2) int (x, y) of ``a``, the window of
    ``b`` being taken at ``centres + offsets``: zero-mean, Hann-tapered
    cross-correlation by FFT, integer peak within ``lim`` px of the offset,
    parabolic sub-pixel fit. Returns (n, 2) floats (offset included).

    The windows are correlated in batches of at most ``_WINDOW_BATCH_PIXELS``
    pixels (each window on its own: the same numbers as all at once), so the
    memory does not grow with the number of windows."""
    h = window // 2
    pad = h + int(np.max(np.abs(offsets))) + 1 if len(offsets) else h + 1
    ap = np.pad(a, pad, mode="constant", constant_values=float(np.median(a)))
    bp = np.pad(b, pad, mode="constant", constant_values=float(np.median(b)))
    batch = max(1, _WINDOW_BATCH_PIXELS // (window * window))
    out = np.empty((len(centres), 2))
    for i in range(0, len(centres), batch):
        out[i : i + batch] = _batch_displacements(
            ap, bp, pad, centres[i : i + batch], offsets[i : i + batch], window, lim
        )
    return out


def _batch_displacements(ap, bp, pad, centres, offsets, window, lim):
    """:func:`_window_displacements` of one batch of windows, on the images padded by ``pad``."""
    h = window // 2
    k = np.arange(window) - h
    ya = centres[:, 1, None] + pad + k
    xa = centres[:, 0, None] + pad + k
    yb = ya + offsets[:, 1, None]
    xb = xa + offsets[:, 0, None]
    wa = ap[ya[:, :, None], xa[:, None, :]]
    wb = bp[yb[:, :, None], xb[:, None, :]]
    wa = wa - wa.mean(axis=(1, 2), keepdims=True)
    wb = wb - wb.mean(axis=(1, 2), keepdims=True)
    han = np.outer(np.hanning(window), np.hanning(window))
    cc = np.fft.irfft2(np.conj(np.fft.rfft2(wa * han)) * np.fft.rfft2(wb * han), s=(window, window))
    cc = np.fft.fftshift(cc, axes=(1, 2))  # zero lag at (h, h); peak at b - a
    sub = cc[:, h - lim : h + lim + 1, h - lim : h + lim + 1]
    n = len(sub)
    ky, kx = np.unravel_index(np.argmax(sub.reshape(n, -1), axis=1), sub.shape[1:])
    kyc = np.clip(ky, 1, 2 * lim - 1)
    kxc = np.clip(kx, 1, 2 * lim - 1)
    i = np.arange(n)

    def parab(c_m, c_0, c_p):
        den = c_m - 2 * c_0 + c_p
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(den < 0, 0.5 * (c_m - c_p) / den, 0.0)
        return np.clip(d, -0.5, 0.5)

    dy = ky - lim + parab(sub[i, kyc - 1, kxc], sub[i, kyc, kxc], sub[i, kyc + 1, kxc])
    dx = kx - lim + parab(sub[i, kyc, kxc - 1], sub[i, kyc, kxc], sub[i, kyc, kxc + 1])
    return np.column_stack([dx, dy]) + offsets


def _replace_outlier_vectors(d: np.ndarray, threshold: float = 2.0, eps_px: float = 0.3) -> np.ndarray:
    """Validate a (ny, nx, 2) grid of correlation vectors.

    The normalised median test of Westerweel & Scarano (2005, Exp. Fluids
    39:1096): a vector is spurious when its distance to the median of its 8
    neighbours exceeds ``threshold`` times the median distance of those
    neighbours to the same median plus ``eps_px``; only spurious vectors are
    replaced by that median (a 3x3 median of every vector would flatten the
    peaks: the displacement at a cell tip spans about one window).
    """
    norm, med = normalised_median_residuals(d, eps_px)
    bad = np.any(norm > threshold, axis=2)
    out = d.copy()
    out[bad] = med[bad]
    return out


class _GridField:
    """Bilinear interpolation of a vector field known on a regular grid."""

    def __init__(self, gx, gy, field):  # field (ny, nx, 2)
        self.gx, self.gy, self.field = gx, gy, field

    def __call__(self, xy):
        xy = np.atleast_2d(np.asarray(xy, float))
        fi = np.interp(xy[:, 0], self.gx, np.arange(len(self.gx)))
        fj = np.interp(xy[:, 1], self.gy, np.arange(len(self.gy)))
        return np.column_stack(
            [ndimage.map_coordinates(self.field[..., c], [fj, fi], order=1, mode="nearest") for c in range(2)]
        )


def predict_displacement_field(
    rest: np.ndarray,
    frame: np.ndarray,
    shift_xy: tuple[float, float],
    *,
    window: int = 32,
    max_displacement_px: float = 8.0,
    final_passes: int = 3,
    deform: bool = True,
):
    """Coarse displacement field from rest to frame by multi-pass windowed
    correlation (a small PIV of the bead channel).

    ``shift_xy`` is the drift of the frame relative to the rest image
    (frame(p + shift) = rest(p)). The first pass uses windows large enough to
    see ``max_displacement_px`` on top of the drift (peak within a quarter
    window of the drift), the next passes halve the window down to
    ``window`` px, each searching +-window/4 around the previous pass's field
    (window offset). Then ``final_passes`` passes at ``window`` px: with
    ``deform`` (default) the frame is resampled along the current field
    (window deformation, grid step window/4) and the correlation measures the
    residual; otherwise the windows are only offset again. Every grid is
    validated by the normalised median test, which replaces only spurious
    vectors (the former 3x3 median of every vector flattened the peaks at
    the cell tips).
    On a 5 kPa ``pipeline.synth`` scene (10 px at the tips, gradients up to
    1 px/px) the error at the located beads under the cell is median 0.14,
    99th percentile 1.0, max 2.0 px with the defaults; median 3.2, max 6.5 px
    with 32 px median-filtered windows (the former default). The result
    predicts where each rest bead went, to guide linking.

    Returns
    -------
    callable
        ``f(xy_rest) -> (N, 2)``: position in the frame minus position in the
        rest image (px, drift included) at rest-image positions.
    """
    a = np.asarray(rest, dtype=float)
    b = np.asarray(frame, dtype=float)
    H, W = a.shape
    sizes = _pass_windows(int(window), max_displacement_px, min(H, W), int(final_passes))
    n_offset_passes = len(sizes) - (int(final_passes) if deform else 0)
    base = np.rint(np.asarray(shift_xy, float)).astype(int)
    field = None
    last_residual = None
    for k, w in enumerate(sizes):
        warp = k >= n_offset_passes and field is not None
        # Deformed windows are sampled more densely (the field they follow
        # changes over a window: track edges, tips).
        step = max(2, w // 4) if warp else w // 2
        gx = np.arange(step // 2, W, step)
        gy = np.arange(step // 2, H, step)
        cx, cy = np.meshgrid(gx, gy)
        centres = np.column_stack([cx.ravel(), cy.ravel()])
        if warp:
            d, last_residual = _deformed_pass(a, b, field, centres, (len(gy), len(gx)), w, step, last_residual)
        else:
            if field is None:
                offsets = np.tile(base, (len(centres), 1))
                lim = w // 4 + int(np.ceil(abs(np.asarray(shift_xy) - base).max()))
            else:
                offsets = np.rint(field(centres)).astype(int)
                lim = max(3, w // 4)
            lim = int(min(lim, w // 2 - 2))
            d = _window_displacements(a, b, centres, offsets, w, lim).reshape(len(gy), len(gx), 2)
        d = _replace_outlier_vectors(d)
        field = _GridField(gx.astype(float), gy.astype(float), d)
    return field


def _pass_windows(window: int, max_displacement_px: float, smallest_side: int, final_passes: int) -> list[int]:
    """Window sizes of the passes (px): from one that sees the largest displacement down to ``window``."""
    size = window
    while size // 4 < max_displacement_px + 1 and size < smallest_side:
        size *= 2
    sizes = [size]
    while sizes[-1] > window:
        sizes.append(max(window, sizes[-1] // 2))
    # Repeat the finest window: each pass re-centres its search on the
    # previous field, so that a peak flattened by the coarser windows (cell
    # tips, a few windows wide) is reached in steps of a quarter window.
    return sizes + [sizes[-1]] * final_passes


def _deformed(b: np.ndarray, field, rows: int = 256) -> np.ndarray:
    """``b`` resampled at p + field(p) (bilinear), in blocks of ``rows`` rows: the same values as
    all pixels at once, without a dozen frame-sized coordinate arrays."""
    H, W = b.shape
    out = np.empty((H, W))
    cval = float(np.median(b))
    xx = np.arange(W, dtype=float)
    for r0 in range(0, H, rows):
        yy, xb = np.meshgrid(np.arange(r0, min(r0 + rows, H), dtype=float), xx, indexing="ij")
        u = field(np.column_stack([xb.ravel(), yy.ravel()]))
        out[r0 : r0 + len(yy)] = ndimage.map_coordinates(
            b, [yy.ravel() + u[:, 1], xb.ravel() + u[:, 0]], order=1, mode="constant", cval=cval
        ).reshape(yy.shape)
    return out


def _deformed_pass(a, b, field, centres, grid_shape, w: int, step: int, last_residual):
    """One window-deformation pass: the field on the grid and the residual it measured.

    Window deformation (Scarano 2002, Meas. Sci. Technol. 13:R1): the frame
    is resampled at p + field(p), so that it matches the rest image where
    the field is right, and the correlation measures the residual.
    Offsetting rigid windows instead cannot follow a gradient of ~1 px/px
    (the pattern inside the window is sheared by as much as the window is
    wide).
    """
    bw = _deformed(b, field)
    prior = field(centres)
    # Only where the field departs from uniform (under and around the
    # cell; the far field is a drift the coarse passes have): the
    # cost of these dense passes then scales with the cell's area.
    dev = np.linalg.norm(prior - np.median(prior, axis=0), axis=1).reshape(grid_shape)
    active = ndimage.binary_dilation(dev > 1.0, iterations=max(1, w // step)).ravel()
    if last_residual is not None and len(last_residual) == len(active):
        # Later passes only where the previous one still moved the
        # field (converged elsewhere).
        moved = (np.linalg.norm(last_residual, axis=1) > 0.25).reshape(grid_shape)
        active &= ndimage.binary_dilation(moved, iterations=max(1, w // step)).ravel()
    r = np.zeros_like(prior)
    if active.any():
        r[active] = _window_displacements(
            a, bw, centres[active], np.zeros_like(centres[active]), w, int(min(max(2, w // 4), w // 2 - 2))
        )
    return (prior + r).reshape(*grid_shape, 2), r


def _local_field(xy: np.ndarray, values: np.ndarray, query: np.ndarray, k: int = 10, order: int = 1) -> np.ndarray:
    """Robust local polynomial estimate of a vector field at ``query`` points.

    For each query point, the ``k`` nearest points of ``xy`` (the query point
    itself excluded when it is one of them) are taken; those further than
    3 robust SDs (floored at 0.3 px) from their median are dropped and a
    plane (``order`` 1) or a quadratic (``order`` 2) in ``p - q`` is fitted to
    the rest by least squares. Not a median: the displacement under a cell
    varies by pixels over the bead spacing near the tips, and a median there is
    biased; on soft gels (strain ~1 at the tips, a kink across the track
    edges) even a plane misses correct displacements by up to ~2 px, a
    quadratic on 12-16 neighbours by ~1 px. With too few neighbours left for
    the polynomial (or an ill-conditioned fit), the next lower order is used,
    down to the median.
    """
    xy = np.asarray(xy, float)
    query = np.asarray(query, float)
    nq, nv = len(query), values.shape[1]
    out = np.full((nq, nv), np.nan)
    if len(xy) == 0 or nq == 0:
        return out
    kk = min(len(xy), k + 1)
    d, idx = cKDTree(xy).query(query, k=kk)
    d = d.reshape(nq, kk)
    idx = idx.reshape(nq, kk)
    # Drop the self-match (distance 0), else the farthest of the k + 1.
    self_hit = d < 1e-9
    drop = np.where(self_hit.any(axis=1), np.argmax(self_hit, axis=1), kk - 1)
    keep_cols = np.ones((nq, kk), bool)
    if kk > k or self_hit.any():
        keep_cols[np.arange(nq), drop] = False
    idx = idx[keep_cols].reshape(nq, -1)
    v = values[idx]  # (nq, k, nv)
    med = np.median(v, axis=1, keepdims=True)
    dev = np.linalg.norm(v - med, axis=2)
    scale = np.maximum(np.median(dev, axis=1, keepdims=True) / 1.1774, 0.1)
    use = dev <= np.maximum(3 * scale, 0.3)
    n_use = use.sum(axis=1)
    rel = xy[idx] - query[:, None, :]
    # Scale the coordinates (conditioning of the quadratic terms).
    L = np.maximum(np.sqrt(np.mean(np.sum(rel**2, axis=2), axis=1)), 1e-6)[:, None, None]
    r = rel / L
    cols = [np.ones(r.shape[:2]), r[..., 0], r[..., 1]]
    if order >= 2:
        cols += [r[..., 0] ** 2, r[..., 0] * r[..., 1], r[..., 1] ** 2]
    out[:] = med[:, 0, :]
    done = np.zeros(nq, bool)
    for npar in [6, 3] if order >= 2 else [3]:
        A = np.stack(cols[:npar], axis=2) * use[..., None]
        b = v * use[..., None]
        AtA = np.swapaxes(A, 1, 2) @ A
        Atb = np.swapaxes(A, 1, 2) @ b
        # Two more points than parameters: a plane through 3 points (or a
        # quadratic through 6) says nothing about their scatter.
        ok = ~done & (n_use >= npar + 2)
        if ok.any():
            # Degenerate neighbourhoods (e.g. collinear beads): the smallest
            # eigenvalue of the (scaled) normal matrix vanishes.
            ev = np.linalg.eigvalsh(AtA[ok])
            ok[ok] = ev[:, 0] > 1e-8 * ev[:, -1]
        if ok.any():
            sol = np.linalg.solve(AtA[ok], Atb[ok])  # (n_ok, npar, nv)
            out[ok] = sol[:, 0, :]
            done |= ok
    return out


def _local_outliers(
    xy: np.ndarray, d: np.ndarray, r: np.ndarray, scale: float, settings: BeadSettings, cap_px: float, n_rounds: int = 2
) -> np.ndarray:
    """Outlier flags of linked displacements, with a threshold that follows
    the local misfit of the field model.

    ``r`` are the residuals (px) of the displacements ``d`` (N, 2) at ``xy``
    from the local fit of their neighbours (leave-one-out). A link is an
    outlier if its residual exceeds ``outlier_sigma`` times the *local*
    robust SD: the larger of the frame's (``scale``) and that of the
    residuals of its ``n_neighbours`` nearest links (their median / 1.1774).
    Where the field is steep or kinked (cell tips, track edges) correct links
    miss the local fit by up to ~1.5 px, ten times more than in the smooth
    far field, where a global threshold (or floor) either rejects the former
    or keeps wrong links in the latter. The threshold is clipped to
    [``outlier_floor_px``, ``cap_px``]: a wrong link jumps to another
    located bead, at least ~2 PSF sigma (trackpy's separation) away, so
    residuals beyond that are rejected wherever they are. In the second round
    the fit is redone from the links kept by the first (a wrong link biases
    the fit of its neighbours and inflates their residuals), and every link,
    the rejected ones included, is judged again.
    """
    n = len(xy)
    keep = np.ones(n, bool)
    res = r
    k = min(settings.n_neighbours, n - 1)
    for rnd in range(n_rounds):
        if rnd > 0:
            if keep.sum() < 5:
                break
            fit = _local_field(xy[keep], d[keep], xy, settings.n_neighbours, order=settings.field_order)
            res = np.linalg.norm(d - fit, axis=1)
        kk = min(k, int(keep.sum()) - 1)
        if kk < 3:
            break
        src = np.nonzero(keep)[0]
        _, nb = cKDTree(xy[src]).query(xy, k=kk + 1)
        nb_res = res[src][nb]  # (n, kk + 1) including the bead itself when kept
        # Drop the bead itself (first neighbour when it is in the set).
        local = np.where(keep, np.median(nb_res[:, 1:], axis=1), np.median(nb_res[:, :-1], axis=1)) / 1.1774
        s_local = np.maximum(scale, local)
        thr = np.clip(
            settings.outlier_sigma * s_local, settings.outlier_floor_px, max(cap_px, settings.outlier_floor_px)
        )
        keep = ~(res > thr)
    return ~keep


def link_to_rest(
    rest_xy: np.ndarray,
    frame_xy: np.ndarray,
    predicted: np.ndarray,
    *,
    search_radius_px: float,
    n_neighbours: int = 12,
    n_iter: int = 6,
    order: int = 2,
    fixed: np.ndarray | None = None,
    base: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Match rest beads to frame beads around predicted positions.

    Every rest bead is matched to the mutual nearest frame bead of
    ``rest_xy + predicted`` within ``search_radius_px``; the prediction is then
    replaced by the robust local fit of the displacements of its
    ``n_neighbours`` nearest matched beads (the bead itself excluded) and the
    match repeated ``n_iter`` times (iterative warping: each pass links more
    beads, whose displacements refine the prediction of their neighbours).
    The first two refits are planes (robust to the sparse, partly wrong first
    links), the next ones of degree ``order`` (2: a local quadratic, which
    follows the curvature at the cell tips and the kink across the track
    edges that a plane misses by up to ~2 px on soft gels). Beads flagged
    ``fixed`` keep their
    prediction (e.g. their displacement in the neighbouring frame). Both point
    sets are in the same (reference) coordinates.

    Returns
    -------
    (N,) int array of frame indices (-1: not linked), (N, 2) final prediction.
    """
    pred = np.asarray(predicted, dtype=float).copy()
    link = np.full(len(rest_xy), -1)
    free = np.ones(len(rest_xy), bool) if fixed is None else ~np.asarray(fixed, bool)
    for it in range(n_iter + 1):
        i, j = mutual_nearest(rest_xy + pred, frame_xy, search_radius_px)
        previous = link.copy()
        link[:] = -1
        link[i] = j
        # Same links as the previous pass with the same model: a fixed point.
        if it == n_iter or len(i) < 5 or not free.any() or (it >= 3 and np.array_equal(link, previous)):
            break
        disp = frame_xy[j] - rest_xy[i]
        if base is not None:
            # Fit the correction to the base field (smooth and small where
            # the base follows the steep parts), not the field itself.
            disp = disp - base[i]
        med = _local_field(rest_xy[i], disp, rest_xy[free], n_neighbours, order=order if it >= 2 else 1)
        if base is not None:
            med = med + base[free]
        good = np.all(np.isfinite(med), axis=1)
        sel = np.nonzero(free)[0][good]
        pred[sel] = med[good]
    return link, pred


def bead_displacements(
    rest: np.ndarray,
    beads: np.ndarray,
    drift: "Drift",
    *,
    pixel_size_um: float,
    settings: BeadSettings = BeadSettings(),
    rest_beads: pd.DataFrame | None = None,
    frame_beads: list[pd.DataFrame] | None = None,
) -> pd.DataFrame:
    """Displacement from rest of every bead in every frame.

    Parameters
    ----------
    rest : (rows, cols) array
        Bead image at rest (after trypsin).
    beads : (T, rows, cols) array
        Bead channel of the sequence.
    drift : Drift
        Drift of the frames and of the rest image relative to frame 0 of
        ``beads`` (:func:`pipeline.registration.estimate_drift`).
    pixel_size_um : float
        Pixel size (um).
    settings : BeadSettings
    rest_beads, frame_beads : DataFrame, list of DataFrame, optional
        Already located beads (:func:`locate_sequence`, the ones the
        registration used): located here, with the PSF of the rest image,
        when not given.

    Returns
    -------
    DataFrame
        Tidy table, one row per bead and frame: ``bead, frame, x_px, y_px,
        x_um, y_um, dx_px, dy_px, dx_um, dy_um, link_px``. ``x, y`` are the
        bead's rest position in frame-0 coordinates, ``dx, dy`` its
        displacement from rest in that frame (drift removed), ``link_px``
        the distance of the displacement from the local fit of its
        neighbours (px).
        ``attrs`` holds the counts of the rejection steps.

    Rejection rules
    ---------------
    1. Link: a rest bead is linked to the frame bead that is its mutual
       nearest neighbour within ``max(3 px, 1.5 PSF sigma)`` of its predicted
       position (first from the windowed correlation of the rest image and
       the frame, :func:`predict_displacement_field`, then
       ``link_iterations`` times from that field corrected by the robust
       local fit, degree ``field_order``, of the departures of its
       ``n_neighbours`` nearest linked beads from it); none: not linked in
       that frame; nor if the displacement exceeds ``max_displacement_um``.
       Frames are linked in a forward then a backward sweep, a bead's
       displacement in the neighbouring frame predicting it where known.
    2. Outlier: a displacement further from that local fit of its neighbours
       (itself excluded) than ``outlier_sigma`` robust per-axis SDs of these
       residuals (median residual / 1.1774) is unlinked in that frame. With
       ``outlier_rule="local"`` (default) the SD is the larger of the frame's
       and that of the bead's neighbours (steep parts of the field are fitted
       less well), the threshold clipped to [``outlier_floor_px``, 2 PSF
       sigma] (a wrong link jumps to another bead, >= ~2 PSF sigma away),
       and judged twice, the second time against the fit of the links kept
       by the first; ``"global"``: the frame's SD (floored at 0.05 px), and
       at least ``outlier_floor_px``.
    3. Coherence: if that robust SD exceeds ``max_residual_sd_px`` the links
       of the frame are random (misregistered rest image, or displacements
       beyond ``max_displacement_um``): AnalysisError.
    4. Beads linked in fewer than ``min_track_fraction`` of the frames are
       dropped; a bead whose rest position falls outside a frame (drift)
       counts as missing there.

    Raises
    ------
    AnalysisError
        If no bead is found in the rest image or none survives the rules.
    """
    beads = np.asarray(beads)
    if beads.ndim == 2:
        beads = beads[None]
    T = beads.shape[0]
    if len(drift.frames_xy) != T:
        raise AnalysisError(f"drift has {len(drift.frames_xy)} frames, the bead stack {T}")
    rest_beads, frame_beads, sigma = _located_inputs(rest, beads, settings, rest_beads, frame_beads)
    rest_shift = np.asarray(drift.rest_xy, float)
    # Rest positions in frame-0 coordinates (registering subtracts the shift).
    rxy = rest_beads[["x", "y"]].to_numpy() - rest_shift
    n_rest = len(rxy)
    counts = {"rest_beads": n_rest, "unlinked": 0, "outliers": 0, "outside": 0}
    frames_xy = [frame_beads[t][["x", "y"]].to_numpy() - np.asarray(drift.frames_xy[t], float) for t in range(T)]
    inside = _visible(rxy, drift.frames_xy, beads.shape[1:])
    linker = _Linker(rest, beads, drift, rest_beads, rxy, frames_xy, inside, sigma, pixel_size_um, settings)
    disp = linker.sweep()
    linkd = _reject_outliers(disp, linker.bases, rxy, inside, sigma, settings, counts)
    n_frames_linked = np.sum(np.isfinite(disp[..., 0]), axis=0)
    keep = n_frames_linked >= np.ceil(settings.min_track_fraction * T - 1e-9)
    if not keep.any():
        raise AnalysisError(
            f"no bead could be followed from the rest image through {settings.min_track_fraction:.0%} of the "
            f"{T} frames ({n_rest} rest beads; unlinked {counts['unlinked']}, outliers {counts['outliers']}); "
            "is the rest image registered, or BeadSettings.max_displacement_um too small?"
        )
    table = _displacement_table(disp, linkd, rxy, keep, pixel_size_um)
    counts["kept_beads"] = int(keep.sum())
    table.attrs.update(counts)
    logger.info(
        "beads: %d rest beads, %d kept in >= %.0f%% of %d frames (unlinked %d, outliers %d, outside %d)",
        n_rest,
        counts["kept_beads"],
        100 * settings.min_track_fraction,
        T,
        counts["unlinked"],
        counts["outliers"],
        counts["outside"],
    )
    return table


def _located_inputs(rest, beads, settings: BeadSettings, rest_beads, frame_beads):
    """The rest image's and the frames' beads (located here when not given, with the
    rest image's PSF), the rest beads' wide ones dropped: ``(rest_beads, frame_beads, sigma)``."""
    if rest_beads is None:
        try:
            rest_beads = locate_beads(rest, settings=settings)
        except AnalysisError as e:
            raise AnalysisError(f"rest bead image (after trypsin): {e}") from None
    s = with_psf_of(settings, rest_beads, default=1.5)
    sigma = s.psf_sigma_px
    if settings.max_width_ratio is not None:
        rest_beads = drop_wide_beads(rest, rest_beads, sigma, settings.max_width_ratio)
    if frame_beads is None:
        frame_beads = []
        for t in range(beads.shape[0]):
            try:
                frame_beads.append(locate_beads(beads[t], settings=s))
            except AnalysisError as e:
                raise AnalysisError(f"bead frame {t}: {e}") from None
    return rest_beads, frame_beads, sigma


def _visible(rxy: np.ndarray, frames_shift_xy, shape) -> np.ndarray:
    """(T, N) bool: the rest bead's position (frame-0 coordinates) falls inside frame t,
    moved by that frame's drift (a bead outside a frame cannot be seen there)."""
    H, W = shape
    inside = np.empty((len(frames_shift_xy), len(rxy)), bool)
    for t, shift in enumerate(frames_shift_xy):
        q = rxy + np.asarray(shift, float)
        inside[t] = (q[:, 0] >= 0) & (q[:, 0] <= W - 1) & (q[:, 1] >= 0) & (q[:, 1] <= H - 1)
    return inside


class _Linker:
    """Links the rest beads to every frame's beads (rule 1 of :func:`bead_displacements`).

    Holds the correlation predictions computed so far (``bases``: the one
    each frame was linked on) so that frames without one borrow the nearest.
    """

    def __init__(
        self,
        rest,
        beads,
        drift,
        rest_beads,
        rxy,
        frames_xy,
        inside,
        sigma: float,
        pixel_size_um: float,
        settings: BeadSettings,
    ) -> None:
        self.rest, self.beads, self.drift = rest, beads, drift
        self.rest_xy_raw = rest_beads[["x", "y"]].to_numpy()
        self.rxy, self.frames_xy, self.inside, self.settings = rxy, frames_xy, inside, settings
        self.max_disp_px = settings.max_displacement_um / pixel_size_um
        self.search = max(3.0, 1.5 * sigma)
        # Finest correlation window: prediction_window_px, or larger where beads
        # are sparse (a window needs several beads, else its peak is noise).
        self.window = _prediction_window(len(rxy), beads.shape[1:], settings)
        self.piv: dict[int, np.ndarray] = {}
        self.bases: dict[int, np.ndarray] = {}

    def prediction(self, t: int) -> np.ndarray:
        """Correlation prediction of frame t (drift-free displacement at the rest beads)."""
        if t not in self.piv:
            # Drift of the frame relative to the rest image: frame(p + s) = rest(p).
            rel = np.asarray(self.drift.frames_xy[t], float) - np.asarray(self.drift.rest_xy, float)
            field = predict_displacement_field(
                self.rest, self.beads[t], tuple(rel), window=self.window, max_displacement_px=self.max_disp_px + 1
            )
            self.piv[t] = field(self.rest_xy_raw) - rel
        return self.piv[t]

    def link(self, t: int, prior: np.ndarray) -> np.ndarray:
        """Displacements (N, 2) px of frame t; beads with a finite prior (their displacement in a
        neighbouring frame, small incremental change) are predicted by it."""
        has = np.all(np.isfinite(prior), axis=1)
        # The correlation field (the costly part) is computed for the frames
        # where most beads lack a prior; the others borrow the nearest one for
        # their few unlinked beads (the local fit then corrects them).
        if has.mean() < 0.5 or t in self.piv:
            base = self.prediction(t)
        else:
            base = self.piv[min(self.piv, key=lambda k: abs(k - t))]
        self.bases[t] = base
        pred0 = np.where(has[:, None], prior, base)
        st = self.settings
        link, _ = link_to_rest(
            self.rxy,
            self.frames_xy[t],
            pred0,
            search_radius_px=self.search,
            n_neighbours=st.n_neighbours,
            n_iter=st.link_iterations,
            order=st.field_order,
            fixed=has,
            base=base,
        )
        d = np.full((len(self.rxy), 2), np.nan)
        ok = (link >= 0) & self.inside[t]
        d[ok] = self.frames_xy[t][link[ok]] - self.rxy[ok]
        # Rule 1b: a displacement beyond the largest plausible one is a wrong link.
        d[np.hypot(d[:, 0], d[:, 1]) > self.max_disp_px] = np.nan
        return d

    def sweep(self) -> np.ndarray:
        """(T, N, 2) displacements: a forward then a backward sweep over the frames.

        A frame's links seed the prediction of the next (static or slow
        cells), which follows the steep displacement near the tips better
        than the correlation field.
        """
        T, n = len(self.frames_xy), len(self.rxy)
        disp = np.full((T, n, 2), np.nan)
        for t in range(T):
            disp[t] = self.link(t, disp[t - 1] if t > 0 else np.full((n, 2), np.nan))
        for t in range(T - 2, -1, -1):
            disp[t] = self.link(t, np.where(np.isfinite(disp[t]), disp[t], disp[t + 1]))
        return disp


def _prediction_window(n_rest: int, shape, settings: BeadSettings) -> int:
    """Finest correlation window (px): ``prediction_window_px``, or larger where beads
    are sparse (a window needs several beads, else its peak is noise)."""
    H, W = shape
    density = n_rest / float(H * W)
    window = int(settings.prediction_window_px)
    if settings.beads_per_window:
        window = max(window, int(4 * np.ceil(np.sqrt(settings.beads_per_window / max(density, 1e-9)) / 4)))
    return int(min(window, max(16, min(H, W) // 4)))


def _reject_outliers(disp, bases, rxy, inside, sigma: float, settings: BeadSettings, counts: dict) -> np.ndarray:
    """Rules 2 and 3 of :func:`bead_displacements` on the linked displacements, frame by frame.

    ``disp`` (T, N, 2) px is edited in place (outliers set to NaN) and
    ``counts`` updated; returns the distance (px) of each link from the
    local fit of its neighbours (T, N), NaN where not linked.
    """
    T, n_rest = disp.shape[:2]
    linkd = np.full((T, n_rest), np.nan)
    limit = max(settings.max_residual_sd_px, settings.max_residual_sd_psf * sigma)
    for t in range(T):
        d = disp[t]
        ok = np.isfinite(d[:, 0])
        counts["outside"] += int(np.sum(~inside[t]))
        counts["unlinked"] += int(np.sum(~ok & inside[t]))
        if ok.sum() >= 5:
            b0 = bases[t][ok]
            fit = b0 + _local_field(rxy[ok], d[ok] - b0, rxy[ok], settings.n_neighbours, order=settings.field_order)
            r = np.linalg.norm(d[ok] - fit, axis=1)
            # The median radius of a 2-D Gaussian of per-axis SD s is 1.1774 s.
            scale = max(0.05, float(np.nanmedian(r)) / 1.1774)
            if scale > limit:
                raise AnalysisError(
                    f"bead frame {t}: displacements from the rest image are incoherent (robust residual SD "
                    f"{scale:.2f} px > {limit:.2f} px over {int(ok.sum())} links): is the rest "
                    "image registered to the sequence, or do beads move more than "
                    f"BeadSettings.max_displacement_um = {settings.max_displacement_um} um?"
                )
            if settings.outlier_rule == "local":
                bad = _local_outliers(
                    rxy[ok], d[ok] - b0, r, scale, settings, cap_px=max(settings.outlier_floor_px, 2.0 * sigma)
                )
            else:
                # The floor keeps correct links where the field has more
                # structure than the local fit; wrong links jump to another
                # bead, >= ~2 PSF sigma away.
                bad = ~(r <= max(settings.outlier_sigma * scale, settings.outlier_floor_px))
            idx = np.nonzero(ok)[0][bad]
            counts["outliers"] += len(idx)
            d[idx] = np.nan
            linkd[t, ok] = r
        disp[t] = d
    return linkd


def _displacement_table(disp, linkd, rxy, keep, pixel_size_um: float) -> pd.DataFrame:
    """The tidy table of :func:`bead_displacements` from the kept beads' displacements."""
    T = disp.shape[0]
    ids = np.nonzero(keep)[0]
    tt, bb = np.meshgrid(np.arange(T), ids, indexing="ij")
    dd = disp[tt, bb]
    fin = np.isfinite(dd[..., 0])
    tt, bb, dd, ll = tt[fin], bb[fin], dd[fin], linkd[tt, bb][fin]
    table = pd.DataFrame(
        {
            "bead": np.searchsorted(ids, bb),
            "frame": tt,
            "x_px": rxy[bb, 0],
            "y_px": rxy[bb, 1],
            "dx_px": dd[:, 0],
            "dy_px": dd[:, 1],
            "link_px": ll,
        }
    )
    table["x_um"] = table["x_px"] * pixel_size_um
    table["y_um"] = table["y_px"] * pixel_size_um
    table["dx_um"] = table["dx_px"] * pixel_size_um
    table["dy_um"] = table["dy_px"] * pixel_size_um
    table = table[["bead", "frame", "x_px", "y_px", "x_um", "y_um", "dx_px", "dy_px", "dx_um", "dy_um", "link_px"]]
    table = table.sort_values(["bead", "frame"]).reset_index(drop=True)
    return table
