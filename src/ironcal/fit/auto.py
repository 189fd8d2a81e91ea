"""The default calibration: robust maximum likelihood, the model the data support, and an honest report.

:func:`fit_auto` runs, on samples in any units:

1. Li & Griffiths' ellipsoid fit as the start, repeated without gross outliers; optionally every
   fit weighted by orientation density (``density=True``: over-sampled directions count as one
   ordinary pose). It is off by default: with the right model the maximum-likelihood fit is not
   biased by uneven sampling, and the weights cost efficiency and move the fit away from the
   best fit of all samples;
2. the robust maximum-likelihood fit of :mod:`ironcal.fit.ml` for each candidate model, chosen by
   the information criterion (BIC) on the same inliers;
3. with an accelerometer, the dip residual, kept only if the angle between gravity and the field is
   nearly constant (otherwise the axes disagree or the device was accelerating);
4. the observability check (:mod:`ironcal.fit.observability`): a combination with a relative std
   above 2 % is named in a warning with what would fix it; above 5 %, or with a field direction
   worse than 1° RMS, the model is not supported. With ``model="auto"`` the full model must be
   supported (a simpler one is chosen by BIC only where the data could have seen what it leaves
   out); otherwise a level turn gets the horizontal calibration and anything else is refused with
   what to do;
5. uncertainty (heading, field, direction) from the covariance, with the systematic error of a model
   simpler than full (measured against the full model's fit, also when the model was asked for),
   and every quality check with its
   figure and threshold.

Raises :class:`~ironcal.errors.CalibrationError` when the data cannot support a calibration.
"""

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ironcal import vectors
from ironcal.errors import CalibrationError, mention
from ironcal.fit import observability, quality, uncertainty
from ironcal.fit.crb import crb
from ironcal.fit.failures import numerical_failures
from ironcal.fit.li_griffiths import fit_li_griffiths
from ironcal.fit.limits import MIN_SAMPLES
from ironcal.fit.ml import SUBSET_MIN, SUBSET_SIZE, Gravity, MLFit, calibrated_jacobian, fit_ml
from ironcal.fit.ml_residuals import minimal_rotation
from ironcal.fit.models import MODELS, bic, sqrtm_spd
from ironcal.fit.quadric import Ellipsoid
from ironcal.fit.robust import density_weights, mad_scale

METHODS = ("auto", "ml", "li-griffiths")
#: A smaller model "fits" when its residual σ is at most this multiple of the best model's.
FIT_RATIO = 1.5
#: A calibration whose predicted field-direction error (RMS over the samples) exceeds this is not
#: supported by the data, degrees.
DIRECTION_MAX_DEG = 1.0
#: A combination with a relative std above this (fraction of the field) is not determined: the model
#: is not supported (beyond it the linearised uncertainty is no longer honest: on short hand-held
#: recordings the actual error reached several times the predicted one); between WEAK_RELATIVE and
#: this it is reported as barely constrained.
UNSUPPORTED_RELATIVE = 0.05
#: Spread (std) of the dip angle above which the accelerometer is not used, degrees.
DIP_SPREAD_MAX_DEG = 3.0
#: With an estimated inclination, tilts (95th percentile from the mean down direction) below this
#: carry a warning, degrees (see _estimated_inclination_note).
TILT_LIMITED_DEG = 60.0
#: Accelerometer samples within this fraction of the median |f| count as quasi-static.
STATIC_TOLERANCE = 0.05


def gravity_from_accel(accel: np.ndarray, sin_incl: float | None) -> Gravity | None:
    """Quasi-static specific force scaled to a median length of 1 (so counts work as well as g)."""
    a = np.asarray(accel, dtype=float)
    length = vectors.row_norms(a)
    median = vectors.median(length)
    if not median > 0:
        return None
    usable = np.abs(length / median - 1.0) < STATIC_TOLERANCE
    return Gravity(force=a / median, usable=usable, sin_incl=sin_incl) if usable.sum() >= 10 else None


