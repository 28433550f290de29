"""Exponential substrate kernel (paper appendix A): a fourth-order BVP with V a free parameter."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize

from .errors import NoTravelingWave
from .parameters import CrawlingParameters
from .profiles import TravelingWave, VelocityCurve
from .quadrature import graded_rule

logger = logging.getLogger(__name__)


def exponential_kernel_amplitude(epsilon: float) -> float:
    """A(eps) with int_{-1}^1 Phi(x/eps) dx = int_{-1}^1 A exp(-|x|/eps) dx."""
    e = epsilon
    num = math.asinh(e) + e * math.log((math.sqrt(e * e + 1) + 1) / e)
    return num / (e * -math.expm1(-1 / e))


def _exp_matrix(p: CrawlingParameters, V: float) -> np.ndarray:
    """y' = M y for y = (v, v', u, u') (appendix A's system, constant coefficients at fixed V)."""
    a2, e = p.alpha**2, p.epsilon
    c = 2 * e * exponential_kernel_amplitude(e) * p.gamma
    M = np.zeros((4, 4))
    M[0, 1] = 1.0
    M[1, 0], M[1, 3] = 1 / a2, V / a2  # alpha^2 v'' = v + V u'
    M[2, 3] = 1.0
    M[3, 0], M[3, 2], M[3, 3] = -c / (a2 * e * e), 1 / (e * e), -c * V / (a2 * e * e)  # eps^2 u'' = u - c v''
    return M


_BC_ROWS = 4


def _bc_system(p: CrawlingParameters, ya: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boundary conditions as rows acting on (coefficient) vectors: y(-1) = ya @ c, y(1) = yb @ c."""
    e = p.epsilon
    A = np.vstack(
        (
            ya[1] - yb[1],  # v'(-1) = v'(1)
            yb[0] - ya[0],  # v(1) - v(-1) = -dV
            e * ya[3] - ya[2],  # eps u'(-1) - u(-1) = 0
            e * yb[3] + yb[2],
        )
    )  # eps u'(1) + u(1) = 0 (paper: u(-1), a typo)
    return A, np.array([0.0, -p.delta_v, 0.0, 0.0])


@dataclass(frozen=True)
class _ExpSolution:
    """Exact solution y(x) = sum_k a_k phi_k exp(lam_k (x - s_k)), s_k the end where mode k is largest."""

    V: float
    lam: np.ndarray
    P: np.ndarray
    a: np.ndarray
    s: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """y(x) = (v, v', u, u') for x in [-1, 1], shape (4, x.size)."""
        x = np.clip(np.asarray(x, dtype=float).ravel(), -1.0, 1.0)
        return np.real(self.P @ (self.a[:, None] * np.exp(np.outer(self.lam, 1.0) * (x[None, :] - self.s[:, None]))))

    @property
    def ends(self) -> tuple[np.ndarray, np.ndarray]:
        y = self(np.array([-1.0, 1.0]))
        return y[:, 0], y[:, 1]


def _exp_shoot(p: CrawlingParameters, V: float) -> _ExpSolution:
    """Exact solution of the linear BVP at fixed V (constant coefficients).

    Each eigenmode exp(lam x) is anchored at the end where it is largest
    (x = 1 if Re lam > 0, else -1), so every term is bounded by its
    eigenvector and the 4x4 boundary system stays well conditioned however
    thin the boundary layers (widths alpha, eps, and alpha^2 eps^2 / (c V)
    for the convected substrate displacement).
    """
    M = _exp_matrix(p, V)
    lam, P = np.linalg.eig(M)
    if not np.all(np.isfinite(lam)) or np.linalg.cond(P) > 1e12:
        # defective (e.g. alpha = eps at V = 0): perturb within rounding of the coefficients
        lam, P = np.linalg.eig(M + 1e-12 * np.linalg.norm(M) * np.diag([1.0, -1.0, 0.5, -0.5]))
    s = np.where(lam.real > 0, 1.0, -1.0)
    ya = P * np.exp(lam * (-1.0 - s))  # columns: modes at x = -1
    yb = P * np.exp(lam * (1.0 - s))
    A, rhs = _bc_system(p, ya, yb)
    try:
        a = np.linalg.solve(A, rhs.astype(complex))
    except np.linalg.LinAlgError as exc:
        raise NoTravelingWave(f"exponential kernel: singular BVP at V = {V:.6g} for {p}") from exc
    return _ExpSolution(float(V), lam, P, a, s)


def _exp_solve(p: CrawlingParameters, v0: float, tol: float) -> _ExpSolution:
    """V from the front law V = Vm + (v(-1) + v(1))/2 (secant, then a bracket if needed)."""

    def F(V: float) -> float:
        ya, yb = _exp_shoot(p, V).ends
        return V - p.vm - (ya[0] + yb[0]) / 2

    scale = max(abs(p.vm), abs(p.delta_v), 1e-3)
    try:
        V = optimize.newton(F, v0, x1=v0 + 1e-4 * scale, tol=tol * scale, maxiter=60)
    except (RuntimeError, OverflowError, NoTravelingWave):
        V = None
    if V is None or not np.isfinite(V):
        lo, hi = v0 - scale, v0 + scale
        for _ in range(8):
            if F(lo) * F(hi) < 0:
                break
            lo, hi = v0 - 2 * (v0 - lo), v0 + 2 * (hi - v0)
        else:
            raise NoTravelingWave(f"exponential kernel: no root of the front law near V = {v0:.6g} for {p}")
        V = optimize.brentq(F, lo, hi, xtol=tol * scale, rtol=4 * np.finfo(float).eps)
    return _exp_shoot(p, float(V))


