"""Sensor frames: axis maps between magnetometer and accelerometer, their detection, and alignment.

Conventions. An axis map is a signed permutation matrix P (3, 3) taking magnetometer axes to
accelerometer axes: ``v_accel = P @ v_mag``. It is written ``x=+y,y=+x,z=-z``: for each
accelerometer axis, the signed magnetometer axis that gives it. The accelerometer measures specific
force (g): at rest ``f_body = R.T @ [0, 0, -1]`` (NED), so the downward vertical in the body frame is
``-f / |f|``. The dip of a sample is the angle of the field below that horizontal plane, degrees,
positive down; over a recording it equals the local inclination I in every quasi-static sample
once both vectors are in one frame.

* :func:`detect_axis_map` tries the 48 signed permutations and keeps the one whose dip is most
  constant. P and -P give the same spread with opposite dips, so the pair is chosen by the spread
  and the member by the sign of the inclination (given) or by assuming right-handed frames. A long
  recording's maps are ranked on a regular subset and the leading ones measured on every sample.
* :func:`estimate_alignment` finds the small rotation between a calibrated magnetometer frame and
  the accelerometer frame from the same invariance: ``d_k . (R m_k) = sin I`` for every sample k.
"""

import functools
import itertools
import re
from dataclasses import dataclass, replace

import numpy as np

from ironcal import vectors
from ironcal.calibration import Calibration
from ironcal.errors import CalibrationError, InputError
from ironcal.fit.failures import numerical_failures

AXES = "xyz"
#: Named axis maps. mpu9250: the AK8963 inside an MPU-9250/MPU-9255 relative to its accelerometer and
#: gyroscope (MPU-9250 product specification PS-MPU-9250A-01, section 9.1, orientation of axes: the
#: magnetometer's x is the accelerometer's y, its y the accelerometer's x, its z the opposite of theirs).
#: icm20948: the AK09916 inside an ICM-20948 (DS-000189, section 12, orientation of axes: the magnetometer's x is
#: the accelerometer's, its y and z the opposite of theirs).
NAMED_MAPS = {
    "identity": "x=+x,y=+y,z=+z",
    "mpu9250": "x=+y,y=+x,z=-z",
    "mpu9255": "x=+y,y=+x,z=-z",
    "icm20948": "x=+x,y=-y,z=-z",
}
#: Detection refuses when the runner-up pair's dip spread is less than this many times the winner's.
MIN_SPREAD_RATIO = 1.5
#: Quasi-static samples: |f| within this fraction of the median |f|, rotation rate below this (deg/s).
STATIC_ACCEL_TOLERANCE = 0.05
STATIC_RATE_DPS = 10.0
MIN_STATIC_SAMPLES = 12
#: Beyond this many quasi-static samples the 24 candidate maps are ranked on every k-th of them (about this
#: many, spread over the recording like it); the :data:`RANK_FINALISTS` best are then measured on all of them,
#: which decides and gives every reported figure (the others trail by far more than sampling can change).
RANK_SUBSET = 20_000
RANK_FINALISTS = 4
#: A rotation larger than this between the two frames is a wrong axis map, not a mounting error.
MAX_ALIGNMENT_DEG = 45.0
#: A dip spread above this (deg) over quasi-static samples means the frames disagree, not just noise:
#: ``ironcal heading`` warns.
DIP_SPREAD_WARNING_DEG = 8.0
#: A mean dip this far (deg) from the expected inclination means a wrong place or date, a mirrored axis, or
#: a local disturbance: ``heading`` and ``axes detect`` warn.
DIP_MISMATCH_DEG = 5.0
_ITEM = re.compile(r"^\s*([xyz])\s*=\s*([+-]?)\s*([xyz])\s*$", re.IGNORECASE)


