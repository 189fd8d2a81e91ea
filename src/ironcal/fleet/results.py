"""The results table of a batch: one row per recording, its columns, and ``results.parquet`` / ``results.csv``.

A row is a plain dict (JSON-ready values, None where there is nothing) with the keys of :data:`COLUMNS`.
:func:`row_from_calibration` makes the row of a calibration; a refused or unreadable recording keeps
``status`` and ``reason`` and None in the fit's columns. Both files hold the same columns in the same
order: ``results.parquet`` (pyarrow: typed, ``warnings`` a list of strings) and ``results.csv`` (floats
written with every digit, ``warnings`` joined by ``" | "``, None an empty cell).
"""

import csv
import io
import math
import os
from pathlib import Path

import numpy as np

from ironcal.atomic import atomic_write
from ironcal.calibration import Calibration
from ironcal.errors import InputError

#: Status of a row: calibrated; refused (the data cannot support a calibration: the fit's reason);
#: error (the file cannot be read or used, or the worker running it died).
STATUSES = ("ok", "refused", "error")

#: (name, type, meaning) of every column, in order. Types: str, int, float, bool, list (of str).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("device_id", "str", "the device: the manifest's device_id, else the file name without its suffix"),
    ("path", "str", "the recording (absolute path)"),
    ("content_sha256", "str", "SHA-256 of the recording's bytes (and of the accelerometer file's, when one is given)"),
    ("options_key", "str", "digest of the fit and read options (--resume redoes a row when it changes)"),
    ("status", "str", "ok, refused (the data cannot support a calibration) or error (unreadable, or a crash)"),
    ("reason", "str", "why a row is refused or an error (the message `ironcal fit` would print)"),
    ("samples", "int", "rows in the recording"),
    ("samples_used", "int", "samples the fit used (overflowed samples and gross outliers left out)"),
    ("method", "str", "fit method"),
    ("model", "str", "calibration model (offset, diagonal, full); empty for --method paper"),
    ("horizontal_only", "bool", "a level-turn calibration (valid while the device is level)"),
    ("axes", "str", "axis map applied to put the output in the accelerometer's axes (empty: none)"),
    ("input_units", "str", "units of the raw magnetometer samples and of the offset"),
    ("output_units", "str", "units of the calibrated field and of field_norm"),
    *((f"offset_{a}", "float", f"offset c, {a} (input units)") for a in "xyz"),
    *(
        (f"matrix_{i}{j}", "float", f"matrix M row {i} column {j}: calibrated = M (raw - c)")
        for i in (1, 2, 3)
        for j in (1, 2, 3)
    ),
    ("field_norm", "float", "radius of the calibrated sphere (output units)"),
    ("anisotropy_percent", "float", "soft-iron and scale size: longest over shortest axis of the raw ellipsoid, -1, %"),
    ("spread_before_percent", "float", "|B| std/mean of the raw samples, %"),
    ("spread_after_percent", "float", "|B| std/mean of the calibrated samples, %"),
    ("dip_spread_deg", "float", "std of the dip angle over the quasi-static samples, degrees (with an accelerometer)"),
    ("inclination_deg", "float", "inclination the fit used or estimated, degrees"),
    ("heading_error_deg", "float", "predicted RMS heading error of the calibration, degrees"),
    ("failed_checks", "str", "quality checks that failed, joined by ' | '"),
    ("warnings", "list", "the fit's warnings"),
    ("flagged", "bool", "refused, error, or out of family (see flag_reason and fleet.html)"),
    ("flag_reason", "str", "why the row is flagged"),
    ("resumed", "bool", "the calibration was already in cal/ with the same content hash and options (--resume)"),
    ("duration_s", "float", "time the worker took to read and fit the recording, s (kept by --resume)"),
)
NAMES = tuple(name for name, _, _ in COLUMNS)
TYPES = {name: kind for name, kind, _ in COLUMNS}
WARNING_SEPARATOR = " | "

#: The batch folder's tables (beside ``cal/``).
RESULTS_PARQUET, RESULTS_CSV = "results.parquet", "results.csv"


def empty_row(device_id: str, path: str, **values) -> dict:
    """A row with every column None but the ones given."""
    row = dict.fromkeys(NAMES)
    row.update(flagged=False, resumed=False)
    row.update(device_id=device_id, path=path, **values)
    return row


def failed_row(device_id: str, path: str, status: str, reason: str, **values) -> dict:
    """The row of a recording that could not be calibrated (``status`` "refused" or "error")."""
    return empty_row(device_id, path, status=status, reason=reason, warnings=[], **values)


def anisotropy_percent(matrix: np.ndarray) -> float:
    """Largest over smallest singular value of the calibration matrix (3, 3), minus 1, in %: 0 for a sphere."""
    s = np.linalg.svd(np.asarray(matrix, dtype=float), compute_uv=False)
    return float(100.0 * (s[0] / s[-1] - 1.0))


