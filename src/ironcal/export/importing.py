"""Reading a target's calibration back: :class:`ImportOptions` and :func:`imported`, which every reader
(``read`` of ardupilot, px4, adafruit, motioncal, magneto) ends with."""

import math
from dataclasses import dataclass

import numpy as np

from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.export.common import require_finite
from ironcal.units import MAG_UNITS_UT, mag_unit


@dataclass(frozen=True)
class ImportOptions:
    """Choices of an import: ``units`` of the calibration to write (for Magneto, the unit its numbers are
    in), ``instance`` the autopilot's compass slot, ``field_norm`` the field magnitude in µT when the source
    stores none, ``source`` the file's name."""

    units: str | None = None
    instance: int | None = None
    field_uT: float | None = None
    source: str = "<file>"


def imported(
    fmt: str,
    offset: np.ndarray,
    matrix: np.ndarray,
    unit: str,
    field_norm: float | None,
    field_source: str,
    opts: ImportOptions,
    frame: str,
    extra: dict | None = None,
) -> Calibration:
    """A :class:`Calibration` from a target's numbers in ``unit`` (input and output), converted to
    ``opts.units``; ``field_norm`` in ``unit`` (None: ``opts.field_uT``, else refused)."""
    offset, matrix = np.asarray(offset, dtype=float), np.asarray(matrix, dtype=float)
    require_finite({"offset": offset, "matrix": matrix}, fmt)
    if not np.linalg.cond(matrix) < 1e12:
        raise InputError(
            f"the {fmt} correction matrix is singular", where=opts.source, hint="the file holds no usable calibration"
        )
    want = unit if opts.units is None else mag_unit(opts.units, where="--units")
    m = 1.0
    if want != unit:
        a, b = MAG_UNITS_UT[unit], MAG_UNITS_UT[want]
        if a is None or b is None:
            raise InputError(
                f"{fmt} stores {unit}; it cannot be converted to {want}", where="--units", hint="give a physical unit"
            )
        m = a / b
    if opts.field_uT is not None:
        size = MAG_UNITS_UT[want]
        if size is None:
            raise InputError(
                "--field needs a calibration in a physical unit, not counts", where="--field", hint="give --units uT"
            )
        norm, field_source = opts.field_uT / size, "--field"
    elif field_norm is not None and field_norm > 0 and math.isfinite(field_norm):
        norm = field_norm * m
    else:
        raise InputError(
            f"{fmt} stores no field magnitude", where=opts.source, hint="give the local field with --field (µT)"
        )
    record: dict[str, str | bool | None] = {"format": fmt, "file": opts.source, "field_norm": field_source}
    if field_source.startswith("assumed"):
        record["field_norm_assumed"] = True
    extra = dict(extra or {})
    motor = extra.pop("motor_compensation", None)
    out = {"frame": frame, "imported": {**record, **extra}}
    if motor is not None:
        out["motor_compensation"] = {**motor, "coefficients": [float(v) * m for v in motor["coefficients"]]}
    return Calibration(
        offset=offset * m,
        matrix=matrix,
        field_norm=float(norm),
        input_units=want,
        output_units=want,
        method=f"imported from {fmt}",
        n_samples=0,
        residuals={},
        extra=out,
    )


def parse_float(text: str, name: str, where: str) -> float:
    """A finite number from a file, or :class:`InputError` naming it."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InputError(f"{name} is not a finite number ({text!r})", where=where, hint="the file is damaged")
    return value
