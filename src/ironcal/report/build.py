"""From a recording and its calibration to the report's content: the figures and the summary numbers.

No I/O here: :func:`build_report` returns a :class:`Report` (matplotlib figures and a JSON-ready
summary); :mod:`ironcal.report.output` renders and writes it.
"""

from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure

from ironcal.calibration import Calibration
from ironcal.coverage import calibration_coverage
from ironcal.errors import InputError
from ironcal.filtering import design_lowpass, filter_recording, recording_rate_hz, timing_irregularity
from ironcal.frames import calibrated_accel, parse_axis_map
from ironcal.heading import tilt_compensated
from ironcal.noise import dynamic_analysis, recommend_filter, static_noise
from ironcal.recording import Recording
from ironcal.report import figures as F
from ironcal.report.flight import add_flight_part
from ironcal.units import MAG_UNITS_UT

FORMAT = "ironcal-report"
VERSION = 1
#: Fewest samples of a still recording for the static analysis (an Allan deviation needs a few octaves).
MIN_STILL_SAMPLES = 16


@dataclass
class Report:
    """``figures``: (name, caption, Figure) in page order; ``summary``: the JSON-ready numbers; ``points``:
    the raw samples (k, 3) the 3-D figures draw, in the calibration's input units (for the interactive page)."""

    figures: list = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    points: np.ndarray | None = None

    def add(self, name: str, caption: str, fig: Figure) -> None:
        self.figures.append((name, caption, fig))


def mag_in(rec: Recording, units: str) -> np.ndarray:
    """``rec.mag`` (N, 3) converted to ``units`` (the calibration's input units)."""
    if rec.mag_units == units:
        return rec.mag
    have, want = MAG_UNITS_UT[rec.mag_units], MAG_UNITS_UT[units]
    if have is None or want is None:
        raise InputError(
            f"the recording is in {rec.mag_units} but the calibration expects {units}",
            where=rec.source,
            hint="pass --units to say what the recording holds, or use the "
            "calibration made from data in the same units",
        )
    return rec.mag * (have / want)


def calibration_outliers(cal: Calibration, n: int) -> np.ndarray:
    """Row indices (k,) of the samples the calibration lists as outliers: its ``"outliers"`` key, a
    list of 0-based rows of the fitted recording or an object with such a list under ``"indices"``."""
    listed = cal.extra.get("outliers")
    if isinstance(listed, dict):
        listed = listed.get("indices")
    if not isinstance(listed, list):
        return np.zeros(0, dtype=int)
    idx = np.array([i for i in listed if isinstance(i, int) and 0 <= i < n], dtype=int)
    return np.unique(idx)


def used_by_fit(rec: Recording, cal: Calibration, usable: np.ndarray) -> np.ndarray:
    """Mask (N,) of the samples the calibration's fit used: not overflowed and, when the calibration was
    fitted to a recording of this length, not among the outliers it lists."""
    used = usable.copy()
    fitted_rows = cal.extra.get("source", {}).get("n_rows") if isinstance(cal.extra.get("source"), dict) else None
    if fitted_rows in (None, len(rec)):
        used[calibration_outliers(cal, len(rec))] = False
    return used


def _flags(rec: Recording, cal: Calibration, notes: list) -> dict:
    """Samples to mark: the calibration's outliers (only if it was fitted to a recording of this length)
    and overflowed samples."""
    flags = {}
    outliers = calibration_outliers(cal, len(rec))
    fitted_rows = cal.extra.get("source", {}).get("n_rows") if isinstance(cal.extra.get("source"), dict) else None
    if len(outliers) and fitted_rows not in (None, len(rec)):
        notes.append(
            f"the calibration lists outliers of a recording of {fitted_rows} rows, this one has {len(rec)}: "
            "they are not marked"
        )
    elif len(outliers):
        flags["outliers (listed by the calibration)"] = outliers
    if rec.overflow is not None and rec.overflow.any():
        flags["overflow (HOFL, not used)"] = np.flatnonzero(rec.overflow)
    return flags


def _true_heading(truth, rec: Recording) -> np.ndarray | None:
    """Reference heading (N,) deg: the simulated true body field with the recording's accelerometer,
    i.e. what a perfect magnetometer calibration would give."""
    body = getattr(truth, "field_body_uT", None)
    if body is None or rec.accel is None or len(body) != len(rec):
        return None
    return tilt_compensated(body, rec.accel).magnetic_deg


def _raw_in_accel_axes(raw: np.ndarray, cal: Calibration) -> np.ndarray:
    """Raw samples in the accelerometer's axes, for the uncalibrated heading: through the axis map
    the calibration applies (its ``"axes"`` key, e.g. ``"x=+y,y=+x,z=-z"``), else unchanged."""
    axes = cal.extra.get("axes")
    return raw @ parse_axis_map(axes, where=None).T if isinstance(axes, str) else raw


def _calibration_summary(cal: Calibration) -> dict:
    doc = cal.to_dict()
    doc.pop("created", None)
    return doc


