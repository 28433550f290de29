"""Synthetic experiments with a known friction coefficient.

A cell of length ``L`` sits on a straight fibronectin track of width ``delta``
(any angle, anywhere in the field) on an incompressible elastic half-space of
Young modulus ``E``. Its actin flows along the axis with a known profile
``v(x)`` (``x = 2 (s - c) / L``) and pulls on the gel with the traction
``T_x = xi (v - v_substrate)`` spread uniformly over the strip under the cell.
The gel surface displacement is the Boussinesq-Cerruti solution of that strip
load, evaluated at every bead's own rest position (closed form across the
strip, graded Gauss quadrature along the axis, which converges exponentially
despite the logarithmic singularity under the load). The images are rendered
from these exact positions (Gaussian spots integrated over each pixel, never
rounded), with camera drift, photobleaching, Poisson and read noise.

:func:`make_sequence` builds one sequence in memory; :func:`write_experiment`
writes a whole experiment in the input contract of :mod:`pipeline.io` and the
ground truth *beside* it (``<out>.truth/``), never inside.

Units: the physics is in SI internally; names with ``_um``, ``_px``,
``_kpa``... carry their unit. Points are (x, y) = (column, row) in pixels,
pixel centres at integer coordinates; ``shift_xy`` of a frame means its
content sits at ``p + shift`` compared with bead frame 0.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import math
import pathlib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
from scipy import special
from scipy.spatial import cKDTree

log = logging.getLogger(__name__)

__all__ = [
    "SceneParams",
    "SyntheticSequence",
    "PRESETS",
    "flow_profile_um_per_s",
    "phi_kernel",
    "graded_rule",
    "strip_kernel",
    "strip_displacement",
    "contact_displacement_1d",
    "solve_traveling_wave_traction",
    "render_spots",
    "cell_mask",
    "make_sequence",
    "experiment_plan",
    "write_experiment",
]


# ---------------------------------------------------------------------------
# Scene parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneParams:
    """Everything that defines one synthetic sequence.

    Geometry is given in the drift-free reference frame (bead frame 0). The
    axis direction is ``(cos angle, sin angle)`` in (x, y) image coordinates
    (image y points down, so a positive angle turns clockwise on screen).
    """

    # acquisition
    pixel_size_um: float = 0.16
    shape_yx: tuple[int, int] = (512, 512)
    n_frames: int = 15
    frame_interval_s: float = 5.0
    # cell and track
    cell_length_um: float = 50.0  #: L, axial extent of the cell (and of the traction)
    track_width_um: float = 13.0  #: delta, width of the track (and of the traction strip)
    angle_deg: float = 0.0
    centre_xy_px: tuple[float, float] | None = None  #: cell centre at t = 0; None: image centre
    # mechanics
    young_modulus_kpa: float = 5.0
    xi_pa_s_per_m: float = 1.0e10
    #: Tip velocity v(x = 1) of the actin flow (um/s); negative: flow from the
    #: tips toward the centre (retrograde flow of the paper).
    v1_um_per_s: float = -0.05
    #: "linear": v = v1 x (the paper's fit law); "sinh": the model's static
    #: profile v0 = v1 sinh(x / alpha) / sinh(1 / alpha) (same tip velocity);
    #: "crawling": the traveling wave of the paper's crawling model (sections
    #: 3-4) with the parameters below: flow, traction and speed all from
    #: pipeline.model.crawling (v1, alpha and cell_speed_um_per_s are then
    #: outputs, see :func:`crawling_wave`).
    profile: str = "linear"
    alpha: float = 0.3
    #: V, translation speed of the whole cell along +axis (um/s); 0: static.
    #: For "crawling" it must be the wave's speed (:func:`with_crawling_speed`).
    cell_speed_um_per_s: float = 0.0
    #: Thickness H of the gel bonded to the glass (um); None: semi-infinite.
    gel_thickness_um: float | None = None
    #: Crawling model: eta h, viscosity times lamellipod height (Pa s m; the
    #: tip layers of the flow are sqrt(eta h / xi) wide).
    eta_h_pa_s_m: float = 0.1
    #: Crawling model: v+ - v- (polymerisation at the front minus
    #: depolymerisation at the back, um/s) and (v+ + v-)/2.
    delta_v_um_per_s: float = 0.15
    vm_um_per_s: float = 0.15
    #: Crawling model: h chi c0 (N/m), contractile stress times height; it
    #: drops out of the traveling wave (uniform stress), only sets the
    #: non-dimensional gamma and time unit of the paper (Table 1: 1 kPa um).
    contractile_tension_n_per_m: float = 1e-3
    # beads
    bead_density_per_um2: float = 0.5
    bead_min_distance_um: float = 0.3  #: hard-core distance between bead centres
    bead_psf_sigma_um: float = 0.2
    bead_photons: float = 2000.0  #: median integrated photons of a bead
    bead_photons_spread: float = 0.3  #: log-normal sigma of the bead brightness
    bead_background_photons: float = 30.0  #: per pixel
    # actin
    actin_psf_sigma_um: float = 0.25
    actin_diffuse_photons: float = 100.0  #: per pixel inside the cell
    speckle_density_per_um2: float = 1.5
    speckle_photons: float = 1200.0  #: integrated photons of a speckle at mid-life
    speckle_lifetime_s: float = 40.0  #: mean lifetime (turnover) of a speckle
    actin_background_photons: float = 40.0
    cell_edge_um: float = 0.4  #: width of the smooth edge of the cell mask
    cell_corner_radius_um: float = 3.0
    # camera
    read_noise_e: float = 2.0
    gain_adu_per_e: float = 1.0
    offset_adu: float = 100.0
    vignetting: float = 0.15  #: relative illumination drop at the field corners
    actin_bleach_time_s: float = 600.0
    bead_bleach_time_s: float = 3000.0
    rest_delay_s: float = 900.0  #: time from the last frame to the rest image (trypsin)
    drift_step_px: float = 0.3  #: std of each axis of the drift step between frames
    rest_drift_px: float = 4.0  #: typical magnitude of the rest image drift
    # realistic nuisances (issue 11): all off by default; see docs/synthetic.md
    #: seed of the camera's fixed pattern and of the illumination geometry: one
    #: microscope per experiment (experiment_plan sets it to the experiment seed)
    camera_seed: int = 0
    hot_pixel_fraction: float = 0.0  #: fraction of the sensor's pixels that are hot
    hot_pixel_adu: tuple[float, float] = (300.0, 20000.0)  #: log-uniform range of a hot pixel's excess
    fixed_pattern_adu: float = 0.0  #: std of the per-pixel and of the per-column offset (ADU)
    #: distance of each channel's vignetting centre from the image centre (in half-widths)
    illumination_offcentre: float = 0.0
    illumination_tilt: float = 0.0  #: relative illumination change from one field edge to the other
    illumination_hotspot: float = 0.0  #: relative excess at the centre of a broad hot spot
    illumination_hotspot_sigma: float = 0.2  #: hot spot sigma / largest field side
    actin_haze_photons: float = 0.0  #: out-of-focus glow of the cell body (per pixel, peak)
    actin_haze_sigma_um: float = 4.0  #: blur of that glow
    edge_wave_um: float = 0.0  #: largest excursion of the wavy cell edges
    tail_taper: float = 0.0  #: 0: square rear; 0.8: rear narrowed to 20% of the track width
    tail_length_frac: float = 0.3  #: fraction of L over which the tail tapers
    fan_width_um: float = 0.0  #: how far the front lamellipodium reaches beyond each track edge
    fan_length_frac: float = 0.3  #: fraction of L over which the fan widens
    distractor: str = "none"  #: "none", "cell" (a neighbour off the track) or "debris"
    distractor_brightness: float = 1.5  #: its diffuse actin relative to the cell's
    bead_depth_fraction: float = 0.0  #: fraction of the beads below the surface layer
    bead_surface_layer_um: float = 0.0  #: thickness of the surface layer (uniform depth in it)
    bead_depth_max_um: float = 4.0  #: deepest bead of the fraction below (uniform depth)
    bead_defocus_um: float = 0.8  #: depth at which a bead's PSF sigma is sqrt(2) times in-focus

    def __post_init__(self) -> None:
        if self.profile not in ("linear", "sinh", "crawling"):
            raise ValueError(f"profile must be 'linear', 'sinh' or 'crawling', not {self.profile!r}")
        if self.n_frames < 2:
            raise ValueError("n_frames must be >= 2")
        for name in (
            "pixel_size_um",
            "cell_length_um",
            "track_width_um",
            "young_modulus_kpa",
            "xi_pa_s_per_m",
            "frame_interval_s",
            "bead_psf_sigma_um",
            "actin_psf_sigma_um",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.gel_thickness_um is not None and not self.gel_thickness_um > 0:
            raise ValueError("gel_thickness_um must be > 0 (or None: semi-infinite)")
        if self.distractor not in ("none", "cell", "debris"):
            raise ValueError(f"distractor must be 'none', 'cell' or 'debris', not {self.distractor!r}")
        if not 0.0 <= self.tail_taper <= 0.9:
            raise ValueError("tail_taper must be in [0, 0.9]")
        for name in ("hot_pixel_fraction", "bead_depth_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1]")

    @property
    def epsilon(self) -> float:
        """Aspect ratio eps = 2 delta / L."""
        return 2.0 * self.track_width_um / self.cell_length_um

    @property
    def centre0_xy_px(self) -> tuple[float, float]:
        if self.centre_xy_px is not None:
            return (float(self.centre_xy_px[0]), float(self.centre_xy_px[1]))
        ny, nx = self.shape_yx
        return ((nx - 1) / 2.0, (ny - 1) / 2.0)

    @property
    def v1_fit_um_per_s(self) -> float:
        """Least-squares slope of v(x) over x in [-1, 1] (= v1 for "linear")."""
        if self.profile == "linear":
            return self.v1_um_per_s
        if self.profile == "crawling":
            x, w = np.polynomial.legendre.leggauss(64)
            return float(1.5 * np.sum(w * x * flow_profile_um_per_s(x, self)))
        a = self.alpha
        # (3/2) int x sinh(x/a) dx / sinh(1/a) = 3 (a coth(1/a) - a^2)
        return 3.0 * self.v1_um_per_s * (a / math.tanh(1.0 / a) - a * a)


# ---------------------------------------------------------------------------
# Flow and contact mechanics (pure functions, SI inside)
# ---------------------------------------------------------------------------


def flow_profile_um_per_s(x: np.ndarray, params: SceneParams) -> np.ndarray:
    """Actin velocity v(x) along the axis (um/s, lab frame) at normalised ``x``.

    Defined for all x (the traction is cut at |x| = 1 by the caller).
    """
    x = np.asarray(x, dtype=float)
    if params.profile == "linear":
        return params.v1_um_per_s * x
    if params.profile == "crawling":
        return np.polynomial.chebyshev.chebval(np.clip(x, -1.0, 1.0), crawling_wave(params).flow_series) * 1e6
    a = params.alpha
    # sinh(x/a)/sinh(1/a) written with exponentials of non-positive arguments
    # so that a small alpha does not overflow.
    ax = np.abs(x)
    ratio = np.exp((ax - 1.0) / a) * (1.0 - np.exp(-2.0 * ax / a)) / (1.0 - math.exp(-2.0 / a))
    return params.v1_um_per_s * np.sign(x) * ratio


def phi_kernel(t: np.ndarray, young_modulus_pa: float) -> np.ndarray:
    """Paper's 1-D kernel phi(t) = 3 arcsch(|t|) / (2 pi E) (1/Pa)."""
    t = np.abs(np.asarray(t, dtype=float))
    with np.errstate(divide="ignore"):
        return 3.0 * np.arcsinh(1.0 / t) / (2.0 * np.pi * young_modulus_pa)


