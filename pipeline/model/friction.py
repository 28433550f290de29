"""Fit of the friction coefficient xi from bead displacements and actin flow.

Two scene models (docs/contact_model.md):

``"static"``
    The cell does not move and the substrate velocity is negligible, the
    flow is linear, ``v = v1 x``: ``u(x) = xi * 3 L v1 N1(x) / (4 pi E_s)``
    with ``N1 = x M0 + M1`` (:func:`pipeline.model.contact.first_moment`).
    Linear in xi: closed-form least squares.  The paper's printed form
    ``x M0`` is fitted beside it (``xi_m0``), biased low.
``"motile"``
    The cell crawls at speed ``V``: the paper's crawling model fitted jointly
    to the PIV flow and the beads (:func:`pipeline.model.motile.fit_crawling`),
    or, where it cannot be fitted, the traveling-wave displacement driven by
    the measured flow profile (:func:`pipeline.model.motile.fit_measured_flow`);
    profile-likelihood interval, one-sided when the data bound xi on one
    side only (``identifiability``).

:func:`choose_model` states which model a sequence needs; :func:`fit_friction`
fits it and bootstraps the uncertainty.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..config import FitSettings
from . import contact, motile

__all__ = [
    "FitError",
    "FrictionFit",
    "ModelChoice",
    "SubstrateChoice",
    "choose_model",
    "choose_substrate",
    "fit_friction",
    "substrate_speed_ratio",
]


class FitError(RuntimeError):
    """The data do not determine xi: too few displacements, no flow, a non-positive or unbounded xi.

    Argument mistakes (arrays of different lengths, a non-positive length or
    modulus, non-finite offsets) are :class:`ValueError`. The orchestration
    reports a :class:`FitError` as the failure of the sequence.
    """


log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ModelChoice:
    """Which scene model a sequence needs, and why.

    Attributes
    ----------
    model : str
        ``"static"`` or ``"motile"``.
    speed_ratio : float
        ``|V| / v_scale``: cell speed over the flow speed scale.
    substrate_ratio : float
        rms substrate velocity under the cell over ``v_scale`` (predicted by
        the static fit, or measured when given, whichever is larger).
    threshold : float
        The threshold both ratios were compared with.
    reason : str
        One sentence for the report.
    """

    model: str
    speed_ratio: float
    substrate_ratio: float
    threshold: float
    reason: str


@dataclass(frozen=True)
class SubstrateChoice:
    """Which substrate model (kernel) a sequence needs, and why.

    Attributes
    ----------
    model : str
        ``"half-space"`` (the paper's semi-infinite gel) or ``"layer"`` (a gel
        of finite thickness bonded to glass, :mod:`pipeline.model.layer`).
    thickness_m : float
        Gel thickness ``H`` (m); NaN when not given.
    thickness_effect : float
        ``xi_layer / xi_half-space`` of the static exact-form fit on the same
        beads (NaN without a thickness).
    threshold : float
        ``|thickness_effect - 1|`` above which "auto" uses the layer.
    reason : str
        One sentence for the report.
    """

    model: str = "half-space"
    thickness_m: float = float("nan")
    thickness_effect: float = float("nan")
    threshold: float = 0.01
    reason: str = "no gel_thickness_um given: semi-infinite gel"


@dataclass(frozen=True)
class FrictionFit:
    """Result of the fit of xi on one sequence (SI units).

    Attributes
    ----------
    xi : float
        Friction coefficient (Pa*s/m) of the chosen model: the exact static
        form (``x M0 + M1``) or the motile traveling-wave model.
    xi_m0 : float
        xi fitted with the paper's printed static form ``x M0`` (biased low:
        ~0.65 xi at ``eps = 0.2``); reported for comparison with the paper.
    xi_static : float
        xi of the exact static form (equal to ``xi`` when ``model`` is
        ``"static"``).
    xi_low, xi_high : float
        Bootstrap percentile interval of ``xi`` (see ``interval``).
    interval : str
        What the interval is (level, resampled units, resamples).
    r2 : float
        ``1 - SS_res / SS_tot`` (``SS_tot`` about the mean displacement).
    rms_residual : float
        rms of the residual displacement (m).
    n_points : int
        Displacements fitted.
    model : str
        ``"static"`` or ``"motile"``.
    choice : ModelChoice
        The criterion's numbers (or "forced by settings").
    eps : float
        ``2 delta / L``.
    coupling : float
        ``w = 3 xi V / (2 pi E_s)`` at the fitted xi (0 for a static cell).
    """

    xi: float
    xi_m0: float
    xi_static: float
    xi_low: float
    xi_high: float
    interval: str
    r2: float
    rms_residual: float
    n_points: int
    model: str
    choice: ModelChoice
    eps: float
    coupling: float
    length_m: float
    track_width_m: float
    young_modulus_pa: float
    v1: float
    cell_speed: float
    #: Coefficients (m/s) of the flow polynomial ``sum c_k x^k`` fitted to
    #: the PIV samples (``(0, v1)`` without them).
    flow_coefficients: tuple[float, ...] = field(default=(0.0,))
    motile_modes: int | None = None
    #: "determined", "lower bound only", "upper bound only" or "undetermined".
    identifiability: str = "determined"
    #: Motile fit used: "crawling" (the paper's traveling-wave model fitted to
    #: flow and beads) or "measured flow" (fallback); "" for a static fit.
    motile_model: str = ""
    fallback_reason: str = ""
    #: Chebyshev series (m/s) of the flow that drives the motile displacement.
    motile_flow_series: tuple[float, ...] = field(default=())
    #: The crawling model's parameters and its own speed (NaN unless the
    #: crawling model was fitted).
    crawling: motile.CrawlingEstimate = motile.CrawlingEstimate()
    #: Substrate model used (half-space or bonded layer) and the thickness effect.
    substrate: SubstrateChoice = field(default_factory=SubstrateChoice)
    #: Thickness (m) of the bead layer the model averaged the field over
    #: (:func:`pipeline.model.contact.bead_layer_displacement`); 0: the surface.
    bead_layer_m: float = 0.0

    def _layer(self):
        if self.substrate.model != "layer":
            return None
        from . import layer

        return layer.LayerKernel.build(self.eps, self.substrate.thickness_m / self.length_m, x_range=6.0)

    def curve(self, x, form: str | None = None):
        """Model displacement (m) at normalised positions ``x`` for the figure.

        ``form``: None (the fitted model with ``xi``), ``"exact"`` (static
        exact form with ``xi_static``), ``"m0"`` (paper's form with
        ``xi_m0``) or ``"motile"`` (traveling wave with ``xi``).
        """
        form = form or ("motile" if self.model == "motile" else "exact")
        args = (self.length_m, self.track_width_m, self.young_modulus_pa)
        if form == "exact":
            depth = 0.0
            if self.bead_layer_m > 0:  # what the beads' depth takes off the surface field
                x = np.asarray(x, dtype=float)
                depth = contact.bead_layer_displacement(x, None, self.v1, self.xi_static, *args, self.bead_layer_m)
                depth = depth - contact.static_displacement(x, self.v1, self.xi_static, *args)
            if self.substrate.model == "layer":
                from . import layer

                h = self.substrate.thickness_m
                return layer.static_displacement(x, self.v1, self.xi_static, *args, h) + depth
            return contact.static_displacement(x, self.v1, self.xi_static, *args) + depth
        if form == "m0":
            return contact.static_displacement(x, self.v1, self.xi_m0, *args, form="m0")
        if form == "motile":
            series = np.asarray(self.motile_flow_series, dtype=float)
            flow = (
                (lambda t: np.polynomial.chebyshev.chebval(np.clip(t, -1, 1), series))
                if series.size
                else _polynomial(self.flow_coefficients)
            )
            x = np.asarray(x, dtype=float)
            prob = contact.MotileProblem.build(
                x, flow, self.cell_speed, *args, n_modes=self.motile_modes, kernel_correction=self._layer()
            )
            return prob.displacement(self.xi).reshape(x.shape)
        raise ValueError(f"unknown form {form!r}")


def _polynomial(coefficients):
    c = np.asarray(coefficients, dtype=float)
    return lambda t: np.polynomial.polynomial.polyval(t, c) * np.ones_like(np.asarray(t, dtype=float))


def _rms_dn1(eps, n=400):
    # rms over the cell of N1'(x) = M0(x) - g(1-x) - g(1+x): log-singular at
    # the tips but square integrable; a midpoint rule is enough for a criterion.
    x = -1.0 + (np.arange(n) + 0.5) * 2.0 / n
    g = contact._asinh_ratio
    d = contact.m0(x, eps) - g(eps, 1.0 - x) - g(eps, 1.0 + x)
    return float(np.sqrt(np.mean(d * d)))


def substrate_speed_ratio(xi, v1, cell_speed, eps, young_modulus_pa, flow_scale):
    """rms substrate velocity under a static-model cell over ``flow_scale``.

    ``v_s = -(2V/L) du/dx = -w v1 N1'(x)`` with ``w = 3 xi V / (2 pi E_s)``.

    Parameters
    ----------
    xi : float
        Friction (Pa*s/m), e.g. the static estimate.
    v1, cell_speed, flow_scale : float
        Flow slope, cell speed and flow speed scale (m/s).
    eps : float
        ``2 delta / L``.
    young_modulus_pa : float
        ``E_s`` (Pa).
    """
    w = 3.0 * xi * cell_speed / (2.0 * np.pi * young_modulus_pa)
    return float(abs(w * v1) * _rms_dn1(eps) / flow_scale)


def _flow_scale(v1, flow_v):
    scale = abs(v1)
    if flow_v is not None and len(flow_v):
        scale = max(scale, float(np.sqrt(np.mean(np.square(flow_v)))))
    return scale


def choose_model(
    v1,
    cell_speed,
    xi_static,
    length_m,
    track_width_m,
    young_modulus_pa,
    *,
    flow_v=None,
    substrate_speed=None,
    settings: FitSettings = FitSettings(),
) -> ModelChoice:
    """Decide which scene model a sequence needs ("model only what a scene requires").

    Criterion: with ``v_scale`` the larger of ``|v1|`` (tip speed of the
    linear flow) and the rms of the PIV samples ``flow_v``, the scene is
    ``"motile"`` when ``|V| / v_scale`` or the rms substrate velocity under
    the cell over ``v_scale`` exceeds ``settings.motile_threshold``, and
    ``"static"`` otherwise.  The substrate velocity is predicted from the
    static fit (``w v1 N1'(x)``, see :func:`substrate_speed_ratio`) or taken
    from ``substrate_speed`` (measured rms, m/s) if larger.  Either ratio
    above the threshold means the static closed form misses a term of the
    friction law (the substrate velocity) or of the flow (its uniform part).
    ``settings.model`` other than ``"auto"`` forces the model.

    Parameters
    ----------
    v1 : float
        Flow slope (m/s).
    cell_speed : float
        Cell speed V (m/s, signed).
    xi_static : float
        Static (exact form) estimate of xi (Pa*s/m).
    length_m, track_width_m, young_modulus_pa : float
        ``L``, ``delta`` (m), ``E_s`` (Pa).
    flow_v : array_like, optional
        Axial PIV velocities under the cell (m/s).
    substrate_speed : float, optional
        Measured rms substrate velocity under the cell (m/s).
    """
    thr = float(settings.motile_threshold)
    scale = _flow_scale(v1, flow_v)
    eps = 2.0 * track_width_m / length_m
    if scale > 0:
        speed_ratio = abs(cell_speed) / scale
        sub = substrate_speed_ratio(max(xi_static, 0.0), v1, cell_speed, eps, young_modulus_pa, scale)
        if substrate_speed is not None:
            sub = max(sub, abs(substrate_speed) / scale)
    else:
        speed_ratio = sub = float("inf") if cell_speed != 0 else 0.0
    if settings.model in ("static", "motile"):
        return ModelChoice(settings.model, speed_ratio, sub, thr, f"forced by settings (model = {settings.model})")
    if speed_ratio > thr or sub > thr:
        what = []
        if speed_ratio > thr:
            what.append(f"|V|/v_flow = {speed_ratio:.3g}")
        if sub > thr:
            what.append(f"v_substrate/v_flow = {sub:.3g}")
        return ModelChoice("motile", speed_ratio, sub, thr, f"{' and '.join(what)} > {thr:g}: motile model")
    return ModelChoice(
        "static",
        speed_ratio,
        sub,
        thr,
        f"|V|/v_flow = {speed_ratio:.3g} and v_substrate/v_flow = {sub:.3g} <= {thr:g}: static closed form",
    )


def choose_substrate(xi_half_space, xi_layer, thickness_m, settings: FitSettings = FitSettings()) -> SubstrateChoice:
    """Decide whether a sequence needs the finite-thickness kernel.

    "Model only what a scene requires", for the substrate: with a thickness
    given, the layer is used when it changes the static exact-form xi by more
    than ``settings.thickness_threshold`` (relative), or when that change
    cannot be computed (no static fit); the half-space otherwise.
    ``settings.substrate`` other than ``"auto"`` forces the model.

    Parameters
    ----------
    xi_half_space, xi_layer : float
        Static exact-form xi with each kernel (Pa*s/m; NaN if not fitted).
    thickness_m : float or None
        Gel thickness (m); None: unknown (semi-infinite).
    """
    thr = float(settings.thickness_threshold)
    mode = settings.substrate
    if thickness_m is None:
        if mode == "layer":
            raise FitError("fit of xi: substrate = 'layer' needs gel_thickness_um")
        return SubstrateChoice(threshold=thr)
    effect = xi_layer / xi_half_space if xi_half_space > 0 and xi_layer > 0 else float("nan")
    h_um = f"{thickness_m * 1e6:.3g} um"
    change = f"{100 * (effect - 1):+.2g}%" if np.isfinite(effect) else "an unknown amount (no static fit)"
    if mode != "auto":
        reason = f"forced by settings (substrate = {mode}); the {h_um} gel changes xi by {change}"
        return SubstrateChoice(mode, thickness_m, effect, thr, reason)
    if not np.isfinite(effect) or abs(effect - 1) > thr:
        return SubstrateChoice(
            "layer",
            thickness_m,
            effect,
            thr,
            f"the {h_um} gel changes xi by {change} (> {100 * thr:g}%): finite-thickness kernel",
        )
    return SubstrateChoice(
        "half-space",
        thickness_m,
        effect,
        thr,
        f"the {h_um} gel changes xi by {change} (<= {100 * thr:g}%): half-space kernel",
    )


def _layer_static(x, y_rel, basis, u, v1, xi_half, eps, pref, length_m, thickness_m, gidx, settings):
    """The layer's static basis and xi, and the substrate choice (basis unchanged for the half-space)."""
    from . import layer

    if thickness_m is None:
        return choose_substrate(xi_half, float("nan"), None, settings), basis, xi_half
    if not (np.isfinite(thickness_m) and thickness_m > 0):
        raise ValueError(f"fit of xi: the gel thickness must be positive and finite, got {thickness_m}")
    basis_layer = basis - pref * v1 * layer.static_correction(x, eps, thickness_m / length_m, y_rel)
    xi_layer = _static_ls(basis_layer, u, gidx, settings) if v1 != 0 else float("nan")
    choice = choose_substrate(xi_half, xi_layer, thickness_m, settings)
    if choice.model == "layer":
        return choice, basis_layer, xi_layer
    return choice, basis, xi_half


def _validate(x, u, length_m, track_width_m, young_modulus_pa, settings):
    x = np.asarray(x, dtype=float).ravel()
    u = np.asarray(u, dtype=float).ravel()
    if x.shape != u.shape:
        raise ValueError(f"fit of xi: {x.size} positions but {u.size} displacements")
    ok = np.isfinite(x) & np.isfinite(u)
    if ok.sum() < settings.min_points:
        raise FitError(
            f"fit of xi: {int(ok.sum())} finite bead displacements under the cell, "
            f"at least {settings.min_points} needed"
        )
    for name, value in (("cell length", length_m), ("track width", track_width_m), ("Young modulus", young_modulus_pa)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"fit of xi: the {name} must be positive and finite, got {value}")
    return x, u, ok


def _r2(u, model):
    res = u - model
    ss_tot = float(np.sum((u - u.mean()) ** 2))
    ss_res = float(np.sum(res * res))
    return (1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")), float(np.sqrt(np.mean(res * res)))


def _group_index(groups, n, ok, name="frames"):
    """Compact group index (0..G-1) of the kept points, and what a group is."""
    if groups is None:
        return np.arange(int(ok.sum())), "beads"
    g = np.asarray(groups).ravel()
    if g.size != n:
        raise ValueError(f"fit of xi: {g.size} group labels for {n} displacements")
    _, idx = np.unique(g[ok], return_inverse=True)
    if idx.max() < 1:  # a single frame: resample the beads instead
        return np.arange(int(ok.sum())), "beads"
    return idx.ravel(), name


def _resample_counts(n_groups, settings, stream=0):
    # stream 0: beads/frames, 1: PIV samples (independent measurement noises)
    rng = np.random.default_rng([settings.seed, stream])
    return rng.multinomial(n_groups, np.full(n_groups, 1.0 / n_groups), size=settings.n_bootstrap)


def _interval(samples, settings, what, n_groups, xi, flow=None):
    """Bootstrap percentile interval of xi, widened by the calibrated systematic error.

    The bootstrap resamples beads (or frames) and PIV frame pairs: it holds the
    statistical error only. The systematic errors of the flow, the mask and
    the beads (a relative SD ``settings.systematic_rel_sd`` of xi, calibrated
    on the benchmark grid: workflows/calibrate_interval.py) are added in
    quadrature to each side's half-width in log xi.
    """
    lo, hi = np.percentile(samples, [50 * (1 - settings.confidence), 50 * (1 + settings.confidence)])
    text = f"{100 * settings.confidence:g}% percentile bootstrap over {n_groups} {what}"
    if flow is not None:
        text += f" and {flow.n_groups} PIV {flow.what}"
    else:
        text += " (flow taken as exact)"
    text += f", {settings.n_bootstrap} resamples"
    return _with_systematic(xi, float(lo), float(hi), text, settings)


def _with_systematic(xi, lo, hi, text, settings):
    """Add the calibrated systematic SD of xi to each bounded side of ``[lo, hi]``.

    In log xi, in quadrature with the side's half-width; an unbounded side
    (``lo <= 0`` or ``hi`` infinite) stays unbounded.
    """
    if not (settings.systematic_rel_sd > 0 and xi > 0):
        return lo, hi, text
    z = stats.norm.ppf(0.5 + settings.confidence / 2) * settings.systematic_rel_sd
    if lo > 0:
        lo = float(xi * np.exp(-np.hypot(max(np.log(xi / lo), 0.0), z)))
    if np.isfinite(hi) and hi > 0:
        hi = float(xi * np.exp(np.hypot(max(np.log(hi / xi), 0.0), z)))
    return lo, hi, text + f", plus a systematic {100 * settings.systematic_rel_sd:g}% (flow, mask, beads)"


def _static_ls(basis, u, gidx, settings):
    bb, bu = float(basis @ basis), float(basis @ u)
    if not bb > 0:
        raise FitError("fit of xi: the model displacement vanishes at every bead (v1 = 0?)")
    return bu / bb


@dataclass(frozen=True)
class _FlowFit:
    """Polynomial fit of the PIV samples and its per-group normal equations."""

    coefficients: tuple[float, ...]
    gram: np.ndarray  # (groups, P, P)
    moment: np.ndarray  # (groups, P)
    n_groups: int
    what: str

    def resample(self, counts):
        """Coefficients (n_boot, P) refitted on resampled groups."""
        a = np.einsum("bg,gpq->bpq", counts, self.gram)
        y = np.einsum("bg,gp->bp", counts, self.moment)
        try:
            return np.linalg.solve(a, y[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a degenerate resample: least-norm solution
            return np.einsum("bpq,bq->bp", np.linalg.pinv(a), y)


def _fit_flow(flow_x, flow_v, flow_groups, degree):
    fx = np.asarray(flow_x, dtype=float).ravel()
    fv = np.asarray(flow_v, dtype=float).ravel()
    if fx.shape != fv.shape:
        raise ValueError(f"fit of xi: {fx.size} PIV positions but {fv.size} velocities")
    ok = np.isfinite(fx) & np.isfinite(fv) & (np.abs(fx) <= 1.0)
    if ok.sum() <= degree:
        raise FitError(f"fit of xi: {int(ok.sum())} PIV samples under the cell, more than {degree} needed")
    if flow_groups is not None and np.asarray(flow_groups).size != fx.size:
        raise ValueError(f"fit of xi: {np.asarray(flow_groups).size} PIV group labels for {fx.size} samples")
    gidx, what = _group_index(flow_groups, fx.size, ok)
    what = "frame pairs" if what == "frames" else "vectors"
    coeffs = np.polynomial.polynomial.polyfit(fx[ok], fv[ok], degree)
    design = np.vander(fx[ok], degree + 1, increasing=True)
    n_g = int(gidx.max()) + 1
    gram = np.zeros((n_g, degree + 1, degree + 1))
    np.add.at(gram, gidx, design[:, :, None] * design[:, None, :])
    moment = np.zeros((n_g, degree + 1))
    np.add.at(moment, gidx, design * fv[ok][:, None])
    return _FlowFit(tuple(float(c) for c in coeffs), gram, moment, n_g, what)


def fit_friction(
    x,
    u,
    v1,
    length_m,
    track_width_m,
    young_modulus_pa,
    *,
    flow_x=None,
    flow_v=None,
    cell_speed=0.0,
    groups=None,
    group_name: str = "frames",
    flow_groups=None,
    y=None,
    substrate_speed=None,
    gel_thickness_m=None,
    flow_window_m=None,
    flow_support=None,
    bead_layer_m=0.0,
    settings: FitSettings = FitSettings(),
) -> FrictionFit:
    """Fit the friction coefficient xi of one sequence.

    Parameters
    ----------
    x : array_like
        Normalised axial positions ``2 (s - c)/L`` of the beads.
    u : array_like
        Their axial displacement from rest (m), same axis as ``x``.
    v1 : float
        Slope of the linear flow ``v = v1 x`` (m/s, signed; negative: flow
        from the tips towards the centre).
    length_m, track_width_m : float
        Cell length ``L`` and track width ``delta`` (m).
    young_modulus_pa : float
        Gel Young modulus (Pa).
    flow_x, flow_v : array_like, optional
        PIV samples under the cell (normalised x, axial velocity m/s): the
        flow profile of the motile model (a polynomial of degree
        ``settings.flow_degree``); default ``v1 x``.
    cell_speed : float
        Cell speed V (m/s, signed along ``x``).
    groups : array_like, optional
        Cluster label of each displacement, resampled together by the
        bootstrap: the frame index (displacements within a frame share its
        drift error) or the bead id (a bead's rest-image localisation error is
        shared by all its frames); else single displacements.
    group_name : str
        What a group is, for the interval's description.
    flow_groups : array_like, optional
        Frame-pair index of each PIV sample: the bootstrap resamples the PIV
        samples too (by frame pair if given, else one by one), so that the
        interval includes the uncertainty of the flow.
    y : array_like, optional
        Transverse offset of each bead from the track axis (m).  Given, the
        static model is the point-wise Boussinesq-Cerruti field of the strip
        (:func:`pipeline.model.contact.static_displacement_at`) instead of
        its width average, so beads off the track or unevenly spread across
        it are modelled without bias (the motile model stays width-averaged).
    substrate_speed : float, optional
        Measured rms substrate velocity under the cell (m/s), for
        :func:`choose_model`.
    gel_thickness_m : float, optional
        Thickness ``H`` of the gel bonded to glass (m); None: semi-infinite.
        Given, both kernels are fitted (static exact form) and
        :func:`choose_substrate` picks the one the scene needs.
    flow_window_m : float, optional
        Final PIV interrogation window (m): the crawling model's flow is
        averaged over it before it is compared with the PIV samples.
    flow_support : array_like, optional
        Per PIV sample, the half-length (normalised like ``flow_x``) of the
        texture its window averaged along the axis
        (:func:`pipeline.stages.projection.axial_support`); where given and
        finite it replaces ``flow_window_m`` for the crawling model.
    bead_layer_m : float
        Thickness (m) of the gel's top layer the beads are spread through,
        uniformly in depth: the static model is the field averaged over it
        (:func:`pipeline.model.contact.bead_layer_displacement`); 0: every
        bead on the surface.  The motile model stays the surface one (a
        warning says so when a layer is given).
    settings : FitSettings
        Model choice, bootstrap and discretisation settings.

    Returns
    -------
    FrictionFit

    Raises
    ------
    FitError
        Too few finite points, a vanishing model (``v1 = 0`` without a flow
        profile), a non-positive fitted xi, or a motile xi that the data do
        not bound.
    ValueError
        Arrays of different lengths, non-positive geometry or modulus,
        non-finite transverse offsets.
    """
    geometry = (float(length_m), float(track_width_m), float(young_modulus_pa))
    x, u, y, gidx, what = _bead_data(x, u, y, groups, group_name, *geometry, settings)
    n_groups = int(gidx.max()) + 1
    v1 = float(v1)
    static = static_estimates(
        x, u, y, gidx, v1, *geometry, gel_thickness_m, flow_x is not None, settings, bead_layer_m=bead_layer_m
    )
    if flow_x is not None and flow_v is not None:
        flow_fit = _fit_flow(flow_x, flow_v, flow_groups, settings.flow_degree)
        flow_c = flow_fit.coefficients
    else:
        flow_fit, flow_c = None, (0.0, v1)
    guess = _motile_start(x, u, static, flow_c, *geometry)
    choice = choose_model(
        v1,
        cell_speed,
        guess if np.isfinite(guess) else 0.0,
        *geometry,
        flow_v=flow_v,
        substrate_speed=substrate_speed,
        settings=settings,
    )
    common = dict(
        xi_m0=static.xi_m0,
        xi_static=static.xi,
        n_points=int(x.size),
        choice=choice,
        eps=2.0 * geometry[1] / geometry[0],
        length_m=geometry[0],
        track_width_m=geometry[1],
        young_modulus_pa=geometry[2],
        v1=v1,
        cell_speed=float(cell_speed),
        flow_coefficients=flow_c,
        motile_modes=settings.motile_modes,
        substrate=static.substrate,
        bead_layer_m=float(bead_layer_m) if choice.model == "static" else 0.0,
    )
    if choice.model == "static":
        return fit_static(u, gidx, what, static, flow_fit, common, settings)
    if bead_layer_m > 0:
        log.warning(
            "the bead layer (%.3g um) is modelled by the static fit only: the motile fit compares "
            "the beads with the surface field",
            bead_layer_m * 1e6,
        )
    return _fit_motile(
        x,
        u,
        n_groups,
        guess,
        (flow_x, flow_v, flow_groups, flow_window_m, flow_support),
        common,
        settings,
        static.kernel_correction,
    )


@dataclass(frozen=True)
class StaticEstimates:
    """The static closed-form fits of one sequence (the first step of :func:`fit_friction`).

    Attributes
    ----------
    basis : ndarray
        Exact-form static displacement per unit xi at the beads (m per Pa s/m),
        on the chosen substrate.
    xi, xi_m0 : float
        Least-squares xi of the exact form and of the paper's printed
        ``x M0`` form (Pa s/m); NaN when ``v1 = 0``.
    substrate : SubstrateChoice
        Half-space or layer, and why.
    kernel_correction : LayerKernel or None
        The layer's kernel correction for the motile model (None: half-space).
    """

    basis: np.ndarray
    xi: float
    xi_m0: float
    substrate: SubstrateChoice
    kernel_correction: object = None


def _bead_data(x, u, y, groups, group_name, length_m, track_width_m, young_modulus_pa, settings):
    """Validated finite bead data: ``x, u``, transverse offsets ``y`` (m, or
    None), compact bootstrap group index and what a group is."""
    x_all = np.asarray(x, dtype=float).ravel()
    x, u, ok = _validate(x_all, u, length_m, track_width_m, young_modulus_pa, settings)
    gidx, what = _group_index(groups, x_all.size, ok, group_name)
    if y is not None:
        y = np.asarray(y, dtype=float).ravel()
        if y.size != x_all.size:
            raise ValueError(f"fit of xi: {y.size} transverse offsets for {x_all.size} displacements")
        if not np.all(np.isfinite(y[ok])):
            raise ValueError("fit of xi: non-finite transverse offsets y")
        y = y[ok]
    return x[ok], u[ok], y, gidx, what


def static_estimates(
    x,
    u,
    y,
    gidx,
    v1,
    length_m,
    track_width_m,
    young_modulus_pa,
    gel_thickness_m=None,
    has_flow=False,
    settings: FitSettings = FitSettings(),
    bead_layer_m=0.0,
) -> StaticEstimates:
    """Static exact-form and paper's-form xi, and the substrate the scene needs.

    Parameters
    ----------
    x, u : ndarray
        Normalised bead positions and displacements (m), finite.
    y : ndarray or None
        Transverse offsets from the track axis (m): the point-wise strip
        field; None: its width average.
    gidx : ndarray
        Bootstrap group of each displacement (0..G-1).
    v1 : float
        Flow slope (m/s); 0 only with a flow profile (``has_flow``).
    length_m, track_width_m, young_modulus_pa : float
        ``L``, ``delta`` (m), ``E_s`` (Pa).
    gel_thickness_m : float, optional
        Gel thickness ``H`` (m); None: semi-infinite.
    bead_layer_m : float
        Thickness of the bead layer (m): the basis is the field averaged
        over it (the finite-thickness correction, if any, stays the
        surface's: an error of order layer / H of that correction).
    """
    eps = 2.0 * track_width_m / length_m
    pref = contact.prefactor(length_m, young_modulus_pa)
    if not (np.isfinite(bead_layer_m) and bead_layer_m >= 0):
        raise ValueError(f"fit of xi: the bead layer must be >= 0 m thick, got {bead_layer_m}")
    basis = contact.bead_layer_displacement(x, y, v1, 1.0, length_m, track_width_m, young_modulus_pa, bead_layer_m)
    if v1 != 0:
        xi_static = _static_ls(basis, u, gidx, settings)
        xi_m0 = _static_ls(pref * v1 * x * contact.m0(x, eps), u, gidx, settings)
    elif not has_flow:
        raise FitError("fit of xi: the flow slope v1 is 0 and no flow profile was given")
    else:
        xi_static = xi_m0 = float("nan")
    substrate, basis, xi_static = _layer_static(
        x,
        None if y is None else y / track_width_m,
        basis,
        u,
        v1,
        xi_static,
        eps,
        pref,
        length_m,
        gel_thickness_m,
        gidx,
        settings,
    )
    corr = None
    if substrate.model == "layer":
        from . import layer

        corr = layer.LayerKernel.build(
            eps, substrate.thickness_m / length_m, x_range=max(float(np.max(np.abs(x))) + 1.0, 2.0)
        )
    return StaticEstimates(basis, xi_static, xi_m0, substrate, corr)


def _motile_start(x, u, static: StaticEstimates, flow_c, length_m, track_width_m, young_modulus_pa):
    """The xi that starts the motile fit (and enters the model choice): the
    static exact-form one, else the static model with the whole flow profile
    (w = 0, linear in xi)."""
    if np.isfinite(static.xi) and static.xi > 0:
        return static.xi
    eps = 2.0 * track_width_m / length_m
    pref = contact.prefactor(length_m, young_modulus_pa)
    prof = pref * contact.flow_integral(x, _polynomial(flow_c), eps)
    if static.kernel_correction is not None:
        prof = prof - pref * static.kernel_correction.flow_integral(x, _polynomial(flow_c))
    return float(prof @ u) / float(prof @ prof) if prof @ prof > 0 else float("nan")


def fit_static(u, gidx, what, static: StaticEstimates, flow_fit, common, settings: FitSettings) -> FrictionFit:
    """The static branch of :func:`fit_friction`: the exact-form xi and its bootstrap interval.

    The bootstrap is ``xi_b = sum_g c_g (b.u)_g / sum_g c_g (b.b)_g`` over
    resampled bead groups, and ``xi ~ 1/v1``: a resampled PIV slope scales it
    by ``slope / slope_b``.  ``common``: the :class:`FrictionFit` fields shared
    by both branches.
    """
    v1, flow_c, xi_static = common["v1"], common["flow_coefficients"], static.xi
    if v1 == 0:
        raise FitError("fit of xi: the static model needs a non-zero flow slope v1")
    if not xi_static > 0:
        raise FitError(
            f"fit of xi: the fitted xi = {xi_static:.3g} Pa*s/m is not positive: the bead displacement "
            "is anti-correlated with the flow-predicted one (check the sign of v1 and of the axis)"
        )
    n_groups = int(gidx.max()) + 1
    counts = _resample_counts(n_groups, settings)
    basis = static.basis
    bu = np.bincount(gidx, basis * u, n_groups)
    bb = np.bincount(gidx, basis * basis, n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = (counts @ bu) / (counts @ bb)
        use_flow = flow_fit is not None and len(flow_c) > 1 and flow_c[1] != 0
        if use_flow:
            boot = boot * flow_c[1] / flow_fit.resample(_resample_counts(flow_fit.n_groups, settings, stream=1))[:, 1]
    lo, hi, text = _interval(
        boot[np.isfinite(boot)], settings, what, n_groups, xi_static, flow_fit if use_flow else None
    )
    r2, rms = _r2(u, xi_static * basis)
    log.info("static fit: xi = %.3g Pa*s/m (paper's x M0 form: %.3g), r2 = %.3f", xi_static, static.xi_m0, r2)
    return FrictionFit(
        xi=xi_static,
        xi_low=lo,
        xi_high=hi,
        interval=text,
        r2=r2,
        rms_residual=rms,
        model="static",
        coupling=0.0,
        # xi ~ 1/v1: a resampled flow slope of the other sign (or beads anti-correlated with the
        # model) gives a resample xi <= 0; an interval that reaches them does not bound xi
        identifiability="determined" if lo > 0 and np.isfinite(hi) else "undetermined",
        **common,
    )


def _measured_bins(flow_x, flow_v, flow_groups, window, support, v1, settings):
    """The binned measured flow profile (vectors whose window saw too little
    texture left out, see :func:`pipeline.model.motile.bin_flow`); without PIV
    samples, ``v1 x`` taken as exact."""
    if flow_x is not None and flow_v is not None:
        return motile.bin_flow(flow_x, flow_v, flow_groups, settings.n_bins, window, support=support)
    grid = np.linspace(-1, 1, settings.n_bins)
    return motile.FlowBins(grid, v1 * grid, np.zeros_like(grid), 0.0)


def _fit_motile(x, u, n_groups, guess, piv, common, settings, kernel_correction=None):
    """The motile branch of :func:`fit_friction`: crawling model, else the measured flow.

    ``piv``: ``(flow_x, flow_v, flow_groups, flow_window_m, flow_support)`` as
    given to :func:`fit_friction`.
    """
    flow_x, flow_v, flow_groups, flow_window_m, flow_support = piv
    length_m = common["length_m"]
    window = 0.0 if flow_window_m is None else float(flow_window_m) / length_m
    bins = _measured_bins(flow_x, flow_v, flow_groups, window, flow_support, common["v1"], settings)
    prob = contact.MotileProblem.build(
        x,
        lambda t: 0.0 * t,
        common["cell_speed"],
        length_m,
        common["track_width_m"],
        common["young_modulus_pa"],
        settings.motile_modes,
        kernel_correction=kernel_correction,
    )
    if not (np.isfinite(guess) and guess > 0):
        # the static estimate says nothing here (a fast cell on a soft gel can
        # move the beads against the static prediction): start from the best
        # decade of a wide scan
        guess = motile.coarse_xi(prob, u, n_groups, bins)
    try:
        fallback = motile.fit_measured_flow(prob, u, n_groups, bins, guess, settings)
    except motile.MotileFitError as exc:
        raise FitError(str(exc)) from None
    result, reason = fallback, ""
    if flow_x is None:
        reason = "no PIV samples"
    elif settings.motile_model != "measured flow":
        try:
            result = motile.fit_crawling(prob, u, n_groups, bins, fallback.xi, settings)
        except motile.MotileFitError as exc:
            if settings.motile_model == "crawling":
                raise FitError(str(exc)) from None
            reason = str(exc)
            log.warning("%s; using the measured flow profile", reason)
    r2, rms = _r2(u, result.model_u)
    lo, hi, text = _with_systematic(result.xi, result.xi_low, result.xi_high, result.interval, settings)
    log.info(
        "motile fit (%s): xi = %.3g Pa*s/m [%.3g, %.3g] %s, w = %.3g, r2 = %.3f",
        result.model,
        result.xi,
        lo,
        hi,
        result.identifiability,
        result.coupling,
        r2,
    )
    return FrictionFit(
        xi=result.xi,
        xi_low=lo,
        xi_high=hi,
        interval=text,
        r2=r2,
        rms_residual=rms,
        model="motile",
        coupling=result.coupling,
        identifiability=result.identifiability,
        motile_model=result.model,
        fallback_reason=reason,
        motile_flow_series=tuple(float(c) for c in result.flow_series),
        crawling=result.crawling,
        **common,
    )
