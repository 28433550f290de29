"""Traveling waves of an active gel crawling on a compliant track.

The cell is a viscous contractile gel of fixed length (polymerisation ``v+`` at
the front, depolymerisation ``v-`` at the back) coupled to the substrate by the
viscous contact law ``T = xi (v - v_s)``. In the paper's non-dimensional form
(lengths by L/2, stresses by chi c0, times by eta/(chi c0)) a traveling wave of
speed ``V`` has the traction ``f(x)`` on ``x in [-1, 1]`` solving

    alpha^2 f - gamma V PV int f(x')/(x'-x) dx' - int R(x, x') f(x') dx'
        = -dV x / 2 + V - Vm,                       int f dx = 0,

with ``R = gamma V R1 + R2`` (R1 the regular part of the elastic kernel, R2 the
Green function of d^2/dx^2 with the flow's boundary conditions).

Method (see ``docs/crawling.md``)
---------------------------------
Near the edges the dominant operator ``alpha^2 f - gamma V PV int`` forces
``f ~ (1 - x)^theta (1 + x)^-theta`` with ``tan(pi theta) = pi gamma V /
alpha^2``: the trailing-edge exponent is 1/2 only when ``gamma V >>
alpha^2``. We expand ``f = w(x) sum c_n P_n^(theta, -theta)(x)`` with that
very weight; the dominant operator then maps each mode exactly onto
``rho P_n^(-theta, theta)`` (``rho = sqrt(alpha^4 + (pi gamma V)^2)``), the R2
(kinked Heaviside) part is integrated in closed form through the Jacobi
antiderivative identities, and only the analytic R1 part uses Gauss-Jacobi
quadrature. The problem is linear in ``f`` at fixed ``V``; ``V`` is the root
of ``c_0(V)`` (``int f = c_0 h_0``), found through the pole-free function
``det A_0(V)`` (Cramer: ``c_0 = det A_0 / det A``, so the poles of ``c_0`` where
``A`` is singular are not sign changes of ``det A_0``), bracketed then polished.

The convergence is algebraic (about N^-6 for V, against N^-3.5 with the
paper's fixed square-root weight): the R2 term produces resonant
``(1+x)^(2-theta) log(1+x)`` terms at the edges that no Jacobi weight absorbs.
Round-off limits V to about 1e-12. Details, checks and measurements:
``docs/crawling.md``.

All functions are pure; results are small frozen dataclasses.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy import integrate, optimize, special

from ..errors import AnalysisError, InputError

logger = logging.getLogger(__name__)

__all__ = [
    "CrawlingParameters",
    "DimensionalParameters",
    "TravelingWave",
    "VelocityCurve",
    "phi",
    "phi_plane_strain",
    "phi_plane_stress",
    "trailing_edge_exponent",
    "solve_traveling_wave",
    "solve_gamma_infinity",
    "velocity_curve",
    "small_gamma_slope",
    "small_gamma_slope_asymptotes",
    "static_traction",
    "solve_exponential_kernel",
    "exponential_velocity_curve",
    "exponential_kernel_amplitude",
    "BranchSearch",
    "find_motile_branches",
]


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CrawlingParameters:
    """Non-dimensional parameters of the crawling model.

    Attributes
    ----------
    epsilon : float
        Track aspect ratio 2 delta / L (> 0).
    alpha : float
        Hydrodynamic length over cell length, sqrt(4 eta h / (xi L^2)) (> 0).
    gamma : float
        Substrate softness 3 h chi c0 / (pi L E_s) (>= 0; ``math.inf`` for the
        gamma -> infinity limit).
    delta_v : float
        Turnover asymmetry (v+ - v-) in units of chi c0 L / (2 eta).
    vm : float
        Mean turnover (v+ + v-) / 2 in the same units.
    """

    epsilon: float = 0.2
    alpha: float = 0.1
    gamma: float = 0.02
    delta_v: float = 1.0
    vm: float = 1.5

    def __post_init__(self) -> None:
        for name in ("epsilon", "alpha"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise InputError(f"crawling parameter {name} must be a finite positive number, got {val!r}")
        if not (self.gamma >= 0) or np.isnan(self.gamma):
            raise InputError(f"crawling parameter gamma must be >= 0 (or inf), got {self.gamma!r}")
        for name in ("delta_v", "vm"):
            val = getattr(self, name)
            if not np.isfinite(val):
                raise InputError(f"crawling parameter {name} must be finite, got {val!r}")

    def replace(self, **changes: float) -> "CrawlingParameters":
        """Copy with some parameters changed."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class DimensionalParameters:
    """Dimensional parameters; defaults are the paper's Table 1.

    Attributes
    ----------
    eta_kpa_s : float
        Cytoskeleton viscosity eta (kPa s).
    contractility_kpa : float
        Contractile stress chi c0 (kPa).
    xi_kpa_s_per_um : float
        Friction coefficient xi (kPa s / um).
    height_um : float
        Lamellipod height h (um).
    length_um : float
        Cell length L (um).
    v_plus_um_per_s, v_minus_um_per_s : float
        Polymerisation velocity at the front and depolymerisation velocity at
        the back (um/s), entering the front laws dl+/dt = v(l+) + v+ and
        dl-/dt = v(l-) + v-.  Table 1 gives 0.2 um/s for both, i.e. dV = 0
        (pure treadmilling).
    young_modulus_kpa : float
        Substrate Young modulus E_s (kPa).
    track_width_um : float
        Track width delta (um).
    """

    eta_kpa_s: float = 100.0
    contractility_kpa: float = 1.0
    xi_kpa_s_per_um: float = 10.0
    height_um: float = 1.0
    length_um: float = 50.0
    v_plus_um_per_s: float = 0.2
    v_minus_um_per_s: float = 0.2
    young_modulus_kpa: float = 10.0
    track_width_um: float = 5.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if not np.isfinite(val):
                raise InputError(f"dimensional parameter {f.name} must be finite, got {val!r}")
            if not f.name.startswith("v_") and val <= 0:
                raise InputError(f"dimensional parameter {f.name} must be positive, got {val!r}")

    @property
    def length_scale_um(self) -> float:
        """L/2 (um): unit of x and of the displacement u."""
        return self.length_um / 2

    @property
    def time_scale_s(self) -> float:
        """eta / (chi c0) (s)."""
        return self.eta_kpa_s / self.contractility_kpa

    @property
    def velocity_scale_um_per_s(self) -> float:
        """chi c0 L / (2 eta) (um/s): unit of V and of the actin flow."""
        return self.length_scale_um / self.time_scale_s

    @property
    def traction_scale_kpa(self) -> float:
        """Traction of unit f (kPa): T = (2 h chi c0 / L) f."""
        return 2 * self.height_um * self.contractility_kpa / self.length_um

    def to_dimensionless(self) -> CrawlingParameters:
        """The non-dimensional parameters (epsilon, alpha, gamma, dV, Vm)."""
        L, h = self.length_um, self.height_um
        vs = self.velocity_scale_um_per_s
        return CrawlingParameters(
            epsilon=2 * self.track_width_um / L,
            alpha=math.sqrt(4 * self.eta_kpa_s * h / (self.xi_kpa_s_per_um * L**2)),
            gamma=3 * h * self.contractility_kpa / (math.pi * L * self.young_modulus_kpa),
            delta_v=(self.v_plus_um_per_s - self.v_minus_um_per_s) / vs,
            vm=(self.v_plus_um_per_s + self.v_minus_um_per_s) / 2 / vs,
        )


