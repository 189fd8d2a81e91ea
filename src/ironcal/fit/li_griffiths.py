"""The ellipsoid-specific least-squares fit of Li & Griffiths (2004), which always returns an ellipsoid.

Q. Li and J. G. Griffiths, "Least squares ellipsoid specific fitting", Geometric Modeling and
Processing 2004. With the quadric ax² + by² + cz² + 2fyz + 2gxz + 2hxy + 2px + 2qy + 2rz + d = 0,
I = a + b + c and J = ab + bc + ca − f² − g² − h², the constraint kJ − I² = 1 with k = 4 admits only
ellipsoids (all those whose shortest semi-axis is at least half the longest, which covers any real
magnetometer). Minimising |D p|² under it is the generalised eigenproblem S p = λ C p; with
S = DᵀD split into the quadratic (6) and linear (4) blocks the solution is the eigenvector of
(S₁₁ − S₁₂ S₂₂⁻¹ S₂₁) v₁ = λ C₁ v₁ with λ > 0, and v₂ = −S₂₂⁻¹ S₂₁ v₁.

The design rows and the normalisation are those of :mod:`ironcal.fit.quadric`; samples may carry
weights (for example the density weights of :mod:`ironcal.fit.robust`).
"""

import numpy as np

from ironcal.errors import CalibrationError
from ironcal.fit.limits import MIN_SAMPLES
from ironcal.fit.quadric import CHUNK_ROWS, Ellipsoid, Normalisation, design_rows, ellipsoid_from_quadric

#: C₁ in the coefficient order of ``design_rows`` [x², y², z², xy, xz, yz]: pᵀC₁p = 4J − I²
#: (the xy, xz, yz coefficients are 2h, 2g, 2f).
CONSTRAINT = np.block(
    [[np.array([[-1.0, 1, 1], [1, -1, 1], [1, 1, -1]]), np.zeros((3, 3))], [np.zeros((3, 3)), -np.eye(3)]]
)
#: C₁⁻¹, exact in binary (the 3×3 block is (J − I)/2 with J all ones): S v = λ C₁ v is the ordinary
#: eigenproblem C₁⁻¹ S v = λ v, solved by numpy's LAPACK (``dgeev``) without importing scipy.
CONSTRAINT_INV = np.block(
    [[np.array([[0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]]), np.zeros((3, 3))], [np.zeros((3, 3)), -np.eye(3)]]
)


def weighted_scatter(
    mag: np.ndarray, norm: Normalisation, weights: np.ndarray | None = None, chunk: int = CHUNK_ROWS
) -> np.ndarray:
    """Σᵢ wᵢ dᵢ dᵢᵀ (10, 10) over the design rows of the normalised samples, chunk by chunk."""
    s = np.zeros((10, 10))
    rows = np.empty((chunk, 10))
    for i in range(0, len(mag), chunk):
        d = design_rows((mag[i : i + chunk] - norm.centre) / norm.scale, out=rows[: len(mag[i : i + chunk])])
        s += (d.T * weights[i : i + chunk]) @ d if weights is not None else d.T @ d
    return s


def fit_li_griffiths(mag: np.ndarray, weights: np.ndarray | None = None) -> Ellipsoid:
    """Fit an ellipsoid to samples ``mag`` (N, 3), any units, optional weights (N,); returns it in those units.

    Raises :class:`CalibrationError` when the samples cannot define one (too few, or lying on a
    curve or plane so that the reduced problem is singular).
    """
    mag = np.asarray(mag, dtype=float)
    if len(mag) < MIN_SAMPLES:
        raise CalibrationError(
            f"{len(mag)} samples are too few: the fit needs at least {MIN_SAMPLES}",
            hint="record more samples while turning the sensor through all directions",
        )
    norm = Normalisation.of(mag)
    s = weighted_scatter(mag, norm, None if weights is None else np.asarray(weights, dtype=float))
    s11, s12, s22 = s[:6, :6], s[:6, 6:], s[6:, 6:]
    if np.linalg.cond(s22) > 1e12:
        raise CalibrationError(
            "the samples do not span three dimensions", hint="turn the sensor about more than one axis while recording"
        )
    t = -np.linalg.solve(s22, s12.T)
    reduced = s11 + s12 @ t
    vals, vecs = np.linalg.eig(CONSTRAINT_INV @ reduced)
    vecs = np.real(vecs)
    feasible = np.einsum("ij,ik,kj->j", vecs, CONSTRAINT, vecs)
    ok = np.isfinite(np.real(vals)) & (feasible > 1e-12 * np.abs(vecs).max() ** 2)
    if not np.any(ok):
        raise CalibrationError(
            "no ellipsoid fits these samples",
            hint="the samples do not surround a centre: turn the sensor through all directions",
        )
    j = np.flatnonzero(ok)[np.argmin(np.abs(np.real(vals[ok])))]
    v1 = vecs[:, j] / np.sqrt(feasible[j])
    return ellipsoid_from_quadric(np.concatenate([v1, t @ v1]), norm)
