"""MotionCal's four quality figures, from their definitions in MotionCal's ``quality.c`` and ``magcal.c``.

MotionCal (Paul Stoffregen, github.com/PaulStoffregen/MotionCal) shows four numbers under its sphere and
enables "Send Cal" when all four are below its thresholds (``gui.cpp``: gaps < 15, variance < 4.5,
wobble < 4, fit error < 5, each in percent). Each is computed here from the calibrated samples
``w`` (N, 3) and the radius ``B`` they should have:

* **gaps**: the sphere is cut into MotionCal's 100 regions of equal area (a cap of 1 region above
  latitude 78.52°, 15 regions down to 42.84°, 34 regions down to the equator, the same mirrored to the
  south; longitude sectors of equal width, counted from -x). Each region holding no sample adds 1, one
  sample 0.2, two samples 0.01; 100 regions make the sum a percentage.
* **variance**: the standard deviation of |w| over its mean, in percent (population standard deviation).
* **wobble**: for each region holding samples, the mean of its samples minus the region's ideal point on
  the sphere of radius mean |w| (mid-latitude and mid-longitude of the region; the pole for the caps); the
  length of the average of these offsets over the occupied regions, over mean |w|, in percent: how far
  the cloud's centre sits from the origin, judged region by region so that dense regions do not dominate.
* **fit error**: Freescale's figure of the fit MotionCal keeps, 100 · RMS(r) / (2 B²) with the algebraic
  residual r = |w|² − B² of each sample: about the RMS relative error of |w|, in percent.

Differences from MotionCal, all deliberate: the figures use every sample given (``ironcal live`` gives
up to 10 000, evenly spaced over the session; MotionCal uses its buffer of at most 650 points, so its
gaps figure is larger for the same motion); float64 instead of float32; and the ideal points of the southern temperate zone are those of its own regions (MotionCal's table indexes
them from region 1 instead of 84, which turns them by 8 sectors; with the zone fully covered the two
agree, since the average over a full ring does not depend on its phase). MotionCal's hysteresis (Send Cal
disabled again only when all four exceed 20, 5, 5 and 6) is not reproduced: each figure is shown with its
threshold. Pure functions of arrays: no I/O.
"""

from dataclasses import asdict, dataclass

import numpy as np

#: MotionCal's thresholds (percent): it enables "Send Cal" when every figure is below its threshold.
THRESHOLDS = {"gaps": 15.0, "variance": 4.5, "wobble": 4.0, "fit_error": 5.0}

#: Region latitudes (radians): the polar caps start at asin(0.98) = 78.52°, the temperate zones at
#: asin(0.68) = 42.84°; caps of area 0.02 · 4π, temperate zones 0.30 · 4π (15 regions), tropics 0.68 · 4π (34).
CAP_LAT = float(np.arcsin(0.98))
TEMPERATE_LAT = float(np.arcsin(0.68))
#: Regions per band, from north to south, and the latitude of each band's ideal points (radians).
BAND_REGIONS = (1, 15, 34, 34, 15, 1)
BAND_LAT: tuple[float, ...] = (np.pi / 2, (CAP_LAT + TEMPERATE_LAT) / 2, TEMPERATE_LAT / 2)
BAND_LAT = (*BAND_LAT, -BAND_LAT[2], -BAND_LAT[1], -BAND_LAT[0])
N_REGIONS = sum(BAND_REGIONS)  # 100
#: Penalty of a region holding 0, 1 or 2 samples in the gaps figure.
GAP_PENALTY = (1.0, 0.2, 0.01)


@dataclass(frozen=True)
class MotionCalFigures:
    """The four figures (percent) and whether each is below :data:`THRESHOLDS`."""

    gaps: float
    variance: float
    wobble: float
    fit_error: float

    def passed(self) -> dict[str, bool]:
        return {name: bool(getattr(self, name) < limit) for name, limit in THRESHOLDS.items()}

    def to_dict(self) -> dict:
        """The figures, MotionCal's thresholds, the checks and whether MotionCal would enable Send Cal."""
        passed = self.passed()
        return {**asdict(self), "thresholds": dict(THRESHOLDS), "passed": passed, "all_passed": all(passed.values())}