# ---------------------------------------------------------------------------
# Kernels
# ---------------------------------------------------------------------------


def phi(x: np.ndarray) -> np.ndarray:
    """Non-dimensional thin-track kernel Phi(x) = arcsch(|x|) (E_s = 3/(2 pi))."""
    ax = np.abs(np.asarray(x, dtype=float))
    with np.errstate(divide="ignore"):
        # log(1 + sqrt(1 + x^2)) - log|x|, written to stay accurate for large |x|
        return np.where(ax > 1e-300, np.arcsinh(1.0 / np.where(ax > 0, ax, 1.0)), np.inf)


def phi_plane_strain(x: np.ndarray) -> np.ndarray:
    """Small-|x| limit of :func:`phi`: -log(|x|/2)."""
    return -np.log(np.abs(np.asarray(x, dtype=float)) / 2)


def phi_plane_stress(x: np.ndarray) -> np.ndarray:
    """Large-|x| limit of :func:`phi`: 1/|x|."""
    return 1.0 / np.abs(np.asarray(x, dtype=float))


def _phi_scaled(s: np.ndarray, eps: float) -> np.ndarray:
    """Phi(s / eps) = arcsinh(eps / |s|), 0 at s = 0.

    Zero at s = 0: only quadrature nodes that round onto the (integrable) log
    singularity reach it, and their weights are below 1e-16.
    """
    s = np.abs(s)
    pos = s > 0
    with np.errstate(over="ignore"):
        val = np.arcsinh(eps / np.where(pos, s, 1.0))
    return np.where(pos, val, 0.0)


def _r1(s: np.ndarray, eps: float) -> np.ndarray:
    """Regular part R1(s) of d/dx Phi((x - x')/eps) + 1/(x - x'), s = x - x'."""
    q2 = (s / eps) ** 2
    return (s / eps**2) / (1.0 + q2 + np.sqrt(1.0 + q2))


# ---------------------------------------------------------------------------
# Jacobi polynomials
# ---------------------------------------------------------------------------


def _jacobi_table(n: int, a: float, b: float, x: np.ndarray) -> np.ndarray:
    """P_k^(a, b)(x) for k < n, shape (n, x.size), by the three-term recurrence."""
    x = np.asarray(x, dtype=float).ravel()
    P = np.empty((n, x.size))
    if n == 0:
        return P
    P[0] = 1.0
    if n > 1:
        P[1] = (a + 1) + (a + b + 2) * (x - 1) / 2
    if n > 2:
        k = np.arange(2, n, dtype=float)
        c = 2 * k + a + b
        den = 2 * k * (k + a + b) * (c - 2)
        A1 = (c - 1) * c * (c - 2) / den
        B1 = (c - 1) * (a * a - b * b) / den
        C1 = 2 * (k + a - 1) * (k + b - 1) * c / den
        for j in range(2, n):
            P[j] = (A1[j - 2] * x + B1[j - 2]) * P[j - 1] - C1[j - 2] * P[j - 2]
    return P


