"""Recordings: the samples of one session, read from and written to CSV.

A CSV file has an optional header naming its columns and comment lines starting with ``#``.
Recognised column names (case-insensitive; other columns are ignored):

=========================  ===============================================  ==================
quantity                   names                                            unit
=========================  ===============================================  ==================
time                       ``t``, ``time``, ``timestamp``                   s
magnetometer               ``mx my mz``, ``mag_x``, ``Magnetometer X (uT)``  see below
accelerometer              ``ax ay az``, ``acc_x``, ``Accelerometer X (g)``  g (converted)
gyroscope                  ``gx gy gz``, ``gyro_x``, ``Gyroscope X (deg/s)`` deg/s (converted)
temperature                ``temp``, ``temperature``                        degC
AK8963 overflow flag       ``hofl``, ``overflow``                           0 or 1
=========================  ===============================================  ==================

A unit may follow a name as a suffix (``mx_uT``, ``mx_gauss``) or in brackets (``mx (uT)``), or be
declared for all columns of a kind in a comment line ``# units: mag=uT accel=g gyro=dps``. An explicit
``--units`` on the command line wins, and a conflict with the file is an error.

Files without a header hold three or more numeric columns separated by commas, spaces or tabs: the
first three are ``mx my mz`` unless the caller names the columns. Lines of text before the header
(a logger's preamble) are skipped.
"""

import csv
import io
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ironcal import csv_region, vectors
from ironcal.atomic import atomic_write, check_output_path
from ironcal.csv_write import check_finite, write_table
from ironcal.errors import InputError, mention
from ironcal.units import ACCEL_UNITS_G, GYRO_UNITS_DPS, accel_unit, gyro_unit, mag_unit

#: The fields of a :class:`Recording` that hold one value per sample.
_PER_SAMPLE = (
    *("mag", "t", "accel", "gyro", "temp", "overflow", "line_numbers"),
    *("attitude", "position", "current", "throttle"),
)


@dataclass(frozen=True, eq=False)
class Recording:
    """Samples of one session, in the sensor's own axes.

    ``mag`` (N, 3) in ``mag_units``; ``t`` (N,) seconds; ``accel`` (N, 3) specific force in
    ``accel_units`` ("g" or "counts"); ``gyro`` (N, 3) in ``gyro_units`` ("dps" or "counts");
    ``temp`` (N,) degC; ``overflow`` (N,) bool, the AK8963's HOFL flag. Optional arrays are None.

    From a vehicle (flight logs, or the CSV columns ``qw,qx,qy,qz``, ``lat,lon,alt_m``, ``current``,
    ``throttle``): ``attitude`` (N, 4) the body-to-NED attitude quaternion, Hamilton, scalar first
    [qw, qx, qy, qz] (``v_ned = R(q) v_body``); ``position`` (N, 3) geodetic latitude and longitude
    (degrees, WGS-84) and height (m above the ellipsoid); ``current`` (N,) battery current, A;
    ``throttle`` (N,) 0–1. ``metadata`` says where the samples came from (for a log: the streams,
    instances, time span, rates and the calibration the autopilot had already applied; see
    :mod:`ironcal.logs`).
    """

    mag: np.ndarray
    mag_units: str = "counts"
    t: np.ndarray | None = None
    accel: np.ndarray | None = None
    accel_units: str = "g"
    gyro: np.ndarray | None = None
    gyro_units: str = "dps"
    temp: np.ndarray | None = None
    overflow: np.ndarray | None = None
    source: str = "<memory>"
    line_numbers: np.ndarray | None = field(default=None, repr=False)  # (N,) line of each sample in source
    notes: tuple[str, ...] = ()  # what the reader decided for the user (columns chosen, units guessed)
    axis_map: str | None = None  # the magnetometer-to-accelerometer map the header declares ("# axis map: mpu9250")
    attitude: np.ndarray | None = None
    position: np.ndarray | None = None
    current: np.ndarray | None = None
    throttle: np.ndarray | None = None
    metadata: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        mag = np.asarray(self.mag, dtype=float)
        if mag.ndim != 2 or mag.shape[1] != 3:
            raise ValueError(f"mag must have shape (N, 3), not {mag.shape}")
        object.__setattr__(self, "mag", mag)
        n = len(mag)
        vectors = (("accel", 3), ("gyro", 3), ("attitude", 4), ("position", 3))
        scalars = (("t", None), ("temp", None), ("overflow", None), ("current", None), ("throttle", None))
        for name, width in vectors + scalars:
            value = getattr(self, name)
            if value is None:
                continue
            value = np.asarray(value, dtype=bool if name == "overflow" else float)
            if len(value) != n or (width and value.shape[1:] != (width,)):
                raise ValueError(f"{name} has shape {value.shape}, expected {(n, width) if width else (n,)}")
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.mag)

    def subset(self, keep: np.ndarray) -> "Recording":
        """The samples where ``keep`` (N,) is true (or the rows it indexes), every per-sample field included."""
        per_sample = [f for f in _PER_SAMPLE if getattr(self, f) is not None]
        return replace(self, **{f: getattr(self, f)[keep] for f in per_sample})

    def gyro_dps(self) -> np.ndarray | None:
        """The rotation rate (N, 3) in deg/s, or None when there is no gyroscope or it is in counts."""
        return self.gyro if self.gyro is not None and self.gyro_units == "dps" else None


