"""Specification of the contact model: kernels, closed forms, static and motile displacement."""

import dataclasses

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import quad

from pipeline.model import contact
from pipeline.model.contact import (
    MotileProblem,
    first_moment,
    flow_displacement,
    flow_integral,
    m0,
    m1,
    motile_displacement,
    phi,
    phi_0,
    phi_inf,
    segment_m0,
    static_displacement,
    static_displacement_at,
)
from pipeline.numerics import jacobi_table

E = 8e3  # Pa

EPS_RANGE = [1e-4, 1e-3, 1e-2, 0.2, 1.0, 10.0, 1e2, 1e4]
X_RANGE = [
    0.0,
    1e-12,
    1e-6,
    0.1,
    0.5,
    0.9,
    1 - 1e-9,
    1 - 1e-15,
    1.0,
    1 + 1e-15,
    1 + 1e-9,
    1.1,
    1.5,
    1.999,
    2.0,
    2.5,
    5.0,
    30.0,
    1e3,
    1e5,
    1e8,
    -0.3,
    -1.0,
    -3.0,
]


def _mp_closed_forms(x, eps):
    """The textbook closed forms, evaluated with 50 digits (cancellation is harmless there)."""
    with mp.workdps(50):
        x, eps = mp.mpf(x), mp.mpf(eps)

        def H(a):  # odd antiderivative of asinh(eps/|s|)
            return (a * mp.asinh(eps / abs(a)) if a != 0 else 0) + eps * mp.asinh(a / eps)

        def F(a):  # even antiderivative of s asinh(eps/|s|)
            return (a * a / 2 * mp.asinh(eps / abs(a)) if a != 0 else 0) + eps / 2 * (mp.sqrt(eps**2 + a * a) - eps)

        M0 = H(1 - x) + H(1 + x)
        M1 = F(abs(1 - x)) - F(abs(1 + x))
        return M0, M1, x * M0 + M1


def _rel(value, ref):
    ref = mp.mpf(ref)
    return float(abs(mp.mpf(float(value)) - ref) / abs(ref)) if ref != 0 else abs(float(value))


# --------------------------------------------------------------------------- kernels


def test_kernel_tends_to_plane_strain_near_zero_and_plane_stress_far_away():
    s_small = np.array([1e-8, 1e-5, 1e-3])
    # phi - phi_0 = 3/(2 pi E) [log((1+sqrt(1+s^2))/2)] ~ s^2/4 in units of 3/(2 pi E)
    rel0 = np.abs(phi(s_small, E) - phi_0(s_small, E)) / phi(s_small, E)
    assert np.all(rel0 < np.maximum(s_small**2, 1e-15))  # or rounding
    s_big = np.array([1e3, 1e5, 1e8])
    # arcsch(s) = 1/s - 1/(6 s^3) + ...: relative gap 1/(6 s^2)
    rel_inf = np.abs(phi(s_big, E) - phi_inf(s_big, E)) / phi(s_big, E)
    assert np.allclose(rel_inf, 1 / (6 * s_big**2), rtol=1e-3, atol=1e-15)  # atol: rounding
    assert np.isinf(phi(0.0, E)) and phi(1e300, E) > 0 and np.isfinite(phi(1e-320, E))


def test_kernel_is_the_track_width_average_of_the_boussinesq_cerruti_displacement():
    """phi(s/delta) = (1/delta) int int G_xx(s, y - y', z=0) dy dy' (paper eq. boussinesqtrack).

    G_xx = 3 (2 s^2 + t^2) / (4 pi E r^3) at the surface of the incompressible
    half-space; the double integral is done by nested adaptive quadrature.
    """
    delta, h = 1.0, 0.5

    for s in [0.02, 0.3, 1.0, 4.0, 50.0]:

        def gxx(yp, y):
            t2 = (y - yp) ** 2
            return 3 / (4 * np.pi * E) * (2 * s * s + t2) / (s * s + t2) ** 1.5

        def inner(y):
            # peak of width ~ s at y' = y
            return quad(gxx, -h, h, args=(y,), points=[y], epsabs=0, epsrel=1e-13, limit=200)[0]

        avg = quad(inner, -h, h, epsabs=0, epsrel=1e-12, limit=200)[0] / delta
        # the paper's kernel, no factor discrepancy: agreement to the quadrature tolerance
        assert avg / phi(s / delta, E) == pytest.approx(1.0, abs=1e-10), s
    # the centreline (y = 0, not width-averaged) displacement is a different kernel:
    # (3/(2 pi E)) [arcsinh(1/(2s)) + 1/sqrt(1+4s^2)], log(1/s) + 1 instead of log(2/s)
    s = 0.02
    centre = quad(lambda yp: 3 / (4 * np.pi * E) * (2 * s * s + yp**2) / (s * s + yp**2) ** 1.5, -h, h, points=[0])[0]
    assert centre / phi(s, E) == pytest.approx((np.log(1 / s) + 1) / np.log(2 / s), rel=1e-3)


