"""The general quadric of the paper's eq. (6), streamed over the samples in bounded memory.

A sample v = (x, y, z) gives the design row of eq. (14),
``d(v) = [x², y², z², xy, xz, yz, x, y, z, 1]``, and a quadric p* (10,) is the surface d(v)·p* = 0.
Samples are first centred and scaled (ERRATA item 4) so that the columns of D* are of similar size;
:func:`ellipsoid_from_quadric` undoes that transform.

The N×10 matrix D* is never built: :func:`stream_r` folds it chunk by chunk into the 10×10
triangular factor R of its QR decomposition (D* = QR, so D* and R have the same singular values and
right singular vectors), and :func:`stream_scatter` accumulates D*ᵀD*, the statistic the firmware
keeps. Both take O(N) time and memory independent of N beyond the input array.
"""

from dataclasses import dataclass

import numpy as np

from ironcal.errors import CalibrationError, InputError

#: Semi-axes more unequal than this are a cylinder, not a magnetometer's ellipsoid (real ones: < 3).
AXIS_RATIO_LIMIT = 1000.0
#: Spreads of the samples the fit can represent: A is in 1/units², which must stay a float64.
MIN_SCALE, MAX_SCALE = 1e-100, 1e100
#: Rows of D* formed at a time: 10 columns × 8 bytes × 8192 rows = 655 kB.
CHUNK_ROWS = 8192


@dataclass(frozen=True)
class Normalisation:
    """The affine map u = (v − centre) / scale applied before forming D* (ERRATA item 4).

    ``centre`` (3,) and ``scale`` are in the input units; u is dimensionless.
    """

    centre: np.ndarray
    scale: float

    @classmethod
    def of(cls, mag: np.ndarray, chunk: int = CHUNK_ROWS) -> "Normalisation":
        """Centre = mean of the samples, scale = RMS distance from it; ``mag`` is (N, 3)."""
        centre = mag.mean(axis=0)
        if not np.all(np.isfinite(centre)):
            raise InputError(
                "the magnetometer values are too large to compute with (beyond 1e300)",
                hint="check the recording's units and scale",
            )
        peak = max(float(np.abs(mag[i : i + chunk] - centre).max()) for i in range(0, len(mag), chunk))
        if not peak > 0:
            raise CalibrationError(
                "all samples are identical: the sensor did not move",
                hint="rotate the sensor through many orientations while recording",
            )
        if not MIN_SCALE < peak < MAX_SCALE:
            raise InputError(
                f"the magnetometer values span {peak:.3g} units, beyond what can be fitted "
                f"({MIN_SCALE:g} to {MAX_SCALE:g})",
                hint="check the recording's units and scale",
            )
        sq = sum(float(np.square((mag[i : i + chunk] - centre) / peak).sum()) for i in range(0, len(mag), chunk))
        return cls(centre, peak * float(np.sqrt(sq / len(mag))))