def parse_axis_map(text: str, where: str | None = None) -> np.ndarray:
    """The signed permutation (3, 3) for a name in :data:`NAMED_MAPS` or a form like ``x=+y,y=+x,z=-z``."""
    spec = NAMED_MAPS.get(str(text).strip().lower(), str(text))
    rows = {}
    for item in spec.split(","):
        match = _ITEM.match(item)
        if not match or match[1].lower() in rows:
            break
        rows[match[1].lower()] = (-1 if match[2] == "-" else 1, AXES.index(match[3].lower()))
    else:
        if len(rows) == 3 and len({source for _, source in rows.values()}) == 3:
            matrix = np.zeros((3, 3))
            for target, (sign, source) in rows.items():
                matrix[AXES.index(target), source] = sign
            return matrix
    raise InputError(
        f"cannot read the axis map {text!r}",
        where=where,
        param="axes",
        hint=f"use a name ({', '.join(NAMED_MAPS)}) or give each accelerometer axis its signed magnetometer "
        "axis, each used once: x=+y,y=+x,z=-z",
    )


def format_axis_map(matrix: np.ndarray) -> str:
    """The text form ``x=+y,y=+x,z=-z`` of a signed permutation matrix."""
    items = []
    for target, row in zip(AXES, np.asarray(matrix)):
        source = int(np.argmax(np.abs(row)))
        items.append(f"{target}={'+' if row[source] > 0 else '-'}{AXES[source]}")
    return ",".join(items)


def map_name(matrix: np.ndarray) -> str | None:
    """The first name in :data:`NAMED_MAPS` for this matrix, or None."""
    text = format_axis_map(matrix)
    return next((name for name, spec in NAMED_MAPS.items() if spec == text), None)


def signed_permutations() -> np.ndarray:
    """All 48 signed permutation matrices (48, 3, 3); the first 24 have determinant +1 (a new array each
    call, built once)."""
    return _signed_permutations().copy()


@functools.cache
def _signed_permutations() -> np.ndarray:
    mats = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3))
            m[range(3), perm] = signs
            mats.append(m)
    mats.sort(key=lambda m: -np.linalg.det(m))
    return np.array(mats)


def down_directions(accel: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 3) of the downward vertical in the body frame from specific force (N, 3), any unit."""
    accel = np.asarray(accel, dtype=float)
    return -accel / vectors.row_norms(accel)[:, None]


def dip_angles_deg(mag: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Per-sample dip (N,), degrees below the horizontal, of field ``mag`` (N, 3) given specific force (N, 3)."""
    unit = np.asarray(mag, dtype=float) / vectors.row_norms(mag)[:, None]
    return _dips_deg(unit, down_directions(accel))