# Column names: the quantity's prefix, then an axis letter for vectors, then an optional unit.
_UNIT_TAIL = r"(?:(?:[ _]+|\s*[(\[])(?P<unit>[^()\[\]]+?)\s*[)\]]?)?"
_VECTOR_COLUMN = re.compile(
    r"^(?P<kind>magnetometer|magn|mag|m|accelerometer|accel|acc|a|gyroscope|gyro|gyr|g)[ _]?(?P<axis>[xyz])"
    + _UNIT_TAIL
    + "$",
    re.IGNORECASE,
)
_SCALAR_COLUMN = re.compile(
    r"^(?P<kind>timestamp|time|temperature|temp|t|hofl|overflow)" + _UNIT_TAIL + "$", re.IGNORECASE
)
#: Vehicle columns (flight logs written as CSV): exact names, optionally with the unit the column must be in.
_VEHICLE_COLUMN = re.compile(
    r"^(?P<kind>qw|qx|qy|qz|lat|lon|alt_m|current|throttle)(?:[ _]*[(\[]?(?P<unit>deg|m|A)[)\]]?)?$",
    re.IGNORECASE,
)
_KIND = {
    "m": "mag",
    "mag": "mag",
    "magn": "mag",
    "magnetometer": "mag",
    "a": "accel",
    "acc": "accel",
    "accel": "accel",
    "accelerometer": "accel",
    "g": "gyro",
    "gyr": "gyro",
    "gyro": "gyro",
    "gyroscope": "gyro",
    "t": "t",
    "time": "t",
    "timestamp": "t",
    "temp": "temp",
    "temperature": "temp",
    "hofl": "overflow",
    "overflow": "overflow",
}
_PREFIX = {"mag": "m", "accel": "a", "gyro": "g"}
_UNITS_COMMENT = re.compile(r"^#\s*units\s*:(?P<body>.*)$", re.IGNORECASE)
#: ``# axis map: mpu9250 (...)``: the map from the magnetometer's axes to the accelerometer's, which
#: ``ironcal acquire`` writes for a magnetometer that shares a package with an accelerometer.
_AXIS_MAP_COMMENT = re.compile(r"^#\s*axis map:\s*([A-Za-z0-9_]+)\b", re.IGNORECASE)
#: The header comments are looked for in this many first lines.
_HEADER_LINES = 50
_SPLIT = re.compile(r"[,;\s]+")
_TIME_UNITS = {"": 1.0, "s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _fields(line: str) -> list[str]:
    return [f for f in _SPLIT.split(line.strip()) if f]


def _delimiter(line: str) -> str | None:
    """The field separator of a data line: comma or semicolon when present, else whitespace."""
    return next((d for d in (",", ";") if d in line), None)


def _count(line: str, delim: str | None) -> int:
    """Number of fields in a data line; one trailing separator (``1,2,3,``) is allowed."""
    if delim is None:
        return len(line.split())
    return line.rstrip().rstrip(delim).count(delim) + 1


def _tokens(line: str, delim: str | None) -> list[tuple[int, str]]:
    """The fields of a data line with the 1-based column where each starts."""
    body = line.rstrip()
    if delim is not None and body.endswith(delim):
        body = body[:-1]
    spans = re.finditer(r"\S+", body) if delim is None else re.finditer(f"[^{re.escape(delim)}]*", body)
    out, last_end = [], -1
    for match in spans:
        if delim is not None and match.start() == last_end:  # finditer's empty match after a field
            continue
        last_end = match.end()
        text = match.group()
        out.append((match.start() + len(text) - len(text.lstrip()) + 1, text.strip()))
    return out


def _header_names(line: str) -> list[str]:
    """Split a header line on commas/semicolons/tabs when it has them, else on whitespace."""
    for delim in (",", ";", "\t"):
        if delim in line:
            return [name.strip() for name in next(csv.reader(io.StringIO(line), delimiter=delim))]
    return line.split()


def _map_columns(names: list[str], where: str) -> tuple[dict[str, int], dict[str, str]]:
    """Map quantity keys ('mx', 'ax', 't', ...) to column indices; collect units named in the header."""
    columns: dict[str, int] = {}
    units: dict[str, str] = {}
    for index, raw_name in enumerate(names):
        name = raw_name.strip()
        vehicle = _VEHICLE_COLUMN.match(name)
        if vehicle:
            key = vehicle["kind"].lower()
            if key in columns:
                raise InputError(f"column {name!r} appears twice", where=where, hint="rename or remove one of them")
            columns[key] = index
            continue
        match = _VECTOR_COLUMN.match(name) or _SCALAR_COLUMN.match(name)
        if not match:
            continue
        kind = _KIND[match["kind"].lower()]
        unit = match["unit"]
        if unit and not _is_unit(kind, unit):
            continue  # "my_notes" is not the y magnetometer in unit "notes": ignore it
        key = _PREFIX[kind] + match["axis"].lower() if "axis" in match.groupdict() else kind
        if key in columns:
            raise InputError(
                f"column {name!r} appears twice (as {key})", where=where, hint="rename or remove one of the two columns"
            )
        columns[key] = index
        if unit:
            if kind in units and _canonical(kind, units[kind]) != _canonical(kind, unit):
                raise InputError(
                    f"the {kind} columns are in different units ({units[kind]} and {unit})",
                    where=where,
                    hint="convert them to one unit",
                )
            units[kind] = unit
    return columns, units


_TEMP_UNITS = {"c": "degC", "degc": "degC", "°c": "degC", "celsius": "degC"}
_CANON: dict[str, Callable[[str], object]] = {  # a unit's canonical form, to compare two
    "mag": mag_unit,
    "accel": accel_unit,
    "gyro": gyro_unit,
    "t": lambda u: _TIME_UNITS[u.lower()],
    "temp": lambda u: _TEMP_UNITS[u.lower()],
}


def _canonical(kind: str, unit: str):
    return _CANON[kind](unit) if kind in _CANON else unit


def _is_unit(kind: str, unit: str) -> bool:
    try:
        _canonical(kind, unit)
    except (InputError, KeyError):
        return False
    return kind in _CANON


def _units_comment(body: str, where: str) -> dict[str, str]:
    units = {}
    for item in body.replace(",", " ").split():
        if "=" not in item:
            raise InputError(
                f"cannot read units declaration {item!r}",
                where=where,
                hint="write it as '# units: mag=uT accel=g gyro=dps'",
            )
        key, value = item.split("=", 1)
        units[key.strip().lower()] = value.strip()
    return units


def _locate_bad_value(lines: list[tuple[int, str]], delim: str | None, ncols: int, path: str) -> InputError:
    """Find the first line that is ragged, not numeric or not finite, and describe it."""
    for number, text in lines:
        tokens = _tokens(text, delim)
        if len(tokens) != ncols:
            return InputError(
                f"line has {len(tokens)} values where the first data line has {ncols} (ragged rows)",
                where=f"{path}:{number}",
                hint="every data row needs the same number of columns; comment out other lines with '#'",
            )
        for column, token in tokens:
            where = f"{path}:{number}:{column}"
            if not token:
                return InputError(
                    "empty field (two separators in a row)",
                    where=where,
                    hint="every data row needs a number in every column",
                )
            if not _is_number(token):
                return InputError(f"{token!r} is not a number", where=where, hint="data rows must hold numbers only")
            if not math.isfinite(float(token)):
                return InputError(
                    f"{token!r} is not a finite number", where=where, hint="remove or repair samples holding NaN or inf"
                )
    return InputError("cannot read the numeric rows", where=path)


class _DataRows:
    """The data rows of a file: their line numbers (1-based) and their text, read from the file only
    when needed (a plain region is parsed straight from the file, see :mod:`ironcal.csv_region`)."""

    def __init__(self, lines, numbers: np.ndarray, *, first=None, path=None, region=None):
        self._lines, self.numbers, self._first, self.path, self.region = lines, numbers, first, path, region

    @property
    def lines(self) -> list[str]:
        if self._lines is None:
            with open(self.path, "rb") as f:
                f.seek(self.region.offset)
                self._lines = f.read().decode("ascii").split("\n")[: self.region.n_lines]
        return self._lines

    def __bool__(self) -> bool:
        return len(self.numbers) > 0

    def __iter__(self):
        return zip(self.numbers.tolist(), self.lines)

    def first(self) -> tuple[int, str]:
        return int(self.numbers[0]), self._first if self._first is not None else self.lines[0]


_BLANK_LINE = re.compile(r"\n[ \t]*(?:\n|$)")


def _read_text(p: Path, path: str) -> str:
    """The whole file as text (UTF-8, an optional byte-order mark dropped); InputError if it is not UTF-8."""
    try:
        return p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"not a UTF-8 text file (byte {exc.start + 1} is not UTF-8)",
            where=path,
            hint="save the recording as UTF-8 (or plain ASCII) text",
        ) from None


