"""Specification of the fit of xi: static closed form, paper's form, motile model, model choice."""

import dataclasses

import numpy as np
import pytest

from pipeline.config import FitSettings
from pipeline.model.contact import motile_displacement, static_displacement
from pipeline.model.friction import FitError, choose_model, fit_friction

# a static cell like the paper's 8 kPa example: L = 50 um, delta = 5 um (eps = 0.2)
L, DELTA, E, XI, V1 = 50e-6, 5e-6, 8e3, 1e10, -0.05e-6
N_FRAMES, N_BEADS = 15, 60


def _static_scene(rng, noise_frac=0.05, xi=XI, e_pa=E):
    x = rng.uniform(-1, 1, (N_FRAMES, N_BEADS))
    u = static_displacement(x, V1, xi, L, DELTA, e_pa)
    u = u + rng.normal(0, noise_frac * np.abs(u).max(), u.shape)
    groups = np.repeat(np.arange(N_FRAMES), N_BEADS)
    return x.ravel(), u.ravel(), groups


def test_static_fit_recovers_xi_exactly_without_noise():
    x = np.linspace(-0.98, 0.98, 50)
    u = static_displacement(x, V1, XI, L, DELTA, E)
    fit = fit_friction(x, u, V1, L, DELTA, E)
    assert fit.model == "static"
    assert fit.xi == pytest.approx(XI, rel=1e-12)  # linear least squares on exact data
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert fit.rms_residual < 1e-12 * np.abs(u).max()


#: The statistical part of the interval alone (the systematic part is tested apart).
BOOTSTRAP_ONLY = FitSettings(systematic_rel_sd=0.0)


def test_static_fit_with_noise_is_within_its_bootstrap_interval_and_2_percent():
    fit = fit_friction(
        *_static_scene(np.random.default_rng(3))[:2],
        V1,
        L,
        DELTA,
        E,
        groups=_static_scene(np.random.default_rng(3))[2],
        settings=BOOTSTRAP_ONLY,
    )
    # 900 points with 5 % noise: the standard error of xi is ~0.3 %
    assert fit.xi == pytest.approx(XI, rel=0.02)
    assert fit.xi_low < XI < fit.xi_high
    assert fit.xi_high / fit.xi_low < 1.05  # a tight, non-degenerate interval
    assert "15 frames" in fit.interval and "95%" in fit.interval
    assert fit.n_points == N_FRAMES * N_BEADS
    assert 0.9 < fit.r2 < 1.0


def test_paper_m0_form_underestimates_xi_by_a_third_at_eps_0p2():
    x, u, g = _static_scene(np.random.default_rng(4), noise_frac=0.0)
    fit = fit_friction(x, u, V1, L, DELTA, E, groups=g)
    # the printed x M0 form over-predicts the displacement (x1.46 mid-cell), so the
    # least-squares xi is 0.652 xi on uniformly spread beads (the issue said ~30 % low)
    assert fit.xi_m0 / fit.xi == pytest.approx(0.652, abs=0.01)
    # and its curve is what the figure should not show as "the model"
    xs = np.array([0.5])
    assert fit.curve(xs, "m0")[0] == pytest.approx(fit.curve(xs)[0] * 1.456 * 0.652, rel=0.02)


def test_bootstrap_over_beads_when_no_frames_are_given():
    x, u, _ = _static_scene(np.random.default_rng(5))
    fit = fit_friction(x, u, V1, L, DELTA, E)
    assert "beads" in fit.interval and fit.xi_low < fit.xi < fit.xi_high


@pytest.mark.parametrize("xi, e_pa", [(1e3, 1e5), (1e8, 5e3), (1e14, 1e3), (1e16, 1e2)])
def test_static_fit_at_extreme_xi_l_over_e(xi, e_pa):
    # xi L / E_s from 5e-10 s to 5e9 s: the fit is scale-free
    x, u, g = _static_scene(np.random.default_rng(6), noise_frac=0.01, xi=xi, e_pa=e_pa)
    fit = fit_friction(x, u, V1, L, DELTA, e_pa, groups=g)
    assert fit.xi == pytest.approx(xi, rel=0.01)
    assert all(np.isfinite([fit.xi, fit.xi_m0, fit.xi_low, fit.xi_high, fit.r2, fit.rms_residual]))


