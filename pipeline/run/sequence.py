"""One sequence: every stage in order, then its tables, figures and report row.

:func:`analyse_sequence` chains the stages on arrays (no I/O);
:func:`process_sequence` loads one sequence, analyses it and replaces its
output folder whole (tables, QC figures and ``row.json``, the report row).
Any failure is recorded in the row with its reason; it never raises, so one
bad sequence never stops the others.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import shutil
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pandas as pd
from scipy import stats

from ..config import Acquisition, Settings
from ..errors import PipelineError
from ..io import SequenceData, SequenceInfo, atomic_dir, load_sequence, write_csv, write_json
from ..logs import sequence_context
from ..model.friction import FitError

log = logging.getLogger(__name__)

#: Columns of reports/<condition>.csv, in order. Wall time is not a result: it is in run.json
#: (a report must not change when nothing but the machine's load did).
REPORT_COLUMNS = [
    "sequence",
    "status",
    "young_modulus_kpa",
    "cell_length_um",
    "track_width_um",
    "epsilon",
    "v1_um_per_s",
    "v1_std_um_per_s",
    "cell_speed_um_per_s",
    "rear_speed_um_per_s",
    "front_speed_um_per_s",
    "translating",
    "xi_pa_s_per_m",
    "xi_low_pa_s_per_m",
    "xi_high_pa_s_per_m",
    "xi_m0_pa_s_per_m",
    "xi_static_pa_s_per_m",
    "r2",
    "xi_identifiability",
    "n_beads",
    "n_points",
    "n_frames",
    "model",
    "model_reason",
    "xi_interval",
    "motile_model",
    "motile_fallback_reason",
    "alpha",
    "alpha_low",
    "alpha_high",
    "eta_h_pa_s_m",
    "gamma",
    "delta_v_um_per_s",
    "vm_um_per_s",
    "predicted_speed_um_per_s",
    "drift_max_px",
    "gel_thickness_um",
    "substrate",
    "thickness_effect",
    "substrate_reason",
    "bead_layer_um",
    "warnings",
]
#: The report row of a sequence, written last into its output folder.
ROW_FILE = "row.json"


class Timer:
    """Wall-clock seconds spent in each named stage.

    Parameters
    ----------
    on_stage : callable, optional
        Called with the stage's name as each stage starts (progress display).
    """

    def __init__(self, on_stage: Callable[[str], Any] | None = None) -> None:
        self.seconds: dict[str, float] = {}
        self.on_stage = on_stage

    @contextlib.contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        if self.on_stage is not None:
            self.on_stage(stage)
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


@dataclass
class SequenceAnalysis:
    """Everything computed for one sequence (arrays and tables, no files).

    ``actin0`` is the first actin frame and ``rest`` the rest bead image, both
    registered onto bead frame 0 (the QC figures draw them).
    """

    row: dict[str, Any]
    cells: list
    drift: Any
    beads: pd.DataFrame
    piv: pd.DataFrame
    flow: pd.DataFrame
    points: pd.DataFrame
    profile: pd.DataFrame
    fit: Any
    slope: Any
    actin0: np.ndarray
    rest: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    #: The images' sampling and the px settings scaled to it (:func:`_sampled`), for run.json.
    sampling: dict[str, Any] = field(default_factory=dict)


def _aligned_cells(cells: list) -> list:
    """Cells whose axes all point the same way as the first frame's.

    The major axis is a line: its sign is arbitrary per frame, and projections
    of a moving cell must share one direction.
    """
    ref = np.asarray(cells[0].axis_xy, float)
    out = []
    for cell in cells:
        axis = np.asarray(cell.axis_xy, float)
        out.append(dataclasses.replace(cell, axis_xy=axis if axis @ ref >= 0 else -axis))
    return out


@dataclass(frozen=True)
class CellMotion:
    """How the cell moves along its (aligned) axis, from its two ends.

    Attributes
    ----------
    speed : float
        Speed of the centre, the mean of the two ends' speeds (um/s, signed).
    rear, front : float
        Speeds of the ends at -L/2 and +L/2 (um/s).
    rear_err, front_err : float
        Their standard errors (um/s; inf with two frames).
    translating : bool
        Both ends move the same way, each by more than
        ``significance`` standard errors: the cell crawls. One end
        alone moving (a tip retracting, a segmentation that drifts as the
        texture bleaches) is not translation.
    """

    speed: float
    rear: float
    front: float
    rear_err: float
    front_err: float
    translating: bool


def cell_motion(cells: list, frame_interval_s: float, pixel_size_um: float, *, significance: float) -> CellMotion:
    """Fit the positions of both ends of the cell against time (line fits).

    ``significance`` is ``FitSettings.translation_significance``.
    """
    axis = np.mean([c.axis_xy for c in cells], axis=0)
    axis /= np.linalg.norm(axis)
    centre = np.array([np.asarray(c.centre_xy, float) @ axis for c in cells])
    half = np.array([c.length_px for c in cells]) / 2
    t = np.arange(len(cells)) * frame_interval_s
    speeds, errs = [], []
    for end in (centre - half, centre + half):
        fit = stats.linregress(t, end * pixel_size_um)
        speeds.append(float(fit.slope))
        errs.append(float(fit.stderr) if len(cells) > 2 else float("inf"))  # two points: no scatter
    rear, front = speeds
    translating = bool(np.sign(rear) == np.sign(front) and all(abs(v) > significance * e for v, e in zip(speeds, errs)))
    return CellMotion((rear + front) / 2, rear, front, errs[0], errs[1], translating)


def beads_under_cell(
    beads: pd.DataFrame, cells: list, pixel_size_um: float, track_width_um: float | None = None
) -> pd.DataFrame:
    """Beads whose rest position lies inside the cell of each frame, on that cell's axis.

    With ``track_width_um``, only those inside the track strip too
    (``|y_um| <= track_width_um / 2``): the traction acts on the strip, and a
    lamellipodium or a wavy edge beyond it covers beads that the 1-D law
    does not describe.

    Returns
    -------
    DataFrame
        ``bead, frame, x`` (normalised axial position), ``y_um`` (offset
        across the track from the cell axis, um) and ``u_um`` (axial
        displacement from rest, um).
    """
    from ..stages import projection

    pos = beads[["x_px", "y_px"]].to_numpy()
    col, row = np.rint(pos[:, 0]).astype(int), np.rint(pos[:, 1]).astype(int)
    frames = beads["frame"].to_numpy()
    under = np.zeros(len(beads), bool)
    for k, cell in enumerate(cells):
        h, w = cell.mask.shape
        sel = (frames == k) & (row >= 0) & (row < h) & (col >= 0) & (col < w)
        under[sel] = cell.mask[row[sel], col[sel]]
    b = beads[under]
    proj = projection.project_table(b, cells, vector=("dx_um", "dy_um"))
    centre = np.array([cells[k].centre_xy for k in b["frame"]]).reshape(-1, 2)
    normal = np.array([[-cells[k].axis_xy[1], cells[k].axis_xy[0]] for k in b["frame"]]).reshape(-1, 2)
    y_um = np.sum((b[["x_px", "y_px"]].to_numpy() - centre) * normal, axis=1) * pixel_size_um
    out = pd.DataFrame(
        {
            "bead": b["bead"].to_numpy(),
            "frame": proj["frame"].to_numpy(),
            "x": proj["x"].to_numpy(),
            "y_um": y_um,
            "u_um": proj["axial"].to_numpy(),
        }
    )
    if track_width_um is not None:
        out = out[np.abs(out["y_um"]) <= 0.5 * track_width_um].reset_index(drop=True)
    return out


def _segment(actin: np.ndarray, blank: np.ndarray | None, acq: Acquisition, settings: Settings) -> list:
    """The cell of every actin frame (:func:`pipeline.stages.mask.segment_stack`) on the sequence's track."""
    from ..stages import mask

    return mask.segment_stack(
        actin,
        blank=blank,
        pixel_size_um=acq.pixel_size_um,
        settings=settings.mask,
        track_width_um=acq.track_width_um,
        track_angle_deg=acq.track_angle_deg,
    )