def _sections(p: Path, path: str):
    """Split a file into '# units:' declarations, the header, the text lines before the data, the data.

    The lines before the data are read one by one; a plain data region (:func:`ironcal.csv_region.scan`)
    is left in the file, to be parsed from it. Anything else is read whole, as text, by
    :func:`_sections_of_text`.
    """
    head = _head(p, path)
    if head is not None:
        declared, header, text_lines, number, first, offset = head
        delim = _delimiter(first)
        trailing = delim is not None and first.rstrip().endswith(delim)  # "1,2,3,": its delimiters counted
        region = csv_region.scan(p, offset, delim, count_delims=trailing)
        if region is not None:
            numbers = np.arange(number, number + region.n_lines)
            return declared, header, text_lines, _DataRows(None, numbers, first=first, path=p, region=region)
    return _sections_of_text(_read_text(p, path), path)


def _head(p: Path, path: str):
    """The sections before the data, read line by line: (declared units, header, text lines, line number,
    text and byte offset of the first data line); None when the file needs :func:`_sections_of_text`
    (no data line, not UTF-8, carriage returns)."""
    declared: dict[str, str] = {}
    header: tuple[int, str] | None = None
    text_lines: list[tuple[int, str]] = []
    with open(p, "rb") as f:
        number, offset = 0, 0
        while raw := f.readline():
            number += 1
            if number == 1 and raw.startswith(b"\xef\xbb\xbf"):
                raw, offset = raw[3:], 3
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                return None
            if "\r" in line:
                return None
            line = line.removesuffix("\n")
            stripped = line.strip()
            if stripped and stripped.startswith("#"):
                match = _UNITS_COMMENT.match(stripped)
                if match:
                    declared.update(_units_comment(match["body"], f"{path}:{number}"))
            elif stripped and all(_is_number(x) for x in _fields(stripped)):
                return declared, header, text_lines, number, line, offset
            elif stripped:
                header = (number, stripped)
                text_lines.append((number, line))
            offset += len(raw)
    return None