# --------------------------------------------------------------------------- motile

LM, DM, EM, XIM, VM = 40e-6, 8e-6, 5e3, 2e10, 0.3e-6  # w = 3 xi V / (2 pi E) = 0.57


def _flow(t):
    # lab-frame actin flow of a cell crawling towards +x: retrograde mean and contraction
    return -0.1e-6 - 0.05e-6 * t


def _motile_scene(rng):
    x = rng.uniform(-1, 1, (N_FRAMES, N_BEADS))
    # truth from a finer discretisation than the fit's (600 vs 96 elements)
    u = motile_displacement(x.ravel(), _flow, VM, XIM, LM, DM, EM)
    u = u + rng.normal(0, 0.03 * np.abs(u).max(), u.shape)
    fx = rng.uniform(-1, 1, 600)
    fv = _flow(fx) + rng.normal(0, 0.03e-6, fx.shape)
    return x.ravel(), u, fx, fv, np.repeat(np.arange(N_FRAMES), N_BEADS)


def test_motile_cell_is_fitted_by_the_motile_model_and_not_by_the_static_formula():
    x, u, fx, fv, g = _motile_scene(np.random.default_rng(7))
    v1 = np.polyfit(fx, fv, 1)[0]
    fit = fit_friction(x, u, v1, LM, DM, EM, flow_x=fx, flow_v=fv, cell_speed=VM, groups=g)
    assert fit.model == "motile"
    assert fit.choice.speed_ratio > 1  # |V| = 0.3 um/s against a ~0.1 um/s flow
    assert fit.xi == pytest.approx(XIM, rel=0.15)  # the tolerance (measured: ~1 %)
    assert fit.xi_low < XIM < fit.xi_high
    assert fit.r2 > 0.9  # 3 % of peak noise on a ~0.5-peak-rms signal leaves r2 ~ 0.94
    assert fit.coupling == pytest.approx(3 * fit.xi * VM / (2 * np.pi * EM))
    # the static closed form on the same data fails visibly: wrong sign here
    assert not abs(fit.xi_static / XIM - 1) < 0.5
    with pytest.raises(FitError, match="not positive"):
        fit_friction(x, u, v1, LM, DM, EM, flow_x=fx, flow_v=fv, cell_speed=VM, settings=FitSettings(model="static"))
    # the fitted curve is the motile model
    assert np.allclose(fit.curve(x[:5]), motile_displacement(x[:5], _flow, VM, fit.xi, LM, DM, EM), rtol=0.05)


def test_symmetric_motile_cell_biases_the_static_fit():
    # pure contraction (no mean flow) but a crawling cell: static xi is biased, motile is not
    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, 400)
    flow = lambda t: -0.1e-6 * t  # noqa: E731
    u = motile_displacement(x, flow, VM, XIM, LM, DM, EM)
    fit = fit_friction(x, u, -0.1e-6, LM, DM, EM, cell_speed=VM)
    assert fit.model == "motile"
    assert fit.xi == pytest.approx(XIM, rel=0.01)
    assert abs(fit.xi_static / XIM - 1) > 0.15


def test_motile_fit_of_a_cell_at_rest_agrees_with_the_static_fit():
    x = np.linspace(-0.95, 0.95, 40)
    u = static_displacement(x, V1, XI, L, DELTA, E)
    fit = fit_friction(x, u, V1, L, DELTA, E, cell_speed=0.0, settings=FitSettings(model="motile"))
    assert fit.model == "motile" and fit.choice.reason.startswith("forced")
    assert fit.xi == pytest.approx(XI, rel=1e-6)  # Brent tolerance in log xi


# --------------------------------------------------------------------------- model choice


def test_model_choice_is_static_for_a_still_cell_and_motile_for_a_fast_one():
    args = (XI, L, DELTA, E)
    assert choose_model(V1, 0.0, *args).model == "static"
    assert choose_model(V1, 0.09 * abs(V1), *args).model == "static"  # below 0.1 |v1|
    moving = choose_model(V1, 0.2 * abs(V1), *args)
    assert moving.model == "motile" and moving.speed_ratio == pytest.approx(0.2)
    assert "0.2" in moving.reason
    # a large uniform component of the flow raises the flow scale
    assert choose_model(V1, 0.2 * abs(V1), *args, flow_v=np.full(10, 4 * V1)).model == "static"


