"""Robust statistics for the fits: a data-driven scale, M-estimator weights, outlier flags, density weights.

Residuals ``r`` are divided by a scale σ estimated from the data (the normalised median absolute
deviation, consistent with the standard deviation for Gaussian noise), and ``z = r / σ`` sets the
weight of each sample in iteratively reweighted least squares:

``huber``   ρ(z) = z²/2 for |z| ≤ k, k|z| − k²/2 beyond; weight min(1, k/|z|), k = 1.345 (95 % efficient)
``cauchy``  ρ(z) = (c²/2) log(1 + (z/c)²); weight 1 / (1 + (z/c)²), c = 2.385 (95 % efficient)
``linear``  ρ(z) = z²/2, weight 1 (plain least squares)
"""

import numpy as np

from ironcal.coverage import sphere_cells
from ironcal.fit.choices import LOSSES
from ironcal.vectors import median

HUBER_K = 1.345
CAUCHY_C = 2.385
#: 1 / Φ⁻¹(3/4): makes the median absolute deviation a consistent estimate of a Gaussian σ.
MAD_TO_SIGMA = 1.482602218505602
#: |z| beyond which a sample is a gross error, flagged and left out. Real recordings have tails far
#: heavier than Gaussian (Magneto's sample file: 2.7 % beyond 4.5 σ, 34 samples beyond 10 σ) that
#: are still field, not faults; spikes from a motor or a magnet are tens of σ.
OUTLIER_Z = 15.0
#: A direction cell holding more than this many times the median count is over-sampled.
OVERSAMPLED_FACTOR = 3.0


def mad_scale(r: np.ndarray) -> float:
    """Robust σ of residuals ``r`` (any shape, any units; same units out): 1.4826 · median |r − median r|."""
    r = np.asarray(r, dtype=float).ravel()
    return float(MAD_TO_SIGMA * median(np.abs(r - median(r))))


def loss_rho(z: np.ndarray, loss: str) -> np.ndarray:
    """ρ(z) of the named loss for normalised residuals ``z`` (dimensionless)."""
    a = np.abs(z)
    if loss == "huber":
        return np.where(a <= HUBER_K, 0.5 * a**2, HUBER_K * a - 0.5 * HUBER_K**2)
    if loss == "cauchy":
        return 0.5 * CAUCHY_C**2 * np.log1p((a / CAUCHY_C) ** 2)
    if loss == "linear":
        return 0.5 * a**2
    raise ValueError(f"loss must be one of {LOSSES}, not {loss!r}")


def loss_weights(z: np.ndarray, loss: str) -> np.ndarray:
    """IRLS weights ψ(z)/z (dimensionless, in [0, 1]) of the named loss."""
    a = np.abs(z)
    if loss == "huber":
        return np.minimum(1.0, HUBER_K / np.maximum(a, 1e-300))
    if loss == "cauchy":
        return 1.0 / (1.0 + (a / CAUCHY_C) ** 2)
    if loss == "linear":
        return np.ones_like(a)
    raise ValueError(f"loss must be one of {LOSSES}, not {loss!r}")


def density_weights(directions: np.ndarray, n_cells: int | None = None) -> np.ndarray:
    """Weights (N,) that undo over-sampling of some orientations; mean 1.

    ``directions`` (N, 3) non-zero vectors (the calibrated field in sensor axes). Each sample falls
    in one of ``n_cells`` equal-area cells (:mod:`ironcal.coverage`; default N/20, between 20 and
    600); a cell holding more than 3× the median count of occupied cells has its samples weighted
    down to that level, so that a long still period or a pose held for minutes counts as one
    ordinary pose. Uniformly sampled data keep weight 1.
    """
    d = np.asarray(directions, dtype=float)
    cells = sphere_cells(n_cells or int(np.clip(len(d) // 20, 20, 600)))
    index = cells.index(d)
    counts = np.bincount(index, minlength=cells.n_cells)
    cap = OVERSAMPLED_FACTOR * median(counts[counts > 0])
    w = np.minimum(1.0, cap / counts[index])
    return w / w.mean()