def _sections_of_text(text: str, path: str):
    """:func:`_sections` of the whole text of a file, line by line."""
    declared: dict[str, str] = {}
    header: tuple[int, str] | None = None
    text_lines: list[tuple[int, str]] = []
    lines = text.splitlines()
    start = len(lines)
    for index, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            match = _UNITS_COMMENT.match(stripped)
            if match:
                declared.update(_units_comment(match["body"], f"{path}:{index + 1}"))
            continue
        if all(_is_number(f) for f in _fields(stripped)):
            start = index
            break
        header = (index + 1, stripped)  # the last text line before the data is the header
        text_lines.append((index + 1, line))
    rest = lines[start:]
    joined = "\n".join(rest)
    if "#" not in joined and not _BLANK_LINE.search(joined):  # the usual case: nothing but data rows
        return declared, header, text_lines, _DataRows(rest, np.arange(start + 1, start + 1 + len(rest)))
    kept, numbers = [], []
    for index, line in enumerate(rest, start=start + 1):
        stripped = line.strip()
        if stripped.startswith("#"):
            match = _UNITS_COMMENT.match(stripped)
            if match:
                declared.update(_units_comment(match["body"], f"{path}:{index}"))
        elif stripped:
            kept.append(line)
            numbers.append(index)
    return declared, header, text_lines, _DataRows(kept, np.array(numbers, dtype=int))


def _numbers(data: _DataRows, delim: str | None, ncols: int, path: str) -> np.ndarray:
    """The (N, ncols) values of the data rows; an error naming the first bad line otherwise."""
    if data.region is not None:
        trailing = delim is not None and data.first()[1].rstrip().endswith(delim)
        values = csv_region.load(data.path, data.region, delim, ncols, trailing)
        if values is not None:
            return values
    lines = data.lines
    if delim is not None and lines[0].rstrip().endswith(delim):  # "1,2,3," loggers
        lines = [line.rstrip().removesuffix(delim) for line in lines]
    try:
        values = np.loadtxt(lines, delimiter=delim, ndmin=2, dtype=float, comments=None)
        if values.shape[1] != ncols or not np.all(np.isfinite(values)):
            raise ValueError
    except ValueError:
        raise _locate_bad_value(list(data), delim, ncols, path) from None
    return values


def names_magnetometer(names: list[str]) -> bool:
    """Whether header ``names`` name the magnetometer's mx, my, mz columns (in any of the accepted forms)."""
    try:
        colmap, _ = _map_columns(list(names), "")
    except InputError:
        return True  # a column named twice: a recording's header, wrong
    return not _missing_magnetometer(colmap)


def check_columns(names: list[str] | tuple[str, ...], where: str = "--columns") -> None:
    """Raise :class:`InputError` unless ``names`` (the columns of a file without a header, as ``columns``
    of :func:`read_recording` takes them) name the magnetometer's mx, my, mz, each quantity once."""
    colmap, _ = _map_columns(list(names), where)
    _require_magnetometer(colmap, list(names), where)


def _check_width(colmap: dict[str, int], names: list[str], ncols: int, where: str) -> None:
    if max(colmap.values()) >= ncols:
        raise InputError(f"the header names {len(names)} columns but the data rows have {ncols}", where=where)


def _file_units(declared: dict[str, str], header_units: dict[str, str], where: str) -> dict[str, str | None]:
    """The units a file gives each kind of column (its ``# units:`` line, else its header); a conflict is an error."""
    for kind, unit in header_units.items():
        if kind in declared and _canonical(kind, declared[kind]) != _canonical(kind, unit):
            raise InputError(
                f"the header says the {kind} columns are in {unit} but the '# units:' line says {declared[kind]}",
                where=where,
                hint="make the two agree",
            )
    return {kind: declared.get(kind) or header_units.get(kind) for kind in ("mag", "accel", "gyro", "t")}


