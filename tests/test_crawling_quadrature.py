"""Quadrature rules of the crawling solver against mpmath (the shared Gauss-Jacobi rule and Jacobi
recurrence of pipeline.numerics, the end-weighted rule of pipeline.crawling.quadrature).

Gauss-Jacobi rules are checked up to the node counts the solver uses (the
tensor R1 rule switches to the composite rule above 360 nodes; the composite
outer rule reaches ~600 at eps = 1e-3).
"""

import math

import mpmath as mp
import numpy as np
import pytest

from pipeline import numerics
from pipeline.crawling import quadrature as q


def mp_gauss_jacobi_node(n: int, a: float, b: float, x0: float, dps: int = 40):
    """Node near x0 and its weight, by Newton on the recurrence in mpmath (reference)."""
    with mp.workdps(dps):
        a_, b_ = mp.mpf(a), mp.mpf(b)

        def p_and_dp(x):
            p0, p1 = mp.mpf(1), (a_ + 1) + (a_ + b_ + 2) * (x - 1) / 2
            for k in range(2, n + 1):
                c = 2 * k + a_ + b_
                p0, p1 = (
                    p1,
                    ((c - 1) * (c * (c - 2) * x + a_ * a_ - b_ * b_) * p1 - 2 * (k + a_ - 1) * (k + b_ - 1) * c * p0)
                    / (2 * k * (k + a_ + b_) * (c - 2)),
                )
            c = 2 * n + a_ + b_
            return p1, (n * (a_ - b_ - c * x) * p1 + 2 * (n + a_) * (n + b_) * p0) / (c * (1 - x) * (1 + x))

        x = mp.mpf(x0)
        for _ in range(6):
            p, dp = p_and_dp(x)
            x -= p / dp
        _, dp = p_and_dp(x)
        C = (
            2 ** (a_ + b_ + 1)
            * mp.gamma(n + a_ + 1)
            * mp.gamma(n + b_ + 1)
            / (mp.gamma(n + a_ + b_ + 1) * mp.factorial(n))
        )
        # weight of the rule at the double-precision node (isolates the rounding of the node)
        xd = mp.mpf(float(x))
        _, dpd = p_and_dp(xd)
        return x, C / ((1 - xd) * (1 + xd) * dpd**2)


