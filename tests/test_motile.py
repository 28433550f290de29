"""Specification of the motile fit: the crawling model at the measured speed, the fallback, identifiability."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from pipeline.config import FitSettings
from pipeline.model import contact, crawling, motile
from pipeline.model.friction import fit_friction
from pipeline.numerics import jacobi_table


def _jacobi_weighted(k, theta):
    return lambda t: (1 - t) ** theta * (1 + t) ** (-theta) * jacobi_table(k + 1, theta, -theta, np.array([t]))[k, 0]


@pytest.mark.parametrize("theta", [-0.4, 0.0, 0.3, 0.499])
def test_second_and_third_antiderivatives_of_the_basis_match_quadrature(theta):
    x = np.array([-0.999, -0.7, 0.1, 0.9, 1.0])
    d2 = motile._second_antiderivative(6, theta, x)
    d3 = motile._third_antiderivative(6, theta, x)
    for k in range(1, 6):
        f = _jacobi_weighted(k, theta)
        for j, xv in enumerate(x):
            opts = dict(limit=200, epsabs=1e-13, epsrel=1e-11)
            r2 = quad(lambda t: (xv - t) * f(t), -1, xv, **opts)[0]
            r3 = quad(lambda t: 0.5 * (xv - t) ** 2 * f(t), -1, xv, **opts)[0]
            assert d2[k - 1, j] == pytest.approx(r2, rel=1e-9, abs=1e-11)
            assert d3[k - 1, j] == pytest.approx(r3, rel=1e-9, abs=1e-11)


@pytest.mark.parametrize(
    "p",
    [
        crawling.CrawlingParameters(epsilon=0.4, alpha=0.15, gamma=0.02, delta_v=1.0, vm=1.0),  # w = 0.9
        crawling.CrawlingParameters(epsilon=0.5, alpha=0.12, gamma=0.3, delta_v=-0.8, vm=-1.2),  # w = -22
    ],
)
def test_crawling_flow_at_the_wave_speed_is_the_crawling_solver_s_wave(p):
    """In the crawling solver's units (L = 2, E = 3/(2 pi gamma), xi = 1/alpha^2) the
    fixed-speed model gives the solver's flow, and the mean turnover Vm back."""
    wave = crawling.solve_traveling_wave(p, n_profile=201, profiles=False)
    sol = motile.CrawlingFlow.build(wave.V, 2.0, p.epsilon, 3 / (2 * np.pi * p.gamma)).solve(1 / p.alpha**2, p.alpha)
    v = p.delta_v * sol.flow(wave.x)
    # measured 2e-9 and 1e-11 of the peak flow (the solver's own accuracy)
    np.testing.assert_allclose(v, wave.v, rtol=0, atol=1e-7 * np.abs(wave.v).max())
    v_m, v_p = sol.tip_flows()
    assert wave.V - 0.5 * p.delta_v * (v_m + v_p) == pytest.approx(p.vm, abs=1e-7)
    assert sol.coupling == pytest.approx(p.gamma * wave.V / p.alpha**2)


def test_crawling_displacement_is_the_traveling_wave_displacement_of_its_flow():
    L, D, E, V = 50e-6, 10e-6, 5e3, -0.15e-6
    sol = motile.CrawlingFlow.build(V, L, D, E).solve(2e10, 0.15)
    x = np.random.default_rng(0).uniform(-1, 1, 2000)
    prob = contact.MotileProblem.build(x, sol.flow, V, L, D, E)
    ref = prob.displacement(2e10)
    # two routes to u (antiderivatives of the crawling solution vs a new solve
    # from its flow): measured 6e-9 of the peak
    np.testing.assert_allclose(sol.displacement(x, prob), ref, rtol=0, atol=1e-6 * np.abs(ref).max())


def test_window_average_rule_ends_at_the_tip_with_the_vector_at_its_middle():
    bins = motile.FlowBins(np.array([-0.95, 0.0, 0.5, 0.97]), np.zeros(4), np.ones(4), 0.1)
    nodes, weights = bins.averaging_rule()
    nodes, weights = nodes[:, 0], weights[:, 0]
    assert np.allclose(weights.sum(axis=1), 1.0)
    lo, hi = nodes.min(axis=1), nodes.max(axis=1)
    assert lo[0] > -1 and lo[0] < -0.99 and hi[3] > 0.99 and hi[3] < 1  # interval ends at the tip
    np.testing.assert_allclose(np.sum(nodes * weights, axis=1), bins.x, atol=1e-12)  # middle = vector
    assert hi[1] - lo[1] == pytest.approx(0.2, rel=0.05)  # full window inside


