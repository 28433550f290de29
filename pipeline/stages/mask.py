"""Cell segmentation on the actin channel: mask, contour, centre, major axis, length.

The cell is the largest bright component of the background-corrected,
smoothed actin image above a threshold chosen from the image (Otsu by default),
with its holes filled.  Its major axis is the principal axis of the mask's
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

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage as ndi
from skimage import filters, measure

from ..config import MaskSettings
from ..errors import AnalysisError, InputError, check_ndim

log = logging.getLogger(__name__)

_THRESHOLDS = {
    "otsu": filters.threshold_otsu,
    "li": filters.threshold_li,
    "triangle": filters.threshold_triangle,
}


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


def _background_corrected(image: np.ndarray, blank: np.ndarray | None) -> np.ndarray:
    img = np.asarray(image, dtype=float)
    if blank is None:
        # The cell covers a minority of the field: the median is background.
        return img - np.median(img)
    blank = np.asarray(blank, dtype=float)
    if blank.shape != img.shape:
        raise InputError(
            f"the actin blank image has shape {blank.shape}, the actin frame {img.shape}"
        )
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


def _refine_half_level(smooth, mask, sigma, threshold):
    """Re-cut the cell at the half level between its interior and the
    surrounding background.

    A data-driven threshold (Otsu's) can fall anywhere between the two
    classes, moving the blurred edge, and hence L, by up to about one blur
    width per end (+1-2% of L measured); the half level is where a symmetric
    blur leaves a straight edge, i.e. the boundary ``l-, l+`` itself.
    """
    band = max(2.0, 2.0 * sigma)  # beyond the blur of the edge
    d_in = ndi.distance_transform_edt(mask)
    d_out = ndi.distance_transform_edt(~mask)
    inner = d_in > band
    ring = (d_out > band) & (d_out <= 3 * band)
    if not inner.any() or not ring.any():
        return mask, threshold
    level = 0.5 * (np.median(smooth[inner]) + np.median(smooth[ring]))
    labels, n = ndi.label(smooth > level)
    ids = labels[mask & (labels > 0)]
    if not ids.size:
        return mask, threshold
    refined = ndi.binary_fill_holes(labels == np.bincount(ids).argmax())
    # A much lower level can merge a neighbour into the cell: keep Otsu's cut
    # if the refined mask grew beyond a blur-wide band around it.
    if (refined & (d_out > 2 * band)).any():
        log.debug("half-level refinement merged a neighbour; keeping the %s threshold", "first")
        return mask, threshold
    return refined, float(level)


def segment_cell(
    image: np.ndarray,
    *,
    blank: np.ndarray | None = None,
    pixel_size_um: float,
    settings: MaskSettings = MaskSettings(),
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

    Returns
    -------
    CellMask

    Raises
    ------
    AnalysisError
        No component above the minimum area (no cell); another component of
        similar size (several cells); a neck along the axis (touching cells);
        the cell touching the image border (cut cell).
    """
    image = check_ndim(image, 2, "an actin frame")
    corrected = _background_corrected(image, blank)
    sigma = settings.smoothing_um / pixel_size_um
    smooth = ndi.gaussian_filter(corrected, sigma) if sigma > 0 else corrected
    if np.ptp(smooth) <= 0:
        raise AnalysisError("no cell in the actin frame: the image is uniform")
    threshold = float(_THRESHOLDS[settings.threshold](smooth))
    above = smooth > threshold
    # A threshold always splits the image; a cell is a bright region well
    # separated from the background (smoothed pure noise splits at ~3 SDs).
    bg = smooth[~above]
    contrast = (smooth[above].mean() - bg.mean()) / max(bg.std(), 1e-12 * np.ptp(smooth))
    if contrast < settings.min_contrast:
        raise AnalysisError(
            f"no cell in the actin frame: the bright region is only {contrast:.1f} background SDs "
            f"above the background (min_contrast {settings.min_contrast:g})"
        )
    labels, n = ndi.label(above)
    min_area_px = settings.min_area_um2 / pixel_size_um**2
    areas = np.bincount(labels.ravel())[1:] if n else np.zeros(0, int)
    order = np.argsort(areas)[::-1]
    if n == 0 or areas[order[0]] < min_area_px:
        largest = 0.0 if n == 0 else areas[order[0]] * pixel_size_um**2
        raise AnalysisError(
            f"no cell in the actin frame: the largest bright component is {largest:.0f} um^2, "
            f"below the minimum cell area {settings.min_area_um2:g} um^2"
        )
    if n > 1:
        second = areas[order[1]]
        if second >= max(min_area_px, settings.max_second_fraction * areas[order[0]]):
            raise AnalysisError(
                f"several cells in the actin frame: components of {areas[order[0]] * pixel_size_um**2:.0f}"
                f" and {second * pixel_size_um**2:.0f} um^2 (the second is more than "
                f"{settings.max_second_fraction:g} of the first); crop the images around one cell"
            )
        log.debug("ignoring %d smaller bright components", n - 1)
    mask = ndi.binary_fill_holes(labels == order[0] + 1)
    if settings.half_level:
        mask, threshold = _refine_half_level(smooth, mask, sigma, threshold)

    if mask[0, :].any() or mask[-1, :].any() or mask[:, 0].any() or mask[:, -1].any():
        raise AnalysisError("the cell is cut by the image border: its mask touches the edge of the frame")

    yy, xx = np.nonzero(mask)
    pts = np.column_stack([xx, yy]).astype(float)
    centroid = pts.mean(axis=0)
    cov = np.cov((pts - centroid).T)
    evals, evecs = np.linalg.eigh(cov)
    axis = evecs[:, np.argmax(evals)]
    # Fixed sign convention (the physics, v = v1 x, does not depend on it).
    if axis[0] < -1e-12 or (abs(axis[0]) <= 1e-12 and axis[1] < 0):
        axis = -axis
    normal = np.array([-axis[1], axis[0]])

    # Outer contour at the half level between inside and outside pixel centres;
    # padding keeps it closed (the mask does not touch the border anyway).
    contours = measure.find_contours(np.pad(mask, 1).astype(float), 0.5)
    contour = max(contours, key=len)[:, ::-1] - 1.0  # (row, col) -> (x, y), undo pad
    s = (contour - centroid) @ axis
    t = (contour - centroid) @ normal
    length = float(s.max() - s.min())
    width = float(t.max() - t.min())
    centre = centroid + 0.5 * (s.max() + s.min()) * axis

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
    )


def segment_stack(
    stack: np.ndarray,
    *,
    blank: np.ndarray | None = None,
    pixel_size_um: float,
    settings: MaskSettings = MaskSettings(),
) -> list[CellMask]:
    """Segment the cell in every frame of an actin stack (T, Y, X).

    Raises
    ------
    AnalysisError
        As :func:`segment_cell`, the message naming the frame.
    """
    stack = check_ndim(stack, 3, "an actin stack")
    cells = []
    for k, frame in enumerate(stack):
        try:
            cells.append(segment_cell(frame, blank=blank, pixel_size_um=pixel_size_um, settings=settings))
        except AnalysisError as exc:
            raise AnalysisError(f"actin frame {k}: {exc}") from exc
    return cells