def test_model_choice_is_motile_when_the_substrate_velocity_is_not_negligible():
    # slow cell (5 % of the flow) but stiff coupling: w = 3 xi V/(2 pi E) ~ 6
    V = 0.05 * abs(V1)
    xi = 6 * 2 * np.pi * E / (3 * V)
    c = choose_model(V1, V, xi, L, DELTA, E)
    assert c.speed_ratio < 0.1 < c.substrate_ratio and c.model == "motile"
    # a measured substrate velocity counts too
    c2 = choose_model(V1, 0.0, XI, L, DELTA, E, substrate_speed=0.5 * abs(V1))
    assert c2.model == "motile" and c2.substrate_ratio == pytest.approx(0.5)


def test_model_choice_can_be_forced_and_rejects_unknown_models():
    assert choose_model(V1, 1.0, XI, L, DELTA, E, settings=FitSettings(model="static")).model == "static"
    with pytest.raises(ValueError, match="auto"):
        choose_model(V1, 0.0, XI, L, DELTA, E, settings=FitSettings(model="dynamic"))


# --------------------------------------------------------------------------- degenerate input


def test_degenerate_data_raise_fit_errors_and_bad_arguments_value_errors_that_name_the_problem():
    x = np.linspace(-0.9, 0.9, 30)
    u = static_displacement(x, V1, XI, L, DELTA, E)
    with pytest.raises(FitError, match="at least 10"):
        fit_friction(x[:5], u[:5], V1, L, DELTA, E)
    with pytest.raises(FitError, match="v1 is 0"):
        fit_friction(x, u, 0.0, L, DELTA, E)
    with pytest.raises(FitError, match="not positive"):
        fit_friction(x, -u, V1, L, DELTA, E)
    with pytest.raises(ValueError, match="Young modulus"):
        fit_friction(x, u, V1, L, DELTA, 0.0)
    with pytest.raises(ValueError, match="30 positions but 29"):
        fit_friction(x, u[:-1], V1, L, DELTA, E)
    nan_u = u.copy()
    nan_u[:25] = np.nan  # NaNs are dropped, then too few remain
    with pytest.raises(FitError, match="5 finite"):
        fit_friction(x, nan_u, V1, L, DELTA, E)


def test_settings_dataclass_carries_the_fit_fields():
    s = FitSettings()
    fields = {f.name for f in dataclasses.fields(s)}
    assert {"model", "motile_threshold", "n_bootstrap", "confidence", "motile_modes", "flow_degree"} <= fields


def test_bootstrap_includes_the_flow_uncertainty_when_piv_samples_are_given():
    rng = np.random.default_rng(9)
    x, u, g = _static_scene(rng, noise_frac=0.02)
    fx = rng.uniform(-1, 1, 300)
    fv = V1 * fx + rng.normal(0, 0.5 * abs(V1), fx.shape)  # noisy PIV: slope known to ~5 %
    fg = np.repeat(np.arange(15), 20)
    beads_only = fit_friction(x, u, V1, L, DELTA, E, groups=g, settings=BOOTSTRAP_ONLY)
    both = fit_friction(x, u, V1, L, DELTA, E, groups=g, flow_x=fx, flow_v=fv, flow_groups=fg, settings=BOOTSTRAP_ONLY)
    assert "flow taken as exact" in beads_only.interval and "15 PIV frame pairs" in both.interval
    assert both.xi == beads_only.xi  # the static estimate uses the given v1
    # the slope's ~5 % standard error now dominates the width of the interval
    assert (both.xi_high - both.xi_low) > 5 * (beads_only.xi_high - beads_only.xi_low)
    assert both.xi_low < XI < both.xi_high


