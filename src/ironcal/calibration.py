"""The calibration: what a fit produces, how it is applied, and its versioned JSON file.

``calibrated = matrix · (raw − offset)``, with ``offset`` (3,) in the input units, ``matrix``
(3, 3) in output units per input unit, and calibrated vectors of length ≈ ``field_norm`` (output
units), in the sensor's axes as recorded unless the file says otherwise.

File format ``ironcal-calibration`` version 1 (JSON object). Required keys, read by other tools::

    format      "ironcal-calibration"
    version     1
    offset      [ox, oy, oz]                      input units
    matrix      [[m11, m12, m13], [...], [...]]   row-major list of rows
    field_norm  F                                 output units
    units       {"input": "uT", "output": "uT"}
    method      "paper", ...
    n_samples   samples used by the fit
    residuals   {"before": stats of |raw|, "after": stats of |calibrated|}

Optional keys (``details``, ``field``, ``source``, ``created``, and what later versions of ironcal
add) are kept when a file is loaded and saved again.
"""

import json
import math
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from ironcal import __version__, vectors
from ironcal.atomic import atomic_write, check_output_path
from ironcal.calibration_schema import MAX_COUNT, check_optional
from ironcal.errors import CalibrationError, InputError
from ironcal.fit.extreme import SENSOR_REACH_UT
from ironcal.units import convert_mag, mag_unit

FORMAT = "ironcal-calibration"
VERSION = 1
_REQUIRED = ("offset", "matrix", "field_norm", "units", "method", "n_samples", "residuals")


def _number(value) -> float | None:
    return float(value) if _finite_number(value) else None


@dataclass(frozen=True)
class QualityCheck:
    """One quality check of a fit: its ``value`` against ``threshold`` (a number, a rule in words, or
    None), the ``unit`` of both, and whether it ``passed``."""

    check: str
    value: float | int | str | None
    threshold: float | str | None
    unit: str
    passed: bool

    @classmethod
    def of(cls, entry: dict) -> "QualityCheck":
        return cls(
            check=str(entry.get("check", "")),
            value=entry.get("value"),
            threshold=entry.get("threshold"),
            unit=str(entry.get("unit", "")),
            passed=bool(entry.get("passed", False)),
        )


@dataclass(frozen=True)
class Uncertainty:
    """The predicted RMS errors of a calibration, from its parameter covariance.

    ``heading_deg_rms`` heading (degrees; None when the fit cannot say, see ``heading_condition``),
    ``direction_deg_rms`` field direction (degrees), ``field_rms`` |B| in ``field_rms_units``,
    ``alignment_deg_rms`` the rotation to the accelerometer (degrees), ``noise_sigma`` the residual
    noise per sample in ``noise_sigma_units``; ``basis`` how they were computed.
    """

    heading_deg_rms: float | None = None
    heading_condition: str | None = None
    direction_deg_rms: float | None = None
    field_rms: float | None = None
    field_rms_units: str | None = None
    alignment_deg_rms: float | None = None
    noise_sigma: float | None = None
    noise_sigma_units: str | None = None
    basis: str | None = None

    @classmethod
    def of(cls, entry) -> "Uncertainty":
        if not isinstance(entry, dict):
            return cls()
        text: dict[str, Any] = {
            k: entry.get(k) if isinstance(entry.get(k), str) else None
            for k in ("heading_condition", "field_rms_units", "noise_sigma_units", "basis")
        }
        numbers: dict[str, Any] = {
            k: _number(entry.get(k))
            for k in ("heading_deg_rms", "direction_deg_rms", "field_rms", "alignment_deg_rms", "noise_sigma")
        }
        return cls(**text, **numbers)


