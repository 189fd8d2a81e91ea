"""Which directions a recording covers: equal-area cells on the unit sphere, and where to turn next.

The sphere is cut into ``n_bands`` zones of latitude, each split into equal sectors of longitude; the
zone boundaries are placed so that every cell has exactly the same area (a zone's area on the unit sphere
is 2 pi times its height in z, Archimedes). Directions are unit vectors (N, 3) in any frame; the cells are
fixed in that frame (z is the polar axis, longitude is measured from +x towards +y).

Pure functions of arrays: no I/O.
"""

from dataclasses import dataclass

import numpy as np

from ironcal.vectors import row_norms


@dataclass(frozen=True, eq=False)
class SphereCells:
    """An equal-area partition: ``z_edges`` (B+1,) from -1 to 1 and ``sectors`` (B,) cells per zone."""

    z_edges: np.ndarray
    sectors: np.ndarray

    @property
    def n_cells(self) -> int:
        return int(self.sectors.sum())

    @property
    def first(self) -> np.ndarray:
        """Index of the first cell of each zone (B,)."""
        return np.concatenate([[0], np.cumsum(self.sectors)[:-1]])

    def index(self, directions: np.ndarray) -> np.ndarray:
        """Cell index (N,) of each direction (N, 3); the vectors need not be unit length but must be non-zero."""
        d = np.asarray(directions, dtype=float)
        norm = row_norms(d)
        z = np.clip(d[:, 2] / norm, -1.0, 1.0)
        # the zone: how many edges are at or below z, less one (numpy.searchsorted's side="right", without its
        # binary search per sample); a NaN sorts above every edge
        count: np.ndarray = np.zeros(len(z), dtype=np.int8 if len(self.z_edges) < 127 else np.intp)
        for edge in self.z_edges:
            np.add(count, z >= edge, out=count)
        count[np.isnan(z)] = len(self.z_edges)
        zone = np.clip(count - 1, 0, len(self.sectors) - 1)
        lon = np.arctan2(d[:, 1], d[:, 0])
        np.add(lon, 2 * np.pi, out=lon, where=lon < 0)  # numpy.mod(lon, 2π) for lon in [−π, π]
        sectors = self.sectors[zone]
        sector = np.minimum((lon / (2 * np.pi) * sectors).astype(int), sectors - 1)
        return self.first[zone] + sector

    def centres(self) -> np.ndarray:
        """Unit vector (n_cells, 3) at the middle of each cell (mid-z of its zone, mid-longitude)."""
        zone = np.repeat(np.arange(len(self.sectors)), self.sectors)
        sector = np.arange(self.n_cells) - self.first[zone]
        z = 0.5 * (self.z_edges[zone] + self.z_edges[zone + 1])
        lon = (sector + 0.5) / self.sectors[zone] * 2 * np.pi
        r = np.sqrt(1 - z * z)
        return np.column_stack([r * np.cos(lon), r * np.sin(lon), z])


def sphere_cells(n_cells: int = 100, n_bands: int = 10) -> SphereCells:
    """Equal-area cells, about ``n_cells`` of them in ``n_bands`` zones of roughly equal latitude height."""
    if n_bands < 2 or n_cells < n_bands:
        raise ValueError(f"need n_bands >= 2 and n_cells >= n_bands, not {n_cells}, {n_bands}")
    lat_edges = np.linspace(-np.pi / 2, np.pi / 2, n_bands + 1)
    area_fraction = np.diff(np.sin(lat_edges)) / 2
    sectors = np.maximum(1, np.rint(area_fraction * n_cells)).astype(int)
    z_edges = np.concatenate([[-1.0], -1.0 + 2.0 * np.cumsum(sectors) / sectors.sum()])
    z_edges[-1] = 1.0
    return SphereCells(z_edges=z_edges, sectors=sectors)


@dataclass(frozen=True, eq=False)
class Coverage:
    """``fraction`` of cells holding at least ``min_count`` directions; ``counts`` (n_cells,) per cell;
    ``empty`` (k,) indices of the cells still below ``min_count``; ``empty_centres`` (k, 3) unit vectors."""

    fraction: float
    counts: np.ndarray
    empty: np.ndarray
    empty_centres: np.ndarray
    cells: SphereCells


def coverage(directions: np.ndarray, cells: SphereCells | None = None, min_count: int = 1) -> Coverage:
    """Coverage of the sphere by ``directions`` (N, 3), non-zero vectors (normalised here)."""
    cells = cells or sphere_cells()
    d = np.asarray(directions, dtype=float).reshape(-1, 3)
    counts = np.bincount(cells.index(d), minlength=cells.n_cells) if len(d) else np.zeros(cells.n_cells, int)
    empty = np.flatnonzero(counts < min_count)
    return Coverage(
        fraction=1.0 - len(empty) / cells.n_cells,
        counts=counts,
        empty=empty,
        empty_centres=cells.centres()[empty],
        cells=cells,
    )


def calibration_coverage(calibrated: np.ndarray, used: np.ndarray | None = None) -> Coverage:
    """The coverage of a calibration's recording: the calibrated field directions (N, 3, the
    calibration's output axes) of the samples its fit used (mask ``used``), over :func:`sphere_cells`.

    The one coverage figure of ironcal: ``fit`` checks it and ``report`` draws it."""
    calibrated = np.asarray(calibrated, dtype=float)
    used = None if used is None else np.asarray(used, dtype=bool)
    return coverage(calibrated if used is None or used.all() else calibrated[used])


@dataclass(frozen=True)
class TurnHint:
    """Turn the sensor by ``angle_deg`` about ``axis`` (3,) unit vector in the sensor frame (right-hand rule)
    so that the field, now along ``current``, points into the nearest empty cell, centred at ``target``."""

    axis: np.ndarray
    angle_deg: float
    target: np.ndarray
    current: np.ndarray

    def describe(self) -> str:
        """A short instruction naming the sensor axis closest to the rotation axis."""
        k = int(np.argmax(np.abs(self.axis)))
        sign = "+" if self.axis[k] > 0 else "-"
        return f"turn about {sign}{'xyz'[k]} by about {self.angle_deg:.0f} deg"


def turn_hint(current: np.ndarray, empty_centres: np.ndarray) -> TurnHint | None:
    """Where to turn next: the rotation taking the field direction ``current`` (3,) (sensor frame) to the
    nearest empty cell. The field is fixed in the world, so the sensor turns the opposite way to the
    field seen in its frame: about ``target x current``. None when nothing is empty."""
    if len(empty_centres) == 0:
        return None
    d = np.asarray(current, dtype=float)
    d = d / np.linalg.norm(d)
    target = empty_centres[int(np.argmax(empty_centres @ d))]
    axis = np.cross(target, d)
    s = np.linalg.norm(axis)
    angle = np.degrees(np.arctan2(s, float(target @ d)))
    if s < 1e-9:  # target straight ahead or straight behind: any perpendicular axis will do
        axis = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
        s = np.linalg.norm(axis)
    return TurnHint(axis=axis / s, angle_deg=float(angle), target=target, current=d)