def test_a_static_fit_whose_flow_slope_is_not_resolved_is_flagged_undetermined():
    rng = np.random.default_rng(9)
    x, u, g = _static_scene(rng, noise_frac=0.02)
    fx = rng.uniform(-1, 1, 300)
    fg = np.repeat(np.arange(15), 20)
    resolved = V1 * fx + rng.normal(0, 0.5 * abs(V1), fx.shape)  # slope known to ~5 %
    # the per-pair slopes' standard error ~ |v1|: about 1 resample in 6 has the other sign
    unresolved = V1 * fx + rng.normal(0, 10 * abs(V1), fx.shape)
    fits = [
        fit_friction(x, u, V1, L, DELTA, E, groups=g, flow_x=fx, flow_v=fv, flow_groups=fg, settings=BOOTSTRAP_ONLY)
        for fv in (resolved, unresolved)
    ]
    assert fits[0].identifiability == "determined" and 0 < fits[0].xi_low < fits[0].xi_high
    assert fits[1].xi_low <= 0  # resamples of the other sign reach into the interval
    assert fits[1].identifiability == "undetermined"


def test_beads_at_known_transverse_positions_are_fitted_without_bias():
    from pipeline.model.contact import static_displacement_at

    rng = np.random.default_rng(10)
    x = rng.uniform(-1, 1, 600)
    y = rng.uniform(-0.2, 0.2, 600) * DELTA  # near the centreline only
    u = static_displacement_at(x, y, V1, XI, L, DELTA, E)
    averaged = fit_friction(x, u, V1, L, DELTA, E)
    pointwise = fit_friction(x, u, V1, L, DELTA, E, y=y)
    assert averaged.xi / XI > 1.05  # the width-averaged kernel over-estimates xi here
    assert pointwise.xi == pytest.approx(XI, rel=1e-10)


def test_the_interval_adds_the_systematic_error_in_quadrature_in_log_xi():
    from pipeline.model.friction import _interval

    rng = np.random.default_rng(0)
    samples = np.exp(rng.normal(np.log(1e10), 0.02, 4000))
    bare = FitSettings(systematic_rel_sd=0.0)
    lo0, hi0, text0 = _interval(samples, bare, "beads", 50, 1e10)
    assert "systematic" not in text0
    assert np.log(1e10 / lo0) == pytest.approx(1.96 * 0.02, rel=0.05)  # percentiles of the resamples
    lo, hi, text = _interval(samples, FitSettings(systematic_rel_sd=0.05), "beads", 50, 1e10)
    assert "plus a systematic 5%" in text
    for bound, bare_bound in ((lo, lo0), (hi, hi0)):
        assert abs(np.log(bound / 1e10)) == pytest.approx(np.hypot(np.log(bare_bound / 1e10), 1.959964 * 0.05))


# --------------------------------------------------------------------------
# finite-thickness gel (issue 19)
# --------------------------------------------------------------------------


def _layer_scene(thickness_um, n=1200, length_um=50.0, width_um=10.0, speed_um_s=0.0, seed=5):
    """Exact bead displacements of the generator's own bonded-layer field (real-space
    Hankel route, independent of pipeline.model.layer), beads spread over the track."""
    from pipeline import synth

    params = synth.SceneParams(
        cell_length_um=length_um,
        track_width_um=width_um,
        gel_thickness_um=thickness_um,
        young_modulus_kpa=E / 1e3,
        xi_pa_s_per_m=XI,
        v1_um_per_s=V1 * 1e6,
        cell_speed_um_per_s=speed_um_s,
    )
    rng = np.random.default_rng(seed)
    Lm, dm = length_um * 1e-6, width_um * 1e-6
    a, b = rng.uniform(-Lm / 2, Lm / 2, n), rng.uniform(-dm / 2, dm / 2, n)
    gel = synth._layer_for(params, 2 * Lm)
    traction = synth._traction_fn(params, gel)
    ua, _ = synth.strip_displacement(a, b, lambda s: traction(2 * s / Lm), Lm, dm, E)
    ca, _ = gel.strip(a, b, lambda s: traction(2 * s / Lm), Lm, dm)
    return 2 * a / Lm, ua - ca, b, Lm, dm


