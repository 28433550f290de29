"""Fit of xi on a crawling cell: the paper's traveling-wave model, and a fallback.

A cell crawling at the measured speed ``V`` (m/s, along the normalised axis
``x``) is described by the crawling model of the paper (sections 3-4,
``docs/contact_model.md``), written at that speed in SI units::

    T(x) - w d/dx int g(|x - x'|/eps) T(x') dx' = xi v(x)     friction law + gel
    xi alpha^2 v''(x) = T(x)                                 force balance in the cell
    int T dx = 0 (v'(1) = v'(-1)),   v(1) - v(-1) = -dV      boundary conditions

with ``w = 3 xi V / (2 pi E_s)``, ``alpha^2 = 4 eta h / (xi L^2)`` and
``dV = v+ - v-``; the mean turnover follows, ``Vm = V - (v(1) + v(-1))/2``.
The flow is concentrated in tip layers ``alpha L / 2`` wide. :class:`CrawlingFlow`
solves it in the Jacobi basis of :class:`pipeline.model.contact.MotileProblem`
(the traction's tip singularity built in); the flow and the displacement are
linear in ``dV``.

:func:`fit_crawling` fits ``(xi, alpha, dV)`` jointly to the PIV flow (binned,
the model averaged over the PIV window the way PIV averages) and to the bead
displacements by maximum likelihood with unknown noise levels (concentrated
likelihood ``n_u log SS_u + n_v log SS_v``); the crawling solver then gives
the model's own speed for the fitted parameters (:mod:`pipeline.model.crawling`),
reported beside the measured one.  :func:`fit_measured_flow` is the fallback:
the traveling-wave displacement driven by the measured flow profile itself.

Both profile the likelihood over xi: the interval is the likelihood-ratio
one, and when the profile stays flat to the end of the search range (on a
soft gel under a fast cell the displacement saturates, ``u' -> -(L/2V) v``)
the bound on that side is infinite and the fit is flagged.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy import interpolate, optimize, special, stats

from ..numerics import jacobi_table
from . import contact

__all__ = [
    "MotileFitError",
    "FlowBins",
    "bin_flow",
    "CrawlingEstimate",
    "CrawlingFlow",
    "MotileFit",
    "fit_crawling",
    "fit_measured_flow",
    "predicted_speed",
]

log = logging.getLogger(__name__)


class MotileFitError(RuntimeError):
    """A motile model cannot be fitted to these data (the caller falls back or reports the sequence)."""


#: Gauss-Legendre points of the window average of the model flow per bin.
_N_WINDOW = 12
#: Positions (quantiles of its vectors) at which a bin's window average is taken.
_N_SPREAD = 4
#: Fewest fraction of its window (along the axis) that a PIV vector's texture must fill.
_MIN_FILL = 0.5
#: Chebyshev interpolation degree of the model flow handed to the displacement solve.
_N_FLOW = 128


@dataclass(frozen=True)
class FlowBins:
    """The PIV flow averaged in bins along the cell axis.

    Attributes
    ----------
    x : ndarray
        Mean normalised position of the vectors of each bin.
    v : ndarray
        Mean axial velocity (m/s).
    se : ndarray
        Its standard error (m/s): scatter of the per-frame-pair means.
    half_window : float
        Half the PIV window, normalised (``window / L``); 0: point samples.
    """

    x: np.ndarray
    v: np.ndarray
    se: np.ndarray
    half_window: float
    #: (B, Q) positions of the vectors of each bin (quantiles), over which the
    #: model's window average is averaged like the data; None: the bin mean.
    spread: np.ndarray | None = None
    #: (B, Q) half-lengths (normalised) of the texture the vectors at
    #: ``spread`` averaged (the PIV's own window weights); None: from the window.
    support: np.ndarray | None = None

    def averaging_rule(self):
        """Nodes (B, G) and weights (B, G) of the window average at each bin.

        With the PIV's measured support, the interval of that half-length
        centred at the vector (the window weight's first two moments along
        the axis).  Without it: a window that reaches past a tip only sees
        the cell, and PIV places its vector at the centroid of the part
        inside (pipeline.piv), so the averaged interval is the one, ending at
        the tip, whose middle is the vector's position.
        """
        h = self.half_window
        x = self.x[:, None] if self.spread is None else self.spread  # (B, Q)
        if self.support is not None:
            lo = np.maximum(x - self.support, -1.0)
            hi = np.minimum(x + self.support, 1.0)
        else:
            lo = np.maximum(x - h, -1.0)
            hi = np.minimum(x + h, 1.0)
            lo = np.where(x + h > 1.0, np.maximum(2.0 * x - 1.0, -1.0), lo)
            hi = np.where(x - h < -1.0, np.minimum(2.0 * x + 1.0, 1.0), hi)
        g, gw = np.polynomial.legendre.leggauss(_N_WINDOW)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        return mid[..., None] + half[..., None] * g, np.broadcast_to(gw / 2.0, x.shape + g.shape)


def bin_flow(flow_x, flow_v, flow_groups=None, n_bins=40, window=0.0, support=None) -> FlowBins:
    """Bin the PIV samples under the cell.

    Parameters
    ----------
    flow_x, flow_v : array_like
        Normalised positions and axial velocities (m/s) of the PIV vectors.
    flow_groups : array_like, optional
        Frame pair of each vector (standard errors from the per-pair means).
    n_bins : int
        Bins over ``[-1, 1]``.
    window : float
        PIV window, normalised half-width ``window_m / L``.
    support : array_like, optional
        Per vector, the half-length (normalised) of the texture its window
        averaged; used when finite for every vector (else ``window``).
        Vectors whose support is under half of ``window`` are left out.
    """
    fx = np.asarray(flow_x, dtype=float).ravel()
    fv = np.asarray(flow_v, dtype=float).ravel()
    g = (
        np.zeros(fx.size, int)
        if flow_groups is None
        else np.unique(np.asarray(flow_groups).ravel(), return_inverse=True)[1]
    )
    ok = np.isfinite(fx) & np.isfinite(fv) & (np.abs(fx) <= 1.0)
    sup = None if support is None else np.asarray(support, dtype=float).ravel()
    if sup is not None and (sup.shape != ok.shape or not np.all(np.isfinite(sup[ok]) & (sup[ok] > 0))):
        sup = None
    if sup is not None and window > 0:
        # a window whose texture fills less than half of it along the axis is
        # dominated by the cell end (taper, edge): measured 27 % off at a tip
        # of a synthetic crawling cell, 40 standard errors (docs/contact_model.md)
        ok &= sup >= _MIN_FILL * window
    fx, fv, g = fx[ok], fv[ok], g[ok]
    sup = None if sup is None else sup[ok]
    k = np.clip(((fx + 1.0) * 0.5 * n_bins).astype(int), 0, n_bins - 1)
    xs, vs, qs, hs, means, vec_se = [], [], [], [], [], []
    for b in range(n_bins):
        sel = k == b
        if sel.sum() < 2:
            continue
        means.append(np.array([fv[sel & (g == j)].mean() for j in np.unique(g[sel])]))
        vec_se.append(fv[sel].std(ddof=1) / math.sqrt(sel.sum()))
        xs.append(fx[sel].mean())
        qs.append(np.quantile(fx[sel], (np.arange(_N_SPREAD) + 0.5) / _N_SPREAD))
        if sup is not None:  # the support of the vectors at those quantiles (it shrinks toward a tip)
            order = np.argsort(fx[sel])
            hs.append(np.interp(qs[-1], fx[sel][order], sup[sel][order]))
        vs.append(fv[sel].mean())
    if len(xs) < 4:
        raise MotileFitError(f"motile fit: PIV vectors in only {len(xs)} of {n_bins} bins along the cell")
    scale = float(np.sqrt(np.mean(fv * fv))) if fv.size else 0.0
    ses = np.maximum(_bin_errors(means, np.array(vec_se)), max(1e-3 * scale, 1e-15))
    return FlowBins(np.array(xs), np.array(vs), ses, float(window), np.array(qs), None if sup is None else np.array(hs))


def _bin_errors(means, vector_se):
    """Standard error of each bin's mean flow from the scatter of its per-pair means.

    The vectors of one frame pair in a bin share that pair's error
    (overlapping windows), so a bin's error comes from the scatter between
    pairs.  That scatter, estimated from the few pairs of one bin, is itself
    uncertain (and undefined under 3 pairs): no bin is given less than the
    median between-pair scatter over the bins with at least 3 pairs (a bin
    with the vectors of 2 pairs that happened to agree claimed 10x the
    precision of its neighbours and pulled the crawling fit's xi 14 % low,
    docs/contact_model.md).  Without 3 pairs anywhere: the scatter of the
    vectors.
    """
    m = np.array([a.size for a in means])
    sd = np.array([a.std(ddof=1) if a.size > 2 else np.nan for a in means])
    if np.isfinite(sd).any():
        return np.fmax(sd, float(np.nanmedian(sd))) / np.sqrt(m)
    return vector_se


# --------------------------------------------------------------------------
# the crawling model at the measured speed
# --------------------------------------------------------------------------


def _second_antiderivative(n, theta, x):
    """``D_k(x) = int_{-1}^x (x - t) (1-t)^theta (1+t)^-theta P_k^(theta,-theta)(t) dt``, k = 1..n-1.

    Rodrigues' identity twice: ``D_k = (1-x)^(theta+2) (1+x)^(2-theta)
    P_{k-2}^(theta+2, 2-theta)(x) / (4 k (k-1))`` for k >= 2, and ``D_1 =
    -4 B((1+x)/2; 2-theta, 2+theta)`` (an incomplete beta function).
    """
    onep, onem = 1.0 + x, 1.0 - x
    out = np.empty((n - 1, x.size))
    z = np.clip(onep / 2.0, 0.0, 1.0)
    out[0] = -4.0 * special.betainc(2.0 - theta, 2.0 + theta, z) * special.beta(2.0 - theta, 2.0 + theta)
    if n > 2:
        w2 = onem ** (theta + 2.0) * onep ** (2.0 - theta)
        k = np.arange(2, n)[:, None]
        out[1:] = w2 * jacobi_table(n - 2, theta + 2.0, 2.0 - theta, x) / (4.0 * k * (k - 1.0))
    return out


def _third_antiderivative(n, theta, x):
    """``E_k(x) = int_{-1}^x D_k`` (see :func:`_second_antiderivative`), k = 1..n-1.

    ``E_1 = -8 [z B(z; 2-theta, 2+theta) - B(z; 3-theta, 2+theta)]``,
    ``E_2 = 4 B(z; 3-theta, 3+theta)`` (``z = (1+x)/2``) and, for k >= 3,
    ``E_k = -(1-x)^(theta+3) (1+x)^(3-theta) P_{k-3}^(theta+3, 3-theta) / (8 k (k-1) (k-2))``.
    """
    onep, onem = 1.0 + x, 1.0 - x
    z = np.clip(onep / 2.0, 0.0, 1.0)

    def ibeta(p, q):
        return special.betainc(p, q, z) * special.beta(p, q)

    out = np.empty((n - 1, x.size))
    out[0] = -8.0 * (z * ibeta(2.0 - theta, 2.0 + theta) - ibeta(3.0 - theta, 2.0 + theta))
    if n > 2:
        out[1] = 4.0 * ibeta(3.0 - theta, 3.0 + theta)
    if n > 3:
        w3 = onem ** (theta + 3.0) * onep ** (3.0 - theta)
        k = np.arange(3, n)[:, None]
        out[2:] = -w3 * jacobi_table(n - 3, theta + 3.0, 3.0 - theta, x) / (8.0 * k * (k - 1.0) * (k - 2.0))
    return out


@dataclass(frozen=True)
class CrawlingSolution:
    """Flow of the crawling model for ``dV = 1`` m/s (everything scales with dV).

    ``T / xi = weight * sum_{k>=1} c_k P_k``, ``v = a + b x + D[T/xi] / alpha^2``.
    """

    xi: float
    alpha: float
    coupling: float
    theta: float
    coefficients: np.ndarray  # c_1..c_{N-1} (m/s)
    a: float
    b: float

    def flow(self, x):
        """Lab-frame actin flow (m/s per m/s of dV) at normalised ``x`` in [-1, 1]."""
        x = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        d = _second_antiderivative(len(self.coefficients) + 1, self.theta, x.ravel())
        return (self.a + self.b * x.ravel() + self.coefficients @ d / self.alpha**2).reshape(x.shape)

    def displacement(self, x, problem: contact.MotileProblem):
        """Substrate displacement (m per m/s of dV) at normalised ``x`` in [-1, 1].

        Inside the cell ``du/dx = (L / 2V) (T/xi - v)`` (exact antiderivatives
        of the basis), plus ``u(0) = (L/2) int phi T`` by graded quadrature.
        """
        x = np.asarray(x, dtype=float).ravel()
        n = len(self.coefficients) + 1
        many = x.size > contact._N_GRID
        xs = contact._chebyshev_lobatto(contact._N_GRID) if many else x
        xin = np.concatenate((xs, [0.0]))
        c = self.coefficients
        anti_t = c @ contact._jacobi_antiderivative(n, self.theta, 1.0 + xin, 1.0 - xin)[1:]
        anti_v = self.a * xin + 0.5 * self.b * xin**2 + c @ _third_antiderivative(n, self.theta, xin) / self.alpha**2
        rel = anti_t - anti_v
        pref = contact.prefactor(problem.length_m, problem.young_modulus_pa)
        u0 = pref * self.xi * problem._potential_columns(self.theta, np.concatenate(([0.0], c))[:, None], 0.0)[0]
        u = u0 + 0.5 * problem.length_m / problem.cell_speed * (rel[:-1] - rel[-1])
        return np.interp(x, xs, u) if many else u

    def tip_flows(self):
        """``(v(-1), v(1))``."""
        v = self.flow(np.array([-1.0, 1.0]))
        return float(v[0]), float(v[1])


@dataclass(frozen=True)
class CrawlingFlow:
    """The crawling model of one sequence at its measured speed (see the module notes).

    The friction law + gel operator is the one of ``problem``
    (:meth:`pipeline.model.contact.MotileProblem.operator`, with its kernel
    correction on a gel of finite thickness), at ``problem.n_modes`` modes.
    """

    problem: contact.MotileProblem

    @classmethod
    def build(cls, cell_speed, length_m, track_width_m, young_modulus_pa, n_modes=None, kernel_correction=None):
        """The crawling model for ``V`` (m/s), ``L``, ``delta`` (m), ``E_s`` (Pa);
        ``n_modes`` Jacobi modes (default from ``eps``); ``kernel_correction``
        as in :meth:`pipeline.model.contact.MotileProblem.build`."""
        prob = contact.MotileProblem.build(
            np.zeros(0),
            lambda t: 0.0 * t,
            cell_speed,
            length_m,
            track_width_m,
            young_modulus_pa,
            n_modes=n_modes,
            kernel_correction=kernel_correction,
        )
        return cls.on(prob, prob.n_modes)

    @classmethod
    def on(cls, problem: contact.MotileProblem, n_modes: int):
        """The crawling model of ``problem``'s cell and gel with ``n_modes`` modes."""
        n = int(n_modes)
        n_quad = int(n + np.ceil(10.0 / np.arcsinh(problem.eps)) + 8)
        return cls(dataclasses.replace(problem, n_modes=n, n_quad=n_quad))

    @property
    def n_modes(self) -> int:
        return self.problem.n_modes

    def solve(self, xi, alpha) -> CrawlingSolution:
        """Flow and traction for the friction ``xi`` (Pa s/m) and ``alpha`` (``dV = 1``)."""
        n = self.n_modes
        # friction law + gel on mode k: sqrt(1 + pi^2 w^2) P_k^(-th,th) - w int (R1 - r') weight P_k
        w = self.problem.coupling(xi)
        op, th, x = self.problem.operator(w)
        d2 = _second_antiderivative(n, th, x)  # (n-1, n)
        lhs = np.zeros((n + 1, n + 1))
        lhs[:n, : n - 1] = op[:, 1:] - d2.T / alpha**2  # c_0 = 0: no net force
        lhs[:n, n - 1] = -1.0
        lhs[:n, n] = -x
        lhs[n, 0] = _second_antiderivative(2, th, np.array([1.0]))[0, 0] / alpha**2
        lhs[n, n] = 2.0
        rhs = np.zeros(n + 1)
        rhs[n] = -1.0  # v(1) - v(-1) = -dV
        y = np.linalg.solve(lhs, rhs)
        return CrawlingSolution(float(xi), float(alpha), float(w), th, y[: n - 1], float(y[n - 1]), float(y[n]))