def region_index(w: np.ndarray) -> np.ndarray:
    """MotionCal's region (N,) of each non-zero vector (N, 3): 0 the north cap, 1-15, 16-49, 50-83, 84-98, 99."""
    w = np.asarray(w, dtype=float)
    lat = np.arctan2(w[:, 2], np.hypot(w[:, 0], w[:, 1]))
    lon = np.arctan2(w[:, 1], w[:, 0]) + np.pi  # 0..2π, from -x
    band = np.select(
        [lat > CAP_LAT, lat > TEMPERATE_LAT, lat >= 0, lat >= -TEMPERATE_LAT, lat >= -CAP_LAT], [0, 1, 2, 3, 4], 5
    )
    counts = np.asarray(BAND_REGIONS)[band]
    first = np.concatenate([[0], np.cumsum(BAND_REGIONS)[:-1]])[band]
    sector = np.clip(np.floor(lon * counts / (2 * np.pi)).astype(int), 0, counts - 1)
    return first + sector


def ideal_points() -> np.ndarray:
    """The unit vector (100, 3) at the middle of each region: mid-latitude, mid-longitude; the caps' poles."""
    points = []
    for n, lat in zip(BAND_REGIONS, BAND_LAT):
        lon = (np.arange(n) + 0.5) * 2 * np.pi / n - np.pi  # back from "from -x" to atan2's angle
        points.append(np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.full(n, np.sin(lat))]))
    return np.vstack(points)


_IDEAL = ideal_points()


def gaps(regions: np.ndarray) -> float:
    """The gaps figure (percent) of the regions (N,) of the samples."""
    counts = np.bincount(regions, minlength=N_REGIONS)
    return float(sum(p * np.count_nonzero(counts == k) for k, p in enumerate(GAP_PENALTY)))


def variance(norms: np.ndarray) -> float:
    """Standard deviation of |w| (N,) over its mean, percent."""
    return float(100.0 * norms.std() / norms.mean())


def wobble(w: np.ndarray, regions: np.ndarray, radius: float) -> float:
    """The average offset of the occupied regions' mean points from their ideal points, over ``radius``, percent."""
    counts = np.bincount(regions, minlength=N_REGIONS)
    sums = np.column_stack([np.bincount(regions, weights=w[:, k], minlength=N_REGIONS) for k in range(3)])
    occupied = counts > 0
    if not occupied.any():
        return 100.0
    offsets = sums[occupied] / counts[occupied, None] - radius * _IDEAL[occupied]
    return float(100.0 * np.linalg.norm(offsets.mean(axis=0)) / radius)


def fit_error(norms: np.ndarray, radius: float) -> float:
    """Freescale's fit error, percent: 100 RMS(|w|² − B²) / (2 B²) for |w| (N,) and B = ``radius``."""
    residual = norms**2 - radius**2
    return float(100.0 * np.sqrt(np.mean(residual**2)) / (2.0 * radius**2))


def figures(w: np.ndarray, radius: float) -> MotionCalFigures | None:
    """MotionCal's four figures of calibrated samples ``w`` (N, 3) that should have length ``radius`` (same
    units); None when there is no non-zero sample."""
    w = np.asarray(w, dtype=float).reshape(-1, 3)
    norms = np.linalg.norm(w, axis=1)
    keep = norms > 0
    if not keep.any() or not radius > 0:
        return None
    w, norms = w[keep], norms[keep]
    regions = region_index(w)
    return MotionCalFigures(
        gaps=gaps(regions),
        variance=variance(norms),
        wobble=wobble(w, regions, float(norms.mean())),
        fit_error=fit_error(norms, radius),
    )