# --------------------------------------------------------------------------- fits on synthetic arrays

L_C, D_C, E_C, XI_C, ALPHA_C, DV_C = 50e-6, 10e-6, 5e3, 2e10, 0.15, 0.15e-6
WINDOW = 5e-6


def _crawling_cell(rng, speed=0.18e-6, xi=XI_C, e_pa=E_C, alpha=ALPHA_C, noise_u=20e-9, n_beads=150, n_frames=6):
    """Bead displacements and PIV vectors (window-averaged, noisy) of a cell of the crawling model."""
    sol = motile.CrawlingFlow.build(speed, L_C, D_C, e_pa).solve(xi, alpha)
    flow = lambda t: DV_C * sol.flow(t)  # noqa: E731
    x = rng.uniform(-1, 1, n_beads * n_frames)
    u = contact.motile_displacement(x, flow, speed, xi, L_C, D_C, e_pa)
    u = u + np.repeat(rng.normal(0, noise_u, n_beads), n_frames) + rng.normal(0, 0.3 * noise_u, x.size)
    h = WINDOW / L_C
    fx = rng.uniform(-1, 1, 2000)
    lo, hi = np.maximum(fx - h, -1), np.minimum(fx + h, 1)
    g, gw = np.polynomial.legendre.leggauss(16)
    fv = np.sum(flow(0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * g) * gw / 2, axis=1)
    fv = fv + rng.normal(0, 0.005e-6, fv.shape)
    vm = speed - 0.5 * DV_C * sum(sol.tip_flows())
    return dict(
        x=x,
        u=u,
        groups=np.tile(np.arange(n_beads), n_frames),
        fx=0.5 * (lo + hi),
        fv=fv,
        fg=np.repeat(np.arange(n_frames), 2000 // n_frames + 1)[:2000],
        speed=speed,
        vm=vm,
        w=sol.coupling,
    )


def _fit(cell, e_pa=E_C, **kw):
    v1 = np.polyfit(cell["fx"], cell["fv"], 1)[0]
    return fit_friction(
        cell["x"],
        cell["u"],
        v1,
        L_C,
        D_C,
        e_pa,
        flow_x=cell["fx"],
        flow_v=cell["fv"],
        flow_groups=cell["fg"],
        cell_speed=cell["speed"],
        groups=cell["groups"],
        group_name="beads",
        flow_window_m=WINDOW,
        **kw,
    )


def test_crawling_cell_is_fitted_by_the_crawling_model_with_all_its_parameters():
    cell = _crawling_cell(np.random.default_rng(3))
    fit = _fit(cell)
    assert fit.model == "motile" and fit.motile_model == "crawling" and fit.identifiability == "determined"
    # 20 nm bead noise on a ~1 um field: measured xi/true 0.99-1.02 over seeds
    assert fit.xi == pytest.approx(XI_C, rel=0.05)
    assert fit.xi_low <= XI_C * 1.01 and fit.xi_high >= XI_C * 0.99
    assert (
        fit.crawling.alpha == pytest.approx(ALPHA_C, rel=0.05)
        and fit.crawling.alpha_low < fit.crawling.alpha < fit.crawling.alpha_high
    )
    assert fit.crawling.eta_h == pytest.approx(fit.xi * fit.crawling.alpha**2 * L_C**2 / 4)
    assert fit.crawling.delta_v == pytest.approx(DV_C, rel=0.05)
    assert fit.crawling.vm == pytest.approx(cell["vm"], rel=0.05)
    assert fit.crawling.gamma == pytest.approx(3e-3 / (np.pi * L_C * E_C))  # for the assumed h chi c0 = 1e-3 N/m
    # the crawling solver's own speed for the fitted parameters
    assert fit.crawling.predicted_speed == pytest.approx(cell["speed"], rel=0.01)
    # the static closed form is biased on a crawling cell
    assert abs(fit.xi_static / XI_C - 1) > 0.05


def test_on_a_gel_of_finite_thickness_the_predicted_speed_says_it_is_the_half_space_model_s(caplog):
    cell = _crawling_cell(np.random.default_rng(3))
    with caplog.at_level("WARNING", logger="pipeline.model.motile"):
        fit = _fit(cell, gel_thickness_m=2 * L_C, settings=FitSettings(substrate="layer"))
    assert fit.substrate.model == "layer" and fit.motile_model == "crawling"
    assert "half-space crawling model" in caplog.text


def test_a_flow_without_tip_layers_falls_back_to_the_measured_flow_profile():
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, 600)
    flow = lambda t: -0.1e-6 - 0.05e-6 * t  # noqa: E731
    u = contact.motile_displacement(x, flow, 0.3e-6, 2e10, 40e-6, 8e-6, 5e3) + rng.normal(0, 10e-9, x.size)
    fx = rng.uniform(-1, 1, 800)
    fv = flow(fx) + rng.normal(0, 0.02e-6, fx.size)
    fit = fit_friction(x, u, -0.05e-6, 40e-6, 8e-6, 5e3, flow_x=fx, flow_v=fv, cell_speed=0.3e-6)
    assert fit.motile_model == "measured flow" and "alpha" in fit.fallback_reason
    assert fit.xi == pytest.approx(2e10, rel=0.05) and fit.xi_low < 2e10 < fit.xi_high
    assert np.isnan(fit.crawling.alpha) and np.isnan(fit.crawling.predicted_speed)
    with pytest.raises(Exception, match="alpha"):
        fit_friction(
            x,
            u,
            -0.05e-6,
            40e-6,
            8e-6,
            5e3,
            flow_x=fx,
            flow_v=fv,
            cell_speed=0.3e-6,
            settings=FitSettings(motile_model="crawling"),
        )