def _registered_images(data: SequenceData, drift: Any) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """The actin frames, the blank and the rest bead image shifted by the stage drift onto bead frame 0.

    The blank is taken with the rest image, so it moves with the rest image's drift.
    """
    from ..stages import registration

    actin = np.empty(data.actin.shape, np.float32)  # frame by frame, float32 like the images: no stack copies
    for k, (frame, shift) in enumerate(zip(data.actin, drift.frames_xy)):
        actin[k] = registration.shift_image(frame, shift)
    blank = None if data.blank is None else registration.shift_image(data.blank, drift.rest_xy)
    return actin, blank, registration.shift_image(data.rest, drift.rest_xy)


def _projected(
    flow: pd.DataFrame, bead_table: pd.DataFrame, cells: list, flow_cells: list, acq: Acquisition, settings: Settings
) -> tuple[pd.DataFrame, pd.DataFrame, Any, pd.DataFrame, Any]:
    """Flow (on ``flow_cells``) and bead displacements (on ``cells``) on the cell's axis, the flow's slope v1,
    the binned profiles and the flow's axial support (:func:`pipeline.stages.projection.axial_support`).

    Returns
    -------
    flow_proj : DataFrame
        The flow on the cell's axis (``x`` normalised, ``v_um_per_s``); only
        the vectors that passed the PIV's validation when ``fit.flow_valid_only``.
    points : DataFrame
        Beads under the cell (:func:`beads_under_cell`; only those in the
        track strip when ``fit.beads_in_strip``).
    slope : FlowSlope
        :func:`pipeline.stages.projection.flow_slope` of the flow.
    profile : DataFrame
        Binned flow and displacement profiles (column ``quantity``).
    flow_support
        :func:`pipeline.stages.projection.axial_support` of the flow on ``flow_cells``.
    """
    from ..stages import projection

    if settings.fit.flow_valid_only and "valid" in flow:
        flow = flow[flow["valid"].to_numpy(bool)]
    flow_proj = projection.project_table(flow, flow_cells).rename(columns={"axial": "v_um_per_s"})
    flow_support = projection.axial_support(flow, flow_cells)
    points = beads_under_cell(
        bead_table, cells, acq.pixel_size_um, acq.track_width_um if settings.fit.beads_in_strip else None
    )
    slope = projection.flow_slope(
        flow_proj["x"].to_numpy(), flow_proj["v_um_per_s"].to_numpy(), flow_proj["frame"].to_numpy()
    )
    nb = settings.fit.n_bins
    profile = pd.concat(
        [
            projection.bin_profile(flow_proj["x"].to_numpy(), flow_proj["v_um_per_s"].to_numpy(), n_bins=nb).assign(
                quantity="flow_um_per_s"
            ),
            projection.bin_profile(points["x"].to_numpy(), points["u_um"].to_numpy(), n_bins=nb).assign(
                quantity="displacement_um"
            ),
        ],
        ignore_index=True,
    )
    return flow_proj, points, slope, profile, flow_support


