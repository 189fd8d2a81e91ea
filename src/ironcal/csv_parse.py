"""Plain decimal numbers of a CSV block parsed with numpy's vector operations, to the same floats as ``strtod``.

:func:`parse_block` takes the bytes of whole rows (``13.65,15,-2.85\\n`` ...) and returns their values, or
None when the block holds anything but fields ``[+-]digits[.digits]`` (digits on at least one side of the
point; a few fields with an exponent, ``e[+-]digits``, are handed to ``float``) of at most
:data:`MAX_FIELD` characters, one delimiter between fields and a newline
after each row's last. The caller then parses that block some other way (:mod:`ironcal.csv_region` hands it
to numpy's ``loadtxt``), so ``nan``, spaces, a malformed row or a bad value never reach the fast path.

How: every byte is classified with a few comparisons over the block (digit value, decimal point; signs
must follow a delimiter or an exponent mark), the field ends are found, the 16 bytes that end each field
are loaded as two 64-bit words (an unaligned view, one gather per word) with the bytes before the field
masked off, and the rest is arithmetic within the words: the point located and taken out, eight digits to
an integer in three multiplications (Lemire's method). A field is then an integer M and a count q of
digits after the point, and its value is M / 10^q. A block whose fields all hold at most eight characters
(a magnetometer's ``13.65``, ``-512``) needs the second word only: half the work. With M < 2^53 and q ≤ 15 both are exact doubles and one
IEEE division is correctly rounded: exactly the double ``strtod`` (and ``float``, ``numpy.loadtxt``)
returns (Clinger's fast path). Any other field sends the block to the caller. Fields with an exponent
(``%.9g`` writes one for values below 10⁻⁴, an accelerometer axis near zero) are few: ``float`` parses them,
the same ``strtod``.
"""

import numpy as np

#: Longest field the fast path takes, in characters (sign, point and exponent included).
MAX_FIELD = 16
_DIGITS = np.uint64(0x0F0F0F0F0F0F0F0F)
_POINTS = np.uint64(0x8080808080808080)
_M8 = np.uint64(0x000000FF000000FF)
_MUL1 = np.uint64(100 + (1000000 << 32))
_MUL2 = np.uint64(1 + (10000 << 32))
_U = {k: np.uint64(k) for k in (7, 8, 9, 10, 16, 32, 56)}
_TWO53 = np.uint64(1 << 53)
_E8 = np.uint64(100_000_000)
_SIGNED_POW10 = np.concatenate([10.0 ** np.arange(MAX_FIELD), -(10.0 ** np.arange(MAX_FIELD))])  # ±10^q
_BYTE_RANK = np.uint64(0x0001020304050607 + 0x0101010101010101)  # byte j holds 8 − j
#: rank_lo + 9·rank_hi (each 0 for none, k + 1 for byte k) → index in the window, 16 for none.
_RANK_INDEX = np.full(81, 16, np.int64)
_RANK_INDEX[1:9] = np.arange(8)
_RANK_INDEX[9::9] = np.arange(8, 16)
#: Places after the point for a point at window index i (16: no point).
_PLACES = np.append(15 - np.arange(16), 0)


def _window_masks() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Masks of the 16-byte window as its two little-endian words (bytes 0–7, 8–15), indexed 0..16:
    ``keep[k]`` the last k bytes (a field of k characters ends the window); for a point at byte i (16: no
    point), ``below_point[i]`` the bytes before it and ``above_point[i]`` those after it (all for 16)."""
    names = ("keep", "below_point", "above_point")
    tables = {name: np.zeros((17, 16), np.uint8) for name in names}
    for k in range(17):
        tables["keep"][k, 16 - k :] = 0xFF
        tables["below_point"][k, :k] = 0xFF
        tables["above_point"][k, k + 1 :] = 0xFF
    tables["below_point"][16] = 0  # no point: nothing moves
    tables["above_point"][16] = 0xFF
    return {name: (t.view(np.uint64)[:, 0].copy(), t.view(np.uint64)[:, 1].copy()) for name, t in tables.items()}


_MASKS = _window_masks()


def _eight(d: np.ndarray) -> np.ndarray:
    """The integers 0..99 999 999 written by eight digit values per word, first digit in the lowest byte."""
    d = d * _U[10] + (d >> _U[8])
    return ((d & _M8) * _MUL1 + ((d >> _U[16]) & _M8) * _MUL2) >> _U[32]


def _sixteen(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The integers written by the 16 digit values of the words ``lo`` (first eight) and ``hi``."""
    return _eight(lo) * _E8 + _eight(hi)


def _index(lo: np.ndarray, hi: np.ndarray, bit: int) -> np.ndarray:
    """Index 0..15 in the window of the one marked byte (``bit`` set in that byte of ``lo`` or ``hi``, and in
    no other); 16 where none is.

    A word with bit 0 of byte k set, times a word whose byte j holds 8 − j, has k + 1 in its top byte (the
    product is that word shifted by whole bytes, so nothing carries); a table turns the two ranks into the index.
    """
    shift = _U[bit]
    rank = ((lo >> shift) * _BYTE_RANK) >> _U[56]
    rank += (((hi >> shift) * _BYTE_RANK) >> _U[56]) * _U[9]
    return _RANK_INDEX[rank.view(np.int64)]


