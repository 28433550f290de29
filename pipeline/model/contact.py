"""Elastic contact of a cell on a thin adhesive track on a soft gel.

The gel is a semi-infinite incompressible elastic half-space (Young modulus
``E_s``); the cell spreads over ``[-L/2, L/2]`` along a track of width
``delta`` and exerts the axial traction ``T(x)`` (Pa).  Averaged over the
track width, the axial surface displacement is (paper, eqs. disp1D and
dispkernel)::

    u(x) = (L/2) int_{-1}^{1} phi((x' - x)/eps) T(x') dx'

in the normalised coordinate ``x = 2 (s - c)/L`` with ``eps = 2 delta/L`` and
the kernel ``phi(s) = 3 arcsch(|s|) / (2 pi E_s)``.  With the friction law
``T = xi (v - v_substrate)`` this module gives:

* the kernels :func:`phi`, :func:`phi_0` (plane strain, ``|s| << 1``) and
  :func:`phi_inf` (plane stress, ``|s| >> 1``);
* the moments of ``g(s) = arcsch(|s|/eps)`` over the cell, in closed forms
  rearranged so that no two large terms cancel, for ``x`` inside and outside
  ``[-1, 1]``: :func:`m0` (``int g dx'``), :func:`m1` (``int (x'-x) g dx'``)
  and :func:`first_moment` (``int x' g dx' = x m0 + m1``, the static
  displacement of a linear flow);
* the static displacement of a linear flow ``v = v1 x`` in the exact form and
  in the paper's printed form (which drops ``m1``), :func:`static_displacement`;
* the static displacement of any flow profile, :func:`flow_displacement`
  (singularity subtraction + graded Gauss-Legendre);
* the traveling-wave (motile) displacement, :func:`motile_displacement` and
  the reusable :class:`MotileProblem`.

Everything takes arrays and broadcasts; lengths are in m, speeds in m/s,
``E_s`` in Pa, ``xi`` in Pa*s/m, displacements in m.  See
``docs/contact_model.md`` for the derivations and the paper's errors.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..numerics import gauss_legendre

__all__ = [
    "phi",
    "phi_0",
    "phi_inf",
    "arcsch",
    "m0",
    "m1",
    "first_moment",
    "segment_m0",
    "prefactor",
    "static_displacement",
    "static_displacement_at",
    "flow_integral",
    "flow_displacement",
    "MotileProblem",
    "motile_displacement",
]

#: Beyond |x| = _FAR the first moment is computed by Gauss-Legendre quadrature
#: of a positive, smooth integrand: the closed form loses ~2 log10(|x|) digits
#: to cancellation there (see docs/contact_model.md).
_FAR = 2.0
#: Gauss-Legendre nodes of that far-field quadrature: the nearest singularity
#: is at least 1 away from [0, 1] (Bernstein ellipse rho >= 5.8), so the error
#: is below rho**(-2n) ~ 1e-30.
_N_FAR = 20
#: Points per block in the quadratures (bounds memory to ~10 MB per array).
_CHUNK = 4096


# --------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------

def _asinh_ratio(num, den):
    """``arcsinh(num/den)`` for ``num, den >= 0`` without overflow.

    ``num/den = inf`` (``den = 0``) gives ``inf``.
    """
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        r = num / den
        # arcsinh(r) = log(2 r) + O(r**-2): exact in double beyond 1e8.
        big = np.log(2.0 * num) - np.log(den)
        return np.where(r > 1e8, big, np.arcsinh(np.where(r > 1e8, 0.0, r)))


def arcsch(z):
    """Inverse hyperbolic cosecant of ``|z|``, ``arcsinh(1/|z|)``; ``inf`` at 0."""
    return _asinh_ratio(1.0, np.abs(z))


def phi(s, young_modulus_pa):
    """Thin-track kernel ``phi(s) = 3 arcsch(|s|) / (2 pi E_s)``.

    Parameters
    ----------
    s : array_like
        Axial distance divided by the track width, ``(x' - x)/delta``.
    young_modulus_pa : float
        Young modulus ``E_s`` of the gel (Pa).

    Returns
    -------
    ndarray
        Kernel (1/Pa); ``inf`` at ``s = 0`` (integrable log singularity).
    """
    return 3.0 * arcsch(s) / (2.0 * np.pi * young_modulus_pa)


def phi_0(s, young_modulus_pa):
    """Plane-strain limit of :func:`phi` for ``|s| << 1``: ``-3 log(|s|/2) / (2 pi E_s)`` (1/Pa)."""
    with np.errstate(divide="ignore"):
        return -3.0 * np.log(np.abs(np.asarray(s, dtype=float)) / 2.0) / (2.0 * np.pi * young_modulus_pa)


def phi_inf(s, young_modulus_pa):
    """Plane-stress limit of :func:`phi` for ``|s| >> 1``: ``3 / (2 pi E_s |s|)`` (1/Pa)."""
    with np.errstate(divide="ignore"):
        return 3.0 / (2.0 * np.pi * young_modulus_pa * np.abs(np.asarray(s, dtype=float)))


# --------------------------------------------------------------------------
# antiderivatives of g(s) = arcsch(s/eps) = arcsinh(eps/s), s >= 0
#   H(s) = int_0^s g = s g(s) + eps arcsinh(s/eps)
#   F(s) = int_0^s t g(t) dt = (s^2/2) g(s) + (eps/2) (sqrt(s^2+eps^2) - eps)
# and their differences written without cancellation (docs/contact_model.md).
# --------------------------------------------------------------------------

def _sg(s, eps):
    """``s * g(s)`` with its limit 0 at ``s = 0``."""
    with np.errstate(invalid="ignore"):
        return np.where(s > 0, s * _asinh_ratio(eps, s), 0.0)


def _H(s, eps):
    return _sg(s, eps) + eps * _asinh_ratio(s, eps)


def _F(s, eps):
    r = np.hypot(s, eps)
    with np.errstate(invalid="ignore"):
        return 0.5 * s * _sg(s, eps) + 0.5 * eps * s * s / (r + eps)


def _H_diff(a, b, d, eps):
    """``H(b) - H(a)`` for ``0 <= a <= b``, ``d = b - a`` given exactly."""
    ra, rb = np.hypot(a, eps), np.hypot(b, eps)
    with np.errstate(invalid="ignore", divide="ignore"):
        # a (g(a) - g(b)), g(a) - g(b) = arcsinh(eps d (a+b) / (a b (ra+rb)))
        t_a = np.where(a > 0, a * _asinh_ratio(eps * d * (a + b), a * b * (ra + rb)), 0.0)
        # eps (arcsinh(b/eps) - arcsinh(a/eps))
        t_s = eps * _asinh_ratio(d * (a + b), b * ra + a * rb)
        out = d * _asinh_ratio(eps, b) - t_a + t_s
    return np.where(d > 0, out, 0.0)


def _F_diff(a, b, d, eps):
    """``F(b) - F(a)`` for ``0 <= a <= b``, ``d = b - a`` given exactly."""
    ra, rb = np.hypot(a, eps), np.hypot(b, eps)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_a = np.where(a > 0, a * a * _asinh_ratio(eps * d * (a + b), a * b * (ra + rb)), 0.0)
        out = 0.5 * (d * (a + b) * _asinh_ratio(eps, b) - t_a) + 0.5 * eps * d * (a + b) / (ra + rb)
    return np.where(d > 0, out, 0.0)


def _check_eps(eps):
    eps = np.asarray(eps, dtype=float)
    if np.any(~(eps > 0)) or np.any(~np.isfinite(eps)):
        raise ValueError(f"eps = 2 delta / L must be positive and finite, got {eps}")
    return eps


def m0(x, eps):
    """Zeroth moment ``M0(x) = int_{-1}^{1} arcsch(|x' - x|/eps) dx'``.

    The paper's ``M0^eps``; its printed form holds only for ``|x| <= 1``
    (``log`` of a negative number outside), this one for every real ``x``.

    Parameters
    ----------
    x : array_like
        Normalised axial position (inside or outside the cell).
    eps : array_like
        Aspect ratio ``2 delta / L`` (> 0).

    Returns
    -------
    ndarray
        ``M0`` (dimensionless), even in ``x``, ~``2 eps/|x|`` far away.
    """
    eps = _check_eps(eps)
    ax = np.abs(np.asarray(x, dtype=float))
    ax, eps = np.broadcast_arrays(ax, eps)
    inside = ax <= 1.0
    a_in = np.where(inside, 1.0 - ax, 0.0)
    # Inside: a sum of two positive terms.  Outside: H(|x|+1) - H(|x|-1)
    # without cancellation.
    out_in = _H(a_in, eps) + _H(np.where(inside, 1.0 + ax, 0.0), eps)
    a_out = np.where(inside, 0.0, ax - 1.0)
    out_out = _H_diff(a_out, a_out + 2.0, np.full_like(ax, 2.0), eps)
    return np.where(inside, out_in, out_out)


def m1(x, eps):
    """First centred moment ``M1(x) = int_{-1}^{1} (x' - x) arcsch(|x' - x|/eps) dx'``.

    Equal to ``F(|1 - x|) - F(|1 + x|)`` with
    ``F(a) = (a^2/2) arcsch(a/eps) + (eps/2)(sqrt(eps^2 + a^2) - eps)``; odd in
    ``x``.  Far outside the cell ``M1 ~ -x M0``: take the static displacement
    from :func:`first_moment`, not from ``x M0 + M1``.
    """
    eps = _check_eps(eps)
    x = np.asarray(x, dtype=float)
    ax = np.abs(x)
    ax, eps = np.broadcast_arrays(ax, eps)
    inside = ax <= 1.0
    a = np.where(inside, 1.0 - ax, ax - 1.0)
    d = np.where(inside, 2.0 * ax, 2.0)
    return -np.sign(x) * _F_diff(a, a + d, d, eps)


def first_moment(x, eps):
    """``N1(x) = int_{-1}^{1} x' arcsch(|x' - x|/eps) dx' = x M0(x) + M1(x)``.

    The static displacement of the linear flow ``v = v1 x`` is
    ``3 L xi v1 N1(x) / (4 pi E_s)``.  Odd in ``x``; ~``2 eps/(3 x^2)`` far
    away, where ``x M0`` and ``M1`` cancel to all digits: this function uses a
    rearranged closed form for ``|x| < 2`` and, beyond, a Gauss-Legendre
    quadrature of ``int_0^1 t [g(x-t) - g(x+t)] dt`` whose integrand is
    positive and analytic (relative error ~1e-16).

    Parameters
    ----------
    x : array_like
        Normalised axial position.
    eps : array_like
        Aspect ratio ``2 delta / L`` (> 0).
    """
    eps = _check_eps(eps)
    x = np.asarray(x, dtype=float)
    ax, eps = np.broadcast_arrays(np.abs(x), eps)
    inside = ax <= 1.0
    near = (ax > 1.0) & (ax < _FAR)
    far = ax >= _FAR
    out = np.zeros(ax.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        # inside: a = 1-|x|, b = 1+|x|
        # N1 = (ab/2)(g(a)-g(b)) + eps x (S(a)+S(b)) - 2 eps x/(ra+rb)
        a = np.where(inside, 1.0 - ax, ax - 1.0)
        b = np.where(inside, 1.0 + ax, ax + 1.0)
        ra, rb = np.hypot(a, eps), np.hypot(b, eps)
        ab = a * b
        dg = np.where(ab > 0, 0.5 * ab * _asinh_ratio(4.0 * eps * ax, ab * (ra + rb)), 0.0)
        t_r = 2.0 * eps * ax / (ra + rb)
        n_in = dg + eps * ax * (_asinh_ratio(a, eps) + _asinh_ratio(b, eps)) - t_r
        # outside (a = |x|-1, b = |x|+1):
        # N1 = -(ab/2)(g(a)-g(b)) + eps x (S(b)-S(a)) - 2 eps x/(ra+rb)
        n_near = -dg + eps * ax * _asinh_ratio(4.0 * ax, b * ra + a * rb) - t_r
    out = np.where(inside, n_in, np.where(near, n_near, 0.0))
    if np.any(far):
        xf, ef = ax[far][:, None], eps[far][:, None]
        t, w = gauss_legendre(_N_FAR, 0.0, 1.0)
        am, ap = xf - t, xf + t
        integrand = t * _asinh_ratio(4.0 * ef * xf * t, am * ap * (np.hypot(am, ef) + np.hypot(ap, ef)))
        out[far] = integrand @ w
    return np.sign(x) * out


def segment_m0(c, d, x, eps):
    """``int_c^d arcsch(|x' - x|/eps) dx'`` for ``c <= d`` (broadcast), stably.

    The building block of the product-integration matrices of
    :class:`MotileProblem` (element integrals of a piecewise-constant
    function).
    """
    c, d, x, eps = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (c, d, x, eps)))
    h = d - c
    al, be = c - x, d - x
    right = al >= 0  # segment entirely on the right of x
    left = be <= 0
    a_r = np.where(right, al, np.where(left, -be, 0.0))
    out_side = _H_diff(a_r, a_r + h, h, eps)
    out_mid = _H(np.where(right | left, 0.0, -al), eps) + _H(np.where(right | left, 0.0, be), eps)
    return np.where(right | left, out_side, out_mid)


# --------------------------------------------------------------------------
# static displacement
# --------------------------------------------------------------------------

def prefactor(length_m, young_modulus_pa):
    """``3 L / (4 pi E_s)`` (m/Pa): ``u = xi * prefactor * int g v dx'``."""
    return 3.0 * length_m / (4.0 * np.pi * young_modulus_pa)


def static_displacement(x, v1, xi, length_m, track_width_m, young_modulus_pa, form="exact"):
    """Substrate displacement of a static cell with the linear flow ``v = v1 x``.

    Parameters
    ----------
    x : array_like
        Normalised axial position (inside or outside the cell).
    v1 : float
        Flow slope (m/s, signed: ``v(x) = v1 x``).
    xi : float
        Friction coefficient (Pa*s/m).
    length_m, track_width_m : float
        Cell length ``L`` and track width ``delta`` (m).
    young_modulus_pa : float
        Gel Young modulus ``E_s`` (Pa).
    form : {"exact", "m0"}
        ``"exact"``: ``3 L xi v1 (x M0 + M1) / (4 pi E_s)``.  ``"m0"``: the
        paper's printed ``3 L xi v1 x M0 / (4 pi E_s)`` (eq. us_predicted_ss),
        which drops ``M1`` and over-predicts the displacement (~45 % at
        ``eps = 0.2``).

    Returns
    -------
    ndarray
        Axial displacement (m).
    """
    eps = 2.0 * track_width_m / length_m
    k = xi * v1 * prefactor(length_m, young_modulus_pa)
    if form == "exact":
        return k * first_moment(x, eps)
    if form == "m0":
        x = np.asarray(x, dtype=float)
        return k * x * m0(x, eps)
    raise ValueError(f"form must be 'exact' or 'm0', got {form!r}")


def _lateral_moment(x, t):
    """``P(x, t) = int_{-1}^{1} x' A(x - x', t) dx'`` with
    ``A(X, t) = sign(t) arcsinh(|t|/|X|) + t / sqrt(X^2 + t^2)``, the
    ``t``-antiderivative of the surface ``G_xx`` integrated over the loaded
    width (normalised lengths)."""
    x, t = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(t, dtype=float))
    at = np.where(t != 0, np.abs(t), 1.0)
    ax = np.abs(x)
    inside = ax <= 1.0
    a = np.where(inside, 1.0 - ax, ax - 1.0)
    b = 1.0 + ax
    ra, rb = np.hypot(a, at), np.hypot(b, at)
    # int x'/sqrt((x'-x)^2 + t^2) dx' = [R(s)]_{-1-x}^{1-x} + x [arcsinh(s/t)]_{-1-x}^{1-x}
    asum = np.where(inside, _asinh_ratio(a, at) + _asinh_ratio(b, at), _asinh_ratio(4.0 * ax, b * ra + a * rb))
    q = np.sign(x) * (ax * asum - 4.0 * ax / (ra + rb))
    out = np.sign(t) * first_moment(x, at) + t * q
    return np.where(t != 0, out, 0.0)


def static_displacement_at(x, y_m, v1, xi, length_m, track_width_m, young_modulus_pa):
    """Axial surface displacement (m) at a point ``(x, y)``, not width-averaged.

    Boussinesq-Cerruti field of the strip traction ``T = xi v1 x'`` over
    ``|x'| <= 1``, ``|y'| <= delta/2``: integrating ``G_xx`` over the width in
    closed form leaves moments of ``arcsch`` with ``eps`` replaced by
    ``tau_pm = (2 y +- delta) / L``::

        u(x, y) = 3 L xi v1 / (8 pi E_s) [P(x, tau_+) - P(x, tau_-)]

    whose average over ``|y| <= delta/2`` is :func:`static_displacement`.  Use
    it for beads off the track or at known transverse positions (beads on the
    centreline move ~9 % more than the width average at ``eps = 0.2``).

    Parameters
    ----------
    x : array_like
        Normalised axial position.
    y_m : array_like
        Transverse offset from the track axis (m).
    v1, xi, length_m, track_width_m, young_modulus_pa : float
        As in :func:`static_displacement`.
    """
    tau_p = (2.0 * np.asarray(y_m, dtype=float) + track_width_m) / length_m
    tau_m = (2.0 * np.asarray(y_m, dtype=float) - track_width_m) / length_m
    k = 3.0 * length_m * xi * v1 / (8.0 * np.pi * young_modulus_pa)
    return k * (_lateral_moment(x, tau_p) - _lateral_moment(x, tau_m))


def _panels(ell, e0, n):
    """Nodes ``s`` in ``[0, ell]`` (rows) and weights for distance integrals.

    A first panel ``[0, min(e0, ell)]`` in the graded variable
    ``s = b tau^3`` (the subtracted integrand ~ ``s log s`` becomes
    ``tau^5 log tau``: error ~ n^-12), then panels growing by 4 up to ``ell``
    that resolve the kernel's changes of regime at ``s ~ e0`` (``eps``, or
    the distance of a point just outside the cell); each panel sees the
    singularity at ``s = 0`` from a Bernstein ratio >= 3.
    """
    t, w = gauss_legendre(n, 0.0, 1.0)
    n_geo = max(int(np.ceil(np.log(2.0 / e0.min()) / np.log(4.0))), 0) + 1
    edges = np.minimum(ell[:, None], e0[:, None] * 4.0 ** np.arange(n_geo + 1)[None, :])
    b0 = edges[:, :1]
    s = [b0 * t**3]
    ws = [3.0 * b0 * t**2 * w]
    lo, hi = edges[:, :-1], edges[:, 1:]
    s.append((lo[:, :, None] + (hi - lo)[:, :, None] * t).reshape(len(ell), -1))
    ws.append(((hi - lo)[:, :, None] * w).reshape(len(ell), -1))
    return np.concatenate(s, axis=1), np.concatenate(ws, axis=1)


def flow_integral(x, flow: Callable[[np.ndarray], np.ndarray], eps, n_quad=20):
    """``int_{-1}^{1} arcsch(|x' - x|/eps) v(x') dx'`` for a flow profile ``v``.

    Singularity subtraction at the point ``x_c`` of the cell nearest to ``x``
    (``v(x_c) M0(x)`` in closed form) and Gauss-Legendre quadrature of the
    remainder on ``[-1, x_c]`` and ``[x_c, 1]`` in the distance
    ``s = |x' - x_c|``: a graded first panel ``[0, eps]`` then panels growing
    geometrically (:func:`_panels`).  Relative error ~1e-13 for smooth ``v``
    with the default ``n_quad``, for eps 1e-4..1e4.

    Parameters
    ----------
    x : array_like
        Normalised positions (any shape, kept).
    flow : callable
        Vectorised ``v(x')`` on normalised positions (any unit; the result has
        that unit).
    eps : float
        Aspect ratio ``2 delta / L``.
    n_quad : int
        Gauss nodes per panel.
    """
    eps = float(_check_eps(eps))
    x = np.asarray(x, dtype=float)
    shape = x.shape
    x = x.ravel()
    if x.size > _CHUNK:  # bound the (points x nodes) temporaries
        return np.concatenate(
            [flow_integral(x[i:i + _CHUNK], flow, eps, n_quad) for i in range(0, x.size, _CHUNK)]
        ).reshape(shape)
    xc = np.clip(x, -1.0, 1.0)
    dist0 = np.abs(x - xc)
    # subtract v(x_c) only where the kernel is (nearly) singular: far away the
    # integrand is smooth and v(x_c) M0 would cancel against the remainder
    vc = np.where(dist0 < 0.5, np.asarray(flow(xc), dtype=float) * np.ones_like(xc), 0.0)
    total = vc * m0(x, eps)
    e0 = np.clip(np.where(dist0 > 0, np.minimum(eps, dist0), eps), 1e-10, None)
    for side, ell in ((-1.0, xc + 1.0), (1.0, 1.0 - xc)):
        s, ws = _panels(ell, e0, n_quad)
        xp = xc[:, None] + side * s
        # |x' - x| without subtraction (x outside: only the branch towards
        # the cell has l > 0, and |x' - x| = |x - x_c| + s there)
        dist = dist0[:, None] + s
        with np.errstate(invalid="ignore", divide="ignore"):
            vals = (np.asarray(flow(xp), dtype=float) - vc[:, None]) * _asinh_ratio(eps, dist)
        vals = np.where(ws > 0, vals, 0.0)  # empty panels (x at or beyond a tip)
        total = total + np.sum(vals * ws, axis=1)
    return total.reshape(shape)


def flow_displacement(x, flow, xi, length_m, track_width_m, young_modulus_pa, n_quad=20):
    """Static displacement (m) of a cell with the flow profile ``flow(x)`` (m/s).

    ``u(x) = (xi L / 2) int phi((x'-x)/eps) v(x') dx'`` (paper eq. us_static),
    by :func:`flow_integral`; for ``v = v1 x`` it equals
    :func:`static_displacement` (exact form).
    """
    eps = 2.0 * track_width_m / length_m
    return xi * prefactor(length_m, young_modulus_pa) * flow_integral(x, flow, eps, n_quad)


# --------------------------------------------------------------------------
# motile (traveling-wave) displacement
# --------------------------------------------------------------------------

def _chebyshev_lobatto(n):
    return -np.cos(np.pi * np.arange(n + 1) / n)


def _source(x, flow, eps, n_quad, correction):
    out = flow_integral(x, flow, eps, n_quad)
    return out if correction is None else out - correction.flow_integral(x, flow)


@dataclass(frozen=True)
class MotileProblem:
    """Discretised traveling-wave displacement of one sequence.

    In the frame of a cell crawling at constant speed ``V`` the substrate
    displacement is steady and its velocity is ``-(2V/L) du/dx``, so the
    paper's eq. disp1D_SIDE reads, with ``k = 3 xi L / (4 pi E_s)`` (s) and
    ``w = 2 V k / L`` (dimensionless)::

        u(x) - w int g(|x'-x|/eps) u'(x') dx' = k int g(|x'-x|/eps) v(x') dx'

    for ``x`` in the cell; the same right-hand side of ``u`` (traction over
    the cell) then gives ``u`` anywhere.  ``u`` is piecewise linear on
    ``n_nodes + 1`` Chebyshev-Lobatto nodes (refined at the tips, where
    ``u'`` has a weak power singularity), the integrals of ``g`` against the
    piecewise-constant ``u'`` are exact (product integration, closed forms),
    and the equation is collocated at the nodes.

    Build with :meth:`build`; :meth:`displacement` then costs one dense
    ``(n_nodes+1)^2`` solve per ``xi``.
    """

    eps: float
    length_m: float
    young_modulus_pa: float
    cell_speed: float
    nodes: np.ndarray
    #: Normalised evaluation points.
    points: np.ndarray
    #: (n+1, n+1): int g u' at the nodes as a matrix on the nodal u.
    advect_nodes: np.ndarray
    #: (m, n+1): the same at the evaluation points.
    advect_points: np.ndarray
    #: int g v at the nodes and at the points (units of v).
    source_nodes: np.ndarray
    source_points: np.ndarray
    #: Smooth correction subtracted from the kernel (a gel of finite
    #: thickness, :class:`pipeline.model.layer.LayerKernel`); None: half-space.
    kernel_correction: object = None

    @classmethod
    def build(cls, x_eval, flow, cell_speed, length_m, track_width_m, young_modulus_pa, n_nodes=96, n_quad=20,
              kernel_correction=None):
        """Precompute the operators.

        Parameters
        ----------
        x_eval : array_like
            Normalised positions where :meth:`displacement` is wanted.
        flow : callable
            Actin flow ``v(x)`` in the lab frame (m/s), vectorised.
        cell_speed : float
            Cell speed ``V`` (m/s, signed along the axis of ``x``).
        length_m, track_width_m, young_modulus_pa : float
            ``L``, ``delta`` (m) and ``E_s`` (Pa).
        n_nodes : int
            Elements of the discretisation of ``u`` on the cell.
        n_quad : int
            Gauss nodes per side of :func:`flow_integral`.
        kernel_correction : LayerKernel, optional
            The kernel is ``g - r`` with ``r`` this object's smooth
            correction (its ``segment`` and ``flow_integral`` moments).
        """
        eps = 2.0 * track_width_m / length_m
        nodes = _chebyshev_lobatto(int(n_nodes))
        x_eval = np.asarray(x_eval, dtype=float).ravel()
        left, right = nodes[:-1], nodes[1:]
        h = right - left
        # derivative of the piecewise-linear u: (n, n+1)
        diff = (np.eye(len(nodes), k=1) - np.eye(len(nodes)))[:-1] / h[:, None]

        corr = kernel_correction

        def advect(xs):
            blocks = []
            for i in range(0, max(xs.size, 1), _CHUNK):
                seg = segment_m0(left[None, :], right[None, :], xs[i:i + _CHUNK, None], eps)
                if corr is not None:
                    seg = seg - corr.segment(left, right, xs[i:i + _CHUNK])
                blocks.append(seg @ diff)
            return np.concatenate(blocks)

        return cls(
            eps=eps,
            length_m=float(length_m),
            young_modulus_pa=float(young_modulus_pa),
            cell_speed=float(cell_speed),
            nodes=nodes,
            points=x_eval,
            advect_nodes=advect(nodes),
            advect_points=advect(x_eval),
            source_nodes=_source(nodes, flow, eps, n_quad, corr),
            source_points=_source(x_eval, flow, eps, n_quad, corr),
            kernel_correction=corr,
        )

    def with_flow(self, flow, n_quad=20):
        """The same discretisation with another flow profile (sources only recomputed)."""
        corr = self.kernel_correction
        return dataclasses.replace(
            self,
            source_nodes=_source(self.nodes, flow, self.eps, n_quad, corr),
            source_points=_source(self.points, flow, self.eps, n_quad, corr),
        )

    def coupling(self, xi):
        """``w = 2 V k / L = 3 xi V / (2 pi E_s)``: substrate-advection number."""
        return 3.0 * xi * self.cell_speed / (2.0 * np.pi * self.young_modulus_pa)

    def nodal_displacement(self, xi):
        """Displacement (m) at :attr:`nodes` for the friction ``xi`` (Pa*s/m)."""
        k = xi * prefactor(self.length_m, self.young_modulus_pa)
        w = self.coupling(xi)
        lhs = np.eye(len(self.nodes)) - w * self.advect_nodes
        return np.linalg.solve(lhs, k * self.source_nodes)

    def displacement(self, xi):
        """Displacement (m) at the evaluation points for ``xi`` (Pa*s/m)."""
        u = self.nodal_displacement(xi)
        k = xi * prefactor(self.length_m, self.young_modulus_pa)
        return k * self.source_points + self.coupling(xi) * (self.advect_points @ u)


def motile_displacement(
    x, flow, cell_speed, xi, length_m, track_width_m, young_modulus_pa, n_nodes=96
):
    """Traveling-wave substrate displacement (m) under and around a crawling cell.

    Solves ``u + (xi L/2) int phi((x'-x)/eps) (-(2V/L) u'(x')) dx' =
    (xi L/2) int phi((x'-x)/eps) v(x') dx'`` (see :class:`MotileProblem`).

    Parameters
    ----------
    x : array_like
        Normalised positions (inside or outside the cell).
    flow : callable
        Actin flow ``v(x)`` in the lab frame (m/s).
    cell_speed : float
        ``V`` (m/s, signed along ``x``); 0 gives :func:`flow_displacement`.
    xi : float
        Friction coefficient (Pa*s/m).
    length_m, track_width_m, young_modulus_pa : float
        ``L``, ``delta`` (m), ``E_s`` (Pa).
    n_nodes : int
        Elements on the cell (relative error ~1e-4 at 96 for ``|w| ~ 1``).
    """
    x = np.asarray(x, dtype=float)
    prob = MotileProblem.build(x, flow, cell_speed, length_m, track_width_m, young_modulus_pa, n_nodes)
    return prob.displacement(xi).reshape(x.shape)
