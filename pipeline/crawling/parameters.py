"""Parameters of the crawling model (non-dimensional and dimensional) and the kernels."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CrawlingParameters",
    "DimensionalParameters",
    "phi",
    "phi_plane_strain",
    "phi_plane_stress",
    "trailing_edge_exponent",
    "static_traction",
]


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
                raise ValueError(f"crawling parameter {name} must be a finite positive number, got {val!r}")
        if not (self.gamma >= 0) or np.isnan(self.gamma):
            raise ValueError(f"crawling parameter gamma must be >= 0 (or inf), got {self.gamma!r}")
        for name in ("delta_v", "vm"):
            val = getattr(self, name)
            if not np.isfinite(val):
                raise ValueError(f"crawling parameter {name} must be finite, got {val!r}")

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
                raise ValueError(f"dimensional parameter {f.name} must be finite, got {val!r}")
            if not f.name.startswith("v_") and val <= 0:
                raise ValueError(f"dimensional parameter {f.name} must be positive, got {val!r}")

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


def _r1(s: np.ndarray, eps: float) -> np.ndarray:
    """Regular part R1(s) of d/dx Phi((x - x')/eps) + 1/(x - x'), s = x - x'."""
    q2 = (s / eps) ** 2
    return (s / eps**2) / (1.0 + q2 + np.sqrt(1.0 + q2))


def trailing_edge_exponent(gamma: float, velocity: float, alpha: float) -> float:
    """theta with tan(pi theta) = pi gamma V / alpha^2 (f ~ (1+x)^-theta at x = -1).

    ``gamma = inf`` gives sign(V)/2. theta lies in (-1/2, 1/2); for V < 0 the
    singular edge is the front x = 1.
    """
    if math.isinf(gamma):
        return 0.5 * math.copysign(1.0, velocity) if velocity != 0 else 0.0
    return math.atan2(math.pi * gamma * velocity, alpha**2) / math.pi


def static_traction(x: np.ndarray, alpha: float, delta_v: float) -> np.ndarray:
    """f0(x) = -dV sinh(x/alpha) / (2 alpha^2 sinh(1/alpha)) (the wave with V = 0)."""
    x = np.asarray(x, dtype=float)
    # exp form avoids overflow of sinh for small alpha
    e = np.exp((np.abs(x) - 1) / alpha)
    ratio = np.sign(x) * e * (1 - np.exp(-2 * np.abs(x) / alpha)) / (1 - math.exp(-2 / alpha))
    return -delta_v * ratio / (2 * alpha**2)
