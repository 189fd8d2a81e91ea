"""The data path of ``ironcal fit --method reference``: a recording with attitude and place → a :class:`Calibration`.

:func:`calibrate_reference` runs :func:`ironcal.fit.reference.choose_motor` on the samples, then writes
what a user needs: the calibration (matrix W in µT per input unit, offset c, motor coefficients k), its
mounting rotation and the nearest standard autopilot rotation with the remainder, quality checks and
warnings, the predicted heading error, and the comparison with the calibration the autopilot had
applied (from the log's parameters) on the same samples with the same figures. Output axes: the
vehicle's body (forward-right-down), as the attitude's.
"""

import math
from datetime import UTC, datetime

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal.calibration import Calibration, norm_stats
from ironcal.errors import CalibrationError, InputError
from ironcal.fit import reference as ref
from ironcal.fit.choices import MOTOR_MODELS
from ironcal.fit.quality import HEADING_WARN_DEG, OUTLIER_WARN
from ironcal.geomag import FieldElements, Place, field_at
from ironcal.logs.conventions import AppliedCalibration, nearest_rotation
from ironcal.recording import Recording
from ironcal.units import MAG_UNITS_UT

#: Fewer time blocks than this make the sandwich covariance rough (its variance has a relative std of √(2/B)).
MIN_BLOCKS = 10
#: Predicted RMS heading error above which the data do not determine the calibration, degrees.
HEADING_REFUSE_DEG = 2.0
#: 95th percentile tilt below which the vertical column of W is barely determined, degrees.
TILT_WARN_DEG = 10.0
#: A standard rotation within this angle of the fitted mounting is named as its match, degrees.
MATCH_DEG = 20.0
#: A motor channel that varies by less than this (std: A for current, 0–1 for throttle) is not fitted.
MIN_MOTOR_STD = {"current": 0.5, "throttle": 0.02}


def reference_field(rec: Recording, place: FieldElements | None, date: datetime | None, model: str = "wmm"):
    """The field the reference fit uses: ``place`` when given (--lat/--lon), else the model at the
    recording's median position on ``date`` (else the log's date, else today). Returns
    (FieldElements or None, a note on where the date came from)."""
    if place is not None:
        return place, "the place and date given"
    if rec.position is None:
        return None, "no position"
    lat, lon, alt = np.median(rec.position, axis=0)
    note = "the date given"
    if date is None and rec.metadata.get("start_utc"):
        date, note = datetime.fromisoformat(rec.metadata["start_utc"]), "the log's GPS date"
    if date is None:
        date, note = datetime.now(UTC).replace(tzinfo=None), "today (the recording has no date: give --date)"
    return field_at(Place(float(lat), float(lon), float(alt)), date, model), f"the median position of the log, {note}"


def _channels(rec: Recording, motor: str) -> dict[str, np.ndarray]:
    if motor not in MOTOR_MODELS:
        raise InputError(f"unknown motor model {motor!r}", param="motor", hint=f"use one of {', '.join(MOTOR_MODELS)}")
    available = {k: getattr(rec, k) for k in ("current", "throttle") if getattr(rec, k) is not None}
    if motor == "none":
        return {}
    if motor != "auto":
        if motor not in available:
            raise InputError(
                f"the recording has no {motor} column or stream", param="motor", hint="use {param:motor} auto or none"
            )
        return {motor: available[motor]}
    return {k: v for k, v in available.items() if np.std(v) >= MIN_MOTOR_STD[k]}