def _sampled(settings: Settings, psf_sigma_px: float) -> tuple[Settings, dict[str, Any]]:
    """The settings with their px lengths scaled to the images' sampling
    (:func:`pipeline.config.sampled_settings`, by the beads' measured PSF SD), and what was done."""
    from ..config import SAMPLED_PX_SETTINGS, sampled_settings, sampling_factor

    reference = settings.sequence.reference_psf_sigma_px
    factor = sampling_factor(psf_sigma_px, reference)
    scaled = sampled_settings(settings, factor)
    record: dict[str, Any] = {
        "psf_sigma_px": float(psf_sigma_px),
        "reference_psf_sigma_px": reference,
        "factor": factor,
    }
    if factor > 1:
        record["scaled"] = {
            f"{name}.{key}": getattr(getattr(scaled, name), key)
            for name, keys in SAMPLED_PX_SETTINGS.items()
            for key in keys
        }
        log.info("beads' PSF SD %.2f px: the px settings are scaled by %.2f to that sampling", psf_sigma_px, factor)
    return scaled, record


def _sampled_windows(settings: Settings, sampling: dict[str, Any], cells: list, acq: Acquisition) -> Settings:
    """With a sampling factor above 1 and no PIV windows set, the windows the PIV would choose
    (:func:`pipeline.stages.piv.choose_windows`) at the reference sampling, scaled up to the images'."""
    from ..config import scale_px
    from ..stages import piv as piv_mod

    factor, piv = sampling["factor"], settings.piv
    if factor == 1 or piv.windows is not None:
        return settings
    width = piv_mod.cell_width_px(cells[0].mask)
    max_displacement_px = piv.max_displacement_um / acq.pixel_size_um * piv.frame_separation
    chosen = piv_mod.choose_windows(max_displacement_px / factor, width / factor, final_passes=piv.final_passes)
    windows = scale_px(chosen, factor)
    sampling.setdefault("scaled", {})["piv.windows"] = windows
    return dataclasses.replace(settings, piv=dataclasses.replace(piv, windows=windows))


