"""Rows of numbers written as CSV text with no Python code per row.

``numpy.savetxt`` formats one row at a time in Python (about 1.5 µs a row for three values here).
:func:`write_table` writes a block of :data:`BLOCK_ROWS` rows at a time, the same characters as
``savetxt`` with the same ``fmt`` and ``delimiter`` (the tests compare them), with memory bounded by
the block:

- ``%.Ng`` and ``%.Nf`` (N ≤ 15), the formats ironcal writes, are formatted by the compiled
  :func:`ironcal.csv_native.format_block` where the installation built it (the same characters), else by numpy's vector
  operations (:func:`format_block`): each value scaled to an integer of N significant digits (or N
  decimals) by one multiplication or division by an exact power of ten, rounded, its digits taken out
  and laid into a fixed-width slot per value, the slots of a block then joined by one boolean selection.
  A value whose rounding the scaled double cannot decide (within a few units in the last place of a
  tie), and nan, infinities and magnitudes beyond 10^±22 of the scale, are formatted by Python's ``%``,
  which is what ``savetxt`` calls: the text is the same character for character;
- any other format by a single ``%`` of the format string repeated once per row (C, no Python per row).
"""

import re
from collections.abc import Sequence
from typing import IO

import numpy as np

from ironcal import csv_native
from ironcal.errors import CalibrationError

#: Rows formatted at a time: 16 384 rows × 13 columns of about 12 characters is 2.6 MB of text.
BLOCK_ROWS = 16384
_FORMAT = re.compile(r"%\.(\d+)([gf])")
#: Width of a value's slot: its sign, digits and point (right-aligned), then 4 for ``e±dd``.
_MAIN, _SUFFIX = 16, 4
_POW10 = 10.0 ** np.arange(23)
_LOG10_2 = float(np.log10(2.0))