def robust_start(
    mag: np.ndarray, weights: np.ndarray | None, rounds: int = 4, first: Ellipsoid | None = None
) -> Ellipsoid:
    """Li & Griffiths' fit, repeated without the samples beyond 3 robust σ of its radial residual.

    Gross outliers pull an algebraic fit far enough that a robust iteration started from it can
    settle on the wrong ellipsoid; trimming them first gives a start within the noise. ``first``: the
    fit of all samples with ``weights``, when the caller has it already.
    """
    keep = np.ones(len(mag), dtype=bool)
    for i in range(rounds):
        if i == 0 and first is not None:
            start = first
        else:
            start = fit_li_griffiths(mag[keep], None if weights is None else weights[keep])
        r = np.linalg.norm((mag - start.centre) @ sqrtm_spd(start.shape), axis=1) - 1.0
        new = np.abs(r - vectors.median(r[keep])) < 3.0 * mad_scale(r[keep])
        if np.array_equal(new, keep) or new.sum() < 0.5 * len(mag):
            break
        keep = new
    return start


class _Ranked:
    """Models ranked by an information criterion: a sequence of (model, fit, criterion), best first.

    With ``make``, each model's fit is ``make(model, fit)`` (its final fit on all samples, from its fit on
    the first model's inliers), made when the entry is first read and kept: a model the choice never
    reaches (a simpler one, when the full model is ranked first and supported) costs nothing.
    """

    def __init__(self, entries, make: Callable[[str, MLFit], MLFit] | None = None):
        self._entries: list[tuple[str, MLFit, float]] = list(entries)
        self._make = make
        self._made: dict[str, MLFit] = {}

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, i: int) -> tuple[str, MLFit, float]:
        m, f, b = self._entries[i]
        if self._make is None:
            return m, f, b
        if m not in self._made:
            self._made[m] = self._make(m, f)
        return m, self._made[m], b

    def __iter__(self) -> Iterator[tuple[str, MLFit, float]]:
        return (self[i] for i in range(len(self._entries)))

    @property
    def models(self) -> list[str]:
        return [m for m, _, _ in self._entries]

    @property
    def criteria(self) -> dict[str, float]:
        """{model: criterion}, without making any fit."""
        return {m: b for m, _, b in self._entries}

    def fit_of(self, model: str) -> MLFit:
        """The fit of ``model`` (made if need be), without making the others'."""
        return self[self.models.index(model)][1]

    def refined(self, make: Callable[[str, MLFit], MLFit]) -> "_Ranked":
        """The same ranking with each fit replaced, when first read, by ``make(model, fit)``."""
        return _Ranked(self._entries, make)

    def unrefined(self) -> "_Ranked":
        """The same ranking with the fits it was made from (none made here)."""
        return _Ranked(self._entries)

    def plus(self, entry: tuple[str, MLFit, float]) -> "_Ranked":
        """This ranking (its fits made) with ``entry`` added at the end."""
        return _Ranked([*self, entry])


def _select(mag, models, centre, shape_a, weights, opts) -> tuple[_Ranked, MLFit]:
    """Fit each model on the inliers of the first; returns [(model, fit, BIC)] sorted by BIC, and the
    robust fit of the first model on all samples.

    The first model's entry is that robust fit itself: it ends as least squares on its inliers, so a
    least-squares fit of the same model to them would start at its optimum (and its mean square is
    already over them)."""
    first = fit_ml(mag, models[0], centre, shape_a, weights=weights, **opts)
    inl = first.inliers
    everything = bool(inl.all())
    mag_in = mag if everything else mag[inl]
    w_in = weights if weights is None or everything else weights[inl]
    fits = []
    for m in models:
        f = (
            first
            if m == models[0]
            else fit_ml(mag_in, m, first.centre, _ellipsoid_a(first), weights=w_in, **{**opts, "loss": "linear"})
        )
        fits.append((m, f, bic(f.mean_square, int(inl.sum()), len(f.names))))
    return _Ranked(sorted(fits, key=lambda t: t[2])), first


def _fitted_sin_incl(fit: MLFit) -> float:
    """sin I of a fit with gravity (given or estimated)."""
    assert fit.sin_incl is not None, "a fit with gravity has an inclination"
    return fit.sin_incl