def test_thin_gel_is_fitted_with_the_layer_kernel_and_recovers_xi():
    x, u, y, Lm, dm = _layer_scene(12.0)
    settings = FitSettings(n_bootstrap=50)
    fit = fit_friction(x, u, V1, Lm, dm, E, y=y, gel_thickness_m=12e-6, settings=settings)
    half = fit_friction(x, u, V1, Lm, dm, E, y=y, settings=settings)
    assert fit.substrate.model == "layer" and "finite-thickness kernel" in fit.substrate.reason
    # two independent computations of the same field (generator: real-space Hankel,
    # splines ~1e-7, 2-D Gauss; estimator: 1-D Fourier of the width integral): measured 1e-10
    assert fit.xi == pytest.approx(XI, rel=1e-6)
    # the half-space kernel reads xi ~11 % low on a 12 um gel under a 50 um cell
    assert 0.85 < half.xi / XI < 0.93
    assert fit.substrate.thickness_effect == pytest.approx(fit.xi / half.xi, rel=1e-12)
    assert half.substrate.model == "half-space" and "no gel_thickness_um" in half.substrate.reason


def test_thick_gel_keeps_the_half_space_kernel_when_the_effect_is_below_the_threshold():
    x, u, y, Lm, dm = _layer_scene(200.0, n=400)
    fit = fit_friction(x, u, V1, Lm, dm, E, y=y, gel_thickness_m=200e-6, settings=FitSettings(n_bootstrap=20))
    half = fit_friction(x, u, V1, Lm, dm, E, y=y, settings=FitSettings(n_bootstrap=20))
    assert fit.substrate.model == "half-space" and "<= 1%" in fit.substrate.reason
    assert fit.xi == half.xi  # same kernel, same numbers
    assert 1.0 < fit.substrate.thickness_effect < 1.001  # 200 um under 50 um: +0.03 %


def test_paper_case_thickness_effect_is_below_half_a_percent():
    # L 50 um, delta 10 um, H 70 um (the paper's gels): the half-space reads xi 0.37 % low
    x, u, y, Lm, dm = _layer_scene(70.0, n=600)
    fit = fit_friction(x, u, V1, Lm, dm, E, y=y, gel_thickness_m=70e-6, settings=FitSettings(n_bootstrap=20))
    assert 1.002 < fit.substrate.thickness_effect < 1.006
    assert fit.substrate.model == "half-space"
    forced = fit_friction(
        x, u, V1, Lm, dm, E, y=y, gel_thickness_m=70e-6, settings=FitSettings(n_bootstrap=20, substrate="layer")
    )
    assert forced.substrate.model == "layer" and "forced" in forced.substrate.reason
    assert forced.xi == pytest.approx(XI, rel=1e-6)


def test_motile_cell_on_a_thin_gel_is_fitted_with_the_layer_kernel():
    x, u, y, Lm, dm = _layer_scene(20.0, n=500, speed_um_s=0.04)
    fx = np.linspace(-1, 1, 101)
    kw = dict(cell_speed=0.04e-6, flow_x=fx, flow_v=V1 * fx, settings=FitSettings(n_bootstrap=20))
    fit = fit_friction(x, u, V1, Lm, dm, E, gel_thickness_m=20e-6, **kw)
    half = fit_friction(x, u, V1, Lm, dm, E, **kw)
    assert fit.model == "motile" and fit.substrate.model == "layer"
    # width-averaged motile model on beads spread across the track: ~0.3 % sampling bias
    assert fit.xi == pytest.approx(XI, rel=0.01)
    assert half.xi / XI < 0.96  # the half-space reads ~6 % low
    assert fit.curve(np.array([0.3])).shape == (1,)


