"""Petrov-Galerkin discretisation of the traveling-wave equation at fixed V.

Trial functions ``w(x) P_n^(theta,-theta)(x)`` with ``w = (1-x)^theta
(1+x)^-theta`` (the edge exponent, ``tan(pi theta) = pi gamma V / alpha^2``);
test functions ``P_m^(-theta,theta)`` integrated against the mirrored weight
``w* = (1-x)^-theta (1+x)^theta``. The dominant operator ``alpha^2 - gamma V
PV int`` maps each trial function onto ``rho P_n^(-theta,theta)`` (Tricomi),
so its Galerkin matrix is diagonal, ``rho h_m``. The scheme is
adjoint-consistent: the functional ``int f = c_0 h_0`` converges about twice
as fast (in digits) as ``f`` itself.

* R2 (kinked Heaviside part) exactly: for n >= 2 the double antiderivative of
  a trial function is ``(1-x)^(theta+2) (1+x)^(2-theta) P_(n-2)^(theta+2,2-theta)
  / (4n(n-1))`` and ``w*`` times it is a polynomial (Gauss-Legendre, exact);
  for n < 2 the same identity on the test side (Fubini) gives polynomials
  for m >= 2; the four entries m, n < 2 use a graded composite rule on the
  incomplete-beta antiderivatives.
* R1 (analytic, branch points at ``x - x' = +-i eps``): tensor Gauss-Jacobi
  rule in both variables when eps is not small, otherwise a composite rule
  per outer node graded toward the near-singularity (see ``_r1_composite``).
* Reuse: the matrices of R1 and R2 depend on V only through theta. Under
  x -> -x, K1(-theta) = -S K1(theta) and K2s(-theta) = S K2s(theta), with
  S = (-1)^(m+n) and K2s = K2 - X/2 (X: the rank-one image of the term -x
  int f by which R2 differs from its reflection), so every entry is theta^0
  or theta^1 times an analytic function of theta^2 (singular only at
  theta^2 = 1). Once a discretisation has been assembled often enough
  (curves, fits), or when |theta| is small (the parity structure then keeps
  the O(theta) entries accurate relative to theta, which direct quadrature
  does not), both are interpolated in theta^2 on [0, 1/4] from
  ``THETA_NODES`` Chebyshev nodes (entries to ~2e-15 of the largest,
  tests/test_crawling.py), which covers both signs of V. The matrices at N
  modes are the leading blocks of those at N' > N (the same integrals; the
  rules are exact or converged for both), so one interpolant per eps, built
  at the next resolution's size, serves every N up to it and every alpha.

Everything here is pure; errors are ``ValueError``/``ArithmeticError``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import special

from .quadrature import end_weighted_rule, gauss_jacobi, leggauss, jacobi_moments, jacobi_norms, jacobi_table

__all__ = ["Discretisation", "PGSystem", "discretisation", "edge_exponent", "r1_kernel", "THETA_NODES"]

#: accuracy of the R1 and R2 matrix entries, relative to the largest entry of their parity class:
#: direct assemblies from different Newton starts agree to ~1.4e-15 of it, the interpolant to ~2e-15
ENTRY_ACCURACY = 1e-15
#: Chebyshev nodes in theta^2 of the interpolated R1 and R2 matrices (14 give ~2e-14, 16 ~2e-15)
THETA_NODES = 16
#: largest mode count whose matrices are interpolated (memory: 2 THETA_NODES N^2 doubles)
MAX_INTERPOLATED_MODES = 160
#: below this |theta| (tiny gamma V / alpha^2) the matrices always come from the interpolant: its
#: parity structure keeps the O(theta) entries accurate relative to theta, where direct quadrature
#: leaves them an error of ~1e-16 of the largest entry (which bounded V - Vm at tiny gamma)
SMALL_THETA = 0.05


def edge_exponent(g_v: float, a2: float) -> float:
    """theta with tan(pi theta) = pi g_v / a2 (g_v = gamma V; a2 = alpha^2, 0 at gamma = inf)."""
    return math.atan2(math.pi * g_v, a2) / math.pi


def r1_kernel(s: np.ndarray, eps: float) -> np.ndarray:
    """R1(s) = d/ds log(eps + sqrt(eps^2 + s^2)), written without cancellation."""
    q2 = (s / eps) ** 2
    return (s / eps**2) / (1.0 + q2 + np.sqrt(1.0 + q2))


def _incomplete_beta(z: np.ndarray, p: float, q: float) -> np.ndarray:
    return special.betainc(p, q, z) * special.beta(p, q)


def double_antiderivative_low(theta: float, onep: np.ndarray) -> np.ndarray:
    """D_n(x) = int_-1^x (x - t) w(t) P_n^(theta,-theta)(t) dt for n = 0, 1, shape (2, x.size).

    ``onep`` is 1 + x (exact distances from the edge).
    """
    z = onep / 2
    x = onep - 1
    A0 = 2 * _incomplete_beta(z, 1 - theta, 1 + theta)
    B0 = 4 * _incomplete_beta(z, 2 - theta, 1 + theta) - A0  # int_-1^x t w
    return np.vstack((x * A0 - B0, -4 * _incomplete_beta(z, 2 - theta, 2 + theta)))


@dataclass(frozen=True)
class PGSystem:
    """Galerkin system at one V: ``A c = rhs_x * delta_v + (V - Vm) * e0``.

    Attributes
    ----------
    V, theta : float
        Speed and edge exponent of the basis.
    A : ndarray (N, N)
        Galerkin matrix (rows: test functions, columns: trial functions).
    rhs_x : ndarray (N,)
        Projection of ``-x/2`` (multiplied by dV by the caller).
    h0 : float
        ``int w`` = ``<w*, 1>``: the projection of 1 is ``h0 e_0`` and
        ``int f = c_0 h0``.
    """

    V: float
    theta: float
    A: np.ndarray
    rhs_x: np.ndarray
    h0: float
    #: largest entries of gamma V K1 and K2 - X/2 by parity class (m + n odd, m + n even), each
    #: class of O(theta) entries times |theta| (see :meth:`entry_scale`); or a callable giving them
    class_max: tuple[float, float, float, float] | Callable[[], tuple] = (0.0, 0.0, 0.0, 0.0)

    def entry_scale(self) -> np.ndarray:
        """Size of the entries' quadrature error per entry, up to the relative accuracy of the rules.

        The R1 and R2 matrices are accurate to a fraction of the largest entry
        of their parity class under theta -> -theta (the class of O(theta)
        entries relative to its own, O(theta), size: the interpolant carries
        it as theta times a smooth function); the diagonal rho h to its own
        rounding.
        """
        n = self.A.shape[0]
        even = ((np.arange(n)[:, None] + np.arange(n)[None, :]) % 2) == 0
        cmax = self.class_max() if callable(self.class_max) else self.class_max
        _, k1_even, k2_odd, _ = cmax
        return np.where(even, k1_even, k2_odd) + 4 * np.finfo(float).eps / ENTRY_ACCURACY * np.abs(self.A)


class Discretisation:
    """V-independent data of one parameter set at N modes.

    Parameters
    ----------
    epsilon, alpha : float
        Non-dimensional parameters (gamma is an argument of :meth:`system`).
    n_modes : int
        Number of trial (and test) functions, >= 2.
    """

    #: above this many Gauss-Jacobi nodes the R1 term uses the composite rule
    max_tensor_nodes = 360

    def __init__(self, epsilon: float, alpha: float, n_modes: int):
        if n_modes < 2:
            raise ValueError(f"n_modes must be >= 2, got {n_modes}")
        self.eps, self.alpha, self.n = float(epsilon), float(alpha), int(n_modes)
        # R1 (branch points at distance eps) times polynomials of degree < N on
        # both sides: Gauss error ~ exp(-(2M - N) asinh(eps)) < 1e-16
        self.n_quad = int(math.ceil(self.n / 2 + 19.0 / math.asinh(self.eps))) + 4
        self._last_nodes: np.ndarray | None = None
        self.composite = self.n_quad > self.max_tensor_nodes
        g, gw = leggauss(self.n + 3)
        self._gl = (g, gw * ((1 - g) * (1 + g)) ** 2)  # weight (1-x^2)^2 folded in
        self._composite_cache: dict = {}
        self._recent: dict = {}  # (need_r1, need_r2) -> the last three (theta, (K1, K2)) assembled
        # shared by every alpha and N (K1 and K2 do not depend on alpha; N: leading blocks)
        self._shared = _shared_tables(self.eps)

    # -- pieces --------------------------------------------------------
    def _r2_matrix(self, th: float) -> np.ndarray:
        """K2[m, n] = <w* P_m^(-th,th), R2 (w P_n^(th,-th))>."""
        n = self.n
        K = np.zeros((n, n))
        g, gw = self._gl
        # Gauss-Legendre nodes are symmetric: P(-g) is P(g) reversed
        Pm = jacobi_table(n, -th, th, g)  # test polynomials
        if n > 2:
            k = np.arange(2, n)[:, None]
            Q = jacobi_table(n - 2, th + 2, 2 - th, g) / (4 * k * (k - 1))  # D_n / ((1-x^2)^2 w*^-1)
            K[:, 2:] = (Pm * gw) @ Q.T
            # n < 2, m >= 2 by Fubini: <w* P_m, D_n> = <W2*_m, w P_n>, W2*_m(x) = (-1)^m D_m(-x)
            Pn = np.vstack((np.ones_like(g), th + g))  # P_0, P_1^(th,-th)
            sgn = ((-1.0) ** np.arange(2, n))[:, None]
            K[2:, :2] = (sgn * Q[:, ::-1] * gw) @ Pn.T
        K[:2, :2] = self._r2_low(th)
        return K

    def _r2_low(self, th: float) -> np.ndarray:
        """The block m, n < 2 of K2 (depends on theta only): from the process-wide interpolant.

        The block at -|theta| (:func:`_low_block_direct`) is interpolated in
        theta on [-1/2, 0] (:func:`_low_block_table`) and reflected for
        theta > 0 (K2 - X/2 is reflection-symmetric).
        """
        t = -abs(th)
        nodes, bw, vals = _low_block_table()
        diff = t - nodes
        hit = np.flatnonzero(diff == 0.0)
        if hit.size:
            low = vals[hit[0]].copy()
        else:
            c = bw / diff
            low = ((c / c.sum()) @ vals.reshape(len(c), 4)).reshape(2, 2)
        if th > 0:
            low = np.array([[1.0, -1.0], [-1.0, 1.0]]) * (low - _rank_one_x(2, t) / 2) + _rank_one_x(2, th) / 2
        return low

    def _r1_tensor(self, th: float) -> np.ndarray:
        y, wy = gauss_jacobi(self.n_quad, th, -th, self._last_nodes)  # trial side, weight w
        self._last_nodes = y
        # test side: weight w*, nodes -y; P_m^(-th,th)(-y) = (-1)^m P_m^(th,-th)(y)
        Tn = jacobi_table(self.n, th, -th, y) * wy
        Tm = Tn * ((-1.0) ** np.arange(self.n))[:, None]
        R = r1_kernel(-y[:, None] - y[None, :], self.eps)
        return Tm @ R @ Tn.T

    def _r1_composite(self, th: float) -> np.ndarray:
        """Small eps: R1 varies on the scale eps along the diagonal x = t.

        Outer rule: Gauss-Jacobi with weight w*, with enough nodes that its
        spacing at the edges (~1/M^2) resolves eps. Inner rule per outer node
        x_i (:func:`_inner_rule`): panels widening geometrically away from x_i
        (first width eps/2) and graded toward both edges, the end panels
        carrying the weight's algebraic singularity exactly.
        """
        # inner integrals are analytic within ~eps of [-1, 1]: Gauss error ~ (1 + sqrt(2 eps))^(-2M)
        m_out = int(self.n + math.ceil(18.5 / math.log1p(math.sqrt(2 * self.eps))))
        y, wy = gauss_jacobi(m_out, th, -th)
        x, wx = -y[::-1], wy[::-1]
        onep_x, onem_x = 1 + x, 1 - x
        rules: dict = {}
        inner = np.empty((m_out, self.n))
        for i0 in range(0, m_out, 16):
            sl = slice(i0, min(i0 + 16, m_out))
            s, ws, onep = _inner_rules(onep_x[sl], onem_x[sl], self.eps, th, self.n, rules)
            # ws includes the trial weight w(t); s = x_i - t from the rule itself
            inner[sl] = jacobi_moments(self.n, th, -th, onep - 1, ws * r1_kernel(s, self.eps))
        Pm = jacobi_table(self.n, -th, th, x) * wx
        return Pm @ inner

    def _direct(self, th: float, need_r1: bool, need_r2: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        self._shared["assemblies"] += 1
        K1 = (self._r1_composite(th) if self.composite else self._r1_tensor(th)) if need_r1 else None
        return K1, (self._r2_matrix(th) if need_r2 else None)

    def _recent_or_direct(self, th: float, need_r1: bool, need_r2: bool) -> tuple:
        """K1, K2 at theta, from the last three assemblies where they determine them to rounding.

        A root search ends with steps in theta far below its earlier ones: the
        quadratic through the last three assemblies is used where its last
        (Newton) term, the error estimate of the linear part, is below 1e-16 of
        the entries and theta is no farther from the nearest node than that
        node from the next (no extrapolation to amplify rounding); an
        identical theta reuses its matrices as they are.
        """
        recent = self._recent.setdefault((need_r1, need_r2), [])
        for t, K in recent:
            if t == th:
                return K
        if len(recent) == 3:
            (t1, k1), (t2, k2), (t3, k3) = sorted(recent, key=lambda r: abs(th - r[0]))
            if abs(th - t1) <= abs(t1 - t2):
                out = []
                for a, b, c in zip(k1, k2, k3):
                    if a is None:
                        out.append(None)
                        continue
                    ab, bc = (a - b) / (t1 - t2), (b - c) / (t2 - t3)
                    quad = ((th - t1) * (th - t2) / (t1 - t3)) * (ab - bc)
                    if np.max(np.abs(quad)) > 1e-16 * np.max(np.abs(a)):
                        break
                    out.append(a + (th - t1) * ab + quad)
                else:
                    return tuple(out)
        K = self._direct(th, need_r1, need_r2)
        if self.n <= MAX_INTERPOLATED_MODES:
            recent.append((th, K))
            del recent[:-3]
        return K

    def _tables(self, th: float) -> _ThetaTables | None:
        """The interpolant covering N modes, built here once it pays for itself; None: assemble directly."""
        shared = self._shared
        tables = shared["tables"]
        if tables is None or tables.n < self.n:
            pays = shared["assemblies"] >= THETA_NODES or 0.0 < abs(th) < SMALL_THETA
            if not pays or self.n > MAX_INTERPOLATED_MODES:
                return None
            n_build = min(MAX_INTERPOLATED_MODES, self.n + max(8, self.n // 3))  # the solver's next resolution
            tables = shared["tables"] = _ThetaTables(discretisation(self.eps, self.alpha, n_build))
        return tables

    # -- system ---------------------------------------------------------
    def system(self, V: float, gamma: float) -> PGSystem:
        """Galerkin matrix and right-hand side at speed V and softness gamma (``math.inf``: the limit).

        At gamma = inf the equation divided by gamma is used (unknown gamma f;
        the alpha^2 and R2 terms drop out).
        """
        inf = math.isinf(gamma)
        g_v = V if inf else gamma * V
        a2 = 0.0 if inf else self.alpha**2
        th = edge_exponent(g_v, a2)
        n = self.n
        h = jacobi_norms(n, th)
        rho = math.hypot(a2, math.pi * g_v)  # = pi g_v / sin(pi theta)
        A = np.diag(rho * h)
        tables = self._tables(th)
        if tables is not None:
            A -= tables.combination(th, n, g_v, 0.0 if inf else 1.0)
            if not inf:
                A[:2, 0] -= _rank_one_x(2, th, h)[:, 0] / 2
            k1o, k1e, k2o, k2e = tables.class_max
            cmax = (abs(g_v) * k1o, abs(g_v * th) * k1e, 0.0 if inf else abs(th) * k2o, 0.0 if inf else k2e)
        else:
            K1, K2 = self._recent_or_direct(th, g_v != 0.0, not inf)
            if K1 is not None:
                A -= g_v * K1
            if K2 is not None:
                A -= K2
            cmax = functools.partial(_class_max, K1, K2, th, abs(g_v))  # needed at the root only
        rhs = np.zeros(n)
        rhs[0], rhs[1] = -th * h[0] / 2, -h[1] / 2  # <w* P_m, -x/2>, x = P_1 + th P_0
        return PGSystem(V, th, A, rhs, float(h[0]), cmax)


def _class_max(K1: np.ndarray | None, K2: np.ndarray | None, th: float, g_v: float) -> tuple[float, ...]:
    """Largest |entry| of g_v K1 and of K2s = K2 - X/2 by parity class (m + n odd, m + n even)."""
    out = []
    K2s = None if K2 is None else K2 - _rank_one_x(K2.shape[0], th) / 2
    for K, scale in ((K1, g_v), (K2s, 1.0)):
        if K is None:
            out += [0.0, 0.0]
            continue
        odd = max(np.abs(K[::2, 1::2]).max(initial=0.0), np.abs(K[1::2, ::2]).max(initial=0.0))
        even = max(np.abs(K[::2, ::2]).max(), np.abs(K[1::2, 1::2]).max(initial=0.0))
        out += [scale * float(odd), scale * float(even)]
    return tuple(out)


def _rank_one_x(n: int, th: float, h: np.ndarray | None = None) -> np.ndarray:
    """X[m, n] = <w* P_m, x> int w P_n: R2 of the reflected problem is R2 - x int f (h: the norms)."""
    h = jacobi_norms(2, th) if h is None else h
    X = np.zeros((n, n))
    X[0, 0], X[1, 0] = th * h[0] * h[0], h[1] * h[0]
    return X


class _ThetaTables:
    """K1 and K2s = K2 - X/2 interpolated in t = theta^2 (barycentric, Chebyshev nodes on [0, 1/4]).

    Entries of parity -1 under theta -> -theta (K1: m + n even; K2s: m + n
    odd) are stored divided by theta; both tables sit side by side in one
    (THETA_NODES, 2 N^2) array, so the interpolation of both is one
    vector-matrix product (:meth:`combination`).
    """

    def __init__(self, disc: Discretisation):
        k = THETA_NODES
        j = np.arange(k)
        self.t = 0.125 * (1 - np.cos(np.pi * (j + 0.5) / k))
        self.w = (-1.0) ** j * np.sin(np.pi * (j + 0.5) / k)
        self.n = n = disc.n
        self._odd = ((np.arange(n)[:, None] + np.arange(n)[None, :]) % 2) == 0  # of K1; of K2s: the others
        F = np.empty((k, 2, n, n))
        for i, th in enumerate(np.sqrt(self.t)):
            K1, K2 = disc._direct(float(th), True, True)
            K2s = K2 - _rank_one_x(n, float(th)) / 2
            F[i, 0] = np.where(self._odd, K1 / th, K1)
            F[i, 1] = np.where(self._odd, K2s, K2s / th)
        self._F = F
        self._flat: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        # largest stored entry per parity class (K1: m + n odd, even; K2s: odd, even), over all nodes;
        # the O(theta) classes (K1 even, K2s odd) are stored divided by theta
        o = self._odd
        self.class_max = tuple(float(np.abs(F[:, j][:, mask]).max()) for j, mask in ((0, ~o), (0, o), (1, ~o), (1, o)))

    def _stack(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Leading n x n blocks as one contiguous (THETA_NODES, 2 n^2) array, and the parity mask (cached)."""
        if n not in self._flat:
            if len(self._flat) >= 3:
                self._flat.pop(next(iter(self._flat)))
            self._flat[n] = (np.ascontiguousarray(self._F[:, :, :n, :n]).reshape(len(self.t), -1), self._odd[:n, :n])
        return self._flat[n]

    def combination(self, th: float, n: int, a1: float, a2: float) -> np.ndarray:
        """a1 K1(theta) + a2 K2s(theta), leading n x n block."""
        diff = th * th - self.t
        hit = np.flatnonzero(diff == 0.0)
        if hit.size:
            c = np.zeros_like(diff)
            c[hit[0]] = 1.0
        else:
            c = self.w / diff
            c /= c.sum()
        F, odd = self._stack(n)
        K1, K2s = (c @ F).reshape(2, n, n)
        return np.where(odd, (a1 * th) * K1 + a2 * K2s, a1 * K1 + (a2 * th) * K2s)

    def __call__(self, th: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """K1 and K2s at theta, leading n x n blocks."""
        return self.combination(th, n, 1.0, 0.0), self.combination(th, n, 0.0, 1.0)


#: Chebyshev nodes in theta on [-1/2, 0] of the low block of K2 (entries analytic, singular at
#: theta = -1: Bernstein ratio 5.8, so 24 nodes reach ~1e-18 of the interpolation error)
LOW_BLOCK_NODES = 24


def _low_block_direct(t: float, warm: dict) -> np.ndarray:
    """The block m, n < 2 of K2 at theta = t <= 0: incomplete-beta antiderivatives on an end-weighted rule.

    On this side (test weight singular at x = -1, where the antiderivatives
    are small) the entries agree with mpmath to ~3e-14; with the singularity
    at x = +1 (betainc near 1) they lost up to 4e-13 (theta = 0.49).
    """
    x, wq, onep, _ = end_weighted_rule(-t, t, warm=warm)  # weights include w*
    D = double_antiderivative_low(t, onep)
    Pm2 = np.vstack((np.ones_like(x), x - t))  # P_0, P_1^(-t,t)
    # the (x + 1)/2 * int t f part: <w* P_m, (x+1)/2> and int t w P_n (t = P_1 - th P_0)
    h = jacobi_norms(2, t)
    left = np.array([(1 + t) * h[0] / 2, h[1] / 2])
    right = np.array([-t * h[0], h[1]])
    return (Pm2 * wq) @ D.T + np.outer(left, right)


@functools.lru_cache(maxsize=1)
def _low_block_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes, barycentric weights and low blocks (LOW_BLOCK_NODES, 2, 2) for the interpolant in theta.

    Built once per process (~LOW_BLOCK_NODES direct evaluations, ~50 ms): the
    block depends on nothing but theta, so every eps, alpha and N shares it;
    the direct evaluation was half of each assembly (2 of 3.7 ms at N = 49).
    """
    j = np.arange(LOW_BLOCK_NODES)
    angle = np.pi * (j + 0.5) / LOW_BLOCK_NODES
    nodes = -0.25 + 0.25 * np.cos(angle)
    warm: dict = {}
    vals = np.array([_low_block_direct(float(t), warm) for t in nodes])
    return nodes, (-1.0) ** j * np.sin(angle), vals


@functools.lru_cache(maxsize=8)
def _shared_tables(epsilon: float) -> dict:
    """Per eps: direct assemblies so far (any N, any alpha) and the interpolant (:class:`_ThetaTables`)."""
    return {"assemblies": 0, "tables": None}


@functools.lru_cache(maxsize=16)
def discretisation(epsilon: float, alpha: float, n_modes: int) -> Discretisation:
    """Shared :class:`Discretisation` (its V-independent data are reused across solves and curves)."""
    return Discretisation(epsilon, alpha, n_modes)


def _inner_rules(
    a: np.ndarray, b: np.ndarray, eps: float, th: float, n_modes: int, cache: dict
) -> tuple[np.ndarray, ...]:
    """Rules for int_-1^1 R1(x - t) w(t) g(t) dt at the points x = a - 1 = 1 - b (one row each).

    ``g`` is a polynomial of degree < ``n_modes``. Returns offsets s = x - t,
    weights times w(t), and the exact 1 + t, each of shape (rows, nodes).
    Each side of x: a window of width W = min(16 eps, 0.1) cut at h/2 * 2^k,
    h = min(eps, 1 + x, 1 - x) (the near-singularity of R1 at distance eps,
    the weight's at the nearer edge); beyond the window one Gauss-Jacobi rule
    carrying the weight's end singularity (R1 is analytic there within W of
    the interval). A side shorter than 2W is graded toward its edge instead,
    its edge panel carrying the singularity exactly.
    """
    W = min(16 * eps, 0.1)
    g, gw = leggauss(10)
    gf, gfw = leggauss(16)
    if "far" not in cache:
        m_far = int(n_modes // 2 + math.ceil(18.5 / math.log1p(math.sqrt(W / 2)))) + 4
        cache["far"] = {e: gauss_jacobi(m_far, 0.0, e) for e in (-th, th)}
        cache["edge"] = {e: gauss_jacobi(10, 0.0, e) for e in (-th, th)}
    h = np.minimum(np.minimum(a, b), eps)[:, None]
    k_near = int(math.ceil(math.log2(2 * W / max(float(h.min()), 1e-300)))) + 1
    out_s, out_w, out_p = [], [], []
    for length, sign, expo in ((a[:, None], 1.0, -th), (b[:, None], -1.0, th)):
        short = length <= 2 * W  # else the edge singularity would sit next to the window
        win = np.where(short, length / 2, W)
        near = np.minimum(h / 2 * 2.0 ** np.arange(k_near), win)
        br = np.concatenate((np.zeros_like(length), near, win), axis=1)
        lo, hi = br[:, :-1, None], br[:, 1:, None]
        half = (hi - lo) / 2
        s_near = (lo + half * (g + 1)).reshape(len(a), -1)
        w_near = (half * gw).reshape(len(a), -1)
        # short side: graded toward the edge from length/2, then the exact edge panel
        fb = np.concatenate((length / 2, length - length / 2 * 0.3 ** np.arange(1, 12)), axis=1)
        flo, fhi = fb[:, :-1, None], fb[:, 1:, None]
        fhalf = (fhi - flo) / 2
        s_gr = (flo + fhalf * (gf + 1)).reshape(len(a), -1)
        w_gr = (fhalf * gfw).reshape(len(a), -1) * short
        e = length / 2 * 0.3**11
        tj, wj = cache["edge"][expo]
        d_edge = e * (1 + tj) / 2
        w_edge = wj * (e / 2) ** (1 + expo) * short
        # long side: Gauss-Jacobi on [W, length] (distance d = length - s from the edge)
        tf, wf = cache["far"][expo]
        span = np.where(short, 0.0, length - W)
        d_far = span * (1 + tf) / 2
        w_far = wf * (span / 2) ** (1 + expo)
        s = np.concatenate((s_near, s_gr), axis=1)
        d = np.concatenate((length - s, d_edge, d_far), axis=1)  # distance from the edge
        s = np.concatenate((s, length - d_edge, length - d_far), axis=1)
        ws = np.concatenate((w_near, w_gr), axis=1)
        nn = ws.shape[1]
        # w(t) = (1-t)^th (1+t)^-th: the edge factor is d^expo, the other factor is smooth here
        with np.errstate(divide="ignore", invalid="ignore"):
            dpow = np.where(ws > 0, d[:, :nn] ** expo, 0.0)
        wfun = np.concatenate((ws * dpow, w_edge, w_far), axis=1) * (2 - d) ** (-expo)
        out_s.append(sign * s)
        out_w.append(wfun)
        out_p.append(d if sign > 0 else 2 - d)  # left side: 1 + t = d; right side: 1 - t = d
    return np.concatenate(out_s, axis=1), np.concatenate(out_w, axis=1), np.concatenate(out_p, axis=1)
