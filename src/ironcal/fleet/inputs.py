"""What a batch calibrates: recordings from globs, folders and manifests, each a :class:`Job`.

A manifest is a CSV file with a header holding ``device_id`` and ``path`` (relative to the manifest's
folder) and, optionally, columns named like the options of ``ironcal fit`` (``field``, ``lat``,
``lon``, ``alt``, ``date``, ``method``, ``units`` ...), whose non-empty cells override the batch's
options for that row. A folder stands for every ``*.csv`` below it; a glob (``*``, ``?``, ``[``,
``**``) for the files it matches. Outside a manifest, a recording's device id is its file name without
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
    non-empty override cells ``values`` (column name -> text)."""

    manifest: str
    line: int
    device_id: str
    path: str
    values: dict[str, str]

    @property
    def where(self) -> str:
        return f"{self.manifest}:{self.line}"


def is_manifest(path: Path) -> bool:
    """A CSV file whose first line that is not a comment names the columns ``device_id`` and ``path``."""
    try:
        with path.open(encoding="utf-8-sig", newline="") as f:
            for line in f:
                if line.strip() and not line.lstrip().startswith("#"):
                    names = {c.strip().lower() for c in next(csv.reader([line]))}
                    return {"device_id", "path"} <= names
    except (OSError, UnicodeDecodeError):
        return False
    return False


def read_manifest(path: str | os.PathLike, columns: Collection[str]) -> list[ManifestRow]:
    """The rows of a manifest; ``columns`` are the override columns allowed besides ``device_id`` and
    ``path`` (``-`` and ``_`` are the same in a name). Raises :class:`InputError` naming the line of a
    missing cell, an unknown column, a device id that cannot be a file name or a repeated device id."""
    p = Path(path)
    allowed = {c.replace("_", "-") for c in columns}
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the manifest: {exc}", where=str(p)) from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip() and not line.startswith("#")]
    if not lines:
        raise InputError("the manifest is empty", where=str(p), hint="its first line names the columns: device_id,path")
    header_line, header = lines[0][0], [c.strip().lower().replace("_", "-") for c in next(csv.reader([lines[0][1]]))]
    unknown = [c for c in header if c not in allowed | {"device-id", "path"}]
    if unknown:
        raise InputError(
            f"unknown manifest column(s) {', '.join(unknown)}",
            where=f"{p}:{header_line}",
            hint=f"columns: device_id, path and the options of `ironcal fit` ({', '.join(sorted(allowed))})",
        )
    rows: list[ManifestRow] = []
    seen: dict[str, int] = {}  # device id: line
    for number, cells in zip([n for n, _ in lines[1:]], csv.reader([line for _, line in lines[1:]])):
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
        rows.append(ManifestRow(str(p), number, device_id, str(full.absolute()), values))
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


def expand(pattern: str, exclude: Path | None = None) -> list[Path]:
    """The recordings an input names: a glob's matching files, a folder's ``*.csv`` files (recursively),
    or the file itself; files under ``exclude`` (the batch's output folder) are left out. Raises
    :class:`InputError` when it names nothing."""
    if _GLOB_CHARS & set(pattern):
        found = [Path(f) for f in sorted(glob.glob(pattern, recursive=True)) if Path(f).is_file()]
        what, hint = "matches no file", "check the pattern; quote it so that the shell does not expand it"
    elif Path(pattern).is_dir():
        found = sorted(f for f in Path(pattern).rglob("*.csv") if f.is_file() and not _hidden(f, Path(pattern)))
        what, hint = "holds no .csv file", "give a glob such as 'logs/**/*.txt' for other names"
    elif Path(pattern).is_file():
        found = [Path(pattern)]
        what, hint = "", None
    else:
        raise InputError("no such file or folder", where=pattern, hint="check the path")
    if exclude is not None:
        out = Path(os.path.realpath(exclude))
        found = [f for f in found if not Path(os.path.realpath(f)).is_relative_to(out)]
    if not found:
        raise InputError(what or "is inside the output folder", where=pattern, hint=hint)
    return found


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts)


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
) -> list[Job]:
    """The jobs of ``inputs`` (globs, folders, recordings, manifests) with the batch's ``options``.

    A manifest's rows become jobs through ``row_job`` (which applies its override cells); without it
    a manifest may hold no override column. The same file named twice is one job; a device id given
    twice is an :class:`InputError`.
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
            loose += expand(item, exclude)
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
