"""What a fit reports: the result, its quality checks and warnings, and its predicted errors.

:class:`FitResult` is what :func:`ironcal.fit.auto.fit_auto` returns; the functions here fill its
``quality`` (every check with its figure and threshold), ``warnings`` and ``uncertainty`` from a fit
(:class:`ironcal.fit.ml.MLFit`) and the samples. Arrays in, values out.
"""

from dataclasses import dataclass, field

import numpy as np

from ironcal.coverage import coverage
from ironcal.errors import mention
from ironcal.fit import observability, uncertainty
from ironcal.fit.limits import MAX_SCATTER
from ironcal.fit.ml import MLFit, calibrated_jacobian
from ironcal.fit.models import MODELS
from ironcal.fit.robust import OUTLIER_Z
from ironcal.vectors import row_norms

#: Predicted RMS heading error above which the calibration carries a warning, degrees.
HEADING_WARN_DEG = 0.5
#: Fraction of flagged outliers above which the recording carries a warning.
OUTLIER_WARN = 0.05
#: Covered fraction of the equal-area direction cells (:func:`ironcal.coverage.sphere_cells`, 98) below which the recording carries a warning.
COVERAGE_WARN = 0.5
#: Residual σ of the field magnitude, as a fraction of the fitted field, above which the samples do
#: not trace an ellipsoid and the fit is refused (see :mod:`ironcal.fit.limits`).
SCATTER_MAX = MAX_SCATTER


@dataclass
class FitResult:
    """A calibration w = ``unit_matrix`` (v − ``offset``) on the unit sphere (unit circle if ``horizontal_only``).

    ``offset`` (3,) and ``radius`` (the fitted equal-volume radius) in input units; ``quality`` a
    list of checks {check, value, threshold, unit, passed}; ``warnings`` sentences; ``uncertainty``
    the predicted errors; ``details`` what else was estimated (noise, rotation, inclination, ...);
    ``outliers`` the indices (K,) of the samples left out as gross outliers.
    """

    method: str
    model: str
    horizontal_only: bool
    offset: np.ndarray
    unit_matrix: np.ndarray
    radius: float
    n_used: int
    outliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    quality: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    uncertainty: dict = field(default_factory=dict)
    details: dict = field(default_factory=dict)


def check(result: FitResult, name: str, value, threshold, unit: str, passed: bool, warning: str | None = None):
    result.quality.append({"check": name, "value": value, "threshold": threshold, "unit": unit, "passed": bool(passed)})
    if not passed and warning:
        result.warnings.append(warning)