# --------------------------------------------------------------------------- closed forms


def test_closed_forms_equal_adaptive_high_precision_quadrature():
    """The closed forms themselves (50 digits) against mpmath tanh-sinh quadrature."""
    with mp.workdps(40):
        for eps in [1e-4, 0.2, 1e4]:
            for x in [0.0, 0.3, 1 - 1e-9, 1.0, 1 + 1e-9, 3.0, 100.0]:
                xm, em = mp.mpf(x), mp.mpf(eps)
                pts = sorted({-1, 1, *[p for p in (x - eps, x, x + eps) if -1 < p < 1]})

                def g(t):
                    return mp.asinh(em / abs(t - xm)) if t != xm else 0

                M0q = mp.quad(g, pts)
                N1q = mp.quad(lambda t: t * g(t), pts)
                M0, _, N1 = _mp_closed_forms(x, eps)
                assert abs(M0q - M0) <= 1e-25 * abs(M0)
                assert abs(N1q - N1) <= 1e-25 * abs(M0)  # N1 = 0 at x = 0: absolute scale M0


@pytest.mark.parametrize("name", ["m0", "m1", "first_moment"])
def test_stable_closed_forms_are_accurate_to_1e_13_over_the_whole_range(name):
    """eps 1e-4..1e4, x at and near 0, +-1 and far away: no cancellation in float64."""
    f = getattr(contact, name)
    idx = {"m0": 0, "m1": 1, "first_moment": 2}[name]
    worst = 0.0
    for eps in EPS_RANGE:
        for x in X_RANGE:
            ref = _mp_closed_forms(x, eps)[idx]
            worst = max(worst, _rel(f(x, eps), ref))
    # a few ulp; the naive float64 formulas lose up to 8 digits here
    assert worst < 1e-13


def test_naive_float_formula_would_fail_far_from_the_cell():
    """Why first_moment is needed: x M0 + M1 cancels to nothing far away."""
    x, eps = 1e4, 0.2
    ref = _mp_closed_forms(x, eps)[2]
    naive = x * m0(x, eps) + m1(x, eps)
    assert _rel(naive, ref) > 1e-9  # > 1e4 x worse than first_moment
    assert _rel(first_moment(x, eps), ref) < 1e-14


def test_far_field_asymptotics():
    x, eps = 1e6, 0.2
    assert m0(x, eps) == pytest.approx(2 * eps / x, rel=1e-10)  # M0 ~ 2 eps / x
    assert first_moment(x, eps) == pytest.approx(2 * eps / (3 * x**2), rel=1e-10)  # dipole ~ 2 eps/(3 x^2)


def test_symmetries_and_continuity_at_the_tips():
    x = np.array([0.2, 0.7, 1.0, 3.0])
    for eps in [1e-3, 0.2, 50.0]:
        assert np.array_equal(m0(-x, eps), m0(x, eps))
        assert np.array_equal(first_moment(-x, eps), -first_moment(x, eps))
        assert np.array_equal(m1(-x, eps), -m1(x, eps))
        for f in (m0, m1, first_moment):
            # continuous across the tips (log-singular slope: |gap| ~ h log h)
            assert abs(f(1 + 1e-12, eps) - f(1 - 1e-12, eps)) < 1e-10


def test_paper_printed_m0_agrees_inside_and_is_undefined_outside():
    def printed(x, eps):
        with np.errstate(invalid="ignore", divide="ignore"):
            return (
                eps * np.arcsinh((1 - x) / eps)
                + eps * np.arcsinh((1 + x) / eps)
                + (1 - x) * np.log((eps + np.sqrt((1 - x) ** 2 + eps**2)) / (1 - x))
                + (1 + x) * np.log((eps + np.sqrt((1 + x) ** 2 + eps**2)) / (1 + x))
            )

    x = np.linspace(-0.99, 0.99, 41)
    assert np.allclose(printed(x, 0.2), m0(x, 0.2), rtol=1e-13, atol=0)  # same formula inside
    assert np.isnan(printed(1.5, 0.2)) and np.isfinite(m0(1.5, 0.2))  # log of a negative number


def test_no_nan_or_overflow_at_the_extremes():
    x = np.concatenate([np.linspace(-3, 3, 61), [1.0, -1.0, 1e-300, 1e12, -1e12, 1 + 2**-52, 1 - 2**-53]])
    for eps in np.logspace(-4, 4, 9):
        for f in (m0, m1, first_moment):
            val = f(x, eps)
            assert np.all(np.isfinite(val)), (f.__name__, eps)
        assert np.all(m0(x, eps) > 0)
        # N1 has the sign of x (a contracting linear flow pulls each half outwards)
        assert np.all(np.sign(first_moment(x, eps)) == np.sign(x))


