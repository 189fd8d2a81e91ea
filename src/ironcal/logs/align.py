"""Put the streams of a log on the magnetometer's times, and select an instance and a time window.

* Attitude: spherical linear interpolation between the two attitude samples around each magnetometer
  sample; samples further than :data:`MAX_ATTITUDE_GAP_S` from an attitude sample, or outside its span,
  are left out (counted in the metadata).
* Position: linear interpolation of latitude, longitude and height (held at the ends).
* Current and throttle: the nearest sample in time (the issue's "nearest current"); the largest gap is
  in the metadata.

Windows: ``time_from``/``time_to`` are seconds from the log's start, or "armed"/"flying": the start of
the first and the end of the last such interval the log records.
"""

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ironcal.errors import InputError
from ironcal.logs import LogData, MagStream, Stream
from ironcal.recording import Recording

#: Longest gap between attitude samples across which a magnetometer sample is still given an attitude, s.
MAX_ATTITUDE_GAP_S = 1.0
WINDOW_NAMES = ("armed", "flying")


def choose_instance(data: LogData, instance: int | None) -> MagStream:
    """The magnetometer stream of ``instance`` (default: the log's own choice, else the longest)."""
    if not data.mags:
        raise InputError(
            "the log holds no magnetometer data" + (f" ({'; '.join(data.notes)})" if data.notes else ""),
            where=data.source,
            hint="log the magnetometer (PX4: sensor_mag; ArduPilot: LOG_BITMASK with IMU/compass; "
            "MAVLink: RAW_IMU or SCALED_IMU2 in the telemetry streams)",
        )
    found = {m.instance: m for m in data.mags}
    if instance is None:
        if data.default_instance in found:
            return found[data.default_instance]
        return max(data.mags, key=lambda m: len(m.t))
    if instance not in found:
        listing = ", ".join(f"{m.instance} ({m.name}, {len(m.t)} samples)" for m in data.mags)
        raise InputError(
            f"there is no magnetometer instance {instance} in this log; instances found: {listing}",
            param="instance",
            hint="choose one of the instances listed",
        )
    return found[instance]


def _bound(value, data: LogData, end: bool, param: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, str) and value.strip().lower() in WINDOW_NAMES:
        name = value.strip().lower()
        spans = data.windows.get(name) or []
        if not spans:
            raise InputError(
                f"the log records no {name} period", param=param, hint="give the time in seconds from the log's start"
            )
        return float(spans[-1][1] if end else spans[0][0])
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        raise InputError(
            f"cannot read {value!r} as a time", param=param, hint="give seconds from the log's start, armed or flying"
        ) from None
    if not math.isfinite(seconds):
        raise InputError(f"{value!r} is not a time", param=param)
    return seconds


