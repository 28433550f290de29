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
from scipy import special

from ..numerics import gauss_legendre, graded_rule_offsets, jacobi_table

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
    "depth_moment",
    "bead_layer_displacement",
    "flow_integral",
    "flow_displacement",
    "edge_exponent",
    "MotileSolution",
    "MotileProblem",
    "InterpolatedCorrection",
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


def _depth_deficit(dist, eta, zeta):
    """``F_zeta(X, eta) - F_0(X, eta)`` without cancellation, ``X = dist > 0``.

    ``F_zeta(X, eta) = arcsinh(eta / a) + (X^2 / a^2) eta / sqrt(a^2 + eta^2)``,
    ``a^2 = X^2 + zeta^2``, is the ``y'``-antiderivative of the incompressible
    Cerruti ``G_xx = (2 X^2 + Y^2 + zeta^2) / R^3`` at depth ``zeta``
    (``F_0`` is the surface one, :func:`_lateral_moment`'s ``A``).  With
    ``r_0 = sqrt(X^2 + eta^2)``, ``r_z = sqrt(a^2 + eta^2)``::

        F_zeta - F_0 = -sign(eta) arcsinh(|eta| zeta^2 / (a X (r_0 + r_z)))
                       - eta zeta^2 (X^2 / (r_0 + r_z) + r_z) / (a^2 r_0 r_z)

    (docs/contact_model.md, "Beads below the surface"); odd in ``eta``, <= 0
    for ``eta > 0``.
    """
    z2 = zeta * zeta
    a = np.sqrt(dist * dist + z2)
    r0, rz = np.hypot(dist, eta), np.hypot(a, eta)
    first = np.sign(eta) * _asinh_ratio(np.abs(eta) * z2, a * dist * (r0 + rz))
    return -first - eta * z2 * (dist * dist / (r0 + rz) + rz) / (a * a * r0 * rz)


def _width_depth_deficit(dist, eps, zeta):
    """Width average over the track of the depth deficit: ``g_zeta(X) - arcsch(X / eps)``.

    The width-averaged kernel at depth (paper eq. boussinesqtrack_1, the
    ``y`` and ``y'`` integrals in closed form) is
    ``g_zeta(X) = arcsinh(eps / a) - zeta^2 eps / (a^2 (a + r_z))``,
    ``a = sqrt(X^2 + zeta^2)``, ``r_z = sqrt(a^2 + eps^2)``; ``zeta = 0`` gives
    the paper's ``arcsch(|X| / eps)``.
    """
    z2 = zeta * zeta
    a = np.sqrt(dist * dist + z2)
    r0, rz = np.hypot(dist, eps), np.hypot(a, eps)
    return -_asinh_ratio(eps * z2, a * dist * (r0 + rz)) - z2 * eps / (a * a * (a + rz))


def _linear_flow_integral(x, kernel, e0, n_quad=20):
    """``int_{-1}^{1} x' k(|x' - x|) dx'`` for a kernel ``k(dist)`` that may be
    log-singular at 0 and varies on the scale ``e0`` (one per point).

    Graded Gauss-Legendre panels (:func:`_panels`) from the point of the cell
    nearest to ``x`` towards both tips; ``kernel(dist, rows)`` gets the
    distances (points x nodes) and the rows of the points they belong to.
    """
    xc = np.clip(x, -1.0, 1.0)
    dist0 = np.abs(x - xc)
    e0 = np.clip(np.where(dist0 > 0, np.minimum(e0, dist0), e0), 1e-12, None)
    total = np.zeros(x.shape)
    rows = np.arange(x.size)
    for side, ell in ((-1.0, xc + 1.0), (1.0, 1.0 - xc)):
        s, ws = _panels(ell, e0, n_quad)
        with np.errstate(invalid="ignore", divide="ignore"):  # empty panels (x at a tip): dist 0, weight 0
            vals = (xc[:, None] + side * s) * kernel(dist0[:, None] + s, rows)
            total = total + np.sum(np.where(ws > 0, vals * ws, 0.0), axis=1)
    return total


def _depth_kernel(dist, eta, zeta):
    """``F_zeta(X, eta)`` itself (see :func:`_depth_deficit`), for ``zeta > 0``."""
    a2 = dist * dist + zeta * zeta
    return _asinh_ratio(np.abs(eta), np.sqrt(a2)) * np.sign(eta) + dist * dist * eta / (a2 * np.sqrt(a2 + eta * eta))


