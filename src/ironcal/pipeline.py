"""The data path of ``ironcal fit``: samples → local field → axes → fit → frames → checks → Calibration.

:func:`calibrate` is the library's entry point and what ``ironcal fit`` calls: it takes a
:class:`~ironcal.recording.Recording` (or a bare (N, 3) array), the choices of :class:`FitOptions`,
and returns a :class:`~ironcal.calibration.Calibration`. Nothing here reads or writes files.

Methods: ``paper`` is the seed paper's algebraic fit, exactly (:mod:`ironcal.fit.merayo`);
``li-griffiths`` the ellipsoid-specific fit; ``ml`` the robust maximum-likelihood fit of the model
asked for; ``auto`` (the default) the same with the model the data support, the accelerometer when
it agrees, and the horizontal calibration of a level turn (:mod:`ironcal.fit.auto`). Every method
but ``paper`` writes ``"quality"``, ``"warnings"`` and ``"uncertainty"`` into the file.

The steps, in order:

1. the local field: F and I given, or from the field model at a place and date (:func:`local_field`);
2. the accelerometer: calibrated first when asked (``accel_cal``), then taken into the magnetometer's
   axes through the axis map (given, or detected by ``auto`` when unambiguous, :func:`choose_axes`);
3. the magnetometer fit (:func:`fit_recording`), scaled to F, with its checks;
4. the output frame: the axis map and, with ``align="accel"``, the alignment to the accelerometer
   folded into the matrix (:mod:`ironcal.frames`);
5. the dip-angle spread of the result, the one definition every command reports
   (:func:`ironcal.frames.dip_statistics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from ironcal import frames
from ironcal.calibration import Calibration
from ironcal.coverage import calibration_coverage
from ironcal.errors import CalibrationError, InputError, mention
from ironcal.fit.auto import fit_auto
from ironcal.fit.choices import (
    ACCEL_MODELS,
    ALIGNMENTS,
    METHODS,
    MODELS,
    MOTOR_MODELS,
    NOISE_MODELS,
    ROBUST_LOSSES,
    SOLVERS,
    WEIGHTS,
)
from ironcal.fit.extreme import Extreme, usable_samples
from ironcal.fit.failures import numerical_failures
from ironcal.fit.merayo import fit_paper, paper_u
from ironcal.recording import Recording
from ironcal.vectors import length_stats

if TYPE_CHECKING:  # the field model (ironcal.geomag) loads only when a place is given
    from ironcal.geomag import DateLike, FieldElements, Place

#: ``auto`` applies an axis map it detected itself when the runner-up map's dip spread is at least this
#: many times the winner's (``ironcal axes detect`` prints the ratio); below, it only warns.
AUTO_AXES_MIN_RATIO = 3.0


@dataclass(frozen=True)
class FitOptions:
    """Every choice of a fit (the options of ``ironcal fit``), validated by :meth:`validate`.

    ``field_ut`` the local field magnitude (µT; the output is then in µT); ``inclination_deg`` the
    local inclination (degrees, positive down); ``place``/``date``/``field_model`` the field model's
    F and I at a place (an explicit ``field_ut`` or ``inclination_deg`` wins). ``axes`` an axis map
    from the magnetometer to the accelerometer (``"mpu9250"`` or ``"x=+y,y=+x,z=-z"``; see
    :mod:`ironcal.frames`); ``align="accel"`` folds in the small rotation between the two sensors;
    ``accel_cal`` calibrates the accelerometer first (``"six"`` or ``"ellipsoid"``). ``weights``
    ``"density"`` counts over-sampled orientations as one pose; ``use_accel=False`` ignores the
    accelerometer. ``solver`` applies to ``method="paper"``, ``model``/``loss``/``noise_model``/``weights``
    to the others (see :func:`ironcal.fit.auto.fit_auto`).
    """

    method: str = "auto"
    model: str = "auto"
    solver: str = "svd"
    loss: str = "huber"
    noise_model: str = "field"
    weights: str = "none"
    use_accel: bool = True
    field_ut: float | None = None
    inclination_deg: float | None = None
    place: Place | None = None
    date: DateLike = None
    field_model: str = "wmm"
    axes: str | None = None
    align: str | None = None
    accel_cal: str | None = None
    motor: str = "auto"

    def validate(self) -> FitOptions:
        """Return self, or raise :class:`InputError` naming the first bad parameter."""
        for name, choices in (
            ("method", METHODS),
            ("model", MODELS),
            ("solver", SOLVERS),
            ("loss", ROBUST_LOSSES),
            ("noise_model", NOISE_MODELS),
            ("weights", WEIGHTS),
            ("motor", MOTOR_MODELS),
        ):
            _choice(name, getattr(self, name), choices)
        if self.align is not None:
            _choice("align", self.align, ALIGNMENTS)
        if self.accel_cal is not None:
            _choice("accel_cal", self.accel_cal, ACCEL_MODELS)
        if self.field_ut is not None and not (_finite(self.field_ut) and self.field_ut > 0):
            raise InputError(
                f"the field magnitude must be a positive number of µT, not {self.field_ut}", param="field_ut"
            )
        if self.inclination_deg is not None and not (
            _finite(self.inclination_deg) and -90.0 <= self.inclination_deg <= 90.0
        ):
            raise InputError(
                f"the inclination must be between -90 and 90 degrees, not {self.inclination_deg}",
                param="inclination_deg",
                hint="positive when the field points down (northern hemisphere)",
            )
        if self.place is not None and not isinstance(self.place, _geomag().Place):
            raise InputError(f"place must be an ironcal.Place, not {type(self.place).__name__}", param="place")
        if self.axes is not None:
            frames.parse_axis_map(self.axes, where=None)
        if self.date is not None:
            _geomag().to_datetime(self.date)  # a date that does not parse fails here, before any work
        return self


def _geomag():
    from ironcal import geomag

    return geomag


def _finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _choice(name: str, value, choices) -> None:
    if value not in choices:
        raise InputError(f"unknown {name} {value!r}", param=name, hint=f"use one of {', '.join(choices)}")


@dataclass(frozen=True)
class LocalField:
    """F (µT) and I (degrees, positive down) for the fit, each None when unknown, and the field model's
    elements when a place was given."""

    field_ut: float | None
    inclination_deg: float | None
    elements: FieldElements | None = None


def local_field(options: FitOptions) -> LocalField:
    """The local field of ``options``: the explicit values win over the field model's at the place."""
    if options.place is None:
        return LocalField(options.field_ut, options.inclination_deg)
    elements = _geomag().field_at(options.place, options.date, options.field_model)
    return LocalField(
        elements.total_nT / 1000.0 if options.field_ut is None else options.field_ut,
        elements.inclination_deg if options.inclination_deg is None else options.inclination_deg,
        elements,
    )


