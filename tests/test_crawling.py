"""Specification of the crawling solver (pipeline.model.crawling).

Analytic checks of the paper's special cases, convergence of the spectral
method, agreement with an independent brute-force discretisation, the
exponential-kernel BVP, the dimensional front end, and behaviour at the
extremes of the parameter ranges.
"""

import math
import warnings

import numpy as np
import pytest
from scipy import integrate, optimize, special

from pipeline.crawling import collocation, galerkin, profiles, solver
from pipeline.crawling.galerkin import r1_kernel
from pipeline.model import crawling as cr
from pipeline.model.crawling import CrawlingParameters

PAPER = CrawlingParameters(epsilon=0.2, alpha=0.1, gamma=0.02, delta_v=1.0, vm=1.5)


# ---------------------------------------------------------------------------
# an independent discretisation: piecewise-constant traction on a graded mesh,
# midpoint collocation, every panel integral in closed form
# ---------------------------------------------------------------------------


def brute_force_velocity(p: CrawlingParameters, n: int) -> float:
    s = np.linspace(0, 1, n // 2 + 1)
    half = s**2  # mesh graded quadratically toward both edges
    edges = np.concatenate((-1 + half, 1 - half[::-1][1:]))
    a, b = edges[:-1], edges[1:]
    x = (a + b) / 2
    X, A, B = x[:, None], a[None, :], b[None, :]
    eps = p.epsilon
    cauchy = np.log(np.abs((B - X) / (A - X)))  # PV int_a^b dt / (t - x)
    r1 = np.log(eps + np.sqrt(eps**2 + (X - A) ** 2)) - np.log(eps + np.sqrt(eps**2 + (X - B) ** 2))
    top = np.minimum(B, X)
    heav = np.where(A < X, ((X - A) ** 2 - (X - top) ** 2) / 2, 0.0)
    r2 = heav + (X + 1) / 2 * (B**2 - A**2) / 2
    widths = b - a

    def total_force(V: float) -> float:
        M = p.alpha**2 * np.eye(n) - p.gamma * V * (cauchy + r1) - r2
        f = np.linalg.solve(M, -p.delta_v * x / 2 + V - p.vm)
        return float(widths @ f)

    return optimize.brentq(total_force, p.vm - 0.2, p.vm + 0.2, xtol=1e-14)


@pytest.mark.parametrize(
    "params",
    [
        PAPER,
        PAPER.replace(gamma=0.2, alpha=0.3, epsilon=0.5),
    ],
)
def test_spectral_velocity_agrees_with_brute_force_discretisation(params):
    v_spec = cr.solve_traveling_wave(params, profiles=False, n_modes=120).V
    v1 = brute_force_velocity(params, 200)
    v2 = brute_force_velocity(params, 400)
    v_rich = 2 * v2 - v1  # the brute force converges at first order (measured)
    # extrapolation moves the brute force toward the spectral value by > 10x ...
    assert abs(v_spec - v_rich) < abs(v_spec - v2) / 10
    # ... and agrees with it on V - Vm to 1 % (second-order remainder)
    assert abs(v_spec - v_rich) < 0.01 * abs(v_spec - params.vm)


def integral_equation_residual(w: cr.TravelingWave, x: float) -> tuple[float, float]:
    """Residual of the paper's integral equation at x by adaptive quadrature.

    Independent of the collocation: the Cauchy PV by subtraction of f(x), R1
    and the kinked R2 by quad with a break point at x. Returns (residual,
    size of the terms).
    """
    p = w.params
    f = lambda t: float(w.traction(np.array([t]))[0])
    fx = f(x)
    q = lambda g: integrate.quad(g, -1, 1, points=[x], limit=200, epsabs=1e-11, epsrel=1e-11)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        pv = q(lambda t: (f(t) - fx) / (t - x)) + fx * math.log((1 - x) / (1 + x))
        r1 = q(lambda t: r1_kernel(np.array(x - t), p.epsilon) * f(t))
        r2 = q(lambda t: ((x - t) if t < x else 0.0) * f(t) + (x + 1) / 2 * t * f(t))
    if math.isinf(p.gamma):
        lhs = -w.V * (pv + r1)
    else:
        lhs = p.alpha**2 * fx - p.gamma * w.V * (pv + r1) - r2
    rhs = -p.delta_v * x / 2 + w.V - p.vm
    return lhs - rhs, abs(rhs) + p.alpha**2 * abs(fx)


@pytest.mark.parametrize("case", ["motile branch Vm=0", "gamma=inf"])
def test_solution_satisfies_the_integral_equation_off_the_collocation_points(case):
    # the strongly singular regime (gamma V >> alpha^2), where the
    # piecewise-constant brute force fails (it finds no root at gamma = 10, nor the closed form
    # V = Vm + dV/4 at gamma = inf, eps = 1e3)
    if case == "gamma=inf":
        w = cr.solve_gamma_infinity(0.2, profiles=False)
    else:
        w = cr.solve_traveling_wave(PAPER.replace(gamma=10.0, vm=0.0), v_guess=0.18, profiles=False)
        assert w.V > 0.1  # a genuinely motile wave
    for x in (-0.77, 0.9):
        res, size = integral_equation_residual(w, x)
        # quad's tolerance and the spectral error of f at the automatic resolution
        assert abs(res) < 1e-7 * max(size, 1.0)


# ---------------------------------------------------------------------------
# special cases of the paper
# ---------------------------------------------------------------------------


def test_static_case_vm_zero_gives_v_zero_and_f0():
    p = PAPER.replace(vm=0.0)
    w = cr.solve_traveling_wave(p)
    assert w.V == 0.0
    f0 = cr.static_traction(w.x, p.alpha, p.delta_v)
    # spectral representation of sinh(x/alpha) with the auto resolution
    np.testing.assert_allclose(w.f, f0, rtol=0, atol=1e-9 * np.max(np.abs(f0)))
    # the paper's v = v_x - v0 vanishes: v_x is the lift v0 = alpha^2 f0
    np.testing.assert_allclose(w.v, p.alpha**2 * f0, atol=1e-10)


def test_static_displacement_is_gamma_u0_and_odd():
    p = PAPER.replace(vm=0.0)
    w = cr.solve_traveling_wave(p)
    # even traction symmetry: f0 odd -> u odd
    np.testing.assert_allclose(w.u, -w.u[::-1], atol=1e-12)
    x = np.array([-0.5, 0.8])
    f0 = lambda t: cr.static_traction(t, p.alpha, p.delta_v)
    u0 = [
        integrate.quad(
            lambda t: cr.phi((xx - t) / p.epsilon) * f0(t), -1, 1, points=[xx], limit=400, epsabs=1e-13, epsrel=1e-12
        )[0]
        for xx in x
    ]
    np.testing.assert_allclose(w.displacement(x), p.gamma * np.array(u0), rtol=1e-8)


def test_pure_treadmilling_gives_v_equal_vm_and_no_traction():
    p = PAPER.replace(delta_v=0.0)
    w = cr.solve_traveling_wave(p)
    assert w.V == pytest.approx(p.vm, abs=1e-14)
    assert np.max(np.abs(w.f)) < 1e-12
    assert np.max(np.abs(w.u)) < 1e-12 and w.I < 1e-12


def test_rigid_substrate_gives_v_equal_vm_and_f0():
    p = PAPER.replace(gamma=0.0)
    w = cr.solve_traveling_wave(p)
    assert w.V == pytest.approx(p.vm, abs=1e-13)
    f0 = cr.static_traction(w.x, p.alpha, p.delta_v)
    np.testing.assert_allclose(w.f, f0, atol=1e-9 * np.max(np.abs(f0)))


@pytest.mark.parametrize("alpha", [0.1, 0.5, 2.0])
def test_small_gamma_slope_matches_the_paper_formula(alpha):
    p = PAPER.replace(alpha=alpha)
    v1 = cr.small_gamma_slope(p.epsilon, alpha, p.delta_v)
    err = []
    for g in (1e-4, 1e-6):
        V = cr.solve_traveling_wave(p.replace(gamma=g), profiles=False, n_modes=120).V
        err.append(abs((V - p.vm) / (g * p.vm) - v1))
    # V = Vm + gamma V1 + O(gamma log gamma) (the edge exponent grows like gamma);
    # at gamma = 1e-6 round-off on V - Vm (~1e-12 / 5e-7) dominates: 3e-5 relative
    assert err[1] < 3e-5 * abs(v1)
    assert err[1] < err[0]


def test_small_gamma_slope_formula_is_the_quad_of_the_paper_integral():
    eps, a = 0.2, 0.7
    integrand = lambda x: np.arcsinh(eps / x) * (a * np.sinh(x / a) + (x - 2) * np.cosh(x / a))
    ref = -1 / (4 * a**4 * np.sinh(1 / a) ** 2) * integrate.quad(integrand, 0, 2, epsrel=1e-13, limit=200)[0]
    assert cr.small_gamma_slope(eps, a) == pytest.approx(ref, rel=1e-9)  # quad tolerance


def test_small_gamma_slope_asymptotes():
    eps = 0.2
    small_a, large_a = 1e-3, 1e3
    lo = cr.small_gamma_slope_asymptotes(eps, small_a)[0]
    hi = cr.small_gamma_slope_asymptotes(eps, large_a)[1]
    # next terms are O(alpha) and O(1/alpha^2) relative
    assert cr.small_gamma_slope(eps, small_a) == pytest.approx(lo, rel=5e-3)
    assert cr.small_gamma_slope(eps, large_a) == pytest.approx(hi, rel=1e-4)


def test_gamma_infinity_tends_to_vm_plus_dv_over_4_for_large_eps():
    for eps in (1e2, 1e3):
        w = cr.solve_gamma_infinity(eps, delta_v=1.0, vm=1.5, profiles=False)
        # R1 = O(1/eps^2) is what separates the limit from V = Vm + dV/4
        assert abs(w.V - 1.75) < 1.0 / eps**2


def test_gamma_infinity_traction_is_the_closed_form_jacobi_solution():
    # -V PV int f~/(x'-x) = -dV x/2 + V - Vm solved by
    # f~ = (1/(pi V)) [(V - Vm - dV/4) P0 - (dV/2) P1^(1/2,-1/2)] sqrt((1-x)/(1+x));
    # the paper writes the coefficients without the 1/(pi V) factor.
    w = cr.solve_gamma_infinity(1e4, delta_v=1.0, vm=1.5, profiles=False)
    x = w.x
    ref = -(1.0 / 2) / (math.pi * w.V) * (x + 0.5) * np.sqrt((1 - x) / (1 + x))
    np.testing.assert_allclose(w.f, ref, rtol=1e-6, atol=1e-8)


def test_large_gamma_approaches_the_gamma_infinity_limit():
    v_inf = cr.solve_gamma_infinity(PAPER.epsilon, PAPER.delta_v, PAPER.vm, profiles=False).V
    v_big = cr.solve_traveling_wave(PAPER.replace(gamma=1e4), profiles=False).V
    # corrections are O(alpha^2/gamma) and O(1/gamma)
    assert abs(v_big - v_inf) < 1e-3
    assert abs(v_big - v_inf) < abs(cr.solve_traveling_wave(PAPER.replace(gamma=1e2), profiles=False).V - v_inf)


def test_mirror_image_moves_backward_with_the_front_singularity():
    # x -> -x maps (Vm, dV) to (-Vm, dV): V -> -V, f(x) -> -f(-x), u(x) -> -u(-x);
    # exercises theta < 0 (singular front)
    # the same mode count on both sides (the symmetry is exact at any N; the automatic N may differ
    # between the two when the error estimate is near tol, and f converges only algebraically)
    w1 = cr.solve_traveling_wave(PAPER, n_modes=40)
    w2 = cr.solve_traveling_wave(PAPER.replace(vm=-PAPER.vm), n_modes=40)
    assert w2.V == pytest.approx(-w1.V, abs=1e-12) and w2.theta == pytest.approx(-w1.theta, abs=1e-12)
    x = np.array([-0.5, 0.2, 0.9, 1.7])
    np.testing.assert_allclose(w2.traction(-x), -w1.traction(x), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(w2.displacement(-x), -w1.displacement(x), rtol=1e-9, atol=1e-12)
    assert w2.I == pytest.approx(w1.I, rel=1e-10) and w2.W == pytest.approx(w1.W, rel=1e-9)


def test_trailing_edge_exponent():
    assert cr.trailing_edge_exponent(0.0, 1.0, 0.1) == 0.0
    assert cr.trailing_edge_exponent(1e6, 1.0, 0.1) == pytest.approx(0.5, abs=1e-6)
    th = cr.trailing_edge_exponent(0.02, 1.5, 0.1)
    assert math.tan(math.pi * th) == pytest.approx(math.pi * 0.02 * 1.5 / 0.01, rel=1e-13)
    assert cr.trailing_edge_exponent(0.02, -1.5, 0.1) == -th


def test_traction_has_the_matched_edge_singularity():
    w = cr.solve_traveling_wave(PAPER, profiles=False)
    x = -1 + np.array([1e-6, 1e-8])
    f = w.traction(x)
    slope = np.log(f[1] / f[0]) / np.log(1e-8 / 1e-6)
    assert slope == pytest.approx(-w.theta, abs=1e-3)  # (1+x)^-theta up to O(1+x) corrections


# ---------------------------------------------------------------------------
# the Jacobi identities the method rests on
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("theta", [0.1, 0.4663, -0.3])
def test_cauchy_transform_of_weighted_jacobi_polynomials(theta):
    # (1/pi) PV int w P_n^(t,-t)(s)/(s-x) ds = cot(pi t) w P_n(x) - P_n^(-t,t)(x)/sin(pi t)
    x = 0.37
    w = lambda s: (1 - s) ** theta * (1 + s) ** (-theta)
    for n in (0, 1, 4):
        g = lambda s: special.eval_jacobi(n, theta, -theta, s)
        # PV by subtraction of the singular value
        val = integrate.quad(
            lambda s: (w(s) * g(s) - w(x) * g(x)) / (s - x), -1, 1, points=[x], limit=400, epsabs=1e-12, epsrel=1e-12
        )[0]
        val += w(x) * g(x) * math.log((1 - x) / (1 + x))
        ref = (math.cos(math.pi * theta) * w(x) * g(x) - special.eval_jacobi(n, -theta, theta, x)) / math.sin(
            math.pi * theta
        )
        assert val / math.pi == pytest.approx(ref, rel=1e-8, abs=1e-10)


@pytest.mark.parametrize("theta", [0.0, 0.3, -0.45])
def test_exact_double_antiderivatives_of_the_kinked_r2_part(theta):
    x = np.array([-0.9, 0.1, 0.95])
    D = profiles._antiderivatives2(5, theta, x)
    for n in range(5):
        for i, xx in enumerate(x):
            # QAWS: the (1 + t)^-theta end-point weight is integrated exactly
            ref = integrate.quad(
                lambda t: (xx - t) * (1 - t) ** theta * special.eval_jacobi(n, theta, -theta, t),
                -1,
                xx,
                weight="alg",
                wvar=(-theta, 0.0),
                limit=200,
                epsabs=1e-14,
                epsrel=1e-12,
            )[0]
            assert D[n, i] == pytest.approx(ref, rel=1e-10, abs=1e-13)


# ---------------------------------------------------------------------------
# accuracy and convergence
# ---------------------------------------------------------------------------


def galerkin_departure(p, n):
    """V - Vm of the Galerkin solution at exactly n modes."""
    return solver._solve_at(p, n, 0.0, None, 1e-13)[0]


def test_galerkin_converges_much_faster_than_collocation():
    ref = galerkin_departure(PAPER, 96)
    ns = (16, 32, 48)
    pg = [abs(galerkin_departure(PAPER, n) - ref) / ref for n in ns]
    col = [abs(collocation.solve_traveling_wave(PAPER, profiles=False, n_modes=n).V - PAPER.vm - ref) / ref for n in ns]
    # measured: PG 3.5e-8, 8.8e-11, 2.5e-12 (adjoint consistency: the functional
    # converges about twice as fast in digits as f); collocation 3.5e-4, 5.2e-6, 4.6e-7
    assert pg[0] > pg[1] > pg[2] and pg[1] < 2e-10 and pg[2] < 1e-11
    assert all(c > 1e3 * g for c, g in zip(col, pg))


def test_paper_fixed_square_root_weight_is_still_available_and_slower():
    sq = cr.solve_traveling_wave(PAPER, profiles=False, n_modes=40, weight="sqrt").V - PAPER.vm
    ref = cr.crawling_speed(PAPER).departure
    # the sqrt weight converges like N^-3.5 (2.5e-5 relative at 40 modes, docs/crawling.md)
    assert 1e-6 < abs(sq - ref) / ref < 1e-4


def test_without_the_r2_resonance_convergence_is_exponential():
    # gamma = inf drops R2, the source of the (1+x)^(2-theta) log(1+x) edge
    # terms: the matched weight then converges exponentially (measured:
    # 4e-6, 3e-9, 2e-12 at 8, 16, 24 modes)
    ref = cr.solve_gamma_infinity(0.2, profiles=False, n_modes=120).V
    err = [abs(cr.solve_gamma_infinity(0.2, profiles=False, n_modes=n).V - ref) for n in (8, 16, 24)]
    assert err[1] < err[0] / 300 and err[2] < 1e-10


def test_displacement_satisfies_the_traveling_wave_relation_on_the_cell():
    # alpha^2 f = v_x + V u' inside the cell; u from the independent quadrature
    p = PAPER
    w = cr.solve_traveling_wave(p, n_modes=120)
    x = np.linspace(-0.9, 0.9, 7)
    h = 1e-4
    du = (
        -w.displacement(x + 2 * h) + 8 * w.displacement(x + h) - 8 * w.displacement(x - h) + w.displacement(x - 2 * h)
    ) / (12 * h)
    vx = profiles._actin_flow(p, w.V, w.theta, w.coefficients, x)
    # 4th-order difference error ~ h^4 u^(5) and spectral error
    np.testing.assert_allclose(w.V * du, p.alpha**2 * w.traction(x) - vx, atol=1e-8)


def test_displacement_off_the_cell_is_continuous_and_decays():
    w = cr.solve_traveling_wave(PAPER)
    for edge in (-1.0, 1.0):
        jumps = []
        for d in (1e-6, 1e-12):
            inner, outer = w.displacement(np.array([edge * (1 - d), edge * (1 + d)]))
            jumps.append(abs(inner - outer))
        # u is Holder continuous with exponent 1 -+ theta at the edges: the
        # difference across the edge shrinks like d^(1/2) or faster
        assert jumps[1] < jumps[0] * 1e-2 and jumps[1] < 1e-6
    far = w.displacement(np.array([50.0, 100.0]))
    # int f = 0: u ~ 1/x^2 far away
    assert abs(far[1]) < abs(far[0]) / 3 and abs(far[0]) < 1e-4


@pytest.mark.parametrize("eps", [3e-2, 1e3])
def test_profiles_are_finite_at_extreme_aspect_ratios(eps):
    w = cr.solve_traveling_wave(PAPER.replace(epsilon=eps, gamma=1.0))
    assert np.all(np.isfinite(w.u)) and np.all(np.isfinite(w.u_out)) and np.isfinite(w.W)
    assert np.max(np.abs(w.u_out)) < np.max(np.abs(w.u)) * 1.01  # largest on or at the cell


def test_traction_magnitude_and_work_match_quadrature():
    w = cr.solve_traveling_wave(PAPER)
    fx = lambda t: float(w.traction(np.array([t]))[0])
    I_ref = integrate.quad(lambda t: abs(fx(t)), -1, 1, limit=400, epsabs=1e-11)[0]
    assert w.I == pytest.approx(I_ref, rel=1e-7)
    # the wave's W is computed by parts (-int F u', V u' = alpha^2 f - v_x)
    direct = profiles._work(w.traction, w.theta, PAPER.epsilon, PAPER.gamma)  # double quadrature of f Phi f
    assert w.W == pytest.approx(direct, rel=1e-8)


def test_velocity_curve_matches_independent_solves_and_is_cheap():
    g = np.logspace(-3, 1, 60)
    c = cr.velocity_curve(PAPER, "gamma", g, n_modes=40)
    for k in (0, 27, 59):
        v = cr.solve_traveling_wave(PAPER.replace(gamma=float(g[k])), profiles=False, n_modes=40).V
        assert c.V[k] == pytest.approx(v, abs=1e-11)  # same discretisation, same root (xtol 1e-12)
    # cost measure (the machine is shared; the benchmark measures time): continuation
    # needs a few Galerkin assemblies per point
    assert c.evaluations / len(g) < 8


def test_velocity_is_biphasic_in_gamma_at_the_paper_point():
    g = np.logspace(-3, np.log10(0.05), 40)
    V = cr.velocity_curve(PAPER, "gamma", g, n_modes=40).V
    inner = np.arange(1, len(g) - 1)
    maxima = inner[(V[inner] > V[inner - 1]) & (V[inner] > V[inner + 1])]
    minima = inner[(V[inner] < V[inner - 1]) & (V[inner] < V[inner + 1])]
    # the paper: a local maximum near gamma ~ 0.01-0.02, then a dip, then growth
    assert len(maxima) == 1 and 0.005 < g[maxima[0]] < 0.03
    assert len(minima) == 1 and g[minima[0]] > g[maxima[0]]
    assert V[minima[0]] < V[maxima[0]] - 1e-4 and V[-1] > V[maxima[0]]


def test_pole_of_the_constraint_is_not_taken_for_a_root():
    # at gamma=2, alpha=0.5 the collocation operator is singular near V = 0.58:
    # int f changes sign there through a pole; bisection on int f is fooled
    p = PAPER.replace(gamma=2.0, alpha=0.5, vm=0.5)
    prob = collocation._Problem(p, 40, None)
    pole = optimize.brentq(lambda V: np.linalg.slogdet(prob.system(V).A)[0], 0.5, 0.65)
    g = lambda V: prob.constraint(V)[0]
    assert g(pole - 1e-3) * g(pole + 1e-3) < 0
    w = cr.solve_traveling_wave(p, profiles=False, n_modes=40)
    assert abs(w.V - pole) > 0.05
    assert abs(w.coefficients[0]) < 1e-10 and np.max(np.abs(w.coefficients)) < 1e3


# ---------------------------------------------------------------------------
# exponential kernel (appendix A)
# ---------------------------------------------------------------------------


def test_exponential_kernel_amplitude_matches_the_elastic_integral():
    for eps in (0.05, 0.2, 3.0):
        ref = integrate.quad(lambda x: cr.phi(x / eps), -1, 1, points=[0], limit=200)[0]
        A = cr.exponential_kernel_amplitude(eps)
        assert 2 * eps * A * (1 - math.exp(-1 / eps)) == pytest.approx(ref, rel=1e-10)


def test_exponential_bvp_solves_the_integral_form_and_balances_forces():
    p = PAPER.replace(gamma=0.05)
    w = cr.solve_exponential_kernel(p)
    A = cr.exponential_kernel_amplitude(p.epsilon)
    for x in (-0.7, 0.3, 1.5):
        val = (
            p.gamma
            * integrate.quad(
                lambda t: A * math.exp(-abs(x - t) / p.epsilon) * w.traction(np.array(t)),
                -1,
                1,
                points=[x] if abs(x) < 1 else None,
                limit=400,
            )[0]
        )
        # exact solution of the ODE form; quad's tolerance
        assert w.displacement(np.array(x)) == pytest.approx(val, abs=1e-9)
    assert abs(integrate.quad(lambda t: w.traction(np.array(t)), -1, 1, limit=400)[0]) < 1e-8


def test_exponential_kernel_special_cases():
    assert cr.solve_exponential_kernel(PAPER.replace(gamma=0.0)).V == pytest.approx(PAPER.vm, abs=1e-10)
    assert cr.solve_exponential_kernel(PAPER.replace(delta_v=0.0)).V == pytest.approx(PAPER.vm, abs=1e-10)


def brute_force_exponential_velocity(p: CrawlingParameters, n: int) -> float:
    """Piecewise-constant traction for the exponential kernel (independent of the BVP)."""
    s = np.linspace(0, 1, n // 2 + 1)
    edges = np.concatenate((-1 + s**2, 1 - (s**2)[::-1][1:]))
    a, b = edges[:-1], edges[1:]
    x = (a + b) / 2
    X, A, B = x[:, None], a[None, :], b[None, :]
    e = p.epsilon
    # int_a^b d/dx exp(-|x - t|/e) dt, split at t = x
    K = (
        np.exp(-(X - np.minimum(A, X)) / e)
        - np.exp(-(X - np.minimum(B, X)) / e)
        + np.exp(-(np.maximum(A, X) - X) / e)
        - np.exp(-(np.maximum(B, X) - X) / e)
    )
    top = np.minimum(B, X)
    r2 = np.where(A < X, ((X - A) ** 2 - (X - top) ** 2) / 2, 0.0) + (X + 1) / 2 * (B**2 - A**2) / 2
    amp = cr.exponential_kernel_amplitude(e)

    def total_force(V: float) -> float:
        M = p.alpha**2 * np.eye(n) - r2 - p.gamma * V * amp * K
        return float((b - a) @ np.linalg.solve(M, -p.delta_v * x / 2 + V - p.vm))

    return optimize.brentq(total_force, p.vm - 0.2, p.vm + 0.2, xtol=1e-14)


def test_exponential_bvp_agrees_with_brute_force_and_dips_below_vm():
    # gamma = 0.02, alpha = 0.1: the paper says V(gamma) is monotone for this
    # kernel; both discretisations give V < Vm here, below V(gamma -> 0) = Vm+
    p = PAPER.replace(gamma=0.02)
    v_bvp = cr.solve_exponential_kernel(p).V
    v1, v2 = brute_force_exponential_velocity(p, 200), brute_force_exponential_velocity(p, 400)
    v_rich = 2 * v2 - v1
    assert abs(v_bvp - v_rich) < 0.01 * abs(v_bvp - p.vm)  # second-order remainder of the brute force
    assert v_bvp < p.vm - 5e-3


# ---------------------------------------------------------------------------
# dimensional front end
# ---------------------------------------------------------------------------


def test_table1_inputs_give_their_dimensionless_numbers():
    d = cr.DimensionalParameters()
    q = d.to_dimensionless()
    assert q.epsilon == pytest.approx(0.2)
    assert q.alpha == pytest.approx(math.sqrt(0.016))  # 0.126, the table rounds to 0.1
    assert q.gamma == pytest.approx(3 / (math.pi * 500))  # 0.0019, the table says 0.02
    assert q.delta_v == 0.0 and q.vm == pytest.approx(0.8)  # v+ = v- = 0.2 um/s
    assert d.velocity_scale_um_per_s == pytest.approx(0.25)
    assert d.time_scale_s == pytest.approx(100.0)


def test_invalid_parameters_are_rejected_with_their_name():
    with pytest.raises(ValueError, match="alpha"):
        CrawlingParameters(alpha=0.0)
    with pytest.raises(ValueError, match="gamma"):
        CrawlingParameters(gamma=-1.0)
    with pytest.raises(ValueError, match="young_modulus"):
        cr.DimensionalParameters(young_modulus_kpa=-2.0)


# ---------------------------------------------------------------------------
# extremes: a finite result or a clear error, never NaN or a hang
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change",
    [
        dict(gamma=1e-8),
        dict(gamma=1e4),
        dict(alpha=1e-3),
        dict(alpha=1e3),
        dict(epsilon=1e-3),
        dict(epsilon=1e3),
        dict(alpha=1e-3, gamma=1e4),
        dict(alpha=1e3, gamma=1e-8),
    ],
)
def test_extreme_parameters_give_a_finite_wave_or_a_clear_error(change):
    p = PAPER.replace(**change)
    try:
        w = cr.solve_traveling_wave(p, profiles=False)
    except (ValueError, cr.NoTravelingWave) as exc:
        assert str(exc)  # names what is wrong
    else:
        assert np.isfinite(w.V) and np.all(np.isfinite(w.f)) and np.isfinite(w.I)
        assert abs(w.V - p.vm) < 1.0
        # bounded work (no wall-clock check: the machine is shared; the benchmark times)
        assert w.n_modes <= cr.MAX_MODES + cr.MAX_MODES // 3 and np.isfinite(w.error)


# ---------------------------------------------------------------------------
# beyond the paper: spontaneous motility of a symmetric cell
# ---------------------------------------------------------------------------


def test_motile_branch_appears_on_soft_substrates_and_tends_to_the_gamma_inf_wave():
    p = PAPER.replace(vm=0.0)
    res = cr.find_motile_branches(p, [1.0, 5.0, 10.0, 100.0])
    assert res.roots[0].size == 0  # stiff: only the static wave
    # gamma = 5 (alpha = 0.1): three positive speeds (issue 13: 0.0034, 0.0136, 0.172)
    np.testing.assert_allclose(res.roots[1], [0.00336, 0.01362, 0.1722], rtol=3e-3)
    v100 = res.roots[3].max()
    v_inf = cr.solve_gamma_infinity(p.epsilon, p.delta_v, 0.0, profiles=False).V
    assert res.roots[2].max() < v100 < v_inf and v_inf - v100 < 0.01  # O(1/gamma) approach to the limit
    # the large branch is born at a saddle-node near gamma = 2.08, below the pitchfork 3.187;
    # the two slow branches meet at a second fold near gamma = 26.7
    folds = sorted(g for g, _ in res.folds)
    assert len(folds) == 2 and folds[0] == pytest.approx(2.079, abs=2e-3) and folds[1] == pytest.approx(26.66, rel=2e-3)
    assert len(res.bifurcations) == 1 and res.bifurcations[0] == pytest.approx(3.1872, abs=1e-3)
    # every root found satisfies the equation: the residual of the reduced function is zero there
    for g, roots in zip(res.gamma, res.roots):
        for v in roots:
            w = cr.crawling_speed(p.replace(gamma=float(g)), v_guess=float(v), tol=1e-8)
            assert w.V == pytest.approx(v, rel=1e-5)


def test_exponential_kernel_curve_completes_over_the_hard_box_and_matches_the_former_bvp():
    # solve_bvp ran out of mesh nodes at alpha = 0.03 for gamma >= 6.3; the
    # eigenmode solution has no mesh. Its V agrees with the former solve_bvp
    # values (tol 1e-8) where those converged.
    c = cr.exponential_velocity_curve(PAPER.replace(alpha=0.03), "gamma", np.logspace(-3, 2, 12))
    assert not c.failed.any() and np.all(np.isfinite(c.V))
    assert cr.solve_exponential_kernel(PAPER.replace(alpha=0.03, gamma=1.0)).V == pytest.approx(
        1.6877444085767, abs=1e-8
    )
    assert cr.solve_exponential_kernel(PAPER.replace(alpha=0.03, gamma=6.3)).V == pytest.approx(
        1.6972721239359, abs=1e-8
    )
    for a in (0.03, 0.3, 10.0):
        curve = cr.exponential_velocity_curve(PAPER.replace(alpha=a), "gamma", [1e-3, 1e-1, 1e2])
        assert not curve.failed.any()


def test_a_failed_point_is_marked_and_the_curve_goes_on(monkeypatch):
    from pipeline.crawling import exponential

    real = exponential._exp_solve

    def flaky(p, v0, tol):
        if abs(p.gamma - 0.1) < 1e-12:
            raise cr.NoTravelingWave("injected failure")
        return real(p, v0, tol)

    monkeypatch.setattr(exponential, "_exp_solve", flaky)
    c = cr.exponential_velocity_curve(PAPER, "gamma", [0.01, 0.1, 1.0])
    assert list(c.failed) == [False, True, False]
    assert np.isnan(c.V[1]) and np.isfinite(c.V[0]) and np.isfinite(c.V[2])


# ---------------------------------------------------------------------------
# reuse of the V-independent matrices: the theta interpolant
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("eps", [0.2, 5.0])
def test_interpolated_r1_r2_matrices_equal_the_direct_assembly_for_both_signs_of_theta(eps):
    disc = galerkin.Discretisation(eps, 0.1, 40)
    tables = galerkin._ThetaTables(disc)
    for th in (-0.49, -0.2, 1e-7, 0.03, 0.25, 0.4999):
        K1, K2s = tables(th, 40)
        K2 = K2s + galerkin._rank_one_x(40, th) / 2
        D1, D2 = disc._direct(th, True, True)
        # 16 Chebyshev nodes in theta^2 give ~2e-15 of the largest entry (docs/crawling.md); the direct
        # assembly itself obeys the reflection symmetry only to ~2e-14 at negative theta
        assert np.abs(K1 - D1).max() < 1e-13 * np.abs(D1).max()
        assert np.abs(K2 - D2).max() < 1e-13 * np.abs(D2).max()


def test_matrices_at_n_modes_are_the_leading_blocks_of_those_at_more_modes():
    small, large = galerkin.Discretisation(0.2, 0.1, 30), galerkin.Discretisation(0.2, 0.1, 44)
    for th in (0.05, 0.46):
        for a, b in zip(small._direct(th, True, True), large._direct(th, True, True)):
            # the same integrals by rules exact (R2) or converged to rounding (R1) at both sizes
            assert np.abs(a - b[:30, :30]).max() < 1e-14 * np.abs(a).max()


def test_interpolated_and_direct_matrices_give_the_same_speed():
    p = PAPER.replace(epsilon=0.37)  # an eps no other test uses: a fresh interpolant
    galerkin._shared_tables.cache_clear()
    direct = solver._solve_at(p, 40, 0.0, None, 1e-14)[0]
    assert galerkin._shared_tables(p.epsilon)["tables"] is None
    for k in range(galerkin.THETA_NODES):  # pay for the interpolant (distinct V: each one an assembly)
        galerkin.discretisation(p.epsilon, p.alpha, 40).system(p.vm + direct * (1 + 0.1 * k), p.gamma)
    interp = solver._solve_at(p, 40, 0.0, None, 1e-14)[0]
    assert galerkin._shared_tables(p.epsilon)["tables"] is not None
    # matrix entries agree to ~2e-15; V - Vm amplifies that by the conditioning (~1e3)
    assert interp == pytest.approx(direct, rel=1e-11)


@pytest.mark.parametrize("eps", [0.2, 1e3])
def test_tiny_gamma_departure_is_the_paper_linear_theory_to_1e_10(eps):
    # alpha = 1e3: gamma V / alpha^2 ~ 1e-14, so V - Vm = gamma Vm V1 up to a relative 1e-14;
    # V1 by the paper's integral formula (quad, rel. 1e-12): an independent reference. Direct
    # quadrature of the O(theta) matrix entries had left V - Vm off by 1e-8 here.
    p = CrawlingParameters(epsilon=eps, alpha=1e3, gamma=1e-8, delta_v=1.0, vm=1.5)
    linear = p.gamma * p.vm * cr.small_gamma_slope(eps, p.alpha, p.delta_v)
    assert cr.crawling_speed(p).departure == pytest.approx(linear, rel=1e-10)


def test_tiny_gamma_departure_at_moderate_alpha_is_the_linear_theory_to_a_few_1e_10():
    # alpha = 0.1: V - Vm = gamma Vm V1 (1 + c(gamma) gamma), c(gamma) = c0 + c1 gamma ~ 0.3. V1 by the
    # paper's integral formula (quad; 2e-14 from mpmath at this point): an independent reference. c at
    # gamma = 1e-8 by linear extrapolation of the solver's own c at 1e-7 and 2e-7 (V - Vm there is 10-20x
    # larger against the same rounding; the extrapolation's error, ~c1^2 gamma^2 / c0 ~ 1e-4 of c, is
    # ~1e-12 of V - Vm at 1e-8). Measured: 8.5e-11 (3.9e-11..8.5e-11 with 12-24 theta nodes of the
    # interpolant: the accuracy of its O(theta) entries, ~1e-15 / theta_0 of the largest, is the limit),
    # so the 1e-10 holds here only just; the bound is 3e-10. Direct quadrature had left 2e-7.
    p = PAPER.replace(gamma=1e-8)
    linear = p.vm * cr.small_gamma_slope(p.epsilon, p.alpha, p.delta_v)
    c = {g: (cr.crawling_speed(p.replace(gamma=g)).departure / (g * linear) - 1) / g for g in (1e-7, 2e-7)}
    c8 = c[1e-7] - 0.9 * (c[2e-7] - c[1e-7])
    assert 0.25 < c8 < 0.4  # the O(gamma) correction itself (c ~ 0.315): the extrapolation is sane
    dep = cr.crawling_speed(p).departure
    assert dep == pytest.approx(p.gamma * linear * (1 + c8 * p.gamma), rel=3e-10)


def _mp_low_block(th: float, dps: int = 25) -> list[list[float]]:
    """K2[m, n], m, n < 2, by mpmath: incomplete-beta moments of w inside tanh-sinh quadrature."""
    import mpmath as mp

    with mp.workdps(dps):
        t_ = mp.mpf(th)
        ws = lambda x: (1 - x) ** (-t_) * (1 + x) ** t_  # noqa: E731
        w = lambda x: (1 - x) ** t_ * (1 + x) ** (-t_)  # noqa: E731

        def mom(x, k):  # int_-1^x w(t) t^k dt (t = 2s - 1)
            z = (1 + x) / 2
            m0 = 2 * mp.betainc(1 - t_, 1 + t_, 0, z)
            m1 = 4 * mp.betainc(2 - t_, 1 + t_, 0, z) - m0
            return (m0, m1, 8 * mp.betainc(3 - t_, 1 + t_, 0, z) - 2 * m1 - m0)[k]

        def inner(x, n):  # int_-1^x (x - t) w(t) P_n(t) dt, P_0 = 1, P_1 = t + theta
            if n == 0:
                return x * mom(x, 0) - mom(x, 1)
            return x * (mom(x, 1) + t_ * mom(x, 0)) - (mom(x, 2) + t_ * mom(x, 1))

        out = []
        for m, pm in enumerate((lambda x: 1, lambda x: x - t_)):
            row = []
            for n, pn in enumerate((lambda s: 1, lambda s: s + t_)):
                tw = mp.quad(lambda s: s * w(s) * pn(s), [-1, 1])
                row.append(float(mp.quad(lambda x: ws(x) * pm(x) * (inner(x, n) + (x + 1) / 2 * tw), [-1, 0, 1])))
            out.append(row)
    return out


def test_low_block_of_the_r2_matrix_matches_mpmath_near_the_strongest_singularity():
    th = 0.49
    K = galerkin.Discretisation(0.2, 0.1, 4)._r2_matrix(th)[:2, :2]
    ref = np.array(_mp_low_block(th))
    # computed on the reflected side (singular end at x = -1): ~3e-14 of each entry (was 4e-13)
    np.testing.assert_allclose(K, ref, rtol=1e-13, atol=0)


def test_low_block_interpolant_matches_the_direct_quadrature_for_both_signs_of_theta():
    disc = galerkin.Discretisation(0.2, 0.1, 4)
    for th in np.concatenate((np.linspace(-0.5, 0.5, 21), [1e-9, -1e-9, 0.4999999])):
        t = -abs(th)
        direct = galerkin._low_block_direct(t, {})
        if th > 0:  # the reflection the solver applies
            X = galerkin._rank_one_x
            direct = np.array([[1.0, -1.0], [-1.0, 1.0]]) * (direct - X(2, t) / 2) + X(2, th) / 2
        # the interpolation error (24 Chebyshev nodes, Bernstein ratio 5.8) is ~1e-18: rounding only
        np.testing.assert_allclose(disc._r2_low(th), direct, rtol=0, atol=1e-14 * np.abs(direct).max())


def test_the_last_assemblies_stand_in_for_a_new_one_only_where_they_match_it_to_rounding():
    # a root search's thetas (paper's point): steps 4e-5, 1e-7, 5e-13, then the same theta again
    disc = galerkin.Discretisation(0.31, 0.1, 40)  # not the shared cache: its own history
    shared = galerkin._shared_tables(0.31)
    thetas = [0.46635216, 0.46639346, 0.46639335, 0.46639335 - 5.4e-13, 0.46639335 - 5.4e-13, 0.3]
    counts = []
    for th in thetas:
        before = shared["assemblies"]
        got = disc._recent_or_direct(th, True, True)
        counts.append(shared["assemblies"] - before)
        for a, b in zip(got, disc._direct(th, True, True)):
            # direct assemblies themselves differ by up to ~1e-15 of the largest entry with the
            # Newton start of their rule (the nodes' last bits); the theta interpolant: 2e-15
            assert np.abs(a - b).max() <= 4e-15 * np.abs(b).max()
    # three assemblies, then the quadratic through them (its last term ~1e-20), then the same
    # theta reused; a far theta (0.3) is assembled again
    assert counts == [1, 1, 1, 0, 0, 1]


def test_error_estimate_stays_below_tol_where_the_reference_says_the_solver_meets_it():
    # gamma 1e-3..1e1 at the paper's eps and alpha: the solver meets 1e-10 there (the Nystrom
    # reference at gamma 1e-2; the convergence table), so neither part of the estimate (two
    # resolutions, the matrices' accuracy) may flag it
    c = cr.velocity_curve(PAPER, "gamma", np.logspace(-3, 1, 12))
    assert np.all(c.error <= 1e-10 * np.abs(c.V - PAPER.vm))
