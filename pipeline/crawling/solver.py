"""Traveling waves of the elastic-kernel model by Petrov-Galerkin (see :mod:`.galerkin`).

At fixed V the problem is linear: ``A c = dV r_x + (V - Vm) h0 e_0``. With
``a = (A^-1 r_x)_0`` and ``b = h0 (A^-1)_00`` the constraint ``int f = c_0 h0
= 0`` reads ``G(d) = d + dV a(V)/b(V) = 0`` for the departure ``d = V - Vm``:
the unknown is the departure itself (no cancellation in V - Vm), and G is
nearly the identity at small gamma (the fixed point ``d = -dV a/b`` is a
contraction there). Secant steps on G; where they fail (poles of a/b) a
bracket on the pole-free ``det [A with column 0 <- rhs]`` and Brent.

Limit: ``a`` is O(gamma) while the solution is O(1/alpha^2). At tiny gamma
and large alpha the parity of the interpolated matrices keeps it accurate
(1e-15 at alpha = 1e3, gamma = 1e-8); at small alpha (1e-3) and tiny gamma the
truncation of the f0 layer in the theta basis is not (5.7e-7 at gamma = 1e-8,
measured against the independent reference; docs/crawling.md).

The error estimate is the difference between the roots at two resolutions
N < N' (the matrix at N is the leading block of the one at N', so both come
from one assembly); the mode count is raised until it is below
``tol * |V - Vm|``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize

from .errors import NoTravelingWave
from .galerkin import ENTRY_ACCURACY, SMALL_THETA, Discretisation, discretisation
from .parameters import CrawlingParameters
from .profiles import TravelingWave, VelocityCurve, _abs_integral, _build_wave, _work_auto

logger = logging.getLogger(__name__)

__all__ = [
    "SpeedSolution",
    "crawling_speed",
    "solve_traveling_wave",
    "solve_gamma_infinity",
    "velocity_curve",
    "DEFAULT_TOL",
    "MAX_MODES",
]

DEFAULT_TOL = 1e-10
#: largest mode count the automatic resolution may use (memory ~ N * quadrature nodes); also where
#: R1 needs the composite rule (eps below ~0.05: an assembly at N = 400, eps = 1e-3 takes ~1.5 s)
MAX_MODES = 400


@dataclass(frozen=True)
class SpeedSolution:
    """Speed of a traveling wave without profiles (the fast path).

    Attributes
    ----------
    V : float
        Speed (units chi c0 L / (2 eta)).
    departure : float
        V - Vm, solved for directly.
    error : float
        Estimated absolute error of V (and of V - Vm): the larger of the
        distance between the roots at two resolutions and what the accuracy
        of the matrix entries leaves of the root (first order; where V - Vm
        is a small difference of large terms, e.g. small alpha at tiny gamma,
        two resolutions share that error); never below 4 ulp of V - Vm.
    theta : float
        Edge exponent of the basis.
    n_modes : int
        Modes of the more resolved of the two solutions.
    coefficients : ndarray
        Jacobi coefficients of f (see :class:`TravelingWave`).
    evaluations : int
        Galerkin assemblies used.
    slope : float
        dG/dd at the root (reused by continuation).
    n_coarse : int
        Modes of the coarser solution (whose error the estimate is).
    """

    V: float
    departure: float
    error: float
    theta: float
    n_modes: int
    coefficients: np.ndarray
    evaluations: int
    slope: float = float("nan")
    n_coarse: int = 0


def _initial_modes(p: CrawlingParameters, tol: float) -> int:
    # boundary layers of the flow exp(-(1-|x|)/alpha) and the edge layers of
    # width eps of the traction both need ~1/sqrt(scale) modes; more digits
    # need proportionally more (measured convergence, docs/crawling.md); the
    # estimate is the coarse root's error, so the coarse N itself must meet tol
    # (1.2 per digit left the paper's point at the threshold: escalations)
    digits = max(-math.log10(tol), 4.0)
    n = 8 + digits * (1.6 + 0.25 / math.sqrt(p.alpha) + 0.25 / math.sqrt(p.epsilon))
    return int(min(max(n, 12), MAX_MODES * 3 // 4))


class _Root:
    """Root search for one parameter set at one resolution."""

    def __init__(self, p: CrawlingParameters, disc: Discretisation, n_coarse: int = 0):
        self.p, self.d = p, disc
        self.evaluations = 0
        # the Galerkin matrix at fewer modes is the leading block of this one: G of the coarse
        # discretisation at the root costs one more small solve, no assembly (the error estimate)
        self.n_coarse = n_coarse
        self.last: tuple | None = None

    def residual(self, dep: float) -> tuple[float, np.ndarray, float]:
        """G(dep), the coefficients of f and theta at V = Vm + dep."""
        p = self.p
        V = p.vm + dep
        s = self.d.system(V, p.gamma)
        self.evaluations += 1
        n = s.A.shape[0]
        rhs = np.zeros((n, 2))
        rhs[:, 0] = p.delta_v * s.rhs_x
        rhs[0, 1] = s.h0
        sol = np.linalg.solve(s.A, rhs)
        G = dep + sol[0, 0] / sol[0, 1]
        coef = sol[:, 0] + dep * sol[:, 1]
        if not np.isfinite(G):
            raise NoTravelingWave(f"singular Galerkin system at V = {V:.6g}")
        self.last = (dep, float(G), s.A, rhs, s)
        return float(G), coef, s.theta

    def coarse_residual(self, dep: float) -> tuple[float, float]:
        """G at N and at the leading n_coarse block, at dep (reusing the last system when it is there)."""
        if self.last is None or self.last[0] != dep:
            self.residual(dep)
        _, G, A, rhs, _ = self.last
        m = self.n_coarse
        sc = np.linalg.solve(A[:m, :m], rhs[:m])
        return G, float(dep + sc[0, 0] / sc[0, 1])

    def _pole_free_slogdet(self, dep: float):
        """The system at V = Vm + dep, and slogdet of its pole-free matrix."""
        s = self.d.system(self.p.vm + dep, self.p.gamma)
        self.evaluations += 1
        A0 = s.A.copy()
        A0[:, 0] = self.p.delta_v * s.rhs_x
        A0[0, 0] += dep * s.h0
        sign, logdet = np.linalg.slogdet(A0)
        return s, sign, logdet

    def pole_free(self, dep: float) -> float:
        return float(self._pole_free_slogdet(dep)[1])

    def secant(self, d0: float, slope: float | None, rtol: float, floor: float, maxiter: int = 30):
        """Secant on G from d0; returns (dep, coef, theta, slope) or None.

        Stops when the step is below ``rtol * |dep|`` or below ``floor`` (the
        round-off level of G): the error of a superlinear iteration is about
        its next step.
        """
        try:
            g0, c0, th0 = self.residual(d0)
            if g0 == 0.0:
                return d0, c0, th0, slope if slope else 1.0
            d1 = d0 - g0 / slope if slope and np.isfinite(slope) and slope != 0 else d0 - g0
            for _ in range(maxiter):
                g1, c1, th1 = self.residual(d1)
                if abs(d1 - d0) <= rtol * abs(d1) + floor or g1 == 0.0:
                    sl = (g1 - g0) / (d1 - d0) if d1 != d0 and g1 != g0 else (slope or 1.0)
                    return d1, c1, th1, sl
                if g1 == g0:
                    return None
                sl = (g1 - g0) / (d1 - d0)
                d2 = d1 - g1 / sl
                if not np.isfinite(d2) or abs(d2 - d1) > 4 * _scale(self.p) + 4 * abs(d1):
                    return None
                d0, g0, d1 = d1, g1, d2
        except (NoTravelingWave, np.linalg.LinAlgError):
            return None
        return None

    def bracket(self, d0: float, xtol: float) -> float:
        """Root of the pole-free sign function nearest to d0 (expanding brackets, Brent)."""
        s0 = self.pole_free(d0)
        h = 1e-3 * _scale(self.p)
        lo, hi = (d0, s0), (d0, s0)
        v_max = 50 * _scale(self.p) + abs(d0)
        while h < v_max:
            for side in (1, -1):
                d = d0 + side * h
                if math.isinf(self.p.gamma) and (self.p.vm + d) * (self.p.vm + d0) <= 0:
                    continue  # gamma = inf: V = 0 is degenerate
                s = self.pole_free(d)
                prev = hi if side > 0 else lo
                if s != prev[1]:
                    a, b = sorted((prev[0], d))
                    return optimize.brentq(self.pole_free_value, a, b, xtol=xtol, rtol=8.9e-16, maxiter=200)
                if side > 0:
                    hi = (d, s)
                else:
                    lo = (d, s)
            h *= 2
        raise NoTravelingWave(f"no traveling wave found for {self.p} with |V - Vm - {d0:.4g}| < {v_max:.3g}")

    def pole_free_value(self, dep: float) -> float:
        s, sign, logdet = self._pole_free_slogdet(dep)
        ref = np.linalg.slogdet(s.A)[1]
        return float(sign * math.exp(max(min(logdet - ref, 700.0), -700.0)))


def _scale(p: CrawlingParameters) -> float:
    return max(abs(p.vm), abs(p.delta_v), 1e-3)


def _solve_at(
    p: CrawlingParameters, n: int, d0: float, slope: float | None, tol: float, n_coarse: int = 0
) -> tuple[float, np.ndarray, float, float, int, float]:
    """Root at N modes: (dep, coef, theta, slope, evaluations, error estimate, floor).

    The estimate is the distance to the root of the leading ``n_coarse``
    block (``nan`` without it); the floor what the accuracy of the matrix
    entries leaves of the root (:func:`_matrix_floor`; at |theta| <
    ``SMALL_THETA`` with ``n_coarse``, else 0).
    """
    disc = discretisation(p.epsilon, p.alpha, n)
    root = _Root(p, disc, n_coarse)
    rtol = 1e-2 * tol
    floor = 2e-16 * _scale(p)  # round-off of G in the direct form
    res = root.secant(d0, slope, rtol, floor)
    if res is None:
        dep = root.bracket(d0, max(rtol * abs(d0), floor))
        res = root.secant(dep, None, rtol, floor) or (dep, *root.residual(dep)[1:], 1.0)
    dep, coef, th, sl = res
    err = float("nan")
    if n_coarse:
        G, G_coarse = root.coarse_residual(dep)
        err = abs(G_coarse - G) / abs(sl) if sl else float("inf")
        # both resolutions may agree to the bit: the departure's own rounding is the floor
        err = max(err, 4 * np.finfo(float).eps * abs(dep))
    # the floor's model (parity-breaking entry errors) is the regime of small theta, where V - Vm is
    # a small difference of large terms; at larger theta two resolutions see the matrices' errors
    # (checked against the reference) and the model, blind to the entries' decay, is pessimistic
    floor = _matrix_floor(root.last, sl) if n_coarse and abs(th) < SMALL_THETA else 0.0
    return dep, coef, th, sl, root.evaluations, err, floor


def _matrix_floor(last: tuple, slope: float) -> float:
    """Error of the root left by the accuracy of the matrix entries (first order, random signs).

    G = d + (A^-1 r)_0 / (A^-1 e)_0 (r: dV times the projection of -x/2, e:
    h0 e_0); an entry error dA moves (A^-1 v)_0 by -y^T dA A^-1 v with
    y = A^-T e_0. With independent errors of the sizes of
    :meth:`~.galerkin.PGSystem.entry_scale` times ``ENTRY_ACCURACY`` the
    root moves by the RMS of that sum over the entries, divided by dG/dd.
    Where V - Vm is a small difference of large terms (small alpha at tiny
    gamma) this is what limits it, and two resolutions do not see it.
    """
    _, _, A, rhs, s = last
    sol = np.linalg.solve(A, rhs)
    e0 = np.zeros(A.shape[0])
    e0[0] = 1.0
    y = np.linalg.solve(A.T, e0)
    S2 = (ENTRY_ACCURACY * s.entry_scale()) ** 2
    d_num, d_den = np.sqrt((y**2) @ S2 @ (sol**2))
    a, b = sol[0]
    return float((d_num / abs(b) + abs(a) * d_den / b**2) / abs(slope)) if slope else float("inf")


def crawling_speed(
    p: CrawlingParameters,
    *,
    tol: float = DEFAULT_TOL,
    v_guess: float | None = None,
    n_modes: int | None = None,
    slope: float | None = None,
    start_modes: int | None = None,
) -> SpeedSolution:
    """Speed of the traveling wave (no profiles): the fast entry point for fits and scans.

    Parameters
    ----------
    p : CrawlingParameters
        Non-dimensional parameters (``gamma = math.inf`` for the limit).
    tol : float
        Target relative error of ``V - Vm`` (the mode count is raised until the
        difference between two resolutions is below ``tol * |V - Vm|``).
    v_guess : float, optional
        Start of the root search (default Vm; Vm + dV/4 at gamma = inf).
    n_modes : int, optional
        Fixed mode count (the error estimate then uses ``n_modes`` and
        ``n_modes + max(8, n_modes/3)``).
    slope : float, optional
        dG/d(V - Vm) of a neighbouring solution (continuation).
    start_modes : int, optional
        Lowest mode count to try (continuation: the neighbour's ``n_coarse``
        skips resolutions known to be too coarse).

    Returns
    -------
    SpeedSolution
        The root at the finer of two resolutions N and N + max(8, N/3); its
        ``error`` is the distance to the root at N (whose Galerkin matrix is
        the leading block of the finer one: no extra assembly).

    Raises
    ------
    ValueError
        ``tol`` not in (0, 1).
    NoTravelingWave
        No root found, or the resolution needed exceeds ``MAX_MODES``.
    """
    if not (0 < tol < 1):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    trivial = _trivial(p, v_guess, tol)
    if trivial is not None:
        return trivial
    if v_guess is not None:
        d0 = float(v_guess) - p.vm
    else:
        d0 = p.delta_v / 4 if math.isinf(p.gamma) else 0.0
    n1 = _initial_modes(p, tol) if n_modes is None else int(n_modes)
    if n_modes is None and start_modes is not None:
        n1 = min(max(n1, int(start_modes)), MAX_MODES * 3 // 4)
    evals = 0
    while True:
        n2 = n1 + max(8, n1 // 3)
        if n_modes is None:
            n2 = min(n2, MAX_MODES)
        d2, c2, th2, sl, e, err, floor = _solve_at(p, n2, d0, slope, tol, n_coarse=n1)
        evals += e
        # more modes shrink the truncation part only, not what the matrices' accuracy leaves
        if err <= tol * abs(d2) or n_modes is not None or n2 >= MAX_MODES:
            break
        n1, d0, slope = n2, d2, sl
    err = max(err, floor)
    if err > tol * abs(d2) and n_modes is None:
        logger.warning(
            "crawling solver: estimated relative error %.1e of V - Vm above tol %.0e at %d modes for %s%s",
            err / abs(d2),
            tol,
            n2,
            p,
            " (limited by the accuracy of the matrix entries)" if floor >= err else "",
        )
    return SpeedSolution(
        V=p.vm + d2,
        departure=d2,
        error=err,
        theta=th2,
        n_modes=n2,
        coefficients=c2,
        evaluations=evals,
        slope=sl,
        n_coarse=n1,
    )


def _trivial(p: CrawlingParameters, v_guess: float | None, tol: float) -> SpeedSolution | None:
    """Exact answers: dV = 0 (f = 0, V = Vm), gamma = 0 (V = Vm, f = f0),
    Vm = 0 without a guess (the static wave V = 0, f = f0)."""
    if p.delta_v == 0.0:
        return SpeedSolution(
            V=p.vm, departure=0.0, error=0.0, theta=0.0, n_modes=2, coefficients=np.zeros(2), evaluations=0
        )
    if math.isinf(p.gamma):
        return None
    if p.gamma == 0.0 or (p.vm == 0.0 and (v_guess is None or v_guess == 0.0)):
        n = _initial_modes(p, tol) + 8
        s = discretisation(p.epsilon, p.alpha, n).system(p.vm, p.gamma)
        c = np.linalg.solve(s.A, p.delta_v * s.rhs_x)
        c[0] = 0.0  # f0 is odd: int f = 0 exactly
        return SpeedSolution(V=p.vm, departure=0.0, error=0.0, theta=s.theta, n_modes=n, coefficients=c, evaluations=1)
    return None


def solve_traveling_wave(
    p: CrawlingParameters,
    *,
    v_guess: float | None = None,
    n_modes: int | None = None,
    n_quad: int | None = None,
    weight: str = "matched",
    profiles: bool = True,
    n_profile: int = 201,
    xtol: float | None = None,
    tol: float = DEFAULT_TOL,
) -> TravelingWave:
    """Solve the traveling-wave problem for the elastic kernel.

    Parameters
    ----------
    p : CrawlingParameters
        Non-dimensional parameters (``gamma=math.inf`` for the gamma -> infinity
        limit, where ``f`` and ``W`` are returned multiplied by gamma).
    v_guess : float, optional
        Start of the root search (default Vm; for Vm = 0 the static wave V = 0
        is returned unless a non-zero guess is given).
    n_modes : int, optional
        Fixed number of Jacobi modes (default: automatic from ``tol``).
    n_quad : int, optional
        Ignored by the Galerkin solver (kept for compatibility); used by
        ``weight="sqrt"`` (legacy collocation).
    weight : {"matched", "sqrt"}
        "matched": the Petrov-Galerkin solver. "sqrt": the legacy collocation
        with the paper's fixed square-root weight (for comparison only).
    profiles : bool
        Compute u on and off the cell and W (a few tenths of a second).
    n_profile : int
        Number of (Chebyshev) points of the tabulated profiles.
    xtol : float, optional
        Legacy absolute tolerance on V; when given, ``tol`` becomes
        ``xtol / |V - Vm|``-like (``max(xtol / scale, 1e-14)``).
    tol : float
        Target relative error of V - Vm (default 1e-10).

    Returns
    -------
    TravelingWave
        With ``departure`` (V - Vm), ``error`` (estimate) and ``n_modes`` set.
    """
    if weight == "sqrt":
        from . import collocation

        return collocation.solve_traveling_wave(
            p,
            v_guess=v_guess,
            n_modes=n_modes,
            n_quad=n_quad,
            weight="sqrt",
            profiles=profiles,
            n_profile=n_profile,
            xtol=xtol if xtol is not None else 1e-14,
        )
    if weight != "matched":
        raise ValueError(f"weight must be 'matched' or 'sqrt', got {weight!r}")
    if xtol is not None:
        tol = min(max(xtol, 1e-14), 0.5)
    s = crawling_speed(p, tol=tol, v_guess=v_guess, n_modes=n_modes)
    w = _build_wave(p, s.V, s.theta, s.coefficients, n_profile, profiles)
    return dataclasses.replace(w, departure=s.departure, error=s.error, n_modes=s.n_modes)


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
    xtol: float | None = None,
    tol: float = DEFAULT_TOL,
) -> VelocityCurve:
    """V (and I, W) along ``values`` of parameter ``name`` by continuation.

    Each point starts from a predictor (polynomial extrapolation of the
    previous departures in the parameter) and the previous slope dG/dd, so a
    point costs about two assemblies per resolution; the Galerkin data that do
    not depend on V are reused within a point. A point where no wave is found
    is marked in ``failed`` (NaN values) and the curve goes on.
    """
    values = np.asarray(values, dtype=float)
    if name not in ("gamma", "alpha", "epsilon", "delta_v", "vm"):
        raise ValueError(f"cannot scan parameter {name!r}")
    if weight == "sqrt":
        from . import collocation

        return collocation.velocity_curve(
            p,
            name,
            values,
            n_modes=n_modes,
            n_quad=n_quad,
            work=work,
            weight="sqrt",
            xtol=xtol if xtol is not None else 1e-12,
        )
    if xtol is not None:
        tol = min(max(xtol, 1e-14), 0.5)
    n = len(values)
    V, I, W, th, err = (np.full(n, np.nan) for _ in range(5))
    failed = np.zeros(n, dtype=bool)
    evals, slope, hist, n_start = 0, None, [], None
    for k, val in enumerate(values):
        q = p.replace(**{name: float(val)})
        guess = _predict(hist, float(val), q)
        try:
            s = crawling_speed(q, tol=tol, v_guess=guess, n_modes=n_modes, slope=slope, start_modes=n_start)
        except (NoTravelingWave, np.linalg.LinAlgError) as exc:
            logger.warning("velocity_curve: %s = %.6g failed: %s", name, val, exc)
            failed[k] = True
            slope = None
            continue
        evals += s.evaluations
        slope = s.slope if np.isfinite(s.slope) else None
        n_start = s.n_coarse or None
        hist.append((float(val), s.V))
        V[k], th[k], err[k] = s.V, s.theta, s.error
        I[k] = _abs_integral(s.theta, s.coefficients)
        if work:
            W[k] = _work_auto(q, s.V, s.theta, s.coefficients)
    return VelocityCurve(name, values, V, I, W, th, evals, error=err, failed=failed)


def _predict(hist: list, val: float, q: CrawlingParameters) -> float | None:
    """Quadratic extrapolation of V in the (log of the) parameter from the last three points (Lagrange)."""
    if not hist:
        return None
    pts = hist[-3:]
    use_log = all(h[0] > 0 for h in pts) and val > 0
    xs = [math.log(h[0]) if use_log else h[0] for h in pts]
    x = math.log(val) if use_log else val
    if len(set(xs)) < len(xs):
        return float(pts[-1][1])
    out = 0.0
    for i, (xi, (_, yi)) in enumerate(zip(xs, pts)):
        li = 1.0
        for j, xj in enumerate(xs):
            if j != i:
                li *= (x - xj) / (xi - xj)
        out += li * yi
    return float(out)
