"""Strip kernel of a gel layer of finite thickness bonded to glass (pipeline.model.layer)."""

import csv
import pathlib

import mpmath as mp
import numpy as np
import pytest

from pipeline.model import contact, layer

REFERENCE = pathlib.Path(__file__).parent / "data" / "layer_kernel_reference.csv"


def _bvp_deficits(q):
    """The layer's surface compliances by solving its boundary-value problem (mpmath), as deficits."""
    mp.mp.dps = 30
    z = -mp.mpf(q)
    ch, sh = mp.cosh(z), mp.sinh(z)
    rows = [[sh, ch + z * sh, ch, sh + z * ch], [ch, z * ch, sh, z * sh], [2, 0, 0, 2], [0, 0, 2, 0]]
    _, b, c, _ = mp.lu_solve(mp.matrix(rows), mp.matrix([0, 0, -1j, 0]))
    pq = mp.lu_solve(mp.matrix([[ch, sh], [0, 1]]), mp.matrix([0, 1]))
    return float(1 - 2 * mp.re(1j * (b + c))), float(1 - pq[0])


@pytest.mark.parametrize("q", [1e-6, 0.05, 0.7, 3.0, 15.0])
def test_closed_form_compliances_solve_the_bonded_layer_problem(q):
    d_par, d_perp = _bvp_deficits(q)
    # the deficits are O(1) at small q and ~e^{-2q} at large q: compare relative
    # to the compliance itself (1 - d), 1e-13 = double-precision rounding of the formulas
    assert abs(layer.deficit_parallel(q) - d_par) <= 1e-13 * max(1.0, abs(d_par))
    assert abs(layer.deficit_perpendicular(q) - d_perp) <= 1e-13 * max(1.0, abs(d_perp))


def test_compliances_have_the_half_space_and_thin_film_limits():
    mu = 1e3 / 3.0
    k = np.array([0.1, 1.0, 1e4])  # k H >= 100
    # thick gel: the half-space 1/(2 mu k), 1/(mu k) (deficits ~e^{-2kH} underflow to 0)
    assert np.allclose(layer.compliance_parallel(k, 1e3, 1e3), 1 / (2 * mu * k), rtol=1e-12, atol=0)
    assert np.allclose(layer.compliance_perpendicular(k, 1e3, 1e3), 1 / (mu * k), rtol=1e-12, atol=0)
    # thin film (k H = 1e-7): simple shear, H/mu for both orientations, to O((kH)^2)
    H = 1e-7
    assert layer.compliance_parallel(1.0, H, 1e3) == pytest.approx(H / mu, rel=1e-12)
    assert layer.compliance_perpendicular(1.0, H, 1e3) == pytest.approx(H / mu, rel=1e-12)
    # no overflow for very thick layers or short wavelengths
    assert np.all(np.isfinite(layer.deficit_parallel(np.array([1e3, 1e6]))))


def _reference_rows():
    with open(REFERENCE) as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def test_kernel_matches_the_independent_mpmath_solution_of_the_layer():
    """1e-6 relative over eps 0.05-2 and H/L 0.2-20 (issue 19); measured ~1e-12.

    The references (workflows/layer_reference.py) solve the layer's BVP at each
    wavenumber and average the real-space Hankel transform over the width; the
    reference's own error (two quadrature levels) is in the file.
    """
    rows = _reference_rows()
    assert {r["eps"] for r in rows} >= {0.05, 2.0} and {r["thickness_ratio"] for r in rows} >= {0.2, 20.0}
    kernels = {}
    worst = 0.0
    for r in rows:
        key = (r["eps"], r["thickness_ratio"])
        if key not in kernels:
            kernels[key] = layer.LayerKernel.build(*key, x_range=2.0)
        g = float(kernels[key].kernel(r["x"]))
        assert r["ref_error"] < 1e-9 * abs(r["kernel"])
        worst = max(worst, abs(g - r["kernel"]) / abs(r["kernel"]))
    assert worst < 1e-6


