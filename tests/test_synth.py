"""Specification of the synthetic experiment generator (pipeline.synth).

The generator is the ground truth of every end-to-end test, so its physics is
checked here against independent references: scipy quad of the paper's 1-D
law, dblquad of the Boussinesq-Cerruti kernel, and the traveling-wave
equation; its images against the positions it claims.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import tomllib
import warnings

import numpy as np
import pytest
import tifffile
from scipy import integrate

from pipeline import synth

E_PA = 5e3
XI = 2e10
L_M = 50e-6


def _linear(v1=-0.05e-6):
    return lambda x: v1 * np.asarray(x)


def _paper_1d_law(x, v_norm, eps, xi=XI, L=L_M, E=E_PA, epsrel=1e-11):
    """u(x) = (xi L/2) int_{-1}^{1} phi((x'-x)/eps) v(x') dx', phi = 3 arcsch(|t|)/(2 pi E).

    Independent of the generator: scipy quad, split at the log singularity.
    """

    def f(xp):
        return 3.0 * np.arcsinh(eps / abs(xp - x)) / (2 * np.pi * E) * v_norm(xp)

    pts = sorted({-1.0, float(np.clip(x, -1, 1)), 1.0})
    total = 0.0
    with warnings.catch_warnings():
        # quad warns when roundoff stops it short of epsrel; the tests'
        # tolerances are far looser than what it reaches
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for lo, hi in zip(pts[:-1], pts[1:]):
            if hi > lo:
                total += integrate.quad(f, lo, hi, limit=400, epsabs=0, epsrel=epsrel)[0]
    return 0.5 * xi * L * total


def _width_average(a, traction_s, delta):
    """(1/delta) int_{-delta/2}^{delta/2} u_a(a, b) db of the generator's 3-D field (quad in b)."""

    def f(b):
        ua, _ = synth.strip_displacement(np.array([a]), np.array([b]), traction_s, L_M, delta, E_PA)
        return ua[0]

    # epsrel 1e-9: the field itself is converged to ~1e-10, quad cannot do better
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        return integrate.quad(f, -delta / 2, delta / 2, limit=200, epsabs=0, epsrel=1e-9)[0] / delta


@pytest.mark.parametrize("eps", [0.2, 0.52, 1.0])
@pytest.mark.parametrize("profile", ["linear", "sinh"])
def test_width_average_of_boussinesq_strip_field_is_the_paper_1d_law(eps, profile):
    delta = eps * L_M / 2
    params = synth.SceneParams(profile=profile, alpha=0.2, v1_um_per_s=-0.05)

    def v_norm(x):
        return synth.flow_profile_um_per_s(x, params) * 1e-6

    def traction_s(s):
        return XI * v_norm(2 * s / L_M)

    for x in (-1.4, -1.0, 0.35, 0.97, 1.0, 1.8):  # outside, tip, inside, near tip, tip, far
        avg = _width_average(x * L_M / 2, traction_s, delta)
        ref = _paper_1d_law(x, v_norm, eps)
        # both sides are converged to ~1e-9 (quad) / ~1e-10 (graded rule);
        # 1e-7 of the peak displacement leaves room for quad's error estimate.
        scale = abs(_paper_1d_law(0.9, v_norm, eps))
        assert avg == pytest.approx(ref, abs=1e-7 * scale), (x, avg, ref)


def test_generator_1d_law_matches_independent_quad():
    # contact_displacement_1d (used for the truth profiles) against scipy quad
    v = _linear()
    for eps in (0.1, 0.52, 2.0):
        x = np.array([-1.3, -1.0, -0.5, 0.0, 0.999, 1.0, 1.01])
        got = synth.contact_displacement_1d(x, lambda z: XI * v(z), L_M, eps, E_PA)
        ref = np.array([_paper_1d_law(xx, v, eps) for xx in x])
        # relative 1e-9: both are converged quadratures of the same integral
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def _cerruti_rect(a, b, traction, delta, half_length):
    """Direct 2-D quadrature of eq. boussinesq (z = 0, T_y = 0) for a point off the loaded strip."""
    pref = 3 / (4 * np.pi * E_PA)

    def fx(yp, xp):
        X, Y = a - xp, b - yp
        return pref * traction(xp) * (2 * X * X + Y * Y) / (X * X + Y * Y) ** 1.5

    def fy(yp, xp):
        X, Y = a - xp, b - yp
        return pref * traction(xp) * X * Y / (X * X + Y * Y) ** 1.5

    opts = dict(epsabs=0, epsrel=1e-10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        ux = integrate.dblquad(fx, -half_length, half_length, -delta / 2, delta / 2, **opts)[0]
        uy = integrate.dblquad(fy, -half_length, half_length, -delta / 2, delta / 2, **opts)[0]
    return ux, uy


def test_closed_form_across_strip_matches_direct_boussinesq_quadrature():
    delta = 13e-6
    traction = lambda s: XI * -0.05e-6 * (2 * np.asarray(s) / L_M)  # noqa: E731
    # points beside the track, beyond a tip, and diagonal: no singularity for dblquad
    for a, b in [(10e-6, 9e-6), (-20e-6, -7e-6), (30e-6, 2e-6), (27e-6, 12e-6), (0.0, 20e-6)]:
        ux, uy = synth.strip_displacement(np.array([a]), np.array([b]), traction, L_M, delta, E_PA)
        rx, ry = _cerruti_rect(a, b, traction, delta, L_M / 2)
        # dblquad converges to ~1e-10 relative; the graded rule to ~1e-10
        assert ux[0] == pytest.approx(rx, rel=1e-7, abs=1e-15)
        assert uy[0] == pytest.approx(ry, rel=1e-7, abs=1e-15)


def test_singular_quadrature_is_converged_on_and_near_the_track():
    delta = 13e-6
    traction = lambda s: XI * -0.05e-6 * np.sinh(2 * np.asarray(s) / L_M / 0.15)  # noqa: E731
    h = L_M / 2
    # on the centre line, at the track edge (and a hair inside/outside), at the
    # tips (log singularity at the end of the load), outside the cell
    a = np.array([0.0, 3e-6, 3e-6, 3e-6, 3e-6, h, -h, h + 1e-9, 0.9 * h, 1.3 * h, 24.9999e-6])
    b = np.array([0.0, 0.0, delta / 2, delta / 2 + 1e-10, delta / 2 - 1e-10, 0.0, delta / 2, 1e-6, 6.4e-6, 0.0, 0.0])
    ua, ub = synth.strip_displacement(a, b, traction, L_M, delta, E_PA)
    fine = synth.graded_rule(n_layers=45, ratio=0.12, n_gauss=24, n_gauss_outer=60)
    ra, rb = synth.strip_displacement(a, b, traction, L_M, delta, E_PA, rule=fine)
    scale = np.abs(ra).max()
    # the default rule agrees with a far finer one to 1e-9 of the peak:
    # converged well below any measurable displacement
    np.testing.assert_allclose(ua, ra, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(ub, rb, rtol=0, atol=1e-9 * scale)
    assert np.all(np.isfinite(ua)) and np.all(np.isfinite(ub))


def test_paper_closed_form_m0_omits_a_term_and_biases_xi_low():
    """eq. us_predicted_ss: u = 3 L xi v1 x M0(x) / (4 pi E) is NOT the 1-D law for v = v1 x.

    int asinh(eps/|x'-x|) x' dx' = x M0(x) + H(1-x) - H(1+x) with
    H(t) = t^2/2 asinh(eps/|t|) + eps/2 sqrt(t^2 + eps^2): the paper keeps only
    x M0 (as if v(x') = v(x) under the kernel).
    """

    def m0(x, eps):
        return (
            eps * np.arcsinh((1 - x) / eps)
            + eps * np.arcsinh((1 + x) / eps)
            + (1 - x) * np.log((eps + np.sqrt((1 - x) ** 2 + eps**2)) / (1 - x))
            + (1 + x) * np.log((eps + np.sqrt((1 + x) ** 2 + eps**2)) / (1 + x))
        )

    def H(t, eps):
        return 0.5 * t * t * np.arcsinh(eps / np.abs(t)) + 0.5 * eps * np.sqrt(t * t + eps * eps)

    v1 = -0.05e-6
    eps = 0.52  # the paper's 13 um track under a 50 um cell
    x = np.linspace(-0.98, 0.98, 99)
    pref = 3 * L_M * XI * v1 / (4 * np.pi * E_PA)
    exact = np.array([_paper_1d_law(xx, _linear(v1), eps) for xx in x])
    corrected = pref * (x * m0(x, eps) + H(1 - x, eps) - H(1 + x, eps))
    paper = pref * x * m0(x, eps)
    # the corrected closed form is exact (to quad's accuracy)
    np.testing.assert_allclose(corrected, exact, rtol=1e-8, atol=1e-9 * np.abs(exact).max())
    # the paper's form overestimates the displacement, so a least-squares fit
    # of xi on exact data returns xi * (exact . paper) / (paper . paper)
    ratio = exact @ paper / (paper @ paper)
    assert 0.50 < ratio < 0.58  # ~0.54 at eps = 0.52: xi underestimated by ~46 %


def test_traveling_wave_traction_satisfies_friction_law_with_substrate_velocity():
    eps, V = 0.52, 0.03e-6
    v = _linear(-0.05e-6)
    tw = synth.solve_traveling_wave_traction(v, XI, V, eps, E_PA, n_cells=400)
    # u from the computed traction (independent quad), then T = xi (v + (2V/L) du/dx)
    # in the interior, with du/dx by central differences
    traction = lambda z: np.interp(z, tw.midpoints, tw.traction_pa)  # noqa: E731
    hstep = 1e-3
    for x in (-0.6, -0.2, 0.3, 0.7):
        # xi=1: integrate T itself; T is piecewise linear (kinks): epsrel 1e-8
        up = _paper_1d_law(x + hstep, traction, eps, xi=1.0, epsrel=1e-8)
        um = _paper_1d_law(x - hstep, traction, eps, xi=1.0, epsrel=1e-8)
        dudx = (up - um) / (2 * hstep)
        expected = XI * (v(x) + 2 * V / L_M * dudx)
        # piecewise-constant collocation + finite differences: ~1e-4 of T
        assert traction(x) == pytest.approx(expected, rel=2e-3, abs=2e-3 * abs(XI * v(1.0)))
    # at xi V / E = 0.12 the motion changes the traction by ~10 % inside and
    # more at the trailing edge, where it grows (weakly singular, as the paper
    # notes), while it drops at the leading edge
    static = XI * v(tw.midpoints)
    inner = np.abs(tw.midpoints) < 0.5
    change = np.max(np.abs(tw.traction_pa - static)[inner]) / np.max(np.abs(static))
    assert 0.02 < change < 0.3
    assert abs(tw.traction_pa[0]) > 1.3 * abs(static[0]) and abs(tw.traction_pa[-1]) < 0.8 * abs(static[-1])


def test_traveling_wave_agrees_with_the_pipeline_s_independent_motile_solver():
    contact = pytest.importorskip("pipeline.model.contact")
    L, delta, V = L_M, 13e-6, 0.03e-6
    v = _linear(-0.05e-6)
    x = np.array([-1.5, -1.0, -0.95, -0.5, 0.0, 0.5, 0.95, 1.0, 1.5])
    tw = synth.solve_traveling_wave_traction(v, XI, V, 2 * delta / L, E_PA)
    mine = synth.contact_displacement_1d(x, tw, L, 2 * delta / L, E_PA)
    theirs = contact.motile_displacement(x, v, V, XI, L, delta, E_PA)
    static = contact.flow_displacement(x, v, XI, L, delta, E_PA)
    scale = np.abs(theirs).max()
    # two discretisations (piecewise-constant T at 800 cells vs piecewise-
    # linear u at 192 nodes), both converging: measured gap 3e-4 of the peak
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1.5e-3 * scale)
    assert np.abs(theirs - static).max() > 0.05 * scale  # the motion matters at this V


def test_traveling_wave_reduces_to_static_at_zero_speed():
    v = _linear(-0.05e-6)
    tw = synth.solve_traveling_wave_traction(v, XI, 0.0, 0.52, E_PA, n_cells=50)
    np.testing.assert_allclose(tw.traction_pa, XI * v(tw.midpoints), rtol=1e-12)


def test_sinh_profile_has_the_requested_tip_velocity_and_fitted_slope():
    p = synth.SceneParams(profile="sinh", alpha=0.25, v1_um_per_s=-0.06)
    assert synth.flow_profile_um_per_s(np.array([1.0, -1.0]), p) == pytest.approx([-0.06, 0.06], rel=1e-12)
    slope = 1.5 * integrate.quad(lambda x: x * synth.flow_profile_um_per_s(x, p), -1, 1, epsrel=1e-12)[0]
    assert p.v1_fit_um_per_s == pytest.approx(slope, rel=1e-10)
    # no overflow for a very thin boundary layer
    thin = dataclasses.replace(p, alpha=1e-3)
    assert np.all(np.isfinite(synth.flow_profile_um_per_s(np.linspace(-1, 1, 11), thin)))


def test_spot_is_rendered_at_its_exact_subpixel_position():
    xy = np.array([[12.37, 10.81]])
    img = synth.render_spots((24, 26), xy, 1000.0, sigma_px=1.3)
    yy, xx = np.mgrid[0:24, 0:26]
    # pixel-integrated Gaussian: total flux and centroid are exact up to the
    # 4-sigma truncation (tail mass < 1e-4)
    assert img.sum() == pytest.approx(1000.0, rel=1e-4)
    cx, cy = (img * xx).sum() / img.sum(), (img * yy).sum() / img.sum()
    assert cx == pytest.approx(12.37, abs=1e-4)
    assert cy == pytest.approx(10.81, abs=1e-4)


def _bright_sparse_scene(**kw):
    # Few bright beads, no background, read noise or vignetting: each spot's
    # centroid locates it to ~1e-3 px (shot noise of ~5e5 photons)
    base = dict(
        shape_yx=(160, 200),
        pixel_size_um=0.2,
        n_frames=4,
        cell_length_um=24.0,
        track_width_um=6.0,
        bead_density_per_um2=0.02,
        bead_min_distance_um=4.0,
        bead_photons=5e5,
        bead_photons_spread=0.0,
        bead_background_photons=0.0,
        read_noise_e=0.0,
        offset_adu=0.0,
        vignetting=0.0,
        bead_bleach_time_s=1e12,
        drift_step_px=1.5,
        rest_drift_px=6.0,
        xi_pa_s_per_m=3e10,
        young_modulus_kpa=2.0,
    )
    base.update(kw)
    return synth.SceneParams(**base)


def _centroid(img, x, y, r=4):
    x0, y0 = int(round(x)), int(round(y))
    win = img[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1].astype(float)
    yy, xx = np.mgrid[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1]
    return (win * xx).sum() / win.sum(), (win * yy).sum() / win.sum()


def test_beads_appear_where_the_truth_says_with_drift_as_stated():
    p = _bright_sparse_scene()
    seq = synth.make_sequence(p, np.random.default_rng(3))
    assert np.all(seq.shift_xy[0] == 0)  # frame 0 is the reference
    assert np.abs(seq.shift_xy[1:]).max() > 0.3 and np.abs(seq.rest_shift_xy).max() > 2
    ny, nx = p.shape_yx
    r = seq.bead_rest_xy
    moved = np.linalg.norm(seq.bead_disp_um[0], axis=1) / p.pixel_size_um
    assert moved.max() > 1.0  # some beads really are displaced by the cell
    errs = []
    for k in range(p.n_frames):
        # frame(p + shift) = reference(p): content at rest + displacement + shift
        pos = r + seq.bead_disp_um[k] / p.pixel_size_um + seq.shift_xy[k]
        inside = np.all((pos > 8) & (pos < np.array([nx, ny]) - 8), axis=1)
        for x, y in pos[inside]:
            errs.append(np.subtract(_centroid(seq.beads[k], x, y), (x, y)))
    rest = r + seq.rest_shift_xy
    inside = np.all((rest > 8) & (rest < np.array([nx, ny]) - 8), axis=1)
    for x, y in rest[inside]:
        errs.append(np.subtract(_centroid(seq.rest, x, y), (x, y)))
    errs = np.array(errs)
    assert len(errs) > 50
    # shot noise ~2e-3 px, uint16 rounding ~1e-4 px, window truncation < 1e-3 px;
    # a rounding of the position or a drift sign error would be >= 0.1 px
    assert np.abs(errs).max() < 0.02


def test_actin_speckles_move_with_the_flow_and_the_cell_is_where_stated():
    p = _bright_sparse_scene(
        speckle_lifetime_s=1e6,
        actin_diffuse_photons=0.0,
        speckle_photons=2e4,
        speckle_density_per_um2=0.3,
        actin_background_photons=0.0,
        drift_step_px=0.0,
        v1_um_per_s=-0.08,
        n_frames=3,
        frame_interval_s=10.0,
    )
    rng = np.random.default_rng(5)
    centres = np.array([p.centre0_xy_px] * p.n_frames)
    xy, amp = synth._speckle_tracks(p, centres, np.arange(p.n_frames) * p.frame_interval_s, rng)
    alive = ~np.isnan(xy[:, :, 0]).any(axis=0)
    # along the axis (angle 0): s(t) = s0 exp(2 v1 t / L) for the linear law
    s0 = (xy[0, alive, 0] - centres[0, 0]) * p.pixel_size_um
    s1 = (xy[1, alive, 0] - centres[0, 0]) * p.pixel_size_um
    expected = s0 * math.exp(2 * p.v1_um_per_s * p.frame_interval_s / p.cell_length_um)
    np.testing.assert_allclose(s1, expected, rtol=1e-6, atol=1e-9)  # RK4 on 0.5 s steps
    np.testing.assert_allclose(xy[1, alive, 1], xy[0, alive, 1])  # no transverse flow
    # the mask's half-maximum axial extent is exactly L
    m = synth.cell_mask((40, 400), (199.3, 20.0), 0.0, 150.0, 20.0, 2.0, 5.0)
    prof = m[20]
    inside = np.flatnonzero(prof >= 0.5)
    # half-max crossing by linear interpolation at both tips
    lo = inside[0] - (prof[inside[0]] - 0.5) / (prof[inside[0]] - prof[inside[0] - 1])
    hi = inside[-1] + (prof[inside[-1]] - 0.5) / (prof[inside[-1]] - prof[inside[-1] + 1])
    assert hi - lo == pytest.approx(150.0, abs=0.05)  # tanh edge: interpolation error ~0.01 px


@pytest.mark.parametrize("v1", [-0.08, 0.08])
def test_actin_texture_stays_uniform_under_converging_or_diverging_flow(v1):
    # A texture emptied at the tips (or piled up) would shift the apparent
    # cell ends; the births compensate the compression and the tip inflow.
    p = synth.SceneParams(
        cell_length_um=40.0,
        track_width_um=10.0,
        v1_um_per_s=v1,
        speckle_lifetime_s=40.0,
        speckle_density_per_um2=4.0,
        n_frames=13,
        frame_interval_s=10.0,
    )
    xy, amp = synth._speckle_tracks(
        p,
        np.array([p.centre0_xy_px] * p.n_frames),
        np.arange(p.n_frames) * p.frame_interval_s,
        np.random.default_rng(2),
    )
    last = ~np.isnan(xy[-1, :, 0])  # 120 s = 3 lifetimes after the start
    x = 2 * (xy[-1, last, 0] - p.centre0_xy_px[0]) * p.pixel_size_um / p.cell_length_um
    inside = np.abs(x) <= 1
    counts, _ = np.histogram(x[inside], bins=8, range=(-1, 1))
    expected = p.speckle_density_per_um2 * p.cell_length_um * p.track_width_um / 8  # 200 per bin
    # Poisson: sd ~14 per bin; 5 sd bounds on every bin (the tip bins would
    # hold ~half as many without the compensation at v1 = -0.08)
    assert np.all(np.abs(counts - expected) < 5 * np.sqrt(expected)), counts
    assert abs(counts.sum() - 8 * expected) < 5 * np.sqrt(8 * expected)


def _files(root: pathlib.Path) -> dict[str, bytes]:
    return {str(f.relative_to(root)): f.read_bytes() for f in sorted(root.rglob("*")) if f.is_file()}


def test_same_seed_gives_identical_files_and_another_seed_does_not(tmp_path):
    a = synth.write_experiment(tmp_path / "a" / "exp", seed=11, preset="tiny")
    b = synth.write_experiment(tmp_path / "b" / "exp", seed=11, preset="tiny")
    c = synth.write_experiment(tmp_path / "c" / "exp", seed=12, preset="tiny")
    fa, fb, fc = _files(a.parent), _files(b.parent), _files(c.parent)
    assert fa.keys() == fb.keys() and all(fa[k] == fb[k] for k in fa)
    assert fa["exp/5kPa/seq01/beads.tif"] != fc["exp/5kPa/seq01/beads.tif"]


def test_an_interrupted_write_leaves_only_whole_files(tmp_path, monkeypatch):
    real_imwrite, calls = tifffile.imwrite, []

    def imwrite_then_interrupt(path, data, **kwargs):
        calls.append(path)
        real_imwrite(path, data[..., : data.shape[-1] // 2], **kwargs)  # half of the image written...
        if len(calls) == 2:
            raise KeyboardInterrupt  # ... then Ctrl-C while writing the second file

    monkeypatch.setattr(tifffile, "imwrite", imwrite_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        synth.write_experiment(tmp_path / "exp", seed=0, preset="tiny")
    folder = tmp_path / "exp" / "5kPa" / "seq01"
    assert sorted(f.name for f in folder.iterdir()) == ["actin.tif"]  # no half file, no temporary left
    assert not (tmp_path / "exp" / "experiment.toml").exists()  # not an experiment yet


def test_truth_is_complete_and_beside_the_experiment(tmp_path):
    out = tmp_path / "exp"
    synth.write_experiment(out, seed=0, preset="tiny", n_sequences=2)
    truth_dir = tmp_path / "exp.truth"
    assert truth_dir.is_dir()
    # nothing of the truth inside the experiment
    assert not any(f.suffix in (".json", ".csv") for f in out.rglob("*"))
    toml = tomllib.loads((out / "experiment.toml").read_text())
    for key in ("pixel_size_um", "frame_interval_s", "track_width_um"):
        assert isinstance(toml[key], float)
    truth = json.loads((truth_dir / "truth.json").read_text())
    assert set(truth["conditions"]) == set(toml["conditions"]) == {"5kPa", "28kPa"}
    required = [
        "xi_pa_s_per_m",
        "v1_um_per_s",
        "cell_length_um",
        "track_width_um",
        "epsilon",
        "young_modulus_kpa",
        "angle_deg",
        "centre_xy_px",
        "cell_speed_um_per_s",
        "drift_shift_xy_px",
        "rest_shift_xy_px",
        "params",
    ]
    for cname, cond in truth["conditions"].items():
        assert cond["young_modulus_kpa"] == toml["conditions"][cname]["young_modulus_kpa"]
        assert set(cond["sequences"]) == {d.name for d in (out / cname).iterdir()} == {"seq01", "seq02"}
        for sname, t in cond["sequences"].items():
            assert all(k in t for k in required), [k for k in required if k not in t]
            folder = out / cname / sname
            actin = tifffile.imread(folder / "actin.tif")
            beads = tifffile.imread(folder / "beads.tif")
            assert actin.dtype == beads.dtype == np.uint16
            T = t["params"]["n_frames"]
            assert actin.shape == beads.shape == (T, *t["params"]["shape_yx"])
            assert tifffile.imread(folder / "beads_rest.tif").shape == actin.shape[1:]
            assert tifffile.imread(folder / "actin_blank.tif").shape == actin.shape[1:]
            assert len(t["drift_shift_xy_px"]) == T
            # the acquisition of a sequence = experiment.toml + its sequence.toml
            acq = dict(toml)
            if (folder / "sequence.toml").exists():
                acq.update(tomllib.loads((folder / "sequence.toml").read_text()))
            assert acq["track_width_um"] == t["track_width_um"]
            assert t["epsilon"] == pytest.approx(2 * t["track_width_um"] / t["cell_length_um"])
            import pandas as pd

            tdir = truth_dir / cname / sname
            bead_rows = pd.read_csv(tdir / "beads.csv")
            assert len(bead_rows) == T * bead_rows["bead"].nunique()
            drift = pd.read_csv(tdir / "drift.csv")
            np.testing.assert_allclose(
                drift[drift.image == "frame"][["dx_px", "dy_px"]].to_numpy(), t["drift_shift_xy_px"], atol=1e-5
            )  # CSV keeps 6 digits
            prof = pd.read_csv(tdir / "profiles.csv")
            assert {"x_norm", "v_um_per_s", "u_mean_um", "u_centre_um", "traction_pa"} <= set(prof)
    # sequences with another track width say so in their sequence.toml
    assert (out / "5kPa" / "seq02" / "sequence.toml").exists()


def test_tiny_preset_is_small(tmp_path):
    # its speed (~0.7 s) is not asserted: wall-clock limits fail under load; timings belong in benchmarks
    out = synth.write_experiment(tmp_path / "tiny", seed=0, preset="tiny")
    size = sum(f.stat().st_size for f in tmp_path.rglob("*") if f.is_file())
    assert size < 3e6
    assert out.exists()


def test_committed_sample_data_is_this_generator_s_sample_preset(tmp_path):
    root = pathlib.Path(__file__).resolve().parents[1] / "sample_data"
    if not (root / "demo" / "experiment.toml").exists():
        pytest.skip("sample_data/demo not generated")
    # the committed files only: `pipeline run sample_data/demo` (the README's
    # first command) writes its (git-ignored) outputs into demo/results/
    committed = [f for f in root.rglob("*") if f.is_file() and "results" not in f.relative_to(root).parts]
    size = sum(f.stat().st_size for f in committed)
    assert size < 8e6  # "a few MB": ~5.5 MB
    committed = json.loads((root / "demo.truth" / "truth.json").read_text())
    fresh_dir = synth.write_experiment(tmp_path / "demo", seed=committed["seed"], preset="sample")
    fresh = json.loads((tmp_path / "demo.truth" / "truth.json").read_text())
    assert fresh == committed
    for f in ("5kPa/seq01/beads.tif", "28kPa/seq01/actin.tif"):
        np.testing.assert_array_equal(tifffile.imread(root / "demo" / f), tifffile.imread(fresh_dir / f))


@pytest.mark.parametrize("name", sorted(synth.PRESETS))
def test_every_preset_gives_realistic_displacements_under_the_cell(name):
    # max of the width-averaged displacement profile (the 1-D law), in pixels:
    # "a fraction of a pixel to a few pixels" like the paper's gels
    plan = synth.experiment_plan(seed=0, preset=name)
    for cond in plan.values():
        for p in cond.values():
            x = np.linspace(-1, 1, 41)
            tr = synth._traction_fn(p)
            u = synth.contact_displacement_1d(x, tr, p.cell_length_um * 1e-6, p.epsilon, p.young_modulus_kpa * 1e3)
            umax_px = np.abs(u).max() * 1e6 / p.pixel_size_um
            assert 0.2 < umax_px < 20, (name, p.young_modulus_kpa, umax_px)  # <= ~3 um at 0.16 um/px
            # 32 um: the realistic presets' barely elongated cells (eps up to ~0.8)
            assert 32 <= p.cell_length_um <= 60 and p.epsilon <= 0.82 and 0.1 <= p.pixel_size_um <= 0.3
            assert 1e9 <= p.xi_pa_s_per_m <= 1e11 and 0.02 <= abs(p.v1_um_per_s) <= 0.1


def test_unknown_preset_or_parameter_is_refused(tmp_path):
    from pipeline.errors import InputError

    with pytest.raises(InputError, match="preset 'nope'"):
        synth.write_experiment(tmp_path / "x", preset="nope")
    with pytest.raises(InputError, match="bead_densty"):
        synth.experiment_plan(preset="tiny", bead_densty=1.0)


def test_overrides_fix_a_parameter_without_changing_the_other_draws():
    a = synth.experiment_plan(seed=4, preset="default")
    b = synth.experiment_plan(seed=4, preset="default", xi_pa_s_per_m=2e10)
    for c in a:
        for s in a[c]:
            assert b[c][s].xi_pa_s_per_m == 2e10
            assert b[c][s].cell_length_um == a[c][s].cell_length_um
            assert b[c][s].angle_deg == a[c][s].angle_deg


# ---------------------------------------------------------------------------
# Realistic nuisances (issue 11): each rendered as specified, all in the truth
# ---------------------------------------------------------------------------

#: a small scene for the nuisance checks: 0.3 um pixels, 4 frames
SMALL = dict(
    pixel_size_um=0.3,
    shape_yx=(128, 224),
    n_frames=4,
    cell_length_um=40.0,
    track_width_um=10.0,
    bead_psf_sigma_um=0.25,
    actin_psf_sigma_um=0.3,
)


def _green_at_depth(a, b, z, traction, delta, half_length, epsrel=1e-11):
    """(u_x, u_y) at depth z: nested scipy quad of the paper's G (eq. boussinesq, T_y = 0), split at the peak."""
    pref = 3 / (4 * np.pi * E_PA)

    def inner(xp, comp):
        def f(yp):
            X, Y = a - xp, b - yp
            R3 = (X * X + Y * Y + z * z) ** 1.5
            return (2 * X * X + Y * Y + z * z) / R3 if comp == 0 else X * Y / R3

        pts = [b] if -delta / 2 < b < delta / 2 else None
        return integrate.quad(f, -delta / 2, delta / 2, points=pts, limit=400, epsabs=0, epsrel=epsrel)[0]

    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for comp in (0, 1):
            pts = [a] if -half_length < a < half_length else None
            out.append(
                pref
                * integrate.quad(
                    lambda xp: traction(xp) * inner(xp, comp),
                    -half_length,
                    half_length,
                    points=pts,
                    limit=400,
                    epsabs=0,
                    epsrel=epsrel,
                )[0]
            )
    return out


@pytest.mark.parametrize("z_um", [0.3, 1.0, 4.0])
def test_field_at_depth_matches_independent_quadrature_of_the_half_space_green_tensor(z_um):
    delta, z = 13e-6, z_um * 1e-6
    traction = lambda s: XI * -0.05e-6 * (2 * np.asarray(s) / L_M)  # noqa: E731
    # on the centre line, under the track edge, near a tip, beside the track, beyond a tip
    for a, b in [(10e-6, 0.0), (-5e-6, 6.5e-6), (24e-6, 2e-6), (10e-6, 9e-6), (30e-6, -3e-6)]:
        ux, uy = synth.strip_displacement(np.array([a]), np.array([b]), traction, L_M, delta, E_PA, depth=z)
        rx, ry = _green_at_depth(a, b, z, traction, delta, L_M / 2)
        scale = abs(_green_at_depth(20e-6, 0.0, z, traction, delta, L_M / 2)[0])
        # both quadratures converge to ~1e-10; 1e-7 of the peak leaves room for quad's estimate
        assert ux[0] == pytest.approx(rx, abs=1e-7 * scale), (a, b, ux[0], rx)
        assert uy[0] == pytest.approx(ry, abs=1e-7 * scale), (a, b, uy[0], ry)


def test_field_at_depth_joins_the_surface_field_and_the_paper_s_far_field():
    delta = 13e-6
    traction = lambda s: XI * -0.05e-6 * (2 * np.asarray(s) / L_M)  # noqa: E731
    a = np.array([0.0, 10e-6, 24.9e-6, 10e-6, 40e-6])
    b = np.array([0.0, 6.5e-6, 0.0, 9e-6, 0.0])
    surf = synth.strip_displacement(a, b, traction, L_M, delta, E_PA)
    near = synth.strip_displacement(a, b, traction, L_M, delta, E_PA, depth=1e-12)
    # 1 pm below the surface: the log singularity at the surface is resolved
    # by the graded rule, the two agree to 1e-6 of the peak
    scale = np.abs(surf[0]).max()
    np.testing.assert_allclose(near[0], surf[0], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(near[1], surf[1], rtol=0, atol=1e-6 * scale)
    # far below a uniform load, the paper's appendix (section semi_inf_approx):
    # u_x -> 3 L delta T0 / (4 pi E |z|) at leading order; the next term is
    # O((L/z)^2) = 2.5e-3 at z = 20 L
    T0 = 100.0
    z = 20 * L_M
    ux, _ = synth.strip_displacement(
        np.array([0.0]), np.array([0.0]), lambda s: np.full_like(s, T0), L_M, delta, E_PA, depth=z
    )
    assert ux[0] == pytest.approx(3 * L_M * delta * T0 / (4 * np.pi * E_PA * z), rel=5e-3)


def test_strip_kernel_at_depth_matches_mpmath_at_extreme_ratios():
    import mpmath

    mpmath.mp.dps = 30
    delta = 13e-6
    # X far smaller / larger than z, points on, at and beyond the strip edge
    for X, b, z in [(1e-12, 0.0, 1e-6), (1e-6, 6.5e-6, 1e-12), (5e-5, 2e-6, 3e-8), (2e-8, 1e-5, 4e-6)]:
        kx, ky = synth.strip_kernel(np.array([X]), np.array([b]), delta, np.array([z]))

        def fx(yp):
            Y = b - yp
            return (2 * X * X + Y * Y + z * z) / (X * X + Y * Y + z * z) ** mpmath.mpf(1.5)

        def fy(yp):
            Y = b - yp
            return X * Y / (X * X + Y * Y + z * z) ** mpmath.mpf(1.5)

        pts = sorted({-delta / 2, min(max(b, -delta / 2), delta / 2), delta / 2})
        rx = float(mpmath.quad(fx, pts))
        ry = float(mpmath.quad(fy, pts))
        # double precision closed form: relative 1e-9 even where it cancels
        assert kx[0] == pytest.approx(rx, rel=1e-9), (X, b, z)
        assert ky[0] == pytest.approx(ry, rel=1e-9, abs=1e-12 * abs(rx)), (X, b, z)


def _seq(seed=0, **kw):
    return synth.make_sequence(synth.SceneParams(**(SMALL | kw)), np.random.default_rng(seed))


def _local_excess(img):
    from scipy import ndimage

    img = img.astype(float)
    return img - ndimage.median_filter(img, size=3, mode="reflect")


def test_hot_pixels_and_fixed_pattern_are_the_same_in_every_image_of_both_channels():
    knobs = dict(hot_pixel_fraction=2e-3, hot_pixel_adu=(1500.0, 20000.0), fixed_pattern_adu=4.0, camera_seed=3)
    seq = _seq(**knobs)
    cam = seq.camera
    hx, hy = cam.hot_xy.T
    assert len(hx) == pytest.approx(2e-3 * 128 * 224, abs=4 * np.sqrt(2e-3 * 128 * 224))  # binomial, 4 sigma
    images = [*seq.actin, *seq.beads, seq.rest, seq.blank]
    for img in images:
        exc = _local_excess(img)
        # every listed pixel stands out by most of its excess (its shot noise
        # is ~sqrt(1500) = 40 ADU; a bright bead under it can only add)
        assert np.all(exc[hy, hx] > 0.5 * cam.hot_excess_adu)
    # and nothing else in the blank does: the list is the whole map
    exc = _local_excess(seq.blank)
    found = np.argwhere(exc > 500)
    assert {tuple(v) for v in found} == {(y, x) for x, y in zip(hx, hy)}
    # the fixed pattern: per-column offsets (std 4 ADU) show in the blank's
    # column medians (noise ~0.9 ADU) once the smooth vignetting is removed
    cols = np.median(seq.blank.astype(float), axis=0)
    xs = np.arange(len(cols))
    cols = cols - np.polyval(np.polyfit(xs, cols, 2), xs)
    truth = np.median(cam.fixed_pattern_adu.astype(float), axis=0)
    assert np.corrcoef(cols, truth - truth.mean())[0, 1] > 0.9
    # one camera per experiment: another sequence of the same camera seed has
    # the same defects, another seed other ones
    other = _seq(seed=5, **knobs).camera
    np.testing.assert_array_equal(other.hot_xy, cam.hot_xy)
    np.testing.assert_array_equal(other.fixed_pattern_adu, cam.fixed_pattern_adu)
    assert not np.array_equal(_seq(seed=5, **(knobs | dict(camera_seed=4))).camera.hot_xy, cam.hot_xy)


def _block_means(img, k=16):
    ny, nx = img.shape
    return img[: ny // k * k, : nx // k * k].reshape(ny // k, k, nx // k, k).mean(axis=(1, 3))


def test_each_channel_has_its_own_uneven_illumination_as_stated():
    knobs = dict(
        vignetting=0.3,
        illumination_offcentre=0.4,
        illumination_tilt=0.4,
        illumination_hotspot=0.5,
        bead_density_per_um2=1e-4,
        actin_background_photons=400.0,
        bead_background_photons=400.0,
    )
    seq = _seq(**knobs)
    geo = seq.nuisances["illumination"]
    assert geo["actin"] != geo["beads"]
    for img, ch in ((seq.blank, "actin"), (seq.rest, "beads")):
        g = synth.IlluminationGeometry(**{k: tuple(v) if isinstance(v, list) else v for k, v in geo[ch].items()})
        expected = 400.0 * synth.illumination_field(seq.params.shape_yx, g) + seq.params.offset_adu
        got = _block_means(img.astype(float))
        # 16x16 blocks of Poisson(400): noise 20/16 = 1.3 ADU; the field spans
        # ~200 ADU; 1.5% covers the noise and a bead or two in the rest image
        np.testing.assert_allclose(got, _block_means(expected), rtol=0.015)
        assert np.ptp(_block_means(expected)) > 100  # the unevenness is there to be seen


def test_bleaching_dims_each_channel_with_its_time_constant():
    # diffuse actin only (no texture): the cell's mean is exactly bleach x 400
    seq = _seq(
        actin_bleach_time_s=40.0,
        bead_bleach_time_s=100.0,
        n_frames=6,
        drift_step_px=0.0,
        speckle_photons=0.0,
        actin_diffuse_photons=400.0,
    )
    inside = (
        synth.cell_mask(seq.params.shape_yx, tuple(seq.centre_xy_px[0]), 0.0, 40 / 0.3, 10 / 0.3, 0.4 / 0.3, 1.0) > 0.99
    )
    bg = seq.blank[inside].astype(float).mean()  # same camera, background and illumination
    sig = [(f[inside].astype(float).mean() - bg) for f in seq.actin]
    t = seq.times_s
    # ~4000 px of Poisson(440): 0.1% noise on each mean
    np.testing.assert_allclose(np.array(sig) / sig[0], np.exp(-t / 40.0), rtol=0.01)
    bead = [f.astype(float).sum() - f.size * (seq.params.offset_adu + 30.0 * 0.99) for f in seq.beads]
    np.testing.assert_allclose(np.array(bead) / bead[0], np.exp(-t / 100.0), rtol=0.02)


def test_haze_glows_beyond_the_cell_edge_and_not_in_the_blank():
    H, sig = 300.0, 3.0
    seq = _seq(actin_haze_photons=H, actin_haze_sigma_um=sig, drift_step_px=0.0, vignetting=0.0, rest_drift_px=0.0)
    c = seq.centre_xy_px[0]
    from scipy.special import erf

    for d_um in (1.5, 3.0, 5.0):  # beside the cell, at mid-length
        y = int(round(c[1] + (5.0 + d_um) / 0.3))
        x0 = int(round(c[0]))
        got = seq.actin[0, y, x0 - 10 : x0 + 11].astype(float).mean() - seq.blank[y, x0 - 10 : x0 + 11].mean()
        # blur of a 10 um wide strip (the cell's middle), long axially: the
        # half-plane differences of the Gaussian; 10% covers the cell's
        # finite length, its soft edge and the noise of 21 px
        expected = H * 0.5 * (erf((d_um + 10.0) / (np.sqrt(2) * sig)) - erf(d_um / (np.sqrt(2) * sig)))
        assert got == pytest.approx(expected, rel=0.1), d_um


def test_irregular_cell_outline_spans_l_with_a_fan_a_tail_and_wavy_edges():
    knobs = dict(edge_wave_um=1.0, tail_taper=0.7, fan_width_um=3.0, cell_length_um=36.0, track_width_um=13.0)
    params = synth.SceneParams(**knobs)
    ol = synth.cell_outline_um(params, 1.0, np.random.default_rng(0))
    assert np.ptp(ol[:, 0]) == pytest.approx(36.0, abs=1e-9)  # L is the axial extent
    a, b = ol[:, 0], np.abs(ol[:, 1])
    front = b[(a > 18 - 5) & (a < 18 - 2)].max()
    tail = b[(a > -18 + 1) & (a < -18 + 3)].max()
    assert front > 6.5 + 3.0 - 1.0  # the fan reaches beyond the track (wave up to 1 um)
    assert tail < 6.5 * (1 - 0.7 * 0.5)  # the tail is narrower than the track
    mid = ol[np.abs(a) < 5]
    assert np.std(mid[mid[:, 1] > 0, 1]) > 0.1  # the edges wave
    # rendered: the half-maximum of the mask spans L along the axis, at any angle
    for angle in (0.0, 37.0):
        seq = _seq(**(knobs | dict(angle_deg=angle, drift_step_px=0.0, shape_yx=(160, 224), fan_width_um=1.0)))
        sdf = synth.OutlineSDF(np.array(seq.nuisances["cell_shape"]["outline_axis_frame_um"]))
        m = synth.outline_mask(seq.params.shape_yx, seq.centre_xy_px[0], angle, sdf, 0.3, 0.4)
        yy, xx = np.nonzero(m >= 0.5)
        e = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
        s = (np.stack([xx, yy], 1) - seq.centre_xy_px[0]) @ e * 0.3
        assert np.ptp(s) == pytest.approx(36.0, abs=2 * 0.3)  # within a pixel at each end
        assert seq.nuisances["cell_shape"]["cell_length_um"] == pytest.approx(36.0)


def test_traction_stays_on_the_track_strip_whatever_the_outline_or_the_distractor():
    clean = _seq(seed=2)
    odd = _seq(seed=2, edge_wave_um=1.0, tail_taper=0.7, fan_width_um=3.0, distractor="cell")
    # same beads, same displacements: the traction is the strip's, L x delta
    np.testing.assert_array_equal(odd.bead_rest_xy, clean.bead_rest_xy)
    np.testing.assert_array_equal(odd.bead_disp_um, clean.bead_disp_um)
    np.testing.assert_array_equal(odd.beads[0], clean.beads[0])


@pytest.mark.parametrize("kind", ["cell", "debris"])
def test_distractor_is_off_the_track_in_the_actin_frames_and_not_in_the_blank(kind):
    seq = _seq(seed=1, distractor=kind, shape_yx=(200, 224))
    d = seq.nuisances["distractor"]
    assert d is not None and d["kind"] == kind
    c = np.array(d["centre_xy_px"])
    n = np.array([0.0, 1.0])
    off = abs((c - seq.centre_xy_px[0]) @ n) * 0.3
    assert off >= 5.0 + d["radius_um"][1] + 3.0  # clear of the track strip by 3 um
    for i, f in enumerate(seq.actin):
        x, y = np.rint(c + seq.shift_xy[i]).astype(int)
        patch = f[y - 1 : y + 2, x - 1 : x + 2].astype(float).mean()
        assert patch - seq.blank[y - 1 : y + 2, x - 1 : x + 2].mean() > 0.5 * d["photons_per_px"] * 0.95
    x, y = np.rint(c + seq.rest_shift_xy).astype(int)
    assert abs(
        seq.blank[y - 1 : y + 2, x - 1 : x + 2].astype(float).mean() - seq.blank.astype(float).mean()
    ) < 5 * np.sqrt(40 / 9)  # just background there


def test_beads_at_depth_are_defocused_and_displaced_by_the_field_at_their_depth():
    seq = _seq(
        bead_depth_fraction=0.6,
        bead_surface_layer_um=0.3,
        bead_depth_max_um=4.0,
        bead_defocus_um=0.8,
        bead_density_per_um2=0.004,
        bead_photons=20000.0,
        bead_photons_spread=0.0,
        shape_yx=(300, 300),
    )
    z, sig = seq.bead_depth_um, seq.bead_sigma_um
    deep = z > 0.3
    assert deep.mean() == pytest.approx(0.6, abs=4 * np.sqrt(0.6 * 0.4 / len(z)))  # binomial, 4 sigma
    many = synth.bead_depths_um(20000, seq.params, np.random.default_rng(1))
    assert np.mean(many > 0.3) == pytest.approx(0.6, abs=4 * np.sqrt(0.24 / 20000))
    assert z[~deep].max() <= 0.3 and z.max() <= 4.0
    np.testing.assert_allclose(sig, 0.25 * np.sqrt(1 + (z / 0.8) ** 2))
    # every bead's displacement is the half-space field at its own depth
    p = seq.params
    rel = (seq.bead_rest_xy - seq.centre_xy_px[0]) * p.pixel_size_um * 1e-6
    tr = synth._traction_fn(p)
    ua, ub = synth.strip_displacement(
        rel[:, 0],
        rel[:, 1],
        lambda s: tr(2 * s / (p.cell_length_um * 1e-6)),
        p.cell_length_um * 1e-6,
        p.track_width_um * 1e-6,
        p.young_modulus_kpa * 1e3,
        depth=z * 1e-6,
    )
    np.testing.assert_allclose(seq.bead_disp_um[0], np.stack([ua, ub], 1) * 1e6, rtol=1e-12, atol=1e-15)
    # rendered wider: second moment of isolated deep beads in the (still) rest image
    from scipy.spatial import cKDTree

    d, _ = cKDTree(seq.bead_rest_xy).query(seq.bead_rest_xy, k=2)
    img = seq.rest.astype(float) - np.median(seq.rest)
    checked = 0
    for k in np.flatnonzero(deep & (z > 1.2)):
        x, y = seq.bead_rest_xy[k] + seq.rest_shift_xy
        r = int(np.ceil(3 * sig[k] / 0.3))
        if not (r <= x < 300 - r - 1 and r <= y < 300 - r - 1) or d[k, 1] < 2 * r + 4:
            continue
        yy, xx = np.mgrid[int(y) - r : int(y) + r + 1, int(x) - r : int(x) + r + 1]
        w = img[yy, xx]
        var = (w * ((xx - x) ** 2 + (yy - y) ** 2)).sum() / w.sum() / 2
        # moments inside 3 sigma of a pixelated Gaussian: sigma^2 ~ 0.92 s^2 +
        # 1/12 px^2; 20% covers that truncation and the shot noise
        assert np.sqrt(var) * 0.3 == pytest.approx(sig[k], rel=0.2)
        checked += 1
    assert checked >= 2


@pytest.mark.parametrize("name", sorted(synth.REALISTIC_NUISANCES))
def test_each_realistic_preset_sets_its_nuisance_alone(name):
    base = synth.experiment_plan(seed=1, preset="default")
    one = synth.experiment_plan(seed=1, preset=f"realistic-{name}")
    knobs = synth.REALISTIC_NUISANCES[name]
    for c in base:
        for s in base[c]:
            a, b = dataclasses.asdict(base[c][s]), dataclasses.asdict(one[c][s])
            differ = {k for k in a if a[k] != b[k]}
            # the knobs, and for the shape the (drawn) length of its shorter cells
            allowed = set(knobs) | {"cell_length_um", "centre_xy_px"} if name == "shape" else set(knobs)
            assert differ <= allowed and differ & set(knobs), (name, differ)
    every = synth.experiment_plan(seed=1, preset="realistic")
    seqs = [p for c in every.values() for p in c.values()]
    assert {p.distractor for p in seqs} == {"cell", "debris"}
    dens = [p.bead_density_per_um2 for p in seqs]
    assert min(dens) >= 0.08 and max(dens) <= 2.0 and max(dens) / min(dens) > 2


def test_realistic_experiment_writes_every_nuisance_into_the_truth(tmp_path):
    out = synth.write_experiment(
        tmp_path / "r", seed=0, preset="realistic", n_sequences=1, conditions={"5kPa": 5.0}, **SMALL
    )
    t = json.loads((tmp_path / "r.truth" / "truth.json").read_text())
    seq = t["conditions"]["5kPa"]["sequences"]["seq01"]
    nz = seq["nuisances"]
    assert all(nz["on"].values())
    assert set(nz) >= {"knobs", "camera", "illumination", "cell_shape", "distractor", "beads_at_depth"}
    assert nz["knobs"]["camera_seed"] == 0 and "hot_pixel_fraction" not in seq["params"]
    folder = tmp_path / "r.truth" / "5kPa" / "seq01"
    hot = np.loadtxt(folder / "hot_pixels.csv", delimiter=",", skiprows=1)
    assert len(hot) == nz["camera"]["n_hot_pixels"]
    assert tifffile.imread(folder / "fixed_pattern_adu.tif").shape == (128, 224)
    header = (folder / "beads.csv").read_text().splitlines()[0].split(",")
    assert {"z_um", "psf_sigma_um"} <= set(header)
    blank = tifffile.imread(out / "5kPa" / "seq01" / "actin_blank.tif")
    assert blank.shape == (128, 224)
    # the surface layer the beads are spread through is in the truth and, as a lab's protocol would
    # state it, in the metadata; the beads below it are not
    layer = nz["knobs"]["bead_surface_layer_um"]
    assert layer > 0 and nz["beads_at_depth"]["surface_layer_um"] == layer
    from pipeline.io import load_experiment

    assert load_experiment(out).sequences[0].acquisition.bead_layer_um == layer


def test_cli_synth_sets_a_knob(tmp_path):
    from pipeline.cli import main

    rc = main(
        [
            "synth",
            str(tmp_path / "e"),
            "--preset",
            "tiny",
            "--set",
            "hot_pixel_fraction=0.001",
            "--set",
            "distractor=debris",
        ]
    )
    assert rc == 0
    t = json.loads((tmp_path / "e.truth" / "truth.json").read_text())
    seq = next(iter(t["conditions"].values()))["sequences"]["seq01"]
    assert seq["nuisances"]["knobs"]["hot_pixel_fraction"] == 0.001
    assert seq["nuisances"]["distractor"]["kind"] == "debris"
    assert main(["synth", str(tmp_path / "f"), "--preset", "tiny", "--set", "nope=1"]) == 2


# --------------------------------------------------------------------------
# finite-thickness gel bonded to glass (issue 19)
# --------------------------------------------------------------------------


def test_layer_field_is_stiffer_than_the_half_space_and_tends_to_it_for_thick_gels():
    L, d, E = 50e-6, 10e-6, 5e3
    a = np.linspace(-0.45, 0.45, 7) * L
    b = np.zeros_like(a)

    def traction(s):
        return -500.0 * (2 * s / L)

    ua, _ = synth.strip_displacement(a, b, traction, L, d, E)
    ratios = []
    for H in (10e-6, 40e-6, 2e-3):
        ca, _ = synth.LayerCorrection.build(H, E, L).strip(a, b, traction, L, d)
        ratios.append(np.abs(ua - ca).sum() / np.abs(ua).sum())
    # the glass stiffens the gel: 10 um < 40 um < 2 mm < half-space
    assert ratios[0] < ratios[1] < ratios[2] < 1.0
    assert ratios[2] > 1 - 1e-4  # 2 mm under a 50 um cell: the half-space (correction ~ (L/H)^3)


def test_layer_width_average_is_the_average_of_its_point_field():
    L, d, E, H = 40e-6, 12e-6, 5e3, 15e-6
    gel = synth.LayerCorrection.build(H, E, 2 * L)
    g, w = np.polynomial.legendre.leggauss(16)
    X = 7e-6
    # average over the receiving width of the point field of a unit line load across the strip
    gxx = np.array([[gel.tensor(np.array(X), np.array(y - yp))[0] for yp in 0.5 * d * g] for y in 0.5 * d * g])
    avg = (0.5 * w) @ gxx @ (0.5 * d * w)
    assert gel.width_averaged(np.array(X), d) * 3 / (2 * np.pi * E) == pytest.approx(avg, rel=1e-10)


def test_experiment_with_a_gel_thickness_records_it_and_moves_beads_less(tmp_path):
    from pipeline.io import load_experiment

    thin = synth.write_experiment(
        tmp_path / "thin", seed=3, preset="tiny", gel_thickness_um=12.0, conditions={"5kPa": 5.0}
    )
    half = synth.write_experiment(tmp_path / "half", seed=3, preset="tiny", conditions={"5kPa": 5.0})
    (seq,) = load_experiment(thin).sequences
    assert seq.acquisition.gel_thickness_um == 12.0
    assert load_experiment(half).sequences[0].acquisition.gel_thickness_um is None
    assert seq.acquisition.bead_layer_um is None  # clean scenes: every bead on the surface, none stated
    t_thin = json.loads((synth.truth_dir(thin) / "truth.json").read_text())["conditions"]["5kPa"]["sequences"]["seq01"]
    t_half = json.loads((synth.truth_dir(half) / "truth.json").read_text())["conditions"]["5kPa"]["sequences"]["seq01"]
    assert t_thin["gel_thickness_um"] == 12.0 and "gel_thickness_um" not in t_half
    assert t_thin["xi_pa_s_per_m"] == t_half["xi_pa_s_per_m"]
    # same scene, stiffer support: smaller displacements under the cell (~10 % at L/H ~ 3.5)
    m_thin = t_thin["bead_displacement_under_cell_um"]["median"]
    m_half = t_half["bead_displacement_under_cell_um"]["median"]
    assert 0.75 < m_thin / m_half < 0.97


def test_scene_rejects_a_non_positive_thickness():
    with pytest.raises(ValueError, match="gel_thickness_um"):
        synth.SceneParams(gel_thickness_um=0.0)


def test_speckles_are_carried_by_the_flow_and_fade_in_and_out():
    # v = v1 x with x = 2 s / L (static cell): ds/dt = 2 v1 s / L, so s(t) = s0 exp(2 v1 t / L)
    p = synth.SceneParams(
        profile="linear", v1_um_per_s=-0.05, cell_length_um=50.0, angle_deg=0.0, frame_interval_s=5.0, pixel_size_um=0.2
    )
    times = np.arange(4) * p.frame_interval_s
    centre = np.array([[100.0, 50.0]])
    x_birth, birth, life = np.array([0.5, -0.2]), np.array([-100.0, 7.0]), np.array([1e3, 8.0])
    xy, amp = synth._advected_speckles(
        p, centre, times, x_birth, birth, life, b=np.array([1.0, 0.0]), amp0=np.array([10.0, 10.0])
    )
    s = 0.5 * 25.0 * np.exp(2 * p.v1_um_per_s * times / p.cell_length_um)  # um from the centre
    # RK4 with 4 steps per frame on a slowly varying flow: ~1e-9 um; 1e-6 px is far below any pixel effect
    assert np.allclose(xy[:, 0, 0], 100.0 + s / 0.2, atol=1e-6)
    assert np.allclose(xy[:, 0, 1], 50.0 + 1.0 / 0.2)  # its offset across the axis is kept
    # the second lives from t = 7 s to 15 s: absent before and after; at t = 10 s, 3 s old, it has
    # faded in over 3 of min(frame interval, life / 2) = 4 s
    assert np.isnan(xy[[0, 1, 3], 1]).all() and np.all(amp[[0, 1, 3], 1] == 0)
    assert amp[2, 1] == pytest.approx(10.0 * 3.0 / 4.0) and np.isfinite(xy[2, 1]).all()


# --------------------------------------------------------------------------- crawling scenes


def test_crawling_scene_is_a_traveling_wave_of_the_crawling_model():
    """Flow, traction and speed from pipeline.model.crawling: the bead field is the
    traveling-wave displacement of that flow, the speed obeys the front law."""
    contact = pytest.importorskip("pipeline.model.contact")
    plan = synth.experiment_plan(seed=0, preset="crawling", conditions={"5kPa": 5.0})
    p1, p2 = (synth.with_crawling_speed(p) for p in plan["5kPa"].values())
    assert np.sign(p1.cell_speed_um_per_s) == -np.sign(p2.cell_speed_um_per_s)  # both directions
    cw = synth.crawling_wave(p1)
    L, E, D = p1.cell_length_um * 1e-6, p1.young_modulus_kpa * 1e3, p1.track_width_um * 1e-6
    tips = synth.flow_profile_um_per_s(np.array([-1.0, 1.0]), p1)
    # V = Vm + (v(-1) + v(1)) / 2 and v(1) - v(-1) = -dV (the paper's front laws)
    assert p1.cell_speed_um_per_s == pytest.approx(p1.vm_um_per_s + tips.mean(), rel=1e-6)
    assert tips[1] - tips[0] == pytest.approx(-p1.delta_v_um_per_s, rel=1e-6)
    x = np.linspace(-1.2, 1.2, 25)
    mine = synth.contact_displacement_1d(x, cw.traction, L, p1.epsilon, E, rule=synth._TWO_SIDED_RULE)
    flow = lambda t: np.polynomial.chebyshev.chebval(np.clip(t, -1, 1), cw.flow_series)  # noqa: E731
    theirs = contact.motile_displacement(x, flow, cw.speed, p1.xi_pa_s_per_m, L, D, E)
    # the traction is the crawling solver's, the estimator's solve starts from the flow: measured 3e-8
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-6 * np.abs(theirs).max())
    truth = synth.crawling_truth(p1)
    assert truth["w"] == pytest.approx(truth["gamma"] * truth["speed"] / truth["alpha"] ** 2, rel=1e-9)
    assert 2.0 <= truth["tip_layer_um"] <= 5.0


def test_crawling_preset_reaches_the_couplings_labs_see():
    plan = synth.experiment_plan(seed=1, preset="crawling")
    truths = [synth.crawling_truth(p) for seqs in plan.values() for p in seqs.values()]
    coupling = [abs(t["coupling_number"]) for t in truths]
    assert max(coupling) > 0.5 and min(coupling) < 0.3  # soft and stiff gels
    assert all(0.05 < abs(t["speed_um_per_s"]) < 0.3 for t in truths)


@pytest.mark.parametrize(
    "layout, interleaved, files",
    [
        ("ome-tiff", False, {"stack.ome.tif", "rest.ome.tif", "blank.ome.tif"}),
        ("imagej", True, {"stack.tif", "rest.tif", "blank.tif"}),
    ],
)
def test_multi_channel_layouts_put_the_acquisition_in_the_files_not_the_toml(tmp_path, layout, interleaved, files):
    out = synth.write_experiment(tmp_path / "exp", seed=1, preset="tiny", conditions={"5kPa": 5.0}, n_frames=2)
    synth.write_experiment(
        out, seed=1, preset="tiny", conditions={"5kPa": 5.0}, n_frames=2, layout=layout, interleaved=interleaved
    )  # rewritten in place: one layout left
    assert {p.name for p in (out / "5kPa" / "seq01").iterdir()} == files
    toml = tomllib.loads((out / "experiment.toml").read_text())
    assert "pixel_size_um" not in toml and "frame_interval_s" not in toml
    assert toml["channels"]["interleaved" if interleaved else "actin"] == (2 if interleaved else "FITC")
    with tifffile.TiffFile(out / "5kPa" / "seq01" / next(f for f in files if f.startswith("stack"))) as tif:
        assert tif.series[0].axes == ("TYX" if interleaved else "TCYX")
        assert tif.series[0].shape[0] == (4 if interleaved else 2)  # 2 frames, 2 planes each when interleaved


def test_unknown_layout_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(synth._errors(), match="unknown layout 'zarr'"):
        synth.write_experiment(tmp_path / "exp", preset="tiny", layout="zarr")
    with pytest.raises(synth._errors(), match="interleaved channels need a multi-channel layout"):
        synth.write_experiment(tmp_path / "exp", preset="tiny", interleaved=True)
    assert not (tmp_path / "exp").exists()


def test_the_substrate_field_follows_a_moving_cell_and_stays_put_under_a_static_one():
    rest_xy = np.array([[40.0, 50.0], [60.0, 50.0], [80.0, 52.0]])
    centres = np.array([[60.0, 50.0], [62.0, 50.0], [64.0, 50.0]])  # px, moving +x by 2 px per frame

    def traction(x):
        return np.where(np.abs(x) <= 1, -x, 0.0) * 100.0  # Pa, contractile

    for speed in (0.0, 0.02):
        p = synth.SceneParams(
            cell_speed_um_per_s=speed, pixel_size_um=0.5, cell_length_um=20.0, track_width_um=5.0, angle_deg=0.0
        )
        disp = synth._bead_displacements_um(
            p, rest_xy, centres if speed else centres[:1].repeat(3, 0), traction, None, np.zeros(3)
        )
        # a contractile traction pulls the beads under the cell towards its centre
        assert disp[0, 0, 0] > 0 > disp[0, 2, 0]
        if speed:
            # the centre bead, at the cell's centre in frame 0, is behind it later: pulled forward
            assert abs(disp[0, 1, 0]) < 1e-6 * abs(disp[0, 0, 0]) and disp[2, 1, 0] > 0
        else:
            assert np.array_equal(disp[0], disp[1]) and np.array_equal(disp[0], disp[2])
