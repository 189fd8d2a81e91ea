"""The compiled CSV text routines (``csv_native.c``), loaded with ctypes when the installation built them.

``pip install`` compiles ``csv_native.c`` into ``ironcal/_csv_native.so`` when a C compiler is found
(``hatch_build.py``; no Python headers needed). Where it is present, :mod:`ironcal.csv_region` parses
plain blocks with :func:`parse_into` (straight into the recording's array) and :mod:`ironcal.csv_write` formats ``%.Ng``/``%.Nf`` with
:func:`format_block`: the same doubles and the same characters as the numpy paths
(:mod:`ironcal.csv_parse`, :func:`ironcal.csv_write.format_block`) and Python's ``%``, with about a third
of their CPU (30–60 ns a value here, ``bench/csv_io.py``). Where it is absent, or when the environment sets
``IRONCAL_PURE_PYTHON=1``, :data:`LIBRARY` is None and those paths run instead; every result is the same.

The library states its version (``ironcal_csv_native_version``); one built from another version of the
source, or by a compiler that does not round each double operation once, is not used. In a locale whose
decimal point is not ``.`` (a host program's ``setlocale``), the C library's ``strtod`` and ``snprintf``
would follow it and Python would not: the library then takes only what it does without them, and
leaves the rest (every block it formats, long fields it parses) to the numpy paths.
"""

import ctypes
import os
from pathlib import Path

import numpy as np

#: The version of ``csv_native.c`` this module calls (``IRONCAL_CSV_NATIVE_VERSION`` there).
VERSION = 1
#: File name of the compiled library inside the package folder.
FILE_NAME = "_csv_native.so"
#: Setting this environment variable to 1 makes ironcal use its numpy paths only.
PURE_PYTHON_VARIABLE = "IRONCAL_PURE_PYTHON"
#: Bytes of text a value can take in the library's fast paths (sign, 17 digits, point, ``e-308``) and its
#: delimiter; and the room it wants free before any one value (its snprintf fallback).
_VALUE_BYTES = 24
_HEADROOM = 402


def _load() -> ctypes.CDLL | None:
    if os.environ.get(PURE_PYTHON_VARIABLE, "") not in ("", "0"):
        return None
    path = Path(__file__).with_name(FILE_NAME)
    if not path.exists():
        return None
    try:
        library = ctypes.CDLL(str(path))
        if library.ironcal_csv_native_version() != VERSION:
            return None
    except (OSError, AttributeError):
        return None
    library.ironcal_parse_block.restype = ctypes.c_long
    library.ironcal_parse_block.argtypes = [
        ctypes.c_char_p,
        ctypes.c_size_t,
        ctypes.c_int,
        ctypes.c_char,
        ctypes.c_void_p,
        ctypes.c_size_t,
    ]
    library.ironcal_format_block.restype = ctypes.c_long
    library.ironcal_format_block.argtypes = [
        ctypes.c_void_p,
        ctypes.c_size_t,
        ctypes.c_size_t,
        ctypes.c_int,
        ctypes.c_char,
        ctypes.c_char,
        ctypes.c_void_p,
        ctypes.c_size_t,
    ]
    return library


#: The loaded library, or None (not built, another version, or ``IRONCAL_PURE_PYTHON=1``).
LIBRARY = _load()


def parse_block(block: bytes, ncols: int, delim: str) -> np.ndarray | None:
    """The values (rows, ``ncols``) of ``block``: whole rows, each ending in a newline, of plain decimal fields
    (``[+-]digits[.digits][e[+-]digits]``) separated by the one-character ``delim``, exactly the doubles of
    ``strtod``; None when the library is absent or the block holds anything else (the caller then reads it
    another way)."""
    out = np.empty((block.count(b"\n"), ncols))
    n = parse_into(block, ncols, delim, out.reshape(-1))
    return out if n == out.size else None


def parse_into(block: bytes, ncols: int, delim: str, out: np.ndarray) -> int | None:
    """:func:`parse_block` written straight into ``out`` (a contiguous 1-D float64 array, row after row): the
    number of values written, or None when the library is absent, the block is not plain or ``out`` has not
    the room (``out`` may then hold some of the block's values)."""
    if LIBRARY is None or len(delim) != 1 or not delim.isascii() or ncols < 1:
        return None
    if out.dtype != np.float64 or out.ndim != 1 or not out.flags.c_contiguous:
        raise ValueError("parse_into needs a contiguous 1-D float64 array")
    n = LIBRARY.ironcal_parse_block(block, len(block), ncols, delim.encode(), out.ctypes.data, out.size)
    return n if n >= 0 else None


def format_block(block: np.ndarray, kind: str, digits: int, delimiter: str) -> str | None:
    """The CSV text of ``block`` (rows, K) with every value written as ``%.{digits}{kind}`` (``kind`` ``g``,
    digits 1–15, or ``f``, digits 0–15) joined by the one-character ``delimiter``, each row ended by a newline:
    exactly Python's ``%``. None when the library is absent, the format is not one of those, or the locale's
    decimal point is not ``.`` (the library's snprintf would follow it; Python's ``%`` does not)."""
    if LIBRARY is None or len(delimiter) != 1 or not delimiter.isascii() or block.ndim != 2 or not block.shape[1]:
        return None
    if not ((kind == "g" and 1 <= digits <= 15) or (kind == "f" and 0 <= digits <= 15)):
        return None
    x = np.ascontiguousarray(block, dtype=np.float64)
    out = np.empty(x.size * _VALUE_BYTES + _HEADROOM, np.uint8)
    n = LIBRARY.ironcal_format_block(
        x.ctypes.data, x.shape[0], x.shape[1], digits, kind.encode(), delimiter.encode(), out.ctypes.data, out.size
    )
    if n < 0:
        return None
    return out[:n].tobytes().decode("ascii")