def _mounting(fit: ref.ReferenceFit, rec: Recording) -> tuple[dict, list[str]]:
    """The mounting rotation, its uncertainty and the nearest standard rotations; warnings."""
    r, _ = ref.polar(fit.matrix)
    warnings = []
    if np.linalg.det(r) < 0:
        warnings.append(
            "the fitted matrix is a mirror (determinant < 0): one magnetometer axis has the wrong sign in the code "
            "that reads the sensor, or the attitude's axes are not forward-right-down"
        )
        return {"mirror": True}, warnings
    jac = np.zeros((3, 9))
    idx = [fit.names.index(f"W_{j}{i}") for j in "xyz" for i in "xyz"]
    for k in range(9):
        dw = np.zeros(9)
        dw[k] = 1e-6 * np.linalg.norm(fit.matrix)
        r2, _ = ref.polar(fit.matrix + dw.reshape(3, 3))
        jac[:, k] = Rotation.from_matrix(r2 @ r.T).as_rotvec() / dw[k]
    cov = jac @ fit.covariance[np.ix_(idx, idx)] @ jac.T
    yaw, pitch, roll = Rotation.from_matrix(r).as_euler("ZYX", degrees=True)
    out = {
        "meaning": "R of the polar decomposition matrix = R S: from the magnetometer's axes to the vehicle's",
        "matrix": r.tolist(),
        "roll_pitch_yaw_deg": [float(roll), float(pitch), float(yaw)],
        "angle_deg": float(np.degrees(Rotation.from_matrix(r).magnitude())),
        "uncertainty_deg_rms": float(np.degrees(np.sqrt(np.trace(cov)))),
    }
    applied = rec.metadata.get("applied_calibration") or {}
    for autopilot in ("ArduPilot", "PX4"):
        std, angle, remainder = nearest_rotation(r, autopilot)
        rem = Rotation.from_matrix(remainder)
        out[autopilot] = {
            "nearest": std.parameter,
            "code": std.code,
            "remainder_deg": angle,
            "remainder_roll_pitch_yaw_deg": [float(a) for a in rem.as_euler("ZYX", degrees=True)[::-1]],
            "matches": angle <= MATCH_DEG,
        }
        logged = applied.get("rotation_code")
        if applied.get("autopilot") == autopilot and logged is not None and angle <= MATCH_DEG and std.code != logged:
            warnings.append(
                f"the compass is mounted as {autopilot} {std.parameter} (code {std.code}, {angle:.1f}° remainder) but "
                f"the log's parameters say rotation {logged}: it is turned {_turn(r, autopilot, logged):.0f}° from "
                "what the autopilot assumes; set the orientation parameter, or check the mounting"
            )
    return out, warnings


def _turn(r: np.ndarray, autopilot: str, code: int) -> float:
    from ironcal.logs.conventions import rotation_matrix

    try:
        return float(np.degrees(Rotation.from_matrix(r @ rotation_matrix(autopilot, code).T).magnitude()))
    except KeyError:
        return float("nan")


def _figures(b_ut: np.ndarray, rec_quat, field_ned) -> dict:
    """Heading error against the attitude (deg RMS) and |B| error against the field model (µT RMS)."""
    he = ref.heading_error_deg(b_ut, rec_quat, field_ned)
    be = np.linalg.norm(b_ut, axis=1) - np.linalg.norm(field_ned)
    return {
        "heading_error_vs_attitude_deg_rms": float(np.sqrt(np.mean(he**2))),
        "field_error_vs_model_uT_rms": float(np.sqrt(np.mean(be**2))),
        "field_error_vs_model_uT_mean": float(np.mean(be)),
    }


def _autopilot_figures(rec: Recording, rows: np.ndarray, field_ned) -> dict | None:
    """The figures of the calibration the autopilot applied (from the log), on the samples ``rows``."""
    applied = rec.metadata.get("applied_calibration")
    if not applied:
        return None
    cal = AppliedCalibration(
        applied["autopilot"],
        np.array(applied["matrix"]),
        np.array(applied["offset"]),
        np.array(applied["motor"]),
        applied.get("motor_channel"),
    )
    assert rec.attitude is not None  # a flight log's recording
    x = getattr(rec, cal.channel)[rows] if cal.channel and getattr(rec, cal.channel) is not None else None
    b = cal.apply(rec.mag[rows], x) * (MAG_UNITS_UT.get(rec.mag_units) or 1.0)
    what = f"the autopilot's own calibration ({applied.get('note', '')})"
    return {"what": what, **_figures(b, rec.attitude[rows], field_ned)}


