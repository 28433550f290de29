"""Specification of the drift registration (pipeline.registration).

Synthetic scenes (tests/_bead_scenes.py) have a known drift per frame and for
the rest image, and a known displacement of the gel under an elliptic "cell";
pixel size 0.2 um, cell margin 3 um (15 px).
"""

import numpy as np
import pytest

from _bead_scenes import make_scene
from pipeline.config import RegistrationSettings
from pipeline.errors import AnalysisError
from pipeline.stages.registration import estimate_drift, far_field_mask, shift_image, symmetric_far_field

PX_UM = 0.2
SETTINGS = RegistrationSettings(cell_margin_um=3.0)


def drift_errors(scene, drift):
    """(T, 2) errors of frames 1.. and (2,) error of the rest image (px)."""
    return drift.frames_xy[1:] - scene.drift_xy[1:], drift.rest_xy - scene.rest_xy


@pytest.fixture(scope="module")
def patch_scene():
    # A cell covering 15 % of the frame whose gel is displaced by 3 px as a
    # whole (plus contraction): the case that biases whole-frame registration.
    return make_scene(patch_px=(3.0, 0.0), half_axes=(80.0, 40.0), seed=1)


@pytest.fixture(scope="module")
def patch_drift(patch_scene):
    return estimate_drift(patch_scene.stack, patch_scene.rest, patch_scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)


@pytest.fixture(scope="module")
def poor_scene():
    # Peak 4 noise SDs above the background (600 photons on 100 / px).
    return make_scene(patch_px=(3.0, 0.0), half_axes=(80.0, 40.0), amplitude=600.0, seed=2)


def test_far_field_drift_is_within_0p05_px_rms_at_realistic_snr(patch_scene, patch_drift):
    d = patch_drift
    ef, er = drift_errors(patch_scene, d)
    rms = np.sqrt(np.mean(np.vstack([ef, er]) ** 2))
    # The target: 0.05 px RMS over frames and rest image.
    assert rms <= 0.05
    assert np.all(d.frames_xy[0] == 0)
    assert np.all(d.n_far_field >= SETTINGS.min_far_field_beads)


def test_far_field_drift_is_within_0p05_px_rms_at_poor_snr(poor_scene):
    d = estimate_drift(poor_scene.stack, poor_scene.rest, poor_scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)
    ef, er = drift_errors(poor_scene, d)
    # Same target at poor SNR: ~100 far-field beads at 0.22 px localisation
    # error each give ~0.03 px per axis.
    assert np.sqrt(np.mean(np.vstack([ef, er]) ** 2)) <= 0.05


def test_reported_standard_error_matches_the_actual_error(patch_scene, patch_drift):
    d = patch_drift
    ef, er = drift_errors(patch_scene, d)
    err = np.vstack([ef, er])
    sem = d.sem_px[1:]
    # Errors within 5 standard errors (a wrong SEM by a factor > ~2 fails).
    assert np.all(np.abs(err) <= 5 * sem[:, None])
    assert np.all(sem < 0.05)


def test_whole_frame_registration_of_the_rest_image_is_biased_by_the_cell(patch_scene, patch_drift):
    whole = estimate_drift(
        patch_scene.stack,
        patch_scene.rest,
        patch_scene.cell,
        pixel_size_um=PX_UM,
        settings=RegistrationSettings(method="whole-frame"),
    )
    far = patch_drift
    bias_whole = whole.rest_xy[0] - patch_scene.rest_xy[0]
    bias_far = far.rest_xy[0] - patch_scene.rest_xy[0]
    # The patch (3 px over 15 % of the frame) pulls the whole-frame estimate
    # by ~0.3 px towards it; the far field stays below 0.05 px.
    assert abs(bias_whole) >= 0.15
    assert abs(bias_far) <= 0.05
    assert abs(bias_whole) >= 4 * abs(bias_far)


def test_correlation_only_far_field_is_coarser_than_the_bead_refinement(patch_scene):
    coarse = estimate_drift(
        patch_scene.stack,
        patch_scene.rest,
        patch_scene.cell,
        pixel_size_um=PX_UM,
        settings=RegistrationSettings(cell_margin_um=3.0, refine_with_beads=False),
    )
    ef, er = drift_errors(patch_scene, coarse)
    # Correlation alone still meets ~0.1 px (the masked fill and taper work)...
    assert np.sqrt(np.mean(np.vstack([ef, er]) ** 2)) <= 0.1
    assert np.all(coarse.n_far_field == 0)


def test_large_rest_image_drift_is_recovered():
    scene = make_scene(rest_xy=(-41.3, 27.6), seed=3)
    d = estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)
    # Same accuracy target for a drift of ~50 px (17 % of the frame width).
    assert np.all(np.abs(d.rest_xy - scene.rest_xy) <= 0.05)