def _fixed_pattern_frames(data: SequenceData, objects: np.ndarray, drift, settings) -> np.ndarray | None:
    """A model of the camera's static per-pixel pattern in every registered actin frame, or None.

    The pattern's variance is estimated in the camera's frame (the raw actin
    frames and blank, away from the cell and the other objects); when it
    stands out of its standard error by ``settings.fixed_pattern_significance``
    (``objects``: the cell and other objects in any frame, :func:`pipeline.stages.mask.footprint`),
    the model is white noise of that variance (fixed seed: the run is
    reproducible) shifted like each frame by the registration, for
    :func:`pipeline.stages.piv.actin_flow`.
    """
    from ..stages import preprocess, registration

    if not settings.fixed_pattern or not settings.highpass_px or settings.method != "openpiv":
        return None
    var, se = preprocess.fixed_pattern_variance(data.actin, data.blank, objects)
    if not np.isfinite(var) or var <= settings.fixed_pattern_significance * se:
        log.info("camera fixed pattern: variance %.2g +- %.2g ADU^2, not significant (no correction)", var, se)
        return None
    log.info(
        "camera fixed pattern: variance %.3g +- %.2g ADU^2 (SD %.2f ADU), its correlation subtracted in the PIV",
        var,
        se,
        np.sqrt(var),
    )
    pattern = np.random.default_rng(0).standard_normal(data.actin.shape[1:]) * np.sqrt(var)
    out = np.empty(data.actin.shape, np.float32)  # frame by frame: no float64 stack
    for k, shift in enumerate(drift.frames_xy):
        out[k] = registration.shift_image(pattern, shift)
    return out