def _missing_magnetometer(colmap: dict[str, int]) -> list[str]:
    return [k for k in ("mx", "my", "mz") if k not in colmap]


def _require_magnetometer(colmap: dict[str, int], names: list[str], where: str) -> None:
    missing = _missing_magnetometer(colmap)
    if missing:
        raise InputError(
            f"no magnetometer column {', '.join(missing)} among {names}",
            where=where,
            hint="name the columns mx,my,mz (see the README), or pass --columns for a file without a header",
        )


def read_recording(
    path: str | os.PathLike,
    *,
    mag_units: str | None = None,
    accel_units: str | None = None,
    columns: list[str] | None = None,
    instance: int | None = None,
    time_from: str | float | None = None,
    time_to: str | float | None = None,
) -> Recording:
    """Read a CSV recording or a flight log; magnetometer values stay in their units, others are converted.

    A flight log (PX4 ULog, ArduPilot DataFlash, MAVLink tlog: recognised by its first bytes, not its
    name) is read by :func:`ironcal.logs.read_log` with ``instance`` (the magnetometer instance) and the
    window ``time_from``/``time_to`` (seconds from the log's start, or "armed"/"flying").

    ``mag_units`` and ``accel_units`` override what the file declares (a conflict is an error);
    ``columns`` names the columns of a file without a header (for example ``["ax","ay","az","mx","my","mz"]``).
    Raises :class:`InputError` naming the file, line and column of anything wrong.
    """
    path = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", where=path, hint="check the path")
    if p.is_dir():
        raise InputError("is a folder, not a file", where=path)
    from ironcal import logs  # the log readers import this module

    log_format = logs.detect_format(p)
    if log_format is not None:
        return logs.read_log(p, log_format, instance=instance, time_from=time_from, time_to=time_to)
    if instance is not None:
        raise InputError(
            "{param:instance} applies to flight logs, not to a CSV recording", where=path, param="instance"
        )
    if time_from is not None or time_to is not None:
        return logs.select_window(
            read_recording(path, mag_units=mag_units, accel_units=accel_units, columns=columns), time_from, time_to
        )
    declared, header, text_lines, data = _sections(p, path)
    if not data:
        if len(text_lines) >= 2:  # a header, then rows that are not numbers
            rows = text_lines[1:]
            delim = _delimiter(rows[0][1])
            raise _locate_bad_value(rows, delim, _count(rows[0][1], delim), path)
        raise InputError("no numeric rows", where=path, hint="the file needs rows of numbers: mx my mz ...")

    first_number, first_line = data.first()
    delim = _delimiter(first_line)
    ncols = _count(first_line, delim)
    if header is None and columns is None and ncols < 3:
        raise InputError(
            f"only {ncols} column(s); a file without a header needs at least 3 (mx my mz)",
            where=f"{path}:{first_number}",
        )
    if columns is not None:
        names, where = columns, "--columns"
    elif header is not None:
        names, where = _header_names(header[1]), f"{path}:{header[0]}"
    else:
        names, where = ["mx", "my", "mz"] + [""] * (ncols - 3), path
    colmap, header_units = _map_columns(names, where)
    unnamed = columns is None and (header is None or not colmap)
    if not colmap and columns is None and ncols >= 3:  # "x,y,z" or a logger's title line: no known names
        names, where = ["mx", "my", "mz"] + [""] * (ncols - 3), path
        colmap, header_units = _map_columns(names, where)
    _require_magnetometer(colmap, names, where)

    values = _numbers(data, delim, ncols, path)
    notes: list[str] = []
    if unnamed and ncols > 3:
        names, guessed_accel_units, note = columns_from_data(values, path)
        colmap, _ = _map_columns(names, path)
        notes.append(note)
        if accel_units is None and guessed_accel_units is not None:
            accel_units = guessed_accel_units
    _check_width(colmap, names, ncols, where)
    units = _file_units(declared, header_units, where)
    mag_u = _resolve_unit("mag", mag_units, units["mag"], mag_unit, path, default="counts")
    if mag_units is None and units["mag"] is None:
        notes += _unit_guess(values[:, [colmap[k] for k in ("mx", "my", "mz")]])
    acc_u = _resolve_unit("accel", accel_units, units["accel"], accel_unit, path, default="g")
    gyro_u = _resolve_unit("gyro", None, units["gyro"], gyro_unit, path, default="dps")

    def vector(kind: str) -> np.ndarray | None:
        keys = [_PREFIX[kind] + axis for axis in "xyz"]
        present = [k in colmap for k in keys]
        if not any(present):
            return None
        if not all(present):
            raise InputError(f"{kind} needs three columns, found only {[k for k in keys if k in colmap]}", where=where)
        cols = [colmap[k] for k in keys]
        if cols == list(range(ncols)):
            return values  # no copy of an mx,my,mz file
        if cols == list(range(cols[0], cols[0] + 3)):
            return values[:, cols[0] : cols[0] + 3]  # a view: no N×3 copy (nor its memory's first-touch faults)
        return values[:, cols]

    def scalar(key: str) -> np.ndarray | None:
        return values[:, colmap[key]] if key in colmap else None

    accel, gyro, t = vector("accel"), vector("gyro"), scalar("t")
    if accel is not None:
        accel, acc_u = _accel_in_g(accel, acc_u)
    if gyro is not None and GYRO_UNITS_DPS[gyro_u] is not None and gyro_u != "dps":
        gyro, gyro_u = gyro * GYRO_UNITS_DPS[gyro_u], "dps"
    if t is not None:
        t_unit = (units["t"] or "s").lower()
        if t_unit not in _TIME_UNITS:
            raise InputError(f"unknown time unit {units['t']!r}", where=where, hint="use s, ms or us")
        t = t * _TIME_UNITS[t_unit]
    overflow = scalar("overflow")
    vehicle = _vehicle_columns(colmap, values, where)
    mag = vector("mag")
    assert mag is not None  # the columns were found above (mx, my, mz)
    return Recording(
        mag=mag,
        mag_units=mag_u,
        t=t,
        accel=accel,
        accel_units=acc_u,
        gyro=gyro,
        gyro_units=gyro_u,
        temp=scalar("temp"),
        overflow=None if overflow is None else overflow != 0,
        source=path,
        line_numbers=data.numbers,
        notes=tuple(notes),
        axis_map=declared_axis_map(path),
        **vehicle,
    )