def _uncertainty(fit, raw, rot, field_ned) -> dict:
    hv = ref.heading_variance(fit, raw, rot, field_ned, fit.covariance)
    sub = slice(None, None, max(1, len(raw) // 4000))
    z = raw[sub]
    # field error δb = (I ⊗ z) δθ: its RMS size and its part across the field direction
    p = z.shape[1]
    cov = fit.covariance.reshape(3, p, 3, p)
    var_b = np.einsum("np,jpkq,nq->njk", z, cov, z)
    total = np.sqrt(np.mean(np.trace(var_b, axis1=1, axis2=2)))
    f = float(np.linalg.norm(field_ned))
    k_std = {
        name: np.sqrt([fit.covariance[i, i] for i in [fit.names.index(f"k_{a}_{name}") for a in "xyz"]]).tolist()
        for name in fit.motor_names
    }
    level = _level_heading_rms(fit, raw, f_ned=np.asarray(field_ned, dtype=float))
    return {
        "heading_all_headings_deg_rms": level,
        "basis": "parameter covariance from the Fisher information, sandwich over time blocks "
        f"({fit.n_blocks} blocks: the attitude's errors are correlated in time)",
        "heading_deg_rms": float(np.degrees(np.sqrt(hv.mean()))),
        "heading_condition": "over the recorded attitudes, against the true heading (the calibration's share)",
        "heading_units": "deg",
        "field_rms": float(total),
        "field_rms_units": "uT",
        "direction_deg_rms": float(np.degrees(total / f)),
        "motor_std": k_std,
        "correlation_inflation": fit.inflation,
    }


def _level_heading_rms(fit, raw, f_ned) -> float:
    """Predicted RMS heading error (deg) of the vehicle level at every heading (10° steps), the motor
    channels at their median: what the calibration gives beyond the attitudes flown."""
    yaw = np.radians(np.arange(0, 360, 10))
    quat = np.column_stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)])
    rot = ref.body_to_ned(quat)
    x = np.median(raw[:, 4:], axis=0) if raw.shape[1] > 4 else np.zeros(0)
    h = rot.inv().apply(f_ned) - (fit.motor @ x if len(x) else 0.0)
    v = np.linalg.solve(fit.matrix, h.T).T + fit.offset
    z = np.hstack([v, np.ones((len(v), 1)), np.tile(x, (len(v), 1))])
    g = ref.heading_rows(z, rot, f_ned)
    return float(np.degrees(np.sqrt(np.mean(np.einsum("np,pq,nq->n", g, fit.covariance, g)))))


def _noise(fit, field_ned) -> dict:
    """The residual covariance split into the magnetometer's noise and the attitude's heading error."""
    f = np.asarray(field_ned, dtype=float)
    h = np.hypot(f[0], f[1])
    e = np.array([-f[1], f[0], 0.0]) / h
    sigma = fit.sigma_ned
    floor = float(np.linalg.eigvalsh(sigma)[0])
    heading = np.sqrt(max(float(e @ sigma @ e) - floor, 0.0)) / h
    return {
        "residual_covariance_ned_uT2": sigma.tolist(),
        "magnetometer_noise_uT": float(np.sqrt(floor)),
        "attitude_heading_noise_deg": float(np.degrees(heading)),
    }


