"""The quality of any calibration on any recording: what ``ironcal check CAL DATA`` prints.

:func:`evaluate` applies a :class:`~ironcal.calibration.Calibration` (ironcal's, or one imported from an
autopilot or another tool) to a :class:`~ironcal.recording.Recording` and measures:

* the spread of |B| after (std/mean, %) against before (the raw readings about their centroid), and the
  mean |B| against the calibration's ``field_norm`` (a calibration of another board, or made where the
  iron was different, is off by tens of percent);
* the coverage of calibrated directions (98 equal-area cells): below half, the recording cannot judge;
* with an accelerometer, the mean and spread of the dip over quasi-static samples (deg): constant for a
  right calibration in the accelerometer's axes;
* the heading error against ironcal's own fit of the same samples (``--method auto``): the field direction
  error with the best common rotation removed (what a magnetometer alone can see), and, with an
  accelerometer, the tilt-compensated heading difference with the frames as they are.

Arrays in, a typed result out; no printing.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal import frames
from ironcal.calibration import Calibration
from ironcal.coverage import calibration_coverage
from ironcal.errors import CalibrationError, InputError
from ironcal.fit.limits import MIN_SAMPLES
from ironcal.heading import GIMBAL_PITCH_DEG, angle_difference_deg, tilt_compensated
from ironcal.pipeline import calibrate
from ironcal.recording import Recording
from ironcal.units import convert_mag

#: A mean |B| further than this (relative) from field_norm is a failed check.
NORM_TOLERANCE = 0.10
#: Coverage (fraction of cells) below which the recording cannot judge a calibration.
COVERAGE_MIN = 0.5
#: RMS heading or direction error against ironcal's fit above which the calibration fails (deg).
HEADING_MAX_DEG = 0.5


@dataclass(frozen=True)
class Check:
    """One check: ``name``, ``value`` (None when not computed), ``threshold``, ``unit``, ``passed``."""

    name: str
    value: float | None
    threshold: float | None
    unit: str
    passed: bool


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` measured (units in the names; angles in degrees, spreads in %).

    ``norm_assumed`` is True when the calibration's field_norm was assumed (an import from a tool that stores
    none) and not checked; ``reference`` describes ironcal's fit the heading figures compare with, or why there is none;
    ``direction_rms_deg`` is the field direction error against it with the best common rotation removed;
    ``heading_rms_deg``/``heading_max_deg`` the heading difference with the accelerometer (None without);
    ``reference_heading_deg_rms`` the heading error ironcal predicts for its own fit (its uncertainty).
    """

    n_samples: int
    units: str
    field_norm: float
    norm_mean: float
    spread_before_percent: float
    spread_after_percent: float
    norm_error_percent: float
    coverage: float
    dip_mean_deg: float | None
    dip_spread_deg: float | None
    n_static: int
    norm_assumed: bool
    reference: str
    direction_rms_deg: float | None
    heading_rms_deg: float | None
    heading_max_deg: float | None
    reference_heading_deg_rms: float | None
    checks: list[Check] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return all(c.passed for c in self.checks)


def mag_in_units(cal: Calibration, rec: Recording) -> np.ndarray:
    """The recording's magnetometer (N, 3) in the calibration's input units; refuses unknown conversions."""
    return convert_mag(rec.mag, rec.mag_units, cal.input_units, where=rec.source)


def _spread(v: np.ndarray) -> float:
    """std/mean of |v| (N,), percent; 0 for vectors that are all zero (a recording of one repeated sample)."""
    n = np.linalg.norm(v, axis=1)
    mean = n.mean()
    return float(100.0 * n.std() / mean) if mean > 0 else 0.0