def as_recording(data, *, mag_units: str | None = None, accel=None) -> Recording:
    """A :class:`Recording` from ``data``: a Recording (``accel`` (N, 3) replaces its accelerometer), or
    magnetometer samples (N, 3) in ``mag_units`` (default counts) with an optional ``accel`` (N, 3)."""
    from ironcal.units import mag_unit

    if isinstance(data, Recording):
        if mag_units is not None and mag_unit(mag_units, where=None) != data.mag_units:
            raise InputError(
                f"the recording is in {data.mag_units}, not {mag_units}",
                param="mag_units",
                hint="read the recording with the right units instead (read_recording(..., mag_units=...))",
            )
        if accel is None:
            return data
        return _checked(lambda: replace(data, accel=accel), "accel")
    units = mag_unit(mag_units, where=None) if mag_units is not None else "counts"
    mag = np.asarray(data, dtype=float) if not isinstance(data, np.ndarray) else data
    if mag.ndim != 2 or mag.shape[1:] != (3,):
        raise InputError(f"the magnetometer samples must have shape (N, 3), not {mag.shape}", param="data")
    if not np.all(np.isfinite(mag)):
        row = int(np.flatnonzero(~np.all(np.isfinite(mag), axis=1))[0])
        raise InputError(f"sample {row} is not finite", param="data", hint="remove the samples holding NaN or inf")
    if accel is not None and not np.all(np.isfinite(np.asarray(accel, dtype=float))):
        raise InputError("the accelerometer samples must be finite", param="accel")
    return _checked(lambda: Recording(mag=mag, mag_units=units, accel=accel), "accel")