def test_segment_integrals_add_up_to_m0():
    edges = -np.cos(np.pi * np.arange(65) / 64)
    for eps in [1e-4, 0.2, 1e4]:
        for x in [-1.0, -0.3, 0.0, edges[10], 1.0, 1.7, -40.0]:
            parts = segment_m0(edges[:-1], edges[1:], x, eps)
            assert np.all(parts >= 0)
            # sum of 64 positive parts: rounding only
            assert parts.sum() == pytest.approx(m0(x, eps), rel=1e-12)


# --------------------------------------------------------------------------- static displacement


def test_exact_static_displacement_is_x_m0_plus_m1_and_the_printed_form_overpredicts():
    L, delta, xi, v1 = 50e-6, 5e-6, 1e10, -0.05e-6  # eps = 0.2
    x = np.linspace(-1, 1, 2001)
    u = static_displacement(x, v1, xi, L, delta, E)
    u_m0 = static_displacement(x, v1, xi, L, delta, E, form="m0")
    k = 3 * L * xi * v1 / (4 * np.pi * E)
    assert np.allclose(u, k * (x * m0(x, 0.2) + m1(x, 0.2)), rtol=1e-12, atol=1e-12 * np.abs(u).max())
    inner = np.abs(x) < 0.95
    ratio = u_m0[inner & (x != 0)] / u[inner & (x != 0)]
    # Measured: the printed form over-predicts by 43 % (centre) to 60 % (|x| = 0.95), 46 % at
    # |x| = 0.5; the "about 45 %" is the mid-cell value.
    assert ratio.min() == pytest.approx(1.43, abs=0.01)
    assert ratio[np.argmin(np.abs(x[inner & (x != 0)] - 0.5))] == pytest.approx(1.456, abs=0.002)
    # least squares on uniformly spread beads: xi from the printed form = 0.652 xi (35 % low)
    xi_ratio = (u_m0 @ u) / (u_m0 @ u_m0)
    assert xi_ratio == pytest.approx(0.652, abs=0.002)


def test_pointwise_displacement_is_the_boussinesq_cerruti_strip_field():
    """u(x, y) against nested adaptive quadrature of G_xx over the loaded strip."""
    L, delta, xi, v1 = 50e-6, 5e-6, 1e10, -0.05e-6

    for x0, y0 in [(0.3, 0.0), (0.8, 2.0e-6), (-0.5, 4e-6), (1.3, -1e-6), (0.2, 20e-6)]:
        s0 = x0 * L / 2

        def inner(sp):  # int over y' of G_xx, times the traction at s'
            X = s0 - sp
            f = lambda yp: (2 * X * X + (y0 - yp) ** 2) / (X * X + (y0 - yp) ** 2) ** 1.5  # noqa: E731
            pts = [y0] if abs(y0) < delta / 2 else None
            return (
                quad(f, -delta / 2, delta / 2, points=pts, epsabs=0, epsrel=1e-12, limit=200)[0] * xi * v1 * 2 * sp / L
            )

        pts = [s0] if abs(s0) < L / 2 else None
        ref = 3 / (4 * np.pi * E) * quad(inner, -L / 2, L / 2, points=pts, epsabs=0, epsrel=1e-10, limit=400)[0]
        got = static_displacement_at(x0, y0, v1, xi, L, delta, E)
        assert got == pytest.approx(ref, rel=1e-7), (x0, y0)  # nested quad of a log-singular field


def test_pointwise_displacement_averages_to_the_width_averaged_model():
    L, delta, xi, v1 = 50e-6, 5e-6, 1e10, -0.05e-6
    for x0 in [0.3, 0.9, 1 - 1e-6, 1.2]:
        avg = (
            quad(
                lambda y: static_displacement_at(x0, y, v1, xi, L, delta, E),
                -delta / 2,
                delta / 2,
                epsabs=0,
                epsrel=1e-13,
                limit=400,
            )[0]
            / delta
        )
        assert avg == pytest.approx(static_displacement(x0, v1, xi, L, delta, E), rel=1e-12)
    # beads on the centreline move more than the width average (eps = 0.2)
    x = np.linspace(0.01, 0.9, 90)
    ratio = static_displacement_at(x, 0.0, v1, xi, L, delta, E) / static_displacement(x, v1, xi, L, delta, E)
    assert 1.05 < np.median(ratio) < 1.12


def test_static_displacement_sign_follows_the_flow():
    # contracting flow (v1 < 0, towards the centre): the gel is pulled towards the centre
    u = static_displacement(np.array([-0.5, 0.5]), -1e-7, 1e10, 50e-6, 5e-6, E)
    assert u[0] > 0 > u[1]


