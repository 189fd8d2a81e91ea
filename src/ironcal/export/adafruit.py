"""Adafruit_Sensor_Calibration: the JSON file its SDFat/flash backend loads (``sensor_calib.json``).

The convention (``Adafruit_Sensor_Calibration.cpp`` ``calibrate``): for a magnetic event, in µT (Adafruit
unified sensor units), ``m = softiron · (m − hardiron)`` with ``mag_softiron`` a full 3x3 matrix row by row.
``Adafruit_Sensor_Calibration_SDFat.cpp`` reads ``mag_hardiron`` (3), ``mag_softiron`` (9), ``mag_field``,
``gyro_zerorate`` (3) and ``accel_zerog`` (3) from the file into float32. Exact for any calibration in µT.
The document is parsed into a ``StaticJsonDocument<512>``, so the file carries no other keys (no room for
metadata): what it is comes from the command's report. The EEPROM backend stores a symmetric matrix only
(the MotionCal packet layout): use ``--to motioncal`` for it.
"""

import json

import numpy as np

from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.export.common import Exported, Options, converted, number, require_float32
from ironcal.export.importing import ImportOptions, imported

NAME = "adafruit"


def write(cal: Calibration, opts: Options) -> Exported:
    """The JSON text (µT; accelerometer and gyroscope entries 0)."""
    c = converted(cal, "uT", "uT", opts, "Adafruit_Sensor_Calibration")
    require_float32({"offset": c.offset, "matrix": c.matrix, "field_norm": c.field_norm}, "Adafruit_Sensor_Calibration")
    hard = ", ".join(number(v) for v in c.offset)
    soft = ", ".join(number(v) for v in c.matrix.ravel())
    text = (
        f'{{"mag_hardiron": [{hard}], "mag_softiron": [{soft}], "mag_field": {number(c.field_norm)}, '
        '"gyro_zerorate": [0, 0, 0], "accel_zerog": [0, 0, 0]}\n'
    )
    exported = Exported(
        NAME,
        text,
        values={
            "mag_hardiron": c.offset.tolist(),
            "mag_softiron": c.matrix.ravel().tolist(),
            "mag_field": c.field_norm,
        },
    )
    exported.notes.append("units: µT (the sensor event's magnetic field), the sensor's axes; softiron row-major")
    return exported


def read(data: bytes, opts: ImportOptions) -> Calibration:
    """A calibration from the JSON file (µT); missing entries take the library's defaults."""
    try:
        doc = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not valid JSON: {exc}", where=opts.source, hint="give the sensor_calib.json file") from None
    if not isinstance(doc, dict) or "mag_hardiron" not in doc:
        raise InputError(
            "not an Adafruit_Sensor_Calibration file (no mag_hardiron)",
            where=opts.source,
            hint="give the JSON its saveCalibration() wrote",
        )
    hard: np.ndarray | None
    soft: np.ndarray | None
    try:
        hard = np.array(doc["mag_hardiron"], dtype=float)
        soft = np.array(doc.get("mag_softiron", [1, 0, 0, 0, 1, 0, 0, 0, 1]), dtype=float)
        field = float(doc.get("mag_field", 0.0))
    except (TypeError, ValueError):
        hard = soft = None
        field = 0.0
    if hard is None or soft is None or hard.shape != (3,) or soft.shape != (9,):
        raise InputError(
            "mag_hardiron must hold 3 numbers and mag_softiron 9", where=opts.source, hint="the file is damaged"
        )
    return imported(NAME, hard, soft.reshape(3, 3), "uT", field, "the file's mag_field", opts, "the sensor's axes")
