"""What a batch calibrates: recordings from globs, folders and manifests, each a :class:`Job`.

A manifest is a CSV file with a header holding ``device_id`` and ``path`` (relative to the manifest's
folder) and, optionally, columns named like the options of ``ironcal fit`` (``field``, ``lat``,
``lon``, ``alt``, ``date``, ``method``, ``units`` ...), whose non-empty cells override the batch's
options for that row. A folder stands for every ``*.csv`` below it; a glob (``*``, ``?``, ``[``,
``**``) for the files it matches; a folder's earlier batch and comparison folders are left out. Outside a manifest, a recording's device id is its file name without
the suffix (with the folders above it when two files share a name).

Planning reads no recording: it only lists files, so a bad recording becomes a row of the results,
while a bad manifest or an input that names nothing is an :class:`~ironcal.errors.InputError` before
any work starts.
"""

import csv
import glob
import hashlib
import json
import os
import re
from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ironcal.errors import InputError
from ironcal.pipeline import FitOptions

#: A device id is used as a file name (``cal/<device_id>.json``): letters, digits, ``.``, ``_``, ``-``.
DEVICE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
_GLOB_CHARS = set("*?[")


@dataclass(frozen=True)
class ReadOptions:
    """How to read a recording (see :func:`ironcal.read_recording`): magnetometer and accelerometer
    units and the column names of a file without a header."""

    mag_units: str | None = None
    accel_units: str | None = None
    columns: tuple[str, ...] | None = None

    def validate(self) -> "ReadOptions":
        """Return self, or raise :class:`InputError` naming the option (``--units``, ``--accel-units``,
        ``--columns``) that no recording could be read with: before a batch starts, not once per row."""
        from ironcal.recording import check_columns
        from ironcal.units import accel_unit, mag_unit

        if self.mag_units is not None:
            mag_unit(self.mag_units, where="--units")
        if self.accel_units is not None:
            accel_unit(self.accel_units, where="--accel-units")
        if self.columns is not None:
            check_columns(self.columns)
        return self


@dataclass(frozen=True)
class Job:
    """One recording to calibrate: ``device_id``, the recording's absolute ``path``, the fit ``options``,
    how to ``read`` it and an optional ``accel_path`` (the accelerometer of the same run in another file)."""

    device_id: str
    path: str
    options: FitOptions = field(default_factory=FitOptions)
    read: ReadOptions = field(default_factory=ReadOptions)
    accel_path: str | None = None

    @property
    def options_key(self) -> str:
        """A digest of everything but the data that decides the calibration (the fit and read options),
        for ``--resume``: the same recording with the same key gives the same calibration."""
        doc = {"fit": asdict(self.options), "read": asdict(self.read), "accel": self.accel_path is not None}
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ManifestRow:
    """A manifest's row: ``device_id``, ``path`` (absolute), its ``line`` in ``manifest`` and the
    non-empty override cells ``values`` (column name -> text); ``columns`` the number (from 1) of each
    column of the header."""

    manifest: str
    line: int
    device_id: str
    path: str
    values: dict[str, str]
    columns: dict[str, int] = field(default_factory=dict)

    @property
    def where(self) -> str:
        return f"{self.manifest}:{self.line}"

    def cell(self, column: str) -> str:
        """Where the cell of ``column`` is (``file:line:column``), or the row when there is no such column."""
        number = self.columns.get(column.replace("_", "-"))
        return f"{self.where}:{number}" if number else self.where


def is_manifest(path: Path) -> bool:
    """A file whose first line that is not blank or a comment (``#``) names a column ``device_id`` or
    ``path`` and no magnetometer column (``mx``...: a recording's): a manifest, whose mistakes
    :func:`read_manifest` then names (not a recording that is not one)."""
    try:
        with path.open("rb") as f:
            head = f.read(1 << 16).decode("utf-8-sig", errors="replace")
    except OSError:
        return False
    for line in head.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            cells = re.split(r"[,;\t]", line)
            if not {_column_name(c) for c in cells} & {"device-id", "path"}:
                return False
            from ironcal.recording import names_magnetometer

            return not names_magnetometer([c.strip().strip('"') for c in cells])  # a logger's device_id column
    return False