def analyse_sequence(
    data: SequenceData, acq: Acquisition, settings: Settings, timer: Timer | None = None
) -> SequenceAnalysis:
    """Run every stage on the images of one sequence.

    Parameters
    ----------
    data : SequenceData
        The loaded images.
    acq : Acquisition
        Pixel size (um), frame interval (s), track width (um), gel modulus (kPa).
    settings : Settings
        Stage settings.
    timer : Timer, optional
        Collects per-stage wall time.

    Returns
    -------
    SequenceAnalysis

    Raises
    ------
    AnalysisError
        When a stage cannot analyse the data (no cell, too few beads, ...).
    FitError
        When the data do not determine xi.
    """
    from ..stages import beads as beads_mod
    from ..stages import mask as mask_mod
    from ..stages import piv as piv_mod
    from ..stages import preprocess, projection, registration

    timer = timer or Timer()
    px = acq.pixel_size_um
    n = settings.sequence.max_frames
    if n is not None:
        data = dataclasses.replace(data, actin=data.actin[:n], beads=data.beads[:n])
    with timer("preprocess"):
        data, hot = preprocess.repair_sequence(data, settings.preprocess)
    with timer("segment"):
        track = dict(track_width_um=acq.track_width_um, track_angle_deg=acq.track_angle_deg)
        # where the cell and its neighbours (they deform the gel too) have been: the far field keeps away
        # from it, by a margin so wide that the frames binned 2 x 2 tell it well enough
        exclude = mask_mod.footprint(data.actin, blank=data.blank, pixel_size_um=px, settings=settings.mask, **track)
    with timer("beads"):
        # once, for both the registration's far field and the displacements
        located = beads_mod.locate_sequence(data.beads, data.rest, settings.beads)
        settings, sampling = _sampled(settings, located.settings.psf_sigma_px)
    with timer("register"):
        drift = registration.estimate_drift(
            data.beads, data.rest, exclude, pixel_size_um=px, settings=settings.registration, located=located
        )
        actin, blank, rest = _registered_images(data, drift)
    with timer("segment"):
        cells = _aligned_cells(_segment(actin, blank, acq, settings))
    settings = _sampled_windows(settings, sampling, cells, acq)
    with timer("beads"):
        bead_table = beads_mod.bead_displacements(
            data.rest,
            data.beads,
            drift,
            pixel_size_um=px,
            settings=settings.beads,
            rest_beads=located.rest,
            frame_beads=list(located.frames),
        )
    with timer("piv"):
        static = _fixed_pattern_frames(data, exclude, drift, settings.piv)
        flow = piv_mod.actin_flow(
            actin, cells, frame_interval_s=acq.frame_interval_s, pixel_size_um=px, settings=settings.piv, static=static
        )
    motion = cell_motion(cells, acq.frame_interval_s, px, significance=settings.fit.translation_significance)
    with timer("project"):
        # a crawling cell moves between the two frames of a PIV pair: its vectors are
        # placed on the cell of the pair's mid-time (a static cell needs no such step)
        flow_cells = projection.midway_cells(cells, settings.piv.frame_separation) if motion.translating else cells
        flow_proj, points, slope, profile, flow_support = _projected(flow, bead_table, cells, flow_cells, acq, settings)
    length_um = float(np.median([c.length_px for c in cells])) * px
    with timer("fit"):
        fit = _fit(points, flow, flow_proj, flow_support, slope, length_um, motion, acq, settings)
    row = _report_row(acq, length_um, slope, motion, fit, points, data.actin.shape[0], drift)
    return SequenceAnalysis(
        row=row,
        cells=cells,
        drift=drift,
        beads=bead_table,
        piv=flow,
        flow=flow_proj,
        points=points,
        profile=profile,
        fit=fit,
        slope=slope,
        actin0=actin[0],
        rest=rest,
        timings=dict(timer.seconds),
        sampling=sampling,
    )


def _fit(
    points: pd.DataFrame,
    flow: pd.DataFrame,
    flow_proj: pd.DataFrame,
    flow_support: Any,
    slope: Any,
    length_um: float,
    motion: CellMotion,
    acq: Acquisition,
    settings: Settings,
) -> Any:
    """The fit of xi (:func:`pipeline.model.friction.fit_friction`) to the beads under the cell, in SI units."""
    from ..model import friction

    return friction.fit_friction(
        points["x"].to_numpy(float),
        points["u_um"].to_numpy(float) * 1e-6,
        slope.v1 * 1e-6,
        length_um * 1e-6,
        acq.track_width_um * 1e-6,
        acq.young_modulus_kpa * 1e3,
        flow_x=flow_proj["x"].to_numpy(float),
        flow_v=flow_proj["v_um_per_s"].to_numpy(float) * 1e-6,
        flow_groups=flow_proj["frame"].to_numpy(),
        y=points["y_um"].to_numpy(float) * 1e-6,
        # the scene model must not be chosen on segmentation noise: only a translating cell moves
        cell_speed=motion.speed * 1e-6 if motion.translating else 0.0,
        # a bead's rest-image localisation error is shared by all its frames: resample beads
        groups=points["bead"].to_numpy(),
        group_name="beads",
        settings=settings.fit,
        gel_thickness_m=None if acq.gel_thickness_um is None else acq.gel_thickness_um * 1e-6,
        flow_window_m=(
            float(np.median(flow["window_px"])) * acq.pixel_size_um * 1e-6
            if "window_px" in flow and len(flow)
            else None
        ),
        flow_support=flow_support,
        # beads spread through the gel's top layer move less than its surface (absent: on the surface)
        bead_layer_m=(acq.bead_layer_um or 0.0) * 1e-6,
    )


