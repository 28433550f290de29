"""Typed settings: acquisition metadata and the settings of every stage.

All settings live here, in frozen dataclasses, so that a run is described by
one :class:`Settings` object (written to ``run.json``) and nothing is global.
Presets (``fast``, ``balanced``, ``accurate``) are named sets of overrides; an
experiment's TOML (``[settings.<stage>]`` tables) and the command line override
them in turn.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Mapping, Union

from .errors import InputError


class _Section:
    """Base of the stage settings: every field is checked against its annotation when built.

    A ``Literal[...]`` field must be one of its values; ``int``, ``float``,
    ``bool`` and ``str`` fields must have that type (an integer is accepted
    for a float, an integral float for an integer); a ``tuple[X, ...]`` field
    takes a list or tuple of X (stored as a tuple, so settings stay hashable);
    ``X | None`` also takes None, or the string "none" (TOML has no null).
    Other annotations are not checked. A subclass's own ``__post_init__``
    (range checks) must call ``super().__post_init__()`` first.

    Raises
    ------
    InputError
        Naming ``<section>.<field>``, what it must be (the allowed values of an
        enumeration) and the value given.
    """

    #: Name of the section in Settings, TOML and ``--set`` (for messages).
    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        hints = _field_types(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            checked = _coerce(value, hints[f.name])
            if checked is _INVALID:
                raise InputError(
                    f"{self.section or type(self).__name__}.{f.name} must be {_describe(hints[f.name])}; got {value!r}"
                )
            if checked is not value:
                object.__setattr__(self, f.name, checked)


_INVALID = object()


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _coerce(value: Any, tp: Any) -> Any:
    """``value`` as an instance of annotation ``tp``, or ``_INVALID``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        # a bool is not the integer 1 here: Literal[1, 2] refuses True
        ok = any(value == a and type(value) is type(a) for a in args)
        return value if ok else _INVALID
    if origin in (Union, types.UnionType):
        if type(None) in args and (
            value is None or (isinstance(value, str) and value.lower() == "none" and str not in args)
        ):
            return None
        for arg in (a for a in args if a is not type(None)):
            out = _coerce(value, arg)
            if out is not _INVALID:
                return out
        return _INVALID
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            return _INVALID
        items = args[:1] * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        if len(items) != len(value):
            return _INVALID
        out = tuple(_coerce(v, a) for v, a in zip(value, items))
        return (
            _INVALID
            if any(o is _INVALID for o in out)
            else (value if out == value and isinstance(value, tuple) else out)
        )
    if tp is bool:
        return value if isinstance(value, bool) else _INVALID
    if tp is int:
        if isinstance(value, bool):
            return _INVALID
        if isinstance(value, float) and value.is_integer():
            return int(value)
        return value if isinstance(value, int) else _INVALID
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return _INVALID
        return value if isinstance(value, float) else float(value)
    if tp is str:
        return value if isinstance(value, str) else _INVALID
    return value  # an annotation this check does not know: not checked