def test_saturated_displacement_gives_a_lower_bound_and_a_flag_not_a_tight_interval():
    """Soft gel, fast cell, high friction (w ~ 2400): u' -> -(L/2V) v, xi only bounded below
    (beyond w ~ 100 the displacement moves less than the 5 % noise can tell)."""
    rng = np.random.default_rng(5)
    speed, e_pa, xi = 0.5e-6, 2e3, 2e13
    w = 3 * xi * speed / (2 * np.pi * e_pa)
    assert w > 2000
    x = rng.uniform(-1, 1, 600)
    flow = lambda t: -0.1e-6 * np.sinh(t / 0.3) / np.sinh(1 / 0.3)  # noqa: E731
    u_true = contact.motile_displacement(x, flow, speed, xi, 40e-6, 8e-6, e_pa)
    u = u_true + rng.normal(0, 0.05 * np.abs(u_true).max(), x.size)
    fx = np.linspace(-0.99, 0.99, 400)
    fit = fit_friction(
        x,
        u,
        -0.05e-6,
        40e-6,
        8e-6,
        e_pa,
        flow_x=fx,
        flow_v=flow(fx),
        cell_speed=speed,
        settings=FitSettings(motile_model="measured flow"),
    )
    assert fit.identifiability == "lower bound only"
    assert math.isinf(fit.xi_high) and 0 < fit.xi_low < xi


def test_fallback_interval_includes_the_flow_uncertainty():
    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, 1500)
    flow = lambda t: -0.1e-6 - 0.05e-6 * t  # noqa: E731
    u = contact.motile_displacement(x, flow, 0.3e-6, 2e10, 40e-6, 8e-6, 5e3) + rng.normal(0, 2e-9, x.size)
    fx = rng.uniform(-1, 1, 400)
    # without the calibrated systematic part, which widens both intervals alike
    kw = dict(flow_x=fx, cell_speed=0.3e-6, settings=FitSettings(motile_model="measured flow", systematic_rel_sd=0.0))
    exact = fit_friction(x, u, -0.05e-6, 40e-6, 8e-6, 5e3, flow_v=flow(fx) + rng.normal(0, 1e-11, fx.size), **kw)
    noisy = fit_friction(x, u, -0.05e-6, 40e-6, 8e-6, 5e3, flow_v=flow(fx) + rng.normal(0, 0.03e-6, fx.size), **kw)
    width = lambda f: math.log(f.xi_high / f.xi_low)  # noqa: E731
    assert width(noisy) > 2 * width(exact)  # the flow's noise dominates the width
    assert noisy.xi_low < 2e10 < noisy.xi_high


