"""Crawling model of the paper (sections 3-5, appendix A): traveling waves of an active gel on a track.

Public API (also re-exported as ``pipeline.model.crawling``):

* parameters: :class:`CrawlingParameters`, :class:`DimensionalParameters`, kernels ``phi*``;
* elastic kernel (Petrov-Galerkin, :mod:`.solver`): :func:`crawling_speed` (fast, V only),
  :func:`solve_traveling_wave`, :func:`solve_gamma_infinity`, :func:`velocity_curve`;
* exponential kernel (:mod:`.exponential`): :func:`solve_exponential_kernel`,
  :func:`exponential_velocity_curve`;
* Vm = 0 branches (:mod:`.branches`): :func:`find_motile_branches`, :func:`continue_branches`;
* small-gamma slope: :func:`small_gamma_slope`, :func:`small_gamma_slope_asymptotes`.

The solver is pure: invalid parameters raise ``ValueError``, a failed root
search raises :class:`NoTravelingWave` (an ``ArithmeticError``).
"""

from .asymptotics import small_gamma_slope, small_gamma_slope_asymptotes
from .errors import NoTravelingWave
from .parameters import (
    CrawlingParameters,
    DimensionalParameters,
    phi,
    phi_plane_strain,
    phi_plane_stress,
    static_traction,
    trailing_edge_exponent,
)
from .profiles import TravelingWave, VelocityCurve
from .solver import (
    DEFAULT_TOL,
    MAX_MODES,
    SpeedSolution,
    crawling_speed,
    solve_gamma_infinity,
    solve_traveling_wave,
    velocity_curve,
)
from .exponential import exponential_kernel_amplitude, exponential_velocity_curve, solve_exponential_kernel
from .branches import BranchSearch, find_motile_branches

__all__ = [
    "CrawlingParameters",
    "DimensionalParameters",
    "TravelingWave",
    "VelocityCurve",
    "SpeedSolution",
    "NoTravelingWave",
    "DEFAULT_TOL",
    "MAX_MODES",
    "phi",
    "phi_plane_strain",
    "phi_plane_stress",
    "trailing_edge_exponent",
    "crawling_speed",
    "solve_traveling_wave",
    "solve_gamma_infinity",
    "velocity_curve",
    "small_gamma_slope",
    "small_gamma_slope_asymptotes",
    "static_traction",
    "solve_exponential_kernel",
    "exponential_velocity_curve",
    "exponential_kernel_amplitude",
    "BranchSearch",
    "find_motile_branches",
]