def _exp_wave(p: CrawlingParameters, sol: _ExpSolution, n_profile: int) -> TravelingWave:
    V = float(sol.V)
    eps = p.epsilon

    def traction(x):
        x = np.asarray(x, dtype=float)
        y = sol(x).reshape((4,) + x.shape)
        f = (y[0] + V * y[3]) / p.alpha**2
        return np.where(np.abs(x) <= 1, f, 0.0)

    def disp(x):
        x = np.asarray(x, dtype=float)
        u = sol(x)[2].reshape(x.shape)
        return np.where(x > 1, u * np.exp(-(x - 1) / eps), np.where(x < -1, u * np.exp((x + 1) / eps), u))

    k = np.arange(n_profile)
    x = -np.cos(np.pi * (k + 0.5) / n_profile)
    # I and W by a rule graded toward the edges (boundary layers of width alpha and eps)
    xq, wq = graded_rule(-1.0, 1.0, sigma=0.3, levels=14, order=10)
    fq = traction(xq)
    I = float(np.sum(wq * np.abs(fq)))
    W = float(np.sum(wq * fq * disp(xq)))
    x_out = np.concatenate((np.linspace(-3.0, -1.0 - 1e-6, 40), np.linspace(1.0 + 1e-6, 3.0, 40)))
    return TravelingWave(
        V=V,
        params=p,
        x=x,
        f=traction(x),
        u=disp(x),
        v=sol(x)[0],
        x_out=x_out,
        u_out=disp(x_out),
        I=I,
        W=W,
        theta=0.0,
        coefficients=np.empty(0),
        kernel="exponential",
        departure=V - p.vm,
        _eval_u=disp,
        _eval_f=traction,
    )


def solve_exponential_kernel(
    p: CrawlingParameters,
    *,
    steps: int | None = None,
    tol: float = 1e-12,
    n_profile: int = 201,
    v_guess: float | None = None,
    profiles: bool = True,
) -> TravelingWave:
    """Traveling wave with Phi_exp = A exp(-|x|): the 4th-order BVP of appendix A.

    At fixed V the system is linear with constant coefficients: it is solved
    exactly from the eigenmodes of its matrix, each anchored at the end
    where it is largest, which works for boundary layers of any width (the
    former ``solve_bvp`` ran out of mesh nodes at alpha = 0.03, gamma >= 6.3). V is then the root of the front law
    ``V = Vm + (v(-1) + v(1))/2`` (secant from ``v_guess``, default Vm). The
    Robin condition at x = 1 is eps u'(1) + u(1) = 0 (the paper's "u(-1)"
    there is a typo: outside the cell u = u(1) exp(-(x - 1)/eps)).

    ``steps`` is ignored (the former continuation in gamma is not needed).
    ``profiles=False`` skips the tabulated profiles, I and W.

    Raises
    ------
    ValueError
        gamma = inf (not implemented for this kernel).
    NoTravelingWave
        No root of the front law found.
    """
    if math.isinf(p.gamma):
        raise ValueError("the exponential kernel has no gamma = inf limit implemented")
    if p.gamma == 0.0 or p.delta_v == 0.0:
        sol = _exp_shoot(p, p.vm)  # rigid substrate or no flow: V = Vm exactly
    else:
        sol = _exp_solve(p, p.vm if v_guess is None else float(v_guess), tol)
    if not profiles:
        return TravelingWave(
            V=sol.V,
            params=p,
            x=np.empty(0),
            f=np.empty(0),
            u=np.empty(0),
            v=np.empty(0),
            x_out=np.empty(0),
            u_out=np.empty(0),
            I=float("nan"),
            W=float("nan"),
            theta=0.0,
            coefficients=np.empty(0),
            kernel="exponential",
            departure=sol.V - p.vm,
        )
    return _exp_wave(p, sol, n_profile)


def exponential_velocity_curve(
    p: CrawlingParameters, name: str, values: Sequence[float], *, tol: float = 1e-12
) -> VelocityCurve:
    """V, I, W of the exponential kernel along ``values`` of ``name``.

    Each point starts from the previous speed; a point where no wave is
    found is marked in ``failed`` (NaN values) and the curve goes on.
    """
    values = np.asarray(values, dtype=float)
    n = len(values)
    V, I, W = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    failed = np.zeros(n, dtype=bool)
    guess = None
    for k, val in enumerate(values):
        q = p.replace(**{name: float(val)})
        try:
            w = solve_exponential_kernel(q, tol=tol, n_profile=2, v_guess=guess)
        except (NoTravelingWave, np.linalg.LinAlgError, ValueError) as exc:
            logger.warning("exponential_velocity_curve: %s = %.6g failed: %s", name, val, exc)
            failed[k] = True
            continue
        V[k], I[k], W[k] = w.V, w.I, w.W
        guess = w.V
    return VelocityCurve(name, values, V, I, W, np.zeros(n), 0, failed=failed)