def test_flow_integral_handles_the_log_singularity():
    x = np.array([0.0, 0.3, -0.7, 1 - 1e-9, 1.0, 1 + 1e-9, 1.5, -3.0, 50.0])
    for eps in [1e-4, 0.2, 1e4]:
        got = flow_integral(x, lambda t: t, eps)
        ref = first_moment(x, eps)
        # graded Gauss-Legendre panels against the closed form
        # (x = 50 at eps = 1e4: the integrand changes sign, 3e-12 lost to cancellation)
        assert np.allclose(got, ref, rtol=1e-11, atol=0)
    # cubic flow against mpmath
    f = lambda t: 1 + 0.5 * t - 2 * t**3  # noqa: E731
    with mp.workdps(25):
        for x0 in [0.3, 0.999, 1.0001, 2.0]:
            xm = mp.mpf(x0)
            pts = sorted({-1, 1, *([x0] if -1 < x0 < 1 else [])})
            ref = mp.quad(lambda t: f(t) * mp.asinh(mp.mpf(0.2) / abs(t - xm)) if t != xm else 0, pts)
            assert _rel(flow_integral(np.array([x0]), f, 0.2)[0], ref) < 1e-10


def test_flow_displacement_equals_the_closed_form_for_a_linear_flow():
    x = np.linspace(-2, 2, 41)
    args = (1e10, 40e-6, 8e-6, E)
    u = flow_displacement(x, lambda t: -0.1e-6 * t, *args)
    assert np.allclose(u, static_displacement(x, -0.1e-6, *args), rtol=1e-11, atol=1e-20)


# --------------------------------------------------------------------------- motile

L_M, D_M, E_M = 40e-6, 8e-6, 5e3


def _flow(t):
    return -0.1e-6 - 0.05e-6 * t


def test_motile_displacement_at_zero_speed_is_the_static_one():
    x = np.linspace(-1.5, 1.5, 13)
    u = motile_displacement(x, _flow, 0.0, 2e10, L_M, D_M, E_M)
    assert np.allclose(u, flow_displacement(x, _flow, 2e10, L_M, D_M, E_M), rtol=1e-13, atol=0)


def test_motile_first_order_in_the_coupling_matches_adaptive_quadrature():
    """u = u0 + w K[u0'] + O(w^2), with K[u0'] from scipy quad (independent of the solver)."""
    eps, xi, V = 2 * D_M / L_M, 2e10, 1e-11  # w ~ 2e-5
    v1 = -0.05e-6
    flow = lambda t: v1 * t  # noqa: E731
    k = contact.prefactor(L_M, E_M) * xi
    xe_all = np.array([-0.6, 0.0, 0.4, 0.9, 1.3])
    prob = MotileProblem.build(xe_all, flow, V, L_M, D_M, E_M)
    w = prob.coupling(xi)
    du_dw = (prob.displacement(xi) - k * v1 * first_moment(xe_all, eps)) / w

    def dn1(t):  # N1'(t) = M0(t) - g(1-t) - g(1+t), by parts
        return m0(t, eps) - np.arcsinh(eps / (1 - t)) - np.arcsinh(eps / (1 + t))

    for xe, got in zip(xe_all, du_dw):
        pts = [xe] if -1 < xe < 1 else None
        ref, err = quad(
            lambda t: np.arcsinh(eps / abs(t - xe)) * dn1(t), -1, 1, points=pts, limit=400, epsabs=0, epsrel=1e-10
        )
        # O(w) = 2e-5 of the second-order term and the 1e-10 quadrature: 1e-4
        assert got / (k * v1) == pytest.approx(ref, rel=1e-4, abs=1e-4 * abs(dn1(0.5)))


def _galerkin_reference(x_eval, flow, V, xi, length, delta, young, n):
    """Independent solve: piecewise-constant traction on n Chebyshev-graded
    elements, Galerkin (every matrix entry exact, from the antiderivative of
    arcsch); converges like n^-2 and is coercive for every w (the derivative
    of the symmetric kernel is skew), but its constant grows with w."""
    eps = 2 * delta / length
    edges = -np.cos(np.pi * np.linspace(0, 1, n + 1))
    a, b = edges[:-1], edges[1:]
    w = 3 * xi * V / (2 * np.pi * young)
    d = edges[:, None] - edges[None, :]
    prim = np.sign(d) * contact._H(np.abs(d), eps)  # int_0^d arcsch(|s|/eps) ds
    cell = prim[1:, :] - prim[:-1, :]  # int over element i of arcsch(|x - e_l|/eps)
    lhs = np.diag(b - a) - w * (cell[:, :-1] - cell[:, 1:])
    g, gw = np.polynomial.legendre.leggauss(8)
    xq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g
    traction = np.linalg.solve(lhs, xi * (flow(xq) * gw).sum(axis=1) * 0.5 * (b - a))
    return contact.prefactor(length, young) * np.array([traction @ segment_m0(a, b, xe, eps) for xe in x_eval])


