"""Cell segmentation on the actin channel: mask, contour, centre, major axis, length.

The cell is the bright component of the background-corrected, smoothed actin
image above a threshold chosen from the image (Otsu by default) that fits the
track best (or the largest), with its holes filled, then re-cut at the half
level between its interior and the background: globally, then locally along
its edge (so that a dim tapered tail or a part in a darker corner is not cut
short).  Its major axis is the principal axis of the mask's
second moments; its length ``L`` and centre ``c`` follow the paper's definition
``L = l+ - l-``, ``C = (l+ + l-) / 2`` where ``l-, l+`` are the two ends of the
cell along the axis: ``L`` is the extent of the mask contour projected on the
axis (not the ellipse-moment estimate ``4 sqrt(lambda_max)``, which is exact
only for an ellipse: +15% for a rectangle), and the
centre is the mid-point of those two ends (not the centroid, which moves towards
the wider end).  So the normalised axial coordinate ``x = 2 (s - c) / L`` spans
exactly [-1, 1] over the cell.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage as ndi
from skimage import filters, measure

from ..config import MaskSettings
from ..errors import AnalysisError, InputError, check_ndim
from ..numerics import bounding_box, coarse_gaussian_filter, gaussian_filter, gaussian_reach, grown_box

log = logging.getLogger(__name__)

_THRESHOLDS = {
    "otsu": filters.threshold_otsu,
    "li": filters.threshold_li,
    "triangle": filters.threshold_triangle,
}
#: The local means of the half-level re-cut are computed on blocks of radius / this many px
#: (:func:`pipeline.numerics.coarse_gaussian_filter`): 15 px means on 3 x 3 blocks.
_LOCAL_MEAN_BLOCKS = 5


@dataclass(frozen=True)
class CellMask:
    """The cell in one actin frame.

    Attributes
    ----------
    mask : ndarray of bool, shape (Y, X)
        The cell's pixels (holes filled).
    contour_xy : ndarray, shape (N, 2)
        Closed outer contour (x, y) in px, at the half level between the
        mask's inside and outside pixel centres (last point = first point).
    centre_xy : ndarray, shape (2,)
        Centre (x, y) in px: mid-point of the cell's two ends along the axis,
        on the axis line through the centroid.
    centroid_xy : ndarray, shape (2,)
        Area centroid (x, y) in px.
    axis_xy : ndarray, shape (2,)
        Unit vector (x, y) along the major axis.  Its sign is arbitrary but
        fixed by convention: pointing towards +x (towards +y when vertical).
    length_px : float
        L: extent of the contour along the axis (px).
    width_px : float
        Extent of the contour across the axis (px).
    area_px : int
        Number of mask pixels.
    threshold : float
        Threshold applied to the smoothed, background-corrected image.
    distractors : ndarray of bool, shape (Y, X), or None
        Other bright objects at least ``min_area_um2`` large that were not
        chosen as the cell (neighbour cells, debris off the track); they can
        deform the gel too, so the registration keeps away from them.
    """

    mask: np.ndarray
    contour_xy: np.ndarray
    centre_xy: np.ndarray
    centroid_xy: np.ndarray
    axis_xy: np.ndarray
    length_px: float
    width_px: float
    area_px: int
    threshold: float
    distractors: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def angle_deg(self) -> float:
        """Angle of the axis from +x towards +y (image y down), in (-90, 90]."""
        return float(np.degrees(np.arctan2(self.axis_xy[1], self.axis_xy[0])))


def axial_coordinate(points_xy: np.ndarray, cell: CellMask) -> np.ndarray:
    """Normalised axial coordinate ``x = 2 (s - c) / L`` of points.

    Parameters
    ----------
    points_xy : array_like, shape (N, 2)
        Points (x, y) in px.
    cell : CellMask
        The cell defining the axis, centre and length.

    Returns
    -------
    ndarray, shape (N,)
        Dimensionless; -1 and +1 are the cell's ends (points beyond them give
        ``|x| > 1``).
    """
    p = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    s = (p - cell.centre_xy) @ cell.axis_xy
    return 2.0 * s / cell.length_px


def _principal_axis(pts: np.ndarray, w: np.ndarray) -> np.ndarray:
    c = np.average(pts, axis=0, weights=w)
    cov = np.cov((pts - c).T, aweights=w)
    evals, evecs = np.linalg.eigh(cov)
    return evecs[:, np.argmax(evals)]


def _sign_convention(axis: np.ndarray) -> np.ndarray:
    """Point the axis towards +x (towards +y when vertical)."""
    if axis[0] < -1e-12 or (abs(axis[0]) <= 1e-12 and axis[1] < 0):
        return -axis
    return axis


def _midline(s: np.ndarray, t: np.ndarray, slice_px: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Median lateral position ``t`` of the pixels in slices along ``s``."""
    k = np.floor((s - s.min()) / slice_px).astype(int)
    # by slice, and by t within a slice: every slice's median is then read off its middle
    order = np.lexsort((t, k))
    k, s, t = k[order], s[order], t[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    counts = np.diff(np.r_[starts, len(k)])
    sm = np.add.reduceat(s, starts) / counts
    lo, hi = starts + (counts - 1) // 2, starts + counts // 2
    tm = np.where(lo == hi, t[lo], 0.5 * (t[lo] + t[hi]))
    return sm, tm


def track_strip(
    points_xy: np.ndarray,
    track_width_px: float,
    *,
    weights: np.ndarray | None = None,
    angle_deg: float | None = None,
    iterations: int = 3,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The track's centre line through a set of pixels, and the weight of
    those inside the strip of the track's width around it.

    The axis starts as the principal axis of the pixels; then the centre
    line is fitted to the cell's midline (the median lateral position of
    the pixels in 2 px slices along the axis) by Siegel's repeated-median
    regression (``scipy.stats.siegelslopes``, breakdown point 50 %): a
    lamellipodium wider than the track on one side of the front, a tail or a
    wavy edge shift the midline over a minority of the slices and do not
    tilt the line, which they do to the principal axis (by ~1.5 degrees for
    a one-sided lamellipodium on a test cell).

    Parameters
    ----------
    points_xy : ndarray, shape (N, 2)
        Pixel centres (x, y), px.
    track_width_px : float
        Width delta of the track (px).
    weights : ndarray, shape (N,), optional
        Weight of every pixel (e.g. in how many frames it is in the cell):
        the midline is fitted to the pixels of at least half the largest
        weight, the strip's content counts the weights.
    angle_deg : float, optional
        The track's direction, if known (from +x towards +y, image y down):
        only the line's position is then fitted.
    iterations : int
        Re-fits of the midline in the frame of the previous line.

    Returns
    -------
    axis : ndarray, shape (2,)
        Unit vector along the track (sign: towards +x).
    point : ndarray, shape (2,)
        A point of the strip's centre line (x, y), px.
    inside : float
        Weight inside the strip.
    """
    from scipy.stats import siegelslopes

    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    w = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=float)
    core = pts[w >= 0.5 * w.max()]
    if angle_deg is not None:
        th = np.radians(angle_deg)
        axis = np.array([np.cos(th), np.sin(th)])
    else:
        axis = _principal_axis(pts, w) if len(pts) > 2 else np.array([1.0, 0.0])
    point = np.average(pts, axis=0, weights=w)
    for _ in range(max(1, iterations)):
        normal = np.array([-axis[1], axis[0]])
        sm, tm = _midline((core - point) @ axis, (core - point) @ normal)
        if angle_deg is None and len(sm) >= 3:
            slope, intercept = siegelslopes(tm, sm)
        else:
            slope, intercept = 0.0, float(np.median(tm))
        point = point + intercept * normal
        axis = (axis + slope * normal) / np.hypot(1.0, slope)
        if abs(slope) < 1e-6:
            break
    normal = np.array([-axis[1], axis[0]])
    inside = np.abs((pts - point) @ normal) <= 0.5 * max(float(track_width_px), 1.0)
    return _sign_convention(axis), point, float(w[inside].sum())


def _track_score(
    labels: np.ndarray,
    label: int,
    track_width_px: float | None,
    angle_deg: float | None,
    box: tuple[slice, slice] | None = None,
) -> float:
    """How much a component looks like a cell on the track: its area inside
    the best strip of the track's width times the fraction of its area there
    (a round neighbour as long as the cell scores a third of it); its area
    without the track width. ``box``: the component's bounding box
    (``ndimage.find_objects``), where it is looked for."""
    box = box or (slice(None), slice(None))
    yy, xx = np.nonzero(labels[box] == label)
    if track_width_px is None:
        return float(len(yy))
    yy, xx = yy + (box[0].start or 0), xx + (box[1].start or 0)
    _, _, inside = track_strip(np.column_stack([xx, yy]), track_width_px, angle_deg=angle_deg, iterations=1)
    return inside * inside / len(yy)


def _filled(component: np.ndarray, box: tuple[slice, slice]) -> np.ndarray:
    """``ndimage.binary_fill_holes`` of a component lying in ``box``, computed
    in the box grown by one pixel (the same result: the background outside a
    box is connected to the image border) at the cost of the box."""
    out = np.zeros(component.shape, bool)
    box = grown_box(box, 1, component.shape)
    out[box] = _fill_holes(component[box])
    return out


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """``ndimage.binary_fill_holes(mask)``: the background components (4-connected, its default
    structure) that do not touch the image border are filled. One labelling instead of scipy's
    dilation from the border repeated until it stops (once per pixel of the longest path)."""
    labels, n = ndi.label(~mask)
    if n == 0:
        return mask.copy()
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    hole = np.ones(n + 1, bool)
    hole[edge] = False
    hole[0] = False
    return mask | hole[labels]


def _distance(mask: np.ndarray) -> np.ndarray:
    """``ndimage.distance_transform_edt(mask)`` (px, float64) by OpenCV's exact Euclidean transform.

    OpenCV returns float32 square roots of the integer squared distances; those integers are
    recovered by rounding the squares (exact below ~2000 px) and their float64 square roots are
    scipy's values bit for bit. scipy's when ``mask`` has no background pixel (OpenCV then
    measures to its own large constant)."""
    import cv2

    if mask.all():
        return ndi.distance_transform_edt(mask)
    d = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.sqrt(np.rint(np.square(d, dtype=np.float64)))


def _background_corrected(image: np.ndarray, blank: np.ndarray | None) -> np.ndarray:
    img = np.asarray(image, dtype=float)
    if blank is None:
        # The cell covers a minority of the field: the median is background.
        return img - np.median(img)
    blank = np.asarray(blank, dtype=float)
    if blank.shape != img.shape:
        raise InputError(f"the actin blank image has shape {blank.shape}, the actin frame {img.shape}")
    # The blank (the field without the cell) carries the uneven background;
    # scale it to this frame's background level (exposure/bleaching may differ)
    # using the medians, which the cell does not move much.
    mb = np.median(blank)
    scale = np.median(img) / mb if mb > 0 else 1.0
    return img - scale * blank


def _width_profile(mask: np.ndarray, centre: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Number of mask pixels per 1 px slice along the axis (px)."""
    yy, xx = np.nonzero(mask)
    s = (np.column_stack([xx, yy]) - centre) @ axis
    edges = np.arange(np.floor(s.min()), np.ceil(s.max()) + 1.0)
    if len(edges) < 2:
        return np.zeros(1)
    counts, _ = np.histogram(s, bins=edges)
    return counts.astype(float)


def _min_neck_ratio(width: np.ndarray, smooth_px: float) -> float:
    """Smallest ratio between the width at a point and the smaller of the
    widest parts on its two sides (1: no neck)."""
    if len(width) < 5:
        return 1.0
    w = ndi.gaussian_filter1d(width, max(smooth_px, 1.0), mode="constant")
    left = np.maximum.accumulate(w)
    right = np.maximum.accumulate(w[::-1])[::-1]
    ref = np.minimum(left, right)
    ok = ref > 0.5 * w.max()  # only necks between two substantial parts
    if not ok.any():
        return 1.0
    return float(np.min(w[ok] / ref[ok]))


def _edge_band(sigma_px: float) -> float:
    """Width (px) beyond the blur of an edge smoothed by a Gaussian of ``sigma_px``."""
    return max(2.0, 2.0 * sigma_px)


def _refine_half_level(smooth, mask, sigma, threshold):
    """Re-cut the cell at the half level between its interior and the
    surrounding background.

    A data-driven threshold (Otsu's) can fall anywhere between the two
    classes, moving the blurred edge, and hence L, by up to about one blur
    width per end (+1-2% of L measured); the half level is where a symmetric
    blur leaves a straight edge, i.e. the boundary ``l-, l+`` itself.
    """
    band = _edge_band(sigma)
    # Nothing farther than 3 bands from the cell is used: the distances are
    # computed in the mask's box grown by that much (exactly the same values
    # there as on the whole frame, at a fraction of the cost).
    box = bounding_box(mask, int(np.ceil(3 * band)) + 2)
    m = mask[box]
    d_in = _distance(m)
    d_out = _distance(~m)
    inner = d_in > band
    ring = (d_out > band) & (d_out <= 3 * band)
    if not inner.any() or not ring.any():
        return mask, threshold
    level = 0.5 * (np.median(smooth[box][inner]) + np.median(smooth[box][ring]))
    labels, n = ndi.label(smooth > level)
    ids = labels[mask & (labels > 0)]
    if not ids.size:
        return mask, threshold
    chosen = int(np.bincount(ids).argmax())
    cbox = ndi.find_objects(labels, max_label=chosen)[chosen - 1]
    # A much lower level can merge a neighbour into the cell: keep Otsu's cut
    # if the refined mask grew beyond a blur-wide band around it (a component
    # leaving the box is more than 3 bands away).
    outside = any(c.start < b.start or c.stop > b.stop for c, b in zip(cbox, box))
    if outside:
        log.debug("half-level refinement merged a neighbour; keeping the %s threshold", "first")
        return mask, threshold
    refined = _filled(labels == chosen, cbox)
    if (refined[box] & (d_out > 2 * band)).any():
        log.debug("half-level refinement merged a neighbour; keeping the %s threshold", "first")
        return mask, threshold
    # One level for a cell of uneven brightness (a rear a third of its front)
    # can cut the cell itself: the re-cut may move the edge within its blur only.
    if (m & ~refined[box] & inner).any():
        log.debug("half-level refinement cut into the cell; keeping the first threshold")
        return mask, threshold
    return refined, float(level)


def _local_half_level(corrected, mask, sigma_px, radius_px, iterations=2):
    """Re-cut the cell at the half level between its interior and the
    background *next to each part of its edge*.

    One level for the whole cell cuts a dim part short: a tapered tail
    (narrower than the smoothing, and with less out-of-focus glow than the
    body), a part in a darker corner of uneven illumination. Here the
    interior and background levels are Gaussian-weighted local means
    (``radius_px``) of the interior beyond the blur band and of a ring
    outside it, on the image smoothed at ``sigma_px`` (finer than the
    detection's smoothing, so that a narrow tail keeps its plateau); the cell
    is re-cut where the image crosses their mean, within three blur bands of
    the previous edge (it cannot grow into a neighbour farther away), twice.
    Returns the new mask (the input's when a re-cut loses the cell).
    """
    band = _edge_band(sigma_px)
    # Nothing farther from the cell than the re-cuts can move its edge (3
    # bands each) plus the reach of the two Gaussian filters is used: all is
    # computed in the mask's box grown by that much (exactly the same values
    # there as on the whole frame, at a fraction of the cost).
    reach = iterations * int(np.ceil(3 * band)) + gaussian_reach(radius_px) + gaussian_reach(sigma_px) + 2
    box = bounding_box(mask, reach)
    out = np.zeros_like(mask)
    out[box] = _local_recut(corrected[box], mask[box], sigma_px, radius_px, band, iterations)
    return out


def _local_recut(corrected, mask, sigma_px, radius_px, band, iterations):
    """The re-cuts of :func:`_local_half_level` on a crop around the cell."""
    smooth = gaussian_filter(corrected, sigma_px) if sigma_px > 0 else corrected
    # the local means are wide (radius_px, ~15 px): computed on blocks a fifth of it, they move
    # an edge by a pixel here and there, at a ninth of the cost of the full-resolution filter
    factor = max(1, int(radius_px // _LOCAL_MEAN_BLOCKS))

    def local_mean(where):
        weight = coarse_gaussian_filter(where.astype(float), radius_px, factor)
        return coarse_gaussian_filter(smooth * where, radius_px, factor) / np.maximum(weight, 1e-12), weight > 1e-3

    for _ in range(iterations):
        d_in = _distance(mask)
        d_out = _distance(~mask)
        (inside, ok_in), (outside, ok_out) = local_mean(d_in > band), local_mean((d_out > band) & (d_out <= 3 * band))
        candidate = (smooth > 0.5 * (inside + outside)) & ok_in & ok_out & (d_out <= 3 * band)
        labels, _ = ndi.label(candidate)
        ids = labels[mask & (labels > 0)]
        if not ids.size:
            log.debug("local half-level refinement lost the cell; keeping the global level")
            return mask
        mask = _fill_holes(labels == np.bincount(ids).argmax())
    return mask


def _smoothed(image, blank, sigma_px):
    """The background-corrected frame and its smoothed copy: ``(corrected, smooth)``."""
    corrected = _background_corrected(image, blank)
    smooth = gaussian_filter(corrected, sigma_px) if sigma_px > 0 else corrected
    if np.ptp(smooth) <= 0:
        raise AnalysisError("no cell in the actin frame: the image is uniform")
    return corrected, smooth


def _split_contrast(values: np.ndarray, threshold: float) -> float:
    """How far the pixels above a threshold lie above those below it, in SDs of the latter."""
    above = values > threshold
    bg = values[~above]
    return float((values[above].mean() - bg.mean()) / max(bg.std(), 1e-12 * np.ptp(values)))


def _components(smooth, threshold, min_area_px):
    """The components above a threshold and the labels of those at least the minimum area."""
    labels, n = ndi.label(smooth > threshold)
    areas = np.bincount(labels.ravel())[1:] if n else np.zeros(0, int)
    return labels, np.flatnonzero(areas >= min_area_px) + 1, areas


def _bright_components(smooth, settings: MaskSettings, pixel_size_um: float):
    """Threshold, contrast test and the components at least the minimum area: ``(labels, candidates, threshold)``."""
    threshold = float(_THRESHOLDS[settings.threshold](smooth))
    # A threshold always splits the image; a cell is a bright region well
    # separated from the background (smoothed pure noise splits at ~3 SDs).
    contrast = _split_contrast(smooth, threshold)
    if contrast < settings.min_contrast:
        raise AnalysisError(
            f"no cell in the actin frame: the bright region is only {contrast:.1f} background SDs "
            f"above the background (min_contrast {settings.min_contrast:g})"
        )
    labels, candidates, areas = _components(smooth, threshold, settings.min_area_um2 / pixel_size_um**2)
    if not len(candidates):
        largest = areas.max() * pixel_size_um**2 if len(areas) else 0.0
        raise AnalysisError(
            f"no cell in the actin frame: the largest bright component is {largest:.0f} um^2, "
            f"below the minimum cell area {settings.min_area_um2:g} um^2"
        )
    return labels, candidates, threshold


def _choose_cell(labels, candidates, settings: MaskSettings, pixel_size_um, width_px, angle_deg) -> int:
    """The label of the cell among the candidate components (:func:`_track_score`); ambiguity is an error."""
    boxes = ndi.find_objects(labels)
    scores = np.array([_track_score(labels, k, width_px, angle_deg, boxes[k - 1]) for k in candidates])
    order = np.argsort(scores)[::-1]
    if len(candidates) > 1:
        second = scores[order[1]]
        limit = settings.max_second_fraction if width_px is None else settings.max_second_score
        if second >= limit * scores[order[0]]:
            what = "areas" if width_px is None else "track scores (area in a track-wide strip x its fraction)"
            raise AnalysisError(
                f"several cells in the actin frame: components with {what} of "
                f"{scores[order[0]] * pixel_size_um**2:.0f} and {second * pixel_size_um**2:.0f} um^2 (the second is "
                f"more than {limit:g} of the first); crop the images around one cell"
            )
        log.debug("ignoring %d other bright components", len(candidates) - 1)
    return int(candidates[order[0]])


def _dimmer_cell(smooth, threshold, labels, chosen, settings: MaskSettings, pixel_size_um, width_px, angle_deg):
    """The cell looked for again below the threshold: ``(labels, candidates, threshold, label)`` or None.

    A neighbour brighter than the cell (expression levels differ from cell
    to cell) makes a global threshold split that neighbour from everything
    else, and the cell falls below it, whole or in part. Below the threshold
    the same method splits again; if that split is a real one (its contrast
    test passes among the pixels below), the components above the lower
    threshold are scored as before. The lower threshold is kept when the
    best of them is another object than the first choice, or the first
    choice grown beyond the blur of its edge (more than the rim that a lower
    cut of the same edge adds); an ambiguous choice there keeps the first.
    """
    below = smooth[smooth <= threshold]
    if not settings.dim_cells or below.size < 2 or np.ptp(below) <= 0:
        return None
    lower = float(_THRESHOLDS[settings.threshold](below))
    if _split_contrast(below, lower) < settings.min_contrast:
        return None
    low_labels, candidates, _ = _components(smooth, lower, settings.min_area_um2 / pixel_size_um**2)
    try:
        best = _choose_cell(low_labels, candidates, settings, pixel_size_um, width_px, angle_deg)
    except AnalysisError:
        return None
    first = labels == chosen
    grown = low_labels == best
    if (grown & first).any():
        band = 2 * _edge_band(settings.smoothing_um / pixel_size_um)  # as _refine_half_level's neighbour test
        box = bounding_box(grown, 1)
        if not (_distance(~first[box]) > band)[grown[box]].any():
            return None
    log.debug("a brighter object hid the cell: threshold %.4g -> %.4g", threshold, lower)
    return low_labels, candidates, lower, best


def _outline(mask, track_angle_deg):
    """Contour, centroid, axis, length, width and centre of a mask (px)."""
    yy, xx = np.nonzero(mask)
    pts = np.column_stack([xx, yy]).astype(float)
    centroid = pts.mean(axis=0)
    if track_angle_deg is None:
        axis = _principal_axis(pts, np.ones(len(pts)))
    else:
        axis = np.array([np.cos(np.radians(track_angle_deg)), np.sin(np.radians(track_angle_deg))])
    # Fixed sign convention (the physics, v = v1 x, does not depend on it).
    axis = _sign_convention(axis)
    normal = np.array([-axis[1], axis[0]])
    # Outer contour at the half level between inside and outside pixel centres;
    # padding keeps it closed (the mask does not touch the border anyway).
    # (in the mask's box grown by a pixel: the same contour, shifted)
    r0, c0 = yy.min() - 1, xx.min() - 1
    crop = np.pad(mask, 1)[r0 + 1 : yy.max() + 3, c0 + 1 : xx.max() + 3]
    contours = measure.find_contours(crop.astype(float), 0.5)
    contour = max(contours, key=len)[:, ::-1] + np.array([c0, r0], float)  # (row, col) -> (x, y), undo crop
    s = (contour - centroid) @ axis
    t = (contour - centroid) @ normal
    centre = centroid + 0.5 * (s.max() + s.min()) * axis
    return contour, centroid, axis, float(s.max() - s.min()), float(t.max() - t.min()), centre


def working_binning(pixel_size_um: float, settings: MaskSettings = MaskSettings()) -> int:
    """The binning (n x n pixels) at which a frame is segmented: 1, or the largest n that keeps the binned
    pixel at most ``settings.working_pixel_um``.

    Every length of the segmentation is in um (smoothing 0.4-1 um, the local
    levels' 3 um), so on a finely sampled frame its filters span ever more
    pixels: the cost per frame grows as 1 / pixel_size^3 while the mask, cut
    at a half level of a smoothed image, gains nothing from pixels much finer
    than its smoothing.

    Examples
    --------
    >>> working_binning(0.2), working_binning(0.15), working_binning(0.075), working_binning(0.0375)
    (1, 1, 2, 4)
    """
    if not settings.working_pixel_um:
        return 1
    return max(1, int(np.floor(settings.working_pixel_um / pixel_size_um + 1e-9)))


def _cell_pixels(image, blank, pixel_size_um, settings: MaskSettings, track_width_um, track_angle_deg):
    """The cell's pixels, the other candidate objects' (or None) and the threshold: ``(mask, others, threshold)``."""
    sigma = settings.smoothing_um / pixel_size_um
    corrected, smooth = _smoothed(image, blank, sigma)
    labels, candidates, threshold = _bright_components(smooth, settings, pixel_size_um)
    width_px = track_width_um / pixel_size_um if (track_width_um and settings.choose_by_track) else None
    chosen = _choose_cell(labels, candidates, settings, pixel_size_um, width_px, track_angle_deg)
    dimmer = _dimmer_cell(smooth, threshold, labels, chosen, settings, pixel_size_um, width_px, track_angle_deg)
    if dimmer is not None:
        labels, candidates, threshold, chosen = dimmer
    mask = _filled(labels == chosen, ndi.find_objects(labels)[chosen - 1])
    if settings.half_level:
        mask, threshold = _refine_half_level(smooth, mask, sigma, threshold)
    if settings.local_level:
        mask = _local_half_level(
            corrected, mask, settings.edge_smoothing_um / pixel_size_um, settings.local_level_radius_um / pixel_size_um
        )
    others = np.isin(labels, candidates[candidates != chosen]) & ~mask if len(candidates) > 1 else None
    return mask, others, threshold


def segment_cell(
    image: np.ndarray,
    *,
    blank: np.ndarray | None = None,
    pixel_size_um: float,
    settings: MaskSettings = MaskSettings(),
    track_width_um: float | None = None,
    track_angle_deg: float | None = None,
) -> CellMask:
    """Segment the cell in one actin frame.

    Parameters
    ----------
    image : ndarray, shape (Y, X)
        Actin-GFP frame (any dtype; background-corrected here).
    blank : ndarray, shape (Y, X), optional
        Actin image of the same field without the cell: subtracted (scaled to
        the frame's median) as the background.
    pixel_size_um : float
        Pixel size (um), to convert the settings' lengths and areas.
    settings : MaskSettings
        Smoothing, threshold method, minimum area, ambiguity tests.
    track_width_um : float, optional
        Width of the track (um): among the bright components the cell is the
        one that fills a strip of that width best (:func:`_track_score`), not
        merely the largest, so a neighbour cell or debris off the track is
        ignored (``settings.choose_by_track``).
    track_angle_deg : float, optional
        The track's direction, if known (from +x towards +y, image y down).

    Returns
    -------
    CellMask

    Raises
    ------
    AnalysisError
        No component above the minimum area (no cell); another component that
        scores nearly as well (several cells); a neck along the axis (touching cells);
        the cell touching the image border (cut cell).
    """
    image = check_ndim(image, 2, "an actin frame")
    factor = working_binning(pixel_size_um, settings)
    if factor > 1:  # oversampled: segmented binned (no precision lost, see working_binning), then unbinned
        if blank is not None and np.shape(blank) != image.shape:
            raise InputError(f"the actin blank image has shape {np.shape(blank)}, the actin frame {image.shape}")
        coarse_blank = None if blank is None else _binned(blank, factor)
        mask, others, threshold = _cell_pixels(
            _binned(image, factor), coarse_blank, pixel_size_um * factor, settings, track_width_um, track_angle_deg
        )
        mask = _unbinned(mask, factor, image.shape)
        others = None if others is None else _unbinned(others, factor, image.shape)
    else:
        mask, others, threshold = _cell_pixels(image, blank, pixel_size_um, settings, track_width_um, track_angle_deg)
    if mask[0, :].any() or mask[-1, :].any() or mask[:, 0].any() or mask[:, -1].any():
        raise AnalysisError("the cell is cut by the image border: its mask touches the edge of the frame")
    contour, centroid, axis, length, width, centre = _outline(mask, track_angle_deg)
    if settings.min_neck_ratio is not None:
        # 2 px smoothing of the profile: removes the pixelisation of an oblique
        # edge without filling a neck.
        ratio = _min_neck_ratio(_width_profile(mask, centre, axis), 2.0)
        if ratio < settings.min_neck_ratio:
            raise AnalysisError(
                f"several touching cells in the actin frame: the mask narrows to {ratio:.2f} of its "
                f"width between two wide parts (below min_neck_ratio {settings.min_neck_ratio:g})"
            )
    return CellMask(
        mask=mask,
        contour_xy=contour,
        centre_xy=centre,
        centroid_xy=centroid,
        axis_xy=axis,
        length_px=length,
        width_px=width,
        area_px=int(mask.sum()),
        threshold=threshold,
        distractors=others,
    )


def on_axis(cell: CellMask, axis: np.ndarray, point: np.ndarray | None = None) -> CellMask:
    """The cell measured along a given axis: centre, length and width anew.

    Parameters
    ----------
    cell : CellMask
    axis : ndarray, shape (2,)
        Unit vector (x, y) along the track.
    point : ndarray, shape (2,), optional
        A point of the track's centre line (x, y) px: the centre is put on
        it (so the lateral offset of a bead from the centre is its offset
        from the track's centre line); default the cell's centroid.
    """
    axis = _sign_convention(np.asarray(axis, dtype=float) / np.linalg.norm(axis))
    normal = np.array([-axis[1], axis[0]])
    origin = cell.centroid_xy if point is None else np.asarray(point, dtype=float)
    s = (cell.contour_xy - origin) @ axis
    t = (cell.contour_xy - origin) @ normal
    return dataclasses.replace(
        cell,
        axis_xy=axis,
        centre_xy=origin + 0.5 * (s.max() + s.min()) * axis,
        length_px=float(s.max() - s.min()),
        width_px=float(t.max() - t.min()),
    )


def sequence_track(cells: list[CellMask], track_width_px: float, angle_deg: float | None = None):
    """The track's axis and centre line, once for a whole sequence.

    From the pixels of all frames' masks pooled (weight: the frames a pixel
    is in), by :func:`track_strip`: the outline's frame-to-frame changes
    (protrusions, a wavy edge, a tail) do not tilt it, and all frames share
    one axis. Returns ``(axis, point)`` as :func:`track_strip`.
    """
    count = np.sum([c.mask for c in cells], axis=0)
    yy, xx = np.nonzero(count)
    axis, point, _ = track_strip(np.column_stack([xx, yy]), track_width_px, weights=count[yy, xx], angle_deg=angle_deg)
    return axis, point


def _binned(image: np.ndarray, factor: int) -> np.ndarray:
    """Mean of ``factor`` x ``factor`` pixel blocks (the last partial rows and columns dropped)."""
    h, w = (np.asarray(image.shape) // factor) * factor
    return (
        np.asarray(image[:h, :w], dtype=np.float32).reshape(h // factor, factor, w // factor, factor).mean(axis=(1, 3))
    )


def _unbinned(mask: np.ndarray, factor: int, shape) -> np.ndarray:
    """A mask of binned pixels back on the full grid (the dropped edge copies its neighbour)."""
    full = np.repeat(np.repeat(mask, factor, axis=0), factor, axis=1)
    return np.pad(full, [(0, n - m) for n, m in zip(shape, full.shape)], mode="edge")


def footprint(
    stack: np.ndarray,
    *,
    blank: np.ndarray | None = None,
    pixel_size_um: float,
    settings: MaskSettings = MaskSettings(),
    track_width_um: float | None = None,
    track_angle_deg: float | None = None,
    factor: int = 2,
) -> np.ndarray:
    """Pixels covered by the cell or another bright object (neighbour cell,
    debris) in any frame of an actin stack (bool, frame shape).

    For the registration's exclusion zone, which is dilated by a far-field
    margin of ~15 um: a pixel of precision is not needed, so each frame is
    segmented (:func:`segment_cell`) binned ``factor`` x ``factor``, at
    ``1 / factor**2`` of the pixels; a frame whose binned segmentation fails
    is segmented at full resolution (and raises as :func:`segment_stack`).
    """
    stack = check_ndim(stack, 3, "an actin stack")
    shape = stack.shape[1:]
    kw = dict(settings=settings, track_width_um=track_width_um, track_angle_deg=track_angle_deg)
    coarse_blank = None if blank is None or factor == 1 else _binned(blank, factor)
    out = np.zeros(shape, bool)
    for k, frame in enumerate(stack):
        try:
            if factor == 1:
                raise AnalysisError("full resolution asked for")
            cell = segment_cell(_binned(frame, factor), blank=coarse_blank, pixel_size_um=pixel_size_um * factor, **kw)
            covered = _unbinned(cell.mask if cell.distractors is None else cell.mask | cell.distractors, factor, shape)
        except AnalysisError:
            try:
                cell = segment_cell(frame, blank=blank, pixel_size_um=pixel_size_um, **kw)
            except AnalysisError as exc:
                raise AnalysisError(f"actin frame {k}: {exc}") from exc
            covered = cell.mask if cell.distractors is None else cell.mask | cell.distractors
        out |= covered
    return out


def segment_stack(
    stack: np.ndarray,
    *,
    blank: np.ndarray | None = None,
    pixel_size_um: float,
    settings: MaskSettings = MaskSettings(),
    track_width_um: float | None = None,
    track_angle_deg: float | None = None,
) -> list[CellMask]:
    """Segment the cell in every frame of an actin stack (T, Y, X).

    With ``track_width_um`` the cell is chosen by its fit to the track
    (:func:`segment_cell`) and, with ``settings.sequence_axis``, every frame
    is measured along one axis and centre line of the track for the whole
    sequence (:func:`sequence_track`; ``track_angle_deg`` if known).

    Raises
    ------
    AnalysisError
        As :func:`segment_cell`, the message naming the frame.
    """
    stack = check_ndim(stack, 3, "an actin stack")
    cells = []
    for k, frame in enumerate(stack):
        try:
            cells.append(
                segment_cell(
                    frame,
                    blank=blank,
                    pixel_size_um=pixel_size_um,
                    settings=settings,
                    track_width_um=track_width_um,
                    track_angle_deg=track_angle_deg,
                )
            )
        except AnalysisError as exc:
            raise AnalysisError(f"actin frame {k}: {exc}") from exc
    if track_width_um and settings.sequence_axis:
        axis, point = sequence_track(cells, track_width_um / pixel_size_um, track_angle_deg)
        cells = [on_axis(c, axis, point) for c in cells]
    return cells