def test_a_bin_with_few_frame_pairs_claims_no_more_precision_than_the_scatter_between_pairs():
    rng = np.random.default_rng(8)
    n_pairs = 7
    pair_errors = rng.normal(0, 2e-9, (10, n_pairs))
    fx, fv, fg = [], [], []
    for c, errors in zip(np.linspace(-0.875, 0.925, 10), pair_errors):  # 10 bins with every pair
        for j, e in enumerate(errors):  # a pair's error is shared by its vectors in the bin
            fx += [c - 0.005, c + 0.005]
            fv += [e, e]
            fg += [j, j]
    fx += [0.05, 0.06]  # one bin with a vector of each of 2 pairs that happen to agree
    fv += [1e-9, 1.0001e-9]
    fg += [0, 1]
    bins = motile.bin_flow(np.array(fx), np.array(fv), np.array(fg), 40)
    lone = np.argmin(np.abs(bins.x - 0.055))
    scatter = np.median(pair_errors.std(axis=1, ddof=1))  # between pairs, typical bin
    # 2 pairs: the typical between-pair scatter over sqrt(2), not the 1e-13 spread of its two vectors
    assert bins.se[lone] == pytest.approx(scatter / math.sqrt(2), rel=1e-9)
    # the full bins: their own between-pair scatter, never below the typical one
    own = pair_errors.std(axis=1, ddof=1) / math.sqrt(n_pairs)
    assert np.delete(bins.se, lone) == pytest.approx(np.maximum(own, scatter / math.sqrt(n_pairs)), rel=1e-9)


def test_fallback_continues_the_flow_past_the_last_piv_vectors_as_a_straight_line():
    """PIV sees texture only up to ~0.8 of the half-length, in pairs of close bins (a
    vector grid coarser than the bins): the profile out to the tips is not a cubic
    continued past its last interval (that read xi 100x low on such a cell)."""
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, 600)
    flow = lambda t: -0.08e-6 * t  # noqa: E731
    u = contact.motile_displacement(x, flow, 0.15e-6, 2e10, 42e-6, 6.5e-6, 5e3) + rng.normal(0, 5e-9, x.size)
    grid = np.concatenate([c + np.array([-0.012, 0.012]) for c in np.linspace(-0.8, 0.8, 13)])
    fx = np.repeat(grid, 8)
    fv = flow(fx) + rng.normal(0, 2e-9, fx.size)
    bins = motile.bin_flow(fx, fv, np.tile(np.arange(8), grid.size), 40, 0.15)
    profile = motile._MeasuredProfile.of(bins)
    # the noise on the end slope (bins 0.02 apart within a 0.3 window) over 0.2: ~1 %
    assert profile(np.array([-1.0, 1.0])) == pytest.approx(flow(np.array([-1.0, 1.0])), rel=0.03)
    fit = fit_friction(
        x,
        u,
        -0.08e-6,
        42e-6,
        6.5e-6,
        5e3,
        flow_x=fx,
        flow_v=fv,
        cell_speed=0.15e-6,
        groups=np.arange(x.size),
        settings=FitSettings(motile_model="measured flow"),
    )
    assert fit.identifiability == "determined"
    # 5 nm bead noise, ~1 % flow noise at the tips: measured within 1 %
    assert fit.xi == pytest.approx(2e10, rel=0.03) and fit.xi_low < 2e10 < fit.xi_high


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_crawling_fit_over_seeds_and_directions(seed):
    rng = np.random.default_rng(100 + seed)
    speed = (0.12e-6 + 0.08e-6 * rng.random()) * (1 if seed % 2 else -1)
    e_pa = [5e3, 8e3, 28e3][seed % 3]
    cell = _crawling_cell(rng, speed=speed, e_pa=e_pa, alpha=0.1 + 0.1 * rng.random())
    fit = _fit(cell, e_pa=e_pa)
    assert fit.motile_model == "crawling"
    assert fit.xi == pytest.approx(XI_C, rel=0.05)
    assert fit.crawling.predicted_speed == pytest.approx(speed, rel=0.01)
    if fit.identifiability == "determined":
        width = fit.xi_high - fit.xi_low
        assert fit.xi_low - width <= XI_C <= fit.xi_high + width