def _checked(make, param: str) -> Recording:
    try:
        return make()
    except ValueError as exc:
        raise InputError(str(exc), param=param) from None


@numerical_failures
def calibrate(
    data,
    *,
    mag_units: str | None = None,
    accel=None,
    options: FitOptions | None = None,
    **choices,
) -> Calibration:
    """Fit a calibration to ``data``, exactly as ``ironcal fit`` does.

    ``data`` a :class:`Recording` or magnetometer samples (N, 3) in ``mag_units`` (default counts);
    ``accel`` (N, 3) specific force of the same rows (any unit; g is usual). The choices are the
    fields of :class:`FitOptions`, given as keywords (``method="paper"``, ``field_ut=40.4``,
    ``place=Place(33.97, -6.89, 75)``, ``date="2026-12-12"``) or as ``options``. Returns the
    calibration (``calibrated = matrix · (raw − offset)``); raises :class:`CalibrationError` (exit
    code 3 on the command line) with the reason and what to do when the data cannot support it, and
    :class:`InputError` for a bad choice.
    """
    options = replace(options or FitOptions(), **choices) if choices else (options or FitOptions())
    options.validate()
    rec = as_recording(data, mag_units=mag_units, accel=accel)
    if options.method == "reference" or (options.method == "auto" and rec.attitude is not None):
        reference = _reference(rec, options)
        if reference is not None:
            return reference
    field = local_field(options)
    usable, extreme = usable_samples(rec.mag, rec.mag_units, rec.overflow, rec.source)
    raw_accel = rec.accel if options.use_accel or options.align or options.accel_cal else None
    if (options.align or options.accel_cal) and raw_accel is None:
        raise InputError(
            f"the recording has no accelerometer columns (ax ay az), which "
            f"{'{param:align}' if options.align else '{param:accel_cal}'} needs",
            where=rec.source,
            hint="record with the accelerometer, or give its samples of the same run ({param:accel})",
        )
    accel_cal = None
    if raw_accel is not None and options.accel_cal is not None:
        accel_cal = frames.calibrate_accelerometer(raw_accel[usable], options.accel_cal)
    accel = None if raw_accel is None else frames.apply_accel_calibration(raw_accel, accel_cal)
    axis_map, notes = choose_axes(rec, accel, usable, options, field.inclination_deg)
    fit_accel = None if accel is None or not options.use_accel else accel if axis_map is None else accel @ axis_map
    cal = fit_recording(
        replace(rec, accel=fit_accel),
        options,
        field_ut=field.field_ut,
        inclination_deg=field.inclination_deg,
        axis_map=axis_map,
        accel_present=rec.accel is not None,
        extreme=extreme,
    )
    if field.elements is not None:
        cal.extra["field"] = {
            **field.elements.to_calibration_field(),
            "norm": cal.field_norm,
            "units": cal.output_units,
            "used": {"field_uT": field.field_ut, "inclination_deg": field.inclination_deg},
        }
    if axis_map is not None:
        cal = frames.with_axis_map(cal, axis_map)
    if accel is None:
        return _checked_result(_final_checks(_with_notes(cal, notes), rec, usable), rec)
    if accel_cal is not None and options.accel_cal is not None:
        cal = frames.with_accel_calibration(cal, options.accel_cal, *accel_cal)
    gyro = rec.gyro_dps()
    static = frames.quasi_static(accel, gyro) & usable
    aligned_by_fit = "rotation_to_accel_frame" in cal.extra.get("details", {})
    if options.align == "accel" and not aligned_by_fit:
        alignment = frames.estimate_alignment(
            cal.apply(rec.mag), accel, inclination_deg=field.inclination_deg, use=static
        )
        cal = frames.with_alignment(cal, alignment)
    cal = _final_checks(_with_notes(cal, notes), rec, usable)
    _dip_check(cal, rec.mag, accel, static, axes_given=options.axes is not None)
    return _checked_result(cal, rec)


