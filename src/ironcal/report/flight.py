"""The report's flight part: for a recording with the vehicle's attitude (a flight log, or CSV with qw..qz).

Figures (phone width, the report's style): the heading of the calibrated field against the attitude's
over time, before (the autopilot's own calibration when the log has it, else the raw field taken as
body axes) and after; |B| − F against the battery current (or throttle) without and with the motor
compensation; the attitudes flown (headings and tilts). The summary gets the per-instance table of
the log and the same figures as numbers. Arrays in, figures out: no files here.
"""

import numpy as np

from ironcal.calibration import Calibration
from ironcal.logs.conventions import AppliedCalibration
from ironcal.recording import Recording
from ironcal.report import figures as F
from ironcal.units import MAG_UNITS_UT


def _motor(cal: Calibration, rec: Recording) -> tuple[np.ndarray, str | None, np.ndarray | None]:
    """The motor term k·x (N, 3) µT of the calibration, the channel's name and its values."""
    motor = cal.extra.get("motor") or {}
    for name in ("current", "throttle"):
        if name in motor and getattr(rec, name) is not None:
            x = getattr(rec, name)
            return x[:, None] * np.array(motor[name]["coefficients"]), name, x
    for name in ("current", "throttle"):
        if getattr(rec, name) is not None:
            return np.zeros((len(rec), 3)), name, getattr(rec, name)
    return np.zeros((len(rec), 3)), None, None


def _before(rec: Recording, raw: np.ndarray) -> tuple[np.ndarray, str]:
    """The field before this calibration, µT: the autopilot's calibration when the log has it."""
    applied = rec.metadata.get("applied_calibration")
    per_ut = MAG_UNITS_UT.get(rec.mag_units) or 1.0
    if applied:
        cal = AppliedCalibration(
            applied["autopilot"], np.array(applied["matrix"]), np.array(applied["offset"]), np.array(applied["motor"]),
            applied.get("motor_channel"),
        )  # fmt: skip
        x = getattr(rec, cal.channel) if cal.channel else None
        return cal.apply(raw, x) * per_ut, f"the autopilot's calibration ({applied.get('note', '')})"
    return raw * per_ut, "raw, taken as body axes"


def heading_time_figure(t, before, after, labels):
    """Heading error (deg) against time (s): before and after, each against the attitude's heading."""
    with F._style():
        fig = F._figure(3.6)
        ax = fig.add_subplot()
        for err, colour, label in ((before, F.BEFORE, labels[0]), (after, F.AFTER, labels[1])):
            ax.plot(t, err, color=colour, label=f"{label}: RMS {np.sqrt(np.mean(err**2)):.2f}°")
        ax.axhline(0, color=F.TRUTH, linewidth=0.6)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("heading − attitude's [deg]")
        ax.set_title("Heading of the field against the attitude's heading")
        ax.legend(loc="upper right")
        return fig


def field_vs_motor_figure(x, before, after, channel: str, units: str):
    """|B| − F (µT) against the motor channel: without and with the motor compensation."""
    with F._style():
        fig = F._figure(3.6)
        ax = fig.add_subplot()
        idx = F.subsample(len(x), F.MAX_SCATTER_MAP)
        ax.scatter(x[idx], before[idx], s=3, color=F.BEFORE, label=f"without compensation: std {before.std():.2f} µT")
        ax.scatter(x[idx], after[idx], s=3, color=F.AFTER, label=f"with it: std {after.std():.2f} µT")
        ax.axhline(0, color=F.TRUTH, linewidth=0.6)
        ax.set_xlabel(f"{channel} [{units}]")
        ax.set_ylabel("|B| − F [µT]")
        ax.set_title(f"|B| against the {channel}" + F._shown(len(x), idx))
        ax.legend(loc="upper left", markerscale=3)
        return fig


def attitude_figure(quat: np.ndarray):
    """The attitudes flown: how long at each heading (10° bins) and the tilt distribution."""
    from ironcal.fit.reference import body_to_ned  # scipy.spatial: only for a recording with an attitude

    rot = body_to_ned(quat)
    yaw, pitch, roll = rot.as_euler("ZYX", degrees=True).T
    down = rot.inv().apply([0.0, 0.0, 1.0])
    tilt = np.degrees(np.arccos(np.clip(down[:, 2], -1, 1)))
    with F._style():
        fig = F._figure(4.6)
        ax1, ax2 = fig.subplots(2, 1)
        ax1.hist(np.mod(yaw, 360), bins=np.arange(0, 361, 10), color=F.AFTER)
        ax1.set_xlim(0, 360)
        ax1.set_xticks(range(0, 361, 45))
        ax1.set_xlabel("heading [deg]")
        ax1.set_ylabel("samples")
        ax1.set_title("Attitudes flown: headings and tilts")
        ax2.hist(tilt, bins=40, color=F.AFTER)
        ax2.set_xlabel("tilt from level [deg]")
        ax2.set_ylabel("samples")
        return fig


def add_flight_part(report, rec: Recording, cal: Calibration, raw: np.ndarray, notes: list) -> dict | None:
    """Add the flight figures to ``report`` when ``rec`` has an attitude and ``cal`` a reference field;
    returns the summary part (None otherwise). ``raw`` (N, 3) the samples in the calibration's units."""
    field = cal.extra.get("field") or {}
    if rec.attitude is None or not {"north_nT", "east_nT", "down_nT"} <= field.keys():
        if rec.attitude is not None:
            notes.append("the calibration records no field vector (not a reference fit): no flight figures")
        return None
    from ironcal.fit.reference import heading_error_deg  # scipy.spatial: only for a recording with an attitude

    f_ned = np.array([field["north_nT"], field["east_nT"], field["down_nT"]]) / 1000.0
    per_ut = MAG_UNITS_UT.get(cal.output_units) or 1.0
    motor, channel, x = _motor(cal, rec)
    after = cal.apply(raw) * per_ut + motor
    before, before_label = _before(rec, raw)
    h_after = heading_error_deg(after, rec.attitude, f_ned)
    h_before = heading_error_deg(before, rec.attitude, f_ned)
    t = rec.t if rec.t is not None else np.arange(len(rec), dtype=float)
    report.add(
        "flight_heading",
        "Heading of the field (tilt from the attitude) minus the attitude's own heading, over time: before "
        f"({before_label}) and after this calibration. It includes the attitude's error.",
        heading_time_figure(t, h_before, h_after, (before_label, "this calibration")),
    )
    norm = float(np.linalg.norm(f_ned))
    b_after = np.linalg.norm(after, axis=1) - norm
    b_without = np.linalg.norm(after - motor, axis=1) - norm
    if x is not None and channel is not None:  # _motor gives both or neither
        units = "A" if channel == "current" else "0-1"
        report.add(
            "flight_field_vs_motor",
            f"|B| − F against the {channel}, without and with the calibration's motor compensation.",
            field_vs_motor_figure(x, b_without, b_after, channel, units),
        )
    report.add("flight_attitudes", "Headings and tilts flown (from the attitude).", attitude_figure(rec.attitude))
    return {
        "heading_error_vs_attitude_deg_rms": {
            "before": float(np.sqrt(np.mean(h_before**2))),
            "after": float(np.sqrt(np.mean(h_after**2))),
        },
        "before": before_label,
        "field_error_uT_std": {"without_motor": float(b_without.std()), "with_motor": float(b_after.std())},
        "motor_channel": channel,
        "instances": rec.metadata.get("instances_found"),
        "log": {k: rec.metadata.get(k) for k in ("format", "autopilot", "firmware", "instance", "window_s")},
    }