@pytest.mark.parametrize("eps", [0.05, 0.4, 2.0])
def test_thick_gel_is_the_half_space_up_to_a_uniform_offset(eps):
    """H/L = 1e3: g_H = arcsch - c delta/H (c = HALF_SPACE_OFFSET) to 1e-8 relative
    (measured 2e-10, the O((delta/H)^3) remainder); the offset moves no bead under
    a zero-net-force traction, so the static displacement is the half-space one to 1e-8."""
    ratio = 1e3
    k = layer.LayerKernel.build(eps, ratio, x_range=2.5)
    X = np.array([1e-3, 0.1, 0.5, 1.0, 2.0])
    g = k.kernel(X)
    expected = np.arcsinh(eps / X) - layer.HALF_SPACE_OFFSET * eps / (2 * ratio)
    assert np.max(np.abs(g - expected) / np.abs(g)) < 1e-8
    x = np.array([-0.9, 0.3, 0.7, 1.2])
    n1 = contact.first_moment(x, eps)
    assert np.max(np.abs(k.first_moment(x)) / np.abs(n1)) < 1e-8


def test_half_space_offset_constant():
    mp.mp.dps = 30

    def dpar(q):
        e = mp.exp(-2 * q)
        return 2 * e * (e + 1 - 2 * q + 2 * q * q) / (1 + e * e + 2 * e * (1 + 2 * q * q))

    c = (mp.quad(dpar, [0, 1, 4, 16, 64]) / 2 + mp.log(2)) / 2
    assert layer.HALF_SPACE_OFFSET == pytest.approx(float(c), rel=1e-13)


def test_thin_film_limit_is_local_shear():
    """H << L: u = 3 H T / E_s under the cell, i.e. N1_H(x) -> 4 pi (H/L) x, with an
    O(H/delta) error (lateral spreading over the track width; measured 1.1 H/delta
    at H/L = 0.02-0.04): halving H halves the gap, to the 20 % of the next order."""
    eps, x = 0.4, np.array([0.25, 0.5])
    gaps = []
    for ratio in (0.08, 0.04):
        k = layer.LayerKernel.build(eps, ratio, x_range=2.0)
        n1 = contact.first_moment(x, eps) - k.first_moment(x)
        gaps.append(np.abs(n1 / (4 * np.pi * ratio * x) - 1))
    assert np.all(gaps[1] < 0.12)
    assert np.allclose(gaps[0] / gaps[1], 2.0, rtol=0.2)


@pytest.fixture(scope="module")
def kern():
    return layer.LayerKernel.build(0.3, 0.5, x_range=3.0)


def test_moments_are_integrals_of_the_correction(kern):
    from numpy.polynomial.legendre import leggauss

    t, w = leggauss(200)
    x = np.array([-1.7, -0.4, 0.0, 0.9, 2.0])
    r = kern.correction(x[:, None] - t[None, :])
    # r is analytic in |Im X| < 4 H/L = 2: 200 Gauss nodes are exact to rounding
    assert np.allclose(kern.m0(x), r @ w, rtol=1e-12, atol=0)
    assert np.allclose(kern.first_moment(x), r @ (w * t), rtol=1e-11, atol=1e-14)
    assert np.allclose(kern.flow_integral(x, lambda s: s**3 - 0.2), r @ (w * (t**3 - 0.2)), rtol=1e-11, atol=1e-14)
    seg = kern.segment(np.array([-1.0, -0.3]), np.array([-0.3, 1.0]), x)
    assert np.allclose(seg.sum(axis=1), kern.m0(x), rtol=1e-12)


def test_point_wise_kernel_averages_to_the_width_average(kern):
    from numpy.polynomial.legendre import leggauss

    t, w = leggauss(24)
    offsets = 0.5 * t  # across the track, y/delta in [-1/2, 1/2]
    pw = layer.LayerKernel.build(0.3, 0.5, x_range=3.0, offsets=offsets)
    x = np.array([-0.5, 0.2, 1.4])
    avg = pw.first_moment(x) @ (0.5 * w)
    assert np.allclose(avg, kern.first_moment(x), rtol=1e-10)
    # even in y
    assert np.allclose(pw.first_moment(x)[:, :12], pw.first_moment(x)[:, ::-1][:, :12], rtol=1e-12)


def test_build_rejects_bad_geometry():
    with pytest.raises(ValueError, match="positive"):
        layer.LayerKernel.build(0.2, 0.0)
    with pytest.raises(ValueError, match="positive"):
        layer.LayerKernel.build(float("nan"), 1.0)