def evaluate(
    cal: Calibration, rec: Recording, *, inclination_deg: float | None = None, reference: bool = True
) -> Evaluation:
    """Measure ``cal`` on ``rec`` (see the module); ``reference`` False skips ironcal's own fit. Overflowed
    and extreme samples (:mod:`ironcal.fit.extreme`) are left out, the extreme ones with a warning."""
    from ironcal.fit.extreme import usable_samples

    usable, extreme = usable_samples(rec.mag, rec.mag_units, rec.overflow, rec.source)
    raw = mag_in_units(cal, rec)[usable]
    if len(raw) < MIN_SAMPLES:
        raise InputError(
            f"{len(raw)} usable samples are too few to judge a calibration",
            where=rec.source,
            hint=f"record at least {MIN_SAMPLES} samples while turning the sensor through many directions",
        )
    out = cal.apply(raw)
    norms = np.linalg.norm(out, axis=1)
    mean = float(norms.mean())
    before = _spread(raw - raw.mean(axis=0))
    after = _spread(out)
    error = 100.0 * (mean / cal.field_norm - 1.0)
    cov = calibration_coverage(out).fraction
    accel = None if rec.accel is None else frames.calibrated_accel(cal, rec.accel, rec.source)[usable]
    dip_mean = dip_spread = None
    n_static = 0
    if accel is not None:
        gyro = rec.gyro_dps()
        dip = frames.dip_statistics(out, accel, frames.quasi_static(accel, None if gyro is None else gyro[usable]))
        if dip is not None:
            dip_mean, dip_spread, n_static = dip.mean_deg, dip.spread_deg, dip.n_samples
    ref_text, direction, h_rms, h_max, ref_pred = "not made", None, None, None, None
    if reference:
        ref_text, direction, h_rms, h_max, ref_pred = _against_fit(cal, rec, usable, raw, out, accel, inclination_deg)
    imported = cal.extra.get("imported")
    assumed = isinstance(imported, dict) and bool(imported.get("field_norm_assumed"))
    checks = [
        Check("|B| spread after calibration", after, None, f"% std/mean (before: {before:.3g} %)", after < before)
    ]
    if not assumed:
        checks.append(
            Check("mean |B| against field_norm", error, 100 * NORM_TOLERANCE, "%", abs(error) <= 100 * NORM_TOLERANCE)
        )
    checks.append(Check("coverage", cov, COVERAGE_MIN, "fraction of 98 equal-area cells", cov >= COVERAGE_MIN))
    if dip_spread is not None:
        checks.append(
            Check(
                "dip angle spread",
                dip_spread,
                frames.DIP_SPREAD_WARNING_DEG,
                f"deg, std over {n_static} quasi-static samples",
                dip_spread <= frames.DIP_SPREAD_WARNING_DEG,
            )
        )
    if direction is not None:
        checks.append(
            Check(
                "direction error against ironcal's fit",
                direction,
                HEADING_MAX_DEG,
                "deg RMS, rotation removed",
                direction <= HEADING_MAX_DEG,
            )
        )
    if h_rms is not None:
        checks.append(
            Check("heading error against ironcal's fit", h_rms, HEADING_MAX_DEG, "deg RMS", h_rms <= HEADING_MAX_DEG)
        )
    warnings = [extreme.warning(rec.line_numbers, "the check")] if extreme.count else []
    if cov < COVERAGE_MIN:
        warnings.append(
            f"the recording covers {100 * cov:.0f} % of the directions: too few to judge the calibration everywhere"
        )
    if not assumed and abs(error) > 100 * NORM_TOLERANCE:
        warnings.append(
            f"the calibrated |B| is {error:+.0f} % from field_norm: is this the calibration of this sensor, "
            "recorded where it is now, in the recording's units?"
        )
    return Evaluation(
        n_samples=len(raw),
        units=cal.output_units,
        field_norm=float(cal.field_norm),
        norm_mean=mean,
        spread_before_percent=before,
        spread_after_percent=after,
        norm_error_percent=error,
        coverage=cov,
        dip_mean_deg=dip_mean,
        dip_spread_deg=dip_spread,
        n_static=n_static,
        norm_assumed=assumed,
        reference=ref_text,
        direction_rms_deg=direction,
        heading_rms_deg=h_rms,
        heading_max_deg=h_max,
        reference_heading_deg_rms=ref_pred,
        checks=checks,
        warnings=warnings,
    )


def _against_fit(cal, rec, usable, raw, out, accel, inclination_deg):
    """(description, direction RMS, heading RMS, heading max, the fit's predicted heading RMS) against ironcal's
    fit of the same samples."""
    try:
        ref = calibrate(rec, inclination_deg=inclination_deg)
    except CalibrationError as exc:
        return f"none: ironcal cannot fit these samples ({exc.message})", None, None, None, None
    if ref.extra.get("horizontal_only"):
        return "none: the recording is a level turn (ironcal's fit is horizontal only)", None, None, None, None
    mine = ref.apply(rec.mag[usable])
    a = out / np.linalg.norm(out, axis=1, keepdims=True)
    b = mine / np.linalg.norm(mine, axis=1, keepdims=True)
    q, _ = Rotation.align_vectors(b, a)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", q.apply(a), b), -1.0, 1.0)))
    direction = float(np.sqrt(np.mean(angle**2)))
    text = f"ironcal fit --method auto of the same {len(raw)} samples ({ref.extra.get('model', '?')} model)"
    predicted = (ref.extra.get("uncertainty") or {}).get("heading_deg_rms")
    if predicted is not None:
        text += f", its own predicted heading error {predicted:.2f} deg RMS"
    if accel is None:
        return text, direction, None, None, predicted
    ha, hb = tilt_compensated(out, accel), tilt_compensated(mine, accel)
    ok = np.abs(ha.pitch_deg) < GIMBAL_PITCH_DEG
    diff = np.abs(angle_difference_deg(ha.magnetic_deg, hb.magnetic_deg))[ok]
    if not len(diff) or not math.isfinite(float(diff.max())):
        return text, direction, None, None, predicted
    return text, direction, float(np.sqrt(np.mean(diff**2))), float(diff.max()), predicted
