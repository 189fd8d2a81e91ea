"""Affine maps and vector lengths of (N, D) sample arrays, in blocks: the same numbers, less memory; the
lengths of rows and the median of a vector, numpy's numbers in less time.

``matrix · (v − offset)`` of a whole recording as one matrix product puts an N×3 temporary beside the
result and, past about 10⁵ rows, starts OpenBLAS's thread pool, which on a busy 2-core machine costs
more CPU than it saves. Here both run over blocks of :data:`BLOCK` rows; each block is the same
expression, so the results are bit for bit those of the one-shot form (the tests check it).
"""

import numpy as np

#: Rows per block: 16 384 × 3 doubles = 393 kB.
BLOCK = 16384


def affine(v: np.ndarray, offset: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``(v − offset) @ matrix.T`` (N, D') for samples v (N, D), offset (D,), matrix (D', D)."""
    v = np.asarray(v, dtype=float)
    matrix = np.asarray(matrix, dtype=float)
    out = np.empty((len(v), matrix.shape[0]))
    for i in range(0, len(v), BLOCK):
        np.matmul(v[i : i + BLOCK] - offset, matrix.T, out=out[i : i + BLOCK])
    return out


def lengths(v: np.ndarray, offset: np.ndarray | None = None, matrix: np.ndarray | None = None) -> np.ndarray:
    """|v| (N,) of samples v (N, D), or |matrix · (v − offset)| when a map is given, without the (N, D) map."""
    v = np.asarray(v, dtype=float)
    out = np.empty(len(v))
    for i in range(0, len(v), BLOCK):
        block = v[i : i + BLOCK] if matrix is None else (v[i : i + BLOCK] - offset) @ np.asarray(matrix).T
        out[i : i + BLOCK] = np.sqrt(np.add.reduce(block * block, axis=1))
    return out


def length_stats(v: np.ndarray, units: str, offset: np.ndarray | None = None, matrix: np.ndarray | None = None) -> dict:
    """The statistics of :func:`ironcal.calibration.norm_stats` (mean, std, min, max in ``units``, spread
    in %) of |v| or |matrix · (v − offset)| for samples v (N, 3), the same numbers with one N-vector."""
    norms = lengths(v, offset, matrix)
    mean = float(norms.mean())
    std = float(norms.std())
    return {
        "units": units,
        "mean": mean,
        "std": std,
        "min": float(norms.min()),
        "max": float(norms.max()),
        "spread_percent": 100.0 * std / mean if mean > 0 else None,
    }


def row_norms(v: np.ndarray) -> np.ndarray:
    """``numpy.linalg.norm(v, axis=1)`` (N,) for v (N, D), bit for bit, in half its time: the squares summed
    column by column in the same order as its reduction (for D ≤ 7; beyond, its own), without the reduction over short rows."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2 or not 1 <= v.shape[1] <= 7:
        return np.linalg.norm(v, axis=1)
    total = v[:, 0] * v[:, 0]
    for j in range(1, v.shape[1]):
        total += v[:, j] * v[:, j]
    return np.sqrt(total, out=total)


def median(values: np.ndarray) -> np.float64:
    """``numpy.median`` of a 1-D array, the same number (nan when one is nan), without importing ``numpy.ma``.

    ``numpy.median`` checks for masked arrays on its first call, which imports numpy's masked-array
    package (about 20 ms of CPU, a few percent of a small ``ironcal fit``). Like it: a partition at the
    middle (and at the end, where a nan would go), the middle element or the mean of the two.
    """
    a = np.asarray(values, dtype=float)
    n = len(a)
    if a.ndim != 1 or n == 0:
        return np.median(a)
    half = n // 2
    part = np.partition(a, [half - 1, half, -1] if n % 2 == 0 else [half, -1])
    if np.isnan(part[-1]):
        return np.float64(np.nan)
    return part[half] if n % 2 else (part[half - 1] + part[half]) / 2.0


def percentile(values: np.ndarray, q: float) -> np.float64:
    """``numpy.percentile(values, q)`` of a 1-D array, the same number (its default, linear
    method; nan when one is nan), without importing ``numpy.ma`` (see :func:`median`): a partition at the
    two ranks around q % of N − 1."""
    a = np.asarray(values, dtype=float)
    n = len(a)
    if a.ndim != 1 or n == 0 or not 0 <= q <= 100:
        return np.float64(np.percentile(a, q))
    rank = q / 100.0 * (n - 1)
    lo = int(np.floor(rank))
    hi = min(lo + 1, n - 1)
    part = np.partition(a, sorted({lo, hi, n - 1}))
    if np.isnan(part[-1]):
        return np.float64(np.nan)
    below, above, t = part[lo], part[hi], rank - lo
    if hi == lo:
        return np.float64(below)
    diff = above - below  # numpy's lerp: from the nearer end
    return np.float64(above - diff * (1.0 - t) if t >= 0.5 else below + diff * t)
