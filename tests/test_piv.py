"""Actin PIV: sign and axis order, accuracy against a known flow, the table."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import ndimage as ndi
from scipy.special import erfc

from pipeline.config import PIVSettings, Settings, sampled_settings
from pipeline.errors import AnalysisError, InputError
from pipeline.stages.piv import actin_flow, choose_windows, normalized_median_outliers, piv_pair
from pipeline.stages.projection import flow_slope

PIXEL_UM = 0.2
DT_S = 5.0


def textured_frames(shape, displacement, seed=0, photons=1000.0, sigma=1.5, n_frames=2, envelope=None):
    """Frames of a band-limited random texture advected by ``displacement``
    (dx, dy) px per frame (arrays or scalars, Eulerian: frame k shows the
    texture at p - k d(p), centred on the middle frame), times an optional
    static envelope, with Poisson noise."""
    rng = np.random.default_rng(seed)
    pad = 24
    tex = ndi.gaussian_filter(rng.standard_normal((shape[0] + 2 * pad, shape[1] + 2 * pad)), sigma)
    tex /= tex.std()
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    dx, dy = (np.broadcast_to(np.asarray(d, float), shape) for d in displacement)
    env = np.ones(shape) if envelope is None else envelope
    frames = []
    for k in range(n_frames):
        t = k - (n_frames - 1) / 2
        sample = ndi.map_coordinates(tex, (yy - t * dy + pad, xx - t * dx + pad), order=3, mode="reflect")
        frames.append(rng.poisson(photons * (0.2 + env * (1 + 0.4 * sample).clip(0))).astype(float))
    return np.stack(frames)


def static_cell(shape, centre, angle_deg, length, width, v1_px):
    """Envelope (blurred capsule), mask, axis and the retrograde-like flow
    d = v1_px * x_norm along the axis (px per frame) of a static cell."""
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    axis = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    s = (xx - centre[0]) * axis[0] + (yy - centre[1]) * axis[1]
    t = -(xx - centre[0]) * axis[1] + (yy - centre[1]) * axis[0]
    h, r = (length - width) / 2, width / 2
    env = 0.5 * erfc((np.hypot(s - np.clip(s, -h, h), t) - r) / (np.sqrt(2) * 1.5))
    d = v1_px * 2 * s / length
    return env, env > 0.5, axis, (d * axis[0], d * axis[1])


# Tolerance on the median (px): the noise floor of 32 px windows at 1000
# photons is ~0.01 px; Farneback shows a ~0.01 px bias; DIS works on 8-bit
# images and its patch search leaves a 0.03-0.06 px bias here.
@pytest.mark.parametrize("method, tol", [("openpiv", 0.03), ("farneback", 0.03), ("dis", 0.08)])
def test_uniform_shift_has_image_signs_and_axis_order_on_a_non_square_image(method, tol):
    shift = (1.3, -2.4)  # +x right (columns), -y: up in the image
    a, b = textured_frames((128, 224), shift)
    field = piv_pair(a, b, settings=PIVSettings(method=method))
    assert field.u.shape == field.x.shape and field.x.shape[1] > field.x.shape[0]  # wide image
    assert np.all(np.diff(field.x, axis=1) > 0) and np.all(np.diff(field.y, axis=0) > 0)
    assert np.median(field.u) == pytest.approx(shift[0], abs=tol)
    assert np.median(field.v) == pytest.approx(shift[1], abs=tol)


def test_vector_positions_are_window_centres_in_pixel_centre_convention():
    a, b = textured_frames((96, 96), (0.5, 0.5))
    field = piv_pair(a, b, settings=PIVSettings(windows=(32,), overlap=0.5))
    # 32 px windows from pixel 0 to 31 are centred at 15.5 (OpenPIV says 16).
    assert field.x[0, 0] == pytest.approx(15.5) and field.y[0, 0] == pytest.approx(15.5)
    assert field.x[0, 1] - field.x[0, 0] == pytest.approx(16.0)


def test_multipass_recovers_a_known_flow_in_a_cell():
    shape = (200, 320)
    env, mask, axis, (dx, dy) = static_cell(shape, (161.2, 99.7), 20.0, 260.0, 56.0, v1_px=2.5)
    a, b = textured_frames(shape, (dx, dy), envelope=env, photons=300.0)
    field = piv_pair(a, b, mask=mask)
    ins = field.inside
    assert ins.sum() > 30
    tu = ndi.map_coordinates(dx, (field.y[ins], field.x[ins]), order=1)
    tv = ndi.map_coordinates(dy, (field.y[ins], field.x[ins]), order=1)
    err = np.hypot(field.u[ins] - tu, field.v[ins] - tv)
    # RMS error below 0.15 px: measured ~0.08 px here (photon noise at 300
    # photons/px and the static cell edge inside the edge windows).
    assert np.sqrt(np.mean(err**2)) < 0.15
    # The axial gain (slope of measured vs true axial displacement) within 5%:
    # this is what sets v1; measured 0.98-0.99.
    axial = field.u[ins] * axis[0] + field.v[ins] * axis[1]
    true = tu * axis[0] + tv * axis[1]
    assert np.dot(axial, true) / np.dot(true, true) == pytest.approx(1.0, abs=0.05)


def _tip_gain(field, centre, axis, length):
    ins = field.inside
    x = 2 * ((field.x[ins] - centre[0]) * axis[0] + (field.y[ins] - centre[1]) * axis[1]) / length
    v = field.u[ins] * axis[0] + field.v[ins] * axis[1]
    tip = np.abs(x) > 0.75
    return np.dot(x[tip], v[tip]) / np.dot(x[tip], x[tip])


def test_edge_taper_removes_the_static_edge_bias_at_the_cell_ends():
    shape, centre, length, v1_px = (200, 340), (170.3, 100.6), 220.0, 2.0
    env, mask, axis, (dx, dy) = static_cell(shape, centre, -30.0, length, 50.0, v1_px)
    a, b = textured_frames(shape, (dx, dy), envelope=env, photons=300.0, seed=1)
    plain = _tip_gain(piv_pair(a, b, mask=mask, settings=PIVSettings(edge_margin_px=0)), centre, axis, length)
    taper = _tip_gain(piv_pair(a, b, mask=mask), centre, axis, length)
    # Measured over 3 seeds: 0.92 without the taper, 0.97 with it (+-0.01).
    assert plain / v1_px < 0.95
    assert abs(taper / v1_px - 1) < abs(plain / v1_px - 1) - 0.02


def test_windows_straddling_the_cell_edge_report_the_flow_where_they_are_placed():
    # Noise-free (1e6 photons/px) texture in a narrow static cell (34 px: nearly every 32 px window
    # holds some edge) under a linear stretch: a window partly outside reads the mean of the flow over
    # the tapered texture it holds, reported at that texture's centroid; here the flow is linear, so
    # the value there is the true one.
    shape, centre, length = (160, 340), (170.3, 80.6), 240.0
    env, mask, axis, (dx, dy) = static_cell(shape, centre, -20.0, length, 34.0, 2.0)
    a, b = textured_frames(shape, (dx, dy), envelope=env, photons=1e6, seed=1)
    field = piv_pair(a, b, mask=mask)
    sel = field.inside & field.valid
    x, y = field.x[sel], field.y[sel]
    true = ndi.map_coordinates(dx, (y, x), order=1) * axis[0] + ndi.map_coordinates(dy, (y, x), order=1) * axis[1]
    meas = field.u[sel] * axis[0] + field.v[sel] * axis[1]
    s = 2 * ((x - centre[0]) * axis[0] + (y - centre[1]) * axis[1]) / length

    def gain(q):
        return np.dot(meas[q], true[q]) / np.dot(true[q], true[q])

    # Measured over 3 seeds: gain along the sides (|x| < 0.75) 0.997-1.001, at the tips 0.992-0.999,
    # RMS 0.006-0.009 px; with the vector at the node's predictor and the frames tapered before the
    # deformation (the code before) 0.982-0.986, 0.969-0.984 and 0.05-0.06 px. Bounds: a few times
    # the seed scatter, clear of the old values.
    assert gain(abs(s) < 0.75) == pytest.approx(1.0, abs=0.008)
    assert gain(abs(s) > 0.75) == pytest.approx(1.0, abs=0.015)
    assert np.sqrt(np.mean((meas - true) ** 2)) < 0.02


def test_actin_flow_table_is_inside_the_masks_in_um_per_s_and_gives_v1():
    shape = (200, 340)
    v1_px = 2.0
    env, mask, axis, (dx, dy) = static_cell(shape, (170.3, 100.6), -30.0, 260.0, 56.0, v1_px)
    stack = textured_frames(shape, (dx, dy), envelope=env, photons=300.0, n_frames=3, seed=4)
    table = actin_flow(stack, [mask] * 3, frame_interval_s=DT_S, pixel_size_um=PIXEL_UM)
    assert list(table.columns[:5]) == ["frame", "x_px", "y_px", "vx_um_per_s", "vy_um_per_s"]
    assert sorted(table["frame"].unique()) == [0, 1]
    rows = np.round(table["y_px"]).astype(int)
    cols = np.round(table["x_px"]).astype(int)
    assert mask[rows, cols].all()
    # v1 from the per-frame fits through the origin, with x from the true
    # geometry: within 5% of the true v1 (the requirement).
    s = (table["x_px"] - 170.3) * axis[0] + (table["y_px"] - 100.6) * axis[1]
    x = 2 * s / 260.0
    v = table["vx_um_per_s"] * axis[0] + table["vy_um_per_s"] * axis[1]
    slope = flow_slope(x, v, table["frame"])
    v1_true = v1_px * PIXEL_UM / DT_S
    assert slope.v1 == pytest.approx(v1_true, rel=0.05)
    assert slope.n_frames == 2


def test_pair_step_analyses_every_nth_pair_only():
    shape = (120, 200)
    env, mask, _, (dx, dy) = static_cell(shape, (100.0, 60.0), 0.0, 150.0, 40.0, 1.0)
    stack = textured_frames(shape, (dx, dy), envelope=env, photons=300.0, n_frames=5, seed=2)
    settings = dataclasses.replace(PIVSettings(), pair_step=2)
    table = actin_flow(stack, [mask] * 5, frame_interval_s=DT_S, pixel_size_um=PIXEL_UM, settings=settings)
    assert sorted(table["frame"].unique()) == [0, 2]
    with pytest.raises(InputError, match="pair_step"):
        actin_flow(
            stack,
            [mask] * 5,
            frame_interval_s=DT_S,
            pixel_size_um=PIXEL_UM,
            settings=dataclasses.replace(PIVSettings(), pair_step=0),
        )


def test_choose_windows_follows_the_displacement_and_the_cell_width():
    assert choose_windows(2.0, 60.0) == (64, 32, 32, 32)
    # One-quarter rule: a 30 px displacement needs a first window >= 120 px.
    assert choose_windows(30.0, 60.0)[0] >= 120
    # A thin cell gets a smaller final window, repeated.
    assert choose_windows(2.0, 24.0, final_passes=2)[-2:] == (16, 16)


def _sheared_flow_error(f, seed, fine_grid_lowpass_px):
    """RMS vector error (px of the reference grid) of the sampled settings (factor ``f``, windows 64-32 there)
    on a texture of PSF 1.5 x f px under a sheared flow, 40 photons per reference pixel (40 / f^2 per pixel)."""
    n = int(160 * f)
    yy, xx = np.mgrid[:n, :n].astype(float)

    def flow(x, y):
        return 0.004 * (x - n / 2) + 1.1 * f, -0.003 * (y - n / 2) + 0.4 * f

    a, b = textured_frames((n, n), flow(xx, yy), photons=40.0 / f**2, sigma=1.5 * f, seed=seed)
    base = dataclasses.replace(PIVSettings(), windows=(64, 32, 32, 32), fine_grid_lowpass_px=fine_grid_lowpass_px)
    field = piv_pair(a, b, settings=sampled_settings(Settings(piv=base), f).piv)
    u, v = flow(field.x, field.y)
    return float(np.sqrt(np.mean((field.u - u) ** 2 + (field.v - v) ** 2))) / f


def test_a_finer_camera_at_the_same_exposure_reads_the_flow_as_well_as_the_reference_grid():
    # The same texture and photons per um^2 on a grid 2.7x finer than the reference (a 0.0375 um/px sCMOS
    # against 0.1 um/px): each pixel holds 7.3x fewer photons, and unfiltered the PIV correlates that
    # pixel noise. The sampled settings low-pass it to the reference grid's scale (sigma sqrt(f^2 - 1) px).
    # Measured over seeds 0-3: reference grid 0.11-0.12 px, finer grid 0.080-0.081 px with the low-pass,
    # 0.22-0.26 px without it. Bounds: no worse than the reference grid's best seed; the unfiltered error
    # at least twice the filtered one.
    filtered = _sheared_flow_error(2.7, 0, 1.0)
    assert filtered < 0.11
    assert _sheared_flow_error(2.7, 0, None) > 2 * filtered
    # at the reference sampling nothing is filtered (and nothing changes up to it)
    assert sampled_settings(Settings(), 1.0).piv.lowpass_px is None
    assert sampled_settings(Settings(), 1.05).piv.lowpass_px == pytest.approx(math.sqrt(1.05**2 - 1))


def test_small_frames_drop_the_windows_they_cannot_hold():
    a, b = textured_frames((48, 80), (0.8, -0.4))
    field = piv_pair(a, b)
    assert max(field.windows) <= 48
    # 0.05 px: the 32 px noise floor here is ~0.01 px.
    assert np.median(field.u) == pytest.approx(0.8, abs=0.05)
    assert np.median(field.v) == pytest.approx(-0.4, abs=0.05)


def test_clear_errors():
    a, b = textured_frames((64, 64), (0.0, 0.0))
    with pytest.raises(AnalysisError, match="smaller than"):
        piv_pair(a, b, settings=PIVSettings(windows=(128, 32)))
    with pytest.raises(InputError, match="piv.method must be one of 'openpiv', 'farneback', 'dis'"):
        piv_pair(a, b, settings=PIVSettings(method="pivlab"))  # refused when the settings are built
    with pytest.raises(AnalysisError, match="empty"):
        piv_pair(a, b, mask=np.zeros(a.shape, bool))
    with pytest.raises(AnalysisError, match="do not overlap"):
        m0 = np.zeros(a.shape, bool)
        m0[:20] = True
        actin_flow(np.stack([a, b]), [m0, ~m0], frame_interval_s=DT_S, pixel_size_um=PIXEL_UM)


def test_normalized_median_test_flags_a_planted_outlier_only():
    yy, xx = np.mgrid[:9, :12].astype(float)
    u, v = 0.1 * xx, -0.05 * yy  # smooth field
    u[4, 6] += 3.0  # one bad vector
    v[1, 1] = np.nan  # a missing one is neither flagged nor spreads
    flags = normalized_median_outliers(u, v, threshold=3.0)
    assert flags[4, 6] and flags.sum() == 1


def test_end_to_end_on_a_pipeline_synth_sequence_recovers_v1_and_L():
    # The project's generator: diffuse actin + fading, turning-over speckles,
    # vignetting, camera noise, a blank image; registered (no drift).
    from pipeline import synth
    from pipeline.stages.mask import segment_stack
    from pipeline.stages.projection import project_on_axis

    p = synth.SceneParams(
        n_frames=5, drift_step_px=0.0, shape_yx=(200, 360), pixel_size_um=0.2, cell_length_um=50.0, angle_deg=12.0
    )
    seq = synth.make_sequence(p, np.random.default_rng(1))
    cells = segment_stack(seq.actin, blank=seq.blank, pixel_size_um=p.pixel_size_um)
    # L within 3% (the requirement); measured +0.6%.
    assert cells[0].length_px * p.pixel_size_um == pytest.approx(p.cell_length_um, rel=0.03)
    table = actin_flow(seq.actin, cells, frame_interval_s=p.frame_interval_s, pixel_size_um=p.pixel_size_um)
    parts = [
        project_on_axis(g[["x_px", "y_px"]].to_numpy(), g[["vx_um_per_s", "vy_um_per_s"]].to_numpy(), cells[k])
        for k, g in table.groupby("frame")
    ]
    x = np.concatenate([q[0] for q in parts])
    v = np.concatenate([q[1] for q in parts])
    slope = flow_slope(x, v, table["frame"].to_numpy())
    # v1 within 5% (the requirement): measured 0.998 +- 0.013 (SEM
    # over the 4 frame pairs).
    assert slope.v1 == pytest.approx(p.v1_fit_um_per_s, rel=0.05)


def test_actin_flow_keeps_vectors_in_the_intersection_or_in_the_first_mask():
    stack = textured_frames((128, 192), (0.5, 0.0), n_frames=2)
    m0 = np.zeros(stack.shape[1:], bool)
    m0[20:108, 20:140] = True
    m1 = np.zeros_like(m0)
    m1[20:108, 60:172] = True  # the cell moved right
    both = actin_flow(stack, [m0, m1], frame_interval_s=DT_S, pixel_size_um=PIXEL_UM)
    first = actin_flow(
        stack, [m0, m1], frame_interval_s=DT_S, pixel_size_um=PIXEL_UM, settings=PIVSettings(mask_mode="first")
    )
    cols_b = np.floor(both["x_px"] + 0.5).astype(int)
    cols_f = np.floor(first["x_px"] + 0.5).astype(int)
    assert cols_b.min() >= 60 and cols_b.max() < 140
    assert cols_f.min() < 60 and cols_f.max() < 140
    # 0.5 px per 5 s at 0.2 um/px = 0.02 um/s; within 0.003 um/s (0.08 px).
    assert np.median(both["vx_um_per_s"]) == pytest.approx(0.02, abs=0.003)


def test_correlation_pieces_give_openpivs_extended_search_area_piv_exactly():
    from openpiv import pyprocess

    from pipeline.stages.piv import _correlate

    a, b = textured_frames((96, 160), (1.3, -0.7), seed=2)
    a, b = a - ndi.gaussian_filter(a, 2.0), b - ndi.gaussian_filter(b, 2.0)
    u, v, s2n = _correlate(a, b, 32, 16, PIVSettings())
    ref = pyprocess.extended_search_area_piv(
        a,
        b,
        window_size=32,
        overlap=16,
        search_area_size=32,
        sig2noise_method="peak2peak",
        subpixel_method="gaussian",
        correlation_method="circular",
        normalized_correlation=False,
        use_vectorized=True,
    )
    for got, want in zip((u, v, s2n), ref):
        np.testing.assert_array_equal(np.reshape(got, want.shape), want)


def test_correlating_only_the_selected_windows_gives_their_vectors_exactly():
    from pipeline.stages.piv import _correlate

    a, b = textured_frames((96, 160), (1.3, -0.7), seed=3)
    a, b = a - ndi.gaussian_filter(a, 2.0), b - ndi.gaussian_filter(b, 2.0)
    full = _correlate(a, b, 32, 16, PIVSettings())
    selected = np.zeros(full[2].shape, bool)
    selected[1:4, 2:6] = True
    selected[0, 0] = True
    part = _correlate(a, b, 32, 16, PIVSettings(), selected=selected)
    for got, want in zip(part, full):
        got, want = np.reshape(got, selected.shape), np.reshape(want, selected.shape)
        np.testing.assert_array_equal(got[selected], want[selected])
    # the others are "not measured": no displacement, signal-to-noise 0 (left to the in-painting)
    assert np.isnan(np.reshape(part[0], selected.shape)[~selected]).all()
    assert (part[2][~selected] == 0).all()


def test_deformation_at_the_needed_pixels_is_map_coordinates_of_the_whole_frame():
    from pipeline.stages.piv import _deformed_pair, _spline_coefficients

    a, b = textured_frames((80, 112), (1.0, 0.5), seed=4)
    yy, xx = np.mgrid[8:80:16, 8:112:16].astype(float)  # a 16 px grid
    u, v = 0.3 * np.sin(xx / 30.0) + 1.0, 0.2 * np.cos(yy / 20.0)
    need = np.zeros(a.shape, bool)
    need[10:50, 20:70] = need[60:, 90:] = True
    u_pre, v_pre, (da, db), (dense_u, dense_v) = _deformed_pair(
        [_spline_coefficients(a), _spline_coefficients(b)], need, xx, yy, xx, yy, u, v
    )
    from openpiv import windef

    xd, yd, ut, vt = windef.create_deformation_field(a, xx, yy, u_pre, v_pre)
    want_a = ndi.map_coordinates(a, (yd - vt / 2, xd - ut / 2), order=3, mode="nearest")
    want_b = ndi.map_coordinates(b, (yd + vt / 2, xd + ut / 2), order=3, mode="nearest")
    np.testing.assert_array_equal(da[need], want_a[need])
    np.testing.assert_array_equal(db[need], want_b[need])
    assert (da[~need] == 0).all()
    # the dense predictor it returns is the one it deformed with
    np.testing.assert_array_equal(dense_u[need], ut[need])
    np.testing.assert_array_equal(dense_v[need], vt[need])


def _axial_gain(field, centre, axis, length):
    """Slope of the axial displacement against x = 2 s / L (px)."""
    i = field.inside
    x = 2 * ((field.x[i] - centre[0]) * axis[0] + (field.y[i] - centre[1]) * axis[1]) / length
    v = field.u[i] * axis[0] + field.v[i] * axis[1]
    return np.dot(x, v) / np.dot(x, x)


def test_a_static_camera_pattern_pulls_the_flow_and_its_modelled_correlation_removes_the_pull():
    # Dim texture (60 photons/px) moving <= 1 px, plus a white per-pixel
    # pattern of SD 3 ADU fixed in both frames; the model given to the PIV
    # is another draw of white noise of that SD (the pattern itself is not
    # known, only its variance).
    shape, centre, length = (160, 300), (150.3, 80.6), 240.0
    env, mask, axis, (dx, dy) = static_cell(shape, centre, 15.0, length, 50.0, 1.0)
    clean, pulled, corrected = [], [], []
    for seed in (0, 1):
        a, b = textured_frames(shape, (dx, dy), envelope=env, photons=60.0, seed=seed)
        pattern = np.random.default_rng(100 + seed).normal(0.0, 3.0, shape)
        model = np.random.default_rng(200 + seed).normal(0.0, 3.0, shape)
        clean.append(_axial_gain(piv_pair(a, b, mask=mask), centre, axis, length))
        pulled.append(_axial_gain(piv_pair(a + pattern, b + pattern, mask=mask), centre, axis, length))
        corrected.append(
            _axial_gain(piv_pair(a + pattern, b + pattern, mask=mask, static=(model, model)), centre, axis, length)
        )
    clean, pulled, corrected = map(np.mean, (clean, pulled, corrected))
    # paired with the same texture and noise: the pattern costs 6-8 % of
    # the gain (measured, 3 seeds), the correction leaves +0.4 to +2 % from
    # the clean one (the model's and the pattern's own draws differ window
    # by window): at least 70 % of the pull removed
    assert pulled < clean - 0.04
    assert abs(corrected - clean) < 0.3 * (clean - pulled)
    # a zero model changes nothing
    a, b = textured_frames(shape, (dx, dy), envelope=env, photons=100.0, seed=0)
    zero = np.zeros(shape)
    np.testing.assert_array_equal(piv_pair(a, b, mask=mask, static=(zero, zero)).u, piv_pair(a, b, mask=mask).u)


def test_window_support_moments_are_those_of_the_weight_in_each_window():
    """The second moments (about the vector's position) of the weight inside each
    final window, against a direct sum over its pixels."""
    from pipeline.stages.piv import _mask_centroids

    w = 16
    yy, xx = np.mgrid[:80, :120]
    weight = ndi.gaussian_filter(((xx > 30) & (xx < 95) & (yy > 20)).astype(float), 1.0)
    gx, gy = np.meshgrid(np.arange(7.5, 112, 8.0), np.arange(7.5, 72, 8.0))  # window centres
    x, y, cov = _mask_centroids(weight, gx, gy, w)
    for i, j in [(3, 0), (3, 4), (0, 6), (5, 11), (8, 13)]:
        r0, c0 = int(gy[i, j] - (w - 1) / 2), int(gx[i, j] - (w - 1) / 2)
        m = weight[r0 : r0 + w, c0 : c0 + w]
        px, py = xx[r0 : r0 + w, c0 : c0 + w], yy[r0 : r0 + w, c0 : c0 + w]
        if m.sum() < 1e-6:
            assert np.isnan(cov[i, j]).all()
            continue
        dx, dy = px - x[i, j], py - y[i, j]
        ref = [np.sum(m * dx * dx) / m.sum(), np.sum(m * dx * dy) / m.sum(), np.sum(m * dy * dy) / m.sum()]
        if m.min() > 1 - 1e-6:
            ref = [(w * w - 1) / 12, 0.0, (w * w - 1) / 12]  # a whole window: the box
        np.testing.assert_allclose(cov[i, j], ref, rtol=1e-9, atol=1e-9)


def test_the_in_painting_is_openpivs_localmean_replace_nans_value_for_value():
    from openpiv.lib import replace_nans

    from pipeline.stages.piv import _local_mean_inpainted

    rng = np.random.default_rng(8)
    for _ in range(60):
        field = 3.0 * rng.normal(size=tuple(int(n) for n in rng.integers(2, 50, 2)))
        field[rng.random(field.shape) < rng.uniform(0.02, 0.95)] = np.nan  # up to fields almost all missing
        want = replace_nans(field, max_iter=10, tol=1e-3, kernel_size=2, method="localmean")
        # exact: the PIV's predictor is built from these values, and the same floats keep every
        # later pass (and the golden reports) the same
        assert np.array_equal(_local_mean_inpainted(field), want, equal_nan=True)
    complete = rng.normal(size=(4, 5))
    assert np.array_equal(_local_mean_inpainted(complete), complete)


@pytest.mark.parametrize("offset", [0, 7])
def test_the_cell_width_is_twice_the_largest_distance_to_the_mask_edge_on_the_whole_frame(offset):
    # computed on the mask's box plus a ring; the same value as the whole frame's distance
    # transform, also for a cell touching the frame's border (offset 0)
    from pipeline.stages.piv import cell_width_px

    mask = np.zeros((60, 90), bool)
    mask[offset : offset + 21, 10:70] = True
    assert cell_width_px(mask) == 2 * float(ndi.distance_transform_edt(mask).max())


def test_an_empty_mask_has_no_width():
    from pipeline.stages.piv import cell_width_px

    assert cell_width_px(np.zeros((8, 8), bool)) == 0.0