def test_window_average_rule_uses_the_measured_support_of_each_vector():
    spread = np.array([[-0.95, -0.9], [0.2, 0.3]])
    support = np.array([[0.02, 0.05], [0.1, 0.1]])
    bins = motile.FlowBins(spread.mean(axis=1), np.zeros(2), np.ones(2), 0.1, spread, support)
    nodes, weights = bins.averaging_rule()
    np.testing.assert_allclose(nodes.min(axis=-1), spread - support, atol=0.02 * support.max())  # Gauss nodes
    np.testing.assert_allclose(np.sum(nodes * weights, axis=-1), spread, atol=1e-12)  # centred on the vector
    np.testing.assert_allclose(weights.sum(axis=-1), 1.0)


def test_bin_flow_takes_the_support_of_the_vectors_at_its_quantiles_and_ignores_a_partial_one():
    fx = np.linspace(-0.99, 0.99, 400)
    sup = 0.1 - 0.05 * np.abs(fx)  # shrinks toward the tips
    bins = motile.bin_flow(fx, 0 * fx, None, 20, 0.1, support=sup)
    np.testing.assert_allclose(bins.support, 0.1 - 0.05 * np.abs(bins.spread), atol=1e-3)
    sup[3] = np.nan  # one vector without a support: the window rule for all
    assert motile.bin_flow(fx, 0 * fx, None, 20, 0.1, support=sup).support is None


def _short_support_piv(rng, cell, end=0.95):
    """PIV vectors of a crawling cell whose windows average only the texture up to
    |x| = ``end`` (an edge taper and a moving cell end), placed at the middle of
    the averaged part, with the half-length of that part."""
    sol = motile.CrawlingFlow.build(cell["speed"], L_C, D_C, E_C).solve(XI_C, ALPHA_C)
    h = WINDOW / L_C
    centre = rng.uniform(-1, 1, 2000)
    lo, hi = np.maximum(centre - h, -end), np.minimum(centre + h, end)
    keep = hi > lo + 0.2 * h
    lo, hi = lo[keep], hi[keep]
    g, gw = np.polynomial.legendre.leggauss(16)
    fv = np.sum(DV_C * sol.flow(0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * g) * gw / 2, axis=1)
    return 0.5 * (lo + hi), fv + rng.normal(0, 0.005e-6, fv.shape), 0.5 * (hi - lo)


def test_crawling_fit_models_the_flow_where_the_piv_windows_saw_texture():
    """The support (pipeline.stages.projection.axial_support) puts the model's average
    where the PIV's was; the window rule, which averages up to the tip, reads the
    tip flow too high there and xi high."""
    rng = np.random.default_rng(8)
    cell = _crawling_cell(rng)
    fx, fv, sup = _short_support_piv(rng, cell)
    fg = np.arange(fx.size) % 6
    v1 = np.polyfit(fx, fv, 1)[0]
    kw = dict(
        flow_x=fx,
        flow_v=fv,
        flow_groups=fg,
        cell_speed=cell["speed"],
        groups=cell["groups"],
        group_name="beads",
        flow_window_m=WINDOW,
    )
    with_support = fit_friction(cell["x"], cell["u"], v1, L_C, D_C, E_C, flow_support=sup, **kw)
    window_rule = fit_friction(cell["x"], cell["u"], v1, L_C, D_C, E_C, **kw)
    assert with_support.motile_model == "crawling"
    assert with_support.xi == pytest.approx(XI_C, rel=0.05)  # as the full-support fit above
    assert with_support.crawling.delta_v == pytest.approx(DV_C, rel=0.05)
    # texture up to |x| = 0.95: the window rule reads xi 2.3-2.4 % higher than the
    # support over seeds 8-10 (xi/true 1.010-1.029 against 0.986-1.006)
    assert window_rule.xi / with_support.xi > 1.01