def _dip_spread_deg(fit: MLFit) -> float:
    """The σ of a gravity fit's dip residual (a difference of sines) as an angle, degrees."""
    assert fit.sigma_dip is not None, "a fit with gravity has a dip residual"
    return float(np.degrees(fit.sigma_dip / np.sqrt(max(1.0 - _fitted_sin_incl(fit) ** 2, 1e-6))))


def _select_gravity(mag, ranked, weights, opts, gravity) -> _Ranked:
    """Refit each model with the dip residual; rank by BIC over both kinds of residual."""
    fits = []
    for m, f, _ in ranked:
        g = _refit(mag, m, f, weights, opts, gravity)
        assert g.dip_inliers is not None and g.sigma_dip is not None  # a fit with gravity
        n_m, n_d = int(g.inliers.sum()), int(g.dip_inliers.sum())
        criterion = n_m * np.log(g.mean_square) + n_d * np.log(g.sigma_dip**2) + len(g.names) * np.log(n_m + n_d)
        fits.append((m, g, criterion))
    return _Ranked(sorted(fits, key=lambda t: t[2]))


def _require_ellipsoid(fit: MLFit, what: str = "an ellipsoid") -> None:
    """Refuse a fit whose residual scatter is a large part of its radius: the sensor did not turn."""
    rel = quality.scatter(fit)
    if rel > quality.SCATTER_MAX:
        raise CalibrationError(
            f"the samples do not trace {what}: their scatter about the best fit is {100 * rel:.0f} % of its "
            f"radius (limit {100 * quality.SCATTER_MAX:.0f} %; a sensor turned through many orientations gives a "
            f"few %). A sensor that stayed still, or barely turned, records only its noise",
            hint="record again turning the device slowly through all orientations "
            "(a still recording is for `ironcal noise`)",
        )


def _ellipsoid_a(fit: MLFit) -> np.ndarray:
    return fit.shape.T @ fit.shape


def _refit(mag, model, start: MLFit, weights, opts, gravity, warm: bool = False) -> MLFit:
    return fit_ml(mag, model, start.centre, _ellipsoid_a(start), weights=weights, gravity=gravity, warm=warm, **opts)