def _interpolate_attitude(att: Stream, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions (N, 4) scalar first at times ``t`` and which of them are valid (N,)."""
    ta, q = att.t, att.values
    ok = (t >= ta[0]) & (t <= ta[-1])
    if len(ta) < 2 or not ok.any():
        return np.zeros((len(t), 4)), np.zeros(len(t), dtype=bool)
    j = np.clip(np.searchsorted(ta, t), 1, len(ta) - 1)
    ok &= (ta[j] - ta[j - 1]) <= MAX_ATTITUDE_GAP_S
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    out = np.zeros((len(t), 4))
    if ok.any():
        out[ok] = Slerp(ta, rot)(t[ok]).as_quat()[:, [3, 0, 1, 2]]
    out[~ok] = [1.0, 0.0, 0.0, 0.0]
    return out, ok


def _nearest(stream: Stream, t: np.ndarray) -> tuple[np.ndarray, float]:
    """Nearest-in-time values (N,) of a scalar stream and the largest distance used (s)."""
    j = np.clip(np.searchsorted(stream.t, t), 1, max(len(stream.t) - 1, 1))
    if len(stream.t) == 1:
        return np.full(len(t), stream.values[0, 0]), float(np.max(np.abs(t - stream.t[0])))
    left = np.abs(t - stream.t[j - 1]) <= np.abs(stream.t[j] - t)
    idx = np.where(left, j - 1, j)
    return stream.values[idx, 0], float(np.max(np.abs(stream.t[idx] - t))) if len(t) else 0.0


def _stream_info(s: Stream) -> dict[str, Any]:
    return {
        "name": s.name,
        "n_samples": len(s.t),
        "rate_hz": s.rate_hz,
        "t_first_s": float(s.t[0]) if len(s.t) else None,
        "t_last_s": float(s.t[-1]) if len(s.t) else None,
    }


def build_recording(data: LogData, *, instance: int | None = None, time_from=None, time_to=None) -> Recording:
    """One magnetometer instance of ``data`` with the other streams on its times (see the module docstring)."""
    mag = choose_instance(data, instance)
    t0 = _bound(time_from, data, end=False, param="time_from")
    t1 = _bound(time_to, data, end=True, param="time_to")
    keep = np.ones(len(mag.t), dtype=bool)
    if t0 is not None:
        keep &= mag.t >= t0
    if t1 is not None:
        keep &= mag.t <= t1
    if not keep.any():
        span = f"{mag.t[0]:.1f}-{mag.t[-1]:.1f} s" if len(mag.t) else "empty"
        raise InputError(
            f"no magnetometer sample in the time window ({{param:time_from}}; the magnetometer spans {span})",
            where=data.source,
        )
    t = mag.t[keep]
    values = mag.values[keep]
    meta: dict[str, Any] = {
        "format": data.format,
        "autopilot": data.autopilot,
        "firmware": data.firmware,
        "instance": mag.instance,
        "instances_found": [
            {"instance": m.instance, "stream": m.name, "n_samples": len(m.t), "device_id": m.device_id}
            for m in data.mags
        ],
        "magnetometer": {**_stream_info(mag), "units": mag.units, "frame": mag.frame, "note": mag.note},
        "rejected": dict(mag.rejected),
        "window_s": [float(t[0]), float(t[-1])],
        "windows": {k: [list(map(float, w)) for w in v] for k, v in data.windows.items()},
        "start_utc": data.start_utc.isoformat() if data.start_utc else None,
        "applied_calibration": mag.applied.to_dict() if mag.applied else None,
        "notes": list(data.notes),
    }
    extra = {}
    if data.attitude is not None and len(data.attitude.t) >= 2:
        q, ok = _interpolate_attitude(data.attitude, t)
        meta["attitude"] = {**_stream_info(data.attitude), "interpolation": "slerp"}
        meta["rejected"]["no_attitude"] = int((~ok).sum())
        if ok.sum() >= 0.5 * len(t):
            t, values, q = t[ok], values[ok], q[ok]
            extra["attitude"] = q
        else:
            meta["notes"].append(
                f"the attitude covers only {int(ok.sum())} of {len(ok)} magnetometer samples: not used"
            )
    if data.position is not None and len(data.position.t):
        pos = np.column_stack([np.interp(t, data.position.t, data.position.values[:, i]) for i in range(3)])
        extra["position"] = pos
        meta["position"] = {**_stream_info(data.position), "interpolation": "linear"}
    for name in ("current", "throttle"):
        stream = getattr(data, name)
        if stream is not None and len(stream.t):
            extra[name], gap = _nearest(stream, t)
            meta[name] = {**_stream_info(stream), "interpolation": "nearest", "largest_gap_s": gap}
    for key in ("attitude", "position", "current", "throttle"):
        meta.setdefault(key, None)
    meta["n_samples"] = len(t)
    return Recording(mag=values, mag_units=mag.units, t=t, source=data.source, metadata=meta, **extra)


def select_window(rec: Recording, time_from, time_to) -> Recording:
    """The samples of ``rec`` with ``time_from`` ≤ t ≤ ``time_to`` (seconds on its time column)."""
    if rec.t is None:
        raise InputError("a time window ({param:time_from}) needs a time column (t)", where=rec.source)
    keep = np.ones(len(rec), dtype=bool)
    for value, param, cmp in ((time_from, "time_from", np.greater_equal), (time_to, "time_to", np.less_equal)):
        if value is None:
            continue
        if isinstance(value, str) and value.strip().lower() in WINDOW_NAMES:
            raise InputError(f"{value} needs a flight log (a CSV records no armed or flying period)", param=param)
        try:
            bound = float(value)
        except (TypeError, ValueError):
            raise InputError(f"cannot read {value!r} as seconds", param=param) from None
        keep &= cmp(rec.t, bound)
    if not keep.any():
        raise InputError("no sample in the time window ({param:time_from})", where=rec.source)
    return rec.subset(keep)