# --------------------------------------------------------------------------
# fits
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class CrawlingEstimate:
    """The crawling model's parameters of a motile fit (SI units; NaN when it was not used).

    Attributes
    ----------
    alpha, alpha_low, alpha_high : float
        ``alpha`` (tip-layer width over L/2) and its likelihood-ratio interval.
    eta_h : float
        ``eta h = xi alpha^2 L^2 / 4`` (Pa s m).
    gamma : float
        ``gamma`` for the assumed contractile tension.
    delta_v, vm : float
        ``dV = v+ - v-`` and the mean turnover ``Vm`` (m/s).
    predicted_speed : float
        Speed of the crawling model with these parameters (m/s).
    """

    alpha: float = float("nan")
    alpha_low: float = float("nan")
    alpha_high: float = float("nan")
    eta_h: float = float("nan")
    gamma: float = float("nan")
    delta_v: float = float("nan")
    vm: float = float("nan")
    predicted_speed: float = float("nan")


@dataclass(frozen=True)
class MotileFit:
    """Result of a motile fit (SI units).

    Attributes
    ----------
    model : str
        ``"crawling"`` (the paper's traveling-wave model fitted to flow and
        beads) or ``"measured flow"`` (fallback: the measured flow profile
        drives the traveling-wave displacement).
    xi, xi_low, xi_high : float
        Best xi and its profile-likelihood interval (Pa s/m); a bound the
        data do not determine is 0 or inf.
    identifiability : str
        ``"determined"``, ``"lower bound only"``, ``"upper bound only"`` or
        ``"undetermined"``.
    interval : str
        What the interval is.
    coupling : float
        ``w = 3 xi V / (2 pi E_s)`` at the best xi.
    flow_series : ndarray
        Chebyshev series of the model flow (m/s) that drives the displacement.
    crawling : CrawlingEstimate
        The crawling model's parameters (NaN for the fallback).
    fallback_reason : str
        Why the crawling model was not used ("" when it was).
    """

    model: str
    xi: float
    xi_low: float
    xi_high: float
    identifiability: str
    interval: str
    coupling: float
    model_u: np.ndarray
    flow_series: np.ndarray
    crawling: CrawlingEstimate = CrawlingEstimate()
    fallback_reason: str = ""


