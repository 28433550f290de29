"""Camera defects repaired before any stage: hot pixels and offset stripes.

A camera's hot pixels (and warm ones) sit at the same place in every image
of both channels, the rest and blank images included. In the actin channel
they are static, sharp features: inside the cell they correlate at zero
displacement and pull the PIV towards zero (v1 7-14 % low on dim texture,
45 % with all the other nuisances of a realistic scene: measured,
docs/actin.md); in the bead channel they look like beads that never move.

Detection (per channel, from all its images): in every image, the spike score
``z = (I - median3x3(I)) / noise`` (``noise`` the robust SD of that
residual, so the threshold is relative to the image's own noise, whatever its
intensity) and the sharpness ``q = (I - median3x3) / (I - median of the 5x5
ring)``, which is ~1 for a lone pixel and ~0.3-0.55 for a spot of PSF SD
0.8-1.3 px (a bead or speckle). A pixel is hot when ``z`` exceeds
``hot_pixel_sigma`` both in the median over the frames (moving texture
passes a pixel in a minority of them) and in the channel's reference image
(blank, rest: the sample has drifted, the camera has not), and the median of
``q`` exceeds ``hot_pixel_sharpness`` (a static bead is not sharp). With
``same_camera`` (both channels on one camera) a pixel found in one channel
must also exceed ``confirm_sigma`` in the others: beads imaged with a PSF SD
below ~0.8 px can look as sharp as a hot pixel (13 false detections on a
sample sequence at 0.83 px without it, none with it). The map is the union
over the channels.

Repair: OpenCV's ``inpaint`` (Telea) from the surrounding pixels, in every
image, before registration, segmentation, bead localisation and PIV.

An sCMOS camera's fixed pattern also has per-column (and per-row) offsets:
static stripes that correlate at zero displacement in the PIV like hot
pixels. They are estimated apart from the bead frames, from the actin frames
and from the blank (:func:`stripe_offsets`), and those of the frames that
agree with the blank's (a camera's pattern is in all; static beads or a
cell's straight edge are not) are combined with it and subtracted from all
images. Only with a blank image and both channels on one camera. The
per-pixel part of the fixed pattern cannot be estimated better than the
noise of the images (subtracting a temporal median adds its own static
noise, ~1.25 sigma / sqrt(T), larger than a 3 ADU pattern); its variance
can (:func:`fixed_pattern_variance`), and the PIV subtracts the correlation
that a pattern of that variance has (:func:`pipeline.stages.piv.actin_flow`).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import ndimage as ndi

from ..config import PreprocessSettings
from ..errors import InputError
from ..numerics import gaussian_filter

log = logging.getLogger(__name__)

__all__ = ["HotPixelMap", "spike_scores", "hot_pixel_map", "repair_hot_pixels", "stripe_offsets", "repair_sequence"]

#: The 16 pixels of the ring at Chebyshev distance 2 around a pixel (dy, dx).
_RING = np.array([(dy, dx) for dy in range(-2, 3) for dx in range(-2, 3) if max(abs(dy), abs(dx)) == 2])


@dataclass(frozen=True)
class HotPixelMap:
    """Where the camera's hot pixels are.

    Attributes
    ----------
    mask : (rows, cols) bool array
        True at a hot pixel.
    per_channel : dict of str to int
        Hot pixels found in each channel's images (before the union).
    """

    mask: np.ndarray
    per_channel: dict

    @property
    def count(self) -> int:
        return int(self.mask.sum())


def _robust_sd(a: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(a - np.median(a))))


def _residual(im: np.ndarray) -> np.ndarray:
    """``I - median3x3(I)`` of a float32 image.

    OpenCV's 3x3 median equals scipy's ``median_filter(size=3, mode="reflect")``
    (both repeat the edge pixel) at ~1/100 of its cost.
    """
    import cv2

    return im - cv2.medianBlur(np.ascontiguousarray(im, dtype=np.float32), 3)


def spike_scores(images: Sequence[np.ndarray], rows_per_block: int = 64) -> np.ndarray:
    """Per-pixel median over ``images`` of the spike score ``(I - median3x3(I)) / noise``
    (noise SDs; ``noise`` the robust SD of that residual in each image).

    Computed a block of rows at a time (a one-row halo for the 3x3 median):
    the memory of one block of every image, not of whole stacks, for the
    same values.
    """
    images = [np.asarray(im, dtype=np.float32) for im in images]
    # a quarter of the pixels is plenty for a robust SD
    sds = [_robust_sd(_residual(im)[::2, ::2]) or 1.0 for im in images]
    height = images[0].shape[0]
    z = np.empty(images[0].shape, np.float32)
    for r0 in range(0, height, rows_per_block):
        r1 = min(r0 + rows_per_block, height)
        a, b = max(r0 - 1, 0), min(r1 + 1, height)
        block = np.stack([_residual(im[a:b])[r0 - a : r1 - a] / sd for im, sd in zip(images, sds)])
        z[r0:r1] = np.median(block, axis=0)
    return z


def _sharpness(images: Sequence[np.ndarray], rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Median over the images of ``(I - median3x3) / (I - ring median)`` at the given pixels."""
    out = np.empty((len(images), len(rows)))
    for k, im in enumerate(images):
        im = np.asarray(im, dtype=np.float32)
        pad = np.pad(im, 2, mode="reflect")
        ring = np.median(pad[rows[:, None] + 2 + _RING[:, 0], cols[:, None] + 2 + _RING[:, 1]], axis=1)
        height = im[rows, cols] - ring
        out[k] = _residual(im)[rows, cols] / np.where(np.abs(height) > 0, height, np.inf)
    return np.median(out, axis=0)