def _checked_result(cal: Calibration, rec: Recording) -> Calibration:
    """``cal`` after the checks a calibration file gets when read: a numerical failure is a CalibrationError."""
    cal.checked(rec.source)
    return cal


def _final_checks(cal: Calibration, rec: Recording, usable: np.ndarray) -> Calibration:
    """The coverage check computed on the final calibration's output axes (after the axis map and the
    alignment), so that it is the figure ``ironcal report`` draws (:func:`ironcal.coverage.calibration_coverage`)."""
    quality = cal.extra.get("quality")
    entry = next((q for q in quality or [] if q.get("check") == "coverage"), None)
    if entry is None:
        return cal
    used = usable.copy()
    used[cal.extra.get("outliers", {}).get("indices", [])] = False
    covered = calibration_coverage(cal.apply(rec.mag), used)
    entry["value"] = covered.fraction
    entry["passed"] = bool(covered.fraction >= entry["threshold"])
    return cal


def _reference(rec: Recording, options: FitOptions) -> Calibration | None:
    """The reference-vector fit of a vehicle's recording (attitude and place known), or None when ``auto``
    lacks the place (the sphere fit then runs, and says why)."""
    from ironcal.calibrate_reference import calibrate_reference, reference_field

    geomag = _geomag()
    given = None if options.place is None else geomag.field_at(options.place, options.date, options.field_model)
    date = None if options.date is None else geomag.to_datetime(options.date)
    field, note = reference_field(rec, given, date, options.field_model)
    if field is None and options.method == "auto":
        return None
    return calibrate_reference(
        rec, field, motor=options.motor, loss=options.loss, density=options.weights == "density", field_note=note
    )


def choose_axes(
    rec: Recording, accel: np.ndarray | None, usable: np.ndarray, options: FitOptions, inclination_deg: float | None
) -> tuple[np.ndarray | None, list[str]]:
    """The axis map for the fit (None: the accelerometer's axes are the magnetometer's) and notes.

    A given map is used as it is. Otherwise ``auto`` with an accelerometer detects the map
    (:func:`ironcal.frames.detect_axes`) and uses it when it is unambiguous (confidence ratio at
    least :data:`AUTO_AXES_MIN_RATIO`) and not a mirror; an ambiguous or mirrored result only
    gives a note.
    """
    if options.axes is not None:
        return frames.parse_axis_map(options.axes, where=None), []
    if rec.axis_map is not None and accel is not None:
        matrix = frames.parse_axis_map(rec.axis_map, where=rec.source)
        return matrix, [
            f"axes: the recording declares its accelerometer's axes ({rec.axis_map}: "
            f"{frames.format_axis_map(matrix)}, the sensor's package), so the output is in them; give the axis "
            "map to choose another"
        ]
    if accel is None or not options.use_accel or options.method != "auto":
        return None, []
    try:
        found = frames.detect_axis_map_in(
            rec.mag, accel, usable=usable, gyro_dps=rec.gyro_dps(), inclination_deg=inclination_deg
        )
    except CalibrationError:
        return None, []
    if np.array_equal(found.matrix, np.eye(3)):
        return None, []
    text = frames.format_axis_map(found.matrix)
    if found.mirror:
        return None, [
            f"the accelerometer's axes fit the magnetometer's best through the mirror {text}: the code that "
            "reads the sensor has the sign of an axis wrong; fix it there (see `ironcal axes detect`)"
        ]
    if found.ratio < AUTO_AXES_MIN_RATIO:
        return None, [
            f"the accelerometer's axes seem to differ from the magnetometer's ({text} fits best, but only "
            f"{found.ratio:.1f}x better than {frames.format_axis_map(found.runner_up)}; "
            f"{AUTO_AXES_MIN_RATIO:g}x is needed to apply it unasked): check with `ironcal axes detect` and "
            "give the axis map"
        ]
    name = frames.map_name(found.matrix)
    return found.matrix, [
        f"axes: the accelerometer's axes differ from the magnetometer's; the detected map {text}"
        + (f" ({name})" if name else "")
        + f" was applied (dip spread {found.spread_deg:.2f} deg, {found.ratio:.1f}x better than the next map): "
        "the output is in the accelerometer's axes; give the axis map to choose another"
    ]


