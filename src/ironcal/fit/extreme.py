"""Samples no magnetometer gives, left out before any fit: beyond a sensor's range, or far beyond the rest.

A reading of 1e308, or 1e50, among samples of tens of µT is a corrupted line or a logger's placeholder,
not the field: kept, it makes every fit fail (a singular system, "all samples lie in one plane") or,
worse, succeed wrongly. :func:`extreme_samples` finds them with a robust rule, independent of where the
hard iron puts the ellipsoid:

- the centre m is the median of each axis (of at most :data:`MEDIAN_SAMPLES` evenly spaced samples);
- the spread s is the :data:`SPREAD_PERCENTILE` th percentile of the distances |v − m|, at least
  :data:`MIN_SPREAD_FRACTION` of the median |v| (a still sensor whose samples are all one value). Not their
  median: a recording that dwells still for more than half its samples (a level turn that starts and ends
  at rest, real bugplus data) has a median distance of a few counts, and its turn would read as extreme;
  the 90th percentile stays on the turn while up to a tenth of the samples are corrupted;
- a sample further than :data:`FAR_FACTOR` · s from m is left out, and so is one with a component beyond
  :data:`SENSOR_REACH_UT` when the units are physical.

Samples whose spread s is beyond what a fit can compute with (:data:`SPREAD_RANGE`) are refused as a whole.

On a sphere of radius R the samples lie within 2R of m however the sensor was turned (a full sphere: about
R; a cap or an arc: less), and the 90th percentile of their distances is a good part of R, so the rule leaves out only what
lies an order of magnitude beyond: spikes of a few R (a magnet passing by) are the robust fit's to judge.
"""

import math
from dataclasses import dataclass

import numpy as np

from ironcal import vectors
from ironcal.errors import InputError, mention

#: The widest magnetometer ironcal knows: the AK8963's full scale (4912 µT) at its largest sensitivity
#: adjustment (ASA 255: ×1.5). A component beyond it is no reading of a supported sensor.
SENSOR_REACH_UT = 4912.0 * 1.5
#: Distances from the median beyond this many times the spread are not readings of the field.
FAR_FACTOR = 10.0
#: The spread is this percentile of the distances from the median (see the module).
SPREAD_PERCENTILE = 90.0
#: The spread is taken as at least this fraction of the median |v|.
MIN_SPREAD_FRACTION = 0.01
#: The medians are taken over at most this many evenly spaced samples (O(N) for the distances only).
MEDIAN_SAMPLES = 20_000
#: Rows named in the warning at most.
LISTED = 5
#: The spread of the samples about their median must lie within these (any units): a fit's numbers
#: go as its powers (the ellipsoid's matrix as 1/spread², its determinant as 1/spread⁶), which a float64
#: holds only in this range. Real recordings: 10 to 10⁵ (µT, nT, counts).
SPREAD_RANGE = (1e-30, 1e30)


@dataclass(frozen=True)
class Extreme:
    """The samples left out: ``mask`` (N,) True for each; ``limit`` the distance from the median ``centre``
    (3,) beyond which a sample is left out, and ``reach`` the largest component accepted (None: no physical
    range, the units are counts), all in the samples' ``units``."""

    mask: np.ndarray
    centre: np.ndarray
    limit: float
    reach: float | None
    units: str

    @property
    def count(self) -> int:
        return int(self.mask.sum())

    def warning(self, line_numbers: np.ndarray | None = None, left_out_of: str = "the fit") -> str:
        """The sentence for the warnings: how many, which, why, what to do (``left_out_of`` what)."""
        rows = np.flatnonzero(self.mask)[:LISTED]
        many = self.count != 1
        where = (
            f"line{'s' if many else ''} {', '.join(str(int(line_numbers[r])) for r in rows)}"
            if line_numbers is not None
            else f"row{'s' if many else ''} {', '.join(str(int(r)) for r in rows)} (0-based)"
        )
        beyond = f", or beyond a magnetometer's range of ±{self.reach:g} {self.units}" if self.reach is not None else ""
        return (
            f"{self.count} sample{'s' if many else ''} {'lie' if many else 'lies'} far outside the others (more "
            f"than {self.limit:.4g} {self.units} from their median, {FAR_FACTOR:g} times their spread"
            f"{beyond}) and {'were' if many else 'was'} left out of {left_out_of} ({where}"
            f"{', ...' if self.count > LISTED else ''}): corrupted lines or a logger's placeholders; check the "
            f"recording and its units ({mention('mag_units')})"
        )