def _threshold(confidence):
    return float(stats.chi2.ppf(confidence, 1))


def _profile_interval(log_grid, cost, confidence):
    """Likelihood-ratio interval of a profiled cost ``-2 log L`` on a log grid.

    Returns ``(best, low, high, identifiability)``; a side on which the cost
    never rises by the chi-square threshold within the grid is unbounded.
    """
    j = int(np.argmin(cost))
    best = log_grid[j]
    if 0 < j < len(log_grid) - 1:  # parabolic refinement
        f0, f1, f2 = cost[j - 1], cost[j], cost[j + 1]
        den = f0 - 2 * f1 + f2
        if den > 0:
            best = log_grid[j] + 0.5 * (f0 - f2) / den * (log_grid[1] - log_grid[0])
    thr = cost[j] + _threshold(confidence)

    def crossing(idx):
        for a, b in zip(idx[:-1], idx[1:]):
            if cost[b] > thr >= cost[a]:
                return log_grid[a] + (thr - cost[a]) / (cost[b] - cost[a]) * (log_grid[b] - log_grid[a])
        return None

    hi = crossing(list(range(j, len(log_grid))))
    lo = crossing(list(range(j, -1, -1)))
    if lo is None and hi is None:
        flag = "undetermined"
    elif hi is None:
        flag = "lower bound only"
    elif lo is None:
        flag = "upper bound only"
    else:
        flag = "determined"
    return (math.exp(best), 0.0 if lo is None else math.exp(lo), math.inf if hi is None else math.exp(hi), flag)