def _report_row(
    acq: Acquisition,
    length_um: float,
    slope: Any,
    motion: CellMotion,
    fit: Any,
    points: pd.DataFrame,
    n_frames: int,
    drift: Any,
) -> dict[str, Any]:
    """The sequence's results, in the units their names say (the report row, less condition and status)."""
    return {
        "young_modulus_kpa": acq.young_modulus_kpa,
        "cell_length_um": length_um,
        "track_width_um": acq.track_width_um,
        "epsilon": 2 * acq.track_width_um / length_um,
        "v1_um_per_s": slope.v1,
        "v1_std_um_per_s": slope.v1_std,
        "cell_speed_um_per_s": motion.speed,
        "rear_speed_um_per_s": motion.rear,
        "front_speed_um_per_s": motion.front,
        "translating": motion.translating,
        "xi_pa_s_per_m": fit.xi,
        "xi_low_pa_s_per_m": fit.xi_low,
        "xi_high_pa_s_per_m": fit.xi_high,
        "xi_m0_pa_s_per_m": fit.xi_m0,
        "xi_static_pa_s_per_m": fit.xi_static,
        "xi_identifiability": fit.identifiability,
        "motile_model": fit.motile_model,
        "motile_fallback_reason": fit.fallback_reason,
        "alpha": fit.crawling.alpha,
        "alpha_low": fit.crawling.alpha_low,
        "alpha_high": fit.crawling.alpha_high,
        "eta_h_pa_s_m": fit.crawling.eta_h,
        "gamma": fit.crawling.gamma,
        "delta_v_um_per_s": fit.crawling.delta_v * 1e6,
        "vm_um_per_s": fit.crawling.vm * 1e6,
        "predicted_speed_um_per_s": fit.crawling.predicted_speed * 1e6,
        "r2": fit.r2,
        "n_beads": int(points["bead"].nunique()),
        "n_points": int(len(points)),
        "n_frames": int(n_frames),
        "model": fit.model,
        "model_reason": fit.choice.reason,
        "xi_interval": fit.interval,
        "drift_max_px": float(np.max(np.abs(np.vstack([drift.frames_xy, drift.rest_xy])))),
        "gel_thickness_um": float("nan") if acq.gel_thickness_um is None else acq.gel_thickness_um,
        "substrate": fit.substrate.model,
        "thickness_effect": fit.substrate.thickness_effect,
        "substrate_reason": fit.substrate.reason,
        "bead_layer_um": fit.bead_layer_m * 1e6,
    }


def sequence_dir(out_dir: Path, info: SequenceInfo) -> Path:
    """The output folder of one sequence: ``out_dir/sequences/<condition>/<sequence>``."""
    return out_dir / "sequences" / info.condition / info.name


