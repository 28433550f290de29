"""The independent reference of the crawling solver (workflows/crawling_nystrom.py) checked piece by piece.

Its stored values (tests/data/crawling_reference.json) are only as good as
its operators; each is checked here against a closed form on a small mesh
(fast), using nothing from the package's Galerkin solver.
"""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import special

_PATH = Path(__file__).resolve().parents[1] / "workflows" / "crawling_nystrom.py"
_spec = importlib.util.spec_from_file_location("crawling_nystrom", _PATH)
cn = importlib.util.module_from_spec(_spec)
sys.modules["crawling_nystrom"] = cn  # dataclasses look the module up
_spec.loader.exec_module(cn)

# small mesh: ratio 0.35, 20 nodes per panel (panel interpolation error ~3.9^-20 = 1.5e-12), graded to 1e-12
MESH = cn.Mesh(sigma=0.35, p=20, h=1e-12)


@pytest.fixture(scope="module")
def ops():
    return cn.NystromOperators(1e3, MESH)  # eps = 1e3: R1 ~ 1e-3 x, the Cauchy part dominates


def _weight(ops, th):
    onep = np.where(ops.side == 0, ops.d, 2 - ops.d)
    onem = np.where(ops.side == 0, 2 - ops.d, ops.d)
    return onem**th * onep**-th


@pytest.mark.parametrize("a2", [0.3, 1e-6])
@pytest.mark.parametrize("n", [0, 1, 5])
def test_cauchy_product_integration_reproduces_tricomis_identity(ops, a2, n):
    # (alpha^2 - gV PV int ./(t - x)) [w P_n^(th,-th)] = rho P_n^(-th,th), tan(pi th) = pi gV / alpha^2
    gv = 1.0
    th = math.atan2(math.pi * gv, a2) / math.pi
    rho = math.hypot(a2, math.pi * gv)
    f = _weight(ops, th) * special.eval_jacobi(n, th, -th, ops.x)
    tails = ops.tail_columns(-th, th, cauchy_only=True)
    Hf = ops.cauchy @ f + tails @ f[[0, ops.x.size // 2]]
    exact = (a2 * f - rho * special.eval_jacobi(n, -th, th, ops.x)) / gv
    # weighted L1 error (what the integrals of the solution see); f ~ d^-0.5 has L1 norm ~3
    assert np.sum(ops.w * np.abs(Hf - exact)) < 1e-10


@pytest.mark.parametrize("a2", [0.3, 0.0])
def test_carleman_inverse_inverts_the_dominant_operator(ops, a2):
    gv = 1.0
    th = math.atan2(math.pi * gv, a2) / math.pi
    rho = math.hypot(a2, math.pi * gv)
    Linv = cn._dominant_inverse(ops, a2, gv, th)
    for n in (0, 3):
        r = rho * special.eval_jacobi(n, -th, th, ops.x)
        f = _weight(ops, th) * special.eval_jacobi(n, th, -th, ops.x)
        assert np.sum(ops.w * np.abs(Linv @ r - f)) < 1e-10  # as above: panel interpolation ~1e-12


@pytest.mark.parametrize("alpha", [1e-3, 0.1, 10.0])
def test_static_traction_solves_the_rigid_substrate_equation(ops, alpha):
    # alpha^2 f0 - R2 f0 = -dV x/2 with f0 = -dV sinh(x/alpha) / (2 alpha^2 sinh(1/alpha)), exactly
    f0 = cn.static_traction(alpha, 1.0, ops.side, ops.d)
    _, cR, _ = ops.tail_columns(0.0, 0.0)
    res = alpha**2 * f0 - (ops.r2 @ f0 + cR @ f0[[0, ops.x.size // 2]]) + ops.x / 2
    # relative to the terms' size (alpha^2 f0 ~ 1/2): rounding of R2's O(1/alpha) partial sums
    assert np.max(np.abs(res)) < 1e-11


def test_r1_part_matches_adaptive_quadrature_at_small_eps():
    ops = cn.NystromOperators(1e-3, MESH)
    th = 0.3
    f = _weight(ops, th) * (ops.x + 0.5)
    i = int(np.argmin(np.abs(ops.x - 0.3)))  # an interior node: the kernel's scale eps << panel width there
    x = ops.x[i]
    from scipy import integrate

    def integrand(t):
        return cn.r1(np.array(x - t), 1e-3) * (1 - t) ** th * (1 + t) ** -th * (t + 0.5)

    pts = [x - 1e-2, x - 1e-3, x, x + 1e-3, x + 1e-2]
    ref = sum(
        integrate.quad(integrand, a, b, epsabs=0, epsrel=1e-13, limit=200)[0] for a, b in zip([-1.0, *pts], [*pts, 1.0])
    )
    # r1 holds -int R1(x - t) f dt; below h = 1e-12 the tails c d^beta (mass ~h^0.7 = 4e-9) count
    tails = ops.tail_columns(-th, th, cauchy_only=True) - ops.tail_columns(-th, th)[0]
    got = -(ops.r1 @ f + tails @ f[[0, ops.x.size // 2]])[i]
    assert abs(got - ref) < 1e-11 * max(abs(ref), 1.0)  # quad's tolerance 1e-13, interpolation ~1e-12