def _end_slopes(x, half_window):
    """Weights (2, B) that give the flow's slope at each end from the bin values.

    The slope of the line through the end bin fitted (least squares) to the
    bins within one PIV window of it (at least 3): the vectors there average
    overlapping windows, so a shorter run of bins has no independent slope.
    """
    out = np.zeros((2, x.size))
    for side, e in ((0, 0), (1, x.size - 1)):
        dist = np.abs(x - x[e])
        near = np.flatnonzero(dist <= max(2.0 * half_window, np.sort(dist)[min(2, x.size - 1)]))
        dx = x[near] - x[e]
        den = float(dx @ dx)
        if den > 0:
            out[side, near] = dx / den
            out[side, e] -= dx.sum() / den
    return out


@dataclass(frozen=True)
class _MeasuredProfile:
    """The measured flow as a function of normalised x.

    Between the outermost bins a shape-preserving cubic through the bin means
    (linear interpolation of a curved tip layer errs by h^2 v''/8, ~0.3 % of
    the tip flow at 40 bins), or the linear one (``linear``: the profile is
    then linear in the bin values).  Beyond them, out to the tips, where PIV
    saw no texture, the straight line through the end bin with the slope of
    the bins within a window of it: a cubic continued past its last interval
    grows as the cube of the distance (it put 2.4 um/s at the tip of a cell
    whose flow nowhere exceeds 0.07 um/s, and xi 100x low).
    """

    x: np.ndarray
    v: np.ndarray
    half_window: float
    linear: bool = False

    @classmethod
    def of(cls, bins: FlowBins, values=None, linear=False):
        return cls(bins.x, bins.v if values is None else np.asarray(values, float), bins.half_window, linear)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        x, v = self.x, self.v
        inner = np.interp(t, x, v) if self.linear else interpolate.PchipInterpolator(x, v)(np.clip(t, x[0], x[-1]))
        slope = _end_slopes(x, self.half_window) @ v
        out = np.where(t < x[0], v[0] + slope[0] * (t - x[0]), inner)
        return np.where(t > x[-1], v[-1] + slope[1] * (t - x[-1]), out)