def graded_rule(
    n_layers: int = 20, ratio: float = 0.25, n_gauss: int = 10, n_gauss_outer: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss rule on [0, 1] geometrically graded toward 0.

    Layers [r^(k+1), r^k] (k < n_layers) plus [0, r^n_layers], each with a
    Gauss-Legendre rule: the hp-quadrature that integrates f(t) log(t) (and
    near-singular features at any scale down to r^n_layers) with exponential
    convergence. The two outer (largest) layers get ``n_gauss_outer`` points
    for smooth but fast-varying loads (sinh profiles with small alpha).

    Returns
    -------
    t, w : ndarray
        Nodes in (0, 1) and weights, summing to 1.
    """
    edges = np.concatenate([[0.0], ratio ** np.arange(n_layers, -1, -1, dtype=float)])
    nodes, weights = [], []
    n_el = len(edges) - 1
    for k, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        n = n_gauss_outer if k >= n_el - 2 else n_gauss
        g, gw = np.polynomial.legendre.leggauss(n)
        nodes.append(lo + 0.5 * (hi - lo) * (g + 1.0))
        weights.append(0.5 * (hi - lo) * gw)
    return np.concatenate(nodes), np.concatenate(weights)


_DEFAULT_RULE = graded_rule()
_t, _w = _DEFAULT_RULE
#: Graded toward both ends of [0, 1]: the traction of a crawling cell has an
#: integrable power singularity at its trailing tip, the far end of a side.
_TWO_SIDED_RULE = (np.concatenate((0.5 * _t, 1.0 - 0.5 * _t[::-1])), np.concatenate((0.5 * _w, 0.5 * _w[::-1])))
del _t, _w


def _rule(params: "SceneParams") -> tuple[np.ndarray, np.ndarray]:
    return _TWO_SIDED_RULE if params.profile == "crawling" else _DEFAULT_RULE


def _strip_primitive(eta: np.ndarray, X: np.ndarray) -> np.ndarray:
    # Antiderivative in eta of (2 X^2 + eta^2) / (X^2 + eta^2)^(3/2).
    r = np.sqrt(X * X + eta * eta)
    return eta / r + np.arcsinh(eta / np.abs(X))


def _strip_primitive_depth(eta: np.ndarray, X: np.ndarray, z: np.ndarray) -> np.ndarray:
    # Antiderivative in eta of (2 X^2 + eta^2 + z^2) / (A^2 + eta^2)^(3/2),
    # A^2 = X^2 + z^2: = 1/sqrt(A^2 + eta^2) + X^2 / (A^2 + eta^2)^(3/2),
    # whose primitives are arcsinh(eta / A) and X^2 eta / (A^2 r).
    A2 = X * X + z * z
    r = np.sqrt(A2 + eta * eta)
    return (X * X / A2) * eta / r + np.arcsinh(eta / np.sqrt(A2))


def strip_kernel(
    X: np.ndarray, b: np.ndarray, track_width: float, depth: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Cerruti kernel of a line load across the strip, integrated over y'.

    For a unit tangential (axial) force per unit area on the line segment
    {x' = 0, |y'| <= delta/2}, the surface displacement at (X, b) of an
    incompressible half-space is ``(3 / (4 pi E)) * (kx, ky)`` per unit
    axial length, with (closed form of the y' integral of eq. boussinesq at
    z = 0)::

        kx = [eta/r + arcsinh(eta/|X|)] from eta = b - delta/2 to b + delta/2
        ky = X [1/r(b - delta/2) - 1/r(b + delta/2)],  r(eta) = sqrt(X^2 + eta^2)

    Parameters
    ----------
    X : ndarray
        Axial distance from the load line to the point (m); must be non-zero.
    b : ndarray
        Transverse position of the point from the track centre line (m).
    track_width : float
        delta (m).

    depth : ndarray or float, optional
        Depth z >= 0 of the point below the surface (m). At depth the Green
        tensor of the incompressible half-space (Landau & Lifshitz, Theory of
        Elasticity, section 8, Poisson ratio 1/2; the paper's matrix G) is
        ``G_xx = 3 (2X^2 + Y^2 + z^2) / (4 pi E R^3)``,
        ``G_yx = 3 X Y / (4 pi E R^3)``, ``R^2 = X^2 + Y^2 + z^2``, and with
        ``A^2 = X^2 + z^2`` the y' integrals are::

            kx = [X^2 eta / (A^2 r) + arcsinh(eta / A)],   r = sqrt(A^2 + eta^2)
            ky = X [1/r(b - delta/2) - 1/r(b + delta/2)]

        (z = 0 gives the surface forms above). The vertical displacement
        (``G_zx = 3 X z / (4 pi E R^3)``) is not computed: it moves a bead
        along the optical axis by far less than its depth of field.

    Returns
    -------
    kx, ky : ndarray
        Dimensionless kernels (multiply by 3 / (4 pi E) and integrate the
        traction along the axis to get metres).
    """
    h = 0.5 * track_width
    e_hi = b + h
    e_lo = b - h
    depth = np.asarray(depth, dtype=float)
    if not np.any(depth):
        kx = _strip_primitive(e_hi, X) - _strip_primitive(e_lo, X)
        ky = X * (1.0 / np.sqrt(X * X + e_lo * e_lo) - 1.0 / np.sqrt(X * X + e_hi * e_hi))
        return kx, ky
    kx = _strip_primitive_depth(e_hi, X, depth) - _strip_primitive_depth(e_lo, X, depth)
    z2 = depth * depth
    ky = X * (1.0 / np.sqrt(X * X + z2 + e_lo * e_lo) - 1.0 / np.sqrt(X * X + z2 + e_hi * e_hi))
    return kx, ky


def _axial_nodes(
    p: np.ndarray, half_length: float, rule: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Nodes s (N, 2M) on [-h, h] graded toward p (one point per row) from both
    # sides (the kernel is log-singular at s = p), their offsets d = s - p
    # computed directly (s - p in floating point collapses to 0 near p), and
    # the weights.
    t, w = rule
    right = half_length - p
    left = p + half_length
    d = np.concatenate([right[:, None] * t, -left[:, None] * t], axis=1)
    ws = np.concatenate([right[:, None] * w, left[:, None] * w], axis=1)
    return p[:, None] + d, d, ws


def strip_displacement(
    a: np.ndarray,
    b: np.ndarray,
    traction: Callable[[np.ndarray], np.ndarray],
    cell_length: float,
    track_width: float,
    young_modulus_pa: float,
    rule: tuple[np.ndarray, np.ndarray] | None = None,
    chunk: int = 2048,
    depth: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Displacement of the gel under an axial strip traction (m), at the surface or at depth.

    The traction ``T_x(s)`` acts on the rectangle |s| <= L/2, |y| <= delta/2
    (axis frame, origin at the cell centre); the gel is an incompressible
    elastic half-space (Boussinesq-Cerruti, paper eq. boussinesq at z = 0).

    Parameters
    ----------
    a, b : ndarray
        Axial and transverse coordinates of the points (m), same shape.
    traction : callable
        ``traction(s)`` -> T_x (Pa) for axial positions s (m), |s| <= L/2.
    cell_length, track_width : float
        L and delta (m).
    young_modulus_pa : float
        E (Pa).
    rule : (t, w), optional
        Graded rule on [0, 1] (:func:`graded_rule`).
    depth : ndarray or float, optional
        Depth of each point below the surface (m, >= 0; see
        :func:`strip_kernel`). Below the surface the integrand is smooth but
        peaks over an axial width ~depth, which the graded rule resolves.

    Returns
    -------
    u_a, u_b : ndarray
        Axial and transverse displacement (m), shape of ``a``.
    """
    rule = _DEFAULT_RULE if rule is None else rule
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    z = np.asarray(depth, dtype=float)
    shape = np.broadcast_shapes(a.shape, b.shape, z.shape)
    a = np.broadcast_to(a, shape).ravel()
    b = np.broadcast_to(b, shape).ravel()
    z = np.broadcast_to(z, shape).ravel()
    h = 0.5 * cell_length
    out_a = np.empty_like(a)
    out_b = np.empty_like(a)
    pref = 3.0 / (4.0 * np.pi * young_modulus_pa)
    for i in range(0, a.size, chunk):
        aa, bb = a[i : i + chunk], b[i : i + chunk]
        p = np.clip(aa, -h, h)
        s, d, ws = _axial_nodes(p, h, rule)
        X = (aa - p)[:, None] - d
        # X is 0 only on a zero-length side (weight 0, a bead at a tip): keep
        # the kernel finite there.
        X = np.where(X == 0.0, h, X)
        kx, ky = strip_kernel(X, bb[:, None], track_width, z[i : i + chunk, None])
        tw = traction(s) * ws
        out_a[i : i + chunk] = pref * np.sum(tw * kx, axis=1)
        out_b[i : i + chunk] = pref * np.sum(tw * ky, axis=1)
    return out_a.reshape(shape), out_b.reshape(shape)


def contact_displacement_1d(
    x: np.ndarray,
    traction_norm: Callable[[np.ndarray], np.ndarray],
    cell_length: float,
    epsilon: float,
    young_modulus_pa: float,
    rule: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Width-averaged axial displacement, the paper's 1-D law (m).

    ``u(x) = (L/2) int_{-1}^{1} phi((x' - x)/eps) T(x') dx'`` (eq. dispkernel)
    with T(x') = ``traction_norm(x')`` (Pa) at normalised x'; for the static
    cell T = xi v and this is eq. us_static.
    """
    rule = _DEFAULT_RULE if rule is None else rule
    x = np.asarray(x, dtype=float)
    flat = x.ravel()
    p = np.clip(flat, -1.0, 1.0)
    s, d, ws = _axial_nodes(p, 1.0, rule)
    t = (p - flat)[:, None] + d  # x' - x
    t = np.where(t == 0.0, 1.0, t)  # only on a zero-length side (weight 0)
    u = 0.5 * cell_length * np.sum(phi_kernel(t / epsilon, young_modulus_pa) * traction_norm(s) * ws, axis=1)
    return u.reshape(x.shape)


@dataclass(frozen=True)
class TravelingWaveTraction:
    """Piecewise-constant traction of a cell translating at constant speed.

    Attributes
    ----------
    edges : ndarray
        Cell boundaries in normalised x (Chebyshev-Lobatto, clustered at the tips).
    traction_pa : ndarray
        T on each cell (Pa).
    """

    edges: np.ndarray
    traction_pa: np.ndarray

    @property
    def midpoints(self) -> np.ndarray:
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """T at normalised x (linear interpolation between cell midpoints)."""
        return np.interp(x, self.midpoints, self.traction_pa)


def solve_traveling_wave_traction(
    v_norm: Callable[[np.ndarray], np.ndarray],
    xi: float,
    speed: float,
    epsilon: float,
    young_modulus_pa: float,
    n_cells: int = 800,
    kernel_correction: Callable[[np.ndarray], np.ndarray] | None = None,
) -> TravelingWaveTraction:
    """Traction of a traveling-wave (steadily translating) cell.

    In the cell frame the substrate displacement is steady, Du/Dt = -V du/ds
    = -(2V/L) du/dx, and with u = (L/2) K[T] (eq. dispkernel) the friction law
    T = xi (v - Du/Dt) becomes ``T - xi V (K[T])' = xi v``, where
    ``(K[T])'(x) = d/dx int phi((x'-x)/eps) T(x') dx'`` (the paper's
    traveling-wave equation u + (xi L/2) int phi Du/Dt = (xi L/2) int phi v,
    written for the traction). Solved by collocation at the midpoints of a
    piecewise-constant T, for which (K[T])' is exact in closed form.
    Independent of :mod:`pipeline.model.contact` on purpose (the truth must
    not share code with the estimator it tests); the two agree to ~3e-4 at
    800 cells (tests/test_synth.py).

    Parameters
    ----------
    v_norm : callable
        Lab-frame actin velocity (m/s) at normalised x.
    xi : float
        Friction coefficient (Pa s/m).
    speed : float
        V (m/s), along +axis.
    epsilon : float
        2 delta / L.
    young_modulus_pa : float
        E (Pa).
    kernel_correction : callable, optional
        ``r(X)``: the kernel is ``arcsch(|X|/eps) - r(X)`` (normalised ``X``;
        a bonded layer, :meth:`LayerCorrection.width_averaged`).
    """
    j = np.arange(n_cells + 1)
    edges = -np.cos(np.pi * j / n_cells)
    mid = 0.5 * (edges[1:] + edges[:-1])
    pref = 3.0 / (2.0 * np.pi * young_modulus_pa)
    d = np.abs(edges[None, :] - mid[:, None])
    a = np.arcsinh(epsilon / d)
    if kernel_correction is not None:
        a = a - kernel_correction(d)
    B = pref * (a[:, :-1] - a[:, 1:])
    A = np.eye(n_cells) - xi * speed * B
    rhs = xi * v_norm(mid)
    T = np.linalg.solve(A, rhs)
    return TravelingWaveTraction(edges=edges, traction_pa=T)


@dataclass(frozen=True)
class CrawlingWave:
    """A traveling wave of the paper's crawling model, in SI units.

    Attributes
    ----------
    dimensionless : CrawlingParameters
        ``(epsilon, alpha, gamma, delta_v, vm)`` of the paper, with the
        velocity unit ``chi c0 L / (2 eta)`` and time unit ``eta / (chi c0)``.
    speed : float
        V (m/s), the wave's own speed.
    velocity_unit : float
        chi c0 L / (2 eta) (m/s).
    flow_series : ndarray
        Chebyshev series of the lab-frame actin flow v(x) (m/s) on [-1, 1].
    wave : TravelingWave
        The solver's result (non-dimensional).
    traction_unit : float
        2 h chi c0 / L (Pa): T = traction_unit * f.
    """

    dimensionless: Any
    speed: float
    velocity_unit: float
    flow_series: np.ndarray
    wave: Any
    traction_unit: float

    def traction(self, x: np.ndarray) -> np.ndarray:
        """T (Pa) at normalised x (0 outside the cell)."""
        return self.traction_unit * self.wave.traction(np.asarray(x, dtype=float))


@functools.lru_cache(maxsize=64)
def _crawling_wave(length_um, track_um, e_kpa, xi, eta_h, dv_um, vm_um, tension) -> CrawlingWave:
    from .model import crawling  # forward physics only (never the estimators)

    L = length_um * 1e-6
    unit = tension * L / (2.0 * eta_h)  # chi c0 L / (2 eta) = h chi c0 L / (2 eta h)
    p = crawling.CrawlingParameters(
        epsilon=2.0 * track_um / length_um,
        alpha=math.sqrt(4.0 * eta_h / (xi * L * L)),
        gamma=3.0 * tension / (math.pi * L * e_kpa * 1e3),
        delta_v=dv_um * 1e-6 / unit,
        vm=vm_um * 1e-6 / unit,
    )
    wave = crawling.solve_traveling_wave(p, n_profile=401, profiles=False)
    # the profiles are tabulated on Chebyshev points of the first kind: this
    # least-squares fit of full degree is their interpolant
    series = np.polynomial.chebyshev.chebfit(wave.x, wave.v * unit, len(wave.x) - 1)
    return CrawlingWave(p, float(wave.V * unit), float(unit), series, wave, 2.0 * tension / L)


def crawling_wave(params: SceneParams) -> CrawlingWave:
    """The traveling wave of a ``profile="crawling"`` scene (cached)."""
    return _crawling_wave(
        params.cell_length_um,
        params.track_width_um,
        params.young_modulus_kpa,
        params.xi_pa_s_per_m,
        params.eta_h_pa_s_m,
        params.delta_v_um_per_s,
        params.vm_um_per_s,
        params.contractile_tension_n_per_m,
    )


def with_crawling_speed(params: SceneParams) -> SceneParams:
    """``params`` with ``cell_speed_um_per_s`` set to its crawling wave's speed."""
    if params.profile != "crawling":
        return params
    return dataclasses.replace(params, cell_speed_um_per_s=crawling_wave(params).speed * 1e6)


# ---------------------------------------------------------------------------
# Finite-thickness gel bonded to glass (independent of pipeline.model.layer)
# ---------------------------------------------------------------------------


def _layer_deficits(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Missing compliance of an incompressible layer (thickness H, bonded base,
    # free surface) relative to the half-space, q = k H: parallel to k
    # 1 - (sinh 2q + 2q)/(cosh 2q + 2q^2 + 1), across k 1 - tanh q; written
    # in exp(-2q) (del Alamo et al. 2007 for nu = 1/2; docs/contact_model.md).
    e = np.exp(-2.0 * q)
    d_par = 2.0 * e * (e + 1.0 - 2.0 * q + 2.0 * q * q) / (1.0 + e * e + 2.0 * e * (1.0 + 2.0 * q * q))
    return d_par, 2.0 * e / (1.0 + e)


@dataclass(frozen=True)
class LayerCorrection:
    """Real-space correction of the Boussinesq-Cerruti field for a bonded layer.

    The surface displacement of the layer is the half-space one minus
    ``G_D * T``, with the point-force correction tensor (1/m units, times
    ``1 / (2 pi mu)``, ``mu = E/3``)::

        G_D,xx = A0(r) - cos(2 phi) A2(r),   G_D,yx = -sin(2 phi) A2(r)
        A0 = int_0^inf (d_par/2 + d_perp)/2 J0(k r) dk,
        A2 = int_0^inf (d_par/2 - d_perp)/2 J2(k r) dk

    (Hankel transforms of the compliance deficits, ``phi`` the angle of the
    offset from the force's axis). ``d ~ e^{-2kH}``, so ``A0, A2`` are smooth
    on the scale ``H``: tabulated once on a uniform grid (spacing H/40) by
    composite Gauss-Legendre in k and interpolated by cubic splines (relative
    error ~1e-7), then integrated over the strip by tensor Gauss-Legendre.
    """

    thickness_m: float
    young_modulus_pa: float
    a0: Callable[[np.ndarray], np.ndarray]
    a2: Callable[[np.ndarray], np.ndarray]

    @classmethod
    def build(cls, thickness_m: float, young_modulus_pa: float, r_max_m: float) -> "LayerCorrection":
        from scipy.interpolate import CubicSpline

        H = float(thickness_m)
        r = np.linspace(0.0, 1.02 * r_max_m + 4 * H, int(np.ceil((1.02 * r_max_m + 4 * H) / (H / 40))) + 1)
        panel = min(1.0 / H, np.pi / r[-1])
        edges = np.arange(0.0, 34.0 / H + panel, panel)  # d < e^-68 beyond 34/H
        g, gw = np.polynomial.legendre.leggauss(16)
        k = (0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * np.diff(edges)[:, None] * g).ravel()
        wk = (0.5 * np.diff(edges)[:, None] * gw).ravel()
        d_par, d_perp = _layer_deficits(k * H)
        f0, f2 = wk * (d_par / 4 + d_perp / 2), wk * (d_par / 4 - d_perp / 2)
        a0 = np.empty_like(r)
        a2 = np.empty_like(r)
        for i in range(0, r.size, 256):
            kr = k[None, :] * r[i : i + 256, None]
            j0 = special.j0(kr)
            with np.errstate(invalid="ignore", divide="ignore"):  # J2 = 2 J1(x)/x - J0 (jv is ~20x slower)
                j2 = np.where(kr > 1e-3, 2.0 * special.j1(kr) / kr - j0, kr * kr / 8.0)
            a0[i : i + 256] = j0 @ f0
            a2[i : i + 256] = j2 @ f2
        return cls(H, float(young_modulus_pa), CubicSpline(r, a0), CubicSpline(r, a2))

    def tensor(self, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G_D,xx, G_D,yx) (m/N) at offsets (dx, dy) (m) from an axial point force."""
        r2 = dx * dx + dy * dy
        r = np.sqrt(r2)
        with np.errstate(invalid="ignore", divide="ignore"):
            c2 = np.where(r2 > 0, (dx * dx - dy * dy) / r2, 0.0)
            s2 = np.where(r2 > 0, 2.0 * dx * dy / r2, 0.0)
        a0, a2 = self.a0(r), self.a2(r)
        scale = 3.0 / (2.0 * np.pi * self.young_modulus_pa)
        return scale * (a0 - c2 * a2), -scale * s2 * a2

    def strip(self, a, b, traction, cell_length, track_width, chunk=512):
        """Correction (m) of :func:`strip_displacement` at points (a, b): subtract it."""
        H = self.thickness_m
        g, gw = np.polynomial.legendre.leggauss(8)

        def rule(lo, hi, n):
            e = np.linspace(lo, hi, n + 1)
            return (
                (0.5 * (e[:-1, None] + e[1:, None]) + 0.5 * np.diff(e)[:, None] * g).ravel(),
                (0.5 * np.diff(e)[:, None] * gw).ravel(),
            )

        hl, hw = 0.5 * cell_length, 0.5 * track_width
        s, ws = rule(-hl, hl, max(int(np.ceil(cell_length / (0.5 * H))), 16))
        t, wt = rule(-hw, hw, max(int(np.ceil(track_width / (0.5 * H))), 2))
        src_s = np.repeat(s, t.size)
        src_t = np.tile(t, s.size)
        w = np.repeat(ws * traction(s), t.size) * np.tile(wt, s.size)
        a = np.asarray(a, dtype=float).ravel()
        b = np.asarray(b, dtype=float).ravel()
        out_a, out_b = np.empty_like(a), np.empty_like(a)
        for i in range(0, a.size, chunk):
            gxx, gyx = self.tensor(a[i : i + chunk, None] - src_s[None, :], b[i : i + chunk, None] - src_t[None, :])
            out_a[i : i + chunk] = gxx @ w
            out_b[i : i + chunk] = gyx @ w
        return out_a, out_b

    def width_averaged(self, X: np.ndarray, track_width: float) -> np.ndarray:
        """Width-averaged axial kernel correction at axial distances X (m), in
        units of ``3 / (2 pi E)`` (the paper's arcsch kernel is in the same units)."""
        g, gw = np.polynomial.legendre.leggauss(24)
        n_pan = max(int(np.ceil(track_width / (0.5 * self.thickness_m))), 1)
        e = np.linspace(0.0, track_width, n_pan + 1)
        t = (0.5 * (e[:-1, None] + e[1:, None]) + 0.5 * np.diff(e)[:, None] * g).ravel()
        wt = (0.5 * np.diff(e)[:, None] * gw).ravel() * 2.0 * (1.0 - t / track_width)  # (delta - |t|)/delta, +-t
        X = np.asarray(X, dtype=float)
        gxx, _ = self.tensor(X.ravel()[:, None], t[None, :])
        return ((gxx @ wt) / (3.0 / (2.0 * np.pi * self.young_modulus_pa))).reshape(X.shape)


# ---------------------------------------------------------------------------
# Rendering (pure functions)
# ---------------------------------------------------------------------------


def render_spots(
    shape_yx: tuple[int, int],
    xy: np.ndarray,
    amplitude: np.ndarray,
    sigma_px: float | np.ndarray,
    radius_sigma: float = 4.0,
) -> np.ndarray:
    """Image of Gaussian spots integrated over each pixel (photons).

    Each spot of total ``amplitude`` is centred at its exact sub-pixel (x, y);
    pixel (row, col) covers [col - 1/2, col + 1/2] x [row - 1/2, row + 1/2], so
    its value is amplitude * dErf_x * dErf_y. Spots are truncated at
    ``radius_sigma`` sigma (the lost fraction is < 1e-4 at 4 sigma).
    ``sigma_px`` is one value or one per spot (defocused beads); the
    footprint is that of the widest, so group spots of similar width
    (:func:`render_spots_grouped`).
    """
    ny, nx = shape_yx
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (len(xy),))
    img = np.zeros(ny * nx)
    if len(xy) == 0:
        return img.reshape(shape_yx)
    r = int(math.ceil(radius_sigma * np.max(sigma_px)))
    offs = np.arange(-r, r + 1)
    ix0 = np.rint(xy[:, 0]).astype(np.int64)
    iy0 = np.rint(xy[:, 1]).astype(np.int64)
    cols = ix0[:, None] + offs  # (N, K)
    rows = iy0[:, None] + offs
    if np.ndim(sigma_px) == 0:
        scale = 1.0 / (math.sqrt(2.0) * sigma_px)
    else:
        scale = 1.0 / (math.sqrt(2.0) * np.broadcast_to(np.asarray(sigma_px, float), (len(xy),))[:, None])
    ex = 0.5 * (special.erf((cols + 0.5 - xy[:, :1]) * scale) - special.erf((cols - 0.5 - xy[:, :1]) * scale))
    ey = 0.5 * (special.erf((rows + 0.5 - xy[:, 1:]) * scale) - special.erf((rows - 0.5 - xy[:, 1:]) * scale))
    vals = amplitude[:, None, None] * ey[:, :, None] * ex[:, None, :]
    rr = np.broadcast_to(rows[:, :, None], vals.shape)
    cc = np.broadcast_to(cols[:, None, :], vals.shape)
    ok = (rr >= 0) & (rr < ny) & (cc >= 0) & (cc < nx)
    img += np.bincount((rr[ok] * nx + cc[ok]), weights=vals[ok], minlength=ny * nx)
    return img.reshape(shape_yx)


def _axis_frame(angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    th = math.radians(angle_deg)
    e = np.array([math.cos(th), math.sin(th)])
    n = np.array([-math.sin(th), math.cos(th)])
    return e, n


def cell_mask(
    shape_yx: tuple[int, int],
    centre_xy: tuple[float, float],
    angle_deg: float,
    length_px: float,
    width_px: float,
    edge_px: float,
    corner_px: float,
) -> np.ndarray:
    """Smooth cell-shaped mask in [0, 1] at pixel centres.

    A rectangle L x delta along the axis with rounded corners; the 1/2 level
    is exactly at its boundary (so the axial extent at half maximum is L);
    the edge is a tanh of width ``edge_px``.
    """
    ny, nx = shape_yx
    yy, xx = np.mgrid[0:ny, 0:nx].astype(float)
    e, n = _axis_frame(angle_deg)
    dx = xx - centre_xy[0]
    dy = yy - centre_xy[1]
    a = np.abs(dx * e[0] + dy * e[1])
    b = np.abs(dx * n[0] + dy * n[1])
    rc = min(corner_px, 0.5 * width_px, 0.5 * length_px)
    qa = a - (0.5 * length_px - rc)
    qb = b - (0.5 * width_px - rc)
    # signed distance of a rounded rectangle
    sd = np.hypot(np.maximum(qa, 0.0), np.maximum(qb, 0.0)) + np.minimum(np.maximum(qa, qb), 0.0) - rc
    return 0.5 * (1.0 - np.tanh(sd / max(edge_px, 1e-6)))


def _illumination(shape_yx: tuple[int, int], vignetting: float) -> np.ndarray:
    # Camera-fixed illumination falloff (does not drift with the sample).
    ny, nx = shape_yx
    yy, xx = np.mgrid[0:ny, 0:nx].astype(float)
    r2 = ((xx - (nx - 1) / 2) / max(nx / 2, 1)) ** 2 + ((yy - (ny - 1) / 2) / max(ny / 2, 1)) ** 2
    return 1.0 - vignetting * r2 / 2.0


def _camera(
    photons: np.ndarray, params: SceneParams, rng: np.random.Generator, defects: CameraDefects | None = None
) -> np.ndarray:
    # Shot noise, then read noise, gain and offset; uint16 like the camera.
    # A sensor's defects: hot pixels add dark electrons (with their shot
    # noise), the fixed pattern adds ADU, in every image alike.
    mean = np.clip(photons, 0.0, None)
    if defects is not None:
        mean = mean + defects.dark_electrons
    electrons = rng.poisson(mean).astype(float)
    electrons += rng.normal(0.0, params.read_noise_e, photons.shape)
    adu = electrons * params.gain_adu_per_e + params.offset_adu
    if defects is not None:
        adu = adu + defects.fixed_pattern_adu
    adu = np.rint(adu)
    return np.clip(adu, 0, 65535).astype(np.uint16)


# ---------------------------------------------------------------------------
# Realistic nuisances (issue 11): camera defects, uneven illumination, cell
# outlines that are not capsules, a distractor off the track, beads at depth.
# Each is off at its default; their draws come from their own streams so
# that a clean scene keeps its exact images.
# ---------------------------------------------------------------------------

#: SceneParams fields of the nuisances: in the truth's "nuisances" block
#: (present when one is on), not in its "params".
NUISANCE_FIELDS = (
    "camera_seed",
    "hot_pixel_fraction",
    "hot_pixel_adu",
    "fixed_pattern_adu",
    "illumination_offcentre",
    "illumination_tilt",
    "illumination_hotspot",
    "illumination_hotspot_sigma",
    "actin_haze_photons",
    "actin_haze_sigma_um",
    "edge_wave_um",
    "tail_taper",
    "tail_length_frac",
    "fan_width_um",
    "fan_length_frac",
    "distractor",
    "distractor_brightness",
    "bead_depth_fraction",
    "bead_surface_layer_um",
    "bead_depth_max_um",
    "bead_defocus_um",
)


def nuisances_on(params: SceneParams) -> dict[str, bool]:
    """Which of the nuisance families a scene renders."""
    return {
        "camera": params.hot_pixel_fraction > 0 or params.fixed_pattern_adu > 0,
        "illumination": bool(params.illumination_offcentre or params.illumination_tilt or params.illumination_hotspot),
        "haze": params.actin_haze_photons > 0,
        "outline": bool(params.edge_wave_um or params.tail_taper or params.fan_width_um),
        "distractor": params.distractor != "none",
        "depth": params.bead_depth_fraction > 0 or params.bead_surface_layer_um > 0,
    }


@dataclass(frozen=True)
class CameraDefects:
    """Fixed defects of one sensor, the same in every image it takes.

    Attributes
    ----------
    hot_xy : ndarray (K, 2) int
        (x, y) of the hot pixels.
    hot_excess_adu : ndarray (K,)
        Mean excess of each (dark current, ADU; it has its own shot noise).
    fixed_pattern_adu : ndarray (Y, X) int16
        Per-pixel plus per-column offset (ADU), added to the camera offset.
    dark_electrons : ndarray (Y, X)
        Mean dark electrons per image (hot pixels; 0 elsewhere).
    """

    hot_xy: np.ndarray
    hot_excess_adu: np.ndarray
    fixed_pattern_adu: np.ndarray
    dark_electrons: np.ndarray


def camera_defects(params: SceneParams) -> CameraDefects | None:
    """The sensor's hot pixels and fixed pattern (seeded by ``camera_seed``); None when off."""
    if not nuisances_on(params)["camera"]:
        return None
    ny, nx = params.shape_yx
    rng = np.random.default_rng(np.random.SeedSequence([int(params.camera_seed), 0xCA3E]))
    n_hot = int(rng.binomial(ny * nx, params.hot_pixel_fraction))
    flat = rng.choice(ny * nx, n_hot, replace=False)
    lo, hi = params.hot_pixel_adu
    excess = np.exp(rng.uniform(math.log(lo), math.log(hi), n_hot))
    sd = params.fixed_pattern_adu
    pattern = np.rint(rng.normal(0.0, sd, (ny, nx)) + rng.normal(0.0, sd, nx)[None, :]).astype(np.int16)
    dark = np.zeros(ny * nx)
    dark[flat] = excess / params.gain_adu_per_e
    hot_xy = np.stack([flat % nx, flat // nx], axis=1)
    return CameraDefects(
        hot_xy=hot_xy, hot_excess_adu=excess, fixed_pattern_adu=pattern, dark_electrons=dark.reshape(ny, nx)
    )


@dataclass(frozen=True)
class IlluminationGeometry:
    """Illumination of one channel (camera-fixed, relative to 1 at the centre).

    ``(1 - vignetting r^2 / 2) (1 + tilt u) (1 + hotspot exp(-d^2 / 2 sigma^2))``
    with ``r`` the distance to ``centre_xy_px`` in half-widths, ``u`` in
    [-1/2, 1/2] the position along ``tilt_angle_deg`` across the field and
    ``d`` the distance to ``hotspot_xy_px``.
    """

    vignetting: float
    centre_xy_px: tuple[float, float]
    tilt: float
    tilt_angle_deg: float
    hotspot: float
    hotspot_xy_px: tuple[float, float]
    hotspot_sigma_px: float


def illumination_geometry(params: SceneParams, channel: str) -> IlluminationGeometry:
    """Seeded (``camera_seed``) illumination geometry of ``channel`` ("actin" or "beads")."""
    ny, nx = params.shape_yx
    k = {"actin": 1, "beads": 2}[channel]
    rng = np.random.default_rng(np.random.SeedSequence([int(params.camera_seed), 0x111, k]))
    phi, psi = rng.uniform(0.0, 2 * math.pi, 2)
    hx, hy = rng.uniform(0.2, 0.8, 2)
    cx, cy = (nx - 1) / 2.0, (ny - 1) / 2.0
    off = params.illumination_offcentre
    return IlluminationGeometry(
        vignetting=params.vignetting,
        centre_xy_px=(cx + off * nx / 2 * math.cos(phi), cy + off * ny / 2 * math.sin(phi)),
        tilt=params.illumination_tilt,
        tilt_angle_deg=math.degrees(psi),
        hotspot=params.illumination_hotspot,
        hotspot_xy_px=(hx * (nx - 1), hy * (ny - 1)),
        hotspot_sigma_px=params.illumination_hotspot_sigma * max(nx, ny),
    )


def illumination_field(shape_yx: tuple[int, int], geom: IlluminationGeometry) -> np.ndarray:
    """Relative illumination (Y, X) of :class:`IlluminationGeometry` ``geom``."""
    ny, nx = shape_yx
    yy, xx = np.mgrid[0:ny, 0:nx].astype(float)
    cx, cy = geom.centre_xy_px
    r2 = ((xx - cx) / max(nx / 2, 1)) ** 2 + ((yy - cy) / max(ny / 2, 1)) ** 2
    c, s = math.cos(math.radians(geom.tilt_angle_deg)), math.sin(math.radians(geom.tilt_angle_deg))
    u = ((xx - (nx - 1) / 2) * c + (yy - (ny - 1) / 2) * s) / (nx * abs(c) + ny * abs(s))
    hx, hy = geom.hotspot_xy_px
    spot = np.exp(-((xx - hx) ** 2 + (yy - hy) ** 2) / (2 * geom.hotspot_sigma_px**2))
    return (1.0 - geom.vignetting * r2 / 2.0) * (1.0 + geom.tilt * u) * (1.0 + geom.hotspot * spot)


def _channel_illumination(params: SceneParams) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    # (actin, beads) illumination and their geometry for the truth
    if not nuisances_on(params)["illumination"]:
        illum = _illumination(params.shape_yx, params.vignetting)
        return illum, illum, {}
    geoms = {ch: illumination_geometry(params, ch) for ch in ("actin", "beads")}
    fields = {ch: illumination_field(params.shape_yx, g) for ch, g in geoms.items()}
    return fields["actin"], fields["beads"], {ch: dataclasses.asdict(g) for ch, g in geoms.items()}


def cell_outline_um(params: SceneParams, front_sign: float, rng: np.random.Generator) -> np.ndarray:
    """Outline of a cell that is not a capsule, (M, 2) (a, b) um in the axis frame.

    Half-width profile along ``u = (a + L/2) / L`` (rear u = 0 when
    ``front_sign`` = +1): the track's delta/2, narrowed toward the rear by
    ``tail_taper`` over ``tail_length_frac`` of L, widened toward the front by
    ``fan_width_um`` over ``fan_length_frac`` of L (a lamellipodium wider than
    the track), elliptic caps at both ends, and on each side a sum of three
    sinusoids (wavelengths 4-15 um) of largest excursion ``edge_wave_um``
    that vanishes at the tips. The axial extent is exactly [-L/2, L/2].
    """
    L, h = params.cell_length_um, 0.5 * params.track_width_um
    u = 0.5 * (1.0 - np.cos(np.linspace(0.0, math.pi, 401)))  # dense at the tips

    def smooth(t):
        t = np.clip(t, 0.0, 1.0)
        return t * t * (3.0 - 2.0 * t)

    tl, fl = max(params.tail_length_frac, 1e-6), max(params.fan_length_frac, 1e-6)
    body = h * (1.0 - params.tail_taper * (1.0 - smooth(u / tl)))
    body = body + params.fan_width_um * smooth((u - (1.0 - fl)) / fl)
    rear = min(params.cell_corner_radius_um, body[0]) / L
    front = max(params.cell_corner_radius_um, 0.5 * (h + params.fan_width_um)) / L
    env = np.ones_like(u)
    env = np.where(u < rear, np.sqrt(np.clip(1.0 - (1.0 - u / rear) ** 2, 0.0, 1.0)), env)
    env = np.where(u > 1 - front, np.sqrt(np.clip(1.0 - (1.0 - (1.0 - u) / front) ** 2, 0.0, 1.0)), env)
    half = body * env
    sides = []
    for _ in range(2):
        lam = rng.uniform(4.0, 15.0, 3)
        amp = rng.uniform(0.3, 1.0, 3)
        ph = rng.uniform(0.0, 2 * math.pi, 3)
        w = np.sum(amp[:, None] * np.sin(2 * math.pi * u[None, :] * L / lam[:, None] + ph[:, None]), axis=0)
        w *= params.edge_wave_um / amp.sum() * np.sqrt(np.sin(math.pi * u))
        sides.append(np.maximum(half + w, 0.2 * half))
    a = front_sign * (u - 0.5) * L
    upper = np.stack([a, sides[0]], axis=1)
    lower = np.stack([a[::-1], -sides[1][::-1]], axis=1)
    return np.vstack([upper, lower[1:-1]])


def _polygon_signed_distance(pts: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    # Signed distance (negative inside) of points to a closed polygon: the
    # nearest vertex of the outline resampled every 0.05 um (k-d tree), then
    # the exact distance to that vertex's two segments.
    from matplotlib.path import Path

    poly = np.asarray(polygon, float)
    nxt = np.roll(poly, -1, axis=0)
    n_sub = np.maximum(1, np.ceil(np.hypot(*(nxt - poly).T) / 0.05).astype(int))
    seg = np.repeat(np.arange(len(poly)), n_sub)
    frac = np.arange(len(seg)) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    dense = poly[seg] + (nxt - poly)[seg] * (frac / n_sub[seg])[:, None]
    _, j = cKDTree(dense).query(pts)
    m = len(dense)
    best = np.full(len(pts), np.inf)
    for k in (-1, 0):
        p0, p1 = dense[(j + k) % m], dense[(j + k + 1) % m]
        d = p1 - p0
        t = np.clip(np.einsum("ij,ij->i", pts - p0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0, 1)
        best = np.minimum(best, np.hypot(*(pts - p0 - t[:, None] * d).T))
    inside = Path(poly).contains_points(pts)
    return np.where(inside, -best, best)


class OutlineSDF:
    """Signed distance (um, negative inside) to an outline, tabulated once.

    Exact on a grid of ``spacing_um`` in the outline's frame, bilinear in
    between (error ~ spacing^2 / (8 R) for an edge of curvature radius R:
    ~1e-3 um at 0.08 um), +``pad_um`` beyond the tabulated box: rendering a
    frame costs an interpolation, not a distance computation.
    """

    def __init__(self, outline_um: np.ndarray, spacing_um: float = 0.08, pad_um: float = 4.0):
        self.outline_um = np.asarray(outline_um, float)
        self.lo = self.outline_um.min(axis=0) - pad_um
        hi = self.outline_um.max(axis=0) + pad_um
        self.h = spacing_um
        self.pad = pad_um
        na, nb = np.ceil((hi - self.lo) / spacing_um).astype(int) + 1
        ga, gb = np.meshgrid(
            self.lo[0] + spacing_um * np.arange(na), self.lo[1] + spacing_um * np.arange(nb), indexing="ij"
        )
        pts = np.stack([ga.ravel(), gb.ravel()], axis=1)
        self.grid = _polygon_signed_distance(pts, self.outline_um).reshape(na, nb)

    def __call__(self, a_um: np.ndarray, b_um: np.ndarray) -> np.ndarray:
        from scipy import ndimage

        ia = (np.asarray(a_um, float) - self.lo[0]) / self.h
        ib = (np.asarray(b_um, float) - self.lo[1]) / self.h
        return ndimage.map_coordinates(
            self.grid, [np.ravel(ia), np.ravel(ib)], order=1, mode="constant", cval=self.pad
        ).reshape(np.shape(a_um))


def outline_mask_at(a_um: np.ndarray, b_um: np.ndarray, sdf: OutlineSDF, edge_um: float) -> np.ndarray:
    """Smooth mask in [0, 1] of an outline at points (a, b) um of its frame; 1/2 on the outline."""
    return 0.5 * (1.0 - np.tanh(sdf(a_um, b_um) / max(edge_um, 1e-6)))


def outline_mask(
    shape_yx: tuple[int, int],
    centre_xy: np.ndarray,
    angle_deg: float,
    sdf: OutlineSDF,
    pixel_size_um: float,
    edge_um: float,
) -> np.ndarray:
    """:func:`outline_mask_at` at the pixel centres (outline frame centred at ``centre_xy`` px)."""
    ny, nx = shape_yx
    e, n = _axis_frame(angle_deg)
    ol = sdf.outline_um
    img_xy = centre_xy + (ol[:, :1] * e + ol[:, 1:] * n) / pixel_size_um
    pad = 8.0 * edge_um / pixel_size_um + 2.0
    x0, y0 = np.maximum(np.floor(img_xy.min(axis=0) - pad), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(img_xy.max(axis=0) + pad), [nx - 1, ny - 1]).astype(int)
    out = np.zeros(shape_yx)
    if x1 < x0 or y1 < y0:
        return out
    yy, xx = np.mgrid[y0 : y1 + 1, x0 : x1 + 1].astype(float)
    dx, dy = (xx - centre_xy[0]) * pixel_size_um, (yy - centre_xy[1]) * pixel_size_um
    out[y0 : y1 + 1, x0 : x1 + 1] = outline_mask_at(dx * e[0] + dy * e[1], dx * n[0] + dy * n[1], sdf, edge_um)
    return out


@dataclass(frozen=True)
class Distractor:
    """A second object in the actin channel, off the track (no traction, not in the blank).

    Attributes
    ----------
    kind : str
        "cell" (a neighbour with its own texture) or "debris" (small, bright).
    centre_xy_px : ndarray (2,)
        Centre in the reference frame (it drifts with the sample).
    angle_deg : float
        Orientation of its outline's first axis.
    outline_um : ndarray (M, 2)
        Outline in its own frame (um).
    sdf : OutlineSDF
        Its tabulated signed distance.
    photons : float
        Diffuse photons per pixel inside it.
    speckle_xy_px : ndarray (K, 2)
        Its (static) texture, reference frame.
    speckle_photons : ndarray (T, K)
        Per frame (the texture flickers with turnover).
    """

    kind: str
    centre_xy_px: np.ndarray
    angle_deg: float
    outline_um: np.ndarray
    sdf: OutlineSDF
    photons: float
    speckle_xy_px: np.ndarray
    speckle_photons: np.ndarray

    def truth(self) -> dict[str, Any]:
        r = np.hypot(*self.outline_um.T)
        return {
            "kind": self.kind,
            "centre_xy_px": self.centre_xy_px.tolist(),
            "angle_deg": self.angle_deg,
            "radius_um": [float(r.min()), float(r.max())],
            "photons_per_px": self.photons,
            "n_speckles": int(len(self.speckle_xy_px)),
        }


def place_distractor(params: SceneParams, rng: np.random.Generator) -> Distractor | None:
    """A neighbour cell or debris off the track and inside the field; None if it does not fit.

    Its bounding circle keeps 3 um from the track strip (and from a fan
    beyond it) and 1 um from the field edges.
    """
    p = params.pixel_size_um
    ny, nx = params.shape_yx
    if params.distractor == "cell":
        ax = np.array([rng.uniform(6.0, 10.0), rng.uniform(4.0, 7.0)])
        photons = params.distractor_brightness * params.actin_diffuse_photons
    else:
        ax = rng.uniform(1.0, 2.5) * np.array([1.0, rng.uniform(0.6, 1.0)])
        photons = 8.0 * params.distractor_brightness * params.actin_diffuse_photons
    t = np.linspace(0.0, 2 * math.pi, 121)[:-1]
    wobble = 1.0 + 0.08 * np.sin(3 * t + rng.uniform(0, 2 * math.pi))
    outline = np.stack([ax[0] * np.cos(t), ax[1] * np.sin(t)], axis=1) * wobble[:, None]
    angle = rng.uniform(0.0, 180.0)
    R = float(ax.max() * 1.08)
    e, n = _axis_frame(params.angle_deg)
    c0 = np.array(params.centre0_xy_px)
    clear = 0.5 * params.track_width_um + params.edge_wave_um + params.fan_width_um + R + 3.0
    cand = rng.uniform([R + 1.0, R + 1.0], [nx * p - R - 1.0, ny * p - R - 1.0], (2000, 2)) / p
    off = np.abs((cand - c0) @ n) * p
    ok = np.flatnonzero(off >= clear)
    if len(ok) == 0:
        log.warning("synthetic distractor does not fit beside the track: none rendered")
        return None
    centre = cand[ok[0]]
    k = rng.poisson(params.speckle_density_per_um2 * math.pi * ax[0] * ax[1]) if params.distractor == "cell" else 0
    rr, th = np.sqrt(rng.random(k)), rng.uniform(0, 2 * math.pi, k)
    ed, nd = _axis_frame(angle)
    loc = (rr * ax[0] * np.cos(th))[:, None] * ed + (rr * ax[1] * np.sin(th))[:, None] * nd
    amp = params.speckle_photons * rng.lognormal(0.0, 0.3, k)[None, :] * rng.lognormal(0.0, 0.3, (params.n_frames, k))
    return Distractor(
        kind=params.distractor,
        centre_xy_px=centre,
        angle_deg=float(angle),
        outline_um=outline,
        sdf=OutlineSDF(outline, spacing_um=0.05, pad_um=2.0),
        photons=float(photons),
        speckle_xy_px=centre + loc / p,
        speckle_photons=amp,
    )


def render_distractor(params: SceneParams, d: Distractor, frame: int, shift_xy: np.ndarray) -> np.ndarray:
    """Photons (Y, X) of the distractor in one actin frame (before bleaching and illumination)."""
    c = d.centre_xy_px + shift_xy
    m = outline_mask(params.shape_yx, c, d.angle_deg, d.sdf, params.pixel_size_um, params.cell_edge_um)
    sp = render_spots(
        params.shape_yx,
        d.speckle_xy_px + shift_xy,
        d.speckle_photons[frame],
        params.actin_psf_sigma_um / params.pixel_size_um,
    )
    return d.photons * m + sp * np.minimum(1.0, 2.0 * m)


def bead_depths_um(n: int, params: SceneParams, rng: np.random.Generator) -> np.ndarray:
    """Depth of each bead below the surface (um): uniform in the surface layer, a fraction deeper."""
    z = rng.uniform(0.0, params.bead_surface_layer_um, n)
    deep = rng.random(n) < params.bead_depth_fraction
    z[deep] = rng.uniform(
        params.bead_surface_layer_um, max(params.bead_depth_max_um, params.bead_surface_layer_um), int(deep.sum())
    )
    return z


def defocused_sigma_um(depth_um: np.ndarray, params: SceneParams) -> np.ndarray:
    """PSF sigma of a bead at depth (focus on the surface): ``sigma0 sqrt(1 + (z / z_d)^2)``.

    The Gaussian-beam widening with ``z_d = bead_defocus_um``; the spot keeps
    its photons, so its peak drops as 1 / (1 + (z / z_d)^2).
    """
    return params.bead_psf_sigma_um * np.sqrt(1.0 + (np.asarray(depth_um) / params.bead_defocus_um) ** 2)


def render_spots_grouped(
    shape_yx: tuple[int, int], xy: np.ndarray, amplitude: np.ndarray, sigma_px: np.ndarray
) -> np.ndarray:
    """:func:`render_spots` with one sigma per spot, spots grouped by footprint (cost ~ sum of footprints)."""
    sigma_px = np.asarray(sigma_px, float)
    radius = np.ceil(4.0 * sigma_px).astype(int)
    img = np.zeros(shape_yx)
    for r in np.unique(radius):
        k = radius == r
        img += render_spots(shape_yx, xy[k], np.asarray(amplitude)[k], sigma_px[k])
    return img


def _cell_shape(params: SceneParams, rng: np.random.Generator | None) -> tuple[OutlineSDF | None, dict[str, Any]]:
    # outline's distance table (None: the capsule of cell_mask) and its truth
    if rng is None or not nuisances_on(params)["outline"]:
        return None, {}
    V = params.cell_speed_um_per_s
    front = math.copysign(1.0, V) if V else float(rng.choice([-1.0, 1.0]))
    outline = cell_outline_um(params, front, rng)
    keep = np.unique(np.linspace(0, len(outline) - 1, 200).astype(int))
    return OutlineSDF(outline), {
        "front_sign": front,
        "cell_length_um": float(np.ptp(outline[:, 0])),
        "half_width_um": [float(-outline[:, 1].min()), float(outline[:, 1].max())],
        "outline_axis_frame_um": np.round(outline[keep], 4).tolist(),
    }


def _blur(img: np.ndarray, sigma_px: float) -> np.ndarray:
    # Gaussian blur by FFT on a zero-padded copy (a 4 um glow is a 50-tap
    # kernel at 0.16 um/px: direct convolution costs ~10x more)
    from scipy import fft, ndimage

    pad = int(math.ceil(4 * sigma_px))
    big = np.pad(img, pad)
    out = fft.irfft2(ndimage.fourier_gaussian(fft.rfft2(big), sigma_px, n=big.shape[1]), s=big.shape)
    return out[pad : pad + img.shape[0], pad : pad + img.shape[1]]


def _actin_extras(
    params: SceneParams, mask: np.ndarray, distractor: Distractor | None, frame: int, shift_xy: np.ndarray
) -> np.ndarray:
    # Out-of-focus glow of the cell (its mask blurred) and the distractor,
    # in photons before bleaching; neither is in the blank.
    out = np.zeros(params.shape_yx)
    if params.actin_haze_photons > 0:
        out += params.actin_haze_photons * _blur(mask, params.actin_haze_sigma_um / params.pixel_size_um)
    if distractor is not None:
        out += render_distractor(params, distractor, frame, shift_xy)
    return out


def _nuisance_truth(
    params: SceneParams,
    on: Mapping[str, bool],
    illum: Mapping[str, Any],
    shape: Mapping[str, Any],
    distractor: Distractor | None,
    defects: CameraDefects | None,
    depth_um: np.ndarray,
) -> dict[str, Any]:
    # JSON-able record of every nuisance of a scene ({} for a clean one)
    if not any(on.values()):
        return {}
    out: dict[str, Any] = {"on": dict(on), "knobs": _jsonable({k: getattr(params, k) for k in NUISANCE_FIELDS})}
    if defects is not None:
        out["camera"] = {
            "n_hot_pixels": int(len(defects.hot_xy)),
            "hot_pixels_file": "hot_pixels.csv",
            "fixed_pattern_file": "fixed_pattern_adu.tif",
            "fixed_pattern_std_adu": float(defects.fixed_pattern_adu.std()),
        }
    if illum:
        out["illumination"] = _jsonable(illum)
    if shape:
        out["cell_shape"] = shape
    if on["distractor"]:
        out["distractor"] = None if distractor is None else distractor.truth()
    if on["depth"]:
        deep = depth_um > params.bead_surface_layer_um
        out["beads_at_depth"] = {
            "surface_layer_um": params.bead_surface_layer_um,
            "n_below_surface_layer": int(deep.sum()),
            "fraction_below": float(deep.mean()),
            "max_depth_um": float(depth_um.max()) if len(depth_um) else 0.0,
        }
    return out


# ---------------------------------------------------------------------------
# One sequence
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SyntheticSequence:
    """Images of one synthetic sequence and their ground truth.

    Positions are in pixels, (x, y), in the drift-free reference frame (bead
    frame 0) unless the name says ``_img`` (as seen in that image, drift
    included).

    Attributes
    ----------
    params : SceneParams
    actin, beads : ndarray (T, Y, X) uint16
    rest, blank : ndarray (Y, X) uint16
    times_s : ndarray (T,)
    shift_xy : ndarray (T, 2)
        Drift of each frame (both channels), shift_xy[0] = 0.
    rest_shift_xy : ndarray (2,)
        Drift of the rest image (and of the blank actin image).
    bead_rest_xy : ndarray (N, 2)
        Bead positions at rest.
    bead_disp_um : ndarray (T, N, 2)
        True bead displacement from rest, (dx, dy) in um, image axes.
    bead_photons : ndarray (N,)
    centre_xy_px : ndarray (T, 2)
        Cell centre per frame.
    axis_angle_deg : float
    cell_length_um : ndarray (T,)
    profile : dict of ndarray
        Truth profiles in the cell frame: ``x`` (normalised), ``v_um_per_s``,
        ``traction_pa``, ``u_mean_um`` (width-averaged axial displacement,
        the 1-D law), ``u_centre_um`` (axial displacement on the centre line).
    """

    params: SceneParams
    actin: np.ndarray
    beads: np.ndarray
    rest: np.ndarray
    blank: np.ndarray
    times_s: np.ndarray
    shift_xy: np.ndarray
    rest_shift_xy: np.ndarray
    bead_rest_xy: np.ndarray
    bead_disp_um: np.ndarray
    bead_photons: np.ndarray
    centre_xy_px: np.ndarray
    axis_angle_deg: float
    cell_length_um: np.ndarray
    profile: dict[str, np.ndarray] = field(default_factory=dict)
    #: depth (um) and PSF sigma (um) of each bead; None: all in focus on the surface
    bead_depth_um: np.ndarray | None = None
    bead_sigma_um: np.ndarray | None = None
    camera: CameraDefects | None = None
    #: realised draws of the nuisances (JSON-able), empty for a clean scene
    nuisances: dict[str, Any] = field(default_factory=dict)


def _traction_fn(params: SceneParams, layer: "LayerCorrection | None" = None) -> Callable[[np.ndarray], np.ndarray]:
    """T(x) (Pa) at normalised x in [-1, 1] (static or traveling wave)."""
    xi = params.xi_pa_s_per_m
    if params.profile == "crawling":
        return crawling_wave(params).traction

    def v_norm(x):
        return flow_profile_um_per_s(x, params) * 1e-6

    if params.cell_speed_um_per_s == 0.0:
        return lambda x: xi * v_norm(x)
    corr = None
    if layer is not None:  # the collocation needs r at ~1e6 distances: a spline of the width average
        from scipy.interpolate import CubicSpline

        grid = np.linspace(0.0, 2.0, 2001)
        corr = CubicSpline(
            grid, layer.width_averaged(grid * 0.5 * params.cell_length_um * 1e-6, params.track_width_um * 1e-6)
        )
    return solve_traveling_wave_traction(
        v_norm,
        xi,
        params.cell_speed_um_per_s * 1e-6,
        params.epsilon,
        params.young_modulus_kpa * 1e3,
        kernel_correction=corr,
    )


def _layer_for(params: SceneParams, r_max_m: float) -> "LayerCorrection | None":
    if params.gel_thickness_um is None:
        return None
    return LayerCorrection.build(params.gel_thickness_um * 1e-6, params.young_modulus_kpa * 1e3, r_max_m)


def _bead_positions(params: SceneParams, margin_px: float, rng: np.random.Generator) -> np.ndarray:
    # Poisson process with a hard core (random sequential addition) over the
    # field plus a margin, so that drifting frames stay filled.
    ny, nx = params.shape_yx
    lo = np.array([-margin_px, -margin_px])
    hi = np.array([nx - 1 + margin_px, ny - 1 + margin_px])
    area_um2 = float(np.prod(hi - lo)) * params.pixel_size_um**2
    target = rng.poisson(params.bead_density_per_um2 * area_um2)
    dmin = params.bead_min_distance_um / params.pixel_size_um
    pts = np.empty((0, 2))
    for _ in range(20):
        need = target - len(pts)
        if need <= 0:
            break
        cand = lo + (hi - lo) * rng.random((int(need * 1.2) + 10, 2))
        if dmin > 0:
            if len(pts):
                d, _ = cKDTree(pts).query(cand, k=1)
                cand = cand[d >= dmin]
            pairs = cKDTree(cand).query_pairs(dmin, output_type="ndarray")
            keep = np.ones(len(cand), bool)
            keep[pairs[:, 1]] = False
            cand = cand[keep]
        pts = np.vstack([pts, cand[:need]])
    return pts


def _drift(params: SceneParams, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    steps = rng.normal(0.0, params.drift_step_px, (params.n_frames, 2))
    steps[0] = 0.0
    shifts = np.cumsum(steps, axis=0)
    ang = rng.uniform(0, 2 * np.pi)
    mag = params.rest_drift_px * rng.uniform(0.5, 1.5)
    rest = shifts[-1] + mag * np.array([math.cos(ang), math.sin(ang)])
    return shifts, rest


def _flow_gradient_per_s(x: np.ndarray, params: SceneParams) -> np.ndarray:
    # dv/ds (1/s) at normalised x
    x = np.asarray(x, dtype=float)
    L = params.cell_length_um
    if params.profile == "linear":
        return np.full_like(x, 2.0 * params.v1_um_per_s / L)
    if params.profile == "crawling":
        der = np.polynomial.chebyshev.chebder(crawling_wave(params).flow_series)
        return 2.0 / L * np.polynomial.chebyshev.chebval(np.clip(x, -1.0, 1.0), der) * 1e6
    a = params.alpha
    ax = np.abs(x)
    # cosh(x/a) / sinh(1/a) without overflow
    ratio = np.exp((ax - 1.0) / a) * (1.0 + np.exp(-2.0 * ax / a)) / (1.0 - math.exp(-2.0 / a))
    return 2.0 * params.v1_um_per_s / (L * a) * ratio


def _speckle_tracks(
    params: SceneParams,
    centres_px: np.ndarray,
    times: np.ndarray,
    rng: np.random.Generator,
    band_width_um: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Speckle positions (T, K, 2) px (reference frame) and amplitudes (T, K).

    Speckles are born across a band of ``band_width_um`` (default: the track
    width) centred on the axis; an outline wider than the track (a fan) is
    given its full width, and the caller masks them by the outline.

    The speckles move with the actin, ds/dt = v(2 (s - c(t)) / L) along the
    axis (RK4 on a fine clock), and live an exponential lifetime tau. Their
    density stays uniform and steady (``speckle_density_per_um2``) so that the
    texture does not change the cell's apparent length: they appear in the
    cell at the rate rho0 (1/tau + dv/ds) per unit area (compensating the
    compression of a converging flow; clipped at 0) plus, at a tip where the
    flow enters the cell, at the inflow rate rho0 |v - V| per unit width.
    Each fades in and out over ``min(frame interval, life/2)``.
    Amplitude 0 and NaN position: not alive at that frame.
    """
    W = params.track_width_um if band_width_um is None else band_width_um
    x_birth, birth, life = _speckle_births(params, times, rng, W)
    n = len(birth)
    b = rng.uniform(-0.5, 0.5, n) * W
    amp0 = params.speckle_photons * rng.lognormal(0.0, 0.3, n)
    return _advected_speckles(params, centres_px, times, x_birth, birth, life, b, amp0)


def _speckle_births(
    params: SceneParams, times: np.ndarray, rng: np.random.Generator, W: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Birth place (normalised x), birth time (s) and lifetime (s) of every speckle of a band ``W`` um wide.

    The population alive at ``times[0]`` first, then the volumetric births
    inside the cell and the births at a tip where the flow enters (see
    :func:`_speckle_tracks`).
    """
    L = params.cell_length_um
    tau = params.speckle_lifetime_s
    rho0 = params.speckle_density_per_um2
    V = params.cell_speed_um_per_s
    t0, t1 = times[0], times[-1]
    duration = t1 - t0
    # volumetric births, by rejection against the largest rate
    xs = np.linspace(-1, 1, 201)
    rate = np.clip(1.0 / tau + _flow_gradient_per_s(xs, params), 0.0, None)
    rmax = float(rate.max())
    n_try = rng.poisson(rho0 * L * W * rmax * duration)
    x_try = rng.uniform(-1.0, 1.0, n_try)
    ok = rng.random(n_try) * rmax < np.clip(1.0 / tau + _flow_gradient_per_s(x_try, params), 0.0, None)
    x_vol = x_try[ok]
    t_vol = rng.uniform(t0, t1, len(x_vol))
    # tip births where the flow (relative to the moving cell) enters
    x_tip, t_tip = [], []
    for side in (-1.0, 1.0):
        inflow = -side * (float(flow_profile_um_per_s(np.array(side), params)) - V)
        if inflow > 0:
            k = rng.poisson(rho0 * W * inflow * duration)
            x_tip.append(np.full(k, side * (1.0 - 1e-9)))
            t_tip.append(rng.uniform(t0, t1, k))
    # the population alive at t0: uniform, ages and remaining lives exponential
    n0 = rng.poisson(rho0 * L * W)
    age0 = rng.exponential(tau, n0)
    x_birth = np.concatenate([rng.uniform(-1.0, 1.0, n0), x_vol, *x_tip])
    birth = np.concatenate([t0 - age0, t_vol, *t_tip])
    life = np.concatenate([age0 + rng.exponential(tau, n0), rng.exponential(tau, len(birth) - n0)])
    return x_birth, birth, life


def _advected_speckles(
    params: SceneParams,
    centres_px: np.ndarray,
    times: np.ndarray,
    x_birth: np.ndarray,
    birth: np.ndarray,
    life: np.ndarray,
    b: np.ndarray,
    amp0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (T, K, 2) px and amplitudes (T, K) of speckles carried by the flow (RK4 on a fine clock).

    ``b`` is each speckle's offset across the axis (um) and ``amp0`` its peak
    amplitude (photons); see :func:`_speckle_tracks`.
    """
    p = params.pixel_size_um
    L = params.cell_length_um
    V = params.cell_speed_um_per_s
    t0, t1 = times[0], times[-1]
    n = len(birth)
    death = birth + life
    e, nrm = _axis_frame(params.angle_deg)
    fade = np.minimum(params.frame_interval_s, 0.5 * life)
    s = np.zeros(n)  # axial position (um) from the t = 0 centre, lab frame
    started = np.zeros(n, bool)
    out_xy = np.full((len(times), n, 2), np.nan)
    out_amp = np.zeros((len(times), n))
    dt = min(0.5, params.frame_interval_s / 4)
    clock = np.unique(np.concatenate([np.arange(t0, t1, dt), times]))
    frame_of = {float(t): i for i, t in enumerate(times)}

    def vel(s_, t_):
        x = 2.0 * (s_ - V * t_) / L
        return flow_profile_um_per_s(np.clip(x, -1.0, 1.0), params)

    prev = clock[0]
    for t in clock:
        h = t - prev
        move = started & (death > prev)
        if h > 0 and move.any():
            y = s[move]
            k1 = vel(y, prev)
            k2 = vel(y + 0.5 * h * k1, prev + 0.5 * h)
            k3 = vel(y + 0.5 * h * k2, prev + 0.5 * h)
            k4 = vel(y + h * k3, t)
            s[move] = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        # appear at the clock step of their birth (within dt of it); the
        # initial population starts at t0
        born = ~started & (birth <= t)
        s[born] = V * t + 0.5 * L * x_birth[born]
        started |= born
        prev = t
        i = frame_of.get(float(t))
        if i is not None:
            alive = started & (death > t)
            pos = s[alive, None] * e + b[alive, None] * nrm
            out_xy[i, alive] = centres_px[0] + pos / p
            age = t - birth[alive]
            env = np.clip(np.minimum(age, life[alive] - age) / fade[alive], 0.0, 1.0)
            out_amp[i, alive] = amp0[alive] * env
    return out_xy, out_amp


def make_sequence(params: SceneParams, rng: np.random.Generator) -> SyntheticSequence:
    """Render one synthetic sequence and its ground truth.

    Parameters
    ----------
    params : SceneParams
    rng : numpy.random.Generator
        Source of all randomness (beads, speckles, drift, noise): the same
        seed gives the same sequence.
    """
    params = with_crawling_speed(params)
    p = params.pixel_size_um
    ny, nx = params.shape_yx
    T = params.n_frames
    times = np.arange(T) * params.frame_interval_s
    e, _ = _axis_frame(params.angle_deg)
    c0 = np.array(params.centre0_xy_px)
    centres = c0[None, :] + (params.cell_speed_um_per_s * times / p)[:, None] * e[None, :]

    shifts, rest_shift = _drift(params, rng)
    # farthest bead-to-traction distance: field diagonal plus the cell and its travel
    reach = (math.hypot(nx, ny) * p + params.cell_length_um + abs(params.cell_speed_um_per_s) * times[-1]) * 1e-6
    gel_layer = _layer_for(params, reach)
    traction_x = _traction_fn(params, gel_layer)
    on = nuisances_on(params)
    # the nuisances' own stream (spawning leaves rng's stream untouched)
    nrng = rng.spawn(1)[0] if any(on.values()) else None

    max_shift = float(np.max(np.abs(np.vstack([shifts, rest_shift[None, :]]))))
    sig_b = params.bead_psf_sigma_um / p
    rest_xy = _bead_positions(params, margin_px=max_shift + 6 * sig_b + 4.0, rng=rng)
    n_beads = len(rest_xy)
    photons = params.bead_photons * rng.lognormal(0.0, params.bead_photons_spread, n_beads)
    depth_um = bead_depths_um(n_beads, params, nrng) if on["depth"] else np.zeros(n_beads)
    sig_bead_px = defocused_sigma_um(depth_um, params) / p if on["depth"] else sig_b
    disp = _bead_displacements_um(params, rest_xy, centres, traction_x, gel_layer, depth_um)

    illum_actin, illum, illum_truth = _channel_illumination(params)
    defects = camera_defects(params)
    beads, rest = _bead_images(
        params, rest_xy, disp, shifts, rest_shift, photons, sig_bead_px, on["depth"], illum, defects, rng
    )
    actin, blank, shape_truth, distractor = _actin_images(
        params, centres, shifts, times, on, illum_actin, defects, rng, nrng
    )

    profile = _truth_profile(params, traction_x, gel_layer)
    return SyntheticSequence(
        params=params,
        actin=actin,
        beads=beads,
        rest=rest,
        blank=blank,
        times_s=times,
        shift_xy=shifts,
        rest_shift_xy=rest_shift,
        bead_rest_xy=rest_xy,
        bead_disp_um=disp,
        bead_photons=photons,
        centre_xy_px=centres,
        axis_angle_deg=params.angle_deg,
        cell_length_um=np.full(T, params.cell_length_um),
        profile=profile,
        bead_depth_um=depth_um if on["depth"] else None,
        bead_sigma_um=sig_bead_px * p if on["depth"] else None,
        camera=defects,
        nuisances=_nuisance_truth(params, on, illum_truth, shape_truth, distractor, defects, depth_um),
    )


def _bead_displacements_um(
    params: SceneParams,
    rest_xy: np.ndarray,
    centres: np.ndarray,
    traction_x: Callable,
    gel_layer: Any,
    depth_um: np.ndarray,
) -> np.ndarray:
    """Displacement (T, N, 2) um of every bead from its rest position, frame by frame.

    Static cell: computed once; motile: the wave follows the cell's centre
    ``centres`` (T, 2) px.
    """
    p = params.pixel_size_um
    e, nrm = _axis_frame(params.angle_deg)
    L_m = params.cell_length_um * 1e-6
    d_m = params.track_width_um * 1e-6
    E_pa = params.young_modulus_kpa * 1e3
    T = len(centres)

    def traction_s(s):  # s in m from the cell centre
        return traction_x(2.0 * s / L_m)

    disp = np.empty((T, len(rest_xy), 2))
    static = params.cell_speed_um_per_s == 0.0
    for i in range(T):
        if i > 0 and static:
            disp[i] = disp[0]
            continue
        rel = (rest_xy - centres[i]) * p * 1e-6  # m
        a = rel @ e
        b = rel @ nrm
        ua, ub = strip_displacement(a, b, traction_s, L_m, d_m, E_pa, rule=_rule(params), depth=depth_um * 1e-6)
        if gel_layer is not None:
            # the layer's correction is smooth on the scale H: taken at the surface for every
            # bead (beads a few um deep: an error O(depth/H) of the correction)
            ca, cb = gel_layer.strip(a, b, traction_s, L_m, d_m)
            ua, ub = ua - ca, ub - cb
        disp[i] = (ua[:, None] * e + ub[:, None] * nrm) * 1e6  # um
    return disp


def _bead_images(
    params: SceneParams,
    rest_xy: np.ndarray,
    disp: np.ndarray,
    shifts: np.ndarray,
    rest_shift: np.ndarray,
    photons: np.ndarray,
    sig_bead_px: Any,
    grouped: bool,
    illum: Any,
    defects: CameraDefects | None,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """The bead frames (T, Y, X) and the rest image (after trypsin), bleached and through the camera.

    ``grouped``: beads at several depths, each with its own PSF width.
    """
    p = params.pixel_size_um
    T = len(disp)
    times = np.arange(T) * params.frame_interval_s
    render_beads = render_spots_grouped if grouped else render_spots
    bead_bleach = np.exp(-times / params.bead_bleach_time_s)
    rest_time = times[-1] + params.rest_delay_s
    beads = np.empty((T, *params.shape_yx), np.uint16)
    for i in range(T):
        xy = rest_xy + disp[i] / p + shifts[i]
        ph = render_beads(params.shape_yx, xy, photons * bead_bleach[i], sig_bead_px)
        beads[i] = _camera(illum * (ph + params.bead_background_photons), params, rng, defects)
    ph = render_beads(
        params.shape_yx, rest_xy + rest_shift, photons * math.exp(-rest_time / params.bead_bleach_time_s), sig_bead_px
    )
    rest = _camera(illum * (ph + params.bead_background_photons), params, rng, defects)
    return beads, rest


def _actin_images(
    params: SceneParams,
    centres: np.ndarray,
    shifts: np.ndarray,
    times: np.ndarray,
    on: dict[str, bool],
    illum_actin: Any,
    defects: CameraDefects | None,
    rng: np.random.Generator,
    nrng: np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray, Any, Any]:
    """The actin frames (T, Y, X) and the blank, with the truth of the cell's shape and of a neighbour cell.

    Diffuse actin in the cell's mask plus speckles carried by the flow
    (:func:`_speckle_tracks`), bleached and through the camera; ``nrng`` draws
    the nuisances (outline, neighbour cell).
    """
    p = params.pixel_size_um
    e, nrm = _axis_frame(params.angle_deg)
    actin_bleach = np.exp(-times / params.actin_bleach_time_s)
    outline, shape_truth = _cell_shape(params, nrng)
    band = None if outline is None else 2.0 * float(np.abs(outline.outline_um[:, 1]).max())
    sp_xy, sp_amp = _speckle_tracks(params, centres, times, rng, band_width_um=band)
    distractor = place_distractor(params, nrng) if on["distractor"] else None
    sig_a = params.actin_psf_sigma_um / p
    actin = np.empty((len(times), *params.shape_yx), np.uint16)
    for i in range(len(times)):
        c_img = centres[i] + shifts[i]
        if outline is None:
            m = cell_mask(
                params.shape_yx,
                tuple(c_img),
                params.angle_deg,
                params.cell_length_um / p,
                params.track_width_um / p,
                params.cell_edge_um / p,
                params.cell_corner_radius_um / p,
            )
        else:
            m = outline_mask(params.shape_yx, c_img, params.angle_deg, outline, p, params.cell_edge_um)
        live = ~np.isnan(sp_xy[i, :, 0])
        xy = sp_xy[i, live] + shifts[i]
        # speckles that leave the cell (outward flow) fade out beyond its
        # half-maximum boundary; inside they keep their brightness so that
        # the texture's edge coincides with the diffuse mask's
        rel = (xy - c_img) * p
        mval = np.minimum(
            1.0,
            2.0
            * (
                _mask_at(rel @ e, rel @ nrm, params)
                if outline is None
                else outline_mask_at(rel @ e, rel @ nrm, outline, params.cell_edge_um)
            ),
        )
        sp = render_spots(params.shape_yx, xy, sp_amp[i, live] * mval, sig_a)
        signal = actin_bleach[i] * (params.actin_diffuse_photons * m + sp)
        if on["haze"] or distractor is not None:
            signal = signal + actin_bleach[i] * _actin_extras(params, m, distractor, i, shifts[i])
        actin[i] = _camera(illum_actin * (signal + params.actin_background_photons), params, rng, defects)
    blank = _camera(illum_actin * params.actin_background_photons * np.ones(params.shape_yx), params, rng, defects)
    return actin, blank, shape_truth, distractor


def _mask_at(a_um: np.ndarray, b_um: np.ndarray, params: SceneParams) -> np.ndarray:
    # cell_mask evaluated at arbitrary points (axis frame, um)
    rc = min(params.cell_corner_radius_um, 0.5 * params.track_width_um, 0.5 * params.cell_length_um)
    qa = np.abs(a_um) - (0.5 * params.cell_length_um - rc)
    qb = np.abs(b_um) - (0.5 * params.track_width_um - rc)
    sd = np.hypot(np.maximum(qa, 0.0), np.maximum(qb, 0.0)) + np.minimum(np.maximum(qa, qb), 0.0) - rc
    return 0.5 * (1.0 - np.tanh(sd / max(params.cell_edge_um, 1e-6)))


def _truth_profile(
    params: SceneParams, traction_x: Callable, gel_layer: "LayerCorrection | None" = None
) -> dict[str, np.ndarray]:
    x = np.linspace(-1.5, 1.5, 301)
    inside = np.abs(x) <= 1.0
    L_m = params.cell_length_um * 1e-6
    d_m = params.track_width_um * 1e-6
    E_pa = params.young_modulus_kpa * 1e3
    v = np.where(inside, flow_profile_um_per_s(x, params), np.nan)
    tr = np.where(inside, traction_x(np.clip(x, -1, 1)), 0.0)
    u_mean = contact_displacement_1d(x, traction_x, L_m, params.epsilon, E_pa, rule=_rule(params))
    ua, _ = strip_displacement(
        x * L_m / 2, np.zeros_like(x), lambda s: traction_x(2 * s / L_m), L_m, d_m, E_pa, rule=_rule(params)
    )
    if gel_layer is not None:
        # the layer's correction is smooth: plain Gauss over the cell
        g, gw = np.polynomial.legendre.leggauss(64)
        r = gel_layer.width_averaged((x[:, None] - g[None, :]) * L_m / 2, d_m)
        u_mean = u_mean - 0.5 * L_m * 3.0 / (2.0 * np.pi * E_pa) * (r @ (gw * traction_x(g)))
        ua = ua - gel_layer.strip(x * L_m / 2, np.zeros_like(x), lambda s: traction_x(2 * s / L_m), L_m, d_m)[0]
    return {"x": x, "v_um_per_s": v, "traction_pa": tr, "u_mean_um": u_mean * 1e6, "u_centre_um": ua * 1e6}


# ---------------------------------------------------------------------------
# Experiments: presets, plan, writer
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Preset:
    """A named synthetic experiment.

    ``base`` overrides :class:`SceneParams` defaults for every sequence; the
    ranges are drawn per sequence (seeded) unless a field is overridden.
    """

    description: str
    base: Mapping[str, Any]
    conditions: Mapping[str, float]  #: condition folder -> E (kPa)
    n_sequences: int = 2
    length_um: tuple[float, float] = (40.0, 60.0)
    #: track width of each sequence drawn from these (first = the experiment's value)
    track_widths_um: tuple[float, ...] = (13.0,)
    angle_deg: tuple[float, float] = (0.0, 180.0)
    xi_pa_s_per_m: tuple[float, float] = (5e9, 3e10)  #: log-uniform
    v1_um_per_s: tuple[float, float] = (-0.08, -0.03)
    cell_speed_um_per_s: tuple[float, float] = (0.0, 0.0)
    edge_margin_um: float = 5.0  #: smallest distance from the cell to the field edge
    #: Crawling scenes (profile "crawling" in base): tip-layer width
    #: sqrt(eta h / xi) (um), v+ - v- and (v+ + v-)/2 (um/s), drawn uniformly
    #: per sequence (a separate random stream: the other draws do not move);
    #: the direction of motion alternates between sequences.
    tip_layer_um: tuple[float, float] | None = None
    delta_v_um_per_s: tuple[float, float] = (0.15, 0.15)
    vm_um_per_s: tuple[float, float] = (0.15, 0.15)
    #: SceneParams fields cycled over the sequences (like the track widths)
    cycle: Mapping[str, tuple] = field(default_factory=dict)
    #: SceneParams fields drawn log-uniform per sequence (own seeded stream)
    log_uniform: Mapping[str, tuple[float, float]] = field(default_factory=dict)


_RIGIDITIES = {"5kPa": 5.0, "8kPa": 8.0, "28kPa": 28.0}

PRESETS: dict[str, Preset] = {
    "default": Preset(
        "Realistic: 512x512 px at 0.16 um, 15 frames at 5 s, 3 rigidities x 2 sequences.",
        base={},
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
    ),
    "sample": Preset(
        "Committed sample_data: small frames (160x256 px at 0.3 um), 10 frames, 3 rigidities x 1 sequence.",
        base=dict(
            pixel_size_um=0.3,
            shape_yx=(160, 256),
            n_frames=10,
            bead_density_per_um2=0.35,
            bead_psf_sigma_um=0.25,
            actin_psf_sigma_um=0.3,
        ),
        conditions=_RIGIDITIES,
        n_sequences=1,
        length_um=(40.0, 46.0),
        track_widths_um=(10.0,),
        angle_deg=(-12.0, 12.0),
        xi_pa_s_per_m=(1e10, 3e10),
    ),
    "tiny": Preset(
        "Fast end-to-end tests: 128x224 px at 0.3 um, 4 frames, 2 rigidities x 1 sequence.",
        base=dict(
            pixel_size_um=0.3,
            shape_yx=(128, 224),
            n_frames=4,
            bead_density_per_um2=0.5,
            bead_psf_sigma_um=0.25,
            actin_psf_sigma_um=0.3,
            speckle_lifetime_s=30.0,
        ),
        conditions={"5kPa": 5.0, "28kPa": 28.0},
        n_sequences=1,
        length_um=(40.0, 44.0),
        track_widths_um=(8.0, 10.0),
        angle_deg=(-8.0, 8.0),
        xi_pa_s_per_m=(1e10, 3e10),
        edge_margin_um=3.0,
    ),
    "high-snr": Preset(
        "As default with 10x the photons and little read noise.",
        base=dict(
            bead_photons=20000.0,
            bead_background_photons=30.0,
            read_noise_e=1.0,
            actin_diffuse_photons=1000.0,
            speckle_photons=12000.0,
        ),
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
    ),
    "large-drift": Preset(
        "As default with a 3 px drift step between frames and a ~40 px drift of the rest image.",
        base=dict(drift_step_px=3.0, rest_drift_px=40.0),
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
    ),
    "sparse-beads": Preset(
        "As default with 0.05 bead/um^2 (a few tens of beads under the cell).",
        base=dict(bead_density_per_um2=0.05),
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
    ),
    "crawling": Preset(
        "Crawling cells: traveling waves of the paper's crawling model (flow concentrated in tip layers "
        "2-5 um wide, ~the PIV window, over a nearly still interior; V 0.1-0.25 um/s in both directions); "
        "xi 1e10-2.5e10 Pa s/m, so that the coupling 3 xi V / (2 E) reaches ~1.5 at 5 kPa and ~0.2 at 28 kPa.",
        base=dict(profile="crawling"),
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
        xi_pa_s_per_m=(1e10, 2.5e10),
        tip_layer_um=(2.0, 5.0),
        delta_v_um_per_s=(0.1, 0.2),
        vm_um_per_s=(0.12, 0.2),
    ),
    "motile": Preset(
        "As default with the cell translating at 0.02-0.05 um/s (traveling-wave substrate field) and "
        "xi 1e10-3e10 Pa s/m, so that xi V / E (the size of the motile correction) reaches 0.1-0.3 at 5 kPa.",
        base={},
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
        cell_speed_um_per_s=(0.02, 0.05),
        xi_pa_s_per_m=(1e10, 3e10),
    ),
}

#: The nuisances of a lab's acquisitions (issue 11), one family each: the
#: knobs (SceneParams fields) a ``realistic-<name>`` preset sets, all of which
#: the ``realistic`` preset sets together. Values: docs/synthetic.md.
REALISTIC_NUISANCES: dict[str, dict[str, Any]] = {
    "camera": dict(hot_pixel_fraction=5e-4, fixed_pattern_adu=3.0),
    "illumination": dict(vignetting=0.3, illumination_offcentre=0.35, illumination_tilt=0.3, illumination_hotspot=0.4),
    "bleaching": dict(actin_bleach_time_s=150.0, bead_bleach_time_s=1500.0),
    "dim-actin": dict(
        actin_background_photons=250.0, actin_diffuse_photons=300.0, speckle_photons=500.0, actin_haze_photons=150.0
    ),
    "shape": dict(edge_wave_um=1.0, tail_taper=0.7, fan_width_um=3.0),
    "distractor": dict(distractor="cell"),
    "depth": dict(bead_depth_fraction=0.25, bead_surface_layer_um=0.3),
    "crowded": dict(bead_density_per_um2=2.0),
    "sparse": dict(bead_density_per_um2=0.08),
}
#: per-family preset options beyond the knobs: barely elongated cells (eps up
#: to ~0.8 with the 13 um track), neighbour cells and debris in turn
_REALISTIC_OPTIONS: dict[str, dict[str, Any]] = {
    "shape": dict(length_um=(32.0, 55.0)),
    "distractor": dict(cycle={"distractor": ("cell", "debris")}),
}


def _realistic_presets() -> dict[str, Preset]:
    out = {}
    for name, knobs in REALISTIC_NUISANCES.items():
        out[f"realistic-{name}"] = Preset(
            f"As default with one realistic nuisance, {name}: " + ", ".join(f"{k}={v}" for k, v in knobs.items()) + ".",
            base=dict(knobs),
            conditions=_RIGIDITIES,
            n_sequences=2,
            track_widths_um=(13.0, 10.0),
            **_REALISTIC_OPTIONS.get(name, {}),
        )
    every = {
        k: v
        for name, knobs in REALISTIC_NUISANCES.items()
        if name not in ("crowded", "sparse")
        for k, v in knobs.items()
    }
    out["realistic"] = Preset(
        "Every realistic nuisance at once: hot pixels and fixed pattern, uneven illumination per channel, fast "
        "bleaching, dim actin with haze, irregular cells (eps up to ~0.8), a neighbour cell or debris, beads at "
        "depth, bead density log-uniform 0.08-2 /um^2 (sparse to crowded).",
        base=every,
        conditions=_RIGIDITIES,
        n_sequences=2,
        track_widths_um=(13.0, 10.0),
        length_um=(32.0, 55.0),
        cycle={"distractor": ("cell", "debris")},
        log_uniform={"bead_density_per_um2": (0.08, 2.0)},
    )
    return out


PRESETS.update(_realistic_presets())

#: Field names a plan may override besides SceneParams fields.
_EXPERIMENT_KEYS = ("conditions", "n_sequences")


def _errors():
    from .errors import InputError  # local import: synth is importable standalone

    return InputError


def experiment_plan(seed: int = 0, preset: str = "default", **overrides: Any) -> dict[str, dict[str, SceneParams]]:
    """Scene parameters of every sequence of a synthetic experiment.

    Parameters
    ----------
    seed : int
        Seed of the per-sequence draws (length, angle, position, xi, v1, V).
    preset : str
        A key of :data:`PRESETS`.
    **overrides
        :class:`SceneParams` fields fixed for every sequence (they replace
        the preset's value and its per-sequence draw), ``conditions``
        (mapping folder -> E in kPa) and ``n_sequences``.

    Returns
    -------
    dict
        ``{condition: {sequence: SceneParams}}``.
    """
    InputError = _errors()
    if preset not in PRESETS:
        raise InputError(f"unknown synthetic preset '{preset}' (choose from {', '.join(PRESETS)})")
    spec = PRESETS[preset]
    known = {f.name for f in dataclasses.fields(SceneParams)}
    bad = set(overrides) - known - set(_EXPERIMENT_KEYS)
    if bad:
        raise InputError(f"unknown synthetic parameter(s) {', '.join(sorted(bad))}")
    conditions = dict(overrides.pop("conditions", spec.conditions))
    n_seq = int(overrides.pop("n_sequences", spec.n_sequences))
    if "shape_yx" in overrides:
        overrides["shape_yx"] = tuple(int(v) for v in overrides["shape_yx"])
    if overrides.get("centre_xy_px") is not None:
        overrides["centre_xy_px"] = tuple(float(v) for v in overrides["centre_xy_px"])
    base = {**spec.base, **overrides}
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919]))
    rng_crawl = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, 1]))
    nrng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, 11]))  # realistic draws
    plan: dict[str, dict[str, SceneParams]] = {}
    for cname, e_kpa in conditions.items():
        plan[cname] = {}
        for k in range(n_seq):
            # draw everything every time so that an override does not shift the
            # other draws of the same seed
            draw = {
                "cell_length_um": rng.uniform(*spec.length_um),
                "track_width_um": spec.track_widths_um[k % len(spec.track_widths_um)],
                "angle_deg": rng.uniform(*spec.angle_deg),
                "xi_pa_s_per_m": float(np.exp(rng.uniform(*np.log(spec.xi_pa_s_per_m)))),
                "v1_um_per_s": rng.uniform(*spec.v1_um_per_s),
                "cell_speed_um_per_s": rng.uniform(*spec.cell_speed_um_per_s),
                "young_modulus_kpa": float(e_kpa),
            }
            frac = rng.uniform(-1.0, 1.0, 2)
            values = {**draw, **base, **_nuisance_draws(spec, k, nrng, overrides, seed)}
            if "young_modulus_kpa" in overrides:
                values["young_modulus_kpa"] = overrides["young_modulus_kpa"]
            if values.get("profile") == "crawling":
                values = _crawling_draw(values, spec, overrides, rng_crawl, k)
            if "centre_xy_px" not in base:
                values["centre_xy_px"] = _random_centre(values, spec.edge_margin_um, frac)
            try:
                plan[cname][f"seq{k + 1:02d}"] = SceneParams(**values)
            except (TypeError, ValueError) as exc:
                raise InputError(f"synthetic scene parameters: {exc}") from None
    return plan


def _crawling_draw(values: dict, spec: Preset, overrides: Mapping[str, Any], rng: np.random.Generator, k: int) -> dict:
    # crawling parameters of one sequence, then its speed (the wave's own)
    layer = rng.uniform(*(spec.tip_layer_um or (3.0, 3.0)))
    dv, vm = rng.uniform(*spec.delta_v_um_per_s), rng.uniform(*spec.vm_um_per_s)
    sign = 1.0 if k % 2 == 0 else -1.0  # mirrored cell: front at -L/2
    draw = {
        "eta_h_pa_s_m": values["xi_pa_s_per_m"] * (layer * 1e-6) ** 2,
        "delta_v_um_per_s": sign * dv,
        "vm_um_per_s": sign * vm,
    }
    values = {**values, **{key: v for key, v in draw.items() if key not in overrides}}
    speed = crawling_wave(SceneParams(**{**values, "centre_xy_px": None})).speed * 1e6
    return {**values, "cell_speed_um_per_s": speed}


def _nuisance_draws(
    spec: Preset, k: int, rng: np.random.Generator, overrides: Mapping[str, Any], seed: int
) -> dict[str, Any]:
    # A preset's per-sequence nuisance values (drawn every time, so that an
    # override does not shift the others) and the microscope's camera seed.
    out: dict[str, Any] = {"camera_seed": int(seed)}
    for name, options in spec.cycle.items():
        out[name] = options[k % len(options)]
    for name, (lo, hi) in spec.log_uniform.items():
        out[name] = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
    return {k_: v for k_, v in out.items() if k_ not in overrides}


def _random_centre(values: Mapping[str, Any], margin_um: float, frac: np.ndarray) -> tuple[float, float]:
    # Centre anywhere that keeps the whole cell (and its motion) a margin
    # away from the field edges; the image centre when it does not fit.
    p = values.get("pixel_size_um", SceneParams.pixel_size_um)
    ny, nx = values.get("shape_yx", SceneParams.shape_yx)
    th = math.radians(values["angle_deg"])
    L, d = values["cell_length_um"], values["track_width_um"]
    travel = (
        abs(values.get("cell_speed_um_per_s", 0.0))
        * values.get("n_frames", SceneParams.n_frames)
        * values.get("frame_interval_s", SceneParams.frame_interval_s)
    )
    hx = (0.5 * L + travel) * abs(math.cos(th)) + 0.5 * d * abs(math.sin(th)) + margin_um
    hy = (0.5 * L + travel) * abs(math.sin(th)) + 0.5 * d * abs(math.cos(th)) + margin_um
    cx, cy = (nx - 1) / 2.0, (ny - 1) / 2.0
    room_x = max(0.0, 0.5 * nx * p - hx) / p
    room_y = max(0.0, 0.5 * ny * p - hy) / p
    return (cx + frac[0] * room_x, cy + frac[1] * room_y)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return json.dumps(str(v))


def _write_csv(path: pathlib.Path, columns: Mapping[str, np.ndarray], formats: Mapping[str, str] | None = None) -> None:
    import pandas as pd

    from .io import atomic_path

    df = pd.DataFrame({k: np.asarray(v) for k, v in columns.items()})
    for k, f in (formats or {}).items():
        df[k] = df[k].map(lambda v, f=f: f % v)
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g")


def _imwrite(path: pathlib.Path, image: np.ndarray, **kwargs: Any) -> None:
    """``tifffile.imwrite``, atomically (OME-XML where the name says .ome.tif, as tifffile decides by name)."""
    import tifffile

    from .io import atomic_path

    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, image, ome=path.name.endswith((".ome.tif", ".ome.tiff")) or None, **kwargs)


def _write_text(path: pathlib.Path, text: str) -> None:
    from .io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(text)


def sequence_truth(seq: SyntheticSequence) -> dict[str, Any]:
    """JSON-able ground truth of one sequence (parameters, drift, summary)."""
    p = seq.params
    rel = (seq.bead_rest_xy - seq.centre_xy_px[0]) * p.pixel_size_um
    e, nrm = _axis_frame(p.angle_deg)
    under = (np.abs(rel @ e) <= 0.5 * p.cell_length_um) & (np.abs(rel @ nrm) <= 0.5 * p.track_width_um)
    dmag = np.linalg.norm(seq.bead_disp_um[0], axis=1)
    truth = {
        "xi_pa_s_per_m": p.xi_pa_s_per_m,
        "v1_um_per_s": p.v1_um_per_s,
        "v1_fit_um_per_s": p.v1_fit_um_per_s,
        "profile": p.profile,
        "alpha": p.alpha,
        "cell_length_um": p.cell_length_um,
        "track_width_um": p.track_width_um,
        "epsilon": p.epsilon,
        "young_modulus_kpa": p.young_modulus_kpa,
        "angle_deg": p.angle_deg,
        # +axis (x grows, V > 0 moves along it); a pipeline that fixes its own
        # axis sign sees V sign-flipped when its axis is -axis_xy (v1 = slope
        # of v against x is sign-invariant)
        "axis_xy": [math.cos(math.radians(p.angle_deg)), math.sin(math.radians(p.angle_deg))],
        "centre_xy_px": list(map(float, seq.centre_xy_px[0])),
        "centre_xy_px_per_frame": seq.centre_xy_px.tolist(),
        "cell_length_um_per_frame": seq.cell_length_um.tolist(),
        "cell_speed_um_per_s": p.cell_speed_um_per_s,
        "times_s": seq.times_s.tolist(),
        "drift_shift_xy_px": seq.shift_xy.tolist(),
        "rest_shift_xy_px": list(map(float, seq.rest_shift_xy)),
        "n_beads": int(len(seq.bead_rest_xy)),
        "n_beads_under_cell": int(under.sum()),
        "bead_displacement_under_cell_um": {
            "median": float(np.median(dmag[under])) if under.any() else 0.0,
            "p95": float(np.percentile(dmag[under], 95)) if under.any() else 0.0,
            "max": float(dmag.max()) if len(dmag) else 0.0,
        },
        "max_profile_displacement_um": float(np.nanmax(np.abs(seq.profile["u_mean_um"]))),
        **({"crawling": crawling_truth(p)} if p.profile == "crawling" else {}),
        # the nuisance knobs are in "nuisances" (present when one is on)
        "params": _jsonable({k: v for k, v in _scene_fields(p).items() if k not in NUISANCE_FIELDS}),
        "conventions": (
            "positions (x, y) px, pixel centres at integers, drift-free reference frame = bead frame 0; "
            "shift_xy: frame(p + shift) = reference(p); displacements (dx, dy) um in image axes; "
            "axis = (cos angle, sin angle) in (x, y); x_norm = 2 (s - c) / L"
        ),
    }
    if p.gel_thickness_um is not None:
        truth["gel_thickness_um"] = p.gel_thickness_um
    if seq.nuisances:
        truth["nuisances"] = seq.nuisances
    return truth


#: SceneParams fields that only a "crawling" scene uses.
_CRAWLING_FIELDS = ("eta_h_pa_s_m", "delta_v_um_per_s", "vm_um_per_s", "contractile_tension_n_per_m")


def _scene_fields(p: SceneParams) -> dict[str, Any]:
    # a semi-infinite gel (None) and the crawling model's fields of other
    # profiles are left out: truths of half-space, non-crawling scenes are unchanged
    d = dataclasses.asdict(p)
    if d["gel_thickness_um"] is None:
        del d["gel_thickness_um"]
    if p.profile != "crawling":
        for name in _CRAWLING_FIELDS:
            d.pop(name)
    return d


def crawling_truth(p: SceneParams) -> dict[str, Any]:
    """Every parameter of a crawling scene's model, dimensional and the paper's non-dimensional ones."""
    cw = crawling_wave(p)
    d = cw.dimensionless
    V = cw.speed
    return {
        "xi_pa_s_per_m": p.xi_pa_s_per_m,
        "eta_h_pa_s_m": p.eta_h_pa_s_m,
        "tip_layer_um": math.sqrt(p.eta_h_pa_s_m / p.xi_pa_s_per_m) * 1e6,
        "delta_v_um_per_s": p.delta_v_um_per_s,
        "vm_um_per_s": p.vm_um_per_s,
        "contractile_tension_n_per_m": p.contractile_tension_n_per_m,
        "speed_um_per_s": V * 1e6,
        "velocity_unit_um_per_s": cw.velocity_unit * 1e6,
        "epsilon": d.epsilon,
        "alpha": d.alpha,
        "gamma": d.gamma,
        "delta_v": d.delta_v,
        "vm": d.vm,
        "speed": cw.wave.V,
        "theta": cw.wave.theta,
        # 3 xi V / (2 E) (the issue's coupling number) and w = 3 xi V / (2 pi E) = gamma V / alpha^2
        "coupling_number": 3 * p.xi_pa_s_per_m * V / (2 * p.young_modulus_kpa * 1e3),
        "w": 3 * p.xi_pa_s_per_m * V / (2 * math.pi * p.young_modulus_kpa * 1e3),
        "tip_flow_um_per_s": [float(v) for v in flow_profile_um_per_s(np.array([-1.0, 1.0]), p)],
    }


def _jsonable(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _jsonable(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_jsonable(v) for v in d]
    if isinstance(d, np.generic):
        return d.item()
    return d


def _write_sequence_truth(seq: SyntheticSequence, folder: pathlib.Path) -> None:
    p = seq.params
    T, N = seq.bead_disp_um.shape[:2]
    e, nrm = _axis_frame(p.angle_deg)
    # only the beads whose rest position is in the field (the margin beads
    # exist to fill drifted frames); they keep their index in the full list
    ny, nx = p.shape_yx
    r = seq.bead_rest_xy
    idx = np.flatnonzero((r[:, 0] > -0.5) & (r[:, 0] < nx - 0.5) & (r[:, 1] > -0.5) & (r[:, 1] < ny - 0.5))
    n = len(idx)
    frame = np.repeat(np.arange(T), n)
    rest = np.tile(r[idx], (T, 1))
    disp = seq.bead_disp_um[:, idx].reshape(-1, 2)
    img = rest + disp / p.pixel_size_um + np.repeat(seq.shift_xy, n, axis=0)
    rel = (rest - np.repeat(seq.centre_xy_px, n, axis=0)) * p.pixel_size_um
    under = (np.abs(rel @ e) <= 0.5 * p.cell_length_um) & (np.abs(rel @ nrm) <= 0.5 * p.track_width_um)
    pos, um = "%.3f", "%.5f"  # 1e-3 px, 1e-5 um: far below any localisation error
    cols = {
        "bead": np.tile(idx, T),
        "frame": frame,
        "x_rest_px": rest[:, 0],
        "y_rest_px": rest[:, 1],
        "dx_um": disp[:, 0],
        "dy_um": disp[:, 1],
        "u_axial_um": disp @ e,
        "u_transverse_um": disp @ nrm,
        "x_img_px": img[:, 0],
        "y_img_px": img[:, 1],
        "under_cell": under.astype(int),
    }
    fmts = {
        "x_rest_px": pos,
        "y_rest_px": pos,
        "x_img_px": pos,
        "y_img_px": pos,
        "dx_um": um,
        "dy_um": um,
        "u_axial_um": um,
        "u_transverse_um": um,
    }
    if seq.bead_depth_um is not None:
        cols |= {"z_um": np.tile(seq.bead_depth_um[idx], T), "psf_sigma_um": np.tile(seq.bead_sigma_um[idx], T)}
        fmts |= {"z_um": "%.4f", "psf_sigma_um": "%.4f"}
    _write_csv(folder / "beads.csv", cols, fmts)
    if seq.camera is not None:
        _write_camera_truth(seq.camera, folder)
    pr = seq.profile
    _write_csv(
        folder / "profiles.csv",
        {
            "x_norm": pr["x"],
            "s_um": pr["x"] * p.cell_length_um / 2,
            "v_um_per_s": pr["v_um_per_s"],
            "traction_pa": pr["traction_pa"],
            "u_mean_um": pr["u_mean_um"],
            "u_centre_um": pr["u_centre_um"],
        },
    )
    _write_csv(
        folder / "drift.csv",
        {
            "image": ["frame"] * T + ["rest"],
            "frame": np.r_[np.arange(T), -1],
            "t_s": np.r_[seq.times_s, seq.times_s[-1] + p.rest_delay_s],
            "dx_px": np.r_[seq.shift_xy[:, 0], seq.rest_shift_xy[0]],
            "dy_px": np.r_[seq.shift_xy[:, 1], seq.rest_shift_xy[1]],
        },
    )


def _write_camera_truth(cam: CameraDefects, folder: pathlib.Path) -> None:
    _write_csv(
        folder / "hot_pixels.csv",
        {"x_px": cam.hot_xy[:, 0], "y_px": cam.hot_xy[:, 1], "excess_adu": cam.hot_excess_adu},
        {"excess_adu": "%.1f"},
    )
    _imwrite(folder / "fixed_pattern_adu.tif", cam.fixed_pattern_adu, compression="zlib", photometric="minisblack")


def truth_dir(out_dir: str | pathlib.Path) -> pathlib.Path:
    """Where :func:`write_experiment` puts the ground truth of ``out_dir``."""
    out_dir = pathlib.Path(out_dir)
    return out_dir.parent / (out_dir.name + ".truth")


def write_experiment(
    out_dir: str | pathlib.Path,
    *,
    seed: int = 0,
    preset: str = "default",
    force: bool = False,
    layout: str = "separate",
    interleaved: bool = False,
    **overrides: Any,
) -> pathlib.Path:
    """Write a synthetic experiment in the input contract and its truth beside it.

    Layout::

        OUT/experiment.toml
        OUT/<condition>/<sequence>/{actin,beads}.tif (T, Y, X), beads_rest.tif,
            actin_blank.tif, [sequence.toml]
        OUT.truth/truth.json
        OUT.truth/<condition>/<sequence>/{beads,profiles,drift}.csv

    Parameters
    ----------
    out_dir : path
        Experiment folder (created). An existing non-empty folder (or truth
        folder) that pipeline did not make is refused, unless ``force``.
    seed : int
        Seed of everything (plan draws and images): same seed, same files.
    preset : str
        A key of :data:`PRESETS`.
    force : bool
        Write into a non-empty folder that pipeline did not make.
    layout : str
        One of :data:`LAYOUTS` (see :func:`write_images`); in the
        multi-channel layouts the pixel size and the frame interval are in
        the files' metadata only, not in the TOML.
    interleaved : bool
        Multi-channel layouts: the channels alternate along T.
    **overrides
        See :func:`experiment_plan`.

    Returns
    -------
    pathlib.Path
        ``out_dir``.

    Raises
    ------
    InputError
        ``out_dir`` or its truth folder is not empty and not pipeline's.
    """
    from .io import check_output_dir, prepare_output_dir

    _check_layout(layout, interleaved)

    out_dir = pathlib.Path(out_dir)
    plan = experiment_plan(seed, preset, **overrides)
    exp_keys = _experiment_keys(plan, preset, overrides)
    if not force:  # both checked before either is written
        check_output_dir(out_dir)
        check_output_dir(truth_dir(out_dir))
    out_dir, tdir = (prepare_output_dir(f, force=True) for f in (out_dir, truth_dir(out_dir)))
    lines = [f"# Synthetic experiment (pipeline.synth, preset '{preset}', seed {seed})."]
    in_files = _keys_in_files(layout)
    lines += [f"{k} = {_toml_value(v)}" for k, v in exp_keys.items() if k not in in_files]
    lines += channels_toml(layout, interleaved)
    truth: dict[str, Any] = {
        "generator": "pipeline.synth",
        "preset": preset,
        "seed": int(seed),
        "overrides": _jsonable(overrides),
        "experiment": exp_keys,
        "conditions": {},
    }
    for ci, (cname, seqs) in enumerate(plan.items()):
        e_kpa = next(iter(seqs.values())).young_modulus_kpa
        lines += ["", f"[conditions.{_toml_key(cname)}]", f"young_modulus_kpa = {_toml_value(float(e_kpa))}"]
        truth["conditions"][cname] = {"young_modulus_kpa": e_kpa, "sequences": {}}
        for si, (sname, params) in enumerate(seqs.items()):
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), ci, si]))
            seq = make_sequence(params, rng)
            _write_sequence_inputs(seq, out_dir / cname / sname, exp_keys, layout, interleaved)
            _write_sequence_truth(seq, tdir / cname / sname)
            t = sequence_truth(seq)
            t["files"] = {k: f"{cname}/{sname}/{k}.csv" for k in ("beads", "profiles", "drift")}
            truth["conditions"][cname]["sequences"][sname] = t
            log.info(
                "synthetic %s/%s: xi=%.3g Pa s/m, max |u| under cell %.3f um",
                cname,
                sname,
                params.xi_pa_s_per_m,
                t["bead_displacement_under_cell_um"]["max"],
            )
    _write_text(out_dir / "experiment.toml", "\n".join(lines) + "\n")
    _write_text(tdir / "truth.json", json.dumps(truth, indent=1) + "\n")
    return out_dir


def _experiment_keys(plan: dict[str, dict[str, SceneParams]], preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The experiment-wide acquisition keys of ``experiment.toml``: those of the plan's first sequence."""
    first = next(iter(next(iter(plan.values())).values()))
    keys = {
        "pixel_size_um": first.pixel_size_um,
        "frame_interval_s": first.frame_interval_s,
        "track_width_um": PRESETS[preset].track_widths_um[0]
        if "track_width_um" not in overrides
        else first.track_width_um,
    }
    if first.gel_thickness_um is not None:
        keys["gel_thickness_um"] = first.gel_thickness_um
    keys.update(_bead_layer_key(first))
    return keys


def _bead_layer_key(params: SceneParams) -> dict[str, float]:
    """``bead_layer_um`` for the metadata: the surface layer the beads are spread through, as the gel's
    protocol states it (the beads below it are the nuisance no protocol states); {} for surface beads."""
    return {"bead_layer_um": params.bead_surface_layer_um} if params.bead_surface_layer_um > 0 else {}


def _keys_in_files(layout: str) -> tuple[str, ...]:
    """Acquisition keys that the multi-channel layouts carry in the files' metadata only, not in the TOML."""
    return () if layout == "separate" else ("pixel_size_um", "frame_interval_s")


def _write_sequence_inputs(
    seq: SyntheticSequence, folder: pathlib.Path, exp_keys: dict[str, Any], layout: str, interleaved: bool
) -> None:
    """The images of one sequence (:func:`write_images`) and, where its acquisition differs from the
    experiment's, sequence.toml."""
    params = seq.params
    folder.mkdir(parents=True, exist_ok=True)
    write_images(folder, seq, layout, interleaved)
    in_files = _keys_in_files(layout)
    own = {
        "pixel_size_um": params.pixel_size_um,
        "frame_interval_s": params.frame_interval_s,
        "track_width_um": params.track_width_um,
    }
    if params.gel_thickness_um is not None:
        own["gel_thickness_um"] = params.gel_thickness_um
    own.update(_bead_layer_key(params))
    diff = {
        k: v for k, v in own.items() if k not in in_files and (k not in exp_keys or not math.isclose(v, exp_keys[k]))
    }
    seq_toml = folder / "sequence.toml"
    if diff:
        _write_text(seq_toml, "".join(f"{k} = {_toml_value(v)}\n" for k, v in diff.items()))
    elif seq_toml.exists():
        seq_toml.unlink()


def _toml_key(name: str) -> str:
    # bare keys are A-Za-z0-9_-; anything else is quoted
    import re

    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


# ---------------------------------------------------------------------------
# Image files: the layouts of the input contract
# ---------------------------------------------------------------------------

#: Layouts :func:`write_experiment` writes (``pipeline synth --format``).
LAYOUTS = ("separate", "ome-tiff", "imagej")
#: Channel names written in OME-TIFF stacks (the paper's filter sets: actin-GFP in FITC, beads in DAPI).
CHANNEL_NAMES = ("FITC", "DAPI")
#: Delay of the bead plane after the actin plane of one frame in an interleaved loop (s).
INTERLEAVE_DELAY_S = 0.5


#: The image files of each layout.
_LAYOUT_FILES = {
    "separate": ("actin.tif", "beads.tif", "beads_rest.tif", "actin_blank.tif"),
    "ome-tiff": ("stack.ome.tif", "rest.ome.tif", "blank.ome.tif"),
    "imagej": ("stack.tif", "rest.tif", "blank.tif"),
}


def _check_layout(layout: str, interleaved: bool) -> None:
    if layout not in LAYOUTS:
        raise _errors()(f"unknown layout '{layout}' (choose from {', '.join(LAYOUTS)})")
    if interleaved and layout == "separate":
        raise _errors()("interleaved channels need a multi-channel layout (ome-tiff or imagej)")


def channels_toml(layout: str, interleaved: bool) -> list[str]:
    """The ``[channels]`` table of experiment.toml for a multi-channel layout (none for separate TIFFs)."""
    if layout == "separate":
        return []
    if interleaved:
        return ["", "[channels]", "actin = 0", "beads = 1", "interleaved = 2"]
    if layout == "ome-tiff":
        return ["", "[channels]", f'actin = "{CHANNEL_NAMES[0]}"', f'beads = "{CHANNEL_NAMES[1]}"']
    return ["", "[channels]", "actin = 0", "beads = 1"]


def write_images(
    folder: pathlib.Path, seq: SyntheticSequence, layout: str = "separate", interleaved: bool = False
) -> None:
    """Write the images of one sequence in one layout of the input contract.

    ``separate``: actin.tif, beads.tif (T, Y, X), beads_rest.tif, actin_blank.tif.
    ``ome-tiff``: stack.ome.tif (T, C, Y, X) with channel names, pixel size and
    time increment in its OME-XML; rest.ome.tif and blank.ome.tif (Y, X).
    ``imagej``: stack.tif as an ImageJ hyperstack (calibrated pixel size and
    frame interval), rest.tif and blank.tif. ``interleaved``: the stack has
    no C axis, its 2 T planes per frame are actin then beads (OME: with the
    time stamp of each plane; ImageJ: half the frame interval).
    """
    _check_layout(layout, interleaved)
    for stale in _LAYOUT_FILES.keys() - {layout}:  # a folder rewritten in another layout holds one layout only
        for name in _LAYOUT_FILES[stale]:
            (folder / name).unlink(missing_ok=True)
    p = seq.params
    # minisblack: a (3, Y, X) stack is 3 frames, not an RGB image
    opts = dict(compression="zlib", compressionargs={"level": 6}, photometric="minisblack")
    if layout == "separate":
        for name, image in (
            ("actin.tif", seq.actin),
            ("beads.tif", seq.beads),
            ("beads_rest.tif", seq.rest),
            ("actin_blank.tif", seq.blank),
        ):
            _imwrite(folder / name, image, **opts)
        return
    stack = np.stack([seq.actin, seq.beads], axis=1)  # (T, C, Y, X)
    if interleaved:
        stack = stack.reshape(-1, *stack.shape[2:])  # actin, beads, actin, beads, ...
    if layout == "ome-tiff":
        px = {
            "PhysicalSizeX": p.pixel_size_um,
            "PhysicalSizeXUnit": "µm",
            "PhysicalSizeY": p.pixel_size_um,
            "PhysicalSizeYUnit": "µm",
        }
        if interleaved:
            stamps = (seq.times_s[:, None] + np.array([0.0, INTERLEAVE_DELAY_S])).ravel()
            meta = {"axes": "TYX", **px, "Plane": {"DeltaT": stamps.tolist(), "DeltaTUnit": ["s"] * len(stamps)}}
        else:
            meta = {
                "axes": "TCYX",
                **px,
                "TimeIncrement": p.frame_interval_s,
                "TimeIncrementUnit": "s",
                "Channel": {"Name": list(CHANNEL_NAMES)},
            }
        _imwrite(folder / "stack.ome.tif", stack, metadata=meta, **opts)
        for name, image in (("rest.ome.tif", seq.rest), ("blank.ome.tif", seq.blank)):
            _imwrite(folder / name, image, metadata={"axes": "YX", **px}, **opts)
        return
    ij = dict(imagej=True, resolution=(1 / p.pixel_size_um, 1 / p.pixel_size_um), compression="zlib")
    interval = p.frame_interval_s / 2 if interleaved else p.frame_interval_s
    _imwrite(
        folder / "stack.tif",
        stack,
        metadata={"axes": "TYX" if interleaved else "TCYX", "unit": "um", "finterval": interval},
        **ij,
    )
    for name, image in (("rest.tif", seq.rest), ("blank.tif", seq.blank)):
        _imwrite(folder / name, image, metadata={"axes": "YX", "unit": "um"}, **ij)
