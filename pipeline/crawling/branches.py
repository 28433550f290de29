"""Spontaneous motility: traveling waves with V != 0 when Vm = 0, by pseudo-arclength continuation.

With Vm = 0 the problem is symmetric (x -> -x, V -> -V): V = 0 (the static
wave f0) is always a solution and the root function G(V; gamma) of
:mod:`.solver` is odd in V. The motile waves are the zeros of the even
function H(V, gamma) = G(V; gamma) / V. Its zero set is a curve in the
(log gamma, V) plane; it is traced by pseudo-arclength continuation (tangent
predictor, Newton corrector on the bordered system, adaptive step) from the
fast wave at the largest gamma, through its folds (turning points of
gamma along the curve, refined as extrema of gamma(V)) down to V -> 0, where
it meets the static wave at the pitchfork H(0, gamma_c) = 0.

Linear stability of the branches (the time-dependent problem linearised about
the wave) is not computed here.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import optimize

from .errors import NoTravelingWave
from .galerkin import discretisation
from .parameters import CrawlingParameters
from .solver import DEFAULT_TOL, _initial_modes, _Root, crawling_speed

logger = logging.getLogger(__name__)

__all__ = ["BranchSearch", "find_motile_branches"]


@dataclass(frozen=True)
class BranchSearch:
    """Traveling waves with V > 0 when Vm = 0 (mirror waves have -V).

    Attributes
    ----------
    params : CrawlingParameters
        Parameters (``gamma`` and ``vm`` are ignored: vm = 0, gamma scanned).
    gamma : ndarray
        Requested substrate softness values.
    slope_at_rest : ndarray
        H(0+, gamma) = dG/dV at V = 0 for each gamma: where it changes sign
        the static wave loses uniqueness (pitchfork).
    bifurcations : tuple of float
        Pitchfork points gamma_c (zeros of ``slope_at_rest``, refined).
    roots : tuple of ndarray
        Every positive speed V of a motile wave at each requested gamma
        (intersections of the traced curve with gamma, polished).
    folds : tuple of (float, float)
        Saddle-node points (gamma, V) where the traced curve turns back.
    path_gamma, path_V : ndarray
        The traced solution curve (in order of arclength).
    """

    params: CrawlingParameters
    gamma: np.ndarray
    slope_at_rest: np.ndarray
    bifurcations: tuple
    roots: tuple
    folds: tuple = ()
    path_gamma: np.ndarray = field(default_factory=lambda: np.empty(0))
    path_V: np.ndarray = field(default_factory=lambda: np.empty(0))


class _Reduced:
    """H(V, gamma) = G(V; gamma) / V at a fixed resolution."""

    def __init__(self, p: CrawlingParameters, n_modes: int):
        self.p = p
        self.disc = discretisation(p.epsilon, p.alpha, n_modes)
        self.evaluations = 0

    def __call__(self, V: float, gamma: float) -> float:
        root = _Root(self.p.replace(gamma=float(gamma)), self.disc)
        g = root.residual(V)[0]
        self.evaluations += 1
        return g / V


def find_motile_branches(
    p: CrawlingParameters,
    gammas: Sequence[float],
    *,
    v_max: float | None = None,
    n_v: int | None = None,
    n_modes: int | None = None,
    tol: float = DEFAULT_TOL,
) -> BranchSearch:
    """All motile waves (V > 0) of a cell with symmetric turnover (Vm = 0) over ``gammas``.

    Parameters
    ----------
    p : CrawlingParameters
        epsilon, alpha, delta_v (gamma and vm are ignored).
    gammas : sequence of float
        Softness values at which every root is reported (positive, increasing).
    v_max : float, optional
        Upper bound on V of the curve (default 2 |dV|).
    n_v : int, optional
        Ignored (the former fixed grid of speeds); kept for compatibility.
    n_modes : int, optional
        Galerkin modes (default: automatic for ``tol``).
    tol : float
        Tolerance of the roots, relative.

    Returns
    -------
    BranchSearch

    Raises
    ------
    ValueError
        dV = 0 (no motile branch), or gammas not positive.
    """
    gammas = np.asarray(gammas, dtype=float)
    if p.delta_v == 0:
        raise ValueError("dV = 0 has no motile branch (f = 0 for every V)")
    if gammas.size == 0 or np.any(gammas <= 0) or not np.all(np.isfinite(gammas)):
        raise ValueError("branch search needs finite positive gamma values")
    base = p.replace(vm=0.0, gamma=float(gammas.max()))
    sign = math.copysign(1.0, p.delta_v)
    dv = abs(p.delta_v)
    v_max = 2 * dv if v_max is None else float(v_max)
    n = _initial_modes(base, tol) + 8 if n_modes is None else int(n_modes)
    H = _Reduced(base, n)
    g_lo, g_hi = float(gammas.min()), float(gammas.max())
    slopes = np.array([H(sign * 1e-7 * dv, g) for g in gammas])
    path = _trace(H, base, sign, g_lo, g_hi, v_max)
    folds = tuple(_refine_fold(H, path, i, sign) for i in _turns(path))
    pitch = []
    for i in np.nonzero(np.sign(slopes[:-1]) * np.sign(slopes[1:]) < 0)[0]:
        pitch.append(
            optimize.brentq(lambda g: H(sign * 1e-7 * dv, g), gammas[i], gammas[i + 1], xtol=1e-12, rtol=1e-10)
        )
    roots = tuple(_roots_at(H, path, g, sign) for g in gammas)
    logger.debug("branch search: %d points on the curve, %d evaluations", len(path), H.evaluations)
    return BranchSearch(
        base,
        gammas,
        slopes,
        tuple(pitch),
        roots,
        folds,
        np.exp(np.array([q[0] for q in path])) if path else np.empty(0),
        np.array([q[1] for q in path]) * sign,
    )


def _start(base: CrawlingParameters, sign: float, g_hi: float) -> float:
    """The fast wave at the largest gamma (from the gamma = inf wave as guess)."""
    v_inf = crawling_speed(base.replace(gamma=math.inf), tol=1e-8).V
    return crawling_speed(base.replace(gamma=g_hi), tol=1e-10, v_guess=v_inf).V * sign


def _trace(H: _Reduced, base: CrawlingParameters, sign: float, g_lo: float, g_hi: float, v_max: float) -> list:
    """Pseudo-arclength continuation of H = 0 in (u = log gamma, z = log(V/dV)), from the fast wave at g_hi.

    Logarithmic coordinates: the speeds span 1e-5..0.2 dV and the second
    fold (where the slow branches meet) lies at V ~ 1e-3 dV.
    """
    dv = abs(base.delta_v)
    try:
        v0 = _start(base, sign, g_hi)
    except NoTravelingWave:
        return []
    if v0 <= 0:
        return []
    F = lambda u, z: H(sign * math.exp(z) * dv, math.exp(u))  # noqa: E731
    pt = np.array([math.log(g_hi), math.log(v0 / dv)])
    tangent = np.array([-1.0, 0.0])
    path = [(pt[0], math.exp(pt[1]) * dv)]
    # the curve may leave the requested range and come back through a fold
    # outside it (e.g. the fold at 2.08 for a range 5..20): margins of e^3
    h, u_lo = 0.05, math.log(g_lo) - 3.0
    J = _grad(F, pt)
    for _ in range(400):
        t = np.array([-J[1], J[0]])
        t /= np.linalg.norm(t)
        if t @ tangent < 0:
            t = -t
        new = _correct(F, pt + h * t, t)
        if new is None:
            h /= 2
            if h < 1e-5:
                break
            continue
        pt, tangent = new, t
        J = _grad(F, pt)
        path.append((pt[0], math.exp(pt[1]) * dv))
        h = min(h * 1.3, 0.15)
        # V -> 0: the curve meets the static wave (pitchfork); the curve may
        # leave the requested range of gamma and come back (folds beyond it)
        if pt[1] < math.log(1e-4) or math.exp(pt[1]) * dv > v_max or pt[0] < u_lo or pt[0] > math.log(g_hi) + 3.0:
            break
    return path


def _grad(F, pt: np.ndarray, d: float = 1e-6) -> np.ndarray:
    f0 = F(*pt)
    return np.array([(F(pt[0] + d, pt[1]) - f0) / d, (F(pt[0], pt[1] + d) - f0) / d])


def _correct(F, guess: np.ndarray, t: np.ndarray, iters: int = 8) -> np.ndarray | None:
    """Chord Newton on (F = 0, t . (x - guess) = 0), Jacobian at the predicted point."""
    x = guess.copy()
    if not (math.log(1e-12) < x[1] < 5.0):
        return None
    M = np.array([_grad(F, x), t])
    for _ in range(iters):
        if not (math.log(1e-12) < x[1] < 5.0):
            return None
        f = F(*x)
        try:
            step = np.linalg.solve(M, -np.array([f, t @ (x - guess)]))
        except np.linalg.LinAlgError:
            return None
        x = x + step
        if np.linalg.norm(step) < 1e-11:
            return x
    return None


def _turns(path: list) -> list:
    """Indices i where log gamma along the path has a local extremum (a fold)."""
    u = np.array([q[0] for q in path])
    du = np.diff(u)
    return [i + 1 for i in range(len(du) - 1) if du[i] * du[i + 1] < 0]


def _gamma_of_v(H: _Reduced, V: float, g0: float) -> float:
    """gamma with H(V, gamma) = 0 near g0 (secant in log gamma)."""
    u0, u1 = math.log(g0), math.log(g0) + 1e-3
    f0, f1 = H(V, math.exp(u0)), H(V, math.exp(u1))
    for _ in range(30):
        if f1 == f0:
            break
        u2 = u1 - f1 * (u1 - u0) / (f1 - f0)
        u0, f0, u1 = u1, f1, u2
        f1 = H(V, math.exp(u1))
        if abs(u1 - u0) < 1e-13:
            break
    return math.exp(u1)


def _refine_fold(H: _Reduced, path: list, i: int, sign: float) -> tuple:
    """Fold: extremum of gamma(V) along the branch near path point i."""
    u = np.array([q[0] for q in path[i - 1 : i + 2]])
    v = np.array([q[1] for q in path[i - 1 : i + 2]])
    is_min = u[1] < u[0]
    g_guess = math.exp(u[1])

    def obj(V: float) -> float:
        g = _gamma_of_v(H, sign * V, g_guess)
        return g if is_min else -g

    lo, hi = float(v.min()), float(v.max())
    res = optimize.minimize_scalar(obj, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9 * max(hi, 1e-12)})
    return (abs(float(res.fun)), float(res.x) * sign)


def _roots_at(H: _Reduced, path: list, gamma: float, sign: float) -> np.ndarray:
    """Every crossing of the traced curve with log gamma, polished by secant in V."""
    u = np.array([q[0] for q in path])
    v = np.array([q[1] for q in path])
    ug = math.log(gamma)
    out = []
    for i in np.nonzero((u[:-1] - ug) * (u[1:] - ug) <= 0)[0]:
        if u[i + 1] == u[i]:
            continue
        w = (ug - u[i]) / (u[i + 1] - u[i])
        V0 = v[i] + w * (v[i + 1] - v[i])
        try:
            V = optimize.newton(lambda V: H(sign * V, gamma), V0, x1=V0 * (1 + 1e-4), tol=1e-13, maxiter=50)
        except (RuntimeError, ArithmeticError):
            continue
        if V > 0 and all(abs(V - r) > 1e-8 * max(V, 1e-12) for r in out):
            out.append(float(V))
    return np.array(sorted(out)) * sign