def extreme_samples(
    mag: np.ndarray, units: str, exclude: np.ndarray | None = None, where: str | None = None
) -> Extreme:
    """The samples of ``mag`` (N, 3, in ``units``) that no magnetometer reading can be (see the module),
    among those not in ``exclude`` (N,) (samples left out already, flagged as overflowed). Raises
    :class:`InputError` (at ``where``) for samples spread beyond :data:`SPREAD_RANGE`."""
    from ironcal.units import MAG_UNITS_UT

    mag = np.asarray(mag, dtype=float)
    n = len(mag)
    excluded = None if exclude is None else np.asarray(exclude, dtype=bool)
    kept = mag if excluded is None or not excluded.any() else mag[~excluded]  # no copy when nothing is left out
    if len(kept) == 0:
        return Extreme(np.zeros(n, dtype=bool), np.zeros(3), np.inf, None, units)
    sub = kept[:: max(1, len(kept) // MEDIAN_SAMPLES)]
    with np.errstate(over="ignore", invalid="ignore"):
        centre = np.array([vectors.median(sub[:, i]) for i in range(sub.shape[1])])  # numpy.median's numbers
        spread = float(vectors.percentile(np.linalg.norm(sub - centre, axis=1), SPREAD_PERCENTILE))
        size = float(vectors.median(np.linalg.norm(sub, axis=1)))
        spread = max(spread, MIN_SPREAD_FRACTION * size)
        limit = FAR_FACTOR * spread
    per_ut = MAG_UNITS_UT.get(units)
    reach = SENSOR_REACH_UT / per_ut if per_ut else None
    far = _far(mag, centre, limit if spread > 0 and np.isfinite(limit) else None, reach)
    if excluded is not None:
        far &= ~excluded
    low, high = SPREAD_RANGE
    if spread != 0 and not low <= spread <= high:  # nan too: distances that overflowed
        spread_text = f"over {spread:.3g} {units}" if math.isfinite(spread) else "so far that their distances overflow"
        raise InputError(
            f"the magnetometer values spread {spread_text} (the {SPREAD_PERCENTILE:g}th percentile of their "
            f"distances from their median), beyond what a fit can compute with ({low:g} to {high:g} {units})",
            where=where,
            hint="check the recording's units and scale ({param:mag_units})",
        )
    return Extreme(far, centre, limit, reach, units)


def _far(mag: np.ndarray, centre: np.ndarray, limit: float | None, reach: float | None) -> np.ndarray:
    """(N,) the samples further than ``limit`` from ``centre`` or with a component beyond ``reach`` (either
    None: not checked), in blocks of :data:`ironcal.vectors.BLOCK` rows (no N×3 temporaries)."""
    far = np.zeros(len(mag), dtype=bool)
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(0, len(mag), vectors.BLOCK):
            block = mag[i : i + vectors.BLOCK]
            if limit is not None:
                d = block - centre
                far[i : i + len(block)] = np.einsum("ij,ij->i", d, d) > limit * limit
            if reach is not None:
                far[i : i + len(block)] |= np.abs(block).max(axis=1) > reach
    return far


def usable_samples(
    mag: np.ndarray, units: str, overflow: np.ndarray | None, where: str | None = None
) -> tuple[np.ndarray, Extreme]:
    """The samples a fit may use (N,) (not flagged as overflowed, not extreme) and the extreme ones (of those
    not flagged)."""
    extreme = extreme_samples(mag, units, overflow, where)
    usable = ~extreme.mask if overflow is None else ~extreme.mask & ~np.asarray(overflow, dtype=bool)
    return usable, extreme


def refuse_extreme(
    mag: np.ndarray, units: str, needs: str, where: str | None = None, line_numbers: np.ndarray | None = None
) -> None:
    """Raise :class:`InputError` (at ``where``) when ``mag`` (N, 3, in ``units``) holds extreme samples, for the
    analyses that cannot leave a sample out (``needs`` says why: a filter runs over every sample in turn)."""
    extreme = extreme_samples(mag, units, where=where)
    if not extreme.count:
        return
    rows = np.flatnonzero(extreme.mask)[:LISTED]
    named = (
        f"line{'s' if extreme.count > 1 else ''} {', '.join(str(int(line_numbers[i])) for i in rows)}"
        if line_numbers is not None
        else f"sample{'s' if extreme.count > 1 else ''} {', '.join(str(int(i) + 1) for i in rows)}"
    )
    raise InputError(
        f"{extreme.count} magnetometer sample{'s lie' if extreme.count > 1 else ' lies'} far outside the others "
        f"({named}{', ...' if extreme.count > LISTED else ''}), and {needs}",
        where=where,
        hint="remove those lines (corrupted lines or a logger's placeholders), or check the units ({param:mag_units})",
    )