def _cubic_flow(t):
    return -0.1e-6 - 0.05e-6 * t + 0.08e-6 * t**3


def _xi_for(w, V):
    return abs(w) * 2 * np.pi * E_M / (3 * abs(V))


@pytest.mark.parametrize("w", [0.01, 1.0, -1.0])
def test_motile_displacement_matches_an_independent_galerkin_solve(w):
    V = 0.3e-6 * np.sign(w)
    x = np.linspace(-1.3, 1.3, 27)
    u = motile_displacement(x, _cubic_flow, V, _xi_for(w, V), L_M, D_M, E_M)
    ref = _galerkin_reference(x, _cubic_flow, V, _xi_for(w, V), L_M, D_M, E_M, 800)
    # the reference's own error at 800 elements: 9e-7 (w = 0.01), 3e-6 (w = 1) of the peak
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-5 * np.abs(ref).max())


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_motile_displacement_at_w_100_is_the_limit_of_the_galerkin_solves(sign):
    """At w = 100 the Galerkin constant is ~w: its error falls like n^-2 towards our solution."""
    V = 0.3e-6 * sign
    x = np.linspace(-1.3, 1.3, 27)
    u = motile_displacement(x, _cubic_flow, V, _xi_for(100, V), L_M, D_M, E_M)
    errs = [
        np.abs(_galerkin_reference(x, _cubic_flow, V, _xi_for(100, V), L_M, D_M, E_M, n) - u).max()
        for n in (400, 800, 1600)
    ]
    scale = np.abs(u).max()
    assert errs[0] > 2.5 * errs[1] > 6 * errs[2]  # measured ratios 7 and 4
    assert errs[2] < 0.01 * scale  # measured 4.4e-3


def _crawling_case(gamma, alpha=0.1, eps=0.4):
    """A traveling wave of the crawling solver and the same problem in contact's units:
    L = 2 (unit L/2), E_s = 3 / (2 pi gamma), xi = 1 / alpha^2 (then w = gamma V / alpha^2)."""
    crawling = pytest.importorskip("pipeline.model.crawling")
    wave = crawling.solve_traveling_wave(
        crawling.CrawlingParameters(epsilon=eps, alpha=alpha, gamma=gamma, delta_v=1.0, vm=1.0), n_profile=401
    )
    series = np.polynomial.chebyshev.chebfit(wave.x, wave.v, len(wave.x) - 1)
    flow = lambda t: np.polynomial.chebyshev.chebval(t, series)  # noqa: E731
    return wave, flow, (wave.V, 1 / alpha**2, 2.0, eps, 3 / (2 * np.pi * gamma))


@pytest.mark.parametrize("gamma, alpha, w_range", [(0.02, 0.3, (0.1, 0.3)), (0.85, 0.1, (90, 130))])
def test_motile_displacement_matches_the_crawling_solver(gamma, alpha, w_range):
    """The crawling solver (an independent code: coupled flow, eigen-speed) gives
    u for its own flow; w = 0.2 and w = 100."""
    wave, flow, args = _crawling_case(gamma, alpha)
    assert w_range[0] < gamma * wave.V / alpha**2 < w_range[1]
    x = np.array([-1.2, -1.0, -0.99, -0.9, -0.5, 0.0, 0.5, 0.9, 0.99, 1.0, 1.2])
    ref = wave.displacement(x)
    # measured gaps 1.3e-8 and 2e-7 of the peak (the crawling solver's error)
    np.testing.assert_allclose(motile_displacement(x, flow, *args), ref, rtol=0, atol=2e-6 * np.abs(ref).max())