def _at_most_one(lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether no window has more than one marked byte."""
    return bool(np.all(np.bitwise_count(lo) + np.bitwise_count(hi) <= 1))


def parse_block(block: bytes, ncols: int, delim: str) -> np.ndarray | None:
    """The values (rows, ``ncols``) of ``block``, whole rows each ending in a newline and separated by the
    one-character ``delim``; None unless every field is a plain decimal (see the module docstring)."""
    a = np.frombuffer(block, np.uint8)
    d = ord(delim)
    if not len(a) or a[-1] != 10 or d in b"+-.0123456789eE\n":
        return None
    code = a - np.uint8(48)
    digit = code < 10
    point = a == 46
    sep = a == d
    sep |= a == 10
    minus = a == 45
    sign = minus | (a == 43)
    exponent = (a == 101) | (a == 69) if b"e" in block or b"E" in block else None
    ok = digit | point | sep | sign
    if exponent is not None:
        ok |= exponent
    if not ok.all():
        return None
    may_sign = sep[:-1] if exponent is None else sep[:-1] | exponent[:-1]
    if np.any(sign[1:] & ~may_sign):
        return None  # a sign inside a mantissa or an exponent
    ends = np.flatnonzero(sep)
    if len(ends) % ncols:
        return None
    kinds = a[ends].reshape(-1, ncols)
    if not (np.all(kinds[:, -1] == 10) and np.all(kinds[:, :-1] == d)):
        return None
    starts = np.empty_like(ends)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    lens = ends - starts
    if lens.min() < 1 or lens.max() > MAX_FIELD:
        return None
    code *= digit  # digit values, 0 elsewhere
    code |= point.view(np.uint8) << np.uint8(7)
    with_e = None
    if exponent is not None:  # the few fields with an exponent: float's, below; zeros (a valid 0) meanwhile
        at = np.searchsorted(ends, np.flatnonzero(exponent))  # non-decreasing: unique by neighbours (np.unique
        with_e = at[np.concatenate(([True], at[1:] != at[:-1]))] if len(at) else at  # would import numpy.ma)
        if len(with_e) > max(len(ends) // 8, 64):
            return None  # mostly exponents: loadtxt is as fast
        for i in with_e.tolist():
            code[starts[i] : ends[i]] = 0
    padded = np.zeros(len(a) + 16, np.uint8)
    padded[16:] = code
    words = np.ndarray((len(padded) - 7,), np.uint64, padded, 0, (1,))  # the word at every byte offset
    if lens.max() <= 8:  # every field within the word before its end: half the work
        fields = _short_fields(words, ends, lens)
    else:
        fields = _long_fields(words, ends, lens)
    if fields is None:
        return None
    mantissa, places, has_point = fields
    n_digits = lens - has_point - sign[starts]
    if with_e is not None:
        n_digits[with_e] = 1
    if n_digits.min() < 1:
        return None  # a field of a sign or a point alone
    values = mantissa.astype(np.float64)
    values /= _SIGNED_POW10[places + minus[starts] * MAX_FIELD]
    if with_e is not None:
        try:
            values[with_e] = [float(block[starts[i] : ends[i]]) for i in with_e.tolist()]
        except ValueError:
            return None
        if not np.all(np.isfinite(values[with_e])):
            return None  # beyond a double: loadtxt's, and the caller's error
    return values.reshape(-1, ncols)


def _long_fields(words: np.ndarray, ends: np.ndarray, lens: np.ndarray):
    """(mantissa, places, has_point) of fields of at most 16 bytes, from the two words before each field's end
    (``words`` the word at every offset of the digit values, points marked by their top bit); None when a field
    holds two points or its digits reach 2^53."""
    lo, hi = words[ends], words[ends + 8]  # the 16 bytes before each field's end
    keep_lo, keep_hi = _MASKS["keep"]
    lo &= keep_lo[lens]
    hi &= keep_hi[lens]
    points_lo, points_hi = lo & _POINTS, hi & _POINTS
    if not _at_most_one(points_lo, points_hi):
        return None
    has_point = (points_lo | points_hi) != 0
    digits_lo, digits_hi = lo & _DIGITS, hi & _DIGITS
    if has_point.any():  # take the point out: the bytes before it move one place to the right
        point_at = _index(points_lo, points_hi, 7)
        places = _PLACES[point_at]
        below_lo, below_hi = _MASKS["below_point"]
        above_lo, above_hi = _MASKS["above_point"]
        left_lo, left_hi = digits_lo & below_lo[point_at], digits_hi & below_hi[point_at]
        digits_hi &= above_hi[point_at]
        digits_hi |= left_hi << _U[8]
        digits_hi |= left_lo >> _U[56]
        digits_lo &= above_lo[point_at]
        digits_lo |= left_lo << _U[8]
    else:
        places = np.zeros(len(ends), np.int64)
    mantissa = _sixteen(digits_lo, digits_hi)
    if mantissa.max() >= _TWO53:
        return None
    return mantissa, places, has_point


def _short_fields(words: np.ndarray, ends: np.ndarray, lens: np.ndarray):
    """:func:`_long_fields` of fields of at most 8 bytes: the second word alone (the first is all masked off,
    and a point is at a window index of 8 or more); the same numbers."""
    hi = words[ends + 8]
    hi &= _MASKS["keep"][1][lens]
    points_hi = hi & _POINTS
    if not np.all(np.bitwise_count(points_hi) <= 1):
        return None
    has_point = points_hi != 0
    digits_hi = hi & _DIGITS
    if has_point.any():
        rank = ((points_hi >> _U[7]) * _BYTE_RANK) >> _U[56]  # k + 1 for a point at byte k of the word, 0 for none
        point_at = _RANK_INDEX[(rank * _U[9]).view(np.int64)]
        places = _PLACES[point_at]
        left_hi = digits_hi & _MASKS["below_point"][1][point_at]
        digits_hi &= _MASKS["above_point"][1][point_at]
        digits_hi |= left_hi << _U[8]
    else:
        places = np.zeros(len(ends), np.int64)
    return _eight(digits_hi), places, has_point