def _column_name(cell: str) -> str:
    """A header cell as a column name: trimmed, unquoted, lower case, ``_`` written ``-``."""
    return cell.strip().strip('"').strip().lower().replace("_", "-")


def _manifest_text(p: Path) -> str:
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read the manifest: {exc.strerror or exc}", where=str(p)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        before = data[: exc.start]
        line, column = before.count(b"\n") + 1, exc.start - (before.rfind(b"\n") + 1) + 1
        raise InputError(
            f"the manifest is not UTF-8 text (byte 0x{data[exc.start]:02x})",
            where=f"{p}:{line}:{column}",
            hint="save it as UTF-8 (a spreadsheet's 'CSV UTF-8')",
        ) from None


def _records(text: str, where: str):
    """(line, cells) of each CSV record of ``text`` that is not blank or a comment, ``line`` the physical
    line it starts on (a quoted cell may hold line breaks). A comment is a line starting with ``#``
    (after blanks) outside a quoted cell. Raises :class:`InputError` for a quoted cell never closed."""
    kept: list[int] = []  # the physical line of each line given to the reader
    opened: list[int] = []  # the line where the quoted cell still open began

    def lines():
        for number, line in enumerate(text.splitlines(keepends=True), 1):
            inside = bool(opened)
            if not inside and (not line.strip() or line.lstrip().startswith("#")):
                continue
            kept.append(number)
            if _ends_inside_quotes(line, inside) != inside:
                opened[:] = [] if inside else [number]
            yield line

    reader = csv.reader(lines())
    done = 0
    try:
        for cells in reader:
            first, done = kept[done], reader.line_num
            yield first, cells
    except csv.Error as exc:  # (a cell beyond csv's size limit)
        if not opened:
            raise InputError(f"not readable as CSV: {exc}", where=f"{where}:{kept[min(done, len(kept) - 1)]}") from None
    if opened:
        raise InputError(
            "a quoted cell opens here and is never closed",
            where=f"{where}:{opened[0]}",
            hint='close the quote, or double it ("") to write a quote inside a quoted cell',
        )


def _ends_inside_quotes(line: str, inside: bool) -> bool:
    """Whether a CSV line (comma-separated, quotes doubled inside a quoted cell, as :mod:`csv` reads it) ends
    inside a quoted cell, given whether it started inside one. A quote opens a cell only at its start."""
    i, n = 0, len(line)
    at_start = not inside
    while i < n:
        c = line[i]
        if inside:
            if c == '"':
                if i + 1 < n and line[i + 1] == '"':
                    i += 1  # a doubled quote: a quote in the cell
                else:
                    inside = False
        elif c == ",":
            at_start = True
            i += 1
            continue
        elif c == '"' and at_start:
            inside = True
        at_start = False
        i += 1
    return inside


