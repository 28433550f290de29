"""Strip kernel of a gel of finite thickness bonded to glass.

The gel is an incompressible elastic layer (shear modulus ``mu = E_s / 3``)
of thickness ``H`` bonded to a rigid base and loaded on its free surface by
the track's axial traction.  In Fourier space (wavevector ``k``, ``q = |k| H``)
its surface compliance to a tangential load splits into the part parallel to
``k`` (coupled to the vertical displacement) and the part perpendicular to it
(anti-plane shear)::

    C_par(k)  = (sinh 2q + 2q) / (2 mu k (cosh 2q + 2 q^2 + 1))
    C_perp(k) = tanh(q) / (mu k)

(docs/contact_model.md section 8 derives both; they are the ``nu = 1/2`` case
of the finite-thickness solution of del Alamo et al. 2007, PNAS 104:13343,
used in finite-thickness FTTC by Trepat et al. 2009, Nat. Phys. 5:426, and
pyTFM's ``ffttc_traction_finite_thickness``).  ``H -> inf`` gives the
half-space ``1/(2 mu k)`` and ``1/(mu k)``, the paper's Boussinesq-Cerruti
kernel; ``q -> 0`` gives ``H / mu`` for both, the thin-film (local) law
``u = 3 H T / E_s``.

The layer's width-averaged strip kernel is the paper's one minus a smooth
correction.  In the normalised coordinate ``X = (x' - x)`` (unit ``L/2``)::

    g_H(X) = arcsch(|X|/eps) - r(X; eps, H/L)
    r(X)   = (1/pi) int_0^inf cos(kappa X) rho(eps kappa) eps dkappa

with, in track-width units (``p = kappa eps``, ``h = H/delta``)::

    rho(p) = int dnu [d_par(q h) p^2 / 2 + d_perp(q h) nu^2] / q^3 * w(nu),
    q = sqrt(p^2 + nu^2),   d = 1 - (compliance / half-space compliance),

``w(nu) = sinc^2(nu/2)`` for the width average, ``sinc(nu/2) cos(nu t)`` at a
transverse offset ``t = y/delta``.  ``d_par, d_perp`` decay as ``e^{-2qh}``:
``r`` is analytic in a strip ``|Im X| < 4 H / L`` and is resolved by a few
hundred wavenumbers, computed once per (eps, H/L) by :meth:`LayerKernel.build`.
The singular part stays in the half-space closed forms of
:mod:`pipeline.model.contact`; every moment of ``r`` against the cell's
traction is a closed form of the stored wavenumbers.

Units: lengths normalised as in :mod:`pipeline.model.contact`; kernels in
units of ``3 / (2 pi E_s)`` (so ``arcsch`` is the half-space kernel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics import gauss_legendre

__all__ = [
    "deficit_parallel",
    "deficit_perpendicular",
    "compliance_parallel",
    "compliance_perpendicular",
    "kernel_spectrum",
    "LayerKernel",
    "thin_film_kernel_integral",
    "HALF_SPACE_OFFSET",
]

#: Gauss nodes per panel of every quadrature here: each panel sees the
#: nearest singularity at Bernstein ratio >= 3, error <= 3**(-2n) ~ 1e-13.
_N_PANEL = 14
#: Wavenumbers beyond _DECAY / h contribute below ~1e-15: d ~ 2 (2q^2) e^{-2q}.
_DECAY = 24.0
#: Lowest wavenumber (in units of the smallest scale) kept; the part of the
#: log-singular rho below it contributes < 1e-13.
_TINY = 1e-14
#: Points per block of the (points x wavenumbers) sums.
_CHUNK = 2048


def _gauss01(n):
    return gauss_legendre(n, 0.0, 1.0)


def deficit_parallel(q):
    """``1 - 2 mu k C_par``: the layer's missing parallel compliance (dimensionless).

    ``(e^{-2q} + 1 - 2q + 2q^2) / (cosh 2q + 1 + 2q^2)``, written with
    ``e^{-2q}`` only so that it neither overflows nor cancels: 1 at ``q = 0``,
    ``~ 2 (2q^2 - 2q + 1) e^{-2q}`` for large ``q``.
    """
    q = np.asarray(q, dtype=float)
    e = np.exp(-2.0 * q)
    poly = 1.0 - 2.0 * q + 2.0 * q * q
    return 2.0 * e * (e + poly) / (1.0 + e * e + 2.0 * e * (1.0 + 2.0 * q * q))


def deficit_perpendicular(q):
    """``1 - mu k C_perp = 1 - tanh q`` (dimensionless), without cancellation."""
    e = np.exp(-2.0 * np.asarray(q, dtype=float))
    return 2.0 * e / (1.0 + e)


def compliance_parallel(k, thickness_m, young_modulus_pa):
    """Surface compliance ``C_par(k)`` (m/Pa * m^2) to a tangential load along ``k``."""
    k = np.asarray(k, dtype=float)
    mu = young_modulus_pa / 3.0
    return (1.0 - deficit_parallel(k * thickness_m)) / (2.0 * mu * k)


def compliance_perpendicular(k, thickness_m, young_modulus_pa):
    """Surface compliance ``C_perp(k)`` to a tangential load across ``k``."""
    k = np.asarray(k, dtype=float)
    mu = young_modulus_pa / 3.0
    return (1.0 - deficit_perpendicular(k * thickness_m)) / (mu * k)


#: ``r(0) * H / delta`` as ``H / delta -> inf``: the layer's kernel is the
#: half-space one minus this uniform offset times ``delta / H`` (plus
#: ``O((delta/H)^3)``).  ``(1/2) int_0^inf (d_par/2 + d_perp) dq`` with
#: ``int d_perp = log 2``; the d_par integral is evaluated at import (graded
#: Gauss, 1e-15).  The offset moves no bead when the net traction is zero.
def _half_space_offset():
    edges = np.concatenate([[0.0], 0.5 * 2.0 ** np.arange(7)])  # to 32: e^-64
    t, w = _gauss01(2 * _N_PANEL)
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        total += float(np.sum(deficit_parallel(lo + (hi - lo) * t) * w) * (hi - lo))
    return 0.5 * (0.5 * total + np.log(2.0))


HALF_SPACE_OFFSET = _half_space_offset()


def thin_film_kernel_integral(thickness_ratio, eps):
    """``int g_H dX`` (normalised units) of the thin-film limit, ``2 pi H/delta * eps``.

    ``u = 3 H T / E_s`` locally: in units of ``3/(2 pi E_s)`` and of ``L/2``
    the kernel tends to ``(4 pi H / L) delta(X)``.
    """
    return 4.0 * np.pi * float(thickness_ratio)


# --------------------------------------------------------------------------
# spectrum rho(p) of the correction
# --------------------------------------------------------------------------


def _geometric_uniform(lo, top, width, n):
    """Nodes/weights on [0, top]: geometric panels (ratio 4) from ``lo`` up to
    ``width`` (log or 1/q-type features at 0), then uniform panels of at most
    ``width`` up to ``top``; [0, lo] is dropped (negligible by construction)."""
    t, w = _gauss01(n)
    width = min(width, top)
    n_geo = max(int(np.ceil(np.log(width / lo) / np.log(4.0))), 1)
    edges = list(width * 4.0 ** -np.arange(n_geo, -1, -1, dtype=float))
    n_uni = int(np.ceil((top - width) / width))
    if n_uni > 0:
        edges += list(np.linspace(width, top, n_uni + 1)[1:])
    e = np.asarray(edges)
    a, b = e[:-1, None], e[1:, None]
    return (a + (b - a) * t).ravel(), ((b - a) * w).ravel()


def kernel_spectrum(p, h, t=None):
    """``rho(p)`` of the correction (track-width units), at wavenumbers ``p``.

    Parameters
    ----------
    p : array_like
        Axial wavenumbers times ``delta`` (> 0).
    h : float
        ``H / delta``.
    t : array_like, optional
        Transverse offsets ``y / delta`` of the receiving points: the result
        then has shape ``p.shape + t.shape`` (point-wise kernel).  None: the
        width average.

    Returns
    -------
    ndarray
        ``rho``: ``r(s) = (1/pi) int_0^inf cos(p s) rho(p) dp`` in units of
        ``3 / (2 pi E_s)``.  ``~ -2 log p`` as ``p -> 0``, ``~ e^{-2 p h}``
        for large ``p``.
    """
    p = np.asarray(p, dtype=float).ravel()
    nu_top = _DECAY / h
    tt = None if t is None else np.abs(np.asarray(t, dtype=float).ravel())
    # sinc^2(nu/2) or sinc(nu/2) cos(nu t) oscillate with period >= 2 pi / (1 + t)
    osc = np.pi / (1.0 + (0.0 if tt is None else float(tt.max(initial=0.0))))
    # nu < _TINY / h adds ~nu / p to rho at the lowest p, whose weight is ~p: negligible
    nu, wn = _geometric_uniform(_TINY * min(1.0, 1.0 / h), nu_top, min(osc, 1.0 / h), _N_PANEL)
    sinc = np.sinc(nu / (2.0 * np.pi))
    weight = (sinc * sinc)[:, None] if tt is None else sinc[:, None] * np.cos(nu[:, None] * tt[None, :])
    out = np.empty((p.size, 1 if tt is None else tt.size))
    for i in range(0, p.size, 256):
        pp = p[i : i + 256, None]
        q = np.hypot(pp, nu[None, :])
        f = (0.5 * deficit_parallel(q * h) * pp * pp + deficit_perpendicular(q * h) * nu * nu) / q**3
        out[i : i + 256] = 2.0 * (f * wn) @ weight  # nu and -nu
    return out[:, 0] if tt is None else out


# --------------------------------------------------------------------------
# stable small-argument helpers for the closed-form moments
# --------------------------------------------------------------------------


def _sin_over(k):
    """``sin(k)/k``."""
    return np.sinc(k / np.pi)


def _first_moment_factor(k):
    """``2 (sin k - k cos k) / k^2`` = ``int_{-1}^{1} x' sin(k x') dx'``."""
    k = np.asarray(k, dtype=float)
    small = np.abs(k) < 1e-2
    ks = np.where(small, 1.0, k)
    exact = 2.0 * (np.sin(ks) - ks * np.cos(ks)) / (ks * ks)
    series = 2.0 * k / 3.0 - k**3 / 15.0 + k**5 / 420.0
    return np.where(small, series, exact)