def hot_pixel_map(
    channels: dict[str, tuple[Sequence[np.ndarray], np.ndarray | None]],
    settings: PreprocessSettings = PreprocessSettings(),
) -> HotPixelMap:
    """Find the hot pixels from every image of every channel.

    Parameters
    ----------
    channels : dict of str to (frames, reference)
        Each channel's frames (sequence of (rows, cols) arrays) and its
        reference image taken apart from them (the blank, the rest image) or
        None, e.g. ``{"actin": (frames, blank), "beads": (frames, rest)}``.
        A hot pixel must stand out both in the median of the frames and in
        the reference: the sample drifts between them (the rest image by
        pixels), the camera's pixels do not, so a static bead rarely passes
        both tests at one pixel.
    settings : PreprocessSettings
        ``hot_pixel_sigma``, ``hot_pixel_sharpness``.

    Returns
    -------
    HotPixelMap
    """
    shape = None
    found, scores = {}, {}
    for name, (frames, reference) in channels.items():
        images = [np.asarray(im) for im in frames] + ([np.asarray(reference)] if reference is not None else [])
        if not images:
            continue
        if shape is None:
            shape = images[0].shape
        if any(im.shape != shape for im in images):
            raise InputError(f"hot-pixel map: the {name} images do not all have the same size")
        n = len(images) - (reference is not None)
        z = spike_scores(images[:n]) if n else np.full(shape, np.inf)
        if reference is not None:
            z = np.minimum(z, spike_scores(images[n:]))
        rows, cols = np.nonzero(z > settings.hot_pixel_sigma)
        hot = np.zeros(shape, bool)
        if len(rows):
            sharp = _sharpness(images, rows, cols) > settings.hot_pixel_sharpness
            hot[rows[sharp], cols[sharp]] = True
        found[name], scores[name] = hot, z
    if not found:
        raise InputError("hot-pixel map: no images given")
    if settings.same_camera:
        # one camera: a hot pixel stands out in every channel, a sharp bead
        # or speck in one only
        for name in found:
            for other, z in scores.items():
                if other != name:
                    found[name] &= z > settings.confirm_sigma
    per_channel = {name: int(hot.sum()) for name, hot in found.items()}
    return HotPixelMap(np.logical_or.reduce(list(found.values())), per_channel)


def repair_hot_pixels(image: np.ndarray, mask: np.ndarray, radius_px: float = 2.0) -> np.ndarray:
    """The image with its hot pixels in-painted from their surroundings (float32).

    OpenCV's Telea in-painting (``cv2.inpaint``, 32-bit float images) rather
    than a median: it follows the intensity gradient across clusters of
    adjacent hot pixels too.
    """
    import cv2

    im = np.ascontiguousarray(image, dtype=np.float32)
    if not mask.any():
        return im
    return cv2.inpaint(im, mask.astype(np.uint8), float(radius_px), cv2.INPAINT_TELEA)