@pytest.mark.parametrize("w", [0.0, 1.0, -1.0, 30.0])
def test_motile_displacement_on_a_thin_gel_is_the_layer_field_of_its_traction(w):
    """The layer hook (kernel arcsch - r: R1 - r' in the solve, - int r T in the
    potential): the solution's u must be the elastic field of its own traction
    computed independently, half-space quadrature (synth) minus the real-space
    Hankel correction of synth.LayerCorrection (not pipeline.model.layer)."""
    from scipy import special

    from pipeline import synth
    from pipeline.model import layer

    H, eps = 12e-6, 2 * D_M / L_M
    V = 0.3e-6 * (np.sign(w) if w else 1.0)
    xi = _xi_for(w, V) if w else 2e10
    x = np.array([-1.3, -1.0, -0.9, -0.5, 0.0, 0.3, 0.8, 0.99, 1.2])
    corr = layer.LayerKernel.build(eps, H / L_M, x_range=3.0)
    prob = MotileProblem.build(x, _cubic_flow, V if w else 0.0, L_M, D_M, E_M, kernel_correction=corr)
    sol = prob.solve(xi)
    u = prob.displacement(xi, sol)

    def traction(s):  # the tip singularity is integrable; the rule's tip node has weight 0
        return np.where(np.abs(s) < 1, sol.traction(np.clip(s, -1 + 1e-16, 1 - 1e-16)), 0.0)

    half = synth.contact_displacement_1d(x, traction, L_M, eps, E_M, rule=synth._TWO_SIDED_RULE)
    t, wq = special.roots_jacobi(80, sol.theta, -sol.theta)
    t_over_weight = sol.coefficients @ jacobi_table(len(sol.coefficients), sol.theta, -sol.theta, t)
    r = synth.LayerCorrection.build(H, E_M, 2 * L_M).width_averaged((x[:, None] - t) * L_M / 2, D_M)
    ref = half - 0.5 * L_M * 3 / (2 * np.pi * E_M) * (r @ (wq * t_over_weight))
    peak = np.abs(ref).max()
    # measured 1e-10 (w = 0), 3e-8 (w = 1), 1e-9 (w = -1), 7e-7 (w = 30) of the peak: the
    # generator's splines (~1e-7 of the correction) and its tip quadrature
    np.testing.assert_allclose(u, ref, rtol=0, atol=5e-6 * peak)
    # the 12 um gel under a 40 um cell matters: the half-space solve is 17-36 % off
    plain = MotileProblem.build(x, _cubic_flow, V if w else 0.0, L_M, D_M, E_M).displacement(xi)
    assert np.abs(plain - ref).max() > 0.1 * peak


@pytest.mark.parametrize("thickness_ratio", [0.05, 0.3, 5.0])
def test_the_motile_solve_interpolates_the_layer_correction_to_its_own_accuracy(thickness_ratio):
    """The Chebyshev series of r and r' (what the collocation grid evaluates) against
    the wavenumber sum, thin to thick gels, and the exact sum beyond its range."""
    from pipeline.model import layer

    exact = layer.LayerKernel.build(2 * D_M / L_M, thickness_ratio, x_range=3.0)
    interp = contact.InterpolatedCorrection.of(exact)
    X = np.random.default_rng(0).uniform(-3, 3, 2000)
    for mine, ref in (
        (interp.correction, exact.correction),
        (interp.correction_derivative, exact.correction_derivative),
    ):
        # the sum itself is good to ~1e-13 of its peak (measured 1e-14 to 8e-14 apart)
        np.testing.assert_allclose(mine(X), ref(X), rtol=0, atol=1e-12 * np.abs(ref(X)).max())
    far = np.array([-4.0, 3.5])
    assert np.array_equal(interp.correction(far), exact.correction(far))
    x = np.linspace(-1.5, 1.5, 21)
    u = MotileProblem.build(x, _cubic_flow, 0.3e-6, L_M, D_M, E_M, kernel_correction=exact).displacement(2e10)
    ref = MotileProblem.build(x, _cubic_flow, 0.3e-6, L_M, D_M, E_M)
    ref = dataclasses.replace(ref, kernel_correction=exact).displacement(2e10)  # the sum, not interpolated
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize("w", [0.0, 0.3, 3.0, 100.0, -100.0])
def test_motile_traction_converges_geometrically_without_oscillation(w):
    V = 0.3e-6 if w >= 0 else -0.3e-6
    xi = _xi_for(w, V) if w else 2e10
    prob = MotileProblem.build(np.linspace(-1, 1, 401), _cubic_flow, V if w else 0.0, L_M, D_M, E_M, n_modes=96)
    sol = prob.solve(xi)
    c = np.abs(sol.coefficients) / np.abs(sol.coefficients).max()
    assert c[40:].max() < 1e-10  # geometric decay: no resolution-scale component
    coarse = MotileProblem.build(prob.points, _cubic_flow, prob.cell_speed, L_M, D_M, E_M, n_modes=32)
    u, u32 = prob.displacement(xi), coarse.displacement(xi)
    assert np.abs(u - u32).max() < 1e-9 * np.abs(u).max()
    # no node-to-node oscillation: second differences are smooth away from the tips
    d2 = np.diff(u[20:-20], 2)
    assert np.all(np.diff(np.sign(d2))[np.abs(d2[1:]) > 1e-6 * np.abs(u).max()] == 0) or np.ptp(np.sign(d2)) == 0
    assert abs(sol.theta) < 0.5 and np.sign(sol.theta) == np.sign(w)