#: Sizes of |specific force| at rest in the units an accelerometer is logged in: g, m/s², mg, and the
#: counts per g of the usual ±16/±8/±4/±2 g full scales (2048 ... 16384 LSB/g).
_GRAVITY_SIZES = {
    1.0: "g",
    9.80665: "m/s2",
    1000.0: "mg",
    2048.0: "counts",
    4096.0: "counts",
    8192.0: "counts",
    16384.0: "counts",
}
#: A block of three columns is an accelerometer's when its median |v| is within this fraction of a
#: size above, and its median absolute deviation is below ACCEL_MAD of the median (real recordings
#: turned by hand: 0.02-0.04; an uncalibrated magnetometer's |v| varies with the hard iron: 0.05-0.6,
#: and its size is not gravity's).
_GRAVITY_TOLERANCE = 0.12
_ACCEL_MAD = 0.06


def _traces_an_ellipsoid(block: np.ndarray) -> bool:
    """Whether the samples (N, 3) lie on an ellipsoid as a magnetometer's do (the paper's fit accepts
    them); a gyroscope's rates, resting near zero or spread through a ball, do not."""
    from ironcal.errors import CalibrationError
    from ironcal.fit.merayo import fit_paper

    try:
        fit_paper(block)
    except CalibrationError:
        return False
    return True


def _block_stats(block: np.ndarray) -> tuple[float, float]:
    """Median |v| and its median absolute deviation over the median."""
    norms = np.linalg.norm(block, axis=1)
    median = float(vectors.median(norms))
    if not median > 0:
        return 0.0, np.inf
    return median, float(vectors.median(np.abs(norms - median)) / median)


def _gravity_unit(median: float, mad: float) -> str | None:
    if mad >= _ACCEL_MAD:
        return None
    return next((u for size, u in _GRAVITY_SIZES.items() if abs(median / size - 1.0) <= _GRAVITY_TOLERANCE), None)


def columns_from_data(values: np.ndarray, path: str) -> tuple[list[str], str | None, str]:
    """Names for the columns of a file that names none, decided from the data: (names, the
    accelerometer's units when one was found, a sentence saying what was chosen).

    Blocks of three columns are told apart by their norms: an accelerometer's is nearly constant and
    the size of gravity (1 g, 9.81 m/s², 1000 mg, 2048-16384 counts); of the others, the magnetometer's
    samples lie on an ellipsoid (the paper's fit accepts them) and a gyroscope's do not. A leading column that only increases is a
    time or a counter and is left out. Raises :class:`InputError` (naming ``columns``) when the blocks
    cannot be told apart: an accelerometer must never be calibrated as a magnetometer.
    """
    ncols = values.shape[1]
    first = 0
    if ncols % 3 == 1 and len(values) > 2 and np.all(np.diff(values[:, 0]) > 0):
        first = 1
    blocks = [(i, values[:, i : i + 3]) for i in range(first, ncols - 2, 3)]
    stats = {i: _block_stats(b) for i, b in blocks}
    accel = [i for i, _ in blocks if _gravity_unit(stats[i][0], stats[i][1]) is not None]
    others = [i for i, _ in blocks if i not in accel]

    def span(i: int) -> str:
        return f"columns {i + 1}-{i + 3}"

    hint = "name the columns ({param:columns}), e.g. ax,ay,az,mx,my,mz, or give the file a header"
    if len(accel) > 1 or not others:
        raise InputError(
            f"the columns are not named and {' and '.join(span(i) for i in accel)} all look like an "
            "accelerometer (|v| nearly constant, the size of gravity): which is the magnetometer cannot be "
            "decided",
            where=path,
            hint=hint,
        )
    if len(others) == 1:
        mag = others[0]
    else:
        mags = [i for i in others if _traces_an_ellipsoid(values[:, i : i + 3])]
        if len(mags) != 1 and not accel and len(blocks) == 2 and first == 0:
            mags = [blocks[0][0]]  # mx,my,mz then another sensor: the usual order
        if len(mags) != 1:
            raise InputError(
                f"the columns are not named and {' and '.join(span(i) for i in others)} cannot be told apart "
                "(which is the magnetometer: its samples lie on an ellipsoid)",
                where=path,
                hint=hint,
            )
        mag = mags[0]
    names = [""] * ncols
    names[mag : mag + 3] = ["mx", "my", "mz"]
    said = [f"{span(mag)} as the magnetometer (mx,my,mz)"]
    unit = None
    if accel:
        a = accel[0]
        names[a : a + 3] = ["ax", "ay", "az"]
        unit = _gravity_unit(stats[a][0], stats[a][1])
        said.append(
            f"{span(a)} as the accelerometer (ax,ay,az in {unit}: |a| = {stats[a][0]:.5g}, nearly "
            f"constant as gravity's is)"
        )
    for i in others:
        if i != mag and accel:  # accelerometer, magnetometer and a third sensor: the gyroscope
            names[i : i + 3] = ["gx", "gy", "gz"]
            said.append(f"{span(i)} as the gyroscope (gx,gy,gz in deg/s; its samples trace no ellipsoid)")
    ignored = [str(k + 1) for k in range(ncols) if not names[k]]
    if ignored:
        said.append(f"column{'s' if len(ignored) > 1 else ''} {', '.join(ignored)} not read")
    return (
        names,
        unit,
        (
            "the columns are not named: read "
            + "; ".join(said)
            + f". Name the columns ({mention('columns')}) to choose otherwise"
        ),
    )