@numerical_failures
def fit_auto(
    mag: np.ndarray,
    *,
    method: str = "auto",
    model: str = "auto",
    accel: np.ndarray | None = None,
    sin_incl: float | None = None,
    loss: str = "huber",
    density: bool = False,
    noise: str = "field",
    accel_axes: str | None = None,
    accel_present: bool | None = None,
) -> quality.FitResult:
    """Calibrate samples ``mag`` (N, 3), any units; ``accel`` (N, 3) specific force in the same axes
    (any units); ``sin_incl`` sin of the known inclination; ``density`` weights samples by the
    inverse density of their orientation; ``noise`` the noise model of :func:`ironcal.fit.ml.fit_ml`.
    ``accel_axes`` the axis map that took the accelerometer into the magnetometer's axes (text, for
    the warnings), ``accel_present`` whether the recording has an accelerometer at all (default:
    ``accel`` is given). See the module docstring."""
    context = _Context(accel_axes, accel is not None if accel_present is None else accel_present)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}")
    if model != "auto" and model not in MODELS:
        raise ValueError(f"model must be auto or one of {MODELS}")
    mag = np.asarray(mag, dtype=float)
    opts = {"loss": loss, "noise": noise}
    planes: list = []

    def plane_of():  # the principal plane, needed only when the 3-D fit fails (and by li-griffiths)
        if not planes:
            from ironcal.fit.planar import principal_plane

            planes.append(principal_plane(mag) if len(mag) >= 3 else None)
        return planes[0]

    subset = method != "li-griffiths" and len(mag) > SUBSET_MIN
    try:
        weights = None
        first = None
        if density or not subset:  # (beyond SUBSET_MIN, the start's first fit on the subset checks the data)
            first = fit_li_griffiths(mag)
        if density:
            assert first is not None
            weights = density_weights((mag - first.centre) @ sqrtm_spd(first.shape))
            if np.ptp(weights) == 0:
                weights = None
        if not subset:
            start = robust_start(mag, weights, first=first if weights is None else None)
        else:  # only a start for the maximum-likelihood fit, which ends on all samples: a subset will do
            sub = slice(None, None, len(mag) // SUBSET_SIZE)
            start = robust_start(mag[sub], None if weights is None else weights[sub])
    except CalibrationError:
        plane = plane_of()
        from ironcal.fit.planar import PLANAR_STD_RATIO

        if len(mag) >= MIN_SAMPLES and method == "auto" and plane is not None and plane.std_ratio < PLANAR_STD_RATIO:
            return _fit_horizontal(mag, plane, model, opts, sin_incl, reason="the samples lie in one plane")
        raise
    if method == "li-griffiths":
        return _report_li_griffiths(mag, start, sin_incl, plane_of(), opts)

    try:
        return _fit_3d(mag, start, method, model, accel, sin_incl, opts, weights, context)
    except CalibrationError as exc:
        from ironcal.fit.planar import PLANAR_STD_RATIO

        plane = plane_of()
        planar = plane is not None and plane.std_ratio < PLANAR_STD_RATIO
        if method == "auto" and model == "auto" and planar:
            return _fit_horizontal(mag, plane, "auto", opts, sin_incl, reason=exc.message)
        if planar and method in ("auto", "ml") and exc.hint:
            exc.hint += (
                "; the samples lie near one plane (a level turn): the automatic choice of model "
                "({param:model} auto, {param:method} auto) gives its horizontal calibration"
            )
        raise


@dataclass(frozen=True)
class _Context:
    """What the caller knows that the warnings need: the axis map applied to the accelerometer, and
    whether the recording has one (even when it was left out)."""

    accel_axes: str | None = None
    accel_present: bool = False

    def axes_advice(self) -> str:
        if self.accel_axes is not None:
            return (
                f"the axis map given ({self.accel_axes}) does not make the two sensors agree: check it with "
                "`ironcal axes detect`"
            )
        return "the accelerometer's axes probably differ from the magnetometer's (`ironcal axes detect` finds the map)"


def _fit_3d(mag, start, method, model, accel, sin_incl, opts, weights, context=_Context()) -> quality.FitResult:
    """Steps 2–4 of the module docstring in three dimensions; raises CalibrationError when unsupported."""
    models = list(MODELS[::-1]) if model == "auto" else [model]
    ranked, first = _select(mag, models, start.centre, start.shape, weights, opts)
    _require_ellipsoid(ranked[0][1])
    # Each model's final fit on all samples, from its fit on the first model's inliers, when first needed.
    ranked = ranked.refined(lambda m, f: first if m == models[0] else _refit(mag, m, f, weights, opts, None, warm=True))
    gravity = gravity_from_accel(accel, sin_incl) if accel is not None else None
    notes, dip_deg = [], None
    if gravity is not None:
        # (from each model's fit on the first model's inliers: its fit on all samples is made only if the
        # accelerometer is not used)
        with_g = _select_gravity(mag, ranked.unrefined(), weights, opts, gravity)
        best = with_g[0][1]
        dip_deg = _dip_spread_deg(best)
        if dip_deg > DIP_SPREAD_MAX_DEG and sin_incl is not None:
            # A given inclination that the data contradict inflates the dip residual; with the inclination
            # free, a consistent accelerometer still helps, and the contradiction is worth a warning.
            free_gravity = gravity_from_accel(accel, None)
            assert free_gravity is not None  # the same accelerometer gave ``gravity``
            free = _select_gravity(mag, ranked.unrefined(), weights, opts, free_gravity)
            free_dip = _dip_spread_deg(free[0][1])
            if free_dip <= DIP_SPREAD_MAX_DEG:
                measured = float(np.degrees(np.arcsin(np.clip(_fitted_sin_incl(free[0][1]), -1, 1))))
                given = float(np.degrees(np.arcsin(sin_incl)))
                notes.append(
                    f"the measured dip ({measured:.1f}°) differs from the given inclination ({given:.1f}°) "
                    f"by {abs(measured - given):.1f}°: the accelerometer was used with the inclination "
                    f"estimated from it; check the inclination ({mention('inclination_deg')}, or the place and "
                    "date), or the accelerometer's mounting"
                )
                gravity, with_g, best, dip_deg, sin_incl = free_gravity, free, free[0][1], free_dip, None
        if dip_deg <= DIP_SPREAD_MAX_DEG:
            if sin_incl is None:
                notes += _estimated_inclination_note(gravity, best)
            ranked = with_g
        else:
            notes.append(
                f"the accelerometer was not used: the angle between gravity and the field varies by "
                f"{dip_deg:.1f}° (std, limit {DIP_SPREAD_MAX_DEG}°); {context.axes_advice()}, or the device "
                "was accelerating"
            )
            gravity = None
    best = ranked[0][1]
    tried = []
    simpler = ""
    supports: dict[int, tuple[list, bool, uncertainty.Sensitivity]] = {}  # by id of a fit that ranked keeps

    def support(fit: MLFit) -> tuple[list, bool, uncertainty.Sensitivity]:
        if id(fit) not in supports:
            supports[id(fit)] = _support(fit, mag)
        return supports[id(fit)]

    if model == "auto":
        # A simpler model is trustworthy only where the full one is determined: otherwise the data cannot
        # tell soft iron that is absent from soft iron that is merely unseen.
        full = ranked.fit_of("full")
        weak, ok, _ = support(full)
        if not ok:
            tried.append(("full", weak))
            simpler = _supported_simpler(mag, ranked, method, weights, sin_incl, gravity, opts, context)
            ranked = _Ranked([])
    for m, final, _ in ranked:
        if final.sigma_mag > FIT_RATIO * best.sigma_mag or (
            final.sigma_dip is not None and best.sigma_dip is not None and final.sigma_dip > FIT_RATIO * best.sigma_dip
        ):
            continue  # this model does not fit the data as well as the best by BIC
        weak, ok, sensitivity = support(final)
        if ok:
            model_error = quality.model_error(final, _with_full(mag, ranked, weights, opts, gravity))
            result = _report(
                mag,
                final,
                m,
                method,
                weights,
                sin_incl,
                ranked,
                tried,
                gravity,
                model_error,
                context.accel_present,
                sensitivity,
            )
            result.warnings[:0] = notes + [f"{x.message[0].upper()}{x.message[1:]}" for x in weak]
            if dip_deg is not None:
                quality.check(
                    result,
                    "dip residual of the fit",
                    dip_deg,
                    DIP_SPREAD_MAX_DEG,
                    "deg RMS, quasi-static samples, accelerometer bias fitted (decides whether the accelerometer is used)",
                    dip_deg <= DIP_SPREAD_MAX_DEG,
                )
            quality.check(
                result,
                "barely constrained combinations",
                len(weak),
                0,
                f"with relative std above {100 * observability.WEAK_RELATIVE:g} %",
                not weak,
            )
            return result
        tried.append((m, weak))
        if model != "auto" or method == "ml":
            break
    reasons = "; ".join(f"{m} model: {w[0].message}" for m, w in tried) or "no model fits the samples"
    raise CalibrationError(
        f"the data cannot support a 3-D calibration: {reasons}{simpler}",
        hint="record again as advised above"
        + ("" if model == "auto" else ", or let ironcal choose the model ({param:model} auto)"),
    )


def _supported_simpler(mag, ranked, method, weights, sin_incl, gravity, opts, context) -> str:
    """When the full model is not determined: the simplest-error model the data do support, with what it
    would predict (its systematic error included), said so that it can be chosen knowingly."""
    for m, fit, _ in ranked:
        if m == "full":
            continue
        _, ok, sensitivity = _support(fit, mag)
        if not ok:
            continue
        error = quality.model_error(fit, _with_full(mag, ranked, weights, opts, gravity))
        result = _report(
            mag, fit, m, method, weights, sin_incl, ranked, [], gravity, error, context.accel_present, sensitivity
        )
        u = result.uncertainty
        heading = u.get("heading_deg_rms")
        figures = f"field direction {u['direction_deg_rms']:.2f}° RMS" + (
            f", heading {heading:.2f}° RMS" if heading is not None else ""
        )
        return (
            f". The data do support the {m} model (predicted error {figures}, residual σ "
            f"{100 * quality.scatter(fit):.1f} % of the field, what it leaves out included): {{param:model}} "
            f"{m} fits it knowingly"
        )
    return ""


def _with_full(mag, ranked: _Ranked, weights, opts, gravity) -> _Ranked:
    """``ranked``, plus the full model fitted from the first when a simpler model was asked for: its
    residual is what the systematic error of the simpler model is measured against."""
    if "full" in ranked.models:
        return ranked
    try:
        full = _refit(mag, "full", ranked[0][1], weights, opts, gravity)
    except CalibrationError:
        return ranked
    return ranked.plus(("full", full, float("nan")))


def _estimated_inclination_note(gravity: Gravity, fit: MLFit) -> list[str]:
    """A warning when the inclination is estimated from a recording whose tilts stay within
    TILT_LIMITED_DEG of the mean down direction (95th percentile): noise then biases the estimate
    and the calibration with it (simulated AK8963, 1000 samples: ±30° tilts, inclination 1.1–1.3°
    high and heading 0.76° RMS against 0.16° magnetometer-only and 0.07° with the inclination
    given; ±45°: 0.21°, 0.09°, 0.07°; full rotations: no bias)."""
    f = gravity.force[gravity.usable]
    down = -f / vectors.row_norms(f)[:, None]
    mean = down.mean(axis=0)
    tilt = float(vectors.percentile(np.degrees(np.arccos(np.clip(down @ (mean / np.linalg.norm(mean)), -1, 1))), 95))
    if tilt >= TILT_LIMITED_DEG:
        return []
    incl = np.degrees(np.arcsin(np.clip(_fitted_sin_incl(fit), -1, 1)))
    return [
        f"the inclination was estimated from these samples ({incl:.1f}°) while the device tilted no more than "
        f"{tilt:.0f}° (95 % of the samples): noise then biases the estimate and the calibration beyond the "
        f"predicted error (about 0.8° of heading on simulated ±30° tilts). Give the local inclination "
        f"({mention('inclination_deg')}, or a place and date), or tilt the device further"
    ]


def _support(fit: MLFit, mag: np.ndarray) -> tuple[list, bool, uncertainty.Sensitivity]:
    """The barely constrained combinations of ``fit`` and whether the data support it at all: every
    combination within UNSUPPORTED_RELATIVE and a field direction within DIRECTION_MAX_DEG; and the
    sensitivity of the fit over its inliers, which the predicted errors are averaged over (for
    :func:`ironcal.fit.quality.predicted_errors`)."""
    used = quality.rows(mag, fit.inliers)
    weak = observability.weaknesses(fit, lambda: fit.apply(used), quality.data_scale(used))
    sensitivity = uncertainty.Sensitivity.of(
        *calibrated_jacobian(fit, used[uncertainty.subset(len(used))]), fit.covariance
    )
    direction = sensitivity.direction_deg
    if direction > DIRECTION_MAX_DEG and not weak:
        weak = [
            observability.Weakness(
                (),
                float(np.radians(direction)),
                (),
                f"the field direction is determined only to {direction:.1f}° RMS: record more "
                f"samples over more orientations",
            )
        ]
    ok = direction <= DIRECTION_MAX_DEG and not any(x.relative_std > UNSUPPORTED_RELATIVE for x in weak)
    return weak, ok, sensitivity


def _report(
    mag,
    fit: MLFit,
    model,
    method,
    weights,
    sin_incl,
    ranked,
    tried,
    gravity,
    model_error: float = 0.0,
    accel_present: bool = False,
    sensitivity: uncertainty.Sensitivity | None = None,
) -> quality.FitResult:
    """The result of ``fit``; ``sensitivity`` as :func:`_support` gives it, when it has."""
    inl = fit.inliers
    down = None
    result = quality.FitResult(
        method=method,
        model=model,
        horizontal_only=False,
        offset=fit.centre,
        unit_matrix=fit.matrix,
        radius=fit.radius,
        n_used=int(inl.sum()),
        outliers=np.flatnonzero(~inl),
    )
    result.details = {
        "noise_sigma": fit.sigma_mag,
        "iterations": fit.n_iter,
        "bic": ranked.criteria,
        "density_weighted": weights is not None,
    }
    if fit.sin_incl is not None:
        assert fit.accel_bias is not None  # fitted with gravity
        result.details["inclination_deg"] = float(np.degrees(np.arcsin(np.clip(fit.sin_incl, -1, 1))))
        result.details["inclination_source"] = "given" if sin_incl is not None else "estimated from the accelerometer"
        result.details["accel_bias"] = fit.accel_bias.tolist()
        result.details["rotation_to_accel_frame"] = fit.rotation.tolist()
        x = gravity.force[inl] - fit.accel_bias
        down = -x / vectors.row_norms(x)[:, None]
    used = quality.rows(mag, inl)
    result.uncertainty = quality.predicted_errors(
        fit, used, sin_incl, down, model_error, accel_present=accel_present, sensitivity=sensitivity
    )
    for m, weak in tried:
        result.warnings.append(f"the {m} model was not used: {weak[0].message}")
    dirs = fit.apply(used)
    quality.check(result, "model", model, "lowest BIC among models that fit and are constrained", "", True)
    quality.common_checks(result, fit, mag, dirs, len(mag))
    return result


def _report_li_griffiths(mag, start, sin_incl, plane, opts) -> quality.FitResult:
    """Li & Griffiths' fit (robust start) with its covariance, on the samples the maximum-likelihood
    fit keeps. Its systematic error is the excess of its residual σ over that fit's, sqrt(σ² − σ_ML²)/R
    (as for a simpler model: the algebraic fit is biased when the ellipsoid's axes differ a lot)."""
    from ironcal.fit.planar import PLANAR_STD_RATIO

    try:
        ml = fit_ml(mag, "full", start.centre, start.shape, **opts)
    except CalibrationError:
        ml = None
    keep = ml.inliers if ml is not None else np.ones(len(mag), dtype=bool)
    s = sqrtm_spd(start.shape)
    res = np.linalg.norm((mag[keep] - start.centre) @ s, axis=1) - 1.0
    sigma = float(np.sqrt(np.mean(res**2)) * start.mean_radius)
    bound = crb(mag[keep], start.centre, s, max(sigma, 1e-12))
    fit = MLFit(
        model="full",
        centre=start.centre,
        coeffs=bound.coeffs,
        shape=s,
        rotation=np.eye(3),
        accel_bias=None,
        sin_incl=None,
        sigma_mag=sigma,
        sigma_dip=None,
        inliers=keep,
        dip_inliers=None,
        names=bound.names,
        fisher=bound.fisher,
        covariance=bound.covariance,
        mean_square=sigma**2,
        n_iter=0,
    )
    _require_ellipsoid(ml or fit)
    used = mag[keep]
    weak = observability.weaknesses(fit, fit.apply(used), quality.data_scale(used))
    direction = uncertainty.direction_rms_deg(
        *calibrated_jacobian(fit, used[uncertainty.subset(len(used))]), fit.covariance
    )
    if direction > DIRECTION_MAX_DEG or any(x.relative_std > UNSUPPORTED_RELATIVE for x in weak):
        raise CalibrationError(
            f"the data cannot support a 3-D calibration: "
            f"{weak[0].message if weak else f'the direction error is {direction:.1f}° RMS'}",
            hint="record again as advised, or use the maximum-likelihood fit ({param:method} auto)"
            + (" (a level turn gets a horizontal calibration)" if plane and plane.std_ratio < PLANAR_STD_RATIO else ""),
        )
    excess = 0.0 if ml is None else float(np.sqrt(max(sigma**2 - ml.sigma_mag**2, 0.0)) / start.mean_radius)
    bias_deg = float(np.degrees(np.sqrt(2) * excess))
    if ml is not None and bias_deg > DIRECTION_MAX_DEG:  # (bias_deg is 0 without ml)
        raise CalibrationError(
            f"Li & Griffiths' fit is off on these data: its residual σ ({sigma:.3g}) exceeds the "
            f"maximum-likelihood fit's ({ml.sigma_mag:.3g}, input units), a systematic field "
            f"direction error of about {bias_deg:.1f}° RMS (this algebraic fit is biased when "
            f"the ellipsoid's axes are far from equal)",
            hint="use the maximum-likelihood fit ({param:method} auto)",
        )
    result = quality.FitResult(
        method="li-griffiths",
        model="full",
        horizontal_only=False,
        offset=start.centre,
        unit_matrix=s,
        radius=start.mean_radius,
        n_used=int(keep.sum()),
        outliers=np.flatnonzero(~keep),
    )
    result.details = {"noise_sigma": sigma}
    result.uncertainty = quality.predicted_errors(
        fit,
        used,
        sin_incl,
        None,
        excess,
        systematic="the algebraic fit: its excess residual over the maximum-likelihood fit's",
    )
    result.warnings += [f"{x.message[0].upper()}{x.message[1:]}" for x in weak]
    quality.common_checks(result, fit, mag, fit.apply(used), len(mag))
    return result


def _fit_horizontal(mag, plane, model, opts, sin_incl, reason: str) -> quality.FitResult:
    """The 2-D calibration of a level turn (see :mod:`ironcal.fit.planar`)."""
    from ironcal.fit.planar import PLANAR_STD_RATIO, fit_ellipse

    p = plane.coordinates(mag)
    centre, a = fit_ellipse(p)
    models = list(MODELS[::-1]) if model == "auto" else [model]
    ranked, first = _select(p, models, centre, a, None, opts)
    chosen = None
    for m, f, _ in ranked:
        if f.sigma_mag <= FIT_RATIO * ranked[0][1].sigma_mag:
            chosen = (m, first if m == models[0] else _refit(p, m, f, None, opts, None))
            break
    assert chosen is not None  # the best-ranked fit always qualifies (FIT_RATIO >= 1)
    m, fit = chosen
    _require_ellipsoid(fit, "an ellipse in the plane of the turn")
    weak = observability.weaknesses(fit, fit.apply(p[fit.inliers]), quality.data_scale(p))
    if any(x.relative_std > UNSUPPORTED_RELATIVE for x in weak):
        raise CalibrationError(
            f"even the horizontal calibration of this level turn is not determined: {weak[0].message}",
            hint="turn through at least one full circle, slowly",
        )
    e, n = plane.basis, plane.normal
    gain = float(np.sqrt(np.linalg.det(fit.shape)))
    # Turn the plane's normal onto the nearest sensor axis, so that the two other calibrated axes
    # are exactly the in-plane components (a heading from them has no tilt distortion).
    k = int(np.argmax(np.abs(n)))
    target = np.eye(3)[k] * np.sign(n[k])
    turn = minimal_rotation(n, target)
    unit = turn @ (e @ fit.matrix @ e.T + gain * np.outer(n, n))
    result = quality.FitResult(
        method="auto",
        model=m,
        horizontal_only=True,
        offset=plane.mean + e @ fit.centre,
        unit_matrix=unit,
        radius=fit.radius,
        n_used=int(fit.inliers.sum()),
        outliers=np.flatnonzero(~fit.inliers),
    )
    axis = "xyz"[k]
    result.details = {
        "noise_sigma": fit.sigma_mag,
        "vertical_axis": n.tolist(),
        "plane_std_ratio": plane.std_ratio,
        "bic": ranked.criteria,
        "output_vertical_axis": axis,
        "turned_deg": float(np.degrees(np.arccos(min(abs(n[k]), 1.0)))),
    }
    result.warnings.append(
        f"level turn: the samples lie near one plane (normal spread {100 * plane.std_ratio:.1f} % of the in-plane "
        f"spread, sensor axis ≈ {axis} vertical), so only the horizontal calibration is determined. It gives a "
        f"correct heading while the device is level as recorded; the vertical axis is not calibrated (its "
        f"component is only centred and given the in-plane gain) and tilt compensation will be wrong. For a "
        f"3-D calibration, tilt the device through all orientations"
    )
    if reason:
        result.details["why_not_3d"] = reason
    result.warnings += [f"{x.message[0].upper()}{x.message[1:]}" for x in weak]
    result.uncertainty = quality.predicted_errors(
        fit, p[fit.inliers], sin_incl, None, quality.model_error(fit, _with_full(p, ranked, None, opts, None))
    )
    quality.check(result, "model", m, "lowest BIC among models that fit (2-D)", "", True)
    quality.check(result, "planarity", plane.std_ratio, PLANAR_STD_RATIO, "normal / in-plane spread", True)
    quality.common_checks(result, fit, p, fit.apply(p[fit.inliers]), len(p), raw=mag @ e)
    return result