def row_from_calibration(cal: Calibration) -> dict:
    """The fit's columns of ``cal`` (status ok)."""
    quality = cal.quality
    dip = next((q.value for q in quality if q.check == "dip angle spread"), None)
    details = cal.extra.get("details", {})
    row = {
        "status": "ok",
        "reason": None,
        "samples_used": int(cal.n_samples),
        "method": cal.method,
        "model": cal.extra.get("model"),
        "horizontal_only": bool(cal.extra.get("horizontal_only", False)),
        "axes": cal.extra.get("axes"),
        "input_units": cal.input_units,
        "output_units": cal.output_units,
        **{f"offset_{a}": float(v) for a, v in zip("xyz", cal.offset)},
        **{f"matrix_{i + 1}{j + 1}": float(cal.matrix[i, j]) for i in range(3) for j in range(3)},
        "field_norm": float(cal.field_norm),
        "anisotropy_percent": anisotropy_percent(cal.matrix),
        "spread_before_percent": _float(cal.residuals.get("before", {}).get("spread_percent")),
        "spread_after_percent": _float(cal.residuals.get("after", {}).get("spread_percent")),
        "dip_spread_deg": _float(dip),
        "inclination_deg": _float(details.get("inclination_deg", details.get("inclination_given_deg"))),
        "heading_error_deg": cal.uncertainty.heading_deg_rms,
        "failed_checks": WARNING_SEPARATOR.join(q.check for q in quality if not q.passed) or None,
        "warnings": cal.warnings,
    }
    return row


def _float(value) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def offset_of(row: dict) -> np.ndarray:
    """The offset (3,) of an ok row, input units."""
    return np.array([row[f"offset_{a}"] for a in "xyz"], dtype=float)


def matrix_of(row: dict) -> np.ndarray:
    """The matrix (3, 3) of an ok row."""
    return np.array([[row[f"matrix_{i}{j}"] for j in (1, 2, 3)] for i in (1, 2, 3)], dtype=float)


# ---------------------------------------------------------------- the two files


def write_results(rows: list[dict], folder: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``results.parquet`` and ``results.csv`` in ``folder`` atomically; returns their paths."""
    out = Path(folder)
    parquet, text = out / RESULTS_PARQUET, out / RESULTS_CSV
    _write_parquet(rows, parquet)
    with atomic_write(text) as f:
        f.write(to_csv(rows))
    return parquet, text


def _arrow_schema():
    import pyarrow as pa

    kinds = {"str": pa.string(), "int": pa.int64(), "float": pa.float64(), "bool": pa.bool_()}
    kinds["list"] = pa.list_(pa.string())
    return pa.schema([(name, kinds[kind]) for name, kind, _ in COLUMNS])


def _write_parquet(rows: list[dict], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{k: r.get(k) for k in NAMES} for r in rows], schema=_arrow_schema())
    with atomic_write(path, "wb") as f:
        pq.write_table(table, f)


def to_csv(rows: list[dict]) -> str:
    """The rows as CSV text with a header."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(NAMES)
    for r in rows:
        w.writerow([_cell(r.get(k), TYPES[k]) for k in NAMES])
    return buf.getvalue()


def _cell(value, kind: str) -> str:
    if value is None:
        return ""
    if kind == "list":
        return WARNING_SEPARATOR.join(value)
    if kind == "bool":
        return "true" if value else "false"
    if kind == "float":
        return repr(float(value))  # every digit: reading the CSV gives the same number back
    return str(value)


def read_results(folder: str | os.PathLike) -> list[dict]:
    """The rows of a batch folder: ``results.parquet`` when pyarrow is installed, else ``results.csv``."""
    out = Path(folder)
    parquet, text = out / RESULTS_PARQUET, out / RESULTS_CSV
    if not out.is_dir():
        raise InputError(
            "no such folder" if not out.exists() else "is not a folder", where=str(out), hint="give a batch folder"
        )
    if not parquet.is_file() and not text.is_file():
        raise InputError(
            "not a batch folder (no results.parquet or results.csv)",
            where=str(out),
            hint="give a folder written by `ironcal batch`",
        )
    try:
        import pyarrow.parquet as pq
    except ImportError:
        pq = None
    if pq is not None and parquet.is_file():
        try:
            return pq.read_table(parquet).to_pylist()
        except Exception as exc:  # pyarrow's errors have no common base class
            raise InputError(f"cannot read the table: {exc}", where=str(parquet)) from None
    return _read_csv(text)


def _read_csv(path: Path) -> list[dict]:
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            missing = [k for k in ("device_id", "status") if k not in (reader.fieldnames or [])]
            if missing:
                raise InputError(f"not a results table: no column {', '.join(missing)}", where=str(path))
            return [{k: _parse(row.get(k, ""), TYPES[k]) for k in NAMES} for row in reader]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read the table: {exc}", where=str(path)) from None
    except ValueError as exc:
        raise InputError(f"a cell is not of its column's type: {exc}", where=str(path)) from None


def _parse(text: str | None, kind: str):
    if text is None or (text == "" and kind != "list"):
        return None
    if kind == "list":
        return text.split(WARNING_SEPARATOR) if text else []
    if kind == "bool":
        return text == "true"
    if kind == "int":
        return int(text)
    if kind == "float":
        value = float(text)
        return value if math.isfinite(value) else None
    return text