@dataclass(frozen=True)
class LayerKernel:
    """The correction ``r`` of one (eps, H/L), as weighted wavenumbers.

    ``r(X) = sum_j a_j cos(kappa_j X)`` (normalised ``X``, units of
    ``3/(2 pi E_s)``), resolved for ``|X| <= x_range``.  Point-wise variants
    (transverse offsets) carry one column of ``a`` per offset.

    Build with :meth:`build`; every method is then a matrix product.
    """

    eps: float
    thickness_ratio: float
    x_range: float
    #: Normalised wavenumbers kappa_j (conjugate to the normalised x).
    kappa: np.ndarray
    #: Quadrature weights times rho/pi: (n,) width-averaged, (n, m) point-wise.
    amplitude: np.ndarray
    #: Transverse offsets y/delta of the point-wise columns (None: averaged).
    offsets: np.ndarray | None = None

    @classmethod
    def build(cls, eps, thickness_ratio, x_range=4.0, offsets=None):
        """Precompute the correction for ``eps = 2 delta/L`` and ``H/L``.

        Parameters
        ----------
        eps : float
            ``2 delta / L`` (> 0).
        thickness_ratio : float
            ``H / L`` (> 0).
        x_range : float
            Largest normalised distance ``|x' - x|`` needed (bead to far tip).
        offsets : array_like, optional
            Transverse offsets ``y / delta`` for point-wise kernels.
        """
        eps, ratio, x_range = float(eps), float(thickness_ratio), float(x_range)
        if not (eps > 0 and ratio > 0 and x_range > 0 and np.isfinite(eps + ratio + x_range)):
            raise ValueError(f"eps, H/L and x_range must be positive, got {eps}, {ratio}, {x_range}")
        h = 2.0 * ratio / eps  # H / delta
        s_range = x_range / eps  # in track widths
        # panels: width <= 1/h (rho's scale) and <= 2.5/s_range (cos(p s) phase)
        width = min(1.0 / h, 2.5 / s_range)
        p, w = _geometric_uniform(_TINY * width, _DECAY / h, width, _N_PANEL)
        off = None if offsets is None else np.asarray(offsets, dtype=float).ravel()
        rho = kernel_spectrum(p, h, off)
        amp = (w / np.pi)[:, None] * rho if off is not None else w * rho / np.pi
        return cls(eps, ratio, x_range, p / eps, amp, off)

    def _sum(self, phase_fn, x):
        """``sum_j amplitude_j f(kappa_j, x)`` for a (kappa, x) factor ``f``, in blocks."""
        x = np.asarray(x, dtype=float)
        flat = x.ravel()
        cols = self.amplitude.reshape(len(self.kappa), -1)
        out = np.empty((flat.size, cols.shape[1]))
        for i in range(0, flat.size, _CHUNK):
            out[i : i + _CHUNK] = phase_fn(self.kappa[None, :], flat[i : i + _CHUNK, None]) @ cols
        return out.reshape(x.shape + ((cols.shape[1],) if self.offsets is not None else ()))

    def correction(self, X):
        """``r(X)`` (normalised distance ``X``; units of ``3/(2 pi E_s)``)."""
        return self._sum(lambda k, s: np.cos(k * s), X)

    def correction_derivative(self, X):
        """``dr/dX`` (normalised)."""
        return self._sum(lambda k, s: -k * np.sin(k * s), X)

    def kernel(self, X):
        """The layer's kernel ``g_H(X) = arcsch(|X|/eps) - r(X)`` (width-averaged)."""
        from .contact import _asinh_ratio

        return _asinh_ratio(self.eps, np.abs(np.asarray(X, dtype=float))) - self.correction(X)

    def segment(self, c, d, x):
        """Matrix ``S[i, j] = int_{c_j}^{d_j} r(x_i - x') dx'`` (segments ``c <= d``).

        ``sum_k a_k [sin(kappa (x - c)) - sin(kappa (x - d))] / kappa``, separable
        in ``x`` and the segment: the block of the motile operators on a
        piecewise-constant ``u'``.  Width-averaged kernels only.
        """
        c, d = np.asarray(c, dtype=float).ravel(), np.asarray(d, dtype=float).ravel()
        x = np.asarray(x, dtype=float).ravel()
        k = self.kappa[:, None]
        mid, half = 0.5 * (c + d), 0.5 * (d - c)
        # sin(k(x-c)) - sin(k(x-d)) = 2 cos(k(x - mid)) sin(k half)
        amp = self.amplitude[:, None] * 2.0 * half[None, :] * _sin_over(k * half[None, :])
        cm, sm = amp * np.cos(k * mid[None, :]), amp * np.sin(k * mid[None, :])
        out = np.empty((x.size, c.size))
        for i in range(0, x.size, _CHUNK):
            kx = x[i : i + _CHUNK, None] * self.kappa[None, :]
            out[i : i + _CHUNK] = np.cos(kx) @ cm + np.sin(kx) @ sm
        return out

    def m0(self, x):
        """``int_{-1}^{1} r(x - x') dx'`` (the correction to :func:`contact.m0`)."""
        return self._sum(lambda k, s: 2.0 * np.cos(k * s) * _sin_over(k), x)

    def first_moment(self, x):
        """``int_{-1}^{1} x' r(x - x') dx'`` (the correction to :func:`contact.first_moment`)."""
        return self._sum(lambda k, s: np.sin(k * s) * _first_moment_factor(k), x)

    def flow_integral(self, x, flow, n_per_unit=None):
        """``int_{-1}^{1} r(x - x') v(x') dx'`` for a flow profile ``v`` (vectorised).

        Composite Gauss-Legendre in ``x'`` with panels no wider than ``H/L``
        (``r`` is analytic in ``|Im X| < 4 H/L``: error ~1e-13).
        """
        x = np.asarray(x, dtype=float)
        n_pan = max(int(np.ceil(2.0 / min(self.thickness_ratio, 1.0))), 1) if n_per_unit is None else n_per_unit
        t, w = _gauss01(_N_PANEL)
        edges = np.linspace(-1.0, 1.0, n_pan + 1)
        xp = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * t).ravel()
        wp = ((edges[1:] - edges[:-1])[:, None] * w).ravel()
        vals = np.asarray(flow(xp), dtype=float) * wp
        # sum_j a_j cos(kappa_j (x - x')) v(x') w': separable in cos/sin
        c_src = np.cos(np.outer(self.kappa, xp)) @ vals
        s_src = np.sin(np.outer(self.kappa, xp)) @ vals
        cols = self.amplitude.reshape(len(self.kappa), -1)
        flat = x.ravel()
        out = np.empty((flat.size, cols.shape[1]))
        for i in range(0, flat.size, _CHUNK):
            kx = self.kappa[None, :] * flat[i : i + _CHUNK, None]
            out[i : i + _CHUNK] = (np.cos(kx) * c_src + np.sin(kx) * s_src) @ cols
        return out.reshape(x.shape + ((cols.shape[1],) if self.offsets is not None else ()))