def rows(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``a[mask]`` for a boolean mask (N,), without the copy when the mask keeps every row."""
    return a if mask.all() else a[mask]


def data_scale(mag: np.ndarray) -> float:
    """RMS distance of the samples from their centroid (input units): the size of what was recorded."""
    c = mag - mag.mean(axis=0)
    c *= c
    squared = c[:, 0].copy()  # Σ over the axes in their order, as numpy's sum of each row
    for k in range(1, c.shape[1]):
        squared += c[:, k]
    return float(np.sqrt(np.mean(squared)))


def scatter(fit: MLFit) -> float:
    """Residual σ of the field magnitude as a fraction of the fitted radius (dimensionless)."""
    return float(fit.sigma_mag / fit.radius)


def model_error(fit: MLFit, ranked) -> float:
    """The systematic error of a model simpler than the data need, as a fraction of the field.

    Its residual σ exceeds the smallest of the models that contain it (offset ⊂ diagonal ⊂ full)
    by what it cannot represent; that excess, sqrt(σ² − σ_min²) over the radius, is taken as the
    RMS error of each component of the calibrated direction (it does not average down).
    """
    larger = MODELS[MODELS.index(fit.model) :]
    if len(larger) == 1:
        return 0.0  # the full model: nothing it leaves out
    sigma_min = min(f.sigma_mag for m, f, _ in ranked if m in larger)
    return float(np.sqrt(max(fit.sigma_mag**2 - sigma_min**2, 0.0)) / fit.radius)


def predicted_errors(
    fit: MLFit,
    mag: np.ndarray,
    sin_incl: float | None,
    gravity_down: np.ndarray | None,
    model_error: float = 0.0,
    systematic: str = "the simpler model chosen",
    accel_present: bool = False,
    sensitivity: uncertainty.Sensitivity | None = None,
) -> dict:
    """The ``"uncertainty"`` of the file: predicted RMS heading (deg), direction (deg) and relative
    field errors over the samples ``mag`` (N, D), from ``fit``'s covariance, plus a systematic
    relative error ``model_error`` per component of the direction (its origin: ``systematic``).
    ``sensitivity``: in 3-D, the :class:`ironcal.fit.uncertainty.Sensitivity` of ``fit`` over ``mag``, when the
    caller has it."""
    sub = uncertainty.subset(len(mag))
    gravity_down = None if gravity_down is None else gravity_down[sub]
    if sensitivity is None:
        w, g = calibrated_jacobian(fit, mag[sub])
        if w.shape[1] == 3:  # the common rotation removed once, for the direction and the heading
            sensitivity = uncertainty.Sensitivity.of(w, g, fit.covariance)
    else:
        w, g = sensitivity.w, sensitivity.g
    g_free = None if sensitivity is None else sensitivity.g_free
    out = {
        "basis": "parameter covariance from the Fisher information; a common rotation (unobservable by a "
        "magnetometer) removed" + (f"; plus the systematic error of {systematic}" if model_error > 0 else ""),
        "noise_sigma": fit.sigma_mag,
        "model_error_relative": model_error,
    }
    out["field_relative_rms"] = float(np.hypot(uncertainty.field_rms(w, g, fit.covariance, 1.0), model_error))
    if w.shape[1] == 2:
        out["heading_deg_rms"] = float(
            np.hypot(uncertainty.heading_rms_deg(w, g, fit.covariance), np.degrees(model_error))
        )
        out["heading_condition"] = "device level, as recorded"
        return out
    assert sensitivity is not None  # 3-D
    out["direction_deg_rms"] = float(np.hypot(sensitivity.direction_deg, np.degrees(np.sqrt(2) * model_error)))
    s_i = fit.sin_incl if sin_incl is None else sin_incl
    # the model error's heading bias; with no inclination known (and none fitted) it is not counted
    bias_deg = 0.0 if s_i is None else float(np.degrees(model_error / np.sqrt(max(1 - s_i**2, 1e-6))))
    if gravity_down is not None:
        out["heading_deg_rms"] = float(
            np.hypot(
                uncertainty.heading_rms_deg(w, g_free, fit.covariance, down=gravity_down, rotation_free=False), bias_deg
            )
        )
        out["heading_condition"] = "over the recorded attitudes (accelerometer)"
    elif s_i is not None:
        out["heading_deg_rms"] = float(
            np.hypot(
                uncertainty.heading_rms_deg(
                    w, g_free, fit.covariance, cos_incl=np.sqrt(1 - s_i**2), rotation_free=False
                ),
                bias_deg,
            )
        )
        out["heading_condition"] = "over the recorded field directions, inclination given"
    else:
        out["heading_deg_rms"] = None
        out["heading_condition"] = (
            f"give the inclination ({mention('inclination_deg')}, or a place and date) "
            + ("or make the accelerometer usable (its axes)" if accel_present else "or record with an accelerometer")
            + " for a heading figure; heading error ≈ direction error / (√2 cos I)"
        )
    if fit.estimates_rotation:
        i = fit.names.index("rot_x")
        out["alignment_deg_rms"] = float(np.degrees(np.sqrt(np.trace(fit.covariance[i : i + 3, i : i + 3]))))
    return out


def spread_percent(v: np.ndarray) -> float:
    norms = row_norms(v)
    return float(100.0 * norms.std() / norms.mean())


def common_checks(
    result: FitResult, fit: MLFit, mag: np.ndarray, dirs: np.ndarray, n_total: int, raw: np.ndarray | None = None
):
    """Append the checks every fit gets. ``mag`` (N, D) the samples as fitted, ``dirs`` the calibrated
    vectors of those ``fit`` used (``fit.apply(mag[fit.inliers])``); ``raw`` the same samples about the
    sensor's own origin for the |B| spread before (default ``mag``). The spreads are over the samples
    used (gross outliers left out, they are counted by their own check)."""
    used = fit.inliers
    before = spread_percent(rows(mag if raw is None else raw, used))
    after = spread_percent(dirs)
    check(
        result,
        "|B| spread after calibration",
        after,
        before,
        "% std/mean over the samples used; limit: the spread before",
        after < before,
        f"the calibration does not reduce the spread of |B| ({before:.3g} % before, "
        f"{after:.3g} % after): the data are not an ellipsoid",
    )
    check(result, "residual sigma", fit.sigma_mag, None, "input units per sample", True)
    check(result, "relative residual sigma", scatter(fit), SCATTER_MAX, "fraction of the fitted field", True)
    n_out = int(n_total - fit.inliers.sum())
    check(
        result,
        "outliers",
        n_out / n_total,
        OUTLIER_WARN,
        "fraction",
        n_out / n_total <= OUTLIER_WARN,
        f"{n_out} of {n_total} samples ({100 * n_out / n_total:.1f} %) disagree with the fit by more than "
        f"{OUTLIER_Z} σ and were left out: magnets, steel or a motor nearby?",
    )
    if dirs.shape[1] == 3:
        covered = coverage(dirs)
        cov = covered.fraction
        check(
            result,
            "coverage",
            cov,
            COVERAGE_WARN,
            f"fraction of {len(covered.counts)} equal-area cells",
            cov >= COVERAGE_WARN,
            f"the field covered {100 * cov:.0f} % of the directions (below {100 * COVERAGE_WARN:.0f} %): "
            "turn the device through more orientations",
        )
    cond = observability.condition(fit, data_scale(mag))
    check(result, "condition", cond, None, "ratio of largest to smallest relative std", True)
    u = result.uncertainty
    advice = "record more samples over more orientations"
    simpler = u.get("model_error_relative", 0.0) > 0 and result.model != "full"
    if simpler:
        advice = (
            f"{np.degrees(np.sqrt(2) * u['model_error_relative']):.2f}° of field direction is the "
            f"systematic error of the {result.model} model, which the full model removes ({mention('model')} full or "
            f"auto); or {advice}"
        )
    if u.get("heading_deg_rms") is not None:
        heading = u["heading_deg_rms"]
        check(
            result,
            "heading uncertainty",
            heading,
            HEADING_WARN_DEG,
            "deg RMS",
            heading <= HEADING_WARN_DEG,
            f"the predicted heading error is {heading:.2f}° RMS (above {HEADING_WARN_DEG}°): {advice}",
        )
    elif "direction_deg_rms" in u:  # no heading figure without an inclination: the direction stands in
        direction = u["direction_deg_rms"]
        check(
            result,
            "field direction uncertainty",
            direction,
            HEADING_WARN_DEG,
            "deg RMS",
            direction <= HEADING_WARN_DEG,
            f"the predicted field direction error is {direction:.2f}° RMS (above {HEADING_WARN_DEG}°; the heading "
            f"error is about that / (√2 cos I)): {advice}",
        )
