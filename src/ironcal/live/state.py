"""What the page shows, computed from the session: coverage, MotionCal's figures, the fit, the heading, the cloud.

Everything here is bounded whatever the session's length: the figures use at most
:data:`FIGURE_SAMPLES` samples evenly spaced over the session, the cloud at most :data:`CLOUD_POINTS`
points plus the :data:`TRAIL_POINTS` newest. Before a fit exists the samples are judged about the
least-squares sphere through them (centre and radius: MotionCal's own first, hard-iron-only model);
once a fit exists, through the fit's calibration. The JSON shapes are the stable API of ``docs/live.md``.
"""

from dataclasses import dataclass

import numpy as np

from ironcal.coverage import coverage, sphere_cells, turn_hint
from ironcal.frames import parse_axis_map
from ironcal.heading import tilt_compensated
from ironcal.live import motioncal
from ironcal.live.fitter import FitResult
from ironcal.live.samples import Rows
from ironcal.serial import sensors
from ironcal.serial.acquire import hint_text

#: Samples the coverage and MotionCal's figures use at most (evenly spaced over the session).
FIGURE_SAMPLES = 10_000
#: Points of the cloud sent to the page at most (every 2^k-th sample, so that points stay put), plus the
#: newest ones (the trail that shows where the sensor points now).
CLOUD_POINTS = 1500
TRAIL_POINTS = 50
#: Decimals of the cloud's coordinates on the wire (0.01 of the stream's units: 0.01 uT, well below noise).
CLOUD_DECIMALS = 2
CELLS = sphere_cells()


@dataclass(frozen=True)
class Basis:
    """How raw samples are judged: ``calibrated = matrix (raw - offset)``, of length ``radius``;
    ``kind`` "fit" (the live fit) or "sphere" (the least-squares sphere, offset only)."""

    kind: str
    offset: np.ndarray
    matrix: np.ndarray
    radius: float

    def apply(self, raw: np.ndarray) -> np.ndarray:
        return (raw - self.offset) @ self.matrix.T


def sphere_basis(mag: np.ndarray) -> Basis | None:
    """The least-squares sphere |v - c|² = r² through ``mag`` (N, 3), solved as |v|² = 2 c·v + k about the
    mean for conditioning; None with fewer than 10 samples or when the samples do not determine it."""
    if len(mag) < 10:
        return None
    mean = mag.mean(axis=0)
    d = mag - mean
    a = np.column_stack([2 * d, np.ones(len(d))])
    solution, _, rank, _ = np.linalg.lstsq(a, np.einsum("ij,ij->i", d, d), rcond=None)
    r2 = solution[3] + solution[:3] @ solution[:3]
    if rank < 4 or not r2 > 0:
        return None
    return Basis("sphere", mean + solution[:3], np.eye(3), float(np.sqrt(r2)))


def fit_basis(fit: FitResult | None) -> Basis | None:
    if fit is None or fit.calibration is None:
        return None
    cal = fit.calibration
    return Basis("fit", np.asarray(cal.offset), np.asarray(cal.matrix), float(cal.field_norm))


def fit_json(fit: FitResult | None, *, now_unix: float) -> dict | None:
    """The ``fit`` object of the API: null, or the fit's calibration and what it says about itself."""
    if fit is None or fit.calibration is None:
        return None
    cal = fit.calibration
    after = cal.residuals.get("after", {})
    return {
        "id": fit.id,
        "offset": [float(v) for v in cal.offset],
        "matrix": [[float(v) for v in row] for row in cal.matrix],
        "field_norm": float(cal.field_norm),
        "units": {"input": cal.input_units, "output": cal.output_units},
        "spread_percent": after.get("spread_percent"),
        "heading_deg_rms": cal.uncertainty.heading_deg_rms,
        "heading_condition": cal.uncertainty.heading_condition,
        "quality": cal.extra.get("quality", []),
        "warnings": cal.warnings,
        "method": cal.method,
        "model": cal.extra.get("model"),
        "frame": cal.extra.get("frame"),
        "horizontal_only": bool(cal.extra.get("horizontal_only")),
        "n_samples": fit.n_used,
        "n_session": fit.n_session,
        "duration_s": fit.duration_s,
        "cpu_s": fit.cpu_s,
        "age_s": max(0.0, now_unix - fit.finished),
    }


def fit_status_json(last: FitResult | None, running: bool) -> dict:
    """Whether a fit runs, and the reason the last one failed (null when it did not)."""
    return {
        "running": running,
        "error": None if last is None else last.error,
        "hint": None if last is None else last.hint,
        "last_id": None if last is None else last.id,
        "last_duration_s": None if last is None else last.duration_s,
    }


