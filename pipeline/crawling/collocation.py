"""Legacy collocation solver (Chebyshev collocation in the matched Jacobi basis): the BASELINE.

Not used by the default solver. It stays in the package because the public
option ``weight="sqrt"`` of :func:`.solver.solve_traveling_wave` and
:func:`.solver.velocity_curve` (the paper's fixed square-root weight) runs it,
and it is the "old method" baseline of ``workflows/benchmark_crawling.py``
and of tests/test_crawling.py's convergence comparison (issue 13: the new
method is measured beside the old one). Do not extend it; new work goes to
:mod:`.galerkin` / :mod:`.solver`. Its V converges about like N^-6; its
quadrature uses the polished Gauss-Jacobi rules of :mod:`.quadrature`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize

from .parameters import CrawlingParameters, trailing_edge_exponent
from .profiles import TravelingWave, VelocityCurve, _antiderivatives2, _build_wave, _abs_integral, _work_auto
from .quadrature import gauss_jacobi, jacobi_norms, jacobi_table, leggauss
from .galerkin import r1_kernel as _r1_kernel
from .errors import NoTravelingWave

logger = logging.getLogger(__name__)


def _r1(s, eps):
    return _r1_kernel(s, eps)


def _gauss_legendre(order: int):
    return leggauss(order)


@dataclass(frozen=True)
class _Grid:
    """theta-independent pieces: collocation nodes and resolution."""

    n_modes: int
    n_quad: int
    x: np.ndarray  # collocation nodes (Chebyshev, first kind)


def _auto_modes(p: CrawlingParameters) -> int:
    # The flow's boundary layers exp(-(1-|x|)/alpha) need ~8/sqrt(alpha) modes
    # (Legendre coefficients of e^(x/alpha) fall like exp(-n^2 alpha / 2)); the
    # kernel scale eps adds a milder requirement; 28 covers the smooth cases.
    n = 28 + 8.0 / math.sqrt(p.alpha) + 2.0 / math.sqrt(p.epsilon)
    return int(min(max(n, 28), 400))


def _auto_quad(p: CrawlingParameters, n_modes: int) -> int:
    # R1(x, .) has branch points at x +- i eps; the rule must integrate R1 times
    # a degree-(N-1) polynomial: error ~ exp(-(2M - N) asinh(eps)) < 1e-14.
    return int(n_modes + math.ceil(10.0 / math.asinh(p.epsilon)) + 8)


_MAX_GAUSS_JACOBI = 1500


def _graded_breaks(a: float, b: float, levels_a: int, levels_b: int, sigma: float = 0.3) -> np.ndarray:
    h = (b - a) / 2
    left = a + h * sigma ** np.arange(levels_a, 0, -1)
    right = b - h * sigma ** np.arange(1, levels_b + 1)
    return np.concatenate(([a], left, [a + h], right, [b]))


def _r1_matrix_composite(p: CrawlingParameters, grid: "_Grid", th: float) -> np.ndarray:
    """int R1(x_i, t) w(t) P_n(t) dt with a composite rule per collocation row.

    For small eps the Gauss-Jacobi rule would need ~10/eps nodes; here each
    row uses panels graded toward the edges (weight singularity, 30 levels)
    and toward x_i (down to ~eps/20), 12 Gauss points each.
    """
    n, x, eps = grid.n_modes, grid.x, p.epsilon
    near = int(min(30, max(4, math.ceil(math.log(eps / 20) / math.log(0.3)) + 2)))
    g, gw = _gauss_legendre(12)

    def ref(levels_a: int, levels_b: int) -> tuple[np.ndarray, np.ndarray]:
        br = _graded_breaks(0.0, 1.0, levels_a, levels_b)
        lo, hi = br[:-1], br[1:]
        half = (hi - lo)[:, None] / 2
        return (lo[:, None] + half * (g + 1)).ravel(), (half * gw).ravel()

    tl, wl = ref(30, near)  # [-1, x]: edge at 0, x at 1
    tr, wr = ref(near, 30)  # [x, 1]: x at 0, edge at 1
    Q = np.empty((n, n))
    for i, xi in enumerate(x):
        a, b = xi + 1, 1 - xi
        onep = np.concatenate((a * tl, a + b * tr))  # 1 + t, from exact offsets
        onem = np.concatenate((2 - a * tl, b * (1 - tr)))  # 1 - t
        t = onep - 1
        wts = np.concatenate((a * wl, b * wr))
        s_off = np.concatenate((a * (1 - tl), -b * tr))  # x - t
        wfun = onem**th * onep ** (-th)
        P = jacobi_table(n, th, -th, t)
        Q[i] = P @ (wts * wfun * _r1(s_off, eps))
    return Q


def _make_grid(p: CrawlingParameters, n_modes: int | None, n_quad: int | None) -> _Grid:
    n = _auto_modes(p) if n_modes is None else int(n_modes)
    if n < 2:
        raise ValueError(f"n_modes must be >= 2, got {n}")
    m = _auto_quad(p, n) if n_quad is None else int(n_quad)
    if m > _MAX_GAUSS_JACOBI:
        m = 0  # small eps: per-row composite rule graded toward x_i (see _r1_matrix_composite)
    k = np.arange(n)
    x = -np.cos(np.pi * (k + 0.5) / n)
    return _Grid(n, m, x)


@dataclass(frozen=True)
class _System:
    """Collocation system A c = rhs at one V (theta fixed by V or forced)."""

    V: float
    theta: float
    A: np.ndarray
    rhs: np.ndarray
    h0: float


def _assemble(p: CrawlingParameters, grid: _Grid, V: float, theta: float | None = None) -> _System:
    """Collocation matrix and right-hand side at speed V.

    ``theta=None`` matches the basis weight to the edge exponent (the method);
    a forced theta (e.g. +-1/2, the paper's fixed square-root weight) keeps the
    mismatched ``(alpha^2 - pi gamma V cot(pi theta)) w P_n`` term.
    """
    n, x = grid.n_modes, grid.x
    gam_inf = math.isinf(p.gamma)
    th_exact = trailing_edge_exponent(p.gamma, V, p.alpha)
    th = th_exact if theta is None else float(theta)
    # the gamma = inf equation is the finite one divided by gamma
    g_v = V if gam_inf else p.gamma * V  # coefficient of the Cauchy and R1 terms
    a2 = 0.0 if gam_inf else p.alpha**2
    r2_scale = 0.0 if gam_inf else 1.0

    need_quad = g_v != 0.0
    composite = need_quad and grid.n_quad == 0
    if need_quad and not composite:
        t, wq = gauss_jacobi(grid.n_quad, th, -th)
        P_all = jacobi_table(n, th, -th, np.concatenate((t, x)))
        Pt, Px = P_all[:, : t.size], P_all[:, t.size :]
    else:
        Px = jacobi_table(n, th, -th, x)
    if abs(th) < 1e-300:
        dom = a2 * Px  # Legendre, no Cauchy term (g_v = 0)
    else:
        s = math.sin(math.pi * th)
        # P_k^(-t, t)(x) = (-1)^k P_k^(t, -t)(-x), and the nodes are symmetric
        Pm = Px[:, ::-1] * ((-1.0) ** np.arange(n))[:, None]
        dom = (math.pi * g_v / s) * Pm
        if theta is not None:
            mism = a2 - math.pi * g_v * math.cos(math.pi * th) / s
            if mism != 0.0:
                wx = (1 - x) ** th * (1 + x) ** (-th)
                dom = dom + mism * wx * Px
    A = dom.T.copy()
    if composite:
        A -= g_v * _r1_matrix_composite(p, grid, th)
    elif need_quad:
        K = _r1(x[:, None] - t[None, :], p.epsilon) * wq[None, :]
        A -= g_v * (K @ Pt.T)
    if r2_scale:
        D = _antiderivatives2(n, th, x)
        h = jacobi_norms(min(n, 2), th)
        m1 = np.zeros(n)  # int t w P_k: t = P_1 - theta P_0
        m1[0] = -th * h[0]
        if n > 1:
            m1[1] = h[1]
        A -= D.T + ((x + 1) / 2)[:, None] * m1[None, :]
    rhs = -p.delta_v * x / 2 + V - p.vm
    h0 = float(jacobi_norms(1, th)[0])
    return _System(V, th, A, rhs, h0)


def _solve_coefficients(sys_: _System) -> np.ndarray:
    try:
        c = np.linalg.solve(sys_.A, sys_.rhs)
    except np.linalg.LinAlgError as exc:  # exactly singular: a pole of c_0(V)
        raise NoTravelingWave(f"traveling-wave operator is singular at V={sys_.V:.6g}") from exc
    return c


def _pole_free_constraint(sys_: _System, log_ref: float) -> float:
    """det A_0 / |det A_ref|: vanishes where int f = 0, never has poles."""
    A0 = sys_.A.copy()
    A0[:, 0] = sys_.rhs
    sign, logdet = np.linalg.slogdet(A0)
    if sign == 0:
        return 0.0
    return float(sign * math.exp(max(min(logdet - log_ref, 700.0), -700.0)))


# ---------------------------------------------------------------------------
# Solvers
# ---------------------------------------------------------------------------


class _Problem:
    """One parameter set and one discretisation: evaluates the constraint."""

    def __init__(self, p: CrawlingParameters, n_modes: int | None, n_quad: int | None, weight: str = "matched"):
        if weight not in ("matched", "sqrt"):
            raise ValueError(f"weight must be 'matched' or 'sqrt', got {weight!r}")
        self.p = p
        self.grid = _make_grid(p, n_modes, n_quad)
        self.weight = weight
        self.log_ref: float | None = None
        self.evaluations = 0

    def system(self, V: float) -> _System:
        self.evaluations += 1
        theta = None
        if self.weight == "sqrt" and V != 0:
            theta = 0.5 * math.copysign(1.0, V)  # the paper's fixed square-root weight
        return _assemble(self.p, self.grid, V, theta)

    def pole_free(self, V: float) -> float:
        s = self.system(V)
        if self.log_ref is None:
            self.log_ref = float(np.linalg.slogdet(s.A)[1])
        return _pole_free_constraint(s, self.log_ref)

    def constraint(self, V: float) -> tuple[float, np.ndarray, _System]:
        s = self.system(V)
        c = _solve_coefficients(s)
        return float(c[0] * s.h0), c, s


def _scale(p: CrawlingParameters) -> float:
    return max(abs(p.vm), abs(p.delta_v), 1e-3)


def _secant_bracket(prob: _Problem, v0: float, g0: float, xtol: float) -> float | None:
    """Fast path: secant on int f, then a pole-free bracket check.

    The secant runs on int f(V) (smooth and linear near a root); the result is
    accepted only if the pole-free constraint (sign ``g0`` at v0) changes
    sign across it within +-4 xtol, so a pole of int f is never returned.
    """
    scale = _scale(prob.p)
    try:
        a = v0
        fa = prob.constraint(a)[0]
        b = v0 + 1e-3 * scale
        fb = prob.constraint(b)[0]
        for _ in range(30):
            if fb == fa:
                return None
            c = b - fb * (b - a) / (fb - fa)
            if not np.isfinite(c) or abs(c - v0) > 50 * scale:
                return None
            if math.isinf(prob.p.gamma) and c * v0 <= 0:
                return None
            a, fa, b = b, fb, c
            # below ~1e-12 the steps are round-off noise of int f
            if abs(b - a) <= max(xtol, 1e-12 * scale):
                break
            fb = prob.constraint(b)[0]
        else:
            return None
    except NoTravelingWave:
        return None
    # the bracket is wider than the round-off noise of the root (~1e-12 scale)
    d = max(4 * xtol, 1e-10 * scale)
    lo, hi = prob.pole_free(b - d), prob.pole_free(b + d)
    if lo * hi > 0:
        return None  # converged onto a pole (or no sign change): not a root
    if lo * hi < 0:
        return b
    return b - d if lo == 0 else b + d


def _bracket_and_solve(prob: _Problem, v0: float, v_max: float, xtol: float) -> float:
    """Root of the pole-free constraint nearest to v0.

    Secant with a bracket check first; otherwise bracket expansion from v0
    (alternating sides, doubling steps) and Brent's method.
    """
    g0 = prob.pole_free(v0)
    if g0 == 0.0:
        return v0
    fast = _secant_bracket(prob, v0, g0, xtol)
    if fast is not None:
        return fast
    h = 1e-3 * _scale(prob.p)
    lo_v, lo_g = v0, g0
    hi_v, hi_g = v0, g0
    while h < 4 * v_max:
        for side in (+1, -1):
            v = v0 + side * h
            if math.isinf(prob.p.gamma) and v * v0 <= 0:
                continue  # gamma = inf: V = 0 is degenerate
            g = prob.pole_free(v)
            if g == 0.0:
                return v
            prev_v, prev_g = (hi_v, hi_g) if side > 0 else (lo_v, lo_g)
            if np.sign(g) != np.sign(prev_g):
                a, b = sorted((prev_v, v))
                return optimize.brentq(prob.pole_free, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
            if side > 0:
                hi_v, hi_g = v, g
            else:
                lo_v, lo_g = v, g
        h *= 2.0
    raise NoTravelingWave(f"no traveling wave found for {prob.p} with |V - {v0:.4g}| < {4 * v_max:.3g}")


def _check_resolution(p: CrawlingParameters, c: np.ndarray, tol: float = 1e-5) -> None:
    scale = np.max(np.abs(c))
    if not np.all(np.isfinite(c)):
        raise NoTravelingWave(f"traveling-wave solution is not finite for {p}")
    tail = np.max(np.abs(c[-3:])) / scale if scale > 0 else 0.0
    if tail > tol:
        # the coefficients decay algebraically (log terms at the edges, see the
        # module notes): a tail of 1e-6 means V to ~1e-10
        logger.warning("spectral tail %.1e > %.0e for %s: increase n_modes", tail, tol, p)


def solve_traveling_wave(
    p: CrawlingParameters,
    *,
    v_guess: float | None = None,
    n_modes: int | None = None,
    n_quad: int | None = None,
    weight: str = "matched",
    profiles: bool = True,
    n_profile: int = 201,
    xtol: float = 1e-14,
) -> TravelingWave:
    """Solve the traveling-wave problem for the elastic kernel.

    Parameters
    ----------
    p : CrawlingParameters
        Non-dimensional parameters (``gamma=math.inf`` for the gamma -> infinity
        limit, where ``f`` and ``W`` are returned multiplied by gamma).
    v_guess : float, optional
        Start of the root search (default Vm, the paper's choice; for Vm = 0 the
        static wave V = 0 is returned unless a guess is given).
    n_modes, n_quad : int, optional
        Number of Jacobi modes and of quadrature nodes for R1 (automatic).
    weight : {"matched", "sqrt"}
        Basis weight: matched to the edge exponent (default) or the paper's
        fixed square-root weight (for comparison only; converges slowly).
    profiles : bool
        Compute u on and off the cell and W (a few tenths of a second).
    n_profile : int
        Number of (Chebyshev) points of the tabulated profiles.
    xtol : float
        Absolute tolerance on V.

    Returns
    -------
    TravelingWave
    """
    prob = _Problem(p, n_modes, n_quad, weight)
    if math.isinf(p.gamma):
        v0 = p.vm + p.delta_v / 4 if v_guess is None else v_guess  # large-eps limit
        if v0 == 0:
            raise NoTravelingWave("gamma = inf with Vm + dV/4 = 0: give a non-zero v_guess")
    else:
        v0 = p.vm if v_guess is None else v_guess
    v_max = 50 * _scale(p) + abs(v0)
    if v0 == 0 and p.vm == 0:
        V = 0.0  # exact: the static wave (f = f0, odd; int f = 0 by symmetry)
    else:
        V = _bracket_and_solve(prob, float(v0), v_max, xtol)
    _, c, s = prob.constraint(V)
    _check_resolution(p, c)
    logger.debug("V=%.15g in %d evaluations (N=%d, M=%d)", V, prob.evaluations, prob.grid.n_modes, prob.grid.n_quad)
    return _build_wave(p, V, s.theta, c, n_profile, profiles)


def solve_gamma_infinity(epsilon: float, delta_v: float = 1.0, vm: float = 1.5, **kwargs) -> TravelingWave:
    """The gamma -> infinity limit (first-kind Cauchy equation, alpha drops out).

    ``f`` and ``W`` of the result are gamma f and gamma W (finite in the limit).
    """
    p = CrawlingParameters(epsilon=epsilon, alpha=1.0, gamma=math.inf, delta_v=delta_v, vm=vm)
    return solve_traveling_wave(p, **kwargs)


def velocity_curve(
    p: CrawlingParameters,
    name: str,
    values: Sequence[float],
    *,
    n_modes: int | None = None,
    n_quad: int | None = None,
    work: bool = False,
    weight: str = "matched",
    xtol: float = 1e-12,
) -> VelocityCurve:
    """V along ``values`` of parameter ``name`` by continuation.

    Each point starts from the extrapolation of the previous ones and is
    polished by secant steps on int f (f eliminated by the linear solve, so
    this is Newton on the coupled (f, V) system reduced to V); a point whose
    secant iteration fails falls back to the bracketing search. The
    discretisation is fixed on the most demanding point of the curve.
    """
    values = np.asarray(values, dtype=float)
    if name not in ("gamma", "alpha", "epsilon", "delta_v", "vm"):
        raise ValueError(f"cannot scan parameter {name!r}")
    ps = [p.replace(**{name: float(v)}) for v in values]
    if n_modes is None:
        n_modes = max(_auto_modes(q) for q in ps)
    if n_quad is None:
        n_quad = max(_auto_quad(q, n_modes) for q in ps)
    Vs, Is, Ws, ths = [], [], [], []
    evals = 0
    slope = None
    for k, q in enumerate(ps):
        prob = _Problem(q, n_modes, n_quad, weight)
        if k == 0:
            guess = None
        elif k == 1:
            guess = Vs[-1]
        else:
            guess = 2 * Vs[-1] - Vs[-2]
            if k > 2:  # quadratic extrapolation in the index
                guess = 3 * Vs[-1] - 3 * Vs[-2] + Vs[-3]
        res = _secant(prob, guess, slope, xtol) if guess is not None else None
        if res is None:
            v0 = (q.vm if not math.isinf(q.gamma) else q.vm + q.delta_v / 4) if guess is None else guess
            V = _bracket_and_solve(prob, v0, 50 * _scale(q) + abs(v0), xtol)
            _, c, s = prob.constraint(V)
            slope = None
        else:
            V, c, s, slope = res
        evals += prob.evaluations
        Vs.append(V)
        Is.append(_abs_integral(s.theta, c))
        ths.append(s.theta)
        if work:
            Ws.append(_work_auto(q, V, s.theta, c))
        else:
            Ws.append(np.nan)
    return VelocityCurve(name, values, np.array(Vs), np.array(Is), np.array(Ws), np.array(ths), evals)


def _secant(prob: _Problem, v0: float, slope: float | None, xtol: float, maxiter: int = 12):
    """Secant iteration on int f from the predictor v0.

    The first step uses ``slope`` (d int f / dV of the previous point) when
    given. Returns ``(V, c, system, slope)`` of the last evaluated point once
    the next step is below ``xtol`` (the error of a superlinear iteration is
    about its next step), or None.
    """
    scale = _scale(prob.p)
    try:
        g0, c0, s0 = prob.constraint(v0)
        if g0 == 0.0:
            return v0, c0, s0, slope
        if slope is None or slope == 0 or not np.isfinite(slope):
            v1 = v0 + 1e-6 * scale
        else:
            v1 = v0 - g0 / slope
            if abs(v1 - v0) <= xtol:
                return v0, c0, s0, slope
        for _ in range(maxiter):
            g1, c1, s1 = prob.constraint(v1)
            if g1 == g0:
                return (v1, c1, s1, slope) if g1 == 0 else None
            slope = (g1 - g0) / (v1 - v0)
            v2 = v1 - g1 / slope
            if not np.isfinite(v2) or abs(v2 - v1) > 0.5 * scale:
                return None
            if abs(v2 - v1) <= xtol:
                return v1, c1, s1, slope
            v0, g0 = v1, g1
            v1 = v2
    except NoTravelingWave:
        return None
    return None