def build_report(
    rec: Recording,
    cal: Calibration,
    static: Recording | None = None,
    truth=None,
    rate_hz: float | None = None,
    motion_bandwidth_hz: float = 5.0,
) -> Report:
    """Figures and numbers for ``rec`` calibrated by ``cal``; ``static`` a still recording of the same
    sensor (static analysis); ``truth`` a simulator :class:`~ironcal.sim.Truth` (heading error against
    it); ``rate_hz`` the sample rate (Hz) of recordings without a time column. Extreme samples
    (:mod:`ironcal.fit.extreme`) are left out of every figure and number, with a note saying which."""
    from ironcal.fit.extreme import extreme_samples

    report = Report()
    true_h = _true_heading(truth, rec)
    extreme = extreme_samples(rec.mag, rec.mag_units, rec.overflow, rec.source)
    left_out = [extreme.warning(rec.line_numbers, "every figure and number")] if extreme.count else []
    if extreme.count:
        rec = rec.subset(~extreme.mask)
        true_h = None if true_h is None else true_h[~extreme.mask]
    raw = mag_in(rec, cal.input_units)
    cal_v = cal.apply(raw)
    accel = None if rec.accel is None else calibrated_accel(cal, rec.accel)
    inp, outp, norm = cal.input_units, cal.output_units, cal.field_norm
    notes = [
        f"scatter plots draw at most {F.MAX_SCATTER_3D} (3-D) or {F.MAX_SCATTER_MAP} (maps) evenly spaced "
        "samples; line plots and histograms use every sample"
    ] + left_out
    flags = _flags(rec, cal, notes)
    usable = np.ones(len(rec), bool) if rec.overflow is None else ~rec.overflow
    every = bool(usable.all())
    if len(rec) and not np.any(rec.mag[usable]):
        raise InputError(
            f"the magnetometer reads zero on all three axes in every one of its {int(usable.sum())} usable "
            "samples: it measured no field, so there is nothing to report",
            where=rec.source,
            hint="a sensor that did not answer (a failed bus read, a chip not powered or not started): check the "
            "wiring and record again",
        )

    def used(a: np.ndarray) -> np.ndarray:
        """The rows of ``a`` that are usable samples (no copy when all are)."""
        return a if every else a[usable]

    field_label = cal.extra.get("field", {}).get("source", "calibration")
    if cal.extra.get("horizontal_only"):
        notes.append(
            "horizontal-only calibration (a level turn): the vertical component is not calibrated, so the "
            "sphere, |B| and residual figures show the full vector, and the heading holds only while the "
            "device is level as recorded"
        )

    horizontal = bool(cal.extra.get("horizontal_only"))
    report.add(
        "ellipsoid",
        "Raw samples and the fitted ellipse c + F M⁻¹(cos t, sin t, 0): a level turn determines no vertical scale."
        if horizontal
        else "Raw samples and the fitted ellipsoid (v − c)ᵀA(v − c) = 1, A = MᵀM / F².",
        F.ellipsoid_figure(raw, cal.offset, cal.matrix, norm, inp, flags, horizontal),
    )
    report.add(
        "sphere",
        f"Calibrated samples and the sphere of radius F = {norm:.4g} {outp}.",
        F.sphere_figure(cal_v, norm, outp, flags),
    )
    report.add(
        "norm_histogram",
        "|B| before and after calibration; F marked.",
        F.norm_histogram_figure(used(raw), used(cal_v), inp, outp, norm, field_label),
    )
    report.add(
        "time_series",
        "Each axis of the recording before and after calibration.",
        F.time_series_figure(rec.t, raw, cal_v, inp, outp, "Dynamic recording: each axis before and after"),
    )
    cov = calibration_coverage(cal_v, used_by_fit(rec, cal, usable))
    report.add(
        "coverage",
        "Coverage of the sphere by the calibrated field directions (equal-area cells of "
        "ironcal.coverage); hatched cells hold no sample.",
        F.coverage_figure(cov.cells, cov.counts, int(usable.sum())),
    )
    report.add(
        "residual_map",
        "Residual |B| − F against the direction of the calibrated field in the sensor frame.",
        F.residual_map_figure(cal_v, norm, outp, flags),
    )
    if accel is not None:
        drawn = F.subsample(len(rec), F.MAX_SCATTER_MAP)
        notes.append(
            "headings and dip angles are tilt-compensated (ironcal.heading) with the recording's "
            "accelerometer as the calibration uses it (its accelerometer calibration, if it has one); the "
            "dip angle's mean and spread are over the quasi-static samples, the same figure as the fit's "
            "'dip angle spread' check and `ironcal heading`; the raw heading takes the magnetometer in "
            + (
                "the accelerometer's axes through the calibration's axis map"
                if isinstance(cal.extra.get("axes"), str)
                else "the accelerometer's axes as recorded"
            )
        )
        report.add(
            "heading",
            "Tilt-compensated heading: change made by the calibration"
            + (", and error against the simulated truth." if true_h is not None else "."),
            F.heading_figure(  # the headings of the samples drawn only; the statistics below use every sample
                tilt_compensated(cal_v[drawn], accel[drawn]).magnetic_deg,
                tilt_compensated(_raw_in_accel_axes(raw[drawn], cal), accel[drawn]).magnetic_deg,
                None if true_h is None else true_h[drawn],
                n_total=len(rec),
            ),
        )
    else:
        notes.append("no accelerometer in the recording: no heading figure")

    gyro = rec.gyro_dps()
    dynamic = dynamic_analysis(
        used(_raw_in_accel_axes(raw, cal)),
        used(cal_v),
        inp,
        outp,
        None if accel is None else used(accel),
        None if true_h is None else used(true_h),
        gyro_dps=None if gyro is None else used(gyro),
    )
    flight = add_flight_part(report, rec, cal, raw, notes)
    summary = {
        "format": FORMAT,
        "version": VERSION,
        "recording": _recording_summary(rec, rate_hz, notes),
        "calibration": _calibration_summary(cal),
        "dynamic": dynamic,
        "coverage": {"fraction": cov.fraction, "n_cells": int(cov.cells.n_cells), "empty_cells": int(len(cov.empty))},
        "flagged": {label: int(len(idx)) for label, idx in flags.items()},
    }
    if truth is not None and hasattr(truth, "field_norm_uT"):
        summary["truth"] = {"field_norm_uT": truth.field_norm_uT, "seed": getattr(truth, "seed", None)}
    if flight is not None:
        summary["flight"] = flight
    if static is not None:
        summary["static"] = _static_part(report, static, cal, rate_hz, motion_bandwidth_hz)
    summary["notes"] = notes
    summary["figures"] = [{"name": n, "file": f"{n}.png", "caption": c} for n, c, _ in report.figures]
    report.summary = summary
    report.points = raw[F.subsample(len(raw), F.MAX_SCATTER_3D)]
    return report


