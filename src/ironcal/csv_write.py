"""Rows of numbers written as CSV text with no Python code per row.

``numpy.savetxt`` formats one row at a time in Python (about 1.5 µs a row for three values here).
:func:`write_table` formats a block of :data:`BLOCK_ROWS` rows with a single ``%`` of a format string
repeated once per row, which runs in C, and writes the block: the same characters as ``savetxt`` with
the same ``fmt`` and ``delimiter`` (the tests compare them), three times faster, and memory bounded by
the block.
"""

from typing import TextIO

import numpy as np

from ironcal.errors import CalibrationError

#: Rows formatted at a time: 16 384 rows × 13 columns of about 12 characters is 2.6 MB of text.
BLOCK_ROWS = 16384


def write_table(f: TextIO, table: np.ndarray, fmt: str = "%.9g", delimiter: str = ",") -> None:
    """Write ``table`` (N, K) to ``f`` as N lines of K values formatted by ``fmt`` and joined by ``delimiter``."""
    table = np.asarray(table, dtype=float)
    if table.ndim == 1:
        table = table[:, None]
    row = delimiter.join([fmt] * table.shape[1]) + "\n"
    for i in range(0, len(table), BLOCK_ROWS):
        block = table[i : i + BLOCK_ROWS]
        f.write((row * len(block)) % tuple(block.ravel().tolist()))


def check_finite(table: np.ndarray, where: str, what: str = "a calibrated value", missing=None) -> None:
    """Refuse to write a table holding NaN or infinity (an overflow of a calculation on extreme values): a
    result that is not a number is never written as if it were one. Raises :class:`CalibrationError`.

    ``missing`` (N,) marks the rows whose NaN is the documented "no value" (a heading of an overflowed sample).
    """
    table = np.asarray(table, dtype=float)
    bad = ~np.isfinite(table)
    if missing is not None:
        bad[np.asarray(missing, dtype=bool)] &= ~np.isnan(table[np.asarray(missing, dtype=bool)])
    if bad.any():
        row = int(np.flatnonzero(bad.any(axis=-1) if bad.ndim > 1 else bad)[0])
        raise CalibrationError(
            f"{what} is not a finite number (sample {row + 1}: an overflow), so nothing was written",
            where=where,
            hint="the recording holds values far beyond a magnetometer's, or the calibration is not this sensor's: "
            "check both with `ironcal check`",
        )