def _with_notes(cal: Calibration, notes: list[str]) -> Calibration:
    if notes:
        cal.extra["warnings"] = [*notes, *cal.extra.get("warnings", [])]
    return cal


def _dip_check(cal: Calibration, mag: np.ndarray, accel: np.ndarray, static: np.ndarray, *, axes_given: bool) -> None:
    """The quality check "dip angle spread" of the final calibration: the definition of
    :func:`ironcal.frames.dip_statistics` that ``heading`` and ``report`` print too, with a warning
    beyond :data:`ironcal.frames.DIP_SPREAD_WARNING_DEG` (the two sensors' axes disagree)."""
    dip = frames.dip_statistics(cal.apply(mag), accel, static)
    quality = cal.extra.get("quality")
    if dip is None or quality is None:
        return
    limit = frames.DIP_SPREAD_WARNING_DEG
    passed = dip.spread_deg <= limit
    quality.append(
        {
            "check": "dip angle spread",
            "value": dip.spread_deg,
            "threshold": limit,
            "unit": f"deg, std over {dip.n_samples} quasi-static samples (calibrated field, accelerometer as used)",
            "passed": passed,
        }
    )
    cal.extra.setdefault("details", {})["dip_deg"] = dip.mean_deg
    if not passed:
        cal.extra.setdefault("warnings", []).append(
            f"the dip angle varies by {dip.spread_deg:.1f}° (std over the quasi-static samples, above {limit:g}°): "
            "the calibrated field's axes are not the accelerometer's, so a tilt-compensated heading will be wrong; "
            + (
                "check the axis map given with `ironcal axes detect`"
                if axes_given
                else f"find the axis map with `ironcal axes detect` and give it ({mention('axes')})"
            )
        )