# --------------------------------------------------------------------------
# beads: the static correction at known transverse offsets
# --------------------------------------------------------------------------


def _chebyshev_count(h, t_max):
    """Chebyshev points in ``|t| in [0, t_max]`` for ~1e-13: the correction is
    analytic in ``|Im t| < 2 h`` (Bernstein ratio of the interval)."""
    b = 4.0 * h / t_max
    return int(np.clip(np.ceil(30.0 / np.log(b + np.hypot(b, 1.0))), 4, 64))


def _barycentric(nodes, values, t):
    """Interpolate ``values`` (rows: points, columns: nodes, first-kind Chebyshev
    points ``nodes``) at one abscissa ``t`` per row."""
    m = len(nodes)
    j = np.arange(m)
    w = (-1.0) ** j * np.sin((2 * j + 1) * np.pi / (2 * m))
    diff = t[:, None] - nodes[None, :]
    hit = diff == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        c = w / diff
        out = np.sum(c * values, axis=1) / np.sum(c, axis=1)
    rows = hit.any(axis=1)
    out[rows] = values[rows][hit[rows]]
    return out


def static_correction(x, eps, thickness_ratio, offsets=None):
    """Correction of the static linear-flow moment ``N1`` for a layer, at each bead.

    ``N1_H(x) = N1(x) - C(x)`` with ``C = int_{-1}^{1} x' r(x - x') dx'``:
    width-averaged, or at each bead's transverse offset ``offsets = y/delta``
    (point-wise kernel, interpolated in ``|y|`` on Chebyshev points).

    Parameters
    ----------
    x : array_like
        Normalised axial positions of the beads.
    eps : float
        ``2 delta / L``.
    thickness_ratio : float
        ``H / L``.
    offsets : array_like, optional
        ``y / delta`` of each bead (same shape as ``x``).
    """
    x = np.asarray(x, dtype=float)
    x_range = max(float(np.max(np.abs(x), initial=0.0)) + 1.0, 2.0)
    if offsets is None:
        return LayerKernel.build(eps, thickness_ratio, x_range).first_moment(x)
    t = np.abs(np.asarray(offsets, dtype=float)).ravel()
    if t.size != x.size:
        raise ValueError(f"{t.size} transverse offsets for {x.size} positions")
    t_max = max(float(t.max(initial=0.0)), 0.5)
    m = _chebyshev_count(2.0 * thickness_ratio / eps, t_max)
    nodes = 0.5 * t_max * (1.0 - np.cos(np.pi * (np.arange(m) + 0.5) / m))
    kern = LayerKernel.build(eps, thickness_ratio, x_range, offsets=nodes)
    return _barycentric(nodes, kern.first_moment(x.ravel()), t).reshape(x.shape)


def static_displacement(x, v1, xi, length_m, track_width_m, young_modulus_pa, thickness_m, y_m=None):
    """Static displacement (m) of the linear flow ``v = v1 x`` on a bonded layer.

    The half-space closed form of :mod:`pipeline.model.contact` (width-averaged,
    or point-wise at transverse offsets ``y_m``) minus the layer's correction.
    """
    from . import contact

    eps = 2.0 * track_width_m / length_m
    ratio = thickness_m / length_m
    k = xi * v1 * contact.prefactor(length_m, young_modulus_pa)
    if y_m is None:
        return contact.static_displacement(
            x, v1, xi, length_m, track_width_m, young_modulus_pa
        ) - k * static_correction(x, eps, ratio)
    half = contact.static_displacement_at(x, y_m, v1, xi, length_m, track_width_m, young_modulus_pa)
    return half - k * static_correction(x, eps, ratio, np.asarray(y_m, dtype=float) / track_width_m)