def _dips_deg(unit: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Dip (N,), degrees, of unit field directions (N, 3) below the horizontal of unit down directions (N, 3)."""
    return np.degrees(np.arcsin(np.clip(np.einsum("ij,ij->i", unit, down), -1.0, 1.0)))


def quasi_static(
    accel: np.ndarray,
    gyro_dps: np.ndarray | None = None,
    *,
    tolerance: float = STATIC_ACCEL_TOLERANCE,
    max_rate_dps: float = STATIC_RATE_DPS,
) -> np.ndarray:
    """Mask (N,) of samples whose |f| is within ``tolerance`` of the median |f| and, with a gyroscope
    (deg/s), whose rotation rate is below ``max_rate_dps``: the samples where f is gravity alone."""
    norm = vectors.row_norms(accel)
    median = vectors.median(norm)
    if not median > 0:  # no specific force at all: nothing is known to be at rest
        return np.zeros(len(norm), dtype=bool)
    mask = np.abs(norm / median - 1.0) <= tolerance
    if gyro_dps is not None:
        mask &= vectors.row_norms(gyro_dps) <= max_rate_dps
    return mask


def best_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation R (3, 3, det +1) minimising Σ |aᵢ − R bᵢ|² over rows a, b (N, 3) (orthogonal Procrustes,
    Kabsch): what no magnetometer-only fit can see between a calibrated field and the true one."""
    u, _, vt = np.linalg.svd(np.asarray(a, dtype=float).T @ np.asarray(b, dtype=float))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def symmetric_calibration(matrix: np.ndarray) -> np.ndarray:
    """The symmetric positive definite S with SᵀS = MᵀM: the calibration with no rotation of the sensor axes."""
    eigval, eigvec = np.linalg.eigh(np.asarray(matrix).T @ np.asarray(matrix))
    return eigvec @ np.diag(np.sqrt(eigval)) @ eigvec.T


def _candidate_dips_deg(mag: np.ndarray, accel: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """Dips (M, N), degrees, of field ``mag`` (N, 3) taken into the accelerometer's axes by each signed
    permutation of ``maps`` (M, 3, 3), given specific force ``accel`` (N, 3): :func:`dip_angles_deg` of
    ``mag @ P.T`` for every P at once (a signed permutation keeps |v|, so each direction is found once).

    (P u)·d = Σᵢⱼ Pᵢⱼ uⱼ dᵢ: one product of the maps with the outer products d uᵀ of the samples, a block
    of :data:`_DIP_BLOCK` at a time (memory: the result and a block's products)."""
    mag, accel = np.asarray(mag, dtype=float), np.asarray(accel, dtype=float)
    flat = maps.reshape(len(maps), 9)
    out = np.empty((len(maps), len(mag)))
    for i in range(0, len(mag), _DIP_BLOCK):
        block = slice(i, i + _DIP_BLOCK)
        unit = mag[block] / vectors.row_norms(mag[block])[:, None]
        down = down_directions(accel[block])
        outer = (down[:, :, None] * unit[:, None, :]).reshape(len(unit), 9)  # (n, 9): dᵢ uⱼ at 3 i + j
        cos = out[:, block]
        np.matmul(flat, outer.T, out=cos)
        np.degrees(np.arcsin(np.clip(cos, -1.0, 1.0, out=cos), out=cos), out=cos)
    return out


_DIP_BLOCK = 65536


@dataclass(frozen=True)
class AxisDetection:
    """The result of :func:`detect_axis_map`.

    ``matrix`` the chosen map (v_accel = matrix @ v_mag); ``spread_deg`` the standard deviation of the
    dip with it; ``runner_up`` / ``runner_up_spread_deg`` the best map outside its ±pair; ``ratio`` the
    two spreads' ratio (the confidence: above :data:`MIN_SPREAD_RATIO` is accepted); ``dip_deg`` the
    mean dip with the chosen map; ``mirror`` True when the chosen map has determinant -1; ``assumed``
    True when no inclination was given and right-handed frames were assumed to pick within the pair.
    """

    matrix: np.ndarray
    spread_deg: float
    runner_up: np.ndarray
    runner_up_spread_deg: float
    ratio: float
    dip_deg: float
    mirror: bool
    assumed: bool
    n_samples: int


def detect_axis_map(
    mag: np.ndarray, accel: np.ndarray, *, inclination_deg: float | None = None, use: np.ndarray | None = None
) -> AxisDetection:
    """Find the signed permutation that maps calibrated magnetometer axes onto accelerometer axes.

    ``mag`` (N, 3) hard- and soft-iron corrected field (any unit; use :func:`symmetric_calibration`
    so that no rotation is mixed in); ``accel`` (N, 3) specific force, same rows; ``use`` a mask of
    samples (default :func:`quasi_static`); ``inclination_deg`` the local inclination, whose sign
    decides between P and -P. Raises CalibrationError when two pairs fit almost equally well. Beyond
    :data:`RANK_SUBSET` samples a regular subset ranks the maps and the leading ones are measured on all.
    """
    use = quasi_static(accel) if use is None else np.asarray(use, dtype=bool)
    if use.sum() < MIN_STATIC_SAMPLES:
        raise CalibrationError(
            f"only {int(use.sum())} quasi-static samples (|a| within {STATIC_ACCEL_TOLERANCE:.0%} of 1 g); "
            f"the detection needs {MIN_STATIC_SAMPLES}",
            hint="record while turning slowly and pausing in many orientations",
        )
    mag, accel = np.asarray(mag, dtype=float)[use], np.asarray(accel, dtype=float)[use]
    candidates = signed_permutations()[:24]  # one member of each ±pair; both share the spread
    if len(mag) > RANK_SUBSET:
        step = -(-len(mag) // RANK_SUBSET)  # ceil: at most RANK_SUBSET samples
        rough = _candidate_dips_deg(mag[::step], accel[::step], candidates).std(axis=1)
        candidates = candidates[np.argsort(rough)[:RANK_FINALISTS]]
    dips = _candidate_dips_deg(mag, accel, candidates)
    spreads = dips.std(axis=1)
    order = np.argsort(spreads)
    best, second = order[0], order[1]
    ratio = float(spreads[second] / spreads[best]) if spreads[best] > 0 else np.inf
    if ratio < MIN_SPREAD_RATIO:
        raise CalibrationError(
            f"two axis maps explain the data almost equally well: {format_axis_map(candidates[best])} "
            f"(dip spread {spreads[best]:.2f} deg) and {format_axis_map(candidates[second])} "
            f"({spreads[second]:.2f} deg)",
            hint="record more orientations: turn the sensor through all directions, not about one axis only",
        )
    matrix, dip = candidates[best], float(dips[best].mean())
    assumed = inclination_deg is None
    if inclination_deg is not None and np.sign(dip) != np.sign(inclination_deg) and inclination_deg != 0:
        matrix, dip = -matrix, -dip
    return AxisDetection(
        matrix=matrix,
        spread_deg=float(spreads[best]),
        runner_up=candidates[second],
        runner_up_spread_deg=float(spreads[second]),
        ratio=ratio,
        dip_deg=dip,
        mirror=bool(np.linalg.det(matrix) < 0),
        assumed=assumed,
        n_samples=int(use.sum()),
    )


@dataclass(frozen=True)
class Alignment:
    """The rotation R (3, 3) with v_accel = R @ v_mag_calibrated, and the dip statistics (degrees).

    ``dip_deg`` the fitted (or given) inclination; ``spread_before_deg`` / ``spread_after_deg`` the
    standard deviation of the per-sample dip over the samples used, without and with R;
    ``angle_deg`` the size of R.
    """

    rotation: np.ndarray
    dip_deg: float
    spread_before_deg: float
    spread_after_deg: float
    angle_deg: float
    n_samples: int


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _rodrigues(theta: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(theta)
    k = _skew(theta / angle) if angle > 0 else np.zeros((3, 3))
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _initial_rotation(m: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Linear start: vec(R) is the null vector of the centred rows m_k ⊗ d_k, projected on SO(3)."""
    rows = np.einsum("ki,kj->kij", d, m).reshape(len(m), 9)  # d_k^T R m_k = rows_k . vec(R)
    _, _, vt = np.linalg.svd(rows - rows.mean(axis=0), full_matrices=False)
    u, _, wt = np.linalg.svd(vt[-1].reshape(3, 3))
    r = u @ wt
    if np.linalg.det(r) < 0:  # -vec(R) is the same null vector; its projection is the rotation
        u, _, wt = np.linalg.svd(-vt[-1].reshape(3, 3))
        r = u @ wt
    return r


def estimate_alignment(
    mag: np.ndarray,
    accel: np.ndarray,
    *,
    inclination_deg: float | None = None,
    use: np.ndarray | None = None,
    iterations: int = 20,
) -> Alignment:
    """Rotation from the calibrated magnetometer frame to the accelerometer frame (dip invariance).

    ``mag`` (N, 3) calibrated field, any unit, axes already mapped by the axis map; ``accel`` (N, 3)
    specific force; ``use`` sample mask (default :func:`quasi_static`); ``inclination_deg`` fixes the
    dip, else it is estimated. Gauss-Newton on the per-sample dip sines from a linear start.
    """
    use = quasi_static(accel) if use is None else np.asarray(use, dtype=bool)
    if use.sum() < MIN_STATIC_SAMPLES:
        raise CalibrationError(
            f"only {int(use.sum())} quasi-static samples; the alignment needs {MIN_STATIC_SAMPLES}",
            hint="record while pausing in many orientations",
        )
    m = np.asarray(mag, dtype=float)[use]
    m = m / np.linalg.norm(m, axis=1, keepdims=True)
    d = down_directions(np.asarray(accel, dtype=float)[use])
    before = float(dip_angles_deg(m, -d).std())
    r = _initial_rotation(m, d)
    fixed = inclination_deg is not None
    sine = (
        float(np.sin(np.radians(inclination_deg)))
        if inclination_deg is not None
        else float(np.mean(np.einsum("ij,ij->i", d, m @ r.T)))
    )
    for _ in range(iterations):
        rm = m @ r.T
        error = np.einsum("ij,ij->i", d, rm) - sine
        jac = np.cross(rm, d)  # d(d . R m)/d(theta) for R <- exp([theta]x) R
        if not fixed:
            jac = np.hstack([jac, -np.ones((len(m), 1))])
        step = np.linalg.lstsq(jac, -error, rcond=None)[0]
        r = _rodrigues(step[:3]) @ r
        sine += 0.0 if fixed else step[3]
        if np.linalg.norm(step[:3]) < 1e-12:
            break
    dips = dip_angles_deg(m @ r.T, -d)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))))
    if angle > MAX_ALIGNMENT_DEG:
        raise CalibrationError(
            f"the magnetometer and accelerometer frames differ by {angle:.0f} deg, more than a mounting error",
            hint="give the axis map first ({param:axes}; `ironcal axes detect` finds it)",
        )
    return Alignment(
        rotation=r,
        dip_deg=float(dips.mean()) if inclination_deg is None else float(inclination_deg),
        spread_before_deg=before,
        spread_after_deg=float(dips.std()),
        angle_deg=angle,
        n_samples=int(use.sum()),
    )


# ---------------------------------------------------------------- folding frames into a calibration


def with_axis_map(cal: Calibration, matrix: np.ndarray) -> Calibration:
    """The calibration whose output is in the accelerometer's axes: matrix' = P @ matrix (offset unchanged).

    Records ``"axes"`` (the text form) and ``"frame"`` in the file; refuses a calibration that has one.
    """
    if cal.extra.get("axes"):
        raise InputError(f"the calibration already maps the axes ({cal.extra['axes']})", param="axes")
    extra = {
        **cal.extra,
        "axes": format_axis_map(matrix),
        "frame": f"accelerometer axes (magnetometer axes mapped {format_axis_map(matrix)})",
    }
    return replace(cal, matrix=np.asarray(matrix) @ cal.matrix, extra=extra)


def with_alignment(cal: Calibration, alignment: Alignment) -> Calibration:
    """The calibration with the alignment rotation folded in: matrix' = R @ matrix (offset unchanged).

    Records ``"alignment"`` (rotation, its angle, the dip spread before and after, samples used).
    """
    extra = {
        **cal.extra,
        "frame": "accelerometer axes, aligned to the accelerometer (align accel)",
        "alignment": {
            "rotation": alignment.rotation.tolist(),
            "angle_deg": alignment.angle_deg,
            "dip_deg": alignment.dip_deg,
            "dip_spread_before_deg": alignment.spread_before_deg,
            "dip_spread_after_deg": alignment.spread_after_deg,
            "n_samples": alignment.n_samples,
        },
    }
    return replace(cal, matrix=alignment.rotation @ cal.matrix, extra=extra)


def calibrate_accelerometer(
    accel: np.ndarray, model: str = "six", use: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Offset (3,) and matrix (3, 3) with f_g = matrix @ (accel - offset) on the 1 g sphere.

    ``model`` "six": offset and one scale per axis (diagonal matrix); "ellipsoid": the paper's fit
    with the symmetric square root (no rotation of the axes). ``use`` masks quasi-static samples
    (default :func:`quasi_static` with a loose 10 % tolerance, since the input is uncalibrated).
    """
    accel = np.asarray(accel, dtype=float)
    use = quasi_static(accel, tolerance=0.10) if use is None else np.asarray(use, dtype=bool)
    sample = accel[use]
    if model == "ellipsoid":
        from ironcal.fit.merayo import fit_paper

        ellipsoid = fit_paper(sample)
        return ellipsoid.centre, symmetric_calibration(np.linalg.cholesky(ellipsoid.shape).T)
    if model != "six":
        raise InputError(f"unknown accelerometer model {model!r}", hint="use six or ellipsoid")
    if len(sample) < 6:
        raise CalibrationError(f"{len(sample)} quasi-static samples are too few for a six-parameter fit")
    # a x^2 + b y^2 + c z^2 + d x + e y + f z = 1, an axis-aligned ellipsoid, linear least squares
    design = np.hstack([sample**2, sample])
    coef = np.linalg.lstsq(design, np.ones(len(sample)), rcond=None)[0]
    if np.any(coef[:3] <= 0):
        raise CalibrationError(
            "the accelerometer samples do not define an axis-aligned ellipsoid",
            hint="record the sensor at rest in at least six orientations (each face up)",
        )
    offset = -coef[3:] / (2 * coef[:3])
    k = 1 + np.sum(coef[:3] * offset**2)
    return offset, np.diag(np.sqrt(coef[:3] / k))


def apply_accel_calibration(accel: np.ndarray, calibration: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Specific force (N, 3) through an accelerometer calibration ``(offset, matrix)`` (None: unchanged)."""
    accel = np.asarray(accel, dtype=float)
    if calibration is None:
        return accel
    offset, matrix = calibration
    return (accel - offset) @ np.asarray(matrix).T


def with_accel_calibration(cal: Calibration, model: str, offset: np.ndarray, matrix: np.ndarray) -> Calibration:
    """The calibration recording the accelerometer's (``"accelerometer_calibration"``, which
    ``ironcal heading`` and the report apply): ``f_g = matrix @ (accel - offset)``."""
    record = {
        "model": model,
        "offset": offset.tolist(),
        "matrix": matrix.tolist(),
        "formula": "f_g = matrix @ (accel - offset)",
    }
    return replace(cal, extra={**cal.extra, "accelerometer_calibration": record})


def calibrated_accel(cal: Calibration, accel: np.ndarray, where: str | None = None) -> np.ndarray:
    """Specific force (N, 3) after the calibration file's accelerometer calibration, if it has one."""
    record = cal.extra.get("accelerometer_calibration")
    if not isinstance(record, dict):
        return np.asarray(accel, dtype=float)
    try:
        offset, matrix = np.array(record["offset"], dtype=float), np.array(record["matrix"], dtype=float)
    except (KeyError, TypeError, ValueError):
        offset = matrix = np.zeros(0)
    if offset.shape != (3,) or matrix.shape != (3, 3):
        raise InputError('"accelerometer_calibration" needs "offset" (3 numbers) and "matrix" (3x3)', where=where)
    return vectors.affine(accel, offset, matrix)  # (accel - offset) @ matrix.T, bit for bit


# ---------------------------------------------------------------- the dip angle over a recording


@dataclass(frozen=True)
class DipStatistics:
    """The dip angle over quasi-static samples: mean and standard deviation (degrees), samples used."""

    mean_deg: float
    spread_deg: float
    n_samples: int


def dip_statistics(mag: np.ndarray, accel: np.ndarray, use: np.ndarray) -> DipStatistics | None:
    """The dip of the calibrated field ``mag`` (N, 3) below the horizontal of ``accel`` (N, 3, the
    accelerometer as the calibration uses it) over the samples of mask ``use`` (quasi-static: see
    :func:`quasi_static`), or None with fewer than :data:`MIN_STATIC_SAMPLES`.

    The one dip-angle spread of ironcal: ``fit`` checks it, ``heading`` and ``report`` print it.
    """
    use = np.asarray(use, dtype=bool)
    mag, accel = np.asarray(mag, dtype=float), np.asarray(accel, dtype=float)
    rows = None if use.all() else np.flatnonzero(use)  # only these: the others may be extreme samples
    n = len(use) if rows is None else len(rows)
    dips, keep = np.empty(n), np.empty(n, dtype=bool)
    for i in range(0, n, vectors.BLOCK):  # in blocks: no N×3 temporaries; each dip the whole-array expression's
        block = slice(i, i + vectors.BLOCK)
        m, a = (mag[block], accel[block]) if rows is None else (mag[rows[block]], accel[rows[block]])
        size_m, size_a = vectors.row_norms(m), vectors.row_norms(a)
        keep[block] = kept = (size_a > 0) & (size_m > 0)
        if not kept.all():
            m, a, size_m, size_a = m[kept], a[kept], size_m[kept], size_a[kept]
        dips[block][kept] = _dips_deg(m / size_m[:, None], -a / size_a[:, None])  # dip_angles_deg, lengths once
    n_kept = int(keep.sum())
    if n_kept < MIN_STATIC_SAMPLES:
        return None
    if n_kept < n:
        dips = dips[keep]
    return DipStatistics(float(dips.mean()), float(dips.std()), n_kept)


# ---------------------------------------------------------------- detecting the map of a recording


@numerical_failures
def detect_axis_map_in(
    mag: np.ndarray,
    accel: np.ndarray,
    *,
    usable: np.ndarray | None = None,
    gyro_dps: np.ndarray | None = None,
    inclination_deg: float | None = None,
) -> AxisDetection:
    """:func:`detect_axis_map` on raw magnetometer samples (N, 3): calibrated first by the paper's fit
    (its symmetric form, so no rotation is mixed in), over the quasi-static samples of ``usable``."""
    from ironcal.fit.merayo import fit_paper

    mag = np.asarray(mag, dtype=float)
    usable = np.ones(len(mag), dtype=bool) if usable is None else np.asarray(usable, dtype=bool)
    ellipsoid = fit_paper(mag[usable])
    calibrated = (mag - ellipsoid.centre) @ symmetric_calibration(np.linalg.cholesky(ellipsoid.shape).T).T
    use = quasi_static(accel, gyro_dps) & usable
    return detect_axis_map(calibrated, accel, inclination_deg=inclination_deg, use=use)


def detect_axes(
    data,
    *,
    accel: np.ndarray | None = None,
    inclination_deg: float | None = None,
    mag_units: str | None = None,
) -> AxisDetection:
    """Find the axis map from a magnetometer to the accelerometer beside it (``ironcal axes detect``).

    ``data`` a :class:`~ironcal.recording.Recording` with accelerometer columns, or magnetometer
    samples (N, 3) with ``accel`` (N, 3) of the same rows; ``inclination_deg`` (positive down) tells a
    mirror from a rotation. Raises :class:`CalibrationError` when two maps explain the data equally
    well or too few samples are at rest.
    """
    from ironcal.pipeline import as_recording

    rec = as_recording(data, mag_units=mag_units, accel=accel)
    if rec.accel is None:
        raise InputError(
            "the recording has no accelerometer columns (ax ay az)",
            where=rec.source,
            hint="name them in the header, or name the columns of a file without a header ({param:columns}), "
            "or give the accelerometer samples of the same run ({param:accel})",
        )
    from ironcal.fit.extreme import usable_samples

    usable, _ = usable_samples(rec.mag, rec.mag_units, rec.overflow, rec.source)
    return detect_axis_map_in(
        rec.mag, rec.accel, usable=usable, gyro_dps=rec.gyro_dps(), inclination_deg=inclination_deg
    )