def fit_recording(
    rec: Recording,
    options: FitOptions,
    *,
    field_ut: float | None,
    inclination_deg: float | None,
    axis_map: np.ndarray | None = None,
    accel_present: bool = False,
    extreme: Extreme | None = None,
) -> Calibration:
    """Step 3: fit ``rec.mag`` with ``options`` and scale it to ``field_ut`` (µT) when known.

    ``rec.accel`` is the accelerometer in the magnetometer's axes (or None); ``inclination_deg``
    feeds its dip residual and the heading figure of the uncertainty. Samples flagged as overflowed
    are left out. With ``field_ut`` the output is in µT and its sphere has that radius; without it,
    the output stays in the input units and the radius is the fitted ellipsoid's equal-volume radius.
    Samples no magnetometer gives (``extreme``, found here when not given: :mod:`ironcal.fit.extreme`) are
    left out too, counted in ``"n_rejected"``, listed among the ``"outliers"`` and named in a warning.
    """
    if extreme is None:
        usable, extreme = usable_samples(rec.mag, rec.mag_units, rec.overflow, rec.source)
    else:
        usable = ~extreme.mask if rec.overflow is None else ~extreme.mask & ~rec.overflow
    mag = rec.mag if usable.all() else rec.mag[usable]
    if options.method == "paper":
        return _with_extreme(_paper(rec, mag, usable, field_ut, options.solver), rec, extreme)
    sin_incl = None if inclination_deg is None else math.sin(math.radians(inclination_deg))
    accel = rec.accel[usable] if rec.accel is not None else None
    try:
        result = fit_auto(
            mag,
            method=options.method,
            model=options.model,
            accel=accel,
            sin_incl=sin_incl,
            loss=options.loss,
            density=options.weights == "density",
            noise=options.noise_model,
            accel_axes=None if axis_map is None else frames.format_axis_map(axis_map),
            accel_present=accel_present,
        )
    except CalibrationError as exc:
        exc.where = exc.where or rec.source
        if rec.attitude is not None and options.method == "auto":
            exc.message = "without the place for the reference fit, a sphere fit was tried: " + exc.message
            exc.hint = (
                exc.hint or ""
            ) + "; or give the place and date ({param:place}, {param:date}) for the reference fit"
        raise
    warnings = list(result.warnings)
    if rec.attitude is not None or rec.metadata.get("format"):
        warnings.insert(
            0,
            "a sphere fit was made: the reference fit (mounting and motor compensation) needs the vehicle's attitude "
            "and its place ("
            + (
                f"no position: give the place and date ({mention('place')}, {mention('date')})"
                if rec.attitude is not None
                else "no attitude in the log"
            )
            + ")",
        )
    if result.horizontal_only:
        if field_ut is not None and inclination_deg is not None:
            field_norm, output_units = field_ut * math.cos(math.radians(inclination_deg)), "uT"
            field_source = "horizontal field F·cos I from the field and the inclination"
        else:
            field_norm, output_units, field_source = result.radius, rec.mag_units, "fitted ellipse (horizontal)"
            if field_ut is not None:
                warnings.append(
                    "a level-turn calibration needs the inclination as well as the field to be scaled to "
                    "µT (its circle is the horizontal field F·cos I); the output stays in the input units"
                )
    elif field_ut is None:
        field_norm, output_units, field_source = result.radius, rec.mag_units, "fitted ellipsoid"
    else:
        field_norm, output_units, field_source = field_ut, "uT", "given"
    uncertainty = dict(result.uncertainty)
    relative = uncertainty.pop("field_relative_rms", None)
    if relative is not None:
        uncertainty["field_rms"] = relative * field_norm
        uncertainty["field_rms_units"] = output_units
    uncertainty["heading_units"] = "deg"
    uncertainty["noise_sigma_units"] = rec.mag_units
    fitted_rotation = "rotation_to_accel_frame" in result.details
    cal = Calibration(
        offset=result.offset,
        matrix=field_norm * result.unit_matrix,
        field_norm=field_norm,
        input_units=rec.mag_units,
        output_units=output_units,
        method=result.method if options.method != "li-griffiths" else "li-griffiths",
        n_samples=int(result.n_used),
        residuals={},
        extra={
            "model": result.model,
            "horizontal_only": result.horizontal_only,
            "details": {
                **result.details,
                "loss": options.loss,
                "noise_model": options.noise_model,
                "inclination_given_deg": inclination_deg,
            },
            "field": {"source": field_source, "norm": field_norm, "units": output_units},
            "n_rejected": {
                "overflow": 0 if rec.overflow is None else int(rec.overflow.sum()),
                **({"outliers": int(len(mag) - result.n_used)} if len(mag) > result.n_used else {}),
            },
            **(
                {
                    "outliers": {
                        "indices": np.flatnonzero(usable)[result.outliers].tolist(),
                        "meaning": "0-based rows of the recording left out as gross outliers",
                    }
                }
                if len(result.outliers)
                else {}
            ),
            "frame": _frame(result, fitted_rotation),
            "quality": result.quality,
            "warnings": warnings,
            "uncertainty": uncertainty,
            "source": {"file": rec.source, "n_rows": len(rec)},
        },
    )
    cal.residuals = {
        "before": length_stats(mag, rec.mag_units),
        "after": length_stats(mag, output_units, cal.offset, cal.matrix),
    }
    return _with_extreme(cal, rec, extreme)