def _describe(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if origin is tuple:
        return (
            f"a list of {_describe(args[0]).removeprefix('an ').removeprefix('a ')}s"
            if len(args) == 2 and args[1] is Ellipsis
            else f"a list of {len(args)} values"
        )
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string", type(None): "none"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


@dataclass(frozen=True)
class Acquisition:
    """Acquisition metadata of one sequence.

    Attributes
    ----------
    pixel_size_um : float
        Side of one camera pixel in the sample plane (um).
    frame_interval_s : float
        Time between consecutive frames of a channel (s).
    track_width_um : float
        Width delta of the fibronectin track (um).
    young_modulus_kpa : float
        Young modulus E_s of the gel (kPa).
    track_angle_deg : float or None
        Direction of the track in the images (degrees from +x towards +y,
        image y down), if known; None: estimated from the cell's masks.
    gel_thickness_um : float or None
        Thickness H of the gel bonded to the glass (um); None: semi-infinite.
    bead_layer_um : float or None
        Thickness of the gel's top layer the beads are spread through (um,
        uniformly in depth 0..bead_layer_um), as the gel's protocol makes it;
        the static fit compares the beads with the Cerruti field averaged
        over that layer (:func:`pipeline.model.contact.bead_layer_displacement`).
        None or 0: every bead on the surface (the paper's model).
    """

    pixel_size_um: float
    frame_interval_s: float
    track_width_um: float
    young_modulus_kpa: float
    gel_thickness_um: float | None = None
    track_angle_deg: float | None = None
    bead_layer_um: float | None = None


@dataclass(frozen=True)
class PreprocessSettings(_Section):
    """Camera defects repaired before any stage (see :mod:`pipeline.stages.preprocess`)."""

    section: ClassVar[str] = "preprocess"

    #: Find the hot pixels (the same in every image of both channels) and
    #: in-paint them in every image.
    hot_pixels: bool = True
    #: A hot pixel exceeds the median of its 3x3 neighbourhood by more than
    #: this many noise SDs (the image's own robust SD of that residual) in
    #: the median over the frames of a channel and in its blank or rest image.
    hot_pixel_sigma: float = 5.0
    #: ... and that excess is at least this fraction of its height above the
    #: 5x5 ring around it (a lone pixel ~1, a bead or speckle of PSF SD
    #: 0.8-1.3 px 0.3-0.55; 0.85 misses 5 % of the faintest hot pixels of a
    #: test scene and repairs 0.7 % of its 1000 beads' peak pixels).
    hot_pixel_sharpness: float = 0.85
    #: Both channels come from one camera: a hot pixel found in one channel
    #: must also exceed ``confirm_sigma`` noise SDs in the other (a sharp
    #: bead or speck stands out in one channel only). False for two cameras.
    same_camera: bool = True
    confirm_sigma: float = 2.0
    #: Estimate the camera's per-column and per-row offsets from all images
    #: and subtract them (when they stand out of the estimate's scatter).
    stripes: bool = True
    #: ... where the offsets estimated from the bead frames and from the
    #: blank correlate above this (a camera pattern is in both; needs the
    #: blank and same_camera).
    stripe_agreement: float = 0.5
    #: Neighbourhood radius of the in-painting (px).
    repair_radius_px: float = 2.0


#: Plausible range of each acquisition value, in the unit its name carries.
#: Outside it a run warns and flags the sequence's report row; more than
#: ``IMPLAUSIBLE_FACTOR`` beyond it the value is taken for a unit slip (Pa
#: typed as kPa, nm as um) and the experiment is refused.
PLAUSIBLE_RANGES: dict[str, tuple[float, float]] = {
    "pixel_size_um": (0.02, 5.0),
    "frame_interval_s": (0.1, 600.0),
    "track_width_um": (1.0, 100.0),
    "young_modulus_kpa": (0.1, 1000.0),
    #: optional: bonded gels from thin films to a few millimetres
    "gel_thickness_um": (2.0, 5000.0),
    #: optional: beads on the surface (0) to spread through the top few um
    "bead_layer_um": (0.0, 5.0),
}
IMPLAUSIBLE_FACTOR = 100.0
_UNIT_NAMES = {"um": "micrometres (um)", "s": "seconds (s)", "kpa": "kilopascals (kPa)"}


def check_plausible(key: str, value: float, where: str) -> str | None:
    """Compare an acquisition value with its plausible range.

    Returns
    -------
    str or None
        A warning naming ``where``, the value and the range when the value
        is outside the range but not absurdly so; None inside it.

    Raises
    ------
    InputError
        When the value is more than ``IMPLAUSIBLE_FACTOR`` outside the range:
        the message spells out the unit the key expects.

    Examples
    --------
    >>> check_plausible("young_modulus_kpa", 8.0, "experiment.toml") is None
    True
    >>> print(check_plausible("young_modulus_kpa", 5000.0, "experiment.toml"))
    experiment.toml: young_modulus_kpa = 5000 is outside the plausible range 0.1-1000 kilopascals (kPa)
    """
    lo, hi = PLAUSIBLE_RANGES[key]
    unit = _UNIT_NAMES[key.rsplit("_", 1)[-1]]
    if value < lo / IMPLAUSIBLE_FACTOR or value > hi * IMPLAUSIBLE_FACTOR:
        raise InputError(
            f"{where}: {key} = {value:g} is not plausible; the value must be in {unit} "
            f"(plausible range {lo:g}-{hi:g}): is it in another unit?"
        )
    if value < lo or value > hi:
        return f"{where}: {key} = {value:g} is outside the plausible range {lo:g}-{hi:g} {unit}"
    return None


@dataclass(frozen=True)
class Channels:
    """Which channel of a multi-channel file is which (``[channels]`` of experiment.toml).

    Attributes
    ----------
    actin, beads : int or str
        A channel index (0-based) or the channel's name as the file's
        metadata spells it.
    interleaved : int
        1: the channels are the file's C axis. n >= 2: the file has no C
        axis and its planes cycle through n channels in time (plane k is
        channel k mod n of frame k // n); actin and beads are then positions
        in the cycle.
    """

    actin: int | str
    beads: int | str
    interleaved: int = 1


@dataclass(frozen=True)
class RegistrationSettings(_Section):
    """Drift registration of the stacks (see :mod:`pipeline.stages.registration`)."""

    section: ClassVar[str] = "registration"

    #: "far-field" registers on the beads away from the cell; "whole-frame"
    #: correlates whole frames (biased by the displacement under the cell; kept
    #: as the baseline the benchmark compares against).
    method: Literal["far-field", "whole-frame"] = "far-field"
    #: Sub-pixel up-sampling of the phase correlation peak.
    upsample_factor: int = 50
    #: Margin around the cell mask excluded from the far field (um); reduced
    #: down to a third of it when needed to keep a point-symmetric far field
    #: (see ``symmetric_far_field``).
    cell_margin_um: float = 15.0
    #: Fewest far-field beads accepted to register a frame.
    min_far_field_beads: int = 10
    #: Use only the point-symmetric part of the far field about the cell
    #: centre, where the residual (dipolar, odd) displacement of the gel
    #: averages out (matters for the rest image in small fields of view).
    symmetric_far_field: bool = True
    #: Refine the correlation shift by the median displacement of matched
    #: far-field beads (few 0.01 px instead of ~0.05 px).
    refine_with_beads: bool = True
    #: Matching radius of the far-field beads around the correlation shift (px).
    match_radius_px: float = 1.5
    #: Smallest fraction of the reference frame that a registered image must
    #: overlap (below: the rest image "does not overlap the sequence").
    min_overlap: float = 0.25
    #: Smallest normalised correlation of the registered far field with the
    #: reference (below: the images do not show the same beads).
    min_correlation: float = 0.2


@dataclass(frozen=True)
class BeadSettings(_Section):
    """Bead localisation and linking (see :mod:`pipeline.stages.beads`)."""

    section: ClassVar[str] = "beads"

    #: trackpy feature diameter (px, odd); None: about 6x the PSF sigma.
    diameter_px: int | None = None
    #: PSF standard deviation (px); None: measured on the image.
    psf_sigma_px: float | None = None
    #: trackpy minmass; None: chosen from the image's noise.
    minmass: float | None = None
    #: trackpy minimum separation of features (px); None: trackpy's default
    #: (diameter + 1) with "centroid", 2 PSF sigma with "gaussian".
    separation_px: float | None = None
    #: Sub-pixel refinement: "centroid" (trackpy's iterated centroid) or
    #: "gaussian" (least-squares pixel-integrated Gaussians with neighbour
    #: deblending: at the Cramer-Rao bound, ~2x slower).
    refine: Literal["centroid", "gaussian"] = "gaussian"
    #: Iterative centroid refinement steps of trackpy (more: slower, finer).
    max_iterations: int = 10
    #: Gauss-Newton iterations of the Gaussian refinement.
    fit_iterations: int = 8
    #: Detection passes with refine="gaussian": each further pass locates
    #: beads in the residual of the fitted model (beads hidden by a brighter
    #: neighbour closer than ~3 PSF sigma) and refits all; 1: trackpy only.
    #: Experimental: 2 locates 85 % instead of 63 % of the beads of a crowded
    #: gel (0.045 beads/px^2, PSF sigma 0.83 px), but the close pairs it
    #: resolves are mislinked more often (1.1-1.9 % of the rows in the
    #: crowded test scenes instead of < 1 %; docs/substrate.md).
    detection_passes: int = 1
    #: Largest plausible bead displacement from rest (um): the search range.
    max_displacement_um: float = 5.0
    #: Finest window of the correlation that predicts the displacement field
    #: for linking (px; coarser passes first). Small enough to follow the
    #: peaks at the cell tips (a 32 px window flattens them by pixels).
    prediction_window_px: int = 16
    #: ... enlarged so that it holds about this many located beads (sparse
    #: gels; 0: fixed window).
    beads_per_window: float = 6.0
    #: Neighbours of the robust local fit of the displacement field that
    #: guides linking and flags outliers.
    n_neighbours: int = 12
    #: Degree of that local fit: 1 (plane) or 2 (quadratic: follows the
    #: curvature at the tips and across the track edges on soft gels).
    field_order: Literal[1, 2] = 2
    #: Link / refit passes of the iterative linking to the rest image.
    link_iterations: int = 6
    #: Reject displacements further than this many robust SDs from the
    #: local fit of their neighbours.
    outlier_sigma: float = 5.0
    #: ... and further than this (px): a wrong link jumps to another bead.
    outlier_floor_px: float = 1.0
    #: "local": the robust SD above is the larger of the frame's and that of
    #: the residuals of the bead's neighbours (follows the steep parts of the
    #: field), the threshold capped at 2 PSF sigma (a jump to another bead);
    #: "global": the frame's robust SD only.
    outlier_rule: Literal["local", "global"] = "local"
    #: Above this robust SD of the residuals (px), or above
    #: ``max_residual_sd_psf`` PSF sigmas if that is larger, the links of a
    #: frame are deemed random and the analysis stops. Both scale with the
    #: sampling: correct links scatter by up to ~0.27 sigma (0.1-0.35 px at
    #: sigma 1.3 px, 1.08 px at 5.3 px), random links within the search
    #: radius (max(3 px, 1.5 sigma)) by ~1 px or ~0.5 sigma.
    max_residual_sd_px: float = 0.7
    max_residual_sd_psf: float = 0.35
    #: Keep beads linked in at least this fraction of the frames.
    min_track_fraction: float = 1.0
    #: Drop rest beads whose fitted PSF SD exceeds this multiple of the
    #: median over the beads: defocused beads below the surface (displaced
    #: less) and unresolved pairs. Criterion on the width alone, relative to
    #: the gel's own in-focus width, so it holds for any defocus law in which
    #: a bead widens with depth. Measured on realistic scenes (docs/substrate.md):
    #: 61 % of the located beads 0.6-1 um deep dropped, 96 % of those 1-1.5 um
    #: deep, 7 % of the surface ones (mostly pairs closer than 4 px); on the
    #: crowded sample gels (0.03 beads/px^2) 13-28 % of the beads under the
    #: cell go, mostly pairs. None: keep all.
    max_width_ratio: float | None = 1.3


@dataclass(frozen=True)
class MaskSettings(_Section):
    """Cell segmentation on the actin channel (see :mod:`pipeline.stages.mask`)."""

    section: ClassVar[str] = "mask"

    #: Gaussian smoothing before thresholding (um).
    smoothing_um: float = 1.0
    #: Thresholding method: "otsu", "li" or "triangle".
    threshold: Literal["otsu", "li", "triangle"] = "otsu"
    #: Smallest accepted cell area (um^2).
    min_area_um2: float = 100.0
    #: Another component at least this fraction of the largest one's area makes
    #: the choice of the cell ambiguous (error); smaller ones are ignored.
    max_second_fraction: float = 0.5
    #: A neck along the axis narrower than this fraction of the widths on both
    #: of its sides is read as two touching cells (error); None: no test.
    min_neck_ratio: float | None = 0.6
    #: Smallest separation between the mean of the bright (cell) and of the
    #: background pixels of the smoothed image, in background SDs; below it
    #: there is no cell (thresholded pure noise gives ~3).
    min_contrast: float = 6.0
    #: Re-cut the cell found by the threshold at the half level between its
    #: interior and the background around it (the edge position a symmetric
    #: blur preserves), so that L does not depend on the threshold method.
    half_level: bool = True
    #: ... then at the half level between the interior and the background
    #: next to each part of the edge (Gaussian-weighted local means within
    #: ``local_level_radius_um``, on the frame smoothed at
    #: ``edge_smoothing_um``): one level for the whole cell cuts a dim
    #: tapered tail short (L -2.5 to -3.4 % on realistic scenes, docs/actin.md).
    local_level: bool = True
    edge_smoothing_um: float = 0.4
    local_level_radius_um: float = 3.0
    #: Choose the cell among the bright components by how well it fills a
    #: strip of the track's width (area in the strip x fraction of its area
    #: there), not by area alone: a neighbour cell or debris off the track is
    #: ignored (and kept out of the registration's far field).
    choose_by_track: bool = True
    #: ... and the choice is ambiguous (error) when the second component
    #: scores at least this fraction of the first (a neighbour cell 3 um off
    #: a realistic scene's track scores ~0.5; two cells on parallel tracks
    #: 0.85-1).
    max_second_score: float = 0.8
    #: A cell dimmer than a neighbour falls below a global threshold that
    #: splits the neighbour from the rest: look for it again below that
    #: threshold (:func:`pipeline.stages.mask._dimmer_cell`).
    dim_cells: bool = True
    #: Measure every frame along one track axis and centre line for the
    #: whole sequence (fitted to the pooled masks of all frames, or the
    #: acquisition's track_angle_deg), not along each frame's own outline.
    sequence_axis: bool = True
    #: A frame sampled finer than this (um per pixel) is segmented binned n x
    #: n to at most it, and its mask scaled back: every length above is in um,
    #: so on a 4x finer grid the filters span 4x more pixels of 16x more
    #: pixels per frame, for nothing (the edge is cut at the half level of a
    #: frame smoothed over >= 0.4 um). None: always at full resolution.
    working_pixel_um: float | None = 0.15


@dataclass(frozen=True)
class PIVSettings(_Section):
    """Actin flow between consecutive frames (see :mod:`pipeline.stages.piv`)."""

    section: ClassVar[str] = "piv"

    #: "openpiv" (multi-pass window deformation), "farneback" or "dis"
    #: (OpenCV dense optical flow, faster).
    method: Literal["openpiv", "farneback", "dis"] = "openpiv"
    #: Interrogation window sizes of the passes (px); None: chosen from the
    #: expected displacement and the cell size.
    windows: tuple[int, ...] | None = None
    #: Window overlap as a fraction of the window (also sets the grid spacing
    #: of the OpenCV methods).
    overlap: float = 0.5
    #: Correlation peak signal-to-noise measure of OpenPIV ("peak2peak":
    #: first / second peak, or "peak2mean").
    sig2noise_method: Literal["peak2peak", "peak2mean"] = "peak2peak"
    #: Vectors whose signal-to-noise is below this are replaced (peak2peak on
    #: pure noise: median 1.05, 95th percentile 1.2; on actin texture ~3).
    sig2noise_threshold: float = 1.3
    #: Half-width (px) of the first peak excluded from the search for the
    #: second one ("peak2peak"; OpenPIV's ``width``, 2 by default). It follows
    #: the sampling (:data:`SAMPLED_PX_SETTINGS`): on a finer grid the peak is
    #: wider, and a fixed 2 px finds the first peak's own shoulder (s2n ~1).
    sig2noise_width_px: float = 2.0
    #: Normalised median test threshold for outliers (Westerweel & Scarano).
    median_threshold: float = 3.0
    #: Expected largest actin displacement between frames (um), for the
    #: window choice.
    max_displacement_um: float = 1.0
    #: Passes at the final window size when the windows are chosen.
    final_passes: int = 3
    #: Vectors kept for frame pair (k, k+1): inside the mask of frame k
    #: ("first") or of both frames ("intersection").
    mask_mode: Literal["first", "intersection"] = "intersection"
    #: Analyse every n-th frame pair only (1: all): v1 is averaged over fewer
    #: pairs, for speed.
    pair_step: int = 1
    #: Frames between the two images of a pair: (k, k + n). Larger
    #: displacements move the texture's correlation peak away from the zero
    #: displacement peak of whatever is static (a camera's fixed pattern, the
    #: outline), which pulls sub-2-px displacements towards zero; the
    #: texture's turnover over n frame intervals limits it.
    frame_separation: int = 1
    #: Averaging window of Farneback (px).
    farneback_window: int = 31
    #: High-pass before the PIV: subtract a Gaussian blur of this sigma (px)
    #: so the static cell envelope does not pull the correlation towards zero
    #: displacement; None: no filter.
    highpass_px: float | None = 2.0
    #: Low-pass after it: a Gaussian blur of this sigma (px); None: none.
    lowpass_px: float | None = None
    #: On a grid finer than the reference sampling (sampling factor f > 1,
    #: :func:`sampled_settings`) the frames are low-passed by a Gaussian of
    #: sigma sqrt(f^2 - 1) x this (px; combined with ``lowpass_px``): the
    #: camera's pixel noise then has the reference grid's finest scale, which
    #: the texture (a PSF of f x 1.3-2 px) does not reach. Unfiltered, a finer
    #: camera at the same photons per um^2 correlates its own pixel noise: at
    #: 0.0375 um/px (f 2.7) 20 % of the vectors pass and v1 reads -6 %
    #: (docs/actin.md). 0 at f = 1: nothing changes up to the reference.
    #: None: no filter.
    fine_grid_lowpass_px: float | None = 1.0
    #: With a mask and the high-pass, taper the images to zero over this band
    #: inside the cell edge (px), so the static edge does not correlate (it
    #: pulls the flow at the cell ends ~6% towards zero); 0: no taper.
    edge_margin_px: float = 4.0
    #: Subtract the expected correlation of the camera's static per-pixel
    #: pattern (its variance estimated from the actin frames and the blank,
    #: :func:`pipeline.stages.preprocess.fixed_pattern_variance`) in every
    #: window, when that variance stands out of its standard error by
    #: ``fixed_pattern_significance``: a 3 ADU pattern on dim texture pulls
    #: v1 5-10 % towards zero (docs/actin.md). Needs the high-pass.
    fixed_pattern: bool = True
    fixed_pattern_significance: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.pair_step < 1:
            raise InputError(f"PIV pair_step must be >= 1, got {self.pair_step}")
        if self.frame_separation < 1:
            raise InputError(f"PIV frame_separation must be >= 1, got {self.frame_separation}")
        if self.windows is not None and (not self.windows or min(self.windows) < 4):
            raise InputError(f"piv.windows must be a non-empty list of window sizes >= 4 px, got {list(self.windows)}")


@dataclass(frozen=True)
class FitSettings(_Section):
    """Projection, binning and the fit of xi (see :mod:`pipeline.model`)."""

    section: ClassVar[str] = "fit"

    #: Bins along the normalised axis [-1, 1] for the boxplots.
    n_bins: int = 40
    #: Scene model: "auto" (chosen per sequence), "static" or "motile".
    model: Literal["auto", "static", "motile"] = "auto"
    #: In "auto", the motile model is used when the cell speed |V| or the rms
    #: substrate velocity under the cell exceeds this fraction of the flow
    #: speed (the larger of |v1| and the rms PIV velocity), see
    #: pipeline.model.friction.choose_model.
    motile_threshold: float = 0.1
    #: The cell translates (its speed V enters the scene model) when both its
    #: ends move the same way, each by more than this many standard errors of
    #: their line fits against time; otherwise V = 0 is used.
    translation_significance: float = 3.0
    #: Bootstrap resamples for the uncertainty of xi.
    n_bootstrap: int = 200
    #: Seed of the bootstrap.
    seed: int = 0
    #: Level of the bootstrap percentile interval of xi.
    confidence: float = 0.95
    #: Relative SD of the systematic error of xi (flow, mask and bead
    #: stages), added in quadrature to the bootstrap interval in log xi (the
    #: bootstrap holds only the statistical error). Calibrated per preset on
    #: the benchmark grid
    #: (workflows/calibrate_interval.py; the default is balanced's; fast and
    #: accurate set their own).
    systematic_rel_sd: float = 0.048
    #: Fewest finite bead displacements accepted for a fit.
    min_points: int = 10
    #: Fit only the beads under the cell that lie inside the track strip
    #: (|lateral offset from the track's centre line| <= delta / 2).
    beads_in_strip: bool = True
    #: Fit the flow (v1, its profile, the motile model) on the PIV vectors
    #: that passed validation only. A replaced vector is the local mean of
    #: its neighbours: at the cell ends, where the flow is fastest and the
    #: neighbours are all nearer the centre, it is biased towards zero and
    #: it weighs most in the slope (docs/actin.md).
    flow_valid_only: bool = True
    #: Degree of the polynomial fitted to the PIV flow for the motile model.
    flow_degree: int = 1
    #: Jacobi modes of the motile (traveling-wave) traction; None: chosen from
    #: eps and the flow (error ~1e-12, docs/contact_model.md).
    motile_modes: int | None = None
    #: Motile fit: xi is searched within this many decades either side of
    #: the static estimate, first on a log grid of motile_scan points.
    xi_search_decades: float = 2.0
    motile_scan: int = 41
    #: Substrate model: "auto" (the finite-thickness layer when the sequence
    #: has a gel_thickness_um and it changes xi by more than
    #: thickness_threshold), "half-space" or "layer" (see
    #: pipeline.model.friction.choose_substrate).
    substrate: Literal["auto", "half-space", "layer"] = "auto"
    #: Relative change of the static xi, |xi_layer / xi_half-space - 1|, above
    #: which "auto" uses the layer kernel (1 %: below the typical bootstrap
    #: half-width of xi, so the simpler model loses nothing measurable).
    thickness_threshold: float = 0.01
    #: Motile fit: "auto" (the crawling model, the measured flow profile where
    #: it cannot be fitted), "crawling" (an error then) or "measured flow".
    motile_model: Literal["auto", "crawling", "measured flow"] = "auto"
    #: Crawling model: range and log-grid points of alpha = sqrt(4 eta h /
    #: (xi L^2)), the tip-layer width over L/2.
    crawling_alpha_range: tuple[float, float] = (0.02, 2.0)
    crawling_alpha_scan: int = 13
    #: Crawling model: h chi c0 (N/m), only to express gamma = 3 h chi c0 /
    #: (pi L E_s) (chi c0 drops out of the traveling wave; Table 1 of the
    #: paper: 1 kPa x 1 um).
    contractile_tension_n_per_m: float = 1e-3


@dataclass(frozen=True)
class SequenceSettings(_Section):
    """Which part of each sequence is analysed."""

    section: ClassVar[str] = "sequence"

    #: Analyse only the first n frames (None: all). Every stage's cost is
    #: proportional to the frames; v1 and the displacement are averaged over
    #: fewer of them.
    max_frames: int | None = None
    #: Write the QC figures (profile, overlay, beads) and their thumbnails.
    #: Off (``pipeline run --no-figures``): the tables and reports only, for
    #: a quick pass over many sequences; turning it back on analyses them again.
    figures: bool = True
    #: The settings given in px (:data:`SAMPLED_PX_SETTINGS`) hold as they
    #: are up to this PSF SD of the beads (px, measured on the images); on a
    #: finer grid they are scaled by psf / this (:func:`sampled_settings`), so
    #: that they keep their physical size. None: px are px at any sampling.
    reference_psf_sigma_px: float | None = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max_frames is not None and self.max_frames < 2:
            raise InputError(f"sequence.max_frames must be at least 2, got {self.max_frames}")


@dataclass(frozen=True)
class Settings:
    """All stage settings of a run."""

    sequence: SequenceSettings = field(default_factory=SequenceSettings)
    preprocess: PreprocessSettings = field(default_factory=PreprocessSettings)
    registration: RegistrationSettings = field(default_factory=RegistrationSettings)
    beads: BeadSettings = field(default_factory=BeadSettings)
    mask: MaskSettings = field(default_factory=MaskSettings)
    piv: PIVSettings = field(default_factory=PIVSettings)
    fit: FitSettings = field(default_factory=FitSettings)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: Named presets: overrides of the defaults, stage by stage ("balanced" is the
#: preset `pipeline run` uses). The choices rest on the measurements of
#: workflows/benchmark.py (README, "Speed and accuracy") and of the per-stage
#: benchmarks.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # A quick look at the microscope: the first 6 frames only (every stage
    # costs per frame), fewer Gauss-Newton steps on the beads (trackpy's
    # centroids alone merge close beads and lose most of them), the
    # registration's correlation peak to the whole pixel (the far-field beads
    # set the drift; xi and v1 identical to 1/10 px on 5 grid scenes,
    # preset_variants-s6.md), a small bootstrap. The PIV is the default multi-pass
    # OpenPIV: since it correlates only the windows in the cell it costs less
    # than OpenCV's Farneback on the whole crop, and it read xi closer on
    # every scene measured (workflows/benchmark/preset_variants.md).
    "fast": {
        # (6 frames rather than 8: not further from the truth on 5 grid scenes, median |xi err|
        # 0.78 % against 1.25 %, for 20 % less CPU; preset_variants-s5.md)
        "sequence": {"max_frames": 6},
        "registration": {"upsample_factor": 1},
        "beads": {"fit_iterations": 3},
        # its systematic SD re-calibrated for this preset (OpenPIV, 6 frames): rms log error of xi over
        # seeds 0 and 1 of the benchmark grid, 0.06 (Farneback on 8 frames had 0.038); held-out seed 2:
        # 8 of 8 covered (workflows/benchmark/interval_calibration-fast-s5.md)
        "fit": {"n_bootstrap": 50, "systematic_rel_sd": 0.06},
    },
    # The default: the stage defaults (multi-pass OpenPIV with window
    # deformation, 64-32-32-32 at 50% overlap; Farneback read v1 ~10% high on
    # coarse 0.3 um/px oblique cells, tests/test_run.py). Two final passes
    # instead of three save ~8% of the time and read v1 further from the
    # truth on 3 of the 4 scenes measured (preset_variants.md). One change:
    # the registration peak at 1/10 px, not 1/50, as the far-field beads then
    # set the drift (the peak only seeds their matching): xi and v1 identical
    # on the 5 grid scenes measured (preset_variants-s5.md); skimage's phase
    # correlation 83 -> 42 ms per frame on 320x384 px. The whole pixel (1)
    # moved xi on 1 of 5 scenes, +3.6 -> +5.2 % (preset_variants-s6.md).
    "balanced": {"registration": {"upsample_factor": 10}},
    # For the paper: multi-pass OpenPIV with window deformation on a dense
    # grid (75% overlap: most of what this preset gains over balanced, closer
    # on 3 of 4 scenes, at ~35% more time; preset_variants.md), finer
    # registration peak, more Gauss-Newton steps, a larger bootstrap.
    "accurate": {
        "registration": {"upsample_factor": 100},
        "beads": {"fit_iterations": 12},
        "piv": {"method": "openpiv", "overlap": 0.75},
        # its own systematic SD: rms log error of xi over the 12 accurate analyses of the benchmark grid
        # (seeds 0 and 1; seed 0 alone gave 0.028, which missed 1 of 4 held-out sequences:
        # workflows/benchmark/interval_calibration.md)
        "fit": {"n_bootstrap": 1000, "systematic_rel_sd": 0.054},
    },
}


#: The settings in px that follow the sampling (:func:`sampled_settings`), by section. Not the
#: ones that already scale with the PSF (beads.max_residual_sd_px, with max_residual_sd_psf)
#: or are about single pixels (preprocess: hot pixels).
SAMPLED_PX_SETTINGS: dict[str, tuple[str, ...]] = {
    "registration": ("match_radius_px",),
    "beads": ("prediction_window_px", "outlier_floor_px"),
    "piv": ("windows", "highpass_px", "lowpass_px", "edge_margin_px", "farneback_window", "sig2noise_width_px"),
}


def sampling_factor(psf_sigma_px: float, reference_psf_sigma_px: float | None) -> float:
    """How many times finer than the reference the images are sampled: ``max(1, psf / reference)``.

    Examples
    --------
    >>> sampling_factor(1.3, 2.0), sampling_factor(5.3, 2.0), sampling_factor(5.3, None)
    (1.0, 2.65, 1.0)
    """
    if reference_psf_sigma_px is None or not math.isfinite(psf_sigma_px):
        return 1.0
    return max(1.0, float(psf_sigma_px) / float(reference_psf_sigma_px))


def scale_px(value: Any, factor: float) -> Any:
    """A px setting times ``factor``: windows (a tuple) to multiples of 8 px (FFT sizes), other integers rounded."""
    if value is None:
        return None
    if isinstance(value, tuple):
        return tuple(int(8 * max(1, round(w * factor / 8))) for w in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    return int(round(value * factor)) if isinstance(value, int) else float(value) * factor


def sampled_settings(settings: Settings, factor: float) -> Settings:
    """``settings`` with every setting of :data:`SAMPLED_PX_SETTINGS` multiplied by ``factor``
    (:func:`sampling_factor`), and the PIV's low-pass widened by its ``fine_grid_lowpass_px``
    (sigmas added in quadrature); the same settings at ``factor`` 1.

    Examples
    --------
    >>> s = sampled_settings(Settings(), 2.5)
    >>> s.piv.highpass_px, s.piv.edge_margin_px, s.beads.prediction_window_px, s.piv.windows
    (5.0, 10.0, 40, None)
    >>> round(s.piv.lowpass_px, 3)  # sqrt(2.5**2 - 1) x 1 px
    2.291
    >>> sampled_settings(apply_overrides(Settings(), {"piv": {"windows": [64, 32]}}), 2.5).piv.windows
    (160, 80)
    """
    if factor == 1.0:
        return settings
    sections = {}
    for name, keys in SAMPLED_PX_SETTINGS.items():
        section = getattr(settings, name)
        sections[name] = dataclasses.replace(section, **{k: scale_px(getattr(section, k), factor) for k in keys})
    piv = sections["piv"]
    if piv.fine_grid_lowpass_px and factor > 1:
        noise = piv.fine_grid_lowpass_px * math.sqrt(factor**2 - 1)
        sections["piv"] = dataclasses.replace(piv, lowpass_px=math.hypot(piv.lowpass_px or 0.0, noise))
    return dataclasses.replace(settings, **sections)


def _replace_section(section: Any, overrides: Mapping[str, Any], where: str) -> Any:
    known = {f.name for f in dataclasses.fields(section)}
    unknown = [key for key in overrides if key not in known]
    if unknown:
        raise InputError(
            f"{where} [{section.section}]: unknown setting '{unknown[0]}' (known: {', '.join(sorted(known))})"
        )
    try:
        return dataclasses.replace(section, **overrides)  # checked and coerced by _Section
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def apply_overrides(
    settings: Settings, overrides: Mapping[str, Mapping[str, Any]], where: str = "settings"
) -> Settings:
    """Return ``settings`` with ``{stage: {key: value}}`` overrides applied.

    Values are checked and coerced by the type of their field (see
    :class:`_Section`): a bad value is refused here, before any sequence runs.

    Raises
    ------
    InputError
        For an unknown stage or key, or a value of the wrong type or outside
        an enumeration (the message lists the allowed values); ``where``
        names the source in the message.

    Examples
    --------
    >>> apply_overrides(Settings(), {"piv": {"windows": [64, 32]}}).piv.windows
    (64, 32)
    >>> apply_overrides(Settings(), {"piv": {"method": "pivlab"}}, where="--set")
    Traceback (most recent call last):
    ...
    pipeline.errors.InputError: --set: piv.method must be one of 'openpiv', 'farneback', 'dis'; got 'pivlab'
    """
    sections = {}
    for stage, values in overrides.items():
        if not hasattr(settings, stage):
            raise InputError(f"{where}: unknown settings section '{stage}'")
        if not isinstance(values, Mapping):
            raise InputError(f"{where}: [{stage}] must be a table of settings")
        sections[stage] = _replace_section(getattr(settings, stage), values, where)
    return dataclasses.replace(settings, **sections)


def preset(name: str) -> Settings:
    """The settings of a named preset."""
    if name not in PRESETS:
        raise InputError(f"unknown preset '{name}' (choose from {', '.join(PRESETS)})")
    return apply_overrides(Settings(), PRESETS[name], where=f"preset {name}")