def _unit_guess(mag: np.ndarray) -> list[str]:
    """A note when undeclared magnetometer values have the size of the Earth's field in gauss or mG."""
    median = float(vectors.median(np.linalg.norm(mag, axis=1))) if len(mag) else 0.0
    for low, high, unit, name in ((0.2, 0.7, "G", "gauss"), (200.0, 700.0, "mG", "milligauss")):
        if low <= median <= high:
            return [
                f"the magnetometer's units are not declared, so they are taken as counts; |B| is about "
                f"{median:.3g}, the size of the Earth's field in {name}: if the values are {name}, "
                f"declare it ({mention('mag_units')} {unit}) to get µT and a field-model scale"
            ]
    return []


def _vehicle_columns(colmap: dict[str, int], values: np.ndarray, where: str) -> dict:
    """The attitude, position, current and throttle columns (see :class:`Recording`), when present."""
    out = {}
    for name, keys in (("attitude", ("qw", "qx", "qy", "qz")), ("position", ("lat", "lon", "alt_m"))):
        present = [k for k in keys if k in colmap]
        if present and len(present) < len(keys):
            raise InputError(f"{name} needs the columns {','.join(keys)}, found only {','.join(present)}", where=where)
        if present:
            out[name] = values[:, [colmap[k] for k in keys]]
    if "attitude" in out:
        norm = np.linalg.norm(out["attitude"], axis=1)
        if not np.all(np.abs(norm - 1.0) < 0.01):
            bad = int(np.argmax(np.abs(norm - 1.0) >= 0.01))
            raise InputError(
                f"the attitude quaternion of data row {bad + 1} has length {norm[bad]:.4g}, not 1",
                where=where,
                hint="qw,qx,qy,qz must be a unit quaternion (body to NED, scalar first)",
            )
        out["attitude"] = out["attitude"] / norm[:, None]
    for key in ("current", "throttle"):
        if key in colmap:
            out[key] = values[:, colmap[key]]
    return out


def _resolve_unit(kind, explicit, in_file, canon, path, default):
    if explicit is not None:
        chosen = canon(explicit, where=f"--{kind}-units" if kind != "mag" else "--units")
        if in_file is not None and canon(in_file, where=path) != chosen:
            raise InputError(
                f"{kind} units given as {chosen} but the file declares {canon(in_file, where=path)}",
                where=path,
                hint="drop the option to use the file's units, or fix the file's header",
            )
        return chosen
    return canon(in_file, where=path) if in_file is not None else default


def csv_header(rec: Recording) -> tuple[list[str], str]:
    """Column names and the ``# units:`` comment line for writing ``rec`` as CSV."""
    names = (["t"] if rec.t is not None else []) + ["mx", "my", "mz"]
    names += ["ax", "ay", "az"] if rec.accel is not None else []
    names += ["gx", "gy", "gz"] if rec.gyro is not None else []
    names += ["temp"] if rec.temp is not None else []
    names += ["hofl"] if rec.overflow is not None else []
    names += ["qw", "qx", "qy", "qz"] if rec.attitude is not None else []
    names += ["lat", "lon", "alt_m"] if rec.position is not None else []
    names += ["current"] if rec.current is not None else []
    names += ["throttle"] if rec.throttle is not None else []
    units = f"# units: t=s mag={rec.mag_units} accel={rec.accel_units} gyro={rec.gyro_units} temp=degC"
    return names, units


