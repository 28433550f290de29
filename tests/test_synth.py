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
import time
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
        return (eps * np.arcsinh((1 - x) / eps) + eps * np.arcsinh((1 + x) / eps)
                + (1 - x) * np.log((eps + np.sqrt((1 - x) ** 2 + eps ** 2)) / (1 - x))
                + (1 + x) * np.log((eps + np.sqrt((1 + x) ** 2 + eps ** 2)) / (1 + x)))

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
    theirs = contact.motile_displacement(x, v, V, XI, L, delta, E_PA, n_nodes=192)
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
    base = dict(shape_yx=(160, 200), pixel_size_um=0.2, n_frames=4, cell_length_um=24.0,
                track_width_um=6.0, bead_density_per_um2=0.02, bead_min_distance_um=4.0,
                bead_photons=5e5, bead_photons_spread=0.0, bead_background_photons=0.0,
                read_noise_e=0.0, offset_adu=0.0, vignetting=0.0, bead_bleach_time_s=1e12,
                drift_step_px=1.5, rest_drift_px=6.0, xi_pa_s_per_m=3e10, young_modulus_kpa=2.0)
    base.update(kw)
    return synth.SceneParams(**base)


def _centroid(img, x, y, r=4):
    x0, y0 = int(round(x)), int(round(y))
    win = img[y0 - r:y0 + r + 1, x0 - r:x0 + r + 1].astype(float)
    yy, xx = np.mgrid[y0 - r:y0 + r + 1, x0 - r:x0 + r + 1]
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
    p = _bright_sparse_scene(speckle_lifetime_s=1e6, actin_diffuse_photons=0.0, speckle_photons=2e4,
                             speckle_density_per_um2=0.3, actin_background_photons=0.0, drift_step_px=0.0,
                             v1_um_per_s=-0.08, n_frames=3, frame_interval_s=10.0)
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
    p = synth.SceneParams(cell_length_um=40.0, track_width_um=10.0, v1_um_per_s=v1, speckle_lifetime_s=40.0,
                          speckle_density_per_um2=4.0, n_frames=13, frame_interval_s=10.0)
    xy, amp = synth._speckle_tracks(p, np.array([p.centre0_xy_px] * p.n_frames),
                                    np.arange(p.n_frames) * p.frame_interval_s, np.random.default_rng(2))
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
    required = ["xi_pa_s_per_m", "v1_um_per_s", "cell_length_um", "track_width_um", "epsilon",
                "young_modulus_kpa", "angle_deg", "centre_xy_px", "cell_speed_um_per_s",
                "drift_shift_xy_px", "rest_shift_xy_px", "params"]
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
            np.testing.assert_allclose(drift[drift.image == "frame"][["dx_px", "dy_px"]].to_numpy(),
                                       t["drift_shift_xy_px"], atol=1e-5)  # CSV keeps 6 digits
            prof = pd.read_csv(tdir / "profiles.csv")
            assert {"x_norm", "v_um_per_s", "u_mean_um", "u_centre_um", "traction_pa"} <= set(prof)
    # sequences with another track width say so in their sequence.toml
    assert (out / "5kPa" / "seq02" / "sequence.toml").exists()


def test_tiny_preset_is_fast_and_small(tmp_path):
    t0 = time.perf_counter()
    out = synth.write_experiment(tmp_path / "tiny", seed=0, preset="tiny")
    elapsed = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in tmp_path.rglob("*") if f.is_file())
    assert elapsed < 5.0  # ~0.7 s on the shared 2-core machine; 5 s leaves room for load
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
            u = synth.contact_displacement_1d(x, tr, p.cell_length_um * 1e-6, p.epsilon,
                                              p.young_modulus_kpa * 1e3)
            umax_px = np.abs(u).max() * 1e6 / p.pixel_size_um
            assert 0.2 < umax_px < 20, (name, p.young_modulus_kpa, umax_px)  # <= ~3 um at 0.16 um/px
            assert 40 <= p.cell_length_um <= 60 and 0.1 <= p.pixel_size_um <= 0.3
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


@pytest.mark.parametrize("layout, interleaved, files", [
    ("ome-tiff", False, {"stack.ome.tif", "rest.ome.tif", "blank.ome.tif"}),
    ("imagej", True, {"stack.tif", "rest.tif", "blank.tif"}),
])
def test_multi_channel_layouts_put_the_acquisition_in_the_files_not_the_toml(tmp_path, layout, interleaved, files):
    out = synth.write_experiment(tmp_path / "exp", seed=1, preset="tiny", conditions={"5kPa": 5.0}, n_frames=2)
    synth.write_experiment(out, seed=1, preset="tiny", conditions={"5kPa": 5.0}, n_frames=2, layout=layout,
                           interleaved=interleaved)  # rewritten in place: one layout left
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