def read_manifest(path: str | os.PathLike, columns: Collection[str]) -> list[ManifestRow]:
    """The rows of a manifest; ``columns`` are the override columns allowed besides ``device_id`` and
    ``path`` (``-`` and ``_`` are the same in a name). Raises :class:`InputError` naming the line of a
    missing cell, an unknown, repeated or missing column, a device id that cannot be a file name or a
    repeated device id."""
    p = Path(path)
    allowed = {c.replace("_", "-") for c in columns}
    records = list(_records(_manifest_text(p), str(p)))
    if not records:
        raise InputError("the manifest is empty", where=str(p), hint="its first line names the columns: device_id,path")
    header_line, header = records[0][0], [_column_name(c) for c in records[0][1]]
    where = f"{p}:{header_line}"
    for separator in (";", "\t"):
        if len(header) == 1 and separator in header[0]:
            raise InputError(
                f"the header's columns are separated by {separator!r}",
                where=where,
                hint="a manifest is comma-separated: device_id,path[,OPTION...] (a spreadsheet's 'CSV')",
            )
    unknown = [c for c in header if c not in allowed | {"device-id", "path"}]
    if unknown:
        raise InputError(
            f"unknown manifest column(s) {', '.join(unknown)}",
            where=where,
            hint=f"columns: device_id, path and the options of `ironcal fit` ({', '.join(sorted(allowed))})",
        )
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise InputError(f"column {repeated[0]} appears twice in the header", where=where, hint="keep one of them")
    missing = [name for name in ("device_id", "path") if name.replace("_", "-") not in header]
    if missing:
        raise InputError(
            f"the header names no {' and no '.join(missing)} column",
            where=where,
            hint="its first line names the columns: device_id,path[,OPTION...]",
        )
    rows: list[ManifestRow] = []
    seen: dict[str, int] = {}  # device id: line
    for number, cells in records[1:]:
        where = f"{p}:{number}"
        if len(cells) != len(header):
            raise InputError(f"{len(cells)} cells but the header names {len(header)} columns", where=where)
        row = {name: cell.strip() for name, cell in zip(header, cells)}
        device_id, file = row.pop("device-id"), row.pop("path")
        if not file:
            raise InputError("the path is empty", where=where)
        check_device_id(device_id, where)
        if device_id in seen:
            raise InputError(f"device id {device_id!r} is also on line {seen[device_id]}", where=where)
        seen[device_id] = number
        full = Path(file) if Path(file).is_absolute() else p.parent / file
        values = {k: v for k, v in row.items() if v != ""}
        numbers = {name: i for i, name in enumerate(header, 1)}
        rows.append(ManifestRow(str(p), number, device_id, str(full.absolute()), values, numbers))
    if not rows:
        raise InputError("the manifest has a header but no rows", where=str(p))
    return rows


def check_device_id(device_id: str, where: str) -> None:
    if not DEVICE_ID.fullmatch(device_id):
        raise InputError(
            f"device id {device_id!r} cannot be a file name",
            where=where,
            hint="use letters, digits, '.', '_' and '-' (at most 128, starting with a letter or digit)",
        )


def expand(pattern: str, exclude: Path | None = None, left_out: list[Path] | None = None) -> list[Path]:
    """The recordings an input names: a glob's matching files, a folder's ``*.csv`` files (recursively),
    or the file itself; files under ``exclude`` (the batch's output folder) are left out. Raises
    :class:`InputError` when it names nothing."""
    if _GLOB_CHARS & set(pattern):
        found = [Path(f) for f in sorted(glob.glob(pattern, recursive=True)) if Path(f).is_file()]
        what, hint = "matches no file", "check the pattern; quote it so that the shell does not expand it"
    elif Path(pattern).is_dir():
        found = _folder_recordings(Path(pattern), left_out)
        what, hint = "holds no .csv file", "give a glob for other names, such as 'logs/**/*.txt' or 'logs/**/*.ulg'"
    elif Path(pattern).is_file():
        found = [Path(pattern)]
        what, hint = "", None
    else:
        raise InputError("no such file or folder", where=pattern, hint="check the path")
    named = bool(found)
    if exclude is not None:
        out = Path(os.path.realpath(exclude))
        found = [f for f in found if not Path(os.path.realpath(f)).is_relative_to(out)]
    if not found and named:
        raise InputError(
            "names only files inside the output folder", where=pattern, hint="write the batch to another folder (-o)"
        )
    if not found:
        raise InputError(what, where=pattern, hint=hint)
    return found