def in_accel_axes(basis: Basis, fit: FitResult | None, hello) -> tuple[np.ndarray, str]:
    """The matrix taking calibrated vectors into the accelerometer's axes, and which axes they are in
    (``hello`` the board's, None for other devices: the package of its magnetometer names the map)."""
    frame = (fit.calibration.extra.get("frame") or "") if fit is not None and fit.calibration is not None else ""
    if frame.startswith("accelerometer axes"):
        return np.eye(3), "the calibration's (accelerometer axes)"
    pkg = None if hello is None else sensors.package(hello)
    if pkg is not None:
        return parse_axis_map(pkg[1]), f"magnetometer mapped into the {pkg[0]}'s accelerometer axes"
    return np.eye(3), "magnetometer axes taken as the accelerometer's"


def heading_json(last: Rows, basis: Basis | None, fit: FitResult | None, hello) -> dict | None:
    """The tilt-compensated magnetic heading of the newest sample (needs a fit and an accelerometer)."""
    if basis is None or basis.kind != "fit" or last.accel is None or len(last.index) == 0:
        return None
    if fit is None or fit.calibration is None:  # never with a "fit" basis: it is made from this fit
        return None
    to_accel, axes = in_accel_axes(basis, fit, hello)
    w = basis.apply(last.mag[-1:]) @ to_accel.T
    h = tilt_compensated(w, last.accel[-1:])
    return {
        "magnetic_deg": float(h.magnetic_deg[0]),
        "roll_deg": float(h.roll_deg[0]),
        "pitch_deg": float(h.pitch_deg[0]),
        "dip_deg": float(h.dip_deg[0]),
        "uncertainty_deg_rms": fit.calibration.uncertainty.heading_deg_rms,
        "axes": axes,
    }


def figures_json(rows: Rows, basis: Basis | None, tracker_last, hello, frame: str | None = None) -> dict:
    """Coverage (98 cells), the turn hint, the field's current direction and MotionCal's figures of ``rows``
    (thinned samples) judged by ``basis``. Before a fit the coverage is the recorder's own estimate
    (``tracker_last``: its (Coverage, TurnHint) about the running centre, as ``ironcal acquire`` shows it).
    ``frame`` the fit's output frame: the coverage map, the direction and the hint are in it."""
    mag = rows.mag[~rows.hofl]
    accel_axes = (frame or "").startswith("accelerometer axes")
    out: dict = {"coverage_basis": None, "turn_next": None, "direction": None}
    out["coverage_frame"] = "accelerometer axes" if accel_axes else "magnetometer axes"
    cov = None
    if basis is not None and basis.kind == "fit" and len(mag):
        w = basis.apply(mag)
        norms = np.linalg.norm(w, axis=1)
        cov = coverage(w[norms > 0], CELLS)
        out["coverage_basis"] = "calibrated directions (the live fit)"
        if norms[-1] > 0:
            out["direction"] = (w[-1] / norms[-1]).tolist()
            hint = turn_hint(w[-1], cov.empty_centres)
            if accel_axes:
                out["turn_next"] = (
                    "every cell is covered" if hint is None else f"{hint.describe()} (accelerometer axes)"
                )
            else:
                out["turn_next"] = hint_text(hint, hello)
    elif tracker_last is not None:
        cov, hint = tracker_last
        out["coverage_basis"] = "raw directions about the running centre (an estimate until a fit exists)"
        out["turn_next"] = hint_text(hint, hello)
        out["direction"] = None if hint is None else hint.current.tolist()
    out["coverage_percent"] = None if cov is None else 100.0 * cov.fraction
    out["empty_cells"] = [] if cov is None else [int(i) for i in cov.empty]
    out["cell_counts"] = None if cov is None else [int(c) for c in cov.counts]
    mc = motioncal.figures(basis.apply(mag), basis.radius) if basis is not None and len(mag) else None
    out["motioncal"] = None if mc is None or basis is None else {**mc.to_dict(), "basis": basis.kind}
    return out


def cells_json() -> dict:
    """The 98 equal-area cells (zone edges in z, cells per zone), for the page to draw the map once."""
    return {"z_edges": [float(z) for z in CELLS.z_edges], "sectors": [int(s) for s in CELLS.sectors]}


def cloud_index(n: int, max_points: int = CLOUD_POINTS, trail: int = TRAIL_POINTS) -> np.ndarray:
    """Rows (k,) of the cloud: every 2^j-th of ``n`` samples, j the smallest keeping at most ``max_points``
    (so that the points do not change from one update to the next until j grows), then the ``trail`` newest."""
    step = 1
    while n > step * max_points:
        step *= 2
    head = np.arange(0, max(n - trail, 0), step)
    return np.concatenate([head, np.arange(max(n - trail, 0), n)]).astype(int)


def cloud_json(rows: Rows) -> dict:
    """The cloud's raw coordinates (stream units) and how many of its points are the trail."""
    m = np.round(rows.mag, CLOUD_DECIMALS)
    return {"x": m[:, 0].tolist(), "y": m[:, 1].tolist(), "z": m[:, 2].tolist(), "trail": min(TRAIL_POINTS, len(m))}