def write_table(f: IO[str], table: np.ndarray, fmt: str = "%.9g", delimiter: str = ",") -> None:
    """Write ``table`` (N, K) to ``f`` as N lines of K values formatted by ``fmt`` and joined by ``delimiter``."""
    array = np.asarray(table, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    _write_blocks(
        f, (array[i : i + BLOCK_ROWS] for i in range(0, len(array), BLOCK_ROWS)), array.shape[1], fmt, delimiter
    )


def write_columns(f: IO[str], columns: Sequence[np.ndarray], fmt: str = "%.9g", delimiter: str = ",") -> None:
    """:func:`write_table` of the table whose K columns are ``columns`` (each (N,)), put together a block at a
    time (no (N, K) table in memory)."""
    cols = [np.asarray(c, dtype=float) for c in columns]
    n = len(cols[0]) if cols else 0
    if any(c.shape != (n,) for c in cols):
        raise ValueError("write_columns needs columns of one length, each (N,)")
    blocks = (np.column_stack([c[i : i + BLOCK_ROWS] for c in cols]) for i in range(0, n, BLOCK_ROWS))
    _write_blocks(f, blocks, len(cols), fmt, delimiter)


def _write_blocks(f: IO[str], blocks, k: int, fmt: str, delimiter: str) -> None:
    """Write each block (rows, ``k``) of ``blocks`` in turn (see the module docstring for how)."""
    row = delimiter.join([fmt] * k) + "\n"
    vector = _FORMAT.fullmatch(fmt) and len(delimiter) == 1 and k > 0
    native = vector and csv_native.LIBRARY is not None
    for block in blocks:
        text = _native_block(block, fmt, delimiter) if native else None
        if text is None and vector:
            text = format_block(block, fmt, delimiter)
        f.write(text if text is not None else (row * len(block)) % tuple(block.ravel().tolist()))


def _native_block(block: np.ndarray, fmt: str, delimiter: str) -> str | None:
    """:func:`ironcal.csv_native.format_block` of ``block`` in ``fmt`` (``%.Ng``/``%.Nf``), or None."""
    match = _FORMAT.fullmatch(fmt)
    return csv_native.format_block(block, match[2], int(match[1]), delimiter) if match else None


def format_block(block: np.ndarray, fmt: str, delimiter: str = ",") -> str | None:
    """The CSV text of ``block`` (rows, K) in ``fmt`` (``%.Ng`` or ``%.Nf``), as Python's ``%`` writes it, or None
    when the format is beyond the vector path (see the module docstring)."""
    match = _FORMAT.fullmatch(fmt)
    if match is None or not len(block):
        return None
    digits, kind = int(match[1]), match[2]
    if (kind == "g" and not 1 <= digits <= 15) or (kind == "f" and digits > 15):
        return None
    x = np.ascontiguousarray(block, dtype=float).ravel()
    with np.errstate(all="ignore"):  # nan, infinities and overflowing scales are left to Python
        parts = _general(x, digits) if kind == "g" else _fixed(x, digits)
    if parts is None:
        return None
    z, places, whole, exponent = parts
    negative = np.signbit(x)
    length = whole + np.maximum(places, 0) + (places > 0) + negative
    places = np.where(length > _MAIN, -1, places)  # too long for a slot: Python's
    python = np.flatnonzero(~np.isfinite(x) | (places < 0))
    texts = [(fmt % x[i]).encode() for i in python.tolist()]  # what the vector path leaves to Python
    if any(len(t) > _MAIN for t in texts):
        return None
    width = int(max(length[places >= 0].max(initial=1), max(map(len, texts), default=1)))
    has_exponent = exponent is not None and bool(np.any(exponent != _NO_EXPONENT))
    slot = width + (_SUFFIX if has_exponent else 0) + 1
    slots = np.zeros((len(x), slot), np.uint8)
    _lay_out(z, np.maximum(places, 0), whole, negative, slots[:, :width])
    if has_exponent:
        has = exponent != _NO_EXPONENT
        e = np.abs(np.where(has, exponent, 0))
        suffix = slots[:, width : width + _SUFFIX]
        suffix[:, 0] = ord("e")
        suffix[:, 1] = np.where(exponent < 0, ord("-"), ord("+"))
        suffix[:, 2] = 48 + e // 10
        suffix[:, 3] = 48 + e % 10
        suffix *= has[:, None]
    slots[:, -1] = ord(delimiter)
    slots.reshape(len(block), -1)[:, -1] = 10
    for i, text in zip(python.tolist(), texts):
        slots[i, :-1] = 0
        slots[i, width - len(text) : width] = np.frombuffer(text, np.uint8)
    return slots.tobytes().translate(None, b"\0").decode("ascii")  # the unused bytes of each slot are 0


_NO_EXPONENT = np.iinfo(np.int64).min


def _scaled(ax: np.ndarray, power: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ax · 10^power`` (one rounding: the power is exact for |power| ≤ 22) and where that holds."""
    ok = np.abs(power) <= 22
    p = _POW10[np.minimum(np.abs(power), 22)]
    return np.where(power >= 0, ax * p, ax / p), ok


def _rounded(s: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest integer to the exact value ``s`` stands for, and ``ok`` where the double decides it: off a
    tie by more than 4 units in the last place of ``s`` (the scaling's one rounding, with a margin)."""
    below = np.floor(s)
    ok &= np.abs(s - below - 0.5) > 4 * np.spacing(s)
    return below + (s - below > 0.5), ok


def _general(x: np.ndarray, precision: int):
    """``%.{precision}g``: (z, places, whole digits, exponent) per value (see :func:`_lay_out`); places −1 marks a
    value for Python. z is the integer of the printed digits."""
    ax = np.abs(x)
    finite = np.isfinite(x)
    nonzero = finite & (ax > 0)
    ax_safe = np.where(nonzero, ax, 1.0)
    e0 = np.floor((np.frexp(ax_safe)[1] - 1) * _LOG10_2).astype(np.int64)  # floor(log10), or one less
    top = 10.0 ** (precision - 1)
    s, ok = _scaled(ax_safe, precision - 1 - e0)
    for step in (-1, 1):  # log10 can be one off near powers of ten (about one value in six): those again
        off = np.flatnonzero((s < top) if step < 0 else (s >= 10 * top))
        if len(off):
            e0[off] += step
            s[off], ok[off] = _scaled(ax_safe[off], precision - 1 - e0[off])
    r, ok = _rounded(s, ok)
    carry = r >= 10 * top
    r = np.where(carry, top, r)
    e0 = e0 + carry
    r = np.where(nonzero, r, 0.0)
    e0 = np.where(nonzero, e0, 0)
    trailing = _trailing_zeros(r.astype(np.int64), precision - 1)
    fixed = (e0 >= -4) & (e0 < precision)
    places = np.where(fixed, np.maximum(precision - 1 - e0 - trailing, 0), precision - 1 - trailing)
    drop = np.where(fixed, precision - 1 - e0 - places, trailing)
    z = (r / _POW10[drop]).astype(np.int64)  # exact: the dropped digits are zeros
    whole = np.where(fixed, np.maximum(e0 + 1, 1), 1)
    exponent = np.where(fixed | ~nonzero, _NO_EXPONENT, e0)
    places = np.where(nonzero & ~ok, -1, np.where(nonzero, places, 0))
    places[~finite] = -1
    return z, places, whole, exponent


def _trailing_zeros(r: np.ndarray, most: int) -> np.ndarray:
    """How many of the last ``most`` decimal digits of the integers ``r`` (≥ 0) are zeros after the last non-zero
    one (0 for r = 0)."""
    q = r.astype(np.int32) if r.max(initial=0) < 2**31 else r  # int32 divides twice as fast
    count = np.zeros(len(r), np.int64)
    rows = np.flatnonzero(r > 0)
    q = q[rows]
    for _ in range(most):  # each digit over the values whose digits so far are all zeros (a tenth, then fewer)
        if not len(rows):
            break
        next_q = q // 10
        zero = q == next_q * 10
        rows, q = rows[zero], next_q[zero]
        count[rows] += 1
    return count


def _fixed(x: np.ndarray, decimals: int):
    """``%.{decimals}f``: (z, places, whole digits, None) per value; places −1 marks a value for Python."""
    ax = np.abs(x)
    finite = np.isfinite(x)
    ax_safe = np.where(finite, ax, 0.0)
    s = ax_safe * _POW10[decimals]
    r, ok = _rounded(s, finite & (s < 2.0**52))
    z = np.where(ok, r, 0.0).astype(np.int64)
    whole = np.ones(len(x), np.int64)
    for j in range(decimals + 1, 16):
        whole += z >= 10**j
    places = np.where(ok, decimals, -1)
    return z, places, whole, None


def _lay_out(z, places, whole, negative, slots) -> None:
    """Write each value's sign, ``whole`` digits, point and ``places`` digits (the digits of the integer ``z``,
    zero-padded on the left) right-aligned into its row of ``slots`` (n, width), zeros before them.

    Built one column at a time (counted from the right) over all values, each column a contiguous
    vector written into its column of the slots."""
    n, width = slots.shape
    n_digits = min(int(max((whole + places).max(), 1)), width)
    digits = np.zeros((n_digits + 1, n), np.uint8)  # digit j of z counted from the right; a row of zeros last
    q = z.astype(np.int32) if z.max(initial=0) < 2**31 else z  # int32 divides twice as fast
    for j in range(n_digits):
        next_q = q // 10
        digits[j] = q - next_q * 10
        q = next_q
    pl = places.astype(np.int8)
    has_point = pl > 0
    length = (whole + places + has_point).astype(np.int8)
    end = length + negative
    for j in range(width):
        d = digits[min(j, n_digits)]
        left = digits[min(j - 1, n_digits)] if j else digits[n_digits]
        shift = has_point & (pl < j)  # left of the point the digits sit one column further
        c = d + shift * (left - d)
        c += np.uint8(48)
        point = has_point & (pl == j)
        c -= point * (c - np.uint8(ord(".")))  # digits are above "." (46): no wrap
        sign = negative & (length == j)
        c -= sign * (c - np.uint8(ord("-")))  # a "0" there: above "-" (45)
        c *= end > j
        slots[:, width - 1 - j] = c  # a strided column: a third of the CPU of a (width, n) block transposed


def check_finite(table: np.ndarray, where: str, what: str = "a calibrated value", missing=None) -> None:
    """Refuse to write a table holding NaN or infinity (an overflow of a calculation on extreme values): a
    result that is not a number is never written as if it were one. Raises :class:`CalibrationError`.

    ``table`` (N, K) or (N,). ``missing`` (N,) marks the rows whose NaN is the documented "no value" (a heading
    of an overflowed sample).
    """
    array = np.asarray(table, dtype=float)
    check_finite_columns([array] if array.ndim < 2 else list(array.T), where, what, missing)


def check_finite_columns(
    columns: Sequence[np.ndarray], where: str, what: str = "a calibrated value", missing=None
) -> None:
    """:func:`check_finite` of the table whose columns are ``columns`` (each (N,)), without making it."""
    if not columns:
        return
    bad = np.zeros(len(columns[0]), dtype=bool)
    allowed = None if missing is None else np.asarray(missing, dtype=bool)
    for column in columns:
        not_finite = ~np.isfinite(np.asarray(column, dtype=float))
        if allowed is not None:
            not_finite[allowed] &= ~np.isnan(np.asarray(column, dtype=float)[allowed])
        bad |= not_finite
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise CalibrationError(
            f"{what} is not a finite number (sample {row + 1}: an overflow), so nothing was written",
            where=where,
            hint="the recording holds values far beyond a magnetometer's, or the calibration is not this sensor's: "
            "check both with `ironcal check`",
        )