def fit_measured_flow(prob: contact.MotileProblem, u, n_beads, bins: FlowBins, xi0, settings) -> MotileFit:
    """Fallback motile fit: the measured flow profile drives the displacement; xi scanned.

    ``prob`` evaluates at the bead positions; ``u`` are their displacements
    (m).  The interval joins the likelihood-ratio interval of the beads and,
    by the delta method, the standard errors of the binned flow (the
    displacement is linear in the flow, so ``d log xi / d v_b`` follows from
    the displacements of the bins' hat functions).
    """
    profile = _MeasuredProfile.of(bins)
    single = prob.with_flow(profile)
    span = settings.xi_search_decades * math.log(10.0)
    grid = math.log(xi0) + np.linspace(-span, span, settings.motile_scan)
    ss = np.array([np.sum((single.displacement(math.exp(t)) - u) ** 2) for t in grid])
    if not np.all(np.isfinite(ss)):
        raise MotileFitError("motile fit: the traveling-wave displacement is not finite on the xi grid")
    cost = n_beads * np.log(ss / ss.min())
    xi, lo, hi, flag = _profile_interval(grid, cost, settings.confidence)
    res = optimize.minimize_scalar(
        lambda t: float(np.sum((single.displacement(math.exp(t)) - u) ** 2)),
        bounds=(math.log(xi) - 0.1, math.log(xi) + 0.1),
        method="bounded",
        options={"xatol": 1e-6},
    )
    if flag == "determined":
        xi = math.exp(res.x)
        lo, hi = _widen_by_flow(prob, u, bins, xi, lo, hi, settings.confidence)
    model_u = single.displacement(xi)
    text = (
        f"{100 * settings.confidence:g}% profile-likelihood interval over {n_beads} beads, "
        f"with the flow profile's standard errors (delta method)"
    )
    series = np.polynomial.chebyshev.Chebyshev.interpolate(profile, _N_FLOW, domain=[-1, 1]).coef
    return MotileFit("measured flow", xi, lo, hi, flag, text, float(prob.coupling(xi)), model_u, series)