@dataclass
class Calibration:
    """A magnetometer calibration: ``calibrated = matrix @ (raw - offset)``.

    ``offset`` (3,) input units; ``matrix`` (3, 3) output/input units; ``field_norm`` output
    units; ``residuals`` holds the |B| statistics before and after (see :func:`norm_stats`);
    ``extra`` holds every other key of the file.
    """

    offset: np.ndarray
    matrix: np.ndarray
    field_norm: float
    input_units: str
    output_units: str
    method: str
    n_samples: int
    residuals: dict
    extra: dict = field(default_factory=dict)

    def apply(self, raw, units: str | None = None) -> np.ndarray:
        """Calibrate ``raw``; returns (N, 3) in the output units.

        ``raw`` a :class:`~ironcal.recording.Recording` (its magnetometer, converted from the
        recording's units to the calibration's input units) or samples (N, 3) in ``units`` (default:
        the input units; ``"uT"``, ``"nT"``, ``"G"``, ``"mG"`` convert, ``"counts"`` must match).
        """
        from ironcal.recording import Recording

        if isinstance(raw, Recording):
            samples, units, where = raw.mag, raw.mag_units, raw.source
        else:
            samples, where = np.asarray(raw, dtype=float), None
        if units is not None and units != self.input_units:
            samples = convert_mag(samples, mag_unit(units, where=where), self.input_units, where=where)
        return vectors.affine(samples, self.offset, self.matrix)  # (samples - offset) @ matrix.T, bit for bit

    @property
    def quality(self) -> list["QualityCheck"]:
        """The quality checks of the fit (empty for a fit that makes none, such as ``method="paper"``)."""
        return [QualityCheck.of(q) for q in self.extra.get("quality", []) if isinstance(q, dict)]

    @property
    def warnings(self) -> list[str]:
        """The fit's warnings, each a sentence saying what to do."""
        return [w for w in self.extra.get("warnings", []) if isinstance(w, str)]

    @property
    def uncertainty(self) -> "Uncertainty":
        """The predicted errors (every figure None when the fit gives none)."""
        return Uncertainty.of(self.extra.get("uncertainty"))

    def to_dict(self) -> dict:
        """The JSON object of the calibration file."""
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "offset": [float(v) for v in self.offset],
            "matrix": [[float(v) for v in row] for row in self.matrix],
            "field_norm": float(self.field_norm),
            "units": {"input": self.input_units, "output": self.output_units},
            "method": self.method,
            "n_samples": int(self.n_samples),
            "residuals": self.residuals,
        }
        doc.update({k: v for k, v in self.extra.items() if k not in doc})
        doc.setdefault("created", datetime.now(UTC).isoformat(timespec="seconds"))
        doc.setdefault("ironcal_version", __version__)
        return doc

    def checked(self, where: str | None = None) -> str:
        """The calibration file's text, after the checks of :meth:`from_dict` (the ones a file read back
        gets); raises :class:`CalibrationError` when the calibration is not one (a value not finite, a
        singular matrix: a numerical failure of whatever made it), so that none is ever written or returned."""
        try:
            text = json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
            Calibration.from_dict(json.loads(text), where=where or "the calibration")
        except (ValueError, TypeError) as exc:
            reason = "a value is not a finite number" if isinstance(exc, ValueError) else str(exc)
            raise CalibrationError(
                f"the result is not a valid calibration: {reason}",
                where=where,
                hint="the samples are probably far outside a magnetometer's range: check the recording",
            ) from None
        except InputError as exc:
            raise CalibrationError(
                f"the result is not a valid calibration: {exc.message}",
                where=where,
                hint="the samples are probably far outside a magnetometer's range: check the recording",
            ) from None
        return text

    def save(self, path: str | os.PathLike, *, force: bool = False, inputs: tuple = (), sync_name: bool = True) -> None:
        """Write the calibration file atomically; refuses an existing file unless ``force``, and a calibration
        that would not read back (:meth:`checked`: nothing is written then). ``sync_name``: see
        :func:`ironcal.atomic.atomic_write`."""
        out = check_output_path(path, force=force, inputs=inputs)
        text = self.checked(str(out))
        with atomic_write(out, sync_name=sync_name) as f:
            f.write(text)

    @classmethod
    def from_dict(cls, doc: dict, where: str = "<calibration>") -> "Calibration":
        """Validate a calibration object; raises :class:`InputError` naming the bad key."""
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise InputError(
                f'not an ironcal calibration (the "format" key is not "{FORMAT}")',
                where=where,
                hint="pass a file written by `ironcal fit`",
            )
        version = doc.get("version")
        if not _is_int(version) or not 1 <= version <= VERSION:
            raise InputError(
                f"calibration file version {version!r} is not supported (this ironcal reads version {VERSION})",
                where=where,
                hint="upgrade ironcal to read newer files",
            )
        missing = [k for k in _REQUIRED if k not in doc]
        if missing:
            raise InputError(f"calibration file lacks the key(s) {', '.join(missing)}", where=where)
        offset = _array(doc, "offset", (3,), where)
        matrix = _array(doc, "matrix", (3, 3), where)
        if not np.linalg.cond(matrix) < 1e12:
            raise InputError('"matrix" is singular, it cannot be a calibration', where=where)
        units = doc["units"]
        if not isinstance(units, dict) or not {"input", "output"} <= units.keys():
            raise InputError('"units" must be an object with "input" and "output"', where=where)
        for key in ("input", "output"):
            if not isinstance(units[key], str):
                raise InputError(f'"units.{key}" must be a unit name such as "uT"', where=where)
            try:
                units[key] = mag_unit(units[key])
            except InputError as exc:
                raise InputError(f'unknown unit {units[key]!r} in "units.{key}"', where=where, hint=exc.hint) from None
        norm = doc["field_norm"]
        if not _finite_number(norm) or norm <= 0:
            raise InputError('"field_norm" must be a positive number', where=where)
        if not _is_int(doc["n_samples"]) or not 0 <= doc["n_samples"] < MAX_COUNT:
            raise InputError('"n_samples" must be a whole number', where=where)
        if not isinstance(doc["residuals"], dict):
            raise InputError('"residuals" must be an object', where=where)
        if not isinstance(doc["method"], str):
            raise InputError('"method" must be a text such as "auto"', where=where)
        check_optional(doc, where)
        _check_reach(offset, matrix, units["input"], where)
        return cls(
            offset=offset,
            matrix=matrix,
            field_norm=float(norm),
            input_units=units["input"],
            output_units=units["output"],
            method=str(doc["method"]),
            n_samples=doc["n_samples"],
            residuals=doc["residuals"],
            extra={k: v for k, v in doc.items() if k not in _REQUIRED},
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Calibration":
        """Read and validate a calibration file."""
        p = Path(path)
        if not p.is_file():
            raise InputError("calibration file not found", where=str(p))
        try:
            text = p.read_text(encoding="utf-8-sig")
            doc = json.loads(text, parse_constant=_refuse_constant)
        except _NotJsonNumber as exc:
            line, column = _position(text, exc.name)
            raise InputError(
                f"not valid JSON: {exc.name} is not a JSON number (a value that was not finite was written)",
                where=f"{p}:{line}:{column}",
                hint="fit the recording again, or repair the file",
            ) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"not valid JSON: {exc.msg}", where=f"{p}:{exc.lineno}:{exc.colno}") from None
        except UnicodeDecodeError:
            raise InputError("not a UTF-8 text file", where=str(p)) from None
        except RecursionError:
            raise InputError("not a calibration: nested too deeply", where=str(p)) from None
        except ValueError:  # an integer of more digits than Python converts (4300)
            raise InputError(
                "not a calibration: a number has thousands of digits",
                where=str(p),
                hint="repair the file, or fit the recording again",
            ) from None
        except OSError as exc:
            raise InputError(f"cannot read the file: {exc.strerror}", where=str(p)) from None
        return cls.from_dict(doc, where=str(p))