def test_substrate_choice_rules():
    from pipeline.model.friction import choose_substrate

    assert choose_substrate(1.0, float("nan"), None).model == "half-space"
    assert choose_substrate(1.0, 1.02, 20e-6).model == "layer"
    assert choose_substrate(1.0, 1.005, 20e-6).model == "half-space"
    assert choose_substrate(1.0, 1.005, 20e-6, FitSettings(thickness_threshold=0.001)).model == "layer"
    # the effect cannot be computed (no static fit): the more exact kernel
    assert choose_substrate(float("nan"), float("nan"), 20e-6).model == "layer"
    assert choose_substrate(1.0, 1.5, 20e-6, FitSettings(substrate="half-space")).model == "half-space"
    with pytest.raises(FitError, match="needs gel_thickness_um"):
        choose_substrate(1.0, float("nan"), None, FitSettings(substrate="layer"))
    with pytest.raises(ValueError, match="fit.substrate"):  # refused where the settings are built
        FitSettings(substrate="glass")
    x = np.linspace(-0.9, 0.9, 40)
    with pytest.raises(ValueError, match="gel thickness must be positive"):
        fit_friction(x, static_displacement(x, V1, XI, L, DELTA, E), V1, L, DELTA, E, gel_thickness_m=-1e-6)


# --------------------------------------------------------------------------- the parts of fit_friction


def test_static_estimates_and_fit_static_are_the_static_branch_of_fit_friction():
    """fit_friction = bead data -> static_estimates -> model choice -> fit_static: the parts
    called alone give the same xi, interval and substrate (bit for bit)."""
    from pipeline.model import friction

    x, u, g = _static_scene(np.random.default_rng(7))
    fit = fit_friction(x, u, V1, L, DELTA, E, groups=g)
    gidx = np.unique(g, return_inverse=True)[1]
    est = friction.static_estimates(x, u, None, gidx, V1, L, DELTA, E)
    assert est.xi == fit.xi_static and est.xi_m0 == fit.xi_m0 and est.substrate == fit.substrate
    assert est.kernel_correction is None  # no gel thickness: the half-space
    common = {
        f: getattr(fit, f)
        for f in (
            "xi_m0",
            "xi_static",
            "n_points",
            "choice",
            "eps",
            "length_m",
            "track_width_m",
            "young_modulus_pa",
            "v1",
            "cell_speed",
            "flow_coefficients",
            "motile_modes",
            "substrate",
        )
    }
    alone = friction.fit_static(u, gidx, "frames", est, None, common, FitSettings())
    assert (alone.xi, alone.xi_low, alone.xi_high, alone.interval) == (fit.xi, fit.xi_low, fit.xi_high, fit.interval)


def test_static_estimates_need_a_flow_when_v1_is_zero():
    from pipeline.model import friction

    x = np.linspace(-0.9, 0.9, 20)
    with pytest.raises(FitError, match="v1 is 0"):
        friction.static_estimates(x, 0 * x, None, np.arange(20), 0.0, L, DELTA, E)
    est = friction.static_estimates(x, 0 * x, None, np.arange(20), 0.0, L, DELTA, E, has_flow=True)
    assert np.isnan(est.xi) and np.isnan(est.xi_m0)


def test_beads_spread_through_a_surface_layer_are_fitted_without_bias_when_the_layer_is_given():
    """Beads uniformly 0-0.5 um deep, displaced by the generator's own Cerruti field at their depth
    (pipeline.synth.strip_displacement): the surface model reads xi low, the stated layer does not."""
    from pipeline import synth

    rng = np.random.default_rng(3)
    n, layer = 400, 0.5e-6
    x = rng.uniform(-0.95, 0.95, n)
    y = rng.uniform(-0.5, 0.5, n) * DELTA
    z = rng.uniform(0.0, layer, n)
    u, _ = synth.strip_displacement(x * L / 2, y, lambda s: XI * V1 * 2 * s / L, L, DELTA, E, depth=z)
    surface = fit_friction(x, u, V1, L, DELTA, E, y=y)
    stated = fit_friction(x, u, V1, L, DELTA, E, y=y, bead_layer_m=layer)
    assert surface.xi / XI < 0.97 and surface.bead_layer_m == 0.0  # surface-layer beads move less
    # the depths are a sample of the uniform layer: their mean scatters by layer / sqrt(12 n), 2.9 % of
    # the mean depth, so the ~7.5 % deficit by ~0.2 % of xi (1 SD); 4000 beads, 2 seeds: +0.07, -0.04 %
    assert stated.xi == pytest.approx(XI, rel=0.005)
    assert stated.bead_layer_m == layer
    with pytest.raises(ValueError, match="bead layer"):
        fit_friction(x, u, V1, L, DELTA, E, y=y, bead_layer_m=-1e-7)