def test_motile_displacement_is_continuous_and_decays_outside_the_cell():
    # at the trailing tip u is only Hoelder continuous, u(-1 + d) - u(-1) ~ d^(1 - theta)
    # (theta = 0.34 here): 1e-12 from the tip that is ~1e-8 of the peak
    x = np.array([1 - 1e-12, 1 + 1e-12, -1 - 1e-12, -1 + 1e-12, 30.0, -30.0, 3000.0])
    u = motile_displacement(x, _flow, 0.3e-6, 2e10, L_M, D_M, E_M)
    peak = np.abs(motile_displacement(np.linspace(-1, 1, 41), _flow, 0.3e-6, 2e10, L_M, D_M, E_M)).max()
    assert abs(u[0] - u[1]) < 1e-6 * peak and abs(u[2] - u[3]) < 1e-6 * peak
    assert abs(u[4]) < 0.05 * peak and abs(u[6]) < 1e-3 * peak  # ~ net force / distance


def test_motile_displacement_on_many_points_is_interpolated_accurately():
    x = np.random.default_rng(0).uniform(-1, 1, 3000)
    many = motile_displacement(x, _cubic_flow, 0.3e-6, 2e10, L_M, D_M, E_M)
    few = motile_displacement(x[:300], _cubic_flow, 0.3e-6, 2e10, L_M, D_M, E_M)
    assert np.abs(many[:300] - few).max() < 5e-5 * np.abs(few).max()  # measured 1e-5..2e-5


@pytest.mark.parametrize("xi", [1e3, 1e8, 1e12, 1e15])
def test_motile_solve_stays_finite_for_extreme_friction(xi):
    # w from 6e-10 to 3e2 (xi L / E_s from 8e-6 to 8e6 s)
    x = np.linspace(-1.2, 1.2, 25)
    u = motile_displacement(x, _flow, 0.3e-6, xi, L_M, D_M, E_M)
    assert np.all(np.isfinite(u))
    # the gel can at most follow the actin (no slip): |u'| <= L |v| / (2 |V|) roughly
    assert np.abs(u).max() < 10 * L_M * 0.15e-6 / 0.3e-6


# --- beads below the surface (the bead layer) ---------------------------------------------------


def _mp_strip_primitive(X, eta, zeta):
    """The y'-antiderivative of the incompressible Cerruti G_xx at depth, in mpmath."""
    a2 = X * X + zeta * zeta
    return mp.asinh(eta / mp.sqrt(a2)) + X * X / a2 * eta / mp.sqrt(a2 + eta * eta)


def test_the_strip_primitive_at_depth_is_the_y_integral_of_the_cerruti_kernel():
    """The closed form the depth field rests on, against mpmath quadrature of G_xx = (2X^2+Y^2+z^2)/R^3."""
    mp.mp.dps = 30
    cases = [(0.01, -0.1, 0.1, 0.004), (0.3, -0.2, 0.05, 0.02), (1e-6, -0.1, 0.1, 1e-3), (0.5, 0.0, 0.1, 2.0)]
    for X, lo, hi, z in ([mp.mpf(v) for v in case] for case in cases):
        f = lambda y: (2 * X * X + y * y + z * z) / (X * X + y * y + z * z) ** mp.mpf(1.5)  # noqa: E731
        ref = mp.quad(f, [lo, 0, hi] if lo < 0 < hi else [lo, hi])
        got = _mp_strip_primitive(X, hi, z) - _mp_strip_primitive(X, lo, z)
        assert abs(got / ref - 1) < 1e-25  # both at 30 digits
    mp.mp.dps = 15


def _mp_depth_moment(x0, y0, z, L, delta):
    """int x' [F(x - x', tau+) - F(x - x', tau-)] dx' by mpmath, split at x and at distances zeta 4^k."""
    mp.mp.dps = 20
    x0, zeta = mp.mpf(x0), mp.mpf(2 * z / L)
    tp, tm = mp.mpf((2 * y0 + delta) / L), mp.mpf((2 * y0 - delta) / L)
    f = lambda xp: xp * (_mp_strip_primitive(x0 - xp, tp, zeta) - _mp_strip_primitive(x0 - xp, tm, zeta))  # noqa: E731
    pts = [-1, 1]
    if abs(x0) < 1:
        pts += [x0] + [x0 + s * zeta * 4**k for k in range(12) for s in (-1, 1) if abs(x0 + s * zeta * 4**k) < 1]
    out = float(mp.quad(f, sorted(set(pts))))
    mp.mp.dps = 15
    return out


@pytest.mark.parametrize(
    "x0, y0, z",
    [
        (0.3, 0.0, 0.15e-6),  # mid-cell, a typical surface-layer bead
        (0.97, -3.9e-6, 0.05e-6),  # near a tip and a track edge, shallow
        (0.6, 3.99e-6, 0.1e-6),  # 10 nm inside the track edge
        (1.2, 0.5e-6, 0.2e-6),  # beyond the tip
        (0.2, 1e-6, 20e-6),  # z = 2.5 delta: the smooth kernel's own integral
        (0.2, 0.0, 80e-6),  # z = 10 delta = 2 L: the field has nearly vanished
    ],
)
def test_displacement_at_depth_is_the_cerruti_field_of_the_strip_at_that_depth(x0, y0, z):
    L, delta = 40e-6, 8e-6
    ref = _mp_depth_moment(x0, y0, z, L, delta)
    got = contact.depth_moment(np.array([x0]), 2 * z / L, 2 * delta / L, ((2 * y0 + delta) / L, (2 * y0 - delta) / L))
    # the graded panels converge algebraically (~n^-6, the deficit's log singularity at x' = x):
    # measured <= 5e-9 at the default 16 nodes per panel
    assert got[0] == pytest.approx(ref, rel=2e-8, abs=1e-13)