def _width_depth_kernel(dist, eps, zeta):
    """``g_zeta(X)`` itself (see :func:`_width_depth_deficit`), for ``zeta > 0``."""
    a = np.hypot(dist, zeta)
    return _asinh_ratio(eps, a) - zeta * zeta * eps / (a * a * (a + np.hypot(a, eps)))


def depth_moment(x, zeta, eps, tau=None, n_quad=16):
    """``int_{-1}^{1} x' k_zeta(x - x') dx'``: the static displacement of ``v = v1 x`` at depth, per unit.

    Times ``3 L xi v1 / (8 pi E_s)`` (point-wise kernel, ``tau`` given) or
    ``3 L xi v1 / (4 pi E_s)`` (width average, ``tau`` None) it is the axial
    displacement (m) at the normalised depth ``zeta = 2 z / L``; ``zeta = 0``
    gives :func:`static_displacement_at` and :func:`static_displacement`.
    Shallower than the track width (``zeta < eps``) it is the surface closed
    form plus the integral of the depth deficit (:func:`_depth_deficit`,
    concentrated within ~``zeta`` of ``x``, log-singular there); deeper, the
    integral of the smooth kernel itself (the deficit would cancel the
    surface value).  Graded Gauss-Legendre panels, relative error < 1e-8
    (tests/test_contact.py).

    Parameters
    ----------
    x : array_like
        Normalised axial positions (1-D).
    zeta : array_like
        Normalised depth ``2 z / L`` (>= 0) of each point (or one for all).
    eps : float
        Aspect ratio ``2 delta / L``.
    tau : (array_like, array_like), optional
        ``((2 y + delta) / L, (2 y - delta) / L)`` of each point: the
        point-wise field; None: its width average.
    """
    x = np.asarray(x, dtype=float).ravel()
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), x.shape)
    tp, tm = (None, None) if tau is None else (np.broadcast_to(np.asarray(t, dtype=float), x.shape) for t in tau)
    out = first_moment(x, eps) if tau is None else _lateral_moment(x, tp) - _lateral_moment(x, tm)
    for rows in (np.nonzero((zeta > 0) & (zeta < eps))[0], np.nonzero(zeta >= eps)[0]):
        shallow = bool(rows.size) and zeta[rows[0]] < eps
        for sub in np.array_split(rows, max(1, int(np.ceil(rows.size / _CHUNK)))):
            if not sub.size:
                continue
            z = zeta[sub]
            if tau is None:
                k = _width_depth_deficit if shallow else _width_depth_kernel
                kernel = lambda d, r, k=k, z=z: k(d, eps, z[r, None])  # noqa: E731
            else:
                k = _depth_deficit if shallow else _depth_kernel
                p, m = tp[sub], tm[sub]
                kernel = lambda d, r, k=k, z=z, p=p, m=m: k(d, p[r, None], z[r, None]) - k(d, m[r, None], z[r, None])  # noqa: E731
            part = _linear_flow_integral(x[sub], kernel, np.minimum(z, eps), n_quad)
            out[sub] = out[sub] + part if shallow else part
    return out


#: Gauss-Legendre nodes of the average over the bead layer's depth (in
#: ``sqrt(z)``, which makes the ``z log z`` terms near the surface smooth):
#: relative error of the layer's displacement below 1e-9 at eps 0.05-1
#: (tests/test_contact.py).
_N_LAYER = 8


