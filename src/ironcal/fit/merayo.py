"""The paper's fit: Merayo's algebraic ellipsoid, eqs. (8)–(16) with the corrections of ERRATA.md.

Two solvers of the same least-squares problem, both streamed in O(N) time and bounded memory:

``svd``    eq. (13): the right singular vector of D* for its smallest singular value, taken from
           the 10×10 factor R of a chunked QR of D* (R has D*'s singular vectors).
``normal`` eq. (12), corrected (ERRATA item 1): p = (DᵀD)⁻¹ Dᵀ𝟙 for D p = 1, the constant term
           fixed at −1, from the accumulated scatter matrix. It needs the origin of the normalised
           samples (their mean) off the surface, which holds for any sensible recording.

Either way the quadric becomes an ellipsoid (v − c)ᵀA(v − c) = 1 and eq. (9)'s Cholesky
factor gives the paper's U (A = UᵀU, U upper triangular), so that w = U (v − c) (eq. 16) lies on
the unit sphere.
"""

import numpy as np

from ironcal.errors import CalibrationError
from ironcal.fit.choices import SOLVERS
from ironcal.fit.failures import numerical_failures
from ironcal.fit.limits import MAX_SCATTER, MIN_SAMPLES
from ironcal.fit.quadric import Ellipsoid, Normalisation, ellipsoid_from_quadric, stream_r, stream_scatter

#: Below this ratio of the smallest to the largest principal variance the samples lie too near one
#: plane (a slab thinner than 14 % of its width, i.e. tilts under about 10 degrees): the axis across it
#: is not determined, and the algebraic fit's centre is off by tens of uT on a simulated AK8963.
NEAR_PLANAR_RATIO = 0.02
#: Second-smallest singular value of D* relative to the largest below which p* is not unique.
RANK_TOLERANCE = 1e-10


@numerical_failures
def fit_paper(mag: np.ndarray, solver: str = "svd") -> Ellipsoid:
    """Fit the paper's ellipsoid to samples ``mag`` (N, 3), any units; returns it in those units.

    Raises :class:`CalibrationError` when the samples cannot define an ellipsoid (too few, all in
    one plane, rank deficient, or the fit is not an ellipsoid).
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}")
    mag = np.asarray(mag, dtype=float)
    if len(mag) < MIN_SAMPLES:
        raise CalibrationError(
            f"{len(mag)} samples are too few: the fit needs at least {MIN_SAMPLES}",
            hint="record more samples while turning the sensor through all directions",
        )
    norm = Normalisation.of(mag)
    if solver == "svd":
        r = stream_r(mag, norm)
        _check_not_planar(r.T @ r)
        _, sigma, vt = np.linalg.svd(r)
        if sigma[-2] <= RANK_TOLERANCE * sigma[0]:
            raise CalibrationError(
                "the samples do not determine a unique ellipsoid (D* has more than one null direction)",
                hint="the samples lie on a simpler curve (a circle or a line): turn the sensor about more axes",
            )
        p = vt[-1]
    else:
        s = stream_scatter(mag, norm)
        _check_not_planar(s)
        dtd, dt1 = s[:9, :9], s[:9, 9]
        if np.linalg.cond(dtd) > 1 / RANK_TOLERANCE:
            raise CalibrationError(
                "the normal equations of eq. (12) are singular for these samples",
                hint="the samples lie on a simpler curve: turn the sensor about more axes",
            )
        p = np.append(np.linalg.solve(dtd, dt1), -1.0)
    ellipsoid = ellipsoid_from_quadric(p, norm)
    _check_on_ellipsoid(mag, ellipsoid)
    return ellipsoid


def _check_not_planar(scatter: np.ndarray) -> None:
    """Refuse samples near one plane; ``scatter`` is D*ᵀD*, whose block [6:9, 6:9] is Σ u uᵀ."""
    spread = np.maximum(np.linalg.eigvalsh(scatter[6:9, 6:9]), 0.0)  # rounding can make the smallest < 0
    if not spread[0] >= NEAR_PLANAR_RATIO * spread[-1]:
        kind = "lie in one plane" if not spread[0] >= 1e-12 * spread[-1] else "lie close to one plane"
        thickness = np.sqrt(spread[0] / spread[-1]) if spread[-1] > 0 else 0.0
        raise CalibrationError(
            f"all samples {kind} (thickness {thickness:.1%} of their width), which cannot define an ellipsoid",
            hint="a level turn calibrates only the horizontal axes; tilt the sensor nose-up, nose-down "
            "and on its sides while recording",
        )


def _check_on_ellipsoid(mag: np.ndarray, ellipsoid: Ellipsoid, chunk: int = 65536) -> None:
    """Refuse a fit whose samples scatter far off its surface (|U (v - c)| is 1 on it)."""
    u = paper_u(ellipsoid)
    total, total_sq = 0.0, 0.0
    for i in range(0, len(mag), chunk):
        r = np.linalg.norm((mag[i : i + chunk] - ellipsoid.centre) @ u.T, axis=1)
        total, total_sq = total + r.sum(), total_sq + np.square(r).sum()
    mean = total / len(mag)
    scatter = np.sqrt(max(total_sq / len(mag) - mean**2, 0.0)) / mean
    if scatter > MAX_SCATTER:
        raise CalibrationError(
            f"the samples are not on an ellipsoid: |B| after calibration scatters by {scatter:.0%} "
            f"(more than {MAX_SCATTER:.0%})",
            hint="the sensor was at rest, or a disturbance dominates: record while turning it through all "
            "directions, away from magnets, motors and steel",
        )


def paper_u(ellipsoid: Ellipsoid) -> np.ndarray:
    """The paper's U (3, 3), upper triangular with A = UᵀU (eq. 9), in 1/input-units."""
    return np.linalg.cholesky(ellipsoid.shape).T