def test_rest_image_of_another_field_raises_a_clear_error():
    scene = make_scene(seed=4)
    other = make_scene(seed=5)
    with pytest.raises(AnalysisError, match="rest image.*does not overlap"):
        estimate_drift(scene.stack, other.rest, scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)


def test_rest_image_shifted_out_of_the_field_raises_a_clear_error():
    scene = make_scene(rest_xy=(215.0, 190.0), seed=6)
    with pytest.raises(AnalysisError, match="does not overlap"):
        estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)


def test_too_few_far_field_beads_raises_a_clear_error():
    scene = make_scene(density=0.0006, n_frames=2, seed=7)
    big_cell = np.zeros_like(scene.cell)
    big_cell[30:-30, 30:-30] = True
    with pytest.raises(AnalysisError, match="too few beads far from the cell"):
        estimate_drift(scene.stack, scene.rest, big_cell, pixel_size_um=PX_UM, settings=SETTINGS)


def test_far_field_excludes_the_cell_and_its_margin():
    cell = np.zeros((64, 64), bool)
    cell[30:34, 30:34] = True
    far = far_field_mask(cell.shape, cell, 5.0)
    # 5 px around the cell are excluded, 6 px away is far field.
    assert not far[31, 38] and not far[31, 30 - 5]
    assert far[31, 40] and far[31, 30 - 7]


def test_symmetric_far_field_is_its_own_point_reflection_about_the_cell():
    cell = np.zeros((60, 80), bool)
    cell[25:35, 10:30] = True  # off-centre cell, centre (19.5, 29.5)
    far = far_field_mask(cell.shape, cell, 4.0)
    sym = symmetric_far_field(far, (19.5, 29.5))
    ys, xs = np.nonzero(sym)
    # Every kept pixel's mirror (2c - p) is kept and is far field.
    assert np.all(sym[59 - ys, 39 - xs])
    assert np.all(far[sym]) and sym.sum() < far.sum()
    # Nothing beyond x = 39 (the mirror would leave the frame).
    assert not sym[:, 40:].any()


def _smooth_image(shape, shift_xy):
    """Sum of broad Gaussians, content displaced by shift (exactly known)."""
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    out = np.zeros(shape)
    for cx, cy, s, a in [(20.3, 30.1, 4.0, 1.0), (40.7, 25.2, 3.0, 0.7), (31.0, 44.4, 5.0, 0.5)]:
        out += a * np.exp(-((xx - cx - shift_xy[0]) ** 2 + (yy - cy - shift_xy[1]) ** 2) / (2 * s**2))
    return out


def test_shift_image_registers_a_frame_onto_the_reference():
    shift = (1.37, -2.61)
    ref = _smooth_image((64, 64), (0.0, 0.0))
    moved = _smooth_image((64, 64), shift)
    registered = shift_image(moved, shift)
    inner = (slice(8, -8), slice(8, -8))
    # Cubic spline interpolation of Gaussians of SD >= 3 px: error < 2e-3 of
    # the peak (a sign error would give ~0.5).
    assert np.max(np.abs(registered[inner] - ref[inner])) < 2e-3
    # Registering by the opposite shift is far off (the convention is tested).
    assert np.max(np.abs(shift_image(moved, (-shift[0], -shift[1]))[inner] - ref[inner])) > 0.2


def test_point_symmetric_far_field_cancels_the_residual_dipole_field_of_an_off_centre_cell():
    # Off-centre cell with a long-range (1/r^2, odd) contraction field of
    # ~0.7 px at 15 um from the cell: the far field is not at rest in the
    # frames, and the one-sided far field of an off-centre cell biases the
    # rest image's registration towards the cell.
    scene = make_scene(
        half_axes=(40.0, 12.0), centre_xy=(80.0, 100.0), dipole_px=3.0, density=0.012, n_frames=2, seed=31
    )
    one_sided = estimate_drift(
        scene.stack,
        scene.rest,
        scene.cell,
        pixel_size_um=PX_UM,
        settings=RegistrationSettings(cell_margin_um=3.0, symmetric_far_field=False),
    )
    sym = estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=SETTINGS)
    bias_one_sided = np.hypot(*(one_sided.rest_xy - scene.rest_xy))
    err_sym = sym.rest_xy - scene.rest_xy
    # Measured: 0.13 px one-sided, 0.02 px symmetric (half the beads: SEM 0.04).
    assert bias_one_sided >= 0.09
    assert np.hypot(*err_sym) <= 0.5 * bias_one_sided
    assert np.all(np.abs(err_sym) <= 3 * sym.sem_px[-1])
