"""Tilt-compensated compass: roll and pitch from the accelerometer, magnetic and true heading.

Conventions: the navigation frame is north-east-down (NED). The body frame is the sensor frame in
which the calibrated magnetometer and the accelerometer are expressed (the accelerometer's axes,
after the axis map and alignment). Attitude R (body -> NED) is written with ZYX Euler angles,
R = Rz(heading) Ry(pitch) Rx(roll); the accelerometer measures ``f = R.T @ [0, 0, -1]`` g at rest.

* roll  = atan2(-f_y, -f_z), pitch = atan2(f_x, sqrt(f_y² + f_z²)), degrees;
* magnetic heading: the azimuth of the body x axis clockwise from magnetic north, 0 <= h < 360;
* true heading = magnetic heading + declination (positive east), wrapped to 0 <= h < 360.

For a body frame with z down (x forward, y right) a level sensor has roll 0; for a sensor whose z
points up when level (most IMU chips, x forward, y left) roll reads ±180° while the heading is still
that of its x axis. Near pitch ±90° the heading is ill-conditioned: :data:`GIMBAL_PITCH_DEG`.

:func:`tilt_compensated` is the formula on calibrated vectors; :func:`headings` the data path of
``ironcal heading``: a calibration file and a recording in, per-sample headings and the checks out.
"""

from dataclasses import dataclass, field

import numpy as np

from ironcal import frames
from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.fit.extreme import extreme_samples
from ironcal.geomag import DateLike, Place, field_at
from ironcal.recording import Recording
from ironcal.vectors import BLOCK, row_norms

#: Beyond this |pitch| (degrees) the x axis is nearly vertical and its azimuth ill-defined.
GIMBAL_PITCH_DEG = 80.0


@dataclass(frozen=True)
class Headings:
    """Per-sample results (N,), degrees: roll, pitch, magnetic and true heading (None without a
    declination), and the dip of the field below the horizontal (a check: constant = inclination)."""

    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    magnetic_deg: np.ndarray
    true_deg: np.ndarray | None
    dip_deg: np.ndarray