def running_median(image: np.ndarray, width: int, axis: int) -> np.ndarray:
    """Running median of ``width`` pixels along ``axis``: scipy's ``median_filter`` with that
    size along the axis (1 across it) and ``mode="reflect"``, value for value.

    An odd-even transposition sort of the ``width`` shifted copies of the
    image (element-wise min and max only, so every output is one of the
    image's own values, rank ``width // 2`` as scipy's): a few times faster
    than scipy's generic rank filter for a one-dimensional window.

    Examples
    --------
    >>> running_median(np.array([[3.0, 1.0, 2.0, 9.0, 4.0]]), 3, axis=1)
    array([[3., 2., 2., 4., 4.]])
    """
    h = width // 2
    pad = [(0, 0)] * image.ndim
    pad[axis] = (h, width - 1 - h)
    padded = np.pad(image, pad, mode="symmetric")  # scipy's "reflect": d c b a | a b c d
    n = image.shape[axis]
    copies = [
        padded[tuple(slice(i, i + n) if a == axis else slice(None) for a in range(image.ndim))] for i in range(width)
    ]
    for r in range(width):
        for i in range(r % 2, width - 1, 2):
            copies[i], copies[i + 1] = np.minimum(copies[i], copies[i + 1]), np.maximum(copies[i], copies[i + 1])
    return copies[h]


