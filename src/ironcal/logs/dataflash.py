"""ArduPilot DataFlash logs (``.bin`` binary, ``.log`` text) through pymavlink's DFReader.

Magnetometers: ``MAG`` with an instance field ``I`` (ArduPilot 4.x), or the old per-instance messages
``MAG``, ``MAG2``, ``MAG3`` (instances 0, 1, 2). ``MagX..Z`` are the **corrected** field in mGauss in the
vehicle's axes, logged beside the offsets ``OfsX..Z`` and the motor compensation ``MOX..Z`` (old:
``MOfsX..Z``) in use at that sample; they are un-corrected to raw with those and the COMPASS_*
parameters (:mod:`ironcal.logs.conventions`):

    4.0 and later:  v = Rᵀ (M⁻¹ (Mag − MO) / SCALE − OFS)        before:  v = Rᵀ (M⁻¹ Mag − MO − OFS)

with R the rotation rotate_field() applied (COMPASS_ORIENTn for an external compass, AHRS_ORIENTATION
for an internal one). Which order a log needs is read from its firmware message (``MSG``/``VER``): the
motor term moved after the matrix in Copter 3.6, Plane 3.9 and Rover 3.4 (and every 4.x); an unknown
version is taken as new. The raw axes are the driver's (after its own and the board's fixed rotation).

Other streams: attitude from ``XKQ`` (EKF3, core 0), ``NKQ``/``NKQ1`` (EKF2, core 0) or ``ATT`` (roll,
pitch, yaw in degrees); position from ``POS``, else ``GPS`` (status ≥ 3), else ``ORGN``; current from
``BAT`` (instance 0) ``Curr``; throttle from ``CTUN`` (``ThO`` 0–1, or Plane's ``ThrOut`` in %), else
the mean of ``RCOU`` C1–C4 as (PWM − 1000)/1000; armed periods from ``EV`` (10 armed, 11 disarmed) or
``ARM``; the date from ``GPS`` week and milliseconds.
"""

import re
from datetime import datetime, timedelta

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal.errors import InputError
from ironcal.logs import LogData, MagStream, Stream, require
from ironcal.logs.conventions import ardupilot_calibration

_TYPES = ["MAG", "MAG2", "MAG3", "XKQ", "XKQ1", "NKQ", "NKQ1", "ATT", "POS", "GPS", "ORGN", "BAT", "CTUN", "RCOU"]
_TYPES += ["PARM", "MSG", "VER", "EV", "ARM"]
_GPS_EPOCH = datetime(1980, 1, 6)
#: GPS time minus UTC since 2017-01-01, s (ignoring older leap seconds changes the date by at most seconds).
_GPS_LEAP_S = 18
#: First releases with the motor compensation after the matrix.
_NEW_ORDER_FROM = {"ArduCopter": (3, 6), "ArduPlane": (3, 9), "ArduRover": (3, 4), "APMrover2": (3, 4)}


def _open(path: str):
    df = require("pymavlink.DFReader", path)
    try:
        with open(path, "rb") as f:
            text = f.read(4) == b"FMT,"
        return df.DFReader_text(path) if text else df.DFReader_binary(path)
    except Exception as exc:  # DFReader raises bare exceptions on damaged files
        raise InputError(f"cannot read the DataFlash log ({type(exc).__name__}: {exc})", where=path) from None


def _collect(reader, path: str) -> dict[str, list]:
    out: dict[str, list] = {}
    try:
        while True:
            m = reader.recv_match(type=_TYPES)
            if m is None:
                break
            out.setdefault(m.get_type(), []).append(m)
    except Exception as exc:  # a damaged block the reader cannot step over
        raise InputError(
            f"the DataFlash log is damaged after {sum(map(len, out.values()))} messages ({type(exc).__name__}: {exc})",
            where=path,
        ) from None
    return out


def _t(m) -> float:
    return float(m.TimeUS) * 1e-6


def _version(msgs: dict) -> tuple[str, tuple[int, int] | None]:
    for m in msgs.get("MSG", []) + msgs.get("VER", []):
        text = str(getattr(m, "Message", "") or getattr(m, "FWS", ""))
        match = re.search(r"(Ardu\w+|APMrover2|AntennaTracker|Blimp)\s+V(\d+)\.(\d+)", text)
        if match:
            return text.strip(), (int(match[2]), int(match[3]))
    return "", None


def _new_order(firmware: str, version) -> bool:
    if version is None:
        return True
    name = firmware.split()[0] if firmware else ""
    return version >= _NEW_ORDER_FROM.get(name, (4, 0))