def _with_extreme(cal: Calibration, rec: Recording, extreme: Extreme) -> Calibration:
    """Record the extreme samples left out: their count, their rows among the outliers, a warning."""
    if not extreme.count:
        return cal
    cal.extra.setdefault("n_rejected", {})["extreme"] = extreme.count
    listed = cal.extra.get("outliers", {}).get("indices", [])
    cal.extra["outliers"] = {
        "indices": sorted({*listed, *np.flatnonzero(extreme.mask).tolist()}),
        "meaning": "0-based rows of the recording left out as gross outliers or extreme samples",
    }
    cal.extra["warnings"] = [*cal.extra.get("warnings", []), extreme.warning(rec.line_numbers)]
    return cal


def _frame(result, fitted_rotation: bool) -> str:
    """What the calibrated axes are, in words (the "frame" key)."""
    if fitted_rotation:
        align = result.uncertainty.get("alignment_deg_rms")
        return "accelerometer axes (rotation fitted from the dip angle" + (
            f", to {align:.2f} deg RMS: uncertainty.alignment_deg_rms)" if align is not None else ")"
        )
    if result.horizontal_only:
        d = result.details
        return (
            f"the level turn's axes: the sensor's axes turned by {d['turned_deg']:.1f} deg so that the turn's "
            f"axis (details.vertical_axis) is {d['output_vertical_axis']}; the two other axes calibrated in the "
            f"plane of the turn, vertical axis not calibrated (centred on the recording, in-plane gain)"
        )
    return (
        "magnetometer axes: a symmetric matrix adds no rotation, so the calibrated axes are the orthonormal "
        "axes nearest the raw ones; a misalignment of the sensor's axes is not observable without an "
        "accelerometer"
    )


def _paper(rec: Recording, mag: np.ndarray, usable: np.ndarray, field_ut, solver) -> Calibration:
    """The seed paper's fit, unchanged: offset, U scaled to the field, |B| before and after."""
    try:
        ellipsoid = fit_paper(mag, solver=solver)
    except CalibrationError as exc:
        exc.where = exc.where or rec.source
        raise
    u = paper_u(ellipsoid)
    if field_ut is None:
        field_norm, output_units, field_source = ellipsoid.mean_radius, rec.mag_units, "fitted ellipsoid"
    else:
        field_norm, output_units, field_source = field_ut, "uT", "given"
    cal = Calibration(
        offset=ellipsoid.centre,
        matrix=field_norm * u,
        field_norm=field_norm,
        input_units=rec.mag_units,
        output_units=output_units,
        method="paper",
        n_samples=int(len(mag)),
        residuals={},
        extra={
            "details": {
                "solver": solver,
                "paper_U": u.tolist(),
                "paper_U_units": f"1/{rec.mag_units}",
                "radii": ellipsoid.radii.tolist(),
                "radii_units": rec.mag_units,
            },
            "field": {"source": field_source, "norm": field_norm, "units": output_units},
            "n_rejected": {"overflow": 0 if rec.overflow is None else int(rec.overflow.sum())},
            "frame": "the paper's Cholesky frame (eq. 9): calibrated x along raw x, y in the raw x-y plane, "
            "a rotation away from the sensor's axes (ERRATA item 7)",
            "source": {"file": rec.source, "n_rows": len(rec)},
        },
    )
    cal.residuals = {
        "before": length_stats(mag, rec.mag_units),
        "after": length_stats(mag, output_units, cal.offset, cal.matrix),
    }
    return cal


#: The names of :class:`FitOptions`, for callers that map their own options onto it (the CLI, batches).
FIT_OPTION_NAMES = tuple(f.name for f in fields(FitOptions))
