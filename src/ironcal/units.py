"""Units of the quantities in a recording, and their conversions.

Magnetometer data keep the units they were recorded in (a calibration's offset is in input units);
accelerometer data are converted to g and gyroscope data to deg/s when their units are known.
"""

import numpy as np

from ironcal.errors import InputError

#: Magnetometer units and their size in microtesla ("counts" has no known size).
MAG_UNITS_UT: dict[str, float | None] = {"uT": 1.0, "nT": 1e-3, "G": 100.0, "mG": 0.1, "counts": None}
#: Accelerometer units and their size in g (standard gravity, 9.80665 m/s^2).
ACCEL_UNITS_G: dict[str, float | None] = {"g": 1.0, "m/s2": 1 / 9.80665, "mg": 1e-3, "counts": None}
#: Gyroscope units and their size in degrees per second.
GYRO_UNITS_DPS: dict[str, float | None] = {"dps": 1.0, "rad/s": 57.29577951308232, "counts": None}

_ALIASES = {
    "ut": "uT",
    "µt": "uT",
    "μt": "uT",
    "microtesla": "uT",
    "nt": "nT",
    "nanotesla": "nT",
    "g": "G",
    "gauss": "G",
    "gs": "G",
    "ga": "G",
    "mg": "mG",
    "mgauss": "mG",
    "milligauss": "mG",
    "counts": "counts",
    "count": "counts",
    "lsb": "counts",
    "raw": "counts",
}
_ACCEL_ALIASES = {
    "g": "g",
    "m/s2": "m/s2",
    "m/s^2": "m/s2",
    "ms2": "m/s2",
    "mps2": "m/s2",
    "mg": "mg",
    "counts": "counts",
    "lsb": "counts",
    "raw": "counts",
}
_GYRO_ALIASES = {
    "dps": "dps",
    "deg/s": "dps",
    "°/s": "dps",
    "degs": "dps",
    "rad/s": "rad/s",
    "rads": "rad/s",
    "counts": "counts",
    "lsb": "counts",
    "raw": "counts",
}


def _lookup(text: str, aliases: dict[str, str], kind: str, where: str | None) -> str:
    key = text.strip().lower().replace(" ", "")
    if key in aliases:
        return aliases[key]
    choices = ", ".join(sorted(set(aliases.values())))
    raise InputError(f"unknown {kind} unit {text!r}", where=where, hint=f"use one of: {choices}")


def mag_unit(text: str, where: str | None = None) -> str:
    """Return the canonical magnetometer unit for ``text`` ('uT', 'nT', 'G', 'mG' or 'counts')."""
    return _lookup(text, _ALIASES, "magnetometer", where)


def accel_unit(text: str, where: str | None = None) -> str:
    """Return the canonical accelerometer unit for ``text`` ('g', 'm/s2', 'mg' or 'counts')."""
    return _lookup(text, _ACCEL_ALIASES, "accelerometer", where)


def gyro_unit(text: str, where: str | None = None) -> str:
    """Return the canonical gyroscope unit for ``text`` ('dps', 'rad/s' or 'counts')."""
    return _lookup(text, _GYRO_ALIASES, "gyroscope", where)


def parse_field_ut(text: str, where: str | None = "--field") -> float:
    """Parse a field magnitude such as ``40.4``, ``40.4uT``, ``40401nT`` or ``0.404G``; returns µT.

    A bare number is in µT.
    """
    s = text.strip()
    number = s.rstrip("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZµμ ")
    unit = s[len(number) :].strip() or "uT"
    try:
        value = float(number)
    except ValueError:
        raise InputError(
            f"cannot read {text!r} as a field magnitude",
            where=where,
            hint="give a number of µT, or a number with a unit: 40.4uT, 40401nT, 0.404G",
        ) from None
    size = MAG_UNITS_UT[mag_unit(unit, where=where)]
    if size is None:
        raise InputError("a field magnitude needs a physical unit, not counts", where=where)
    if not 0.1 <= value * size <= 1e4:
        raise InputError(
            f"{text!r} is not a plausible field magnitude (expected 0.1 uT to 10 mT; the Earth's field is 22 to 67 uT)",
            where=where,
        )
    return value * size


def convert_mag(values: np.ndarray, from_units: str, to_units: str, *, where: str | None = None) -> np.ndarray:
    """Magnetometer ``values`` (any shape) from ``from_units`` to ``to_units`` (canonical names).

    The one conversion between a recording's units and a calibration's: raises :class:`InputError`
    when either is ``counts`` (no known size) and they differ.
    """
    if from_units == to_units:
        return np.asarray(values, dtype=float)
    have, want = MAG_UNITS_UT[from_units], MAG_UNITS_UT[to_units]
    if have is None or want is None:
        raise InputError(
            f"the samples are in {from_units} but the calibration expects {to_units}",
            where=where,
            hint=f"declare the recording's units ({{param:mag_units}} {to_units}) if that is what it holds, "
            "or use a calibration fitted to data in the same units",
        )
    return np.asarray(values, dtype=float) * (have / want)