def _field(m, *names):
    for n in names:
        if hasattr(m, n):
            return float(getattr(m, n))
    raise KeyError(names[0])


def _mag_streams(msgs: dict, params: dict, new_order: bool, path: str) -> list[MagStream]:
    groups: dict[int, list] = {}
    for kind, inst in (("MAG", 0), ("MAG2", 1), ("MAG3", 2)):
        for m in msgs.get(kind, []):
            i = int(getattr(m, "I", getattr(m, "Instance", inst))) if kind == "MAG" else inst
            groups.setdefault(i, []).append(m)
    out = []
    for inst, rows in sorted(groups.items()):
        try:
            t = np.array([_t(m) for m in rows])
            mag = np.array([[_field(m, f"Mag{a}") for a in "XYZ"] for m in rows])
            ofs = np.array([[_field(m, f"Ofs{a}") for a in "XYZ"] for m in rows])
            mo = np.array([[_field(m, f"MO{a}", f"MOfs{a}") for a in "XYZ"] for m in rows])
        except (KeyError, AttributeError, TypeError, ValueError):
            raise InputError(
                f"unknown MAG message layout (fields {sorted(rows[0].get_fieldnames())})",
                where=path,
                hint="this ArduPilot version's compass log is not known to ironcal",
            ) from None
        applied = ardupilot_calibration(params, inst, new_order)
        m_mat = applied.matrix @ _orient(params, inst).T  # M·SCALE (the matrix without the rotation)
        r = _orient(params, inst)
        if new_order:
            body = np.linalg.solve(m_mat, (mag - mo).T).T - ofs
        else:
            body = np.linalg.solve(m_mat, mag.T).T - mo - ofs
        raw = body @ r  # Rᵀ applied to each row
        ok = np.all(np.isfinite(raw), axis=1)
        if "Health" in rows[0].get_fieldnames():
            ok &= np.array([int(m.Health) for m in rows]) != 0
        order = np.argsort(t[ok], kind="stable")
        tt, vv = t[ok][order], raw[ok][order]
        first = np.r_[True, np.diff(tt) > 0]
        note = f"MagX..Z (corrected, body axes) un-corrected to raw with the logged Ofs/MO and {applied.note}: " + (
            "v = R^T (M^-1 (Mag - MO) / SCALE - OFS)" if new_order else "v = R^T (M^-1 Mag - MO - OFS)"
        )
        dev = params.get("COMPASS_DEV_ID" if inst == 0 else f"COMPASS_DEV_ID{inst + 1}")
        rejected = {"unhealthy_or_non_finite": int((~ok).sum()), "repeated": int((~first).sum())}
        name = "MAG" if inst == 0 or "MAG2" not in msgs else ("MAG2", "MAG3")[inst - 1]
        out.append(MagStream(name, tt[first], vv[first], inst, "mG", "sensor", applied, note, dev, rejected))
    return out


def _orient(params: dict, inst: int) -> np.ndarray:
    from ironcal.logs.conventions import rotation_matrix

    n = "" if inst == 0 else str(inst + 1)
    external = float(params.get("COMPASS_EXTERNAL" if inst == 0 else f"COMPASS_EXTERN{inst + 1}", 0)) > 0
    code = int(params.get(f"COMPASS_ORIENT{n}", 0) if external else params.get("AHRS_ORIENTATION", 0))
    try:
        return rotation_matrix("ArduPilot", code)
    except KeyError:
        return np.eye(3)


def _attitude(msgs: dict) -> Stream | None:
    for kind in ("XKQ", "XKQ1", "NKQ", "NKQ1"):
        rows = [m for m in msgs.get(kind, []) if int(getattr(m, "C", 0)) == 0]
        if len(rows) >= 2:
            t = np.array([_t(m) for m in rows])
            q = np.array([[m.Q1, m.Q2, m.Q3, m.Q4] for m in rows], dtype=float)
            q /= np.linalg.norm(q, axis=1)[:, None]
            return _sorted(Stream(f"{kind} Q1..Q4", t, q))
    rows = msgs.get("ATT", [])
    if len(rows) >= 2:
        t = np.array([_t(m) for m in rows])
        ypr = np.array([[m.Yaw, m.Pitch, m.Roll] for m in rows], dtype=float)
        q = Rotation.from_euler("ZYX", ypr, degrees=True).as_quat()[:, [3, 0, 1, 2]]
        return _sorted(Stream("ATT Roll/Pitch/Yaw", t, q))
    return None