def test_just_below_the_surface_the_displacement_falls_by_the_traction_over_the_shear_modulus():
    """u(z) = u(0) - T z / mu + O(z^2 log z) inside the loaded strip: the incompressible surface stays
    flat (du_z/dx = 0), so the shear stress T = mu du_x/dz there (mu = E/3)."""
    L, delta, xi, v1 = 40e-6, 8e-6, 1e10, -0.05e-6
    x = np.array([-0.9, -0.4, 0.3, 0.7])
    y = np.array([0.0, 3.0e-6, -2e-6, 1e-6])
    surface = static_displacement_at(x, y, v1, xi, L, delta, E)
    k = 3 * L * xi * v1 / (8 * np.pi * E)
    tau = ((2 * y + delta) / L, (2 * y - delta) / L)
    traction = xi * v1 * x
    for z in (1e-11, 1e-10):
        slope = (k * contact.depth_moment(x, 2 * z / L, 2 * delta / L, tau) - surface) / z
        # the O(z log z) remainder relative to the slope: ~(z / delta) log(delta / z) < 1e-4 here
        assert slope == pytest.approx(-3 * traction / E, rel=1e-3)
    assert contact.bead_layer_displacement(x, y, v1, xi, L, delta, E, 0.0) == pytest.approx(surface, rel=1e-15)
    # and the deeper the bead layer, the less its beads move (0 to 2 um under a 40 um cell)
    u = np.abs([contact.bead_layer_displacement(x, y, v1, xi, L, delta, E, h) for h in (0.0, 0.3e-6, 1e-6, 2e-6)])
    assert np.all(np.diff(u, axis=0) < 0)


def test_width_average_at_depth_is_the_average_of_the_pointwise_field():
    L, delta = 40e-6, 8e-6
    eps = 2 * delta / L
    for x0, z in [(0.3, 0.15e-6), (0.9, 0.3e-6), (0.5, 20e-6)]:
        zeta = 2 * z / L
        f = lambda y: contact.depth_moment(np.array([x0]), zeta, eps, ((2 * y + delta) / L, (2 * y - delta) / L))[0]  # noqa: E731
        avg = quad(f, -delta / 2, delta / 2, epsabs=0, epsrel=1e-11, limit=200)[0] / delta
        # the point-wise moment carries 3L/(8 pi E), the width-averaged one 3L/(4 pi E)
        assert avg / 2 == pytest.approx(contact.depth_moment(np.array([x0]), zeta, eps)[0], rel=1e-10)


def test_bead_layer_displacement_is_the_depth_average_over_the_layer():
    """The layer's Gauss rule in sqrt(z) against tanh-sinh quadrature of the depth field over 0..h."""
    L, delta, E_pa, v1, h = 40e-6, 8e-6, 8e3, -1e-8, 0.3e-6
    k = 3 * L * v1 / (8 * np.pi * E_pa)
    for x0, y0 in [(0.3, 0.0), (0.95, 3.5e-6), (-0.6, -2e-6)]:
        tau = ((2 * y0 + delta) / L, (2 * y0 - delta) / L)
        f = lambda z: contact.depth_moment(np.array([x0]), 2 * float(z) / L, 2 * delta / L, tau)[0]  # noqa: E731
        ref = k * float(mp.quad(f, [0, h / 100, h / 10, h])) / h
        got = contact.bead_layer_displacement(np.array([x0]), y0, v1, 1.0, L, delta, E_pa, h)[0]
        assert got == pytest.approx(ref, rel=1e-10)  # 8 nodes in sqrt(z): measured 1e-13
    # the width-averaged layer field is the average of the point-wise one
    x = np.array([0.3, 0.8])
    w = contact.bead_layer_displacement(x, None, v1, 1.0, L, delta, E_pa, h)
    avg = [
        quad(
            lambda y: contact.bead_layer_displacement(np.array([x0]), y, v1, 1.0, L, delta, E_pa, h)[0],
            -delta / 2,
            delta / 2,
            epsrel=1e-11,
        )[0]
        / delta
        for x0 in x
    ]
    assert w == pytest.approx(avg, rel=1e-9)
    with pytest.raises(ValueError, match="bead layer"):
        contact.bead_layer_displacement(x, None, v1, 1.0, L, delta, E_pa, -1e-7)