def coarse_xi(prob: contact.MotileProblem, u, n_beads, bins: FlowBins, decades=(4, 16)):
    """A start for xi (Pa s/m) when no static estimate is usable: the lowest
    decade whose traveling-wave displacement, driven by the measured flow,
    fits the beads as well as the best one (the start of the plateau when the
    displacement saturates at large xi)."""
    single = prob.with_flow(_MeasuredProfile.of(bins))
    grid = 10.0 ** np.arange(decades[0], decades[1] + 1, dtype=float)
    ss = np.array([np.sum((single.displacement(xi) - u) ** 2) for xi in grid])
    good = n_beads * np.log(ss / np.nanmin(ss)) < _threshold(0.95)
    return float(grid[np.flatnonzero(good)[0]])


def _widen_by_flow(prob, u, bins, xi, lo, hi, confidence, h=0.02):
    """Join the bead interval [lo, hi] and the flow's delta-method spread of log xi."""
    eye = np.eye(bins.x.size)
    # the profile is not linear in the bin values (shape-preserving slopes):
    # its response to each bin is taken from the linear-interpolation hats
    hats = np.stack(
        [
            np.polynomial.chebyshev.Chebyshev.interpolate(
                _MeasuredProfile.of(bins, e, linear=True), _N_FLOW, domain=[-1, 1]
            ).coef
            for e in eye
        ],
        axis=1,
    )
    t = math.log(xi)
    um, u0, up = (prob.displacement_basis(math.exp(t + d), hats) for d in (-h, 0.0, h))  # (B, n)
    m0 = bins.v @ u0
    r = u - m0
    d1 = (up - um) / (2 * h)  # dU/dt per bin
    d2 = (up - 2 * u0 + um) / h**2
    m1, m2 = bins.v @ d1, bins.v @ d2
    s_tt = float(np.sum(m1 * m1 - r * m2))
    if not s_tt > 0:
        return lo, hi
    s_tv = u0 @ m1 - d1 @ r  # (B,)
    sigma = float(np.sqrt(np.sum((s_tv / s_tt * bins.se) ** 2)))
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    lo_t = t - math.hypot(t - math.log(lo), z * sigma)
    hi_t = t + math.hypot(math.log(hi) - t, z * sigma)
    return math.exp(lo_t), math.exp(hi_t)