def _sorted(s: Stream) -> Stream:
    order = np.argsort(s.t, kind="stable")
    t, v = s.t[order], s.values[order]
    first = np.r_[True, np.diff(t) > 0]
    return Stream(s.name, t[first], v[first])


def _position(msgs: dict) -> Stream | None:
    for kind in ("POS", "GPS", "ORGN"):
        rows = [m for m in msgs.get(kind, []) if kind != "GPS" or int(getattr(m, "Status", 0)) >= 3]
        rows = [m for m in rows if abs(m.Lat) > 1e-6 or abs(m.Lng) > 1e-6]
        if rows:
            t = np.array([_t(m) for m in rows])
            v = np.array([[m.Lat, m.Lng, m.Alt] for m in rows], dtype=float)
            return _sorted(Stream(f"{kind} Lat/Lng/Alt", t, v))
    return None


def _current(msgs: dict) -> Stream | None:
    rows = [m for m in msgs.get("BAT", []) if int(getattr(m, "Inst", getattr(m, "Instance", 0))) == 0]
    rows = [m for m in rows if hasattr(m, "Curr") and np.isfinite(m.Curr)]
    if len(rows) >= 2:
        return _sorted(Stream("BAT Curr", np.array([_t(m) for m in rows]), np.array([[m.Curr] for m in rows])))
    return None


def _throttle(msgs: dict) -> Stream | None:
    rows = msgs.get("CTUN", [])
    if rows and hasattr(rows[0], "ThO"):
        return _sorted(Stream("CTUN ThO", np.array([_t(m) for m in rows]), np.array([[m.ThO] for m in rows])))
    if rows and hasattr(rows[0], "ThrOut"):
        v = np.clip(np.array([[m.ThrOut] for m in rows], dtype=float) / 100.0, 0, 1)
        return _sorted(Stream("CTUN ThrOut (%)", np.array([_t(m) for m in rows]), v))
    rows = msgs.get("RCOU", [])
    if rows:
        pwm = np.array([[m.C1, m.C2, m.C3, m.C4] for m in rows], dtype=float)
        v = np.clip((pwm.mean(axis=1, keepdims=True) - 1000.0) / 1000.0, 0, 1)
        return _sorted(Stream("RCOU C1-C4 (mean PWM)", np.array([_t(m) for m in rows]), v))
    return None


def _windows(msgs: dict, end: float) -> dict:
    events = [(_t(m), int(m.Id)) for m in msgs.get("EV", []) if int(m.Id) in (10, 11)]
    events += [(_t(m), 10 if int(m.ArmState) else 11) for m in msgs.get("ARM", [])]
    spans, start = [], None
    for t, ev in sorted(events):
        if ev == 10 and start is None:
            start = t
        elif ev == 11 and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, end))
    return {"armed": spans, "flying": list(spans)} if events else {}


def _start_utc(msgs: dict) -> datetime | None:
    for m in msgs.get("GPS", []):
        week, ms = int(getattr(m, "GWk", 0)), int(getattr(m, "GMS", 0))
        if week > 0:
            utc = _GPS_EPOCH + timedelta(weeks=week, milliseconds=ms, seconds=-_GPS_LEAP_S)
            return utc - timedelta(seconds=_t(m))
    return None


def read(path: str) -> LogData:
    """Read an ArduPilot DataFlash log (see the module docstring); raises InputError when it cannot be read."""
    msgs = _collect(_open(path), path)
    params: dict[str, float] = {}
    for m in msgs.get("PARM", []):
        params.setdefault(str(m.Name), float(m.Value))  # the value in force when logging started
    firmware, version = _version(msgs)
    new_order = _new_order(firmware, version)
    data = LogData(format="dataflash", source=path, mags=[], autopilot="ArduPilot", firmware=firmware)
    data.mags = _mag_streams(msgs, params, new_order, path)
    data.attitude, data.position = _attitude(msgs), _position(msgs)
    data.current, data.throttle = _current(msgs), _throttle(msgs)
    times = [s.t[-1] for s in data.mags if len(s.t)]
    data.windows = _windows(msgs, max(times) if times else 0.0)
    data.start_utc = _start_utc(msgs)
    data.default_instance = int(params.get("COMPASS_PRIMARY", 0))
    if version is None:
        data.notes.append("firmware version not found: the ArduPilot 4.x correction order was assumed")
    if not data.mags and "MAG" not in msgs:
        data.notes.append("no MAG messages (LOG_BITMASK without the compass?)")
    return data