def write_sequence_outputs(analysis: SequenceAnalysis, acq: Acquisition, out: Path, *, draw: bool = True) -> None:
    """Tables, QC figures and their thumbnails (unless not ``draw``) of one analysed sequence, written into ``out``."""
    from ..report import figures
    from ..report.html import write_thumbnails

    write_csv(analysis.profile, out / "profile.csv")
    write_csv(analysis.beads, out / "beads.csv")
    write_csv(analysis.points, out / "beads_under_cell.csv")
    write_csv(analysis.flow, out / "flow.csv")
    drift = pd.DataFrame(analysis.drift.frames_xy, columns=["dx_px", "dy_px"]).assign(
        frame=np.arange(len(analysis.drift.frames_xy))
    )
    write_csv(
        pd.concat(
            [
                drift,
                pd.DataFrame(
                    {"frame": ["rest"], "dx_px": [analysis.drift.rest_xy[0]], "dy_px": [analysis.drift.rest_xy[1]]}
                ),
            ]
        ),
        out / "drift.csv",
    )
    if draw:
        figures.write_sequence_figures(analysis, acq, out)
        write_thumbnails(out)


def process_sequence(
    info: SequenceInfo,
    settings: Settings,
    out_dir: Path,
    *,
    inputs: dict[str, Any] | None = None,
    on_stage: Callable[[str], Any] | None = None,
) -> dict[str, Any]:
    """Load, analyse and write one sequence; never raises for a failure of the analysis.

    The sequence's folder (:func:`sequence_dir`) is replaced whole and
    atomically: an interrupted run leaves the previous folder as it was, and a
    sequence that now fails leaves only its ``row.json`` (no stale figures).

    Parameters
    ----------
    info : SequenceInfo
        The sequence.
    settings : Settings
        Stage settings.
    out_dir : Path
        The run's output folder.
    inputs : dict, optional
        What the analysis depends on (:func:`pipeline.run.resume.fingerprint`),
        recorded in ``row.json`` so that a later run can tell whether it changed.
    on_stage : callable, optional
        Called with each stage's name as it starts.

    Returns
    -------
    dict
        The report row (``status`` is ``ok`` or ``failed: <reason>``) with
        ``seconds``, ``timings`` (seconds per stage), ``analysed_at`` and, for
        an unexpected error, its ``traceback``.
    """
    timer = Timer(on_stage)
    row: dict[str, Any] = {
        "condition": info.condition,
        "sequence": info.name,
        "young_modulus_kpa": info.declared["young_modulus_kpa"][0],
        "track_width_um": info.declared["track_width_um"][0],
    }
    start = time.perf_counter()
    with atomic_dir(sequence_dir(out_dir, info)) as folder:
        with sequence_context(f"{info.condition}/{info.name}") as warnings:
            for message in info.warnings:
                log.warning("%s", message)
            try:
                with timer("load"):
                    data = load_sequence(info)
                for message in data.warnings:
                    log.warning("%s", message)
                # the values used and where each came from (TOML file or image metadata), for run.json
                row["acquisition"] = {
                    k: {"value": v, "source": data.sources[k]}
                    for k, v in dataclasses.asdict(data.acquisition).items()
                    if k in data.sources
                }
                analysis = analyse_sequence(data, data.acquisition, settings, timer)
                with timer("write"):
                    write_sequence_outputs(analysis, data.acquisition, folder, draw=settings.sequence.figures)
                row.update(analysis.row, status="ok", sampling=analysis.sampling)
            except (PipelineError, FitError) as exc:
                row["status"] = f"failed: {exc}"
            except Exception as exc:  # a bug must not stop the other sequences; it is logged in full
                row["status"] = f"failed: internal error ({type(exc).__name__}: {exc})"
                row["traceback"] = traceback.format_exc()
        if row["status"] != "ok":  # what a failed analysis managed to write is not a result
            _empty(folder)
        row["warnings"] = "; ".join(dict.fromkeys(warnings))
        row["seconds"] = time.perf_counter() - start
        row["timings"] = dict(timer.seconds)
        row["analysed_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        if inputs is not None:
            row["inputs"] = inputs
        write_json(row, folder / ROW_FILE)
    return row


def _empty(folder: Path) -> None:
    for child in folder.iterdir():
        if child.is_dir():
            shutil.rmtree(child)
        else:
            child.unlink()