def _jacobi_sum(coef: np.ndarray, a: float, b: float, x: np.ndarray) -> np.ndarray:
    """sum_k coef[k] P_k^(a, b)(x) with O(x.size) memory."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    n = len(coef)
    if n == 0:
        return out
    p0 = np.ones_like(x)
    out += coef[0] * p0
    if n == 1:
        return out
    p1 = (a + 1) + (a + b + 2) * (x - 1) / 2
    out += coef[1] * p1
    for k in range(2, n):
        c = 2 * k + a + b
        p0, p1 = p1, ((c - 1) * (c * (c - 2) * x + a * a - b * b) * p1
                      - 2 * (k + a - 1) * (k + b - 1) * c * p0) / (2 * k * (k + a + b) * (c - 2))
        out += coef[k] * p1
    return out


def _jacobi_norms(n: int, theta: float) -> np.ndarray:
    """h_k = int (1-x)^theta (1+x)^-theta (P_k^(theta,-theta))^2 dx, k < n."""
    k = np.arange(n, dtype=float)
    lg = special.gammaln(k + 1 + theta) + special.gammaln(k + 1 - theta) - 2 * special.gammaln(k + 1)
    return 2.0 / (2 * k + 1) * np.exp(lg)


def _incomplete_beta(z: np.ndarray, p: float, q: float) -> np.ndarray:
    """Non-regularised B(z; p, q) = int_0^z s^(p-1) (1-s)^(q-1) ds."""
    return special.betainc(p, q, z) * special.beta(p, q)


def trailing_edge_exponent(gamma: float, velocity: float, alpha: float) -> float:
    """theta with tan(pi theta) = pi gamma V / alpha^2 (f ~ (1+x)^-theta at x = -1).

    ``gamma = inf`` gives sign(V)/2. theta lies in (-1/2, 1/2); for V < 0 the
    singular edge is the front x = 1.
    """
    if math.isinf(gamma):
        return 0.5 * math.copysign(1.0, velocity) if velocity != 0 else 0.0
    return math.atan2(math.pi * gamma * velocity, alpha**2) / math.pi


# ---------------------------------------------------------------------------
# Spectral discretisation at fixed V
# ---------------------------------------------------------------------------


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

    tl, wl = ref(30, near)   # [-1, x]: edge at 0, x at 1
    tr, wr = ref(near, 30)   # [x, 1]: x at 0, edge at 1
    Q = np.empty((n, n))
    for i, xi in enumerate(x):
        a, b = xi + 1, 1 - xi
        onep = np.concatenate((a * tl, a + b * tr))          # 1 + t, from exact offsets
        onem = np.concatenate((2 - a * tl, b * (1 - tr)))    # 1 - t
        t = onep - 1
        wts = np.concatenate((a * wl, b * wr))
        s_off = np.concatenate((a * (1 - tl), -b * tr))      # x - t
        wfun = onem**th * onep ** (-th)
        P = _jacobi_table(n, th, -th, t)
        Q[i] = P @ (wts * wfun * _r1(s_off, eps))
    return Q


def _make_grid(p: CrawlingParameters, n_modes: int | None, n_quad: int | None) -> _Grid:
    n = _auto_modes(p) if n_modes is None else int(n_modes)
    if n < 2:
        raise InputError(f"n_modes must be >= 2, got {n}")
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


def _antiderivatives2(n: int, theta: float, x: np.ndarray) -> np.ndarray:
    """D_k(x) = int_{-1}^x (x - t) w(t) P_k^(theta,-theta)(t) dt, exactly, shape (n, x.size)."""
    a, b = theta, -theta
    z = (1 + x) / 2
    D = np.empty((n, x.size))
    A0 = 2 * _incomplete_beta(z, 1 - theta, 1 + theta)
    B0 = 4 * _incomplete_beta(z, 2 - theta, 1 + theta) - A0  # int t w
    D[0] = x * A0 - B0
    if n > 1:
        D[1] = -4 * _incomplete_beta(z, 2 - theta, 2 + theta)
    if n > 2:
        w2 = (1 - x) ** (a + 2) * (1 + x) ** (b + 2)
        P = _jacobi_table(n - 2, a + 2, b + 2, x)
        k = np.arange(2, n)[:, None]
        D[2:] = w2 * P / (4 * k * (k - 1))
    return D


def _antiderivatives1(n: int, theta: float, x: np.ndarray) -> np.ndarray:
    """F_k(x) = int_{-1}^x w(t) P_k^(theta,-theta)(t) dt, exactly, shape (n, x.size)."""
    a, b = theta, -theta
    z = (1 + x) / 2
    F = np.empty((n, x.size))
    F[0] = 2 * _incomplete_beta(z, 1 - theta, 1 + theta)
    if n > 1:
        w1 = (1 - x) ** (a + 1) * (1 + x) ** (b + 1)
        P = _jacobi_table(n - 1, a + 1, b + 1, x)
        k = np.arange(1, n)[:, None]
        F[1:] = -w1 * P / (2 * k)
    return F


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
        t, wq = special.roots_jacobi(grid.n_quad, th, -th)
        P_all = _jacobi_table(n, th, -th, np.concatenate((t, x)))
        Pt, Px = P_all[:, :t.size], P_all[:, t.size:]
    else:
        Px = _jacobi_table(n, th, -th, x)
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
        h = _jacobi_norms(min(n, 2), th)
        m1 = np.zeros(n)  # int t w P_k: t = P_1 - theta P_0
        m1[0] = -th * h[0]
        if n > 1:
            m1[1] = h[1]
        A -= D.T + ((x + 1) / 2)[:, None] * m1[None, :]
    rhs = -p.delta_v * x / 2 + V - p.vm
    h0 = float(_jacobi_norms(1, th)[0])
    return _System(V, th, A, rhs, h0)


def _solve_coefficients(sys_: _System) -> np.ndarray:
    try:
        c = np.linalg.solve(sys_.A, sys_.rhs)
    except np.linalg.LinAlgError as exc:  # exactly singular: a pole of c_0(V)
        raise AnalysisError(f"traveling-wave operator is singular at V={sys_.V:.6g}") from exc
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
# Results
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TravelingWave:
    """A traveling wave: speed and profiles (non-dimensional).

    Attributes
    ----------
    V : float
        Crawling speed.
    params : CrawlingParameters
        Parameters of the wave.
    x : ndarray
        Grid inside the cell (-1 < x < 1) on which the profiles are tabulated.
    f : ndarray
        Traction f(x) on the cell (``gamma * f`` when gamma = inf, finite there).
    u : ndarray
        Substrate displacement on ``x``.
    v : ndarray
        Actin flow v_x(x) = v + v0 (the paper's v is ``v - v0``) on ``x``.
    x_out : ndarray
        Grid outside the cell (|x| > 1).
    u_out : ndarray
        Displacement on ``x_out`` (it decays to 0 at infinity).
    I : float
        Traction magnitude int |f| dx.
    W : float
        Work int f u dx.
    theta : float
        Trailing-edge exponent of the basis (f ~ (1+x)^-theta at x = -1).
    coefficients : ndarray
        c_n of f = (1-x)^theta (1+x)^-theta sum c_n P_n^(theta,-theta)(x).
    kernel : str
        "elastic" or "exponential".
    """

    V: float
    params: CrawlingParameters
    x: np.ndarray
    f: np.ndarray
    u: np.ndarray
    v: np.ndarray
    x_out: np.ndarray
    u_out: np.ndarray
    I: float
    W: float
    theta: float
    coefficients: np.ndarray = field(repr=False)
    kernel: str = "elastic"
    _eval_u: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False, compare=False)
    _eval_f: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False, compare=False)

    def traction(self, x: np.ndarray) -> np.ndarray:
        """Traction f at arbitrary points (0 outside the cell)."""
        return self._eval_f(np.asarray(x, dtype=float))

    def displacement(self, x: np.ndarray) -> np.ndarray:
        """Substrate displacement u at arbitrary points, on and off the cell."""
        return self._eval_u(np.asarray(x, dtype=float))

    def to_dict(self) -> dict:
        """Scalars as a JSON-ready dict."""
        d = dataclasses.asdict(self.params)
        d.update(V=self.V, I=self.I, W=self.W, theta=self.theta, kernel=self.kernel)
        return d


# ---------------------------------------------------------------------------
# Evaluation of profiles from the spectral coefficients
# ---------------------------------------------------------------------------


def _gauss_legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(order)


def _graded_rule(a: float, b: float, sigma: float = 0.3, levels: int = 30,
                 order: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss rule on [a, b] graded geometrically toward both ends.

    Exponentially convergent for integrands with algebraic or logarithmic
    end-point singularities and for near-singularities at any distance.
    """
    h = (b - a) / 2
    r = sigma ** np.arange(levels, 0, -1)  # small -> large
    left = np.concatenate(([a], a + h * r, [a + h]))
    right = np.concatenate((b - h * r[::-1], [b]))
    br = np.concatenate((left, right))
    lo, hi = br[:-1], br[1:]
    keep = hi > lo
    lo, hi = lo[keep], hi[keep]
    g, gw = _gauss_legendre(order)
    half = (hi - lo)[:, None] / 2
    nodes = (lo[:, None] + half * (g[None, :] + 1)).ravel()
    weights = (half * gw[None, :]).ravel()
    return nodes, weights


def _make_traction(theta: float, coef: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        inside = np.abs(x) < 1
        out = np.zeros_like(x)
        xi = x[inside]
        out[inside] = (1 - xi) ** theta * (1 + xi) ** (-theta) * _jacobi_sum(coef, theta, -theta, xi)
        return out
    return f


def _log_potential(traction: Callable[[np.ndarray], np.ndarray], x: np.ndarray, eps: float,
                   chunk: int = 32) -> np.ndarray:
    """int_{-1}^1 Phi((x - t)/eps) f(t) dt for arbitrary x (graded quadrature).

    Inside the cell the integral is split at t = x (log singularity); every
    piece uses a rule graded toward both of its ends, which also resolves the
    scale eps of Phi and the algebraic edge singularities of f.
    """
    x = np.asarray(x, dtype=float).ravel()
    out = np.empty_like(x)
    ref_t, ref_w = _graded_rule(0.0, 1.0)
    full_t, full_w = _graded_rule(-1.0, 1.0)
    inside = (x > -1) & (x < 1)
    xi = x[inside]
    res = np.empty(xi.size)
    for s in range(0, xi.size, chunk):
        xs = xi[s:s + chunk, None]
        T = np.concatenate((-1 + (xs + 1) * ref_t, xs + (1 - xs) * ref_t), axis=1)
        Wt = np.concatenate(((xs + 1) * ref_w, (1 - xs) * ref_w), axis=1)
        # offsets x - t from the rule itself: forming x - T would round the
        # nodes closest to x onto x (log singularity evaluated at 0)
        S = np.concatenate(((xs + 1) * (1 - ref_t), -(1 - xs) * ref_t), axis=1)
        vals = traction(T.ravel()).reshape(T.shape)
        res[s:s + chunk] = np.sum(Wt * _phi_scaled(S, eps) * vals, axis=1)
    out[inside] = res
    xo = x[~inside]
    if xo.size:
        fv = traction(full_t)
        out[~inside] = (_phi_scaled(xo[:, None] - full_t[None, :], eps) * (full_w * fv)[None, :]).sum(axis=1)
    return out


def _abs_integral(theta: float, coef: np.ndarray) -> float:
    """I = int |f| exactly: antiderivative between the sign changes of f."""
    n = len(coef)
    xs = -np.cos(np.linspace(0, np.pi, 2 * n + 41))[1:-1]
    pv = _jacobi_sum(coef, theta, -theta, xs)
    idx = np.nonzero(np.sign(pv[:-1]) * np.sign(pv[1:]) < 0)[0]
    roots = np.empty(0)
    if idx.size:
        # I is stationary in the zero locations (|f| vanishes there): linear
        # interpolation (error ~h^2) plus two secant steps is ample
        a, b = xs[idx], xs[idx + 1]
        fa, fb = pv[idx], pv[idx + 1]
        z = (a * fb - b * fa) / (fb - fa)
        for _ in range(2):
            fz = _jacobi_sum(coef, theta, -theta, z)
            left = np.sign(fz) == np.sign(fa)
            a, fa = np.where(left, z, a), np.where(left, fz, fa)
            b, fb = np.where(left, b, z), np.where(left, fb, fz)
            z = np.where(fz == 0, z, (a * fb - b * fa) / (fb - fa))
        roots = z
    pts = np.concatenate(([-1.0], np.sort(roots), [1.0]))
    F = coef @ _antiderivatives1(n, theta, pts)
    return float(np.sum(np.abs(np.diff(F))))


def _actin_flow(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray,
                x: np.ndarray) -> np.ndarray:
    """v_x(x) = V - Vm - dV x/2 + int R2 f (exact antiderivatives)."""
    n = len(coef)
    D = _antiderivatives2(n, theta, x)
    h = _jacobi_norms(min(n, 2), theta)
    m1 = -theta * h[0] * coef[0] + (h[1] * coef[1] if n > 1 else 0.0)
    return V - p.vm - p.delta_v * x / 2 + coef @ D + (x + 1) / 2 * m1


def _build_wave(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray,
                n_profile: int, profiles: bool) -> TravelingWave:
    traction = _make_traction(theta, coef)
    gam = 1.0 if math.isinf(p.gamma) else p.gamma
    eps = p.epsilon

    def disp(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return gam * _log_potential(traction, x.ravel(), eps).reshape(x.shape)

    k = np.arange(n_profile)
    x = -np.cos(np.pi * (k + 0.5) / n_profile)
    f = traction(x)
    if math.isinf(p.gamma):
        # gamma = inf: d^2 v_x/dx^2 = f = f~/gamma -> 0, v_x linear with the BCs
        v = V - p.vm - p.delta_v * x / 2
    else:
        v = _actin_flow(p, V, theta, coef, x)
    I = _abs_integral(theta, coef)
    if profiles:
        u = disp(x)
        x_out = np.concatenate((np.linspace(-3.0, -1.0 - 1e-6, 40), np.linspace(1.0 + 1e-6, 3.0, 40)))
        u_out = disp(x_out)
        W = _work_auto(p, V, theta, coef)
    else:
        u = np.full_like(x, np.nan)
        x_out = np.empty(0)
        u_out = np.empty(0)
        W = float("nan")
    return TravelingWave(V=float(V), params=p, x=x, f=f, u=u, v=v, x_out=x_out, u_out=u_out,
                         I=I, W=W, theta=float(theta), coefficients=coef, kernel="elastic",
                         _eval_u=disp, _eval_f=traction)


def _work_by_parts(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray) -> float:
    """W = int f u = -int F u' with F = int_-1^x f and V u' = alpha^2 f - v_x.

    Closed-form integrand (no inner quadrature): fast, and accurate while
    |gamma V| is not tiny (the difference alpha^2 f - v_x is O(gamma V)).
    """
    x, wt = _graded_rule(-1.0, 1.0)
    F = coef @ _antiderivatives1(len(coef), theta, x)
    f = _make_traction(theta, coef)(x)
    if math.isinf(p.gamma):
        du = -(V - p.vm - p.delta_v * x / 2) / V  # alpha^2 f = alpha^2 f~/gamma -> 0
    else:
        du = (p.alpha**2 * f - _actin_flow(p, V, theta, coef, x)) / V
    return float(-np.sum(wt * F * du))


def _work_auto(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray) -> float:
    gam = 1.0 if math.isinf(p.gamma) else p.gamma
    if V != 0 and (math.isinf(p.gamma) or abs(p.gamma * V) > 1e-6):
        return _work_by_parts(p, V, theta, coef)
    return _work(_make_traction(theta, coef), theta, p.epsilon, gam)


def _work(traction: Callable[[np.ndarray], np.ndarray], theta: float, eps: float, gam: float) -> float:
    """W = int f u dx = gamma int int f(x) Phi((x - t)/eps) f(t) dt dx."""
    t, wt = _graded_rule(-1.0, 1.0, sigma=0.3, levels=26, order=10)
    u = gam * _log_potential(traction, t, eps)
    return float(np.sum(wt * traction(t) * u))


# ---------------------------------------------------------------------------
# Solvers
# ---------------------------------------------------------------------------


class _Problem:
    """One parameter set and one discretisation: evaluates the constraint."""

    def __init__(self, p: CrawlingParameters, n_modes: int | None, n_quad: int | None,
                 weight: str = "matched"):
        if weight not in ("matched", "sqrt"):
            raise InputError(f"weight must be 'matched' or 'sqrt', got {weight!r}")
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
    except AnalysisError:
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
                return optimize.brentq(prob.pole_free, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps,
                                       maxiter=200)
            if side > 0:
                hi_v, hi_g = v, g
            else:
                lo_v, lo_g = v, g
        h *= 2.0
    raise AnalysisError(
        f"no traveling wave found for {prob.p} with |V - {v0:.4g}| < {4 * v_max:.3g}")


def _check_resolution(p: CrawlingParameters, c: np.ndarray, tol: float = 1e-5) -> None:
    scale = np.max(np.abs(c))
    if not np.all(np.isfinite(c)):
        raise AnalysisError(f"traveling-wave solution is not finite for {p}")
    tail = np.max(np.abs(c[-3:])) / scale if scale > 0 else 0.0
    if tail > tol:
        # the coefficients decay algebraically (log terms at the edges, see the
        # module notes): a tail of 1e-6 means V to ~1e-10
        logger.warning("spectral tail %.1e > %.0e for %s: increase n_modes", tail, tol, p)


def solve_traveling_wave(p: CrawlingParameters, *, v_guess: float | None = None,
                         n_modes: int | None = None, n_quad: int | None = None,
                         weight: str = "matched", profiles: bool = True, n_profile: int = 201,
                         xtol: float = 1e-14) -> TravelingWave:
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
            raise AnalysisError("gamma = inf with Vm + dV/4 = 0: give a non-zero v_guess")
    else:
        v0 = p.vm if v_guess is None else v_guess
    v_max = 50 * _scale(p) + abs(v0)
    if v0 == 0 and p.vm == 0:
        V = 0.0  # exact: the static wave (f = f0, odd; int f = 0 by symmetry)
    else:
        V = _bracket_and_solve(prob, float(v0), v_max, xtol)
    _, c, s = prob.constraint(V)
    _check_resolution(p, c)
    logger.debug("V=%.15g in %d evaluations (N=%d, M=%d)", V, prob.evaluations,
                 prob.grid.n_modes, prob.grid.n_quad)
    return _build_wave(p, V, s.theta, c, n_profile, profiles)


def solve_gamma_infinity(epsilon: float, delta_v: float = 1.0, vm: float = 1.5,
                         **kwargs) -> TravelingWave:
    """The gamma -> infinity limit (first-kind Cauchy equation, alpha drops out).

    ``f`` and ``W`` of the result are gamma f and gamma W (finite in the limit).
    """
    p = CrawlingParameters(epsilon=epsilon, alpha=1.0, gamma=math.inf, delta_v=delta_v, vm=vm)
    return solve_traveling_wave(p, **kwargs)


def static_traction(x: np.ndarray, alpha: float, delta_v: float) -> np.ndarray:
    """f0(x) = -dV sinh(x/alpha) / (2 alpha^2 sinh(1/alpha)) (the wave with V = 0)."""
    x = np.asarray(x, dtype=float)
    # exp form avoids overflow of sinh for small alpha
    e = np.exp((np.abs(x) - 1) / alpha)
    ratio = np.sign(x) * e * (1 - np.exp(-2 * np.abs(x) / alpha)) / (1 - math.exp(-2 / alpha))
    return -delta_v * ratio / (2 * alpha**2)


@dataclass(frozen=True)
class VelocityCurve:
    """V (and I, W) along a one-parameter family of traveling waves.

    Attributes
    ----------
    name : str
        Varied parameter ("gamma", "alpha", "epsilon", ...).
    values : ndarray
        Its values.
    V, I, W : ndarray
        Speed, traction magnitude, work (W is NaN unless requested).
    theta : ndarray
        Edge exponents.
    evaluations : int
        Number of operator assemblies (cost measure).
    """

    name: str
    values: np.ndarray
    V: np.ndarray
    I: np.ndarray
    W: np.ndarray
    theta: np.ndarray
    evaluations: int


def velocity_curve(p: CrawlingParameters, name: str, values: Sequence[float], *,
                   n_modes: int | None = None, n_quad: int | None = None, work: bool = False,
                   weight: str = "matched", xtol: float = 1e-12) -> VelocityCurve:
    """V along ``values`` of parameter ``name`` by continuation.

    Each point starts from the extrapolation of the previous ones and is
    polished by secant steps on int f (f eliminated by the linear solve, so
    this is Newton on the coupled (f, V) system reduced to V); a point whose
    secant iteration fails falls back to the bracketing search. The
    discretisation is fixed on the most demanding point of the curve.
    """
    values = np.asarray(values, dtype=float)
    if name not in ("gamma", "alpha", "epsilon", "delta_v", "vm"):
        raise InputError(f"cannot scan parameter {name!r}")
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
    except AnalysisError:
        return None
    return None


# ---------------------------------------------------------------------------
# Small-gamma slope
# ---------------------------------------------------------------------------


def small_gamma_slope(epsilon: float, alpha: float, delta_v: float = 1.0) -> float:
    """V1 / Vm of V = Vm + gamma V1 + O(gamma^2) (the paper's integral formula).

    V1/Vm = -dV csch^2(1/alpha) / (4 alpha^4) int_0^2 arcsch(x/eps)
            (alpha sinh(x/alpha) + (x - 2) cosh(x/alpha)) dx,
    evaluated with the hyperbolic factors combined as exponentials so that
    small alpha does not overflow. Checked against the solver's dV/dgamma in
    the tests.
    """
    if not (epsilon > 0 and alpha > 0):
        raise InputError(f"epsilon and alpha must be positive, got {epsilon!r}, {alpha!r}")
    a = alpha
    # csch^2(1/a) sinh(x/a) = 4 e^{(x-2)/a} (1 - e^{-2x/a}) / (2 (1 - e^{-2/a})^2), same for cosh
    c = 4.0 / (1 - math.exp(-2 / a)) ** 2

    def g(x: float) -> float:
        e = math.exp((x - 2) / a)
        sh = e * (1 - math.exp(-2 * x / a)) / 2
        ch = e * (1 + math.exp(-2 * x / a)) / 2
        return math.asinh(epsilon / x) * (a * sh + (x - 2) * ch) if x > 0 else 0.0

    # the integrand is concentrated within a few alpha of x = 2 when alpha is
    # small; quad warns about round-off there (cancellation between the two
    # hyperbolic terms), the tests check the result against the asymptotes
    pts = sorted({max(2 - k * a, 1e-12) for k in (1, 3, 10, 30)} | {min(epsilon, 1.0)})
    pts = [q for q in pts if 0 < q < 2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        val = integrate.quad(g, 0, 2, points=pts, limit=400, epsabs=0, epsrel=1e-12)[0]
    return -delta_v * c * val / (4 * a**4)


def small_gamma_slope_asymptotes(epsilon: float, alpha: float, delta_v: float = 1.0) -> tuple[float, float]:
    """The paper's alpha -> 0 and alpha -> infinity asymptotes of V1/Vm.

    Returns ``(dV eps / (4 alpha sqrt(eps^2 + 4)),
    dV eps (2 log((sqrt(eps^2+4)+2)/eps) + eps - sqrt(eps^2+4)) / (4 alpha^2))``.
    """
    e = epsilon
    r = math.sqrt(e * e + 4)
    small = delta_v * e / (4 * alpha * r)
    large = delta_v * e * (2 * math.log((r + 2) / e) + e - r) / (4 * alpha**2)
    return small, large


# ---------------------------------------------------------------------------
# Exponential kernel (appendix A)
# ---------------------------------------------------------------------------


def exponential_kernel_amplitude(epsilon: float) -> float:
    """A(eps) with int_{-1}^1 Phi(x/eps) dx = int_{-1}^1 A exp(-|x|/eps) dx."""
    e = epsilon
    num = math.asinh(e) + e * math.log((math.sqrt(e * e + 1) + 1) / e)
    return num / (e * -math.expm1(-1 / e))


def _exp_rhs(p: CrawlingParameters):
    a2, e = p.alpha**2, p.epsilon

    def fun(x, y, par):
        V = par[0]
        v, dv, u, du = y
        d2v = (v + V * du) / a2
        c = 2 * e * exponential_kernel_amplitude(e) * p.gamma
        d2u = (u - c * d2v) / e**2
        return np.vstack((dv, d2v, du, d2u))

    def bc(ya, yb, par):
        V = par[0]
        return np.array([
            ya[1] - yb[1],                       # equal stresses at both edges
            yb[0] - ya[0] + p.delta_v,           # v(1) - v(-1) = -dV
            e * ya[3] - ya[2],                   # u = C e^{(x+1)/eps} for x < -1
            e * yb[3] + yb[2],                   # u = C e^{-(x-1)/eps} for x > 1 (paper: u(-1), a typo)
            V - p.vm - (ya[0] + yb[0]) / 2,      # front law
        ])

    return fun, bc


def _exp_bvp(p: CrawlingParameters, x: np.ndarray, y: np.ndarray, V: float, tol: float):
    fun, bc = _exp_rhs(p)
    sol = integrate.solve_bvp(fun, bc, x, y, p=[V], tol=tol, max_nodes=200000)
    if not sol.success:
        raise AnalysisError(f"exponential-kernel BVP failed for {p}: {sol.message}")
    return sol


def _exp_static_guess(p: CrawlingParameters, n: int = 401):
    x = np.linspace(-1, 1, n)
    # odd flow of the rigid substrate, exp form (no overflow for small alpha)
    v = static_traction(x, p.alpha, p.delta_v) * p.alpha**2
    e1 = np.exp((np.abs(x) - 1) / p.alpha)
    dv = -p.delta_v * e1 * (1 + np.exp(-2 * np.abs(x) / p.alpha)) / (1 - math.exp(-2 / p.alpha)) / (2 * p.alpha)
    y = np.vstack((v, dv, np.zeros_like(x), np.zeros_like(x)))
    return x, y


def _exp_wave(p: CrawlingParameters, sol, n_profile: int) -> TravelingWave:
    V = float(sol.p[0])
    eps = p.epsilon

    def traction(x):
        x = np.asarray(x, dtype=float)
        y = sol.sol(np.clip(x, -1, 1))
        f = (y[0] + V * y[3]) / p.alpha**2
        return np.where(np.abs(x) <= 1, f, 0.0)

    def disp(x):
        x = np.asarray(x, dtype=float)
        y = sol.sol(np.clip(x, -1, 1))
        u = y[2]
        return np.where(x > 1, u * np.exp(-(x - 1) / eps), np.where(x < -1, u * np.exp((x + 1) / eps), u))

    k = np.arange(n_profile)
    x = -np.cos(np.pi * (k + 0.5) / n_profile)
    xf = np.linspace(-1, 1, 8001)
    ff = traction(xf)
    I = float(integrate.simpson(np.abs(ff), x=xf))
    W = float(integrate.simpson(ff * disp(xf), x=xf))
    x_out = np.concatenate((np.linspace(-3.0, -1.0 - 1e-6, 40), np.linspace(1.0 + 1e-6, 3.0, 40)))
    return TravelingWave(V=V, params=p, x=x, f=traction(x), u=disp(x), v=sol.sol(x)[0],
                         x_out=x_out, u_out=disp(x_out), I=I, W=W, theta=0.0,
                         coefficients=np.empty(0), kernel="exponential",
                         _eval_u=disp, _eval_f=traction)


def _exp_continuation(p: CrawlingParameters, steps: int, tol: float):
    """solve_bvp from the rigid-substrate wave, gamma raised geometrically."""
    x, y = _exp_static_guess(p)
    V = p.vm
    gams = p.gamma * np.logspace(-4, 0, steps) if p.gamma > 1e-4 else [p.gamma]
    sol = None
    for g in gams:
        sol = _exp_bvp(p.replace(gamma=float(g)), x, y, V, tol)
        x, y, V = sol.x, sol.y, float(sol.p[0])
    return sol


def solve_exponential_kernel(p: CrawlingParameters, *, steps: int = 12, tol: float = 1e-8,
                             n_profile: int = 201) -> TravelingWave:
    """Traveling wave with Phi_exp = A exp(-|x|): the 4th-order BVP of appendix A.

    Solved with ``scipy.integrate.solve_bvp`` (V a free parameter), by
    continuation in gamma from the rigid substrate (V = Vm, u = 0) in
    geometrically growing steps. The Robin condition at x = 1 is
    eps u'(1) + u(1) = 0 (the paper's "u(-1)" there is a typo: outside the cell
    u = u(1) exp(-(x - 1)/eps)).
    """
    if math.isinf(p.gamma):
        raise InputError("the exponential kernel has no gamma = inf limit implemented")
    return _exp_wave(p, _exp_continuation(p, steps, tol), n_profile)


def exponential_velocity_curve(p: CrawlingParameters, name: str, values: Sequence[float], *,
                               tol: float = 1e-8) -> VelocityCurve:
    """V, I, W of the exponential kernel along ``values`` of ``name``.

    Natural continuation: each BVP starts from the previous solution (and
    falls back to the continuation in gamma if that fails).
    """
    values = np.asarray(values, dtype=float)
    Vs, Is, Ws = [], [], []
    sol = None
    for val in values:
        q = p.replace(**{name: float(val)})
        if sol is not None:
            try:
                sol = _exp_bvp(q, sol.x, sol.y, float(sol.p[0]), tol)
            except AnalysisError:
                sol = None
        if sol is None:
            sol = _exp_continuation(q, 12, tol)
        w = _exp_wave(q, sol, 21)
        Vs.append(w.V)
        Is.append(w.I)
        Ws.append(w.W)
    n = len(values)
    return VelocityCurve(name, values, np.array(Vs), np.array(Is), np.array(Ws), np.zeros(n), 0)


# ---------------------------------------------------------------------------
# Spontaneous motility: branches leaving V = 0 when Vm = 0
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class BranchSearch:
    """Traveling waves with V > 0 when Vm = 0 (mirror waves have -V).

    Attributes
    ----------
    params : CrawlingParameters
        Parameters (``gamma`` and ``vm`` are ignored: vm = 0, gamma scanned).
    gamma : ndarray
        Scanned substrate softness.
    slope_at_rest : ndarray
        d(int f)/dV at V = 0 for each gamma: where it changes sign the static
        wave loses uniqueness (pitchfork bifurcation).
    bifurcations : tuple of float
        gamma at the sign changes of ``slope_at_rest``.
    roots : tuple of ndarray
        Positive speeds V of the motile waves found at each gamma.
    """

    params: CrawlingParameters
    gamma: np.ndarray
    slope_at_rest: np.ndarray
    bifurcations: tuple
    roots: tuple


def find_motile_branches(p: CrawlingParameters, gammas: Sequence[float], *, v_max: float | None = None,
                         n_v: int = 60, n_modes: int | None = 40) -> BranchSearch:
    """Search motile waves of a cell with symmetric turnover (Vm = 0).

    With Vm = 0 the problem is symmetric under x -> -x, V -> -V, so V = 0
    (the static wave f0) is always a solution and int f(V) is odd in V. For
    each gamma the positive roots of the pole-free constraint are bracketed on
    a grid of ``n_v`` speeds up to ``v_max`` (default dV) and refined;
    the bifurcation points are the zeros of d(int f)/dV at V = 0.
    """
    gammas = np.asarray(gammas, dtype=float)
    v_max = abs(p.delta_v) if v_max is None else v_max
    if v_max <= 0:
        raise InputError("v_max must be positive (dV = 0 has no motile branch)")
    base = p.replace(vm=0.0)
    vs = v_max * np.linspace(0.0, 1.0, n_v + 1)[1:]
    slopes, roots = [], []
    for g in gammas:
        prob = _Problem(base.replace(gamma=float(g)), n_modes, None)
        d = 1e-7 * _scale(base)
        slopes.append((prob.constraint(d)[0] - prob.constraint(-d)[0]) / (2 * d))
        G = np.array([prob.pole_free(v) for v in vs])
        found = []
        for i in np.nonzero(np.sign(G[:-1]) * np.sign(G[1:]) < 0)[0]:
            found.append(optimize.brentq(prob.pole_free, vs[i], vs[i + 1], xtol=1e-12))
        roots.append(np.array(found))
    slopes = np.array(slopes)
    bif = []
    for i in np.nonzero(np.sign(slopes[:-1]) * np.sign(slopes[1:]) < 0)[0]:
        def s_of(g: float) -> float:
            prob = _Problem(base.replace(gamma=g), n_modes, None)
            d = 1e-7 * _scale(base)
            return (prob.constraint(d)[0] - prob.constraint(-d)[0]) / (2 * d)
        bif.append(optimize.brentq(s_of, gammas[i], gammas[i + 1], xtol=1e-10, rtol=1e-10))
    return BranchSearch(base, gammas, slopes, tuple(bif), tuple(roots))