def bead_layer_displacement(x, y_m, v1, xi, length_m, track_width_m, young_modulus_pa, layer_m, n_depth=_N_LAYER):
    """Static displacement (m) of ``v = v1 x`` averaged over beads spread uniformly in depth ``0 <= z <= layer_m``.

    The gel's beads do not all sit on the surface: in a gel made with beads
    in its top layer they are spread through a layer a fraction of a um
    thick, and a bead at depth ``z`` moves with the Cerruti field at ``z``
    (paper eq. boussinesq), less than the surface.  This is that field,
    point-wise in ``(x, y)`` (``y_m`` given, as :func:`static_displacement_at`)
    or width-averaged (``y_m`` None, as :func:`static_displacement`),
    averaged over the layer; ``layer_m = 0`` gives the surface field.

    Parameters
    ----------
    x : array_like
        Normalised axial positions.
    y_m : array_like or None
        Transverse offsets from the track axis (m); None: width average.
    v1, xi, length_m, track_width_m, young_modulus_pa : float
        As in :func:`static_displacement`.
    layer_m : float
        Thickness of the bead layer (m, >= 0).
    n_depth : int
        Gauss nodes of the depth average.
    """
    if not layer_m >= 0:
        raise ValueError(f"the bead layer must be >= 0 m thick, got {layer_m}")
    x = np.asarray(x, dtype=float)
    eps = 2.0 * track_width_m / length_m
    if y_m is None:
        k, tau = xi * v1 * prefactor(length_m, young_modulus_pa), None
    else:
        y = np.broadcast_to(np.asarray(y_m, dtype=float), x.shape).ravel()
        k = 3.0 * length_m * xi * v1 / (8.0 * np.pi * young_modulus_pa)
        tau = ((2.0 * y + track_width_m) / length_m, (2.0 * y - track_width_m) / length_m)
    if layer_m == 0:
        return k * depth_moment(x.ravel(), 0.0, eps, tau).reshape(x.shape)
    t, w = gauss_legendre(int(n_depth), 0.0, 1.0)
    mean = np.zeros(x.size)
    for tk, wk in zip(t, w):  # z = layer t^2, dz / layer = 2 t dt
        mean += 2.0 * tk * wk * depth_moment(x.ravel(), 2.0 * layer_m * tk * tk / length_m, eps, tau)
    return k * mean.reshape(x.shape)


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
            [flow_integral(x[i : i + _CHUNK], flow, eps, n_quad) for i in range(0, x.size, _CHUNK)]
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
# motile (traveling-wave) displacement: Jacobi spectral solve for the traction
# --------------------------------------------------------------------------


def edge_exponent(coupling):
    """``theta`` with ``tan(pi theta) = pi w``: the traction of a crawling cell
    behaves as ``(1 - x)^theta (1 + x)^-theta`` at its tips.

    ``w = 3 xi V / (2 pi E_s)``; ``theta`` lies in ``(-1/2, 1/2)`` and has the
    sign of ``V`` (the singular tip is the trailing one).
    """
    return float(np.arctan(np.pi * coupling) / np.pi)


def _jacobi_antiderivative(n, theta, onep, onem):
    """``F_k(x) = int_{-1}^x (1-t)^theta (1+t)^-theta P_k^(theta,-theta)(t) dt``, exactly.

    ``onep = 1 + x`` and ``onem = 1 - x`` are passed separately so that the
    tips keep their digits.  ``F_0`` is an incomplete beta function; for
    ``k >= 1`` the Rodrigues identity gives
    ``F_k = -(1-x)^(theta+1) (1+x)^(1-theta) P_{k-1}^(theta+1, 1-theta)(x) / (2k)``.
    """
    z = np.clip(onep / 2.0, 0.0, 1.0)
    out = np.empty((n, onep.size))
    out[0] = 2.0 * special.betainc(1.0 - theta, 1.0 + theta, z) * special.beta(1.0 - theta, 1.0 + theta)
    if n > 1:
        w1 = onem ** (theta + 1.0) * onep ** (1.0 - theta)
        k = np.arange(1, n)[:, None]
        out[1:] = -w1 * jacobi_table(n - 1, theta + 1.0, 1.0 - theta, onep - 1.0) / (2.0 * k)
    return out


def _r1(s, eps):
    """Regular part of ``d/dx arcsch(|x - x'|/eps) = 1/(x' - x) + R1(x - x')``, ``s = x - x'``."""
    q2 = (s / eps) ** 2
    return (s / eps**2) / (1.0 + q2 + np.sqrt(1.0 + q2))


def _graded01():
    """Composite Gauss-Legendre rule on ``[0, 1]`` graded geometrically toward
    both ends (log and algebraic end-point singularities): nodes measured
    from 0 and from 1 (exact), and weights."""
    _, w, from0, from1 = graded_rule_offsets(0.0, 1.0, sigma=0.25, levels=28, order=12)
    return from0, from1, w


