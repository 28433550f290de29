"""Independent reference for the crawling solver: Nystrom on a geometrically graded panel mesh.

Nothing here is shared with ``pipeline.crawling`` (no Jacobi basis, no edge
weight, no Tricomi identity): the traction f is represented by its values at
Gauss-Legendre nodes of panels graded geometrically toward both edges (ratio
``sigma``, down to a distance ``h`` from the edge), which resolves the edge
singularities ``(1 +- x)^(-+theta)``, the flow layers of width alpha and the
kernel's scale eps alike (hp convergence). Every quantity near an edge is
carried as the distance from that edge (``d``), so panels of width 1e-20 lose
nothing to rounding.

The equation (paper eq. e:integral_eq_TW, with d = V - Vm),

    alpha^2 f - gamma V K f - R2 f = -dV x/2 + d,     int f = 0,
    K f(x) = int f(t) k(t - x) dt,  k(s) = 1 / (s sqrt(1 + s^2/eps^2)) = 1/s - R1(s),

is solved for the departure phi = f - f0 from the gamma = 0 solution
``f0 = -dV sinh(x/alpha) / (2 alpha^2 sinh(1/alpha))`` (which satisfies
``alpha^2 f0 - R2 f0 = -dV x/2`` exactly):

    alpha^2 phi - gamma V K phi - R2 phi = d + gamma V K f0,   int phi = 0,

so every term is O(gamma) at small gamma and d keeps its relative accuracy
down to gamma = 1e-8 (no O(1/alpha^2) solution whose mean is taken). At
gamma = inf the equation divided by gamma, ``K (V f~) = dV x/2 - d``, is linear
in (V f~, d): d does not depend on Vm.

Operators on a panel [a, b] (local coordinate, p Gauss nodes):

* the Cauchy part 1/s by exact product integration: for a target in the
  panel or just outside it the singularity is subtracted, ``ell_j(s) -
  ell_j(y)`` divided by ``s - y`` being a polynomial that the panel's own rule
  integrates exactly, plus ``ell_j(y) log|(b - y)/(a - y)|``; farther away an
  upsampled Gauss rule;
* R1 (analytic, branch points at ``t = x +- i eps``) by the panel's rule, an
  upsampled one, or, when the branch points are close to the panel, a rule
  subdivided geometrically toward them (scale eps);
* R2 (``int_-1^x (x - t) f dt + (x + 1)/2 int t f``) exactly on the panels
  (partial panel: Gauss on [a, y]);
* below ``h`` the traction is continued as ``c d^beta`` with the edge
  exponent (beta = -theta at the trailing edge, +theta at the front; tan(pi
  theta) = pi gamma V / alpha^2), c from the node nearest the edge.

Convergence is checked by changing ``sigma``, ``p`` and ``h`` (see
``make_crawling_reference.py``, which stores the spread).
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy import special

logger = logging.getLogger(__name__)

__all__ = ["Mesh", "NystromOperators", "departure"]


@functools.lru_cache(maxsize=16)
def _legendre_rule(p: int):
    g, w = np.polynomial.legendre.leggauss(p)
    return g, w


def _legendre_values(n: int, x: np.ndarray) -> np.ndarray:
    """P_k(x) for k < n, shape (n, x.size)."""
    x = np.asarray(x, dtype=float).ravel()
    P = np.empty((n, x.size))
    P[0] = 1.0
    if n > 1:
        P[1] = x
    for k in range(1, n - 1):
        P[k + 1] = ((2 * k + 1) * x * P[k] - k * P[k - 1]) / (k + 1)
    return P


@functools.lru_cache(maxsize=16)
def _coef(p: int) -> np.ndarray:
    """Legendre coefficients of the Lagrange basis of the p Gauss nodes: ell_j = sum_n coef[n, j] P_n."""
    g, w = _legendre_rule(p)
    n = np.arange(p)
    return (2 * n[:, None] + 1) / 2 * _legendre_values(p, g) * w[None, :]


def lagrange(p: int, y: np.ndarray) -> np.ndarray:
    """ell_j(y) of the p Gauss-Legendre nodes, shape (y.size, p) (via the Legendre expansion: stable)."""
    return _legendre_values(p, y).T @ _coef(p)


@functools.lru_cache(maxsize=16)
def _panel_tables(p: int):
    """Scale-free tables on [-1, 1]: nodes, weights, the same-panel Cauchy matrix and the
    partial double-integral matrix."""
    g, w = _legendre_rule(p)
    n = np.arange(p)
    P = _legendre_values(p, g)
    dP = np.zeros_like(P)
    dP[1:] = n[1:, None] * (P[:-1] - g[None, :] * P[1:]) / (1 - g * g)[None, :]  # (1-x^2) P_n' = n (P_{n-1} - x P_n)
    D = dP.T @ _coef(p)  # D[k, j] = ell_j'(g_k)
    # S[k, j] = PV int ell_j(s) / (s - g_k) ds: the divided difference (ell_j(s) - ell_j(g_k)) / (s - g_k)
    # is a polynomial of degree p - 2 (the rule is exact), plus ell_j(g_k) log((1 - g_k)/(1 + g_k))
    diff = g[None, :] - g[:, None]  # [k, j] = g_j - g_k
    np.fill_diagonal(diff, np.inf)
    inv = w[None, :] / diff  # w_j / (g_j - g_k), 0 on the diagonal
    S = inv + w[:, None] * D
    S[np.diag_indices(p)] += np.log((1 - g) / (1 + g)) - inv.sum(axis=1)
    # partial double integral: I[k, j] = int_-1^{g_k} (g_k - s) ell_j(s) ds (Gauss on [-1, g_k], exact)
    I = np.empty((p, p))
    for k in range(p):
        half = (g[k] + 1) / 2
        z = -1 + half * (g + 1)
        I[k] = (half * w * (g[k] - z)) @ lagrange(p, z)
    return g, w, S, I


@dataclass(frozen=True)
class Mesh:
    """Panels of one half (distance d from its edge in [h, 1]); both halves are mirror images.

    Parameters
    ----------
    sigma : float
        Ratio of consecutive panel bounds toward the edge.
    p : int
        Gauss-Legendre nodes per panel.
    h : float
        Innermost panel bound (below it: the ``c d^beta`` continuation).
    top : int
        Number of equal panels the top level [sigma, 1] is split into.
    """

    sigma: float = 0.35
    p: int = 24
    h: float = 1e-20
    top: int = 1

    def bounds(self) -> np.ndarray:
        levels = int(math.ceil(math.log(self.h) / math.log(self.sigma)))
        inner = self.sigma ** np.arange(levels, 0, -1)
        inner[0] = self.h
        top = np.linspace(self.sigma, 1.0, self.top + 1)
        return np.concatenate((inner, top[1:]))


class NystromOperators:
    """The V-independent matrices (Cauchy part, R1 part, R2, integration weights) at one eps.

    Nodes: the left half (distances d from x = -1) then the right half
    (distances from x = +1), each ordered from the edge inward.
    """

    def __init__(self, epsilon: float, mesh: Mesh = Mesh()):
        self.eps, self.mesh = float(epsilon), mesh
        p = mesh.p
        b = mesh.bounds()
        self.lo, self.hi = b[:-1], b[1:]
        g, w, _, _ = _panel_tables(p)
        half = (self.hi - self.lo) / 2
        d = (self.lo[:, None] + half[:, None] * (g + 1)).ravel()
        wd = (half[:, None] * w).ravel()
        self.n_half = d.size
        self.d = np.concatenate((d, d))  # distance from the own edge
        self.side = np.concatenate((np.zeros(d.size, int), np.ones(d.size, int)))  # 0 left, 1 right
        self.w = np.concatenate((wd, wd))
        self.x = np.where(self.side == 0, -1 + self.d, 1 - self.d)
        self.cauchy = self._assemble(self._cauchy_block)
        self.r1 = self._assemble(self._r1_block)
        self.r2 = self._r2()

    # -- kernels ----------------------------------------------------------
    def _target_in_frame(self, frame: int) -> np.ndarray:
        """Every target's distance from the edge of half ``frame``."""
        return np.where(self.side == frame, self.d, 2 - self.d)

    def _assemble(self, block) -> np.ndarray:
        """M[i, j] = s_F int_P ell_j(d) kernel(d - y_i) dd over every panel of both halves."""
        n, p = self.n_half, self.mesh.p
        M = np.zeros((2 * n, 2 * n))
        for frame, sign in ((0, 1.0), (1, -1.0)):
            y = self._target_in_frame(frame)
            for k, (a, b) in enumerate(zip(self.lo, self.hi)):
                cols = slice(frame * n + k * p, frame * n + (k + 1) * p)
                own = (self.side == frame) & ((np.arange(2 * n) % n) // p == k)
                M[:, cols] = sign * block(a, b, y, own)
        return M

    def _cauchy_block(self, a: float, b: float, y: np.ndarray, own: np.ndarray) -> np.ndarray:
        """int_a^b ell_j(d) / (d - y) dd (scale-free in the normalised Y)."""
        p = self.mesh.p
        g, w, S, _ = _panel_tables(p)
        Y = (2 * y - a - b) / (b - a)
        out = np.empty((y.size, p))
        out[own] = S
        near = ~own & (np.abs(Y) <= 1.05)
        if near.any():
            Yn = Y[near]
            L = lagrange(p, Yn)
            q = np.sum(w[None, :] / (g[None, :] - Yn[:, None]), axis=1)
            out[near] = w[None, :] / (g[None, :] - Yn[:, None]) + L * (np.log(np.abs((1 - Yn) / (1 + Yn))) - q)[:, None]
        mid = ~own & ~near & (np.abs(Y) <= 3.0)
        if mid.any():
            G, GW = _legendre_rule(96)
            out[mid] = (GW[None, :] / (G[None, :] - Y[mid, None])) @ lagrange(p, G)
        far = ~own & (np.abs(Y) > 3.0)
        out[far] = w[None, :] / (g[None, :] - Y[far, None])
        return out

    def _r1_block(self, a: float, b: float, y: np.ndarray, own: np.ndarray) -> np.ndarray:
        """int_a^b ell_j(d) R1(d - y) dd (R1 odd, branch points at d = y +- i eps)."""
        p, eps = self.mesh.p, self.eps
        g, w = _legendre_rule(p)
        hw = (b - a) / 2
        z = (y - (a + b) / 2) / hw + 1j * eps / hw
        rho = np.abs(z + np.sqrt(z - 1) * np.sqrt(z + 1))
        rho = np.maximum(rho, 1 / rho)
        out = np.empty((y.size, p))
        plain = rho > 6.0  # error ~ rho^-(2p - p) < 1e-18
        s = hw * (g + 1) + a
        out[plain] = hw * w[None, :] * r1(s[None, :] - y[plain, None], eps)
        up = ~plain & (rho > 1.35)  # 96 nodes: rho^-(192 - p) < 1e-20
        if up.any():
            G, GW = _legendre_rule(96)
            S_ = hw * (G + 1) + a
            out[up] = (hw * GW[None, :] * r1(S_[None, :] - y[up, None], eps)) @ lagrange(p, G)
        for i in np.flatnonzero(~plain & ~up):
            t, wt = _graded_toward(a, b, y[i], eps)
            out[i] = (wt * r1(t - y[i], eps)) @ lagrange(p, (2 * t - a - b) / (b - a))
        return out

    def _r2(self) -> np.ndarray:
        """R2 f (x) = int_-1^x (x - t) f dt + (x + 1)/2 int t f dt on the nodes."""
        n, p = self.n_half, self.mesh.p
        _, _, _, I = _panel_tables(p)
        J = np.zeros((n, n))  # int_0^{d_x} (d_x - s) f ds within one half
        dd = self.d[:n]
        for k, (a, b) in enumerate(zip(self.lo, self.hi)):
            rows = slice(k * p, (k + 1) * p)
            cols = slice(k * p, (k + 1) * p)
            J[rows, cols] = ((b - a) / 2) ** 2 * I
            below = slice(0, k * p)
            J[rows, below] = (dd[rows, None] - dd[None, below]) * self.w[None, below]
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = J
        x_r = self.x[n:]
        t = self.x
        M[n:, :] = x_r[:, None] * self.w[None, :] - (t * self.w)[None, :]
        M[n:, n:] += J  # int_x^1 (x - t) f = -int_0^{d'} (d' - s) f ds
        M += ((self.x + 1) / 2)[:, None] * (t * self.w)[None, :]
        return M

    # -- continuation below h ---------------------------------------------
    def tail_columns(self, beta_left: float, beta_right: float, cauchy_only: bool = False):
        """Corrections (K, R2, integral weight) for f = c d^beta below h, c = f(innermost node) / d_1^beta.

        Returns ``(cols_K, cols_R2, w_tail)``: ``cols_*`` of shape (2n, 2) to be
        added to the columns of the two innermost nodes, ``w_tail`` (2,).
        """
        n, h, eps = self.n_half, self.mesh.h, self.eps
        cols_K = np.zeros((2 * n, 2))
        cols_R2 = np.zeros((2 * n, 2))
        w_tail = np.zeros(2)
        for frame, (sign, beta) in enumerate(((1.0, beta_left), (-1.0, beta_right))):
            node = frame * n
            c = 1.0 / self.d[node] ** beta
            m0 = c * h ** (1 + beta) / (1 + beta)  # int_0^h c s^beta
            m1 = c * h ** (2 + beta) / (2 + beta)  # int_0^h c s^(beta+1)
            y = self._target_in_frame(frame)
            cauchy = -m0 / y * special.hyp2f1(1.0, 1 + beta, 2 + beta, h / y)
            if cauchy_only:
                cols_K[:, frame] = sign * cauchy
                continue
            cols_K[:, frame] = sign * (cauchy - m0 * r1(m1 / m0 - y, eps))
            t_int = m1 - m0 if frame == 0 else m0 - m1  # int t f over the tail (t = -1 + s or 1 - s)
            same = self.side == frame
            part = np.where(same, y * m0 - m1, 0.0)
            if frame == 0:  # left targets: int_-1^x; right targets: x F0 - F1 + (their own J)
                r2 = part + np.where(same, 0.0, self.x * m0 - t_int)
            else:
                r2 = np.where(same, self.x * m0 - t_int + part, 0.0)
            cols_R2[:, frame] = r2 + (self.x + 1) / 2 * t_int
            w_tail[frame] = m0
        if cauchy_only:
            return cols_K
        return cols_K, cols_R2, w_tail


def r1(s: np.ndarray, eps: float) -> np.ndarray:
    """R1(s) = (s/eps^2) / (1 + q^2 + sqrt(1 + q^2)), q = s/eps."""
    q2 = (s / eps) ** 2
    return (s / eps**2) / (1.0 + q2 + np.sqrt(1.0 + q2))


def _graded_toward(a: float, b: float, y: float, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Composite 24-point Gauss rule on [a, b], panels doubling away from the point nearest y (scale eps)."""
    c = min(max(y, a), b)
    h0 = max(eps / 4, 1e-300)
    cuts = [a, b, c]
    for sgn in (1, -1):
        r = h0
        while True:
            t = c + sgn * r
            if not (a < t < b):
                break
            cuts.append(t)
            r *= 2
    br = np.unique(np.array(cuts))
    G, GW = _legendre_rule(24)
    lo, hi = br[:-1, None], br[1:, None]
    t = (lo + (hi - lo) / 2 * (G + 1)).ravel()
    wt = ((hi - lo) / 2 * GW).ravel()
    return t, wt


def static_traction(alpha: float, delta_v: float, side: np.ndarray, d: np.ndarray) -> np.ndarray:
    """f0 = -dV sinh(x/alpha) / (2 alpha^2 sinh(1/alpha)) at x = -1 + d (left) or 1 - d (right), overflow-free."""
    ratio = np.exp(-d / alpha) * -np.expm1(-2 * (1 - d) / alpha) / -math.expm1(-2 / alpha)  # sinh((1-d)/a)/sinh(1/a)
    return np.where(side == 0, 1.0, -1.0) * delta_v / (2 * alpha**2) * ratio


def _edge_weight(ops: NystromOperators, th: float) -> tuple[np.ndarray, np.ndarray]:
    """w = ((1 - x)/(1 + x))^theta at the nodes and 1 - w (from expm1: no cancellation at small theta)."""
    onep = np.where(ops.side == 0, ops.d, 2 - ops.d)
    onem = np.where(ops.side == 0, 2 - ops.d, ops.d)
    lw = th * np.log(onem / onep)
    return np.exp(lw), -np.expm1(lw)


def _with_tails(M: np.ndarray, cols: np.ndarray, scale: float = 1.0) -> np.ndarray:
    out = M.copy()
    out[:, [0, M.shape[0] // 2]] += scale * cols
    return out


def _dominant_inverse(ops: NystromOperators, a2: float, g_v: float, th: float) -> np.ndarray:
    """Discrete inverse of L = alpha^2 - gamma V C in the class of w (Carleman):

    L^-1 r = (alpha^2 r + gamma V w C(r / w)) / rho^2, rho^2 = alpha^4 + (pi gamma V)^2;
    r / w has the mirrored exponents (+theta at x = -1, -theta at x = +1).
    Applying this (not inverting the Nystrom L) keeps the system well conditioned: the
    Nystrom L is nearly singular when theta -> 1/2 (x / sqrt(1 - x^2), outside the class,
    is almost in its null space on a mesh graded to 1e-20).
    """
    w, _ = _edge_weight(ops, th)
    n = ops.x.size
    c_mirror = ops.tail_columns(th, -th, cauchy_only=True)
    C = _with_tails(ops.cauchy, c_mirror)
    rho2 = a2 * a2 + (math.pi * g_v) ** 2
    return (a2 * np.eye(n) + g_v * (w[:, None] * C / w[None, :])) / rho2


def departure(
    ops: NystromOperators,
    alpha: float,
    gamma: float,
    delta_v: float,
    vm: float,
    *,
    tol: float = 1e-15,
    departure_form: bool = True,
) -> float:
    """V - Vm of the traveling wave (secant on the bordered system's d(V)).

    ``departure_form``: solve for phi = f - w f0 (needed at small gamma V / alpha^2, where V - Vm
    is O(gamma) of an O(1/alpha^2) traction); else for f itself (the two agree where both apply).
    """
    n = ops.x.size
    inf = math.isinf(gamma)
    a2 = 0.0 if inf else alpha**2
    f0 = None if inf else static_traction(alpha, delta_v, ops.side, ops.d)

    def solve(dep: float) -> float:
        V = vm + dep
        g_v = V if inf else gamma * V
        th = math.atan2(math.pi * g_v, a2) / math.pi
        cK, cR, wt = ops.tail_columns(-th, th)
        K = _with_tails(ops.cauchy - ops.r1, cK)
        r1 = _with_tails(ops.cauchy, ops.tail_columns(-th, th, cauchy_only=True)) - K  # K = C - r1
        R2 = _with_tails(ops.r2, cR)
        # a2 f - g_v K f - R2 f = L f - M f with L = a2 - g_v C (inverted exactly), M = R2 - g_v r1
        M = -g_v * r1 if inf else R2 - g_v * r1
        Linv = _dominant_inverse(ops, a2, g_v, th)
        if inf or not departure_form:
            src = -delta_v * ops.x / 2  # unknown f itself
        else:
            w, one_minus_w = _edge_weight(ops, th)
            u = one_minus_w * f0
            src = a2 * u - R2 @ u + g_v * (K @ (w * f0))
        wint = ops.w.copy()
        wint[[0, n // 2]] += wt
        B = np.zeros((n + 1, n + 1))
        B[:n, :n] = np.eye(n) - Linv @ M
        B[:n, n] = -Linv @ np.ones(n)
        B[n, :n] = wint
        rhs = np.concatenate((Linv @ src, [0.0]))
        if not inf and departure_form:
            rhs[n] = wint @ u  # int phi = int f - int w f0 = int (1 - w) f0 (int f0 = 0 exactly)
        return float(np.linalg.solve(B, rhs)[n])  # rows near the edges carry w ~ d^-theta: rcond is row scale

    # secant on G(d) = solve(d) - d (the fixed point d = solve(d) contracts only at small gamma);
    # G is computed with a rounding noise (~1e-11 of d at theta ~ 0.47): stop once two steps in a
    # row fail to halve |G| and return the best point's d + G
    d0 = delta_v / 4 if inf else 0.0
    g0 = solve(d0) - d0
    if inf:
        return d0 + g0  # linear in (V f~, d): exact in one step
    best, stalls = (abs(g0), d0 + g0), 0
    d1 = d0 + g0
    for _ in range(40):
        g1 = solve(d1) - d1
        logger.debug("secant: d = %.17g, G = %.3e", d1, g1)
        stalls = stalls + 1 if abs(g1) > abs(g0) / 2 else 0
        if abs(g1) < best[0]:
            best = (abs(g1), d1 + g1)
        if abs(g1) <= tol * abs(d1) or g1 == g0 or stalls >= 2:
            return best[1]
        d0, g0, d1 = d1, g1, d1 - g1 * (d1 - d0) / (g1 - g0)
    raise ArithmeticError(f"Nystrom reference: the secant on V did not converge (last step {g1:.2e})")