@dataclass
class _CrawlingCost:
    """Concentrated likelihood ``-2 log L`` of (log xi, log alpha), dV profiled out."""

    flow: CrawlingFlow
    prob: contact.MotileProblem
    u: np.ndarray
    n_beads: int
    bins: FlowBins
    nodes: np.ndarray
    weights: np.ndarray
    evaluations: int = 0

    def __call__(self, log_xi, log_alpha, full=False):
        self.evaluations += 1
        try:
            sol = self.flow.solve(math.exp(log_xi), math.exp(log_alpha))
            u_hat = sol.displacement(self.prob.points, self.prob)
            v_hat = np.sum(sol.flow(self.nodes) * self.weights, axis=-1).mean(axis=-1)
        except (np.linalg.LinAlgError, FloatingPointError, ValueError):
            return (math.inf, None) if full else math.inf
        s = 1.0 / self.bins.se
        vu, vv, yu, yv = u_hat, v_hat * s, self.u, self.bins.v * s
        n_v = len(yv)
        dv = float(vv @ yv) / float(vv @ vv)  # flow only, then iterate the weights
        for _ in range(6):
            ssu = max(float(np.sum((yu - dv * vu) ** 2)), 1e-300)
            ssv = max(float(np.sum((yv - dv * vv) ** 2)), 1e-300)
            au, av = self.n_beads / ssu, n_v / ssv
            dv = (au * float(vu @ yu) + av * float(vv @ yv)) / (au * float(vu @ vu) + av * float(vv @ vv))
        ssu = max(float(np.sum((yu - dv * vu) ** 2)), 1e-300)
        ssv = max(float(np.sum((yv - dv * vv) ** 2)), 1e-300)
        cost = self.n_beads * math.log(ssu) + n_v * math.log(ssv)
        if not math.isfinite(cost):
            cost = math.inf
        return (cost, (sol, dv)) if full else cost

    def profile(self, log_xi, log_alpha0, width=1.0):
        """min over log alpha near ``log_alpha0``: (cost, log alpha)."""
        res = optimize.minimize_scalar(
            lambda a: self(log_xi, a),
            bounds=(log_alpha0 - width, log_alpha0 + width),
            method="bounded",
            options={"xatol": 0.01},
        )
        return float(res.fun), float(res.x)


def _profile_side(cost: _CrawlingCost, t0, a0, j0, direction, max_span, threshold):
    """Walk the profiled cost away from the optimum ``(t0, a0)``; returns the
    threshold crossing in log xi, or None if the cost stays below it within
    ``max_span`` (the data bound xi on this side only)."""
    steps = [0.03, 0.08, 0.2, 0.45, 1.0, 2.0, 4.0]
    prev_t, prev_d, a = t0, 0.0, a0
    for step in steps:
        if step > max_span:
            step = max_span
        t = t0 + direction * step
        jp, a = cost.profile(t, a)
        d = jp - j0
        if d > threshold:
            # sqrt of the rise is ~linear in log xi near a quadratic minimum
            r0, r1 = math.sqrt(max(prev_d, 0.0)), math.sqrt(d)
            return prev_t + (t - prev_t) * (math.sqrt(threshold) - r0) / (r1 - r0)
        prev_t, prev_d = t, d
        if step >= max_span:
            return None
    return None


def _crawling_optimum(cost, xi0, settings):
    """Best (log xi, log alpha): a scan over alpha and a few octaves of xi, then Nelder-Mead."""
    lo_a, hi_a = (math.log(a) for a in settings.crawling_alpha_range)
    ga = np.linspace(lo_a, hi_a, settings.crawling_alpha_scan)
    gx = math.log(xi0) + np.log([0.25, 0.5, 1.0, 2.0, 4.0])
    table = np.array([[cost(tx, ta) for ta in ga] for tx in gx])
    if not np.isfinite(table).any():
        raise MotileFitError("motile fit: the crawling model cannot be solved on this sequence")
    i, j = np.unravel_index(np.argmin(table), table.shape)
    if j in (0, len(ga) - 1):
        raise MotileFitError(
            f"motile fit: the crawling model's best alpha lies at the edge of the range "
            f"{settings.crawling_alpha_range}: the flow has no tip layers it can resolve"
        )
    res = optimize.minimize(
        lambda p: cost(p[0], p[1]),
        x0=[gx[i], ga[j]],
        method="Nelder-Mead",
        options={
            "xatol": 2e-4,
            "fatol": 1e-3,
            "maxiter": 150,
            "initial_simplex": [[gx[i], ga[j]], [gx[i] + 0.1, ga[j]], [gx[i], ga[j] + 0.1]],
        },
    )
    t_best, a_best = float(res.x[0]), float(res.x[1])
    if not lo_a < a_best < hi_a:
        raise MotileFitError(
            f"motile fit: the crawling model's alpha = {math.exp(a_best):.3g} leaves the range "
            f"{settings.crawling_alpha_range}"
        )
    return t_best, a_best