def _recording_summary(rec: Recording, rate_hz: float | None, notes: list) -> dict:
    """The session's facts; its rate is informative only, so times that do not increase become a note."""
    try:
        rate = recording_rate_hz(rec, rate_hz) if (rec.t is not None or rate_hz is not None) else None
    except InputError as exc:
        rate = None
        notes.append(f"sample rate unknown: {exc}")
    return {
        "source": rec.source,
        "n_samples": len(rec),
        "units": rec.mag_units,
        "rate_hz": rate,
        "timing_irregularity": timing_irregularity(rec.t),
        "accelerometer": rec.accel is not None,
        "overflow_samples": int(rec.overflow.sum()) if rec.overflow is not None else 0,
    }


def _static_part(report: Report, static: Recording, cal: Calibration, rate_hz, bandwidth) -> dict:
    if len(static) < MIN_STILL_SAMPLES:
        raise InputError(
            f"{len(static)} samples are too few for the static analysis (need at least {MIN_STILL_SAMPLES})",
            where=static.source,
        )
    raw = mag_in(static, cal.input_units)
    cal_v = cal.apply(raw)
    rate = recording_rate_hz(static, rate_hz)
    noise_raw = static_noise(raw, rate, cal.input_units, where=static.source, line_numbers=static.line_numbers)
    noise_cal = static_noise(
        cal_v, rate, cal.output_units, where=static.source
    )  # LSB only if the calibration keeps the grid
    recommended = recommend_filter(noise_cal, bandwidth)
    filtered, label, caption = None, "", "The still recording: each axis before and after calibration."
    if recommended["cutoff_hz"] is not None:
        lp = design_lowpass(recommended["cutoff_hz"], rate)
        if len(static) >= lp.min_samples:
            filtered = cal.apply(mag_in(filter_recording(static, lp), cal.input_units))
            recommended["measured_std_after"] = filtered.std(axis=0).tolist()
            recommended["measured_std_before"] = cal_v.std(axis=0).tolist()
            label = f"low-pass {lp.cutoff_hz:g} Hz"
            caption = caption[:-1] + f", and after the recommended {lp.cutoff_hz:g} Hz low-pass (black)."
    report.add(
        "static_time_series",
        caption,
        F.time_series_figure(
            static.t,
            raw,
            cal_v,
            cal.input_units,
            cal.output_units,
            "Static recording: each axis before and after",
            filtered,
            label,
        ),
    )
    report.add(
        "allan",
        "Allan deviation of the still recording (calibrated), with the white-noise line and "
        "the bias-instability point of each axis.",
        F.allan_figure(noise_cal),
    )
    dyn = dynamic_analysis(
        _raw_in_accel_axes(raw, cal), cal_v, cal.input_units, cal.output_units, static.accel, still=True
    )
    return {
        "source": static.source,
        "noise_raw": noise_raw.to_dict(),
        "noise_calibrated": noise_cal.to_dict(),
        "recommended_filter": recommended,
        "analysis": dyn,
        "timing_irregularity": timing_irregularity(static.t),
    }