class _NotJsonNumber(ValueError):
    """NaN, Infinity or -Infinity in a file: Python's json reads them, JSON has no such numbers."""

    def __init__(self, name: str):
        super().__init__(name)
        self.name = name


def _refuse_constant(name: str):
    raise _NotJsonNumber(name)


def _position(text: str, name: str) -> tuple[int, int]:
    """Line and column (1-based) of the first ``name`` outside a string in ``text`` (1, 1 if not found)."""
    import re

    match = re.search(rf'(?<![\w"]){re.escape(name)}(?![\w"])', text)
    if match is None:
        return 1, 1
    line = text.count("\n", 0, match.start()) + 1
    return line, match.start() - (text.rfind("\n", 0, match.start()) + 1) + 1


#: Readings in counts a calibration must turn into finite values: a 20-bit ADC's (in physical units, the
#: widest magnetometer's range, :data:`ironcal.fit.extreme.SENSOR_REACH_UT`).
SENSOR_REACH_COUNTS = 2.0**20


def _check_reach(offset: np.ndarray, matrix: np.ndarray, input_units: str, where: str) -> None:
    """Refuse a calibration that gives a non-finite field for some reading within a sensor's range: the map is
    affine, so the largest output over the box of readings is at one of its corners."""
    reach = (
        SENSOR_REACH_COUNTS
        if input_units == "counts"
        else float(convert_mag(np.array(SENSOR_REACH_UT), "uT", input_units))
    )
    corners = reach * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        out = (corners - offset) @ matrix.T
        finite = np.all(np.isfinite(out)) and np.all(np.isfinite(np.linalg.norm(out, axis=1)))
    if not finite:
        raise InputError(
            f'"matrix" and "offset" give a non-finite field for readings within a sensor\'s range (±{reach:g} '
            f"{input_units})",
            where=where,
            hint="the values are far beyond any magnetometer's: repair the file or fit the recording again",
        )


def _finite_number(value) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _is_int(value) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def _array(doc: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    try:
        value = np.array(doc[key], dtype=float)
    except (TypeError, ValueError, OverflowError):
        value = None
    if value is None or value.shape != shape or not np.all(np.isfinite(value)):
        raise InputError(f'"{key}" must be {"x".join(map(str, shape))} finite numbers', where=where)
    return value


def norm_stats(v: np.ndarray, units: str) -> dict:
    """Statistics of |v| for vectors v (N, 3): mean, std, min, max (``units``) and spread = std/mean in %.

    The spread is None when the mean is 0.
    """
    return vectors.length_stats(v, units)