@pytest.mark.parametrize("n, theta", [(20, 0.3), (125, 0.4663), (125, -0.49), (400, 0.4663), (640, 0.1)])
def test_gauss_jacobi_nodes_and_weights_match_mpmath(n, theta):
    x, w = numerics.gauss_jacobi(n, theta, -theta)
    for i in sorted({0, 1, n // 3, n // 2, n - 2, n - 1}):
        xr, wr = mp_gauss_jacobi_node(n, theta, -theta, x[i])
        assert abs(float(xr) - x[i]) <= 4e-16  # nodes to a few ulps
        # weights: 5e-14 relative inside; the extreme nodes lie within 1/n^2 of
        # the ends, where evaluating P' in double costs up to 1.3e-12 relative
        # (measured at n = 400); scipy's roots_jacobi: 3e-11 at 125, 2.4e-9 at 400
        bound = 5e-14 if 2 <= i < n - 2 else 2e-12
        assert abs(float(wr) / w[i] - 1) <= bound


@pytest.mark.parametrize("theta", [0.4663, -0.3, 0.499])
def test_gauss_jacobi_integrates_an_analytic_function_to_rounding(theta):
    x, w = numerics.gauss_jacobi(60, theta, -theta)
    with mp.workdps(30):
        ref = mp.quad(
            lambda t: mp.cos(3 * t) * mp.exp(t) * (1 - t) ** theta * (1 + t) ** (-theta), [-1, -0.9, 0, 0.9, 1]
        )
    assert abs(np.sum(w * np.cos(3 * x) * np.exp(x)) - float(ref)) < 1e-14 * abs(float(ref)) + 1e-15


def test_warm_started_gauss_jacobi_equals_the_cold_one():
    x, _ = numerics.gauss_jacobi(115, 0.45, -0.45)
    x2, w2 = numerics.gauss_jacobi(115, 0.452, -0.452, x0=x)
    x3, w3 = numerics.gauss_jacobi(115, 0.452, -0.452)
    assert np.max(np.abs(x2 - x3)) < 1e-15 and np.max(np.abs(w2 / w3 - 1)) < 1e-12


@pytest.mark.parametrize("theta", [0.499, 0.25, -0.45, 1e-6])
def test_end_weighted_rule_carries_strong_end_singularities(theta):
    x, w, onep, onem = q.end_weighted_rule(-theta, theta)
    # int (1-x)^-t (1+x)^t dx = 2 pi t / sin(pi t) (Beta function)
    exact = 2 * math.pi * theta / math.sin(math.pi * theta)
    assert abs(w.sum() - exact) < 3e-14 * exact
    np.testing.assert_allclose(onep - 1, x, atol=1e-16)
    with mp.workdps(30):
        ref = mp.quad(lambda t: mp.cos(t) * (1 - t) ** (-theta) * (1 + t) ** theta, [-1, -0.99, 0, 0.99, 1])
    assert abs(np.sum(w * np.cos(x)) - float(ref)) < 3e-14 * abs(float(ref))


def test_jacobi_table_matches_scipy():
    from scipy import special

    x = np.linspace(-1, 1, 11)
    P = numerics.jacobi_table(30, 0.3, -0.3, x)
    for k in (0, 1, 7, 29):
        np.testing.assert_allclose(P[k], special.eval_jacobi(k, 0.3, -0.3, x), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("n", [2, 10, 125, 640])
@pytest.mark.parametrize("theta", [-0.499, 0.0, 0.3, 0.499])
def test_asymptotic_start_of_gauss_jacobi_lies_well_inside_newtons_basin(n, theta):
    # Newton converges quadratically from within a fraction of the node spacing; the
    # Gatteschi-Pittaluga start is measured within 1.3e-3 of it (n = 2..640): bound 1e-2
    x, _ = numerics.gauss_jacobi(n, theta, -theta)
    start = numerics._gatteschi_pittaluga(n, theta, -theta)
    spacing = np.diff(np.concatenate(([-1.0], x, [1.0])))
    assert np.all(np.abs(start - x) <= 1e-2 * np.minimum(spacing[:-1], spacing[1:]))


def test_gauss_jacobi_outside_the_asymptotic_range_still_integrates_exactly():
    # |a|, |b| > 1/2: scipy's roots then Newton; degree 2n - 1 exactly, against the Beta-function moments
    n, a, b = 12, 1.5, 2.0
    x, w = numerics.gauss_jacobi(n, a, b)
    for k in (0, 5, 2 * n - 1):
        # int (1-x)^a (1+x)^b ((1+x)/2)^k dx = 2^(a+b+1) B(a+1, b+k+1)
        exact = 2 ** (a + b + 1) * float(mp.beta(a + 1, b + k + 1))
        assert np.sum(w * ((1 + x) / 2) ** k) == pytest.approx(exact, rel=1e-13)  # a few ulps x n


@pytest.mark.parametrize("a, b", [(0.4663, -0.4663), (-0.3, 0.3), (2.5, 1.5)])
def test_jacobi_moments_are_the_row_sums_of_the_table_and_match_mpmath(a, b):
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (3, 40))
    v = rng.normal(size=x.shape)
    n = 400  # the largest mode count (MAX_MODES), the composite R1 rule's included
    out = numerics.jacobi_moments(n, a, b, x, v)
    table = np.einsum("kij,ij->ik", numerics.jacobi_table(n, a, b, x.ravel()).reshape(n, *x.shape), v)
    # the two recurrences differ in where they divide (a few ulps per step, growing ~k at degree k)
    scale = np.max(np.abs(table), axis=1, keepdims=True)
    assert np.max(np.abs(out - table) / scale) < 1e-13
    with mp.workdps(30):
        for k in (0, 1, 37, n - 1):
            ref = sum(float(vj) * mp.jacobi(k, a, b, float(xj)) for xj, vj in zip(x[1], v[1]))
            assert abs(out[1, k] - float(ref)) < 1e-13 * scale[1, 0]
