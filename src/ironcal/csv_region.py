"""The numeric rows of a CSV recording read at C speed, straight from the file.

:func:`scan` reads the data region of a file (everything from the first numeric row on) in binary
blocks and says whether it is plain: ASCII, no comment (``#``), no blank line, no carriage return.
Then :func:`load` reads the region again in blocks of whole rows into one (N, K) array, so that neither
the text nor a list of its lines is held in memory: each block of a one-character delimiter is parsed by
the compiled :func:`ironcal.csv_native.parse_into` (into place) where the installation built it, else by
:func:`ironcal.csv_parse.parse_block` (numpy's vector operations; both the same doubles as ``strtod``),
and a block they do not take (``nan``, spaces, long fields for numpy's) by numpy's C ``loadtxt``, as is a region delimited
by white space or whose rows end with the delimiter. Anything else — a region that is not plain, a value
``loadtxt`` refuses, rows of the wrong length — returns None, and the caller reads the file line by line
as before, which finds and names the bad value (:mod:`ironcal.recording`).

Measured on the project's machine for 10⁶ rows of three values (issue 14): ``loadtxt`` from the file
0.55–0.7 s of CPU; pyarrow's CSV reader 0.22 s single-threaded and more CPU multi-threaded on the busy
2 cores, but its import alone adds 57 MB of memory, past the budget of the paper's fit (input array
+ 40 MB); numpy's string-to-float cast of the fields 0.9 s; ``json`` 0.95 s; ``float`` over
``str.split`` 0.85 s. So ``loadtxt``, without the list of lines around it; then (issue 14, second round)
:mod:`ironcal.csv_parse` for the usual files, half of ``loadtxt``'s CPU for ``mx,my,mz`` rows.
"""

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ironcal import csv_native
from ironcal.csv_parse import parse_block

#: Bytes per block of the scan.
BLOCK_BYTES = 1 << 20
#: Bytes per block of the parse (whole rows; the arrays of a block then stay in the processor's cache).
PARSE_BYTES = 1 << 18
_BLANK_LINE = re.compile(rb"\n[ \t]*\n")


@dataclass(frozen=True)
class Region:
    """The plain data region of a file: byte ``offset`` of its first row, ``n_lines`` rows, and for
    the delimiter asked about its ``n_delims`` occurrences and the ``n_trailing`` rows it ends."""

    offset: int
    n_lines: int
    n_delims: int
    n_trailing: int


def scan(path: Path, offset: int, delim: str | None, count_delims: bool = True) -> Region | None:
    """Scan the data region of ``path`` from byte ``offset``; None unless it is plain (see the module).

    ``count_delims`` False leaves ``n_delims`` and ``n_trailing`` at 0 (only rows that end with the
    delimiter need them)."""
    d = (delim or " ").encode()
    n_lines = n_delims = n_trailing = 0
    carry = b"\n"  # the region starts a line
    with open(path, "rb") as f:
        f.seek(offset)
        while block := f.read(BLOCK_BYTES):
            if not block.isascii() or b"#" in block or b"\r" in block:
                return None
            joined = carry[-64:] + block
            # A blank line is two newlines in a row: found, and the lines counted, by numpy in a sixth of the
            # CPU of bytes' `b"\n\n" in` and `count` (0.15 s for 10⁶ rows of six values).
            newline = np.frombuffer(block, np.uint8) == 10
            if (newline[0] and carry.endswith(b"\n")) or np.any(newline[1:] & newline[:-1]):
                return None
            if (b" " in block or b"\t" in block) and _BLANK_LINE.search(joined):
                return None
            n_lines += int(np.count_nonzero(newline))
            if count_delims:
                n_delims += block.count(d)
                n_trailing += joined.count(d + b"\n") - carry[-64:].count(d + b"\n")
            carry = joined
    tail = carry[carry.rfind(b"\n") + 1 :]
    if tail:
        if not tail.strip():
            return None  # a last line of spaces
        n_lines += 1
        n_trailing += count_delims and tail.endswith(d)
    return Region(offset, n_lines, n_delims, n_trailing)


def load(path: Path, region: Region, delim: str | None, ncols: int, trailing: bool) -> np.ndarray | None:
    """The (N, ncols) values of a plain region, or None when ``loadtxt`` or the row checks refuse it.

    ``trailing``: every row ends with the delimiter (``1,2,3,``), which is dropped; then every row
    must hold exactly ``ncols`` delimiters.
    """
    if trailing and (delim is None or region.n_trailing != region.n_lines or region.n_delims != ncols * region.n_lines):
        return None
    if trailing or delim is None or len(delim) != 1:
        with open(path, "rb") as raw:
            raw.seek(region.offset)
            values = _loadtxt(io.TextIOWrapper(raw, encoding="ascii"), delim, ncols if trailing else None)
        if values is None or values.shape != (region.n_lines, ncols):
            return None
        return values
    out = np.empty((region.n_lines, ncols))
    flat = out.reshape(-1)
    row = 0
    for block in _row_blocks(path, region.offset):
        n = csv_native.parse_into(block, ncols, delim, flat[row * ncols :])  # into place: no copy
        if n is not None:
            row += n // ncols
            continue
        values = parse_block(block, ncols, delim) if csv_native.LIBRARY is None else None  # the library takes
        if values is None:  # every block the numpy path takes
            values = _loadtxt(io.StringIO(block.decode("ascii")), delim, None)
        if values is None or values.shape[1] != ncols or row + len(values) > len(out):
            return None
        out[row : row + len(values)] = values
        row += len(values)
    return out if row == len(out) else None


def _row_blocks(path: Path, offset: int):
    """The bytes of ``path`` from ``offset`` on, in blocks of whole rows of about :data:`PARSE_BYTES`, each
    ending with a newline (one added to a last row without it)."""
    carry = b""
    with open(path, "rb") as f:
        f.seek(offset)
        while chunk := f.read(PARSE_BYTES):
            data = carry + chunk
            cut = data.rfind(b"\n") + 1
            if cut:
                yield data[:cut]
            carry = data[cut:]
    if carry:
        yield carry + b"\n"


def _loadtxt(text, delim: str | None, usecols: int | None) -> np.ndarray | None:
    """numpy's C ``loadtxt`` of the rows in ``text`` (a text stream), (rows, K) finite values, else None."""
    try:
        values = np.loadtxt(
            text,
            delimiter=delim,
            ndmin=2,
            dtype=float,
            comments=None,
            usecols=None if usecols is None else range(usecols),
        )
    except ValueError:
        return None
    return values if np.all(np.isfinite(values)) else None