def design_rows(u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rows of D* (eq. 14) for samples u (n, 3): an (n, 10) array, written into ``out`` if given."""
    out = np.empty((len(u), 10)) if out is None else out
    x, y, z = u.T
    np.multiply(x, x, out=out[:, 0])
    np.multiply(y, y, out=out[:, 1])
    np.multiply(z, z, out=out[:, 2])
    np.multiply(x, y, out=out[:, 3])
    np.multiply(x, z, out=out[:, 4])
    np.multiply(y, z, out=out[:, 5])
    out[:, 6:9] = u
    out[:, 9] = 1.0
    return out


def stream_r(mag: np.ndarray, norm: Normalisation, chunk: int = CHUNK_ROWS) -> np.ndarray:
    """The 10×10 upper-triangular R of D* = QR, built chunk by chunk (R ← qr([R; D_chunk])).

    ``numpy.linalg.qr(mode="r")`` is LAPACK's ``dgeqrf`` through numpy (no scipy at start-up).
    """
    work = np.zeros((chunk + 10, 10))  # rows 0..9 hold the running R
    for i in range(0, len(mag), chunk):
        u = (mag[i : i + chunk] - norm.centre) / norm.scale
        design_rows(u, out=work[10 : 10 + len(u)])
        work[:10] = np.linalg.qr(work[: 10 + len(u)], mode="r")
    return work[:10].copy()


def stream_scatter(mag: np.ndarray, norm: Normalisation, chunk: int = CHUNK_ROWS) -> np.ndarray:
    """The 10×10 scatter matrix D*ᵀD* of the normalised samples, accumulated chunk by chunk."""
    s = np.zeros((10, 10))
    rows = np.empty((chunk, 10))
    for i in range(0, len(mag), chunk):
        u = (mag[i : i + chunk] - norm.centre) / norm.scale
        d = design_rows(u, out=rows[: len(u)])
        s += d.T @ d
    return s


@dataclass(frozen=True)
class Ellipsoid:
    """The surface (v − centre)ᵀ A (v − centre) = 1 (eq. 3 with k folded into A).

    ``centre`` (3,) in input units; ``shape`` A (3, 3) symmetric positive definite, in
    1/input-units². Its eigenvalues are 1/semi-axis².
    """

    centre: np.ndarray
    shape: np.ndarray

    @property
    def radii(self) -> np.ndarray:
        """Semi-axis lengths (3,), input units, smallest first."""
        return 1.0 / np.sqrt(np.linalg.eigvalsh(self.shape))[::-1]

    @property
    def mean_radius(self) -> float:
        """Radius of the sphere of equal volume, (a·b·c)^(1/3), input units."""
        return float(np.linalg.det(self.shape) ** (-1 / 6))


def ellipsoid_from_quadric(p: np.ndarray, norm: Normalisation) -> Ellipsoid:
    """Turn a quadric p* (10,) of normalised samples into an :class:`Ellipsoid` in input units.

    Follows eqs. (9) and (15) with ERRATA items 2 and 3: A from p1..p6, the sign of p* chosen so
    that A is positive definite, centre −½A⁻¹[p7 p8 p9], and A divided by k = cᵀAc − p10.
    Raises :class:`CalibrationError` when no sign makes the quadric a real ellipsoid.
    """
    p = np.asarray(p, dtype=float)
    a = np.array([[p[0], p[3] / 2, p[4] / 2], [p[3] / 2, p[1], p[5] / 2], [p[4] / 2, p[5] / 2, p[2]]])
    eig = np.linalg.eigvalsh(a)
    if eig[0] < 0 < eig[-1] or not np.any(eig):
        raise CalibrationError(
            f"the fitted surface is not an ellipsoid (eigenvalues of A have mixed signs: {_fmt(eig)})",
            hint="the samples do not cover enough orientations, or are dominated by disturbances; "
            "record again turning the sensor through all directions, away from magnets and steel",
        )
    if eig[-1] <= 0:
        p, a = -p, -a
    eig = np.linalg.eigvalsh(a)
    if eig[0] <= AXIS_RATIO_LIMIT**-2 * eig[-1]:
        raise CalibrationError(
            f"the fitted surface is degenerate: one axis is over {AXIS_RATIO_LIMIT:g} times longer than another "
            "(the samples lie on a cylinder or a plane)",
            hint="turn the sensor about more axes while recording",
        )
    centre_u = -0.5 * np.linalg.solve(a, p[6:9])
    k = float(centre_u @ a @ centre_u - p[9])
    if not k > 0:
        raise CalibrationError(
            f"the fitted quadric is an imaginary ellipsoid (k = {k:.3g} <= 0)",
            hint="the data are not an ellipsoid: check the sensor and the recording",
        )
    return Ellipsoid(centre=norm.centre + norm.scale * centre_u, shape=a / (k * norm.scale**2))


def _fmt(values) -> str:
    return ", ".join(f"{v:.3g}" for v in values)