def calibrate_reference(
    rec: Recording,
    field: FieldElements | None,
    *,
    motor: str = "auto",
    loss: str = "huber",
    density: bool = False,
    field_note: str = "",
) -> Calibration:
    """Calibrate ``rec`` (attitude needed) against ``field``; see the module docstring. Raises
    :class:`InputError` without attitude or field, :class:`CalibrationError` when the data do not
    determine the calibration."""
    if rec.attitude is None:
        raise InputError(
            "--method reference needs the vehicle's attitude (qw,qx,qy,qz columns, or a log with it)",
            where=rec.source,
            hint="use --method auto for a sphere fit",
        )
    if field is None:
        raise InputError(
            "--method reference needs the place (lat,lon,alt_m columns, a log with GPS, or --lat/--lon)",
            where=rec.source,
            hint="give --lat, --lon and --date",
        )
    usable = np.ones(len(rec), dtype=bool) if rec.overflow is None else ~rec.overflow
    mag, quat = rec.mag[usable], rec.attitude[usable]
    channels = {k: v[usable] for k, v in _channels(rec, motor).items()}
    f_ned = field.ned_uT
    times = None if rec.t is None else rec.t[usable]
    try:
        if motor == "auto":
            fit, scores = ref.choose_motor(mag, quat, f_ned, channels, loss=loss, density=density, times=times)
        else:
            x = np.column_stack(list(channels.values())) if channels else None
            fit = ref.fit_reference(mag, quat, f_ned, x, tuple(channels), loss=loss, density=density, times=times)
            scores = {(fit.motor_names or ("none",))[0]: ref.bic(fit)}
    except CalibrationError as exc:
        exc.where = exc.where or rec.source
        raise
    x = np.column_stack([channels[n] for n in fit.motor_names]) if fit.motor_names else None
    raw = ref.regressors(mag, x)
    rot = ref.body_to_ned(quat)
    keep = fit.inliers
    b = fit.apply(mag, x)
    unc = _uncertainty(fit, raw[keep], rot[keep], f_ned)
    worst = max(unc["heading_deg_rms"], unc["heading_all_headings_deg_rms"])
    if worst > HEADING_REFUSE_DEG:
        raise CalibrationError(
            f"the log does not determine the calibration: the predicted heading error is "
            f"{unc['heading_deg_rms']:.1f}° RMS over the attitudes recorded and "
            f"{unc['heading_all_headings_deg_rms']:.1f}° RMS level at every heading (limit {HEADING_REFUSE_DEG}°)",
            where=rec.source,
            hint="fly longer, with turns through every heading and tilts of 20° or more",
        )
    mounting, warnings = _mounting(fit, rec)
    quality = _quality(fit, rec, b[keep], quat[keep], f_ned, unc, keep, warnings)
    ours = {"what": "this calibration", **_figures(b[keep], quat[keep], f_ned)}
    theirs = _autopilot_figures(rec, np.flatnonzero(usable)[keep], f_ned)
    n_out = int((~keep).sum())
    cal = Calibration(
        offset=fit.offset,
        matrix=fit.matrix,
        field_norm=float(np.linalg.norm(f_ned)),
        input_units=rec.mag_units,
        output_units="uT",
        method="reference",
        n_samples=int(keep.sum()),
        residuals={},
        extra={
            "model": "full" + (f" + motor ({', '.join(fit.motor_names)})" if fit.motor_names else ""),
            "frame": "the vehicle's body axes (forward-right-down) of the logged attitude: the matrix includes the "
            "mounting rotation",
            "motor": _motor(fit),
            "mounting": mounting,
            "details": {
                "bic": scores,
                "noise": _noise(fit, f_ned),
                "loss": loss,
                "density_weighted": density,
                "blocks": fit.n_blocks,
            },
            "field": {
                **field.to_calibration_field(),
                "used": {
                    "field_uT": field.total_nT / 1000.0,
                    "inclination_deg": field.inclination_deg,
                    "as": "the reference vector (NED) at " + field_note,
                },
            },
            "n_rejected": {"overflow": int((~usable).sum()), **({"outliers": n_out} if n_out else {})},
            "quality": quality,
            "warnings": warnings,
            "uncertainty": unc,
            "comparison": [ours] + ([theirs] if theirs else []),
            "source": {"file": rec.source, "n_rows": len(rec), "log": _log_summary(rec)},
        },
    )
    cal.residuals = {"before": norm_stats(mag[keep], rec.mag_units), "after": norm_stats(b[keep], "uT")}
    return cal


def _motor(fit: ref.ReferenceFit) -> dict | None:
    if not fit.motor_names:
        return None
    units = {"current": "uT/A", "throttle": "uT per unit throttle (0-1)"}
    return {
        "equation": "B_body_uT = matrix (raw - offset) + coefficients[channel] * x",
        **{
            name: {"coefficients": fit.motor[:, i].tolist(), "units": units[name]}
            for i, name in enumerate(fit.motor_names)
        },
    }


def _log_summary(rec: Recording) -> dict:
    keys = (
        *("format", "autopilot", "firmware", "instance", "instances_found", "magnetometer", "attitude", "position"),
        *("current", "throttle", "window_s", "rejected", "start_utc", "applied_calibration", "notes"),
    )
    return {k: rec.metadata[k] for k in keys if k in rec.metadata}