#: Below this coupling w the traveling-wave solve is the static one (the
#: neglected correction is ~w relative).
_W_STATIC = 1e-9
#: Above this many points inside the cell, the motile displacement is
#: evaluated on this many Chebyshev-Lobatto nodes and interpolated.
_N_GRID = 512


def _chebyshev_lobatto(n):
    return -np.cos(np.pi * np.arange(n + 1) / n)


def _auto_modes(eps, flow_terms):
    # T / weight is analytic in the strip |Im x| < eps (branch points of R1),
    # so its Jacobi coefficients fall like exp(-n asinh(eps)): 1e-12 at
    # 28 / asinh(eps); the flow's own Chebyshev length adds to that.
    return int(min(max(28.0 / np.arcsinh(eps), flow_terms + 8, 24), 240))


def _chebyshev_length(coef, tol=1e-13):
    big = np.abs(coef) > tol * max(np.abs(coef).max(), 1e-300)
    return int(np.nonzero(big)[0].max()) + 1 if big.any() else 1


@dataclass(frozen=True)
class InterpolatedCorrection:
    """A smooth kernel correction ``r`` and ``r'`` as Chebyshev series on ``|X| <= x_range``.

    The layer's correction is a sum over ~1000 wavenumbers
    (:class:`pipeline.model.layer.LayerKernel`): evaluated on the collocation
    x quadrature grid of every operator it dominated the motile solve.  ``r``
    is analytic (in ``|Im X| < 4 H/L``), so a Chebyshev series converges
    geometrically; its degree is doubled until the last coefficients fall
    below ``tol`` of the largest.  Outside ``|X| <= x_range`` and for
    ``flow_integral`` the exact object answers.
    """

    exact: object
    x_range: float
    r_series: np.ndarray
    dr_series: np.ndarray

    @classmethod
    def of(cls, correction, x_range=None, tol=1e-12, max_degree=2048):
        """Interpolate ``correction`` (``.correction``, ``.correction_derivative``;
        ``x_range`` default: its own ``x_range``)."""
        x_range = float(correction.x_range if x_range is None else x_range)

        def series(f):
            deg = 32
            while True:
                c = np.polynomial.chebyshev.Chebyshev.interpolate(f, deg, domain=[-x_range, x_range]).coef
                if np.abs(c[-8:]).max() <= tol * max(np.abs(c).max(), 1e-300) or deg >= max_degree:
                    return c
                deg *= 2

        return cls(correction, x_range, series(correction.correction), series(correction.correction_derivative))

    def _eval(self, coef, exact, X):
        X = np.asarray(X, dtype=float)
        out = np.polynomial.chebyshev.chebval(X / self.x_range, coef)
        far = np.abs(X) > self.x_range
        if far.any():
            out = np.where(far, exact(np.where(far, X, 0.0)), out)
        return out

    def correction(self, X):
        """``r(X)``."""
        return self._eval(self.r_series, self.exact.correction, X)

    def correction_derivative(self, X):
        """``dr/dX``."""
        return self._eval(self.dr_series, self.exact.correction_derivative, X)

    def flow_integral(self, x, flow):
        """``int r(x - x') v(x') dx'`` (the exact object's)."""
        return self.exact.flow_integral(x, flow)


@dataclass(frozen=True)
class MotileSolution:
    """Traction of a steadily crawling cell, ``T = xi (v - v_substrate)`` (Pa).

    ``T(x) = (1 - x)^theta (1 + x)^-theta sum_n c_n P_n^(theta, -theta)(x)``
    on ``[-1, 1]`` (normalised axis).
    """

    xi: float
    coupling: float
    theta: float
    coefficients: np.ndarray

    def traction(self, x):
        """``T`` (Pa) at normalised ``x`` (0 outside the cell; at a tip 0 or inf
        unless ``theta = 0``)."""
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape)
        inside = np.abs(x) <= 1.0
        xs = x[inside]
        with np.errstate(divide="ignore"):
            wt = (1.0 - xs) ** self.theta * (1.0 + xs) ** (-self.theta)
        out[inside] = wt * (self.coefficients @ jacobi_table(len(self.coefficients), self.theta, -self.theta, xs))
        return out

    def net_force(self):
        """``int T dx`` (Pa, normalised length): ``c_0 h_0``."""
        th = self.theta
        h0 = 2.0 * special.gamma(1.0 + th) * special.gamma(1.0 - th)
        return float(self.coefficients[0] * h0)


