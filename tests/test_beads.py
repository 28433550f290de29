"""Specification of bead localisation and displacements (pipeline.beads).

Scenes (tests/_bead_scenes.py): pixel-integrated Gaussian beads (PSF SD
1.5 px) with Poisson photon noise, 3 photons read noise and a 100 ADU camera
offset; a known displacement under an elliptic cell (up to 3-4 px), known
drift; pixel size 0.2 um.
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy import integrate
from scipy.spatial import cKDTree

from _bead_scenes import make_scene, score_displacements
from pipeline.stages.beads import (
    bead_displacements,
    estimate_noise,
    estimate_psf_sigma,
    localization_crlb,
    locate_beads,
    locate_sequence,
    render_spots,
)
from pipeline.config import BeadSettings, RegistrationSettings
from pipeline.errors import AnalysisError
from pipeline.stages.registration import estimate_drift

PX_UM = 0.2
REG = RegistrationSettings(cell_margin_um=3.0)


# ---------------------------------------------------------------- image model
def test_render_spots_integrates_the_gaussian_over_each_pixel():
    xy, sigma, amp = np.array([[5.3, 4.8]]), 1.2, 1000.0
    img = render_spots((10, 10), xy, amp, sigma)
    g = lambda y, x: (
        amp * np.exp(-((x - xy[0, 0]) ** 2 + (y - xy[0, 1]) ** 2) / (2 * sigma**2)) / (2 * np.pi * sigma**2)
    )  # noqa: E731
    for r, c in [(5, 5), (4, 6), (7, 3), (0, 0)]:
        ref, _ = integrate.dblquad(g, c - 0.5, c + 0.5, r - 0.5, r + 0.5, epsabs=1e-12, epsrel=1e-12)
        # erf-based pixel integral vs adaptive quadrature: same to 1e-9 relative.
        assert img[r, c] == pytest.approx(ref, rel=1e-9, abs=1e-12)


def test_crlb_tends_to_the_photon_limit_without_background():
    # Without background and with pixels small against the PSF, the bound is
    # sqrt((sigma^2 + 1/12) / N) (Thompson et al. 2002, Mortensen et al. 2010).
    n, sigma = 1e4, 6.0
    assert localization_crlb(n, sigma, 0.0) == pytest.approx(np.sqrt((sigma**2 + 1 / 12) / n), rel=0.01)
    # With background b per px: the approximation of Rieger & Stallinga (2014),
    # var = sa^2 / N (1 + 4 tau + sqrt(2 tau / (1 + 4 tau))), tau = 2 pi sa^2 b / N,
    # sa^2 = sigma^2 + 1/12, is within a few % of the exact bound.
    sa2, b = 1.5**2 + 1 / 12, 100.0
    tau = 2 * np.pi * sa2 * b / n
    approx = np.sqrt(sa2 / n * (1 + 4 * tau + np.sqrt(2 * tau / (1 + 4 * tau))))
    assert localization_crlb(n, 1.5, b) == pytest.approx(approx, rel=0.03)


def _isolated_field(amplitude, background, seed, n=120, shape=(256, 256), sigma=1.5):
    """Beads on a jittered grid (>= 20 px apart): localisation without crowding."""
    rng = np.random.default_rng(seed)
    g = np.arange(12, shape[0] - 12, 21.0)
    gx, gy = np.meshgrid(g, g)
    xy = np.column_stack([gx.ravel(), gy.ravel()]) + rng.uniform(-0.5, 0.5, (gx.size, 2))
    mu = render_spots(shape, xy, amplitude, sigma, background)
    img = rng.poisson(mu) + rng.normal(0, 3.0, shape) + 100.0
    return img, xy


def _rms_error(found, xy):
    """Per-axis RMS error of the detected beads, and the detected fraction."""
    d, j = cKDTree(found[["x", "y"]].to_numpy()).query(xy)
    hit = d < 1.0
    err = found[["x", "y"]].to_numpy()[j[hit]] - xy[hit]
    return np.sqrt(np.mean(err**2)), np.mean(hit)


@pytest.mark.parametrize("amplitude", [3000.0, 600.0], ids=["realistic", "poor"])
def test_gaussian_refinement_reaches_the_cramer_rao_bound(amplitude):
    img, xy = _isolated_field(amplitude, 100.0, seed=10)
    found = locate_beads(img, settings=BeadSettings(refine="gaussian"))
    rms, detected = _rms_error(found, xy)
    crb = localization_crlb(amplitude, 1.5, 100.0, 3.0)
    # 144 beads x 2 axes: the RMS is known to ~6 %; least squares on
    # background-dominated pixels is within a few % of maximum likelihood.
    assert rms <= 1.15 * crb
    # At peak 4 noise SDs one bead in ~100 may be missed.
    assert detected >= (1.0 if amplitude > 1000 else 0.97)


@pytest.mark.parametrize("fit_sigma", [False, True])
def test_the_fits_normal_equations_are_those_of_the_finite_difference_jacobian(fit_sigma):
    from pipeline.stages.beads import _normal_equations, _patches, _pixel_fractions

    rng = np.random.default_rng(7)
    im = rng.normal(100.0, 5.0, (20, 24))
    xy = np.array([[7.3, 8.6], [0.4, 18.8], [22.9, 1.2]])  # the last two: patches cut by the border
    pt = _patches(im, xy, 4)
    px, py = xy[:, 0] + 0.2, xy[:, 1] - 0.1
    amp, bg, sg = np.array([900.0, 500.0, 700.0]), np.array([98.0, 101.0, 99.0]), np.array([1.3, 1.1, 1.6])

    def model(p):  # the patch model of every spot (N, W*W), masked by the pixels inside
        ex, ey = _pixel_fractions(pt.col_edges, p[0], p[4]), _pixel_fractions(pt.row_edges, p[1], p[4])
        return ((p[3][:, None, None] + p[2][:, None, None] * ey[:, :, None] * ex[:, None, :]) * pt.w).reshape(3, -1)

    params = [px, py, amp, bg, sg]
    npar = 5 if fit_sigma else 4
    jac = []
    for k in range(npar):
        h = 1e-5 * max(1.0, float(np.abs(params[k]).max()))
        up = [q + h * (i == k) for i, q in enumerate(params)]
        down = [q - h * (i == k) for i, q in enumerate(params)]
        jac.append((model(up) - model(down)) / (2 * h))
    J = np.stack(jac, axis=-1)  # (N, W*W, npar)
    res = (pt.data - model(params).reshape(pt.data.shape)) * pt.w
    ex, ey = _pixel_fractions(pt.col_edges, px, sg), _pixel_fractions(pt.row_edges, py, sg)
    A, b = _normal_equations(pt, px, py, amp, sg, ex, ey, res, fit_sigma)
    want_A = np.swapaxes(J, 1, 2) @ J
    want_b = (np.swapaxes(J, 1, 2) @ res.reshape(3, -1, 1))[..., 0]
    # central differences at h ~1e-5 of the parameter: truncation ~h^2 and rounding ~1e-16 / h,
    # ~1e-7 relative on the largest entries; 1e-5 of each matrix's largest entry is well above
    # that and far below any wrong factor or term (those change entries by O(1) relative)
    assert np.abs(A - want_A).max() <= 1e-5 * np.abs(want_A).max()
    assert np.abs(b - want_b).max() <= 1e-5 * np.abs(want_b).max()


@pytest.mark.parametrize("amplitude", [3000.0, 600.0], ids=["realistic", "poor"])
def test_trackpy_centroid_is_close_to_the_bound_on_isolated_beads(amplitude):
    img, xy = _isolated_field(amplitude, 100.0, seed=11)
    found = locate_beads(img, settings=BeadSettings(refine="centroid"))
    rms, detected = _rms_error(found, xy)
    crb = localization_crlb(amplitude, 1.5, 100.0, 3.0)
    # The issue measured 1.05-1.2x for a diameter of ~6 sigma; 1.3 with the
    # ~6 % uncertainty of the RMS.
    assert rms <= 1.3 * crb
    assert detected >= (1.0 if amplitude > 1000 else 0.97)


def test_noise_and_psf_are_measured_from_the_image():
    img, _ = _isolated_field(3000.0, 100.0, seed=12)
    # Background 100 photons + 3^2 read noise: SD sqrt(109). The photon noise
    # and curvature of the beads (7 % of the pixels) raise the MAD of the
    # mixed difference by ~5 %; it only sets the detection threshold.
    assert estimate_noise(img) == pytest.approx(np.sqrt(109.0), rel=0.08)
    # Median of ~100 free-width fits: within 3 % of 1.5 px.
    assert estimate_psf_sigma(img) == pytest.approx(1.5, rel=0.03)


def test_minmass_from_the_noise_keeps_pure_noise_almost_free_of_beads():
    rng = np.random.default_rng(13)
    noise = rng.poisson(100.0, (256, 256)) + rng.normal(0, 3.0, (256, 256)) + 100.0
    spots, _ = _isolated_field(600.0, 100.0, seed=13)
    n_false = 0
    try:
        n_false = len(locate_beads(noise, settings=BeadSettings(psf_sigma_px=1.5)))
    except AnalysisError:
        pass
    # The threshold is set just above the largest noise mass (~0.16 sigma d^2).
    assert n_false <= 3
    assert len(locate_beads(spots, settings=BeadSettings(psf_sigma_px=1.5))) >= 140


def test_an_empty_bead_image_raises_a_clear_error():
    rng = np.random.default_rng(14)
    empty = rng.normal(100.0, 5.0, (128, 128))
    with pytest.raises(AnalysisError, match="no bright spot|no bead"):
        locate_beads(empty)
    flat = np.full((128, 128), 100.0)
    with pytest.raises(AnalysisError, match="no bead"):
        locate_beads(flat, settings=BeadSettings(psf_sigma_px=1.5))


# ---------------------------------------------------------------- displacements
def _located_run(scene, bead_settings=BeadSettings()):
    """As the pipeline runs: beads located once, used by the registration and the displacements."""
    located = locate_sequence(scene.stack, scene.rest, bead_settings)
    drift = estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=REG, located=located)
    table = bead_displacements(
        scene.rest,
        scene.stack,
        drift,
        pixel_size_um=PX_UM,
        settings=bead_settings,
        rest_beads=located.rest,
        frame_beads=list(located.frames),
    )
    return located, drift, table


def _run(scene, bead_settings=BeadSettings()):
    _, _, table = _located_run(scene, bead_settings)
    return table, score_displacements(scene, table)


def _disp_crb(scene):
    # A displacement is the difference of two positions: sqrt(2) x the bound.
    return np.sqrt(2) * localization_crlb(scene.amplitude, scene.sigma, scene.background, scene.read_noise)


@pytest.fixture(scope="module")
def realistic():
    scene = make_scene(density=0.006, half_axes=(70.0, 22.0), seed=20)
    return (scene,) + _run(scene)


def test_displacement_table_is_tidy_with_every_bead_in_every_frame(realistic):
    scene, table, _ = realistic
    for col in ["bead", "frame", "x_px", "y_px", "x_um", "y_um", "dx_um", "dy_um"]:
        assert col in table.columns
    T = len(scene.drift_xy)
    # Default min_track_fraction 1: every kept bead has all frames.
    assert (table.groupby("bead")["frame"].nunique() == T).all()
    assert np.allclose(table["dx_um"], table["dx_px"] * PX_UM)
    assert table.groupby("bead")[["x_px", "y_px"]].nunique().max().max() == 1


def test_displacements_at_realistic_snr(realistic):
    scene, _, s = realistic
    # Wrong links (off by > 1 px) are rare; >= 85 % of the isolated beads are
    # followed in every frame (the rest: drift takes them out of some frame's
    # border margin, or a noise-limited miss).
    assert s["mislinked"] <= 0.01
    assert s["completeness"] >= 0.85
    # Under the cell (displacement up to 3 px): near the bound of a difference
    # of two localisations (merged close pairs add a little).
    assert s["n_under"] >= 40  # ~29 beads under the cell x 4 frames expected, minus merged pairs
    assert s["rms_under"] <= 1.3 * _disp_crb(scene)


def test_displacements_at_poor_snr():
    scene = make_scene(amplitude=600.0, seed=21)
    _, s = _run(scene)
    # At 4 noise SDs per peak, localisation tails of merged or faint beads
    # give a few % of rows off by > 1 px.
    assert s["mislinked"] <= 0.06
    assert s["completeness"] >= 0.7
    assert s["rms_under"] <= 1.3 * _disp_crb(scene)


def test_displacements_in_a_crowded_field_near_the_bead_spacing():
    # 0.015 beads/px^2 (0.37 beads/um^2 at 0.2 um/px): nearest-neighbour
    # distance ~4 px, displacement at the tips 4 px.
    scene = make_scene(density=0.015, peak_px=4.0, seed=22)
    table, s = _run(scene)
    assert s["mislinked"] <= 0.02
    assert s["completeness"] >= 0.7
    assert s["rms_under"] <= 0.25
    # The largest displacements (near the tips) are measured too.
    assert np.max(np.hypot(table["dx_px"], table["dy_px"])) >= 3.0


def test_displacements_twice_the_bead_spacing_are_followed_in_a_smooth_field():
    # Crowded (nearest neighbour ~4.5 px) with 8 px at the tips of a large
    # cell (half axes 100 x 40 px): nearest-neighbour linking from the rest
    # position would fail; the multi-pass correlation prediction and the
    # temporal sweep follow it.
    scene = make_scene(half_axes=(100.0, 40.0), peak_px=8.0, density=0.012, seed=26)
    table, s = _run(scene)
    assert s["mislinked"] <= 0.01
    assert s["completeness"] >= 0.7
    assert s["rms_under"] <= 0.2
    # The largest displacements are measured (within ~0.5 px of the peak).
    assert np.max(np.hypot(table["dx_px"], table["dy_px"])) >= 7.5


def _kept_under_cell(scene, located, drift, table):
    """(located, kept): true beads under the cell located in the rest image
    (within 1 px) and kept in the table (a row within 1 px of their rest
    position)."""
    H, W = scene.cell.shape
    q = scene.beads_xy
    under = scene.cell[np.clip(np.rint(q[:, 1]).astype(int), 0, H - 1), np.clip(np.rint(q[:, 0]).astype(int), 0, W - 1)]
    located = located.rest[["x", "y"]].to_numpy() - drift.rest_xy
    is_located = cKDTree(located).query(q[under])[0] < 1.0
    kept_xy = table.groupby("bead")[["x_px", "y_px"]].first().to_numpy()
    is_kept = cKDTree(kept_xy).query(q[under])[0] < 1.0
    return int(is_located.sum()), int(np.sum(is_kept & is_located))


def test_a_steep_field_of_2_to_3_bead_spacings_is_followed_without_wrong_links():
    # Soft gel under a cell on a narrow track: 10 px (2.4x the nearest-
    # neighbour distance of ~4.2 px) at the tips, a kink at the tips and a
    # drop across the track edges, gradients up to ~0.9 px/px. The previous
    # linking (32 px median-filtered correlation, local plane, fixed 1 px
    # outlier floor) kept 5 of the 36 located beads under the cell and nothing
    # beyond 4.4 px; the lost beads are the largest displacements.
    scene = make_scene(shape=(256, 320), field="steep", half_axes=(90.0, 16.0), peak_px=10.0, density=0.012, seed=27)
    found, drift, table = _located_run(scene)
    s = score_displacements(scene, table)
    located, kept = _kept_under_cell(scene, found, drift, table)
    # Measured 29 of 36 (0.81; 0.80-0.92 over seeds 27-30); most of the rest
    # are close pairs located as one blend, whose position jumps between
    # frames or whose partner is lost in one frame.
    assert located >= 30 and kept >= 0.7 * located
    # Wrong links stay rare (measured 0.1 % of the rows off by > 1 px,
    # 0.1-0.3 % over seeds 27-30).
    assert s["mislinked"] <= 0.01
    assert s["rms_under"] <= 0.2  # measured 0.15 px (blends included)
    # The peak displacement is measured (true 9.6 px; measured 9.1).
    assert np.max(np.hypot(table["dx_px"], table["dy_px"])) >= 8.5


def test_rejection_rules_are_reported(realistic):
    _, table, _ = realistic
    for key in ("rest_beads", "unlinked", "outliers", "outside", "kept_beads"):
        assert key in table.attrs
    assert table.attrs["kept_beads"] == table["bead"].nunique()


def test_no_bead_followed_raises_a_clear_error():
    scene = make_scene(seed=23, n_frames=2)
    drift = estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=REG)
    # A drift 30 px off for the rest image: no rest bead finds its partner.
    wrong = dataclasses.replace(drift, rest_xy=drift.rest_xy + 30.0)
    with pytest.raises(AnalysisError, match="incoherent|no bead could be followed"):
        bead_displacements(scene.rest, scene.stack, wrong, pixel_size_um=PX_UM)


def test_beads_are_located_once_for_the_registration_and_the_displacements(monkeypatch):
    import pipeline.stages.beads as beads_mod

    scene = make_scene(shape=(128, 128), n_frames=2, half_axes=(30.0, 10.0), seed=24)
    located = locate_sequence(scene.stack, scene.rest)
    calls = []
    real = beads_mod.locate_beads
    monkeypatch.setattr(beads_mod, "locate_beads", lambda *a, **k: calls.append(1) or real(*a, **k))
    drift = estimate_drift(scene.stack, scene.rest, scene.cell, pixel_size_um=PX_UM, settings=REG, located=located)
    bead_displacements(
        scene.rest, scene.stack, drift, pixel_size_um=PX_UM, rest_beads=located.rest, frame_beads=list(located.frames)
    )
    assert calls == []  # given the located beads, neither stage locates again
    # without them, each stage locates what it needs itself: the rest image and the 2 frames
    bead_displacements(scene.rest, scene.stack, drift, pixel_size_um=PX_UM)
    assert len(calls) == 3


def test_every_image_of_a_sequence_is_located_with_the_psf_of_frame_0():
    scene = make_scene(shape=(128, 128), n_frames=2, half_axes=(30.0, 10.0), seed=24)
    located = locate_sequence(scene.stack, scene.rest)
    sigma = estimate_psf_sigma(scene.stack[0])
    assert located.settings.psf_sigma_px == pytest.approx(sigma)
    for found in (*located.frames, located.rest):
        assert found.attrs["psf_sigma_px"] == pytest.approx(sigma)
    # a given PSF is kept
    assert locate_sequence(scene.stack, scene.rest, BeadSettings(psf_sigma_px=1.7)).rest.attrs["psf_sigma_px"] == 1.7


def test_an_image_without_beads_is_named_in_the_error():
    scene = make_scene(shape=(128, 128), n_frames=2, half_axes=(30.0, 10.0), seed=24)
    with pytest.raises(AnalysisError, match="rest bead image"):
        locate_sequence(scene.stack, np.full(scene.rest.shape, 100.0), BeadSettings(psf_sigma_px=1.5))
    with pytest.raises(AnalysisError, match="bead frame 1"):
        locate_sequence(np.stack([scene.stack[0], np.full(scene.rest.shape, 100.0)]), scene.rest)


def test_defocused_beads_are_recognised_by_their_psf_width():
    from scipy.spatial import cKDTree

    from pipeline.stages.beads import drop_wide_beads

    rng = np.random.default_rng(11)
    shape = (160, 160)
    focus = rng.uniform(6, 154, (120, 2))
    deep = rng.uniform(6, 154, (40, 2))  # a quarter of the beads below the surface
    img = render_spots(shape, focus, 3000.0, 1.2, 30.0) + render_spots(shape, deep, 3000.0, 2.2, 0.0)
    img = rng.poisson(img).astype(float) + 100.0
    found = locate_beads(img, settings=BeadSettings(psf_sigma_px=1.2))
    kept = drop_wide_beads(img, found, 1.2, 1.3)
    xy = found[["x", "y"]].to_numpy()
    is_deep = cKDTree(deep).query(xy)[0] < 1.0
    # in-focus beads with no neighbour within 4 px (a pair fits as one wide spot)
    d_all, _ = cKDTree(np.vstack([focus, deep])).query(xy, k=2)
    isolated = (cKDTree(focus).query(xy)[0] < 1.0) & (d_all[:, 1] > 4.0)
    kept_xy = kept[["x", "y"]].to_numpy()
    was_kept = cKDTree(kept_xy).query(xy)[0] < 1e-9
    assert is_deep.sum() >= 10  # enough defocused beads are located to judge
    assert not was_kept[is_deep].any()  # every located defocused bead is dropped
    assert was_kept[isolated].mean() >= 0.95  # and almost no isolated in-focus one
    assert kept.attrs["wide_beads"] == len(found) - len(kept)


def test_every_frame_is_located_with_the_psf_found_on_the_reference():
    from pipeline.stages.beads import with_psf_of

    found = pd.DataFrame({"x": [3.0], "y": [4.0]})
    found.attrs["psf_sigma_px"] = 1.8  # what locate_beads measured
    assert with_psf_of(BeadSettings(), found).psf_sigma_px == 1.8
    given = BeadSettings(psf_sigma_px=1.8)
    assert with_psf_of(given, found) is given  # nothing to change
    # a table that does not say: the settings' own, else the default, else left to measure
    bare = pd.DataFrame({"x": [3.0], "y": [4.0]})
    assert with_psf_of(BeadSettings(psf_sigma_px=2.0), bare, default=1.5).psf_sigma_px == 2.0
    assert with_psf_of(BeadSettings(), bare, default=1.5).psf_sigma_px == 1.5
    assert with_psf_of(BeadSettings(), bare).psf_sigma_px is None


def _scattered_links(scatter_px, n=400, seed=0):
    """One frame of links: a smooth field plus isotropic scatter (px) per axis."""
    rng = np.random.default_rng(seed)
    rxy = rng.uniform(0, 2000, size=(n, 2))
    field = 1e-3 * rxy  # a gentle stretch, well followed by the local fit
    disp = (field + rng.normal(0, scatter_px, size=(n, 2)))[None]
    return disp, np.zeros_like(disp), rxy, np.ones((1, n), bool)


def _counts():
    return {"outside": 0, "unlinked": 0, "outliers": 0}


@pytest.mark.parametrize("sigma_px", [1.3, 5.3])
def test_the_coherence_limit_follows_the_sampling(sigma_px):
    # Correct links scatter in proportion to the PSF (0.2 sigma here, as
    # measured on a 4x finely sampled scene: 1.08 px at sigma 5.3 px); random
    # links within the search radius by ~0.5 sigma or more. The first pass at
    # both samplings, the second is refused at both.
    from pipeline.stages.beads import _reject_outliers

    settings = BeadSettings()
    disp, bases, rxy, inside = _scattered_links(0.2 * sigma_px)
    _reject_outliers(disp, bases, rxy, inside, sigma_px, settings, _counts())
    disp, bases, rxy, inside = _scattered_links(max(1.0, 0.6 * sigma_px))
    with pytest.raises(AnalysisError, match="incoherent"):
        _reject_outliers(disp, bases, rxy, inside, sigma_px, settings, _counts())


def test_the_prediction_field_holds_a_few_frames_of_memory_whatever_the_number_of_windows(monkeypatch):
    # The correlation windows of a pass overlap 2-16 fold: correlated all at once, a 2048^2 frame's
    # windows held ~40 frame-sized float64 arrays (4.5 GB peak in the bead displacements of the
    # scaling scene). In batches (a quarter of this 512^2 frame here; the default, 2^21 px, is an
    # eighth of a 2048^2 one) the peak is the two images, their padded copies and the deformed
    # frame: ~7 frames measured, 12 allowed (38 unbatched).
    import tracemalloc

    from pipeline import synth
    from pipeline.stages import beads as beads_mod

    rng = np.random.default_rng(3)
    n = 512
    xy = rng.uniform(0, n, (int(0.011 * n * n), 2))
    bump = 6.0 * np.exp(-((xy - n / 2) ** 2).sum(axis=1) / (2 * (n / 6) ** 2))  # a cell's field, 6 px peak
    rest = synth.render_spots((n, n), xy, 1000.0, sigma_px=1.3) + 30 + rng.normal(0, 3, (n, n))
    moved = xy + [1.2, -0.7] + np.column_stack([bump, 0 * bump])
    frame = synth.render_spots((n, n), moved, 1000.0, sigma_px=1.3) + 30 + rng.normal(0, 3, (n, n))

    def predicted(batch):
        monkeypatch.setattr(beads_mod, "_WINDOW_BATCH_PIXELS", batch)
        tracemalloc.start()
        try:
            field = beads_mod.predict_displacement_field(rest, frame, (0.0, 0.0), window=24, max_displacement_px=34.0)
            return field(xy), tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    batched, peak = predicted(1 << 16)
    whole, _ = predicted(1 << 40)
    assert np.array_equal(batched, whole)  # each window is correlated on its own
    assert peak < 12 * rest.nbytes