def _check(quality, warnings, name, value, threshold, unit, passed, warning=None):
    quality.append({"check": name, "value": value, "threshold": threshold, "unit": unit, "passed": bool(passed)})
    if not passed and warning:
        warnings.append(warning)


def _quality(fit, rec, b, quat, f_ned, unc, keep, warnings) -> list:
    q: list = []
    n = len(keep)
    model = "motor " + (", ".join(fit.motor_names) or "none")
    _check(
        q,
        warnings,
        "model",
        model,
        "lowest BIC (Wald form, sandwich covariance) among the motor terms available",
        "",
        True,
    )
    figures = _figures(b, quat, f_ned)
    f = float(np.linalg.norm(f_ned))
    err = figures["field_error_vs_model_uT_rms"]
    _check(
        q, warnings, "|B| error against the field model", err, 0.05 * f, "uT RMS", err <= 0.05 * f,
        f"the calibrated |B| differs from the field model by {err:.2f} µT RMS (over 5 %): a local disturbance, "
        "the wrong place or date, or a magnetometer that does not follow the attitude",
    )  # fmt: skip
    head = figures["heading_error_vs_attitude_deg_rms"]
    _check(
        q,
        warnings,
        "heading error against the attitude",
        head,
        None,
        "deg RMS (includes the attitude's own error)",
        True,
    )
    n_out = int((~keep).sum())
    _check(
        q, warnings, "outliers", n_out / n, OUTLIER_WARN, "fraction", n_out / n <= OUTLIER_WARN,
        f"{n_out} of {n} samples ({100 * n_out / n:.1f} %) disagree with the reference by more than 15 σ and were "
        "left out: magnetic disturbances (landing pad, hangar), or a poorly synchronised attitude",
    )  # fmt: skip
    down = ref.body_to_ned(quat).inv().apply([0.0, 0.0, 1.0])
    tilt = float(np.percentile(np.degrees(np.arccos(np.clip(down[:, 2], -1, 1))), 95))
    _check(
        q, warnings, "tilt range", tilt, TILT_WARN_DEG, "deg, 95th percentile", tilt >= TILT_WARN_DEG,
        f"the vehicle tilted no more than {tilt:.0f}° (95 % of the samples): the vertical axis's scale and offset "
        "are barely determined; include some banked turns or pitch changes of 20° or more",
    )  # fmt: skip
    heading = unc["heading_deg_rms"]
    _check(
        q, warnings, "heading uncertainty", heading, HEADING_WARN_DEG, "deg RMS", heading <= HEADING_WARN_DEG,
        f"the predicted heading error is {heading:.2f}° RMS (above {HEADING_WARN_DEG}°): fly longer with turns "
        "through every heading",
    )  # fmt: skip
    level = unc["heading_all_headings_deg_rms"]
    _check(
        q, warnings, "heading uncertainty, level at every heading", level, HEADING_WARN_DEG, "deg RMS",
        level <= HEADING_WARN_DEG,
        f"level at headings the flight did not visit much, the predicted heading error reaches {level:.2f}° RMS: "
        "fly turns through every heading",
    )  # fmt: skip
    _check(
        q, warnings, "time blocks for the covariance", fit.n_blocks, MIN_BLOCKS, "blocks of >= 10 s",
        fit.n_blocks >= MIN_BLOCKS,
        f"the log is short ({fit.n_blocks} blocks of 10 s or more) to judge how the attitude's errors are correlated "
        "in time: the predicted errors are rough (they can be off by a factor of 2 or more); a flight of 5 minutes "
        "or more makes them reliable",
    )  # fmt: skip
    _check(q, warnings, "attitude error correlation", fit.inflation, None, "ratio of sandwich to white-noise std", True)
    if rec.metadata.get("notes"):
        warnings.extend(rec.metadata["notes"])
    return q


def reference_possible(rec: Recording, field_ned_ut) -> bool:
    """Whether ``auto`` should run the reference fit: attitude and a field vector are both there."""
    return rec.attitude is not None and field_ned_ut is not None and not math.isnan(float(np.sum(field_ned_ut)))
