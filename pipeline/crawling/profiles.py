"""Profiles of a traveling wave from its Jacobi coefficients: f, u (on and off the cell), v_x, I, W.

The trial basis is ``f = (1-x)^theta (1+x)^-theta sum c_n P_n^(theta,-theta)``
(the same for the Galerkin solver and the legacy collocation).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import special

from .parameters import CrawlingParameters
from .quadrature import graded_rule, jacobi_norms, jacobi_sum, jacobi_table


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


def _incomplete_beta(z: np.ndarray, p: float, q: float) -> np.ndarray:
    """Non-regularised B(z; p, q) = int_0^z s^(p-1) (1-s)^(q-1) ds."""
    return special.betainc(p, q, z) * special.beta(p, q)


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
        P = jacobi_table(n - 2, a + 2, b + 2, x)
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
        P = jacobi_table(n - 1, a + 1, b + 1, x)
        k = np.arange(1, n)[:, None]
        F[1:] = -w1 * P / (2 * k)
    return F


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
    departure : float
        V - Vm, solved for directly (accurate also where it is tiny against V).
    error : float
        Estimated absolute error of V (difference between two resolutions);
        NaN when not estimated.
    n_modes : int
        Number of Jacobi modes of the result.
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
    departure: float = float("nan")
    error: float = float("nan")
    n_modes: int = 0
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
        d.update(
            V=self.V,
            V_minus_Vm=self.departure,
            V_error=self.error,
            I=self.I,
            W=self.W,
            theta=self.theta,
            kernel=self.kernel,
            n_modes=self.n_modes,
        )
        return d


def _make_traction(theta: float, coef: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        inside = np.abs(x) < 1
        out = np.zeros_like(x)
        xi = x[inside]
        out[inside] = (1 - xi) ** theta * (1 + xi) ** (-theta) * jacobi_sum(coef, theta, -theta, xi)
        return out

    return f


def _log_potential(
    traction: Callable[[np.ndarray], np.ndarray], x: np.ndarray, eps: float, chunk: int = 32
) -> np.ndarray:
    """int_{-1}^1 Phi((x - t)/eps) f(t) dt for arbitrary x (graded quadrature).

    Inside the cell the integral is split at t = x (log singularity); every
    piece uses a rule graded toward both of its ends, which also resolves the
    scale eps of Phi and the algebraic edge singularities of f.
    """
    x = np.asarray(x, dtype=float).ravel()
    out = np.empty_like(x)
    ref_t, ref_w = graded_rule(0.0, 1.0)
    full_t, full_w = graded_rule(-1.0, 1.0)
    inside = (x > -1) & (x < 1)
    xi = x[inside]
    res = np.empty(xi.size)
    for s in range(0, xi.size, chunk):
        xs = xi[s : s + chunk, None]
        T = np.concatenate((-1 + (xs + 1) * ref_t, xs + (1 - xs) * ref_t), axis=1)
        Wt = np.concatenate(((xs + 1) * ref_w, (1 - xs) * ref_w), axis=1)
        # offsets x - t from the rule itself: forming x - T would round the
        # nodes closest to x onto x (log singularity evaluated at 0)
        S = np.concatenate(((xs + 1) * (1 - ref_t), -(1 - xs) * ref_t), axis=1)
        vals = traction(T.ravel()).reshape(T.shape)
        res[s : s + chunk] = np.sum(Wt * _phi_scaled(S, eps) * vals, axis=1)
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
    pv = jacobi_sum(coef, theta, -theta, xs)
    idx = np.nonzero(np.sign(pv[:-1]) * np.sign(pv[1:]) < 0)[0]
    roots = np.empty(0)
    if idx.size:
        # I is stationary in the zero locations (|f| vanishes there): linear
        # interpolation (error ~h^2) plus two secant steps is ample
        a, b = xs[idx], xs[idx + 1]
        fa, fb = pv[idx], pv[idx + 1]
        z = (a * fb - b * fa) / (fb - fa)
        for _ in range(2):
            fz = jacobi_sum(coef, theta, -theta, z)
            left = np.sign(fz) == np.sign(fa)
            a, fa = np.where(left, z, a), np.where(left, fz, fa)
            b, fb = np.where(left, b, z), np.where(left, fb, fz)
            z = np.where(fz == 0, z, (a * fb - b * fa) / (fb - fa))
        roots = z
    pts = np.concatenate(([-1.0], np.sort(roots), [1.0]))
    F = coef @ _antiderivatives1(n, theta, pts)
    return float(np.sum(np.abs(np.diff(F))))


def _actin_flow(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray, x: np.ndarray) -> np.ndarray:
    """v_x(x) = V - Vm - dV x/2 + int R2 f (exact antiderivatives)."""
    n = len(coef)
    D = _antiderivatives2(n, theta, x)
    h = jacobi_norms(min(n, 2), theta)
    m1 = -theta * h[0] * coef[0] + (h[1] * coef[1] if n > 1 else 0.0)
    return V - p.vm - p.delta_v * x / 2 + coef @ D + (x + 1) / 2 * m1


def _build_wave(
    p: CrawlingParameters, V: float, theta: float, coef: np.ndarray, n_profile: int, profiles: bool
) -> TravelingWave:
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
    return TravelingWave(
        V=float(V),
        params=p,
        x=x,
        f=f,
        u=u,
        v=v,
        x_out=x_out,
        u_out=u_out,
        I=I,
        W=W,
        theta=float(theta),
        coefficients=coef,
        kernel="elastic",
        _eval_u=disp,
        _eval_f=traction,
    )


def _work_by_parts(p: CrawlingParameters, V: float, theta: float, coef: np.ndarray) -> float:
    """W = int f u = -int F u' with F = int_-1^x f and V u' = alpha^2 f - v_x.

    Closed-form integrand (no inner quadrature): fast, and accurate while
    |gamma V| is not tiny (the difference alpha^2 f - v_x is O(gamma V)).
    """
    x, wt = graded_rule(-1.0, 1.0)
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
    t, wt = graded_rule(-1.0, 1.0, sigma=0.3, levels=26, order=10)
    u = gam * _log_potential(traction, t, eps)
    return float(np.sum(wt * traction(t) * u))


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
    error : ndarray or None
        Estimated absolute error of each V (None when not estimated).
    failed : ndarray of bool or None
        Points where no wave was found (their V, I, W are NaN).
    """

    name: str
    values: np.ndarray
    V: np.ndarray
    I: np.ndarray
    W: np.ndarray
    theta: np.ndarray
    evaluations: int
    error: np.ndarray | None = None
    failed: np.ndarray | None = None
