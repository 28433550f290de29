"""The paper's small-gamma slope V1/Vm and its alpha asymptotes."""

from __future__ import annotations

import math
import warnings

from scipy import integrate


def small_gamma_slope(epsilon: float, alpha: float, delta_v: float = 1.0) -> float:
    """V1 / Vm of V = Vm + gamma V1 + O(gamma^2) (the paper's integral formula).

    V1/Vm = -dV csch^2(1/alpha) / (4 alpha^4) int_0^2 arcsch(x/eps)
            (alpha sinh(x/alpha) + (x - 2) cosh(x/alpha)) dx,
    evaluated with the hyperbolic factors combined as exponentials so that
    small alpha does not overflow. Checked against the solver's dV/dgamma in
    the tests.
    """
    if not (epsilon > 0 and alpha > 0):
        raise ValueError(f"epsilon and alpha must be positive, got {epsilon!r}, {alpha!r}")
    a = alpha
    # csch^2(1/a) sinh(x/a) = 4 e^{(x-2)/a} (1 - e^{-2x/a}) / (2 (1 - e^{-2/a})^2), same for cosh
    c = 4.0 / (1 - math.exp(-2 / a)) ** 2

    def g(x: float) -> float:
        e = math.exp((x - 2) / a)
        sh = e * (1 - math.exp(-2 * x / a)) / 2
        ch = e * (1 + math.exp(-2 * x / a)) / 2
        return math.asinh(epsilon / x) * (a * sh + (x - 2) * ch) if x > 0 else 0.0

    # the integrand is concentrated within a few alpha of x = 2 when alpha is
    # small; quad warns about round-off there (cancellation between the two
    # hyperbolic terms), the tests check the result against the asymptotes
    pts = sorted({max(2 - k * a, 1e-12) for k in (1, 3, 10, 30)} | {min(epsilon, 1.0)})
    pts = [q for q in pts if 0 < q < 2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        val = integrate.quad(g, 0, 2, points=pts, limit=400, epsabs=0, epsrel=1e-12)[0]
    return -delta_v * c * val / (4 * a**4)


def small_gamma_slope_asymptotes(epsilon: float, alpha: float, delta_v: float = 1.0) -> tuple[float, float]:
    """The paper's alpha -> 0 and alpha -> infinity asymptotes of V1/Vm.

    Returns ``(dV eps / (4 alpha sqrt(eps^2 + 4)),
    dV eps (2 log((sqrt(eps^2+4)+2)/eps) + eps - sqrt(eps^2+4)) / (4 alpha^2))``.
    """
    e = epsilon
    r = math.sqrt(e * e + 4)
    small = delta_v * e / (4 * alpha * r)
    large = delta_v * e * (2 * math.log((r + 2) / e) + e - r) / (4 * alpha**2)
    return small, large