def stripe_offsets(images: Sequence[np.ndarray], width_px: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """The camera's per-column and per-row offsets (the stripes of an sCMOS
    fixed pattern), from every image of both channels.

    In each image the residual from a running median of ``width_px`` pixels
    across the stripes is taken, then its median along them (a column's
    median over the rows) and the median over the images: beads, texture and
    cell edges are in a minority of the pixels of a column, so only the
    stripes survive; smooth offset changes do not matter (every later stage
    removes a smooth background).

    Returns
    -------
    columns : (cols,) array
        Offset of every column (image units), zero-median; 0 within
        ``width_px // 2`` of the border.
    rows : (rows,) array
        Offset of every row.
    se : float
        Typical standard error of one offset (image units).
    """
    from scipy.stats import trim_mean

    cols, rows = [], []
    for im in images:
        im = np.asarray(im, dtype=np.float32)
        # trimmed means, not medians: camera images are integers, and the
        # median of integers is quantised far above a sub-ADU stripe
        cols.append(trim_mean(im - running_median(im, width_px, axis=1), 0.25, axis=0))
        rows.append(trim_mean(im - running_median(im, width_px, axis=0), 0.25, axis=1))
    cols, rows = np.array(cols), np.array(rows)
    col, row = trim_mean(cols, 0.25, axis=0), trim_mean(rows, 0.25, axis=0)
    # the running median is one-sided at the borders (a smooth gradient
    # leaves a residual there): those offsets are not estimated
    h = width_px // 2
    col[:h], col[-h:], row[:h], row[-h:] = 0.0, 0.0, 0.0, 0.0
    # standard error of each offset, from the scatter between the images
    se = np.sqrt(np.mean([np.mean(np.var(a, axis=0)) / len(a) for a in (cols, rows)]))
    return col - np.median(col), row - np.median(row), float(se)


def repair_sequence(data, settings: PreprocessSettings = PreprocessSettings()):
    """Hot-pixel map of a sequence's images and all of them repaired.

    Parameters
    ----------
    data : pipeline.io.SequenceData
        ``actin``, ``beads`` (T, rows, cols), ``rest``, ``blank`` (or None).
    settings : PreprocessSettings

    Returns
    -------
    (SequenceData, HotPixelMap)
        A new SequenceData (the input is not modified) and the map (empty
        when ``settings.hot_pixels`` is off).
    """
    shape = data.rest.shape
    if not settings.hot_pixels:
        return data, HotPixelMap(np.zeros(shape, bool), {})
    hot = hot_pixel_map({"actin": (data.actin, data.blank), "beads": (data.beads, data.rest)}, settings)
    log.info("hot pixels: %d (%s)", hot.count, ", ".join(f"{k} {v}" for k, v in hot.per_channel.items()))
    blank = [] if data.blank is None else [data.blank]
    # Stripes from the images without the cell (its long straight edges
    # would read as row or column offsets): the bead channel and the blank.
    # (one camera: the blank, without cell or beads, checks the bead frames)
    bead_stripes = actin_stripes = _stripes([data.beads, data.actin], blank, settings) if settings.same_camera else None
    if not hot.count and bead_stripes is None and actin_stripes is None:
        return data, hot

    def fix(im, stripes):
        im = np.asarray(im, np.float32)
        return repair_hot_pixels(im if stripes is None else im - stripes, hot.mask, settings.repair_radius_px)

    def fix_stack(stack, stripes):
        out = np.empty(np.shape(stack), np.float32)  # filled frame by frame: no list of copies to stack
        for k, im in enumerate(stack):
            out[k] = fix(im, stripes)
        return out

    repaired = dataclasses.replace(
        data,
        actin=fix_stack(data.actin, actin_stripes),
        beads=fix_stack(data.beads, bead_stripes),
        rest=fix(data.rest, bead_stripes),
        blank=None if data.blank is None else fix(data.blank, actin_stripes),
    )
    return repaired, hot


def _stripes(
    sets: Sequence[Sequence[np.ndarray]], references: Sequence[np.ndarray], settings: PreprocessSettings
) -> np.ndarray | None:
    """The stripe pattern (rows, cols) to subtract, or None.

    Estimated apart from each set of frames (the bead frames, the actin
    frames) and from the reference images (the blank, with neither cell nor
    beads): a camera pattern is the same in all (correlation of the offsets
    above ``stripe_agreement``), rows or columns crowded with static beads
    or lined by the cell's edge are not. The offsets are the per-column
    (per-row) median of the reference's and the agreeing sets' estimates:
    a dense bead field (2 beads/um^2) blurs the bead frames' estimate
    (agreement 0.4 with a 3 ADU pattern), and the actin frames' then carries
    the pattern (0.93).
    """
    if not settings.stripes or not len(references) or not any(len(f) for f in sets):
        return None
    ref = stripe_offsets(references)[:2]
    estimates = [stripe_offsets(frames)[:2] for frames in sets if len(frames)]
    out, agreements = [], []
    for axis in (0, 1):
        agree = [
            np.corrcoef(e[axis], ref[axis])[0, 1] if np.std(e[axis]) > 0 and np.std(ref[axis]) > 0 else 0.0
            for e in estimates
        ]
        agreeing = [e[axis] for e, a in zip(estimates, agree) if a > settings.stripe_agreement]
        agreements.append(max(agree) if agree else 0.0)
        out.append(np.median([ref[axis]] + agreeing, axis=0) if agreeing else np.zeros_like(ref[axis]))
    col, row = out
    if not col.any() and not row.any():
        return None
    log.info(
        "camera stripes: column offsets SD %.2f (agreement %.2f), row offsets SD %.2f (%.2f)",
        np.std(col),
        agreements[0],
        np.std(row),
        agreements[1],
    )
    return (row[:, None] + col[None, :]).astype(np.float32)


def fixed_pattern_variance(
    frames: Sequence[np.ndarray],
    reference: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
    *,
    sigma_px: float = 2.0,
    margin_px: float = 10.0,
) -> tuple[float, float]:
    """Variance of a camera's static per-pixel offset, from images of one channel.

    Two images taken at different times share the camera's fixed pattern
    ``F`` but not their noise: at the pixels where nothing else is common to
    both (the background away from the cell), the mean product of their
    high-pass residuals ``r = I - G_sigma * I`` is the pattern's
    autocovariance through the filter. Its excess at lag 0 over its mean at
    lags of 1 px is ``c var(F)`` for a white (per-pixel) pattern, with ``c``
    the same excess for white noise through the filter, and is nearly zero
    for static structure smoother than a pixel (glow, illumination). The
    pairs are the reference (blank) with every frame, or without it every
    frame with the one half the stack later; the estimate is their mean and
    its standard error their scatter over the pairs. No estimate of the pattern itself is made:
    a pixel-by-pixel estimate carries the images' noise (a temporal median of
    15 frames: 1.25 sigma / sqrt(15), several times a 3 ADU pattern under
    dim actin), only its variance is needed (:func:`pipeline.stages.piv.actin_flow`).

    Parameters
    ----------
    frames : sequence of (rows, cols) arrays
        Images of the channel, in the camera's frame (not registered), ADU.
    reference : (rows, cols) array, optional
        An image of the channel without the cell (the blank), ADU.
    exclude : (rows, cols) bool array, optional
        Pixels to leave out (the cell in any frame, other objects); a band
        of ``margin_px`` around them goes too (their blurred edge).
    sigma_px : float
        High-pass scale (px): removes the illumination and the background's
        slow variations, which are common to the images too.
    margin_px : float
        Band around ``exclude`` left out (px).

    Returns
    -------
    (variance, standard error) : float
        ADU^2 (of the per-pixel pattern, before any filter). NaN when fewer
        than two pairs or no background pixels are available.
    """

    def residual(image):
        image = np.asarray(image, dtype=float)
        return image - gaussian_filter(image, sigma_px)

    n = len(frames)
    keep = np.ones(np.shape(frames[0]), bool)
    if exclude is not None:
        keep = ~ndi.binary_dilation(exclude, iterations=max(1, int(round(margin_px))))
    # keep off the border (the filter's edge handling)
    b = int(np.ceil(3 * sigma_px))
    keep[:b], keep[-b:], keep[:, :b], keep[:, -b:] = False, False, False, False
    if keep.sum() < 100:
        return float("nan"), float("nan")
    # One residual at a time (15 float64 frames of 2048^2 px are 0.5 GB), recomputed where needed:
    # the same sums, in the same order, as the mean of the stacked residuals.
    mean_res = residual(frames[0])
    for f in frames[1:]:
        mean_res += residual(f)
    mean_res /= n
    # static specks outside the excluded objects (debris) would dominate the
    # mean products: leave out pixels whose mean residual stands out
    keep &= ~ndi.binary_dilation(np.abs(mean_res) > 5 * _robust_sd(mean_res[keep]), iterations=2)
    # With a blank, only its pairs with the frames: whatever else is static in
    # the frames alone (debris, a neighbour's glow) is not in the blank.
    if reference is not None:
        ref = residual(reference)
        pairs = ((ref, f) for f in frames)
    else:
        half = n // 2
        pairs = zip(frames[: n - half], frames[half:])
    # the pixel-scale part: the excess of the products at lag 0 over those
    # at lag 1 px (a smooth static structure, e.g. out-of-focus glow, has
    # both alike), in units of the same for white noise through the filter
    h = _white_response(b, sigma_px)
    gain = float(np.sum(h * h) - np.mean([np.sum(h * np.roll(h, 1, axis=ax)) for ax in (0, 1)]))
    products = [
        _lag_excess(r1 if reference is not None else residual(r1), residual(r2), keep) / gain for r1, r2 in pairs
    ]
    if len(products) < 2:
        return float("nan"), float("nan")
    return float(np.mean(products)), float(np.std(products, ddof=1) / np.sqrt(len(products)))


def _white_response(b: int, sigma_px: float) -> np.ndarray:
    """The high-pass ``delta - G_sigma`` as a kernel (its response to a unit impulse)."""
    delta = np.zeros((8 * b + 1, 8 * b + 1))
    delta[4 * b, 4 * b] = 1.0
    return delta - ndi.gaussian_filter(delta, sigma_px)


def _lag_excess(r1: np.ndarray, r2: np.ndarray, keep: np.ndarray) -> float:
    """Mean product of two images at lag 0 minus the mean of their products at
    lags of 1 px along x and along y (both ways), over ``keep``."""
    k = keep[1:-1, 1:-1]
    c = r1[1:-1, 1:-1]
    lag0 = np.mean(c[k] * r2[1:-1, 1:-1][k])
    lag1 = np.mean(
        [
            np.mean(c[k] * r2[1 + dy : r2.shape[0] - 1 + dy, 1 + dx : r2.shape[1] - 1 + dx][k])
            for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0))
        ]
    )
    return float(lag0 - lag1)