@dataclass(frozen=True)
class MotileProblem:
    """Traveling-wave substrate displacement of one sequence (spectral solve).

    In the frame of a cell crawling at constant speed ``V`` the substrate
    displacement is steady and its velocity is ``-(2V/L) du/dx``; with the
    friction law and ``u = (L/2) int phi T`` (paper eqs. dispkernel and
    disp1D_SIDE) the traction solves the second-kind singular equation::

        T(x) - w d/dx int_{-1}^{1} g(|x - x'|/eps) T(x') dx' = xi v(x),
        w = 3 xi V / (2 pi E_s),  g = arcsch,

    whose derivative splits into a Cauchy kernel ``1/(x' - x)`` and an analytic
    remainder ``R1``.  ``T`` is expanded in Jacobi polynomials
    ``P_n^(theta, -theta)`` with the weight ``(1-x)^theta (1+x)^-theta``,
    ``tan(pi theta) = pi w``, which is the exact edge behaviour: the dominant
    operator maps each mode onto ``sqrt(1 + pi^2 w^2) P_n^(-theta, theta)``
    (Tricomi's inversion), so collocation at Chebyshev nodes is as well
    conditioned at ``w = 100`` (the first-kind limit, ``theta -> 1/2``) as at
    ``w = 0``, and the coefficients fall geometrically (no node-to-node
    oscillation).  ``R1`` is integrated by Gauss-Jacobi quadrature.  Inside
    the cell the displacement then follows from the friction law itself,
    ``du/dx = (L / 2V) (T/xi - v)`` (exact antiderivatives of the basis), plus
    ``u(0) = (L/2) int phi T`` by graded quadrature; outside, from the
    quadrature.  ``docs/contact_model.md`` has the derivation and the
    convergence measurements.

    Build with :meth:`build`; :meth:`displacement` then costs one
    ``n_modes``-square solve and ``n_modes`` passes over the points per ``xi``.
    """

    eps: float
    length_m: float
    young_modulus_pa: float
    cell_speed: float
    #: Normalised evaluation points.
    points: np.ndarray
    #: Chebyshev series of the lab-frame flow v(x) (m/s) on [-1, 1].
    flow_series: np.ndarray
    n_modes: int
    n_quad: int
    #: Smooth correction ``r`` subtracted from the kernel, ``g = arcsch - r``
    #: (a gel of finite thickness, :class:`pipeline.model.layer.LayerKernel`:
    #: ``.correction(X)``, ``.correction_derivative(X)``); None: half-space.
    kernel_correction: object = None

    @classmethod
    def build(
        cls,
        x_eval,
        flow,
        cell_speed,
        length_m,
        track_width_m,
        young_modulus_pa,
        n_modes=None,
        n_quad=None,
        kernel_correction=None,
    ):
        """Set up the problem.

        Parameters
        ----------
        x_eval : array_like
            Normalised positions where :meth:`displacement` is wanted.
        flow : callable
            Actin flow ``v(x)`` in the lab frame (m/s), vectorised; it is
            interpolated by a Chebyshev series (to ~1e-14 for smooth flows).
        cell_speed : float
            Cell speed ``V`` (m/s, signed along the axis of ``x``).
        length_m, track_width_m, young_modulus_pa : float
            ``L``, ``delta`` (m) and ``E_s`` (Pa).
        n_modes : int, optional
            Jacobi modes of the traction (default from ``eps`` and the flow).
        n_quad : int, optional
            Gauss-Jacobi nodes of the ``R1`` integrals.
        kernel_correction : LayerKernel, optional
            The kernel is ``arcsch(|X|/eps) - r(X)`` with ``r`` this object's
            ``correction`` (analytic: it joins ``R1`` as ``R1 - r'`` and the
            potential as ``- int r T``); None: the half-space.
        """
        eps = float(_check_eps(2.0 * track_width_m / length_m))
        if kernel_correction is not None and not isinstance(kernel_correction, InterpolatedCorrection):
            kernel_correction = InterpolatedCorrection.of(kernel_correction)
        series = np.polynomial.chebyshev.Chebyshev.interpolate(flow, 128, domain=[-1, 1]).coef
        n = int(n_modes) if n_modes is not None else _auto_modes(eps, _chebyshev_length(series))
        m = int(n_quad) if n_quad is not None else int(n + np.ceil(10.0 / np.arcsinh(eps)) + 8)
        return cls(
            eps,
            float(length_m),
            float(young_modulus_pa),
            float(cell_speed),
            np.asarray(x_eval, dtype=float).ravel(),
            series,
            n,
            m,
            kernel_correction,
        )

    def with_flow(self, flow):
        """The same problem with another flow profile."""
        series = np.polynomial.chebyshev.Chebyshev.interpolate(flow, 128, domain=[-1, 1]).coef
        return dataclasses.replace(self, flow_series=series)

    def with_points(self, x_eval):
        """The same problem evaluated at other points."""
        return dataclasses.replace(self, points=np.asarray(x_eval, dtype=float).ravel())

    def coupling(self, xi):
        """``w = 3 xi V / (2 pi E_s)``: substrate-advection number."""
        return 3.0 * xi * self.cell_speed / (2.0 * np.pi * self.young_modulus_pa)

    def _flow(self, x):
        return np.polynomial.chebyshev.chebval(x, self.flow_series)

    def regular_kernel(self, s):
        """Analytic part of ``d/dx g(x - x')`` beyond the Cauchy kernel ``1/(x' - x)``,
        at ``s = x - x'``: ``R1(s)``, minus ``r'(s)`` on a finite-thickness gel."""
        out = _r1(s, self.eps)
        if self.kernel_correction is not None:
            out = out - self.kernel_correction.correction_derivative(s)
        return out

    def operator(self, w):
        """Collocation matrix of ``T - w d/dx int g T`` on the Jacobi basis, its
        exponent ``theta`` and the (first-kind Chebyshev) collocation nodes."""
        n = self.n_modes
        th = edge_exponent(w)
        x = -np.cos(np.pi * (np.arange(n) + 0.5) / n)
        # dominant part: sqrt(1 + pi^2 w^2) P_k^(-th, th)(x) = (-1)^k P_k^(th, -th)(-x)
        px = jacobi_table(n, th, -th, x)
        lhs = np.hypot(1.0, np.pi * w) * (px[:, ::-1] * ((-1.0) ** np.arange(n))[:, None]).T
        if w != 0.0:
            t, wq = special.roots_jacobi(self.n_quad, th, -th)
            lhs -= w * (self.regular_kernel(x[:, None] - t[None, :]) * wq) @ jacobi_table(n, th, -th, t).T
        return lhs, th, x

    def solve(self, xi) -> MotileSolution:
        """Traction for the friction ``xi`` (Pa*s/m)."""
        w = self.coupling(xi)
        if abs(w) < _W_STATIC:
            w = 0.0
        lhs, th, x = self.operator(w)
        coef = np.linalg.solve(lhs, xi * self._flow(x))
        return MotileSolution(float(xi), float(w), th, coef)

    def displacement_basis(self, xi, flow_series):
        """Displacements (m) of several flows at once: ``flow_series`` (K, P) holds
        P Chebyshev series (m/s); returns (P, points).  The displacement is
        linear in the flow, and the operators are built once for all P."""
        series = np.asarray(flow_series, dtype=float)
        if series.ndim != 2:
            raise ValueError("flow_series must be 2-D (coefficients, flows)")
        if abs(self.coupling(xi)) < _W_STATIC or np.any(np.abs(self.points) > 1.0):
            return np.stack(
                [dataclasses.replace(self, flow_series=series[:, k]).displacement(xi) for k in range(series.shape[1])]
            )
        n, w = self.n_modes, self.coupling(xi)
        lhs, th, x = self.operator(w)
        coef = np.linalg.solve(lhs, xi * np.polynomial.chebyshev.chebval(x, series).T)  # (n, P)
        many = self.points.size > _N_GRID
        xs = _chebyshev_lobatto(_N_GRID) if many else self.points
        xin = np.concatenate((xs, [0.0]))
        anti = coef.T @ _jacobi_antiderivative(n, th, 1.0 + xin, 1.0 - xin)  # (P, m+1)
        flow_anti = np.polynomial.chebyshev.chebval(xin, np.polynomial.chebyshev.chebint(series))
        rel = anti / xi - flow_anti
        u0 = self._potential_columns(th, coef, 0.0)
        u_in = prefactor(self.length_m, self.young_modulus_pa) * u0[:, None] + 0.5 * self.length_m / self.cell_speed * (
            rel[:, :-1] - rel[:, -1:]
        )
        if not many:
            return u_in
        return np.stack([np.interp(self.points, xs, row) for row in u_in])

    def _potential_columns(self, theta, coef, xv):
        """``int g(|x - t|/eps) T_k(t) dt`` at one point ``xv`` for the columns
        ``k`` of ``coef`` (n_modes, P), by graded quadrature."""
        s0, s1, ws = _graded01()
        if -1.0 < xv < 1.0:  # split at the log singularity, offsets exact
            a, b = xv + 1.0, 1.0 - xv
            onep = np.concatenate((a * s0, a + b * s0))
            onem = np.concatenate((b + a * s1, b * s1))
            dist = np.concatenate((a * s1, b * s0))
            wts = np.concatenate((a * ws, b * ws))
        else:
            onep, onem, wts = 2.0 * s0, 2.0 * s1, 2.0 * ws
            dist = np.where(xv >= 1.0, xv - 1.0 + onem, -1.0 - xv + onep)
        g = _asinh_ratio(self.eps, dist)
        if self.kernel_correction is not None:
            g = g - self.kernel_correction.correction(xv - (onep - 1.0))
        kernel = wts * onem**theta * onep ** (-theta) * g
        return (jacobi_table(coef.shape[0], theta, -theta, onep - 1.0) @ kernel) @ coef

    def _potential(self, sol, x):
        """``int g(|x - t|/eps) T(t) dt`` by graded quadrature (x 1-D array)."""
        return np.array([self._potential_columns(sol.theta, sol.coefficients[:, None], xv)[0] for xv in x])

    def displacement(self, xi, solution: MotileSolution | None = None):
        """Displacement (m) at the evaluation points for ``xi`` (Pa*s/m)."""
        sol = self.solve(xi) if solution is None else solution
        x = self.points
        pref = prefactor(self.length_m, self.young_modulus_pa)
        if sol.coupling == 0.0:  # static limit: du/dx = (L/2V)(T/xi - v) is 0/0
            out = flow_integral(x, sol.traction, self.eps)
            if self.kernel_correction is not None:
                out = out - self.kernel_correction.flow_integral(x, sol.traction)
            return pref * out
        inside = np.abs(x) <= 1.0
        out = np.empty(x.shape)
        if np.any(~inside):
            out[~inside] = pref * self._potential(sol, x[~inside])
        if not np.any(inside):
            return out
        # many points: evaluate on a tip-clustered grid and interpolate linearly
        # (error < 1e-5 of the peak, see docs/contact_model.md)
        many = np.count_nonzero(inside) > _N_GRID
        xs = _chebyshev_lobatto(_N_GRID) if many else x[inside]
        xin = np.concatenate((xs, [0.0]))
        anti = sol.coefficients @ _jacobi_antiderivative(len(sol.coefficients), sol.theta, 1.0 + xin, 1.0 - xin)
        flow_anti = np.polynomial.chebyshev.chebval(xin, np.polynomial.chebyshev.chebint(self.flow_series))
        rel = anti / xi - flow_anti
        u0 = pref * self._potential(sol, np.array([0.0]))[0]
        u_in = u0 + 0.5 * self.length_m / self.cell_speed * (rel[:-1] - rel[-1])
        out[inside] = np.interp(x[inside], xs, u_in) if many else u_in
        return out


def motile_displacement(x, flow, cell_speed, xi, length_m, track_width_m, young_modulus_pa, n_modes=None):
    """Traveling-wave substrate displacement (m) under and around a crawling cell.

    Solves ``T - w d/dx int g T = xi v`` and ``u = (L/2) int phi T`` (see
    :class:`MotileProblem`).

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
    n_modes : int, optional
        Jacobi modes of the traction (automatic by default).
    """
    x = np.asarray(x, dtype=float)
    prob = MotileProblem.build(x, flow, cell_speed, length_m, track_width_m, young_modulus_pa, n_modes)
    return prob.displacement(xi).reshape(x.shape)