def fit_crawling(prob: contact.MotileProblem, u, n_beads, bins: FlowBins, xi0, settings) -> MotileFit:
    """Fit the crawling model (xi, alpha, dV) jointly to the binned flow and the beads.

    Parameters
    ----------
    prob : MotileProblem
        The traveling-wave displacement at the bead positions, measured V.
    u : ndarray
        Bead displacements (m).
    n_beads : int
        Independent beads (the likelihood's count for the displacements).
    bins : FlowBins
        Binned PIV flow.
    xi0 : float
        Starting xi (Pa s/m), e.g. the fallback's.
    settings : FitSettings

    Raises
    ------
    MotileFitError
        When the model cannot be fitted (then use :func:`fit_measured_flow`).
    """
    eps = prob.eps
    flow = CrawlingFlow.on(prob, int(math.ceil(18.0 / math.asinh(eps))) + 8)  # ~1e-8: ample for a fit
    nodes, weights = bins.averaging_rule()
    cost = _CrawlingCost(flow, prob, np.asarray(u, float), int(n_beads), bins, nodes, weights)
    t_best, a_best = _crawling_optimum(cost, xi0, settings)
    j_min, (sol, dv) = cost(t_best, a_best, full=True)
    thr = _threshold(settings.confidence)
    span = settings.xi_search_decades * math.log(10.0)
    hi_t = _profile_side(cost, t_best, a_best, j_min, +1, span, thr)
    lo_t = _profile_side(cost, t_best, a_best, j_min, -1, span, thr)
    flag = {
        (True, True): "determined",
        (True, False): "upper bound only",
        (False, True): "lower bound only",
        (False, False): "undetermined",
    }[(hi_t is not None, lo_t is not None)]
    lo = 0.0 if lo_t is None else math.exp(lo_t)
    hi = math.inf if hi_t is None else math.exp(hi_t)
    # alpha's interval: the same walk with xi profiled out (cheaper: xi from the best)
    a_int = [_alpha_side(cost, t_best, a_best, j_min, d, thr) for d in (-1, 1)]
    xi, alpha = math.exp(t_best), math.exp(a_best)
    v_m, v_p = sol.tip_flows()
    V, L = prob.cell_speed, prob.length_m
    vm = V - 0.5 * dv * (v_m + v_p)
    tension = settings.contractile_tension_n_per_m
    gamma = 3.0 * tension / (math.pi * L * prob.young_modulus_pa)
    eta_h = xi * alpha**2 * L**2 / 4.0
    log.info(
        "crawling fit: xi = %.3g Pa s/m [%.3g, %.3g] (%s), alpha = %.3g, dV = %.3g um/s, Vm = %.3g um/s, "
        "%d evaluations",
        xi,
        lo,
        hi,
        flag,
        alpha,
        dv * 1e6,
        vm * 1e6,
        cost.evaluations,
    )
    text = (
        f"{100 * settings.confidence:g}% profile-likelihood interval (crawling model; flow and "
        f"{n_beads} beads, noise levels estimated)"
    )
    series = dv * np.polynomial.chebyshev.Chebyshev.interpolate(sol.flow, _N_FLOW, domain=[-1, 1]).coef
    if prob.kernel_correction is not None:
        log.warning(
            "the predicted speed is the half-space crawling model's (the crawling solver has no "
            "finite-thickness kernel); xi and the flow were fitted with the gel's layer kernel"
        )
    return MotileFit(
        "crawling",
        xi,
        lo,
        hi,
        flag,
        text,
        float(sol.coupling),
        dv * sol.displacement(prob.points, prob),
        series,
        CrawlingEstimate(
            alpha,
            a_int[0],
            a_int[1],
            eta_h,
            gamma,
            dv,
            vm,
            predicted_speed(alpha, gamma, dv, vm, V, L, eps, eta_h, tension),
        ),
    )


def _alpha_side(cost, t0, a0, j0, direction, threshold):
    """Bound of alpha's likelihood-ratio interval on one side, xi held at its best
    (a conditional interval, narrower than the profile one when the two are
    correlated); inf/0 if not reached within a factor 10."""
    prev, prev_d = a0, 0.0
    for step in (0.05, 0.15, 0.4, 1.0, 2.3):
        a = a0 + direction * step
        d = cost(t0, a) - j0
        if d > threshold:
            r0, r1 = math.sqrt(max(prev_d, 0.0)), math.sqrt(d)
            return math.exp(prev + (a - prev) * (math.sqrt(threshold) - r0) / (r1 - r0))
        prev, prev_d = a, d
    return math.inf if direction > 0 else 0.0


def predicted_speed(alpha, gamma, delta_v, vm, measured_speed, length_m, eps, eta_h, tension):
    """Speed (m/s) of the paper's crawling model with these parameters (crawling solver).

    The velocity unit is ``h chi c0 L / (2 eta h)`` for the assumed tension;
    the root nearest to the measured speed is taken.
    """
    from .. import crawling

    unit = tension * length_m / (2.0 * eta_h)
    p = crawling.CrawlingParameters(epsilon=eps, alpha=alpha, gamma=gamma, delta_v=delta_v / unit, vm=vm / unit)
    try:
        wave = crawling.solve_traveling_wave(p, v_guess=measured_speed / unit, profiles=False)
    except (crawling.NoTravelingWave, ValueError) as exc:  # no wave near the measured speed
        log.warning("crawling solver: %s", exc)
        return float("nan")
    return float(wave.V * unit)