def recording_table(rec: Recording) -> np.ndarray:
    """The (N, columns) array of ``rec`` in the column order of :func:`csv_header`."""
    parts = [rec.t[:, None]] if rec.t is not None else []
    parts.append(rec.mag)
    parts += [a for a in (rec.accel, rec.gyro) if a is not None]
    parts += [rec.temp[:, None]] if rec.temp is not None else []
    parts += [rec.overflow[:, None].astype(float)] if rec.overflow is not None else []
    parts += [a for a in (rec.attitude, rec.position) if a is not None]
    parts += [a[:, None] for a in (rec.current, rec.throttle) if a is not None]
    return np.hstack(parts)


def write_recording(path: str | os.PathLike, rec: Recording, *, force: bool = False, inputs: tuple = ()) -> None:
    """Write ``rec`` as CSV (header, units comment, ``%.9g`` values) atomically; a value that is not finite
    (a calculation that overflowed) is refused with :class:`~ironcal.errors.CalibrationError`, nothing written."""
    out = check_output_path(path, force=force, inputs=inputs)
    names, units = csv_header(rec)
    table = rec.mag if names == ["mx", "my", "mz"] else recording_table(rec)  # no copy of a magnetometer alone
    check_finite(table, str(out), "a value of the recording")
    with atomic_write(out) as f:
        axes = f"# axis map: {rec.axis_map}\n" if rec.axis_map else ""
        f.write(f"# ironcal recording from {rec.source}\n{axes}{units}\n{','.join(names)}\n")
        write_table(f, table, fmt="%.9g", delimiter=",")


def read_accelerometer(path: str | os.PathLike, rows: int, *, accel_units: str | None = None) -> np.ndarray:
    """The specific force (``rows``, 3) of a second file recorded with a recording of ``rows`` rows:
    its ``ax ay az`` columns, or its first three columns when it has no header (in ``accel_units``,
    converted to g when known). Raises :class:`InputError` when it has none or a different length."""
    try:
        other = read_recording(path, accel_units=accel_units, columns=None)
    except InputError as exc:
        if "no magnetometer column" not in exc.message:
            raise
        accel = _accelerometer_columns(Path(path), str(path), accel_units)  # a header with ax ay az alone
    else:
        if other.accel is None and _names_columns(Path(path), str(path)):
            raise _no_accelerometer(str(path))  # a header naming mx my mz but no ax ay az
        accel = other.accel if other.accel is not None else other.mag  # headerless: its first three columns
    if len(accel) != rows:
        raise InputError(
            f"{len(accel)} accelerometer rows but {rows} magnetometer rows",
            where=str(path),
            hint="the accelerometer file must hold the same run, one row per magnetometer row",
        )
    return accel


def _accelerometer_columns(p: Path, path: str, accel_units: str | None) -> np.ndarray:
    """The ``ax ay az`` columns (N, 3) of a file whose header names no magnetometer, in g when the unit is
    known (the units as :func:`read_recording` resolves them)."""
    declared, header, _, data = _sections(p, path)
    names, where = (_header_names(header[1]), f"{path}:{header[0]}") if header else ([], path)
    colmap, header_units = _map_columns(names, where)
    keys = ["ax", "ay", "az"]
    if not data or not all(k in colmap for k in keys):
        raise _no_accelerometer(path)
    _, first_line = data.first()
    delim = _delimiter(first_line)
    ncols = _count(first_line, delim)
    _check_width(colmap, names, ncols, where)
    units = _file_units(declared, header_units, where)
    values = _numbers(data, delim, ncols, path)
    unit = _resolve_unit("accel", accel_units, units["accel"], accel_unit, path, "g")
    accel = values[:, [colmap[k] for k in keys]]
    return _accel_in_g(accel, unit)[0]


def _accel_in_g(accel: np.ndarray, unit: str) -> tuple[np.ndarray, str]:
    """Specific force (N, 3) and its unit, converted to g when the unit's size is known (counts are not)."""
    factor = ACCEL_UNITS_G[unit]
    return (accel * factor, "g") if factor is not None and unit != "g" else (accel, unit)


def _names_columns(p: Path, path: str) -> bool:
    """Whether the file has a header line naming known columns (mx, ax, t ...)."""
    header = _sections(p, path)[1]
    return header is not None and bool(_map_columns(_header_names(header[1]), f"{path}:{header[0]}")[0])


def _no_accelerometer(path: str) -> InputError:
    return InputError(
        "no accelerometer columns ax ay az",
        where=path,
        hint="name them ax,ay,az in the header, or give a file without a header whose first three columns are ax ay az",
    )


def declared_axis_map(path: str | os.PathLike) -> str | None:
    """The axis map a recording's header comments name (``# axis map: mpu9250``), or None."""
    with open(path, encoding="utf-8", errors="replace") as f:
        for _, line in zip(range(_HEADER_LINES), f):
            match = _AXIS_MAP_COMMENT.match(line.strip())
            if match:
                return match[1].lower()
    return None