def _folder_recordings(root: Path, left_out: list[Path] | None = None) -> list[Path]:
    """The ``*.csv`` files below ``root``, leaving out hidden files and folders and the folders of earlier
    batches and comparisons (:func:`is_batch_output`: their tables are no recordings), which are added to
    ``left_out``."""
    found = []
    for folder, subfolders, files in os.walk(root):
        here = Path(folder)
        if here != root and is_batch_output(here):
            subfolders[:] = []
            if left_out is not None:
                left_out.append(here)
            continue
        subfolders[:] = sorted(d for d in subfolders if not d.startswith("."))
        found += [here / f for f in files if f.endswith(".csv") and not f.startswith(".") and (here / f).is_file()]
    return sorted(found)


def is_batch_output(folder: Path) -> bool:
    """A folder that ``ironcal batch`` wrote (``cal/`` beside its results table) or that ``ironcal batch
    compare`` wrote (its ``compare.csv``), told by the tables' first columns, not by their names alone."""
    from ironcal.fleet.compare import COMPARE_FILE
    from ironcal.fleet.results import RESULTS_CSV, RESULTS_PARQUET
    from ironcal.fleet.task import CAL_FOLDER

    if _starts_with(folder / COMPARE_FILE, "device_id,status,reason,"):
        return True
    return (folder / CAL_FOLDER).is_dir() and (
        _starts_with(folder / RESULTS_CSV, "device_id,path,") or (folder / RESULTS_PARQUET).is_file()
    )


def _starts_with(path: Path, text: str) -> bool:
    try:
        with path.open("rb") as f:
            return f.read(len(text)) == text.encode()
    except OSError:
        return False


def device_ids(paths: list[Path]) -> list[str]:
    """A device id per file: its name without the suffix, or, when names repeat, its path below the
    folder the repeated files share, folders joined by ``__``; characters a file name cannot hold become ``_``."""
    stems = [p.stem for p in paths]
    repeated = {s for s in stems if stems.count(s) > 1}
    resolved = [Path(os.path.realpath(p)) for p in paths]
    root = Path(os.path.commonpath([str(r.parent) for r in resolved])) if repeated else None
    ids = []
    for p, r in zip(paths, resolved):
        if root is not None and p.stem in repeated:  # root is set whenever a name repeats
            name = "__".join(r.relative_to(root).with_suffix("").parts)
        else:
            name = p.stem
        name = re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip("._-")[:128] or "device"
        ids.append(name)
    return ids


def plan(
    inputs: list[str],
    *,
    options: FitOptions,
    read: ReadOptions | None = None,
    accel_path: str | None = None,
    exclude: Path | None = None,
    manifest_columns: Collection[str] = (),
    row_job: Callable[[ManifestRow], Job] | None = None,
    left_out: list[Path] | None = None,
) -> list[Job]:
    """The jobs of ``inputs`` (globs, folders, recordings, manifests) with the batch's ``options``.

    A manifest's rows become jobs through ``row_job`` (which applies its override cells); without it
    a manifest may hold no override column. The same file named twice is one job; a device id given
    twice is an :class:`InputError`. The folders of earlier batches found inside folder inputs, left out,
    are added to ``left_out``.
    """
    read = read or ReadOptions()
    jobs: list[Job] = []
    loose: list[Path] = []
    for item in inputs:
        p = Path(item)
        if not (_GLOB_CHARS & set(item)) and p.is_file() and is_manifest(p):
            for row in read_manifest(p, manifest_columns if row_job else ()):
                jobs.append(row_job(row) if row_job else Job(row.device_id, row.path, options, read, accel_path))
        else:
            loose += expand(item, exclude, left_out)
    unique: dict[str, Path] = {}
    for f in loose:
        unique.setdefault(os.path.realpath(f), f)
    files = list(unique.values())
    jobs += [Job(device, str(f.absolute()), options, read, accel_path) for device, f in zip(device_ids(files), files)]
    seen: dict[str, str] = {}
    for job in jobs:
        if job.device_id in seen:
            raise InputError(
                f"device id {job.device_id!r} names two recordings: {seen[job.device_id]} and {job.path}",
                hint="give each recording its own device id (a manifest: device_id,path)",
            )
        seen[job.device_id] = job.path
    return jobs