def roll_pitch_deg(accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (N,), degrees, from specific force (N, 3) in any unit (only its direction counts)."""
    tilt = Tilt.of(accel)
    return tilt.roll_deg, tilt.pitch_deg


def wrap_360(angle_deg: np.ndarray) -> np.ndarray:
    """Angles folded into 0 <= a < 360 degrees."""
    wrapped = np.mod(angle_deg, 360.0)
    return np.where(wrapped >= 360.0, 0.0, wrapped)


def _columns(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three columns of v (N, 3), each contiguous (numpy's functions run faster on them; the same numbers)."""
    v = np.asarray(v, dtype=float)
    return v[:, 0].copy(), v[:, 1].copy(), v[:, 2].copy()


@dataclass(frozen=True)
class Tilt:
    """Roll and pitch (N,), degrees, of specific force (N, 3), with their cosines and sines (see
    :func:`tilt_compensated`), to level any number of fields by the same accelerometer."""

    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    cos_r: np.ndarray
    sin_r: np.ndarray
    cos_p: np.ndarray
    sin_p: np.ndarray

    @classmethod
    def of(cls, accel: np.ndarray) -> "Tilt":
        """The tilt of specific force ``accel`` (N, 3), any unit."""
        fx, fy, fz = _columns(accel)
        across = np.hypot(fy, fz)
        roll = np.degrees(np.arctan2(-fy, -fz))
        pitch = np.degrees(np.arctan2(fx, across))
        total = np.hypot(fx, across)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_r, sin_r = np.negative(fz) / across, np.negative(fy) / across
            cos_p, sin_p = across / total, fx / total
        vertical = ~(across > 0)  # pitch ±90° (or no force): the roll of atan2's convention
        if vertical.any():
            r = np.radians(roll[vertical])
            cos_r[vertical], sin_r[vertical] = np.cos(r), np.sin(r)
            p = np.radians(pitch[vertical])
            cos_p[vertical], sin_p[vertical] = np.cos(p), np.sin(p)
        return cls(roll, pitch, cos_r, sin_r, cos_p, sin_p)

    def level(self, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The field ``mag`` (N, 3) levelled, as (H cos h, H sin h, Z): the horizontal field H along and across
        the heading h, and the vertical field Z (down), so that h = atan2 of the second over the first.

        Ry(pitch) Rx(roll) m = Rz(heading).T m_ned, whose first two rows are (H cos h, -H sin h): the
        second is returned with its sign flipped."""
        mx, my, mz = _columns(mag)
        up = my * self.sin_r
        up += mz * self.cos_r
        north = mx * self.cos_p
        north += up * self.sin_p
        east = my * self.cos_r
        east -= mz * self.sin_r
        down = up * self.cos_p
        down -= mx * self.sin_p
        return north, np.negative(east, out=east), down

    def magnetic_deg(self, mag: np.ndarray) -> np.ndarray:
        """The magnetic heading (N,), degrees 0-360, of the field ``mag`` (N, 3) levelled by this tilt."""
        north, east, _ = self.level(mag)
        return wrap_360(np.degrees(np.arctan2(east, north)))


def tilt_compensated(mag: np.ndarray, accel: np.ndarray, declination_deg: float | None = None) -> Headings:
    """Tilt-compensated headings from calibrated field ``mag`` (N, 3, any unit) and specific force
    ``accel`` (N, 3, any unit), both in the same body frame; ``declination_deg`` east positive.

    The sines and cosines of roll and pitch are taken from the specific force itself (cos roll =
    −f_z / √(f_y² + f_z²), ...), not from the angles: four transcendental functions per sample fewer,
    the same numbers to rounding (:class:`Tilt`). Computed over blocks of :data:`ironcal.vectors.BLOCK`
    samples (each sample's numbers are those of the whole-array expressions; the temporaries stay small)."""
    mag, accel = np.asarray(mag, dtype=float), np.asarray(accel, dtype=float)
    if mag.ndim != 2 or mag.shape[1] != 3 or accel.shape != mag.shape:
        raise ValueError(f"tilt_compensated needs mag and accel of one shape (N, 3), not {mag.shape} and {accel.shape}")
    n = len(accel)
    roll, pitch, magnetic, dip = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(0, n, BLOCK):
        rows = slice(i, i + BLOCK)
        tilt = Tilt.of(accel[rows])
        north, east, down = tilt.level(mag[rows])
        roll[rows], pitch[rows] = tilt.roll_deg, tilt.pitch_deg
        magnetic[rows] = wrap_360(np.degrees(np.arctan2(east, north)))
        dip[rows] = np.degrees(np.arctan2(down, np.hypot(north, east)))
    true = None if declination_deg is None else wrap_360(magnetic + declination_deg)
    return Headings(roll_deg=roll, pitch_deg=pitch, magnetic_deg=magnetic, true_deg=true, dip_deg=dip)


def angle_difference_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed difference a - b of angles in degrees, in -180 <= d < 180."""
    return np.mod(np.asarray(a) - np.asarray(b) + 180.0, 360.0) - 180.0


@dataclass(frozen=True)
class HeadingResult:
    """What :func:`headings` finds: per-sample ``headings`` (overflowed samples' heading and dip are NaN),
    the declination used (degrees east, None: no true heading) and where it came from, the axis map
    applied, the dip over the quasi-static samples (:func:`ironcal.frames.dip_statistics`), and the
    warnings, each a sentence with what to do."""

    headings: Headings
    declination_deg: float | None
    declination_source: str
    axes: str | None
    dip: frames.DipStatistics | None
    n_overflow: int
    warnings: list[str] = field(default_factory=list)
    no_heading: np.ndarray | None = None  # (N,) the samples whose heading is NaN: overflowed or extreme


def headings(
    cal: Calibration,
    data: Recording,
    *,
    accel: np.ndarray | None = None,
    declination_deg: float | None = None,
    place: Place | None = None,
    date: DateLike = None,
    field_model: str = "wmm",
    axes: str | None = None,
) -> HeadingResult:
    """Roll, pitch, magnetic and true heading of every sample of ``data`` with calibration ``cal``.

    The magnetometer is converted to the calibration's input units and calibrated; the accelerometer
    (``data.accel``, or ``accel`` (N, 3) of the same rows) goes through the calibration's accelerometer
    calibration when it records one. ``axes`` maps the calibrated field into the accelerometer's axes
    when the calibration does not already. The declination (degrees, east positive) is
    ``declination_deg``, else the field model's at ``place`` on ``date``, else the one the calibration
    file records (None: no true heading).
    """
    rec = data if accel is None else _with_accel(data, accel)
    if rec.accel is None:
        raise InputError(
            "the recording has no accelerometer columns (ax ay az)",
            where=rec.source,
            hint="add them, name the columns of a file without a header ({param:columns}), or give the "
            "accelerometer samples of the same run ({param:accel})",
        )
    _check_accel(rec)
    force = frames.calibrated_accel(cal, rec.accel)
    axis_map = _axis_map(cal, axes)
    declination, source = _declination(cal, declination_deg, place, date, field_model)
    mag = cal.apply(rec)
    if axis_map is not None:
        mag = mag @ axis_map.T
    result = tilt_compensated(mag, force, declination)
    overflow = np.zeros(len(rec), dtype=bool) if rec.overflow is None else rec.overflow
    extreme = extreme_samples(rec.mag, rec.mag_units, overflow, rec.source)  # no reading of a magnetometer
    unusable = overflow | extreme.mask
    if len(rec) and unusable.all():
        raise InputError(
            f"none of the {len(rec)} magnetometer samples is a reading of the field (all overflowed or far "
            "outside a magnetometer's range), so there is no heading to give",
            where=rec.source,
            hint="check the recording and its units ({param:mag_units})",
        )
    for values in (result.magnetic_deg, result.true_deg, result.dip_deg):
        if values is not None:
            values[unusable] = np.nan  # an overflowed (or extreme) magnetometer sample has no field direction
    dip = frames.dip_statistics(mag, force, frames.quasi_static(force, rec.gyro_dps()) & ~unusable)
    warnings = _warnings(cal, result, dip)
    if extreme.count:
        warnings.append(extreme.warning(rec.line_numbers, "the headings (none is given)"))
    return HeadingResult(
        headings=result,
        declination_deg=declination,
        declination_source=source,
        axes=None if axis_map is None else frames.format_axis_map(axis_map),
        dip=dip,
        n_overflow=int(overflow.sum()),
        warnings=warnings,
        no_heading=unusable,
    )


def _with_accel(rec: Recording, accel: np.ndarray) -> Recording:
    from ironcal.pipeline import as_recording

    return as_recording(rec, accel=accel)


def _check_accel(rec: Recording) -> None:
    """Refuse rows with no specific force: they have no vertical, and would read as level (roll 180, pitch 0);
    and rows whose |specific force| is not even a finite number (no accelerometer reads 1e200 g)."""
    if rec.accel is None:
        raise InputError("the recording has no accelerometer columns, so it has no vertical", where=rec.source)
    with np.errstate(over="ignore"):
        size = row_norms(rec.accel)
    _refuse_rows(
        rec,
        ~np.isfinite(size),
        "are too large to compute with",
        "no accelerometer reads them",
        "remove those rows (corrupted lines), or check the accelerometer's units ({param:accel_units})",
    )
    _refuse_rows(
        rec,
        ~(size > 0),
        "are all zero",
        "they give no vertical to level the compass by",
        "remove those rows (a sensor read before it was ready, or a failed bus read)",
    )


def _refuse_rows(rec: Recording, bad: np.ndarray, what: str, why: str, hint: str) -> None:
    """Raise :class:`InputError` at the first of the accelerometer rows ``bad`` (N,), if any, with its line."""
    rows = np.flatnonzero(bad)
    if len(rows):
        row = int(rows[0])
        line = f":{int(rec.line_numbers[row])}" if rec.line_numbers is not None else ""
        raise InputError(
            f"{len(rows)} accelerometer rows {what} (the first is sample {row + 1}): {why}",
            where=f"{rec.source}{line}",
            hint=hint,
        )


def _axis_map(cal: Calibration, axes: str | None) -> np.ndarray | None:
    if axes is None:
        return None
    if cal.extra.get("axes"):
        raise InputError(
            f"the calibration already maps the axes ({cal.extra['axes']})",
            param="axes",
            hint="leave the axis map out: the calibrated field is in the accelerometer's axes already",
        )
    return frames.parse_axis_map(axes)


def _declination(
    cal: Calibration, declination_deg: float | None, place: Place | None, date: DateLike, field_model: str
) -> tuple[float | None, str]:
    if declination_deg is not None:
        if place is not None:
            raise InputError("give either a declination or a place, not both", param="declination_deg")
        if not (np.isfinite(declination_deg) and -180.0 <= declination_deg <= 180.0):
            raise InputError(f"declination {declination_deg:g} deg is outside -180..180", param="declination_deg")
        return float(declination_deg), "given"
    if place is not None:
        f = field_at(place, date, field_model)
        return f.declination_deg, f"{f.model_version} at {f.lat_deg:g}, {f.lon_deg:g} on {f.date}"
    recorded = cal.extra.get("field", {}).get("declination_deg") if isinstance(cal.extra.get("field"), dict) else None
    if isinstance(recorded, int | float) and not isinstance(recorded, bool) and np.isfinite(recorded):
        return float(recorded), "the calibration file"
    return None, ""


def _warnings(cal: Calibration, result: Headings, dip: frames.DipStatistics | None) -> list[str]:
    out = []
    if dip is not None and dip.spread_deg > frames.DIP_SPREAD_WARNING_DEG:
        out.append(
            f"the dip varies by more than {frames.DIP_SPREAD_WARNING_DEG:g} deg: the magnetometer's axes are "
            "probably not the accelerometer's; find the map with `ironcal axes detect` and give it"
        )
    field_info = cal.extra.get("field")
    expected = field_info.get("inclination_deg") if isinstance(field_info, dict) else None
    if (
        dip is not None
        and isinstance(field_info, dict)
        and isinstance(expected, int | float)
        and abs(dip.mean_deg - expected) > frames.DIP_MISMATCH_DEG
    ):
        out.append(
            f"the measured dip {dip.mean_deg:.1f} deg is {abs(dip.mean_deg - expected):.1f} deg from the "
            f"inclination {float(expected):.1f} deg of {field_info.get('source', 'the calibration file')}: a wrong "
            "place or date, a mirrored axis (see `ironcal axes detect --inclination`) or iron nearby; the heading "
            "and its declination may not hold here"
        )
    if cal.extra.get("horizontal_only"):
        out.append(
            "the calibration is horizontal only (fitted to a level turn, its vertical axis not calibrated): the "
            "headings hold only while the device is as level as when it was recorded"
        )
    steep = int((np.abs(result.pitch_deg) > GIMBAL_PITCH_DEG).sum())
    if steep:
        out.append(f"{steep} samples have |pitch| > {GIMBAL_PITCH_DEG:g} deg, where the heading is ill-defined")
    return out


def write_headings(
    path, result: HeadingResult, rec: Recording, *, cal_source: str = "", force: bool = False, inputs: tuple = ()
) -> None:
    """Write the per-sample headings as CSV (``t`` when the recording has it, then roll_deg, pitch_deg,
    magnetic_heading_deg, true_heading_deg with a declination, dip_deg), atomically; comment lines say
    the frame and where the declination came from."""
    from ironcal.atomic import atomic_write, check_output_path
    from ironcal.csv_write import check_finite_columns, write_columns

    output = check_output_path(path, force=force, inputs=inputs)
    h = result.headings
    names = (["t"] if rec.t is not None else []) + ["roll_deg", "pitch_deg", "magnetic_heading_deg"]
    columns = ([rec.t] if rec.t is not None else []) + [h.roll_deg, h.pitch_deg, h.magnetic_deg]
    if h.true_deg is not None:
        names.append("true_heading_deg")
        columns.append(h.true_deg)
    names.append("dip_deg")
    columns.append(h.dip_deg)
    check_finite_columns(columns, str(output), "a heading", missing=result.no_heading)  # nan: no heading (overflowed)
    with atomic_write(output) as f:
        f.write(
            f"# ironcal heading of {rec.source} with {cal_source or 'a calibration'}"
            + (f", axes {result.axes}" if result.axes else "")
            + "\n"
        )
        f.write(
            "# frame: north-east-down; heading of the sensor x axis clockwise from north, 0-360 deg; "
            "ZYX Euler roll and pitch\n"
        )
        f.write(
            f"# declination: {result.declination_deg:.4f} deg east, from {result.declination_source}\n"
            if result.declination_deg is not None
            else "# declination: not given, no true heading\n"
        )
        f.write(",".join(names) + "\n")
        write_columns(f, columns, fmt="%.6f", delimiter=",")  # from the columns: no N×K table
