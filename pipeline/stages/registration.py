"""Drift registration of the bead stack and of the rest image, on the far field.

The camera drifts between frames by as much as the substrate displacement we
want to measure under the cell, and far more between the sequence and the
rest image taken after trypsin. A registration that looks at the whole frame
is biased by the displacement under the cell (a patch displaced 3 px over 20 %
of the frame biases it by ~0.26 px), so only the *far field* is used: the
beads farther than ``cell_margin_um`` from every cell mask, where the gel is at
rest relative to the camera.

Method (every image against frame 0 of the bead stack, never chained, so
errors do not accumulate):

1. Coarse: the excluded region (cell + margin) of both images is filled with
   the image median through a smooth taper, the image border is tapered, and
   scikit-image's ``phase_cross_correlation`` with ``normalization=None``
   (plain cross-correlation; the default phase normalisation is off by
   0.05-0.1 px on sparse bead images) and up-sampling gives a sub-pixel shift.
2. Refinement: with the beads located in both images (given, or located
   here by :func:`pipeline.stages.beads.locate_sequence`, the same beads the
   bead stage links), the far-field beads of the reference are matched (mutual
   nearest neighbour) to the beads of the image around the coarse shift, and
   the shift becomes the robust mean (median, then mean of the matches within
   3 robust SDs) of their displacements: a few 0.01 px with ~100 beads.

Convention: ``shift_xy`` (dx, dy) px of an image means that its content sits at
``p + shift`` compared with the reference, ``image(p + shift) = reference(p)``;
registering subtracts it (:func:`shift_image`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import ndimage
from skimage.registration import phase_cross_correlation

from scipy.fft import fftn

from .beads import LocatedBeads, locate_sequence
from ..config import BeadSettings, RegistrationSettings
from ..errors import AnalysisError, InputError, check_ndim
from ..numerics import gaussian_filter, mutual_nearest, robust_sd

logger = logging.getLogger(__name__)

__all__ = ["Drift", "far_field_mask", "symmetric_far_field", "estimate_drift", "estimate_shift", "shift_image"]


@dataclass(frozen=True)
class Drift:
    """Drift of a bead stack and of its rest image relative to frame 0.

    Attributes
    ----------
    frames_xy : (T, 2) array
        Shift (dx, dy) px of every frame of the bead stack; row 0 is (0, 0).
    rest_xy : (2,) array
        Shift (dx, dy) px of the rest image.
    n_far_field : (T + 1,) int array
        Far-field beads matched to register each frame, then the rest image
        (row 0: far-field beads of the reference; 0 without bead refinement).
    sem_px : (T + 1,) array
        Standard error (px, per axis) of each shift from the scatter of the
        matched beads (NaN without bead refinement).
    method : str
        "far-field" or "whole-frame".
    far_field : (rows, cols) bool array
        The far-field region used, in frame-0 coordinates.
    """

    frames_xy: np.ndarray
    rest_xy: np.ndarray
    n_far_field: np.ndarray
    sem_px: np.ndarray
    method: str
    far_field: np.ndarray = field(repr=False, compare=False)


def far_field_mask(shape: tuple[int, int], exclude: np.ndarray | None, margin_px: float) -> np.ndarray:
    """Pixels farther than ``margin_px`` from every excluded pixel (bool array)."""
    if exclude is None or not np.any(exclude):
        return np.ones(shape, bool)
    exclude = np.asarray(exclude, bool)
    if exclude.shape != tuple(shape):
        raise InputError(f"cell mask shape {exclude.shape} differs from the bead image shape {tuple(shape)}")
    return ndimage.distance_transform_edt(~exclude) > margin_px


def symmetric_far_field(far: np.ndarray, centre_xy) -> np.ndarray:
    """The part of the far field whose point reflection about ``centre_xy``
    (x, y px) is also far field (and inside the frame).

    A cell exerts no net force on the gel, so at a distance its displacement
    field is that of a force dipole, odd under point reflection about the cell:
    ``u(c + r) = -u(c - r)``. Averaged over a point-symmetric region it
    cancels, so the registration of the rest image (where the gel is at rest
    everywhere) is not biased by the residual far-field displacement of the
    frames, which in a small field of view reaches a few tenths of a pixel
    15 um beyond the cell tips.
    """
    H, W = far.shape
    yy, xx = np.mgrid[:H, :W]
    ry = np.rint(2 * centre_xy[1] - yy).astype(int)
    rx = np.rint(2 * centre_xy[0] - xx).astype(int)
    inside = (ry >= 0) & (ry < H) & (rx >= 0) & (rx < W)
    out = np.zeros_like(far)
    out[inside] = far[inside] & far[ry[inside], rx[inside]]
    return out


def _weights(far: np.ndarray, taper_px: float, border_px: float) -> np.ndarray:
    """Smooth weight: 0 in the excluded region, rising to 1 over ``taper_px``
    into the far field, and tapered over ``border_px`` at the image border."""
    w = (
        np.clip(ndimage.distance_transform_edt(far) / max(taper_px, 1e-9), 0, 1)
        if not far.all()
        else np.ones(far.shape)
    )
    w = 0.5 - 0.5 * np.cos(np.pi * w)  # smooth start and end of the taper
    for axis, n in enumerate(far.shape):
        b = int(min(border_px, n // 4))
        if b > 0:
            ramp = 0.5 - 0.5 * np.cos(np.pi * (np.arange(b) + 0.5) / b)
            prof = np.ones(n)
            prof[:b] = ramp
            prof[-b:] = ramp[::-1]
            w = w * (prof[:, None] if axis == 0 else prof[None, :])
    return w


class _FarWeights:
    """:func:`_weights` of the far field and of its integer-shifted copies, each computed once.

    Every image of a sequence is correlated against the same far field,
    moved by its (integer-rounded) coarse shift; the weights' distance
    transform is the costly part and most frames share one rounded shift.
    """

    def __init__(self, far: np.ndarray, taper_px: float = 8.0, border_px: float = 16) -> None:
        self.far, self.taper_px, self.border_px = far, taper_px, border_px
        self.everywhere = bool(far.all())
        self._cache: dict[tuple[int, int], np.ndarray] = {}

    def __call__(self, shift_xy=(0.0, 0.0)) -> np.ndarray:
        key = (int(np.rint(shift_xy[0])), int(np.rint(shift_xy[1])))
        if self.everywhere:
            key = (0, 0)  # moving an all-far mask leaves it all far (see _shift_mask)
        if key not in self._cache:
            far = self.far if key == (0, 0) else _shift_mask(self.far, key)
            self._cache[key] = _weights(far, self.taper_px, self.border_px)
        return self._cache[key]


def _prepare(image: np.ndarray, weight: np.ndarray) -> np.ndarray:
    im = np.asarray(image, dtype=float)
    med = np.median(im[weight > 0.5]) if np.any(weight > 0.5) else np.median(im)
    # Filling with the median (not zero) so the excluded region adds no edge.
    return weight * (im - med)


def _shift_mask(mask: np.ndarray, shift_xy) -> np.ndarray:
    """The bool mask moved by the integer-rounded shift (content at p + shift)."""
    sx, sy = int(np.rint(shift_xy[0])), int(np.rint(shift_xy[1]))
    out = np.ones_like(mask)  # outside of the reference counts as far field
    H, W = mask.shape
    ys, yd = (slice(0, H - sy), slice(sy, H)) if sy >= 0 else (slice(-sy, H), slice(0, H + sy))
    xs, xd = (slice(0, W - sx), slice(sx, W)) if sx >= 0 else (slice(-sx, W), slice(0, W + sx))
    out[yd, xd] = mask[ys, xs]
    return out


def _correlation_quality(ref: np.ndarray, mov: np.ndarray, shift_xy) -> tuple[float, float]:
    """(overlap fraction, normalised correlation) of two prepared images at the
    integer-rounded shift."""
    sx, sy = int(np.rint(shift_xy[0])), int(np.rint(shift_xy[1]))
    H, W = ref.shape
    if abs(sx) >= W or abs(sy) >= H:
        return 0.0, 0.0
    overlap = (H - abs(sy)) * (W - abs(sx)) / (H * W)
    a = ref[max(0, -sy) : H - max(0, sy), max(0, -sx) : W - max(0, sx)]
    b = mov[max(0, sy) : H - max(0, -sy), max(0, sx) : W - max(0, -sx)]
    # Smoothing by the PSF scale makes the score insensitive to pixel noise.
    a = gaussian_filter(a, 1.0)
    b = gaussian_filter(b, 1.0)
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return overlap, float(np.sum(a * b) / den) if den > 0 else 0.0


def estimate_shift(
    reference: np.ndarray,
    moving: np.ndarray,
    far: np.ndarray | None = None,
    *,
    upsample_factor: int = 50,
    taper_px: float = 8.0,
    moving_far: np.ndarray | None = None,
) -> np.ndarray:
    """Sub-pixel shift (dx, dy) px of ``moving`` relative to ``reference`` by
    cross-correlation of their far fields (``far``: True where used).

    ``moving(p + shift) = reference(p)``. The excluded region is filled with
    the median through a smooth taper in both images (``moving_far``: the far
    field in the moving image's coordinates; default ``far``).
    """
    shape = np.shape(reference)
    far = np.ones(shape, bool) if far is None else far
    moving_far = far if moving_far is None else moving_far
    ref = _prepare(reference, _weights(far, taper_px, 16))
    mov = _prepare(moving, _weights(moving_far, taper_px, 16))
    return _prepared_shift(fftn(ref), mov, upsample_factor)


def _prepared_shift(ref_fft: np.ndarray, mov: np.ndarray, upsample_factor: int) -> np.ndarray:
    """:func:`estimate_shift` of a prepared moving image against the FFT of the prepared reference."""
    # skimage returns the shift that registers moving onto reference, (row, col):
    # minus the content displacement.
    s, _, _ = phase_cross_correlation(
        ref_fft, fftn(mov), upsample_factor=upsample_factor, normalization=None, space="fourier"
    )
    return np.array([-s[1], -s[0]], dtype=float)


def _refine_with_beads(ref_far_xy, mov_xy, shift, radius):
    """Robust mean displacement of matched beads: (shift, n, sem)."""
    pred = ref_far_xy + shift
    if len(mov_xy) == 0 or len(ref_far_xy) == 0:
        return shift, 0, np.nan
    r = radius
    for it in range(2):
        # Mutual nearest neighbours only: crowded pairs are ambiguous.
        src, dst = mutual_nearest(pred, mov_xy, r)
        if len(src) == 0:
            return shift, 0, np.nan
        d = mov_xy[dst] - ref_far_xy[src]
        med = np.median(d, axis=0)
        mad = robust_sd(d, axis=0)
        keep = np.all(np.abs(d - med) <= 3 * np.maximum(mad, 1e-3), axis=1)
        shift = d[keep].mean(axis=0)
        pred = ref_far_xy + shift
        # Second pass: a radius of 4 robust SDs of the matched displacements
        # (>= 0.5 px), so that a genuine spread (the residual far-field
        # displacement between a frame and the rest image) is not truncated.
        r = float(np.clip(4 * np.max(mad), 0.5, radius))
    n = int(keep.sum())
    sem = float(np.sqrt(np.mean(d[keep].var(axis=0, ddof=1))) / np.sqrt(n)) if n > 1 else np.nan
    return shift, n, sem


def estimate_drift(
    beads: np.ndarray,
    rest: np.ndarray,
    exclude: np.ndarray | None = None,
    *,
    pixel_size_um: float | None = None,
    settings: RegistrationSettings = RegistrationSettings(),
    bead_settings: BeadSettings = BeadSettings(),
    located: LocatedBeads | None = None,
) -> Drift:
    """Drift of every bead frame and of the rest image relative to frame 0.

    Parameters
    ----------
    beads : (T, rows, cols) array
        Bead channel of the sequence.
    rest : (rows, cols) array
        Bead image at rest (after trypsin).
    exclude : (rows, cols) bool array, optional
        Region to ignore in frame-0 coordinates (the union of the cell masks of
        all frames); it is dilated by ``settings.cell_margin_um``.
    pixel_size_um : float
        Pixel size (um); required with ``exclude``.
    settings : RegistrationSettings
    bead_settings : BeadSettings
        Localisation settings of the beads, when ``located`` is not given.
    located : LocatedBeads, optional
        The beads of every frame and of the rest image (raw image
        coordinates, :func:`pipeline.stages.beads.locate_sequence`), for the
        refinement; located here when not given. The bead stage links the
        same beads: locate once, pass them to both.

    Returns
    -------
    Drift

    Raises
    ------
    AnalysisError
        Too few far-field beads to register a frame; a rest image (or frame)
        that does not overlap frame 0 or shows other beads.
    InputError
        Images or mask of different shapes.
    """
    stack, rest = _checked_images(beads, rest)
    T = stack.shape[0]
    whole = settings.method == "whole-frame"
    far, symmetric = _far_field_regions(stack.shape[1:], None if whole else exclude, pixel_size_um, settings)
    refine = settings.refine_with_beads and not whole
    nff = np.zeros(T + 1, int)
    sem = np.full(T + 1, np.nan)
    ref_far_xy, found = None, [None] * (T + 1)
    if refine:
        located = locate_sequence(stack, rest, bead_settings) if located is None else located
        if len(located.frames) != T:
            raise InputError(f"{len(located.frames)} located bead frames for a stack of {T}")
        far, ref_far_xy = _far_field_beads(
            located.frames[0],
            far,
            symmetric,
            settings,
            asymmetric=settings.symmetric_far_field and exclude is not None and np.any(exclude) and not whole,
        )
        found = [f[["x", "y"]].to_numpy() for f in (*located.frames, located.rest)]
        nff[0], sem[0] = len(ref_far_xy), 0.0
    elif symmetric:
        far = symmetric[0][1]
    weights = _FarWeights(far)
    ref_w = _prepare(stack[0], weights())
    ref_fft = fftn(ref_w)
    shifts = np.zeros((T + 1, 2))
    images = [(stack[t], f"bead frame {t}") for t in range(1, T)] + [(rest, "the rest image (after trypsin)")]
    for k, (image, name) in enumerate(images, start=1):
        shifts[k], nff[k], sem[k] = _register_image(
            ref_w, ref_fft, image, name, weights, settings, ref_far_xy, found[k]
        )
    frames, rest_xy = shifts[:T], shifts[T]
    logger.info(
        "drift (%s): frames up to %.2f px, rest image (%.2f, %.2f) px",
        settings.method,
        float(np.max(np.abs(frames))) if T else 0.0,
        rest_xy[0],
        rest_xy[1],
    )
    return Drift(frames_xy=frames, rest_xy=rest_xy, n_far_field=nff, sem_px=sem, method=settings.method, far_field=far)


def _checked_images(beads, rest) -> tuple[np.ndarray, np.ndarray]:
    """The bead stack as (T, rows, cols) and the rest image, checked to share the frame shape."""
    stack = np.asarray(beads)
    if stack.ndim == 2:
        stack = stack[None]
    stack = check_ndim(stack, 3, "the bead stack")
    rest = np.asarray(rest)
    if rest.shape != stack.shape[1:]:
        raise InputError(f"rest bead image shape {rest.shape} differs from the bead frames {stack.shape[1:]}")
    return stack, rest


def _far_field_regions(shape, exclude, pixel_size_um, settings: RegistrationSettings):
    """The far field (bool, frame-0 coordinates) and its point-symmetric variants.

    Returns
    -------
    far : ndarray of bool
        Farther than ``cell_margin_um`` from ``exclude`` (everything without it).
    symmetric : list of (margin_um, ndarray of bool)
        Point-symmetric far fields about the cell centre, from the requested
        margin down to a third of it: in a small field of view the symmetric
        part vanishes at a large margin, and cancelling the dipolar residual
        matters more than distance. Empty unless ``symmetric_far_field``.
    """
    far, dist, symmetric = np.ones(shape, bool), None, []
    if exclude is not None:
        if pixel_size_um is None:
            raise ValueError("estimate_drift: pixel_size_um is needed to dilate the cell mask")
        exclude = np.asarray(exclude, bool)
        if exclude.shape != tuple(shape):
            raise InputError(f"cell mask shape {exclude.shape} differs from the bead image shape {tuple(shape)}")
        margin_px = settings.cell_margin_um / pixel_size_um
        if np.any(exclude):
            dist = ndimage.distance_transform_edt(~exclude)
            far = dist > margin_px
    if settings.symmetric_far_field and dist is not None:
        yc, xc = np.argwhere(exclude).mean(axis=0)
        for f in (1.0, 2 / 3, 1 / 2, 1 / 3):
            sym = symmetric_far_field(dist > f * margin_px, (xc, yc))
            if sym.mean() >= 0.02:
                symmetric.append((f * settings.cell_margin_um, sym))
    if far.mean() < 0.05:
        raise AnalysisError(
            f"the cell mask plus its {settings.cell_margin_um} um margin covers {100 * (1 - far.mean()):.0f}% of the "
            "frame: no far field left to register the drift (reduce RegistrationSettings.cell_margin_um)"
        )
    return far, symmetric


def _far_field_beads(
    ref_beads: pd.DataFrame, far: np.ndarray, symmetric: list, settings: RegistrationSettings, *, asymmetric: bool
) -> tuple[np.ndarray, np.ndarray]:
    """The far field to register on and the reference beads in it (x, y px).

    The largest margin whose symmetric far field holds enough beads (3x the
    minimum, for a precise mean); else the one-sided far field ``far``
    (``asymmetric``: a symmetric one was wanted, so say so).
    """
    used_margin = settings.cell_margin_um
    rxy = ref_beads[["x", "y"]].to_numpy()
    ri = np.clip(np.rint(rxy).astype(int), 0, np.array(far.shape[::-1]) - 1)
    for m_um, sym in symmetric:
        if np.count_nonzero(sym[ri[:, 1], ri[:, 0]]) >= 3 * settings.min_far_field_beads:
            used_margin, far = m_um, sym
            break
    else:
        if asymmetric:
            logger.warning(
                "no point-symmetric far field with enough beads around the cell: registering on the one-sided "
                "far field (the rest image drift may be biased by the residual far-field displacement)"
            )
    if used_margin < settings.cell_margin_um:
        logger.info("far field: symmetric about the cell with a %.1f um margin", used_margin)
    ref_far_xy = rxy[far[ri[:, 1], ri[:, 0]]]
    if len(ref_far_xy) < settings.min_far_field_beads:
        raise AnalysisError(
            f"too few beads far from the cell to register the drift: {len(ref_far_xy)} beads farther than "
            f"{used_margin:.3g} um from the cell in bead frame 0 (need {settings.min_far_field_beads})"
        )
    return far, ref_far_xy


def _register_image(
    ref_w, ref_fft, image, name: str, weights: _FarWeights, settings: RegistrationSettings, ref_far_xy, found_xy
):
    """Shift (dx, dy) px of one image onto the reference: ``(shift, n_beads, sem_px)``.

    ``ref_w`` is the prepared reference, ``ref_fft`` its FFT. Pass 1
    correlates the same far field in both images; pass 2 the moving image's
    far field moved by the coarse shift (matters for the rest image's large
    drift). With ``ref_far_xy`` (bead refinement) the shift is refined by the
    image's beads ``found_xy`` (x, y px) matched to the far-field beads of
    the reference; else ``n_beads`` is 0 and ``sem_px`` NaN.
    """
    s = _prepared_shift(ref_fft, _prepare(image, weights()), settings.upsample_factor)
    # A mask misplaced by < 2 px changes a 15-um margin negligibly.
    if not weights.everywhere and np.max(np.abs(s)) >= 2.0:
        s = _prepared_shift(ref_fft, _prepare(image, weights(s)), settings.upsample_factor)
    overlap, corr = _correlation_quality(ref_w, _prepare(image, weights(s)), s)
    if overlap < settings.min_overlap or corr < settings.min_correlation:
        raise AnalysisError(
            f"{name} does not overlap bead frame 0: best shift ({s[0]:.1f}, {s[1]:.1f}) px leaves "
            f"{100 * overlap:.0f}% overlap (need {100 * settings.min_overlap:.0f}%) with correlation {corr:.2f} "
            f"(need {settings.min_correlation}); is it the same field of view?"
        )
    n, sem = 0, np.nan
    if ref_far_xy is not None:
        s, n, sem = _refine_with_beads(ref_far_xy, found_xy, s, settings.match_radius_px)
        if n < settings.min_far_field_beads:
            raise AnalysisError(
                f"too few beads far from the cell to register {name}: {n} far-field beads matched to bead "
                f"frame 0 (need {settings.min_far_field_beads})"
            )
    logger.debug("drift of %s: (%.3f, %.3f) px from %d beads", name, s[0], s[1], n)
    return s, n, sem


def shift_image(image: np.ndarray, shift_xy, *, order: int = 3, mode: str = "nearest") -> np.ndarray:
    """Register an image onto the reference: ``out(p) = image(p + shift)``.

    Cubic-spline interpolation (``scipy.ndimage.shift``, ``order=3``) rather
    than a Fourier shift: it is local (a Fourier shift wraps the opposite edge
    into the frame and rings around bright, sharp structures such as the cell
    edge), and its error on band-limited fluorescence images is ~1e-3 of the
    intensity. Pixels brought in from outside take the nearest edge value
    (``mode``).

    Parameters
    ----------
    image : (rows, cols) array
    shift_xy : (dx, dy) px
        Shift of the image's content relative to the reference.

    Returns
    -------
    array of the same shape: float32 for a float32 image (the values are
    interpolated in double precision either way), else float64

    Examples
    --------
    >>> image = np.zeros((5, 7)); image[2, 4] = 1.0  # content 1 px right of (3, 2)
    >>> out = shift_image(image, (1.0, 0.0))
    >>> tuple(int(i) for i in np.unravel_index(np.argmax(out), out.shape))
    (2, 3)
    """
    sx, sy = float(shift_xy[0]), float(shift_xy[1])
    image = np.asarray(image)
    out = np.float32 if image.dtype == np.float32 else float
    # ndimage.shift(in, s)(p) = in(p - s), hence the minus sign.
    return ndimage.shift(
        image if image.dtype == np.float32 else image.astype(float), (-sy, -sx), order=order, mode=mode, output=out
    )
