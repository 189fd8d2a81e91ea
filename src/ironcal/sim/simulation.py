"""Simulate a recording of a sensor in a motion, and keep the ground truth beside it.

Per sample k: the body field B[k] = R[k]^T F_ned; the magnetometer's field at its sensing elements
raw[k] = M B[k] + h + noise (eq. 2), plus a spike on outlier samples; the AK8963 output stage
quantises, clips and flags that (HOFL) and reports ASA-adjusted uT. The accelerometer and gyroscope
read the same motion. One seed fixes everything; the motion, the magnetometer noise, the IMU and the
outliers draw from separate streams, so (for example) ``noise_uT=0`` keeps the same attitudes.
"""

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal.atomic import atomic_write, check_output_path
from ironcal.errors import InputError
from ironcal.recording import Recording
from ironcal.sim.constants import DEFAULT_FIELD_NED_UT, MAX_OUTLIER_FRACTION
from ironcal.sim.motion import Motion, MotionGenerator
from ironcal.sim.sensor import Sensor
from ironcal.sim.vehicle import Vehicle

#: Outlier spikes: magnitude range in uT, added with a random sign on a random non-empty set of axes.
OUTLIER_SPIKE_UT = (20.0, 200.0)


@dataclass(frozen=True, eq=False)
class Truth:
    """What was simulated. Serialised by :meth:`to_dict`: every parameter and the true inverse.

    ``first_sample`` is the running number of the block's first sample (0 for :func:`simulate`);
    ``outlier_indices`` count from the block's start.

    Not serialised (arrays of N samples, for tests and benchmarks): ``attitude`` (N rotations
    body -> NED), ``field_body_uT`` (N, 3), ``raw_noise_free_uT`` (N, 3) the sensor output before
    noise, spikes and quantisation, and ``counts`` (N, 3) the AK8963 data registers.
    """

    sensor: Sensor
    motion: Motion
    field_ned_uT: np.ndarray
    seed: int
    n_samples: int
    rate_hz: float
    outlier_fraction: float
    outlier_indices: np.ndarray
    overflow_count: int
    first_sample: int
    attitude: Rotation = field(repr=False)
    field_body_uT: np.ndarray = field(repr=False)
    raw_noise_free_uT: np.ndarray = field(repr=False)
    counts: np.ndarray = field(repr=False)
    vehicle: Vehicle | None = None
    current_A: np.ndarray | None = field(default=None, repr=False)
    throttle: np.ndarray | None = field(default=None, repr=False)
    ekf_attitude: Rotation | None = field(default=None, repr=False)

    @property
    def field_norm_uT(self) -> float:
        """|F_ned| in uT: the radius of the calibrated sphere."""
        return float(np.linalg.norm(self.field_ned_uT))

    @property
    def offset_uT(self) -> np.ndarray:
        """The true offset h (3,) in uT (hard iron and bias through the sensor's matrices)."""
        return self.sensor.mag.offset_uT

    @property
    def matrix(self) -> np.ndarray:
        """The true inverse M^-1 (3x3): B_body_uT = matrix @ (raw_uT - offset_uT)."""
        return self.sensor.mag.inverse_matrix

    def calibrate(self, raw_uT: np.ndarray) -> np.ndarray:
        """Apply the true inverse mapping to raw output (N, 3) uT; gives the body field in uT."""
        return self.sensor.mag.correct(raw_uT)

    def to_dict(self) -> dict:
        """The ground-truth document (JSON-ready)."""
        return {
            "format": "ironcal-simulation-truth",
            "version": 1,
            "seed": self.seed,
            "n_samples": self.n_samples,
            "first_sample": self.first_sample,
            "rate_hz": self.rate_hz,
            "field_ned_uT": self.field_ned_uT.tolist(),
            "field_norm_uT": self.field_norm_uT,
            "motion": self.motion.to_dict(),
            "sensor": self.sensor.to_dict(),
            "inverse": {
                "equation": "B_body_uT = matrix @ (raw_uT - offset_uT); "
                "unit vector = unit_sphere_matrix_per_uT @ (raw_uT - offset_uT)",
                "offset_uT": self.offset_uT.tolist(),
                "matrix": self.matrix.tolist(),
                "field_norm_uT": self.field_norm_uT,
                "unit_sphere_matrix_per_uT": (self.matrix / self.field_norm_uT).tolist(),
            },
            "outliers": {
                "fraction": self.outlier_fraction,
                "spike_uT": list(OUTLIER_SPIKE_UT),
                "indices": self.outlier_indices.tolist(),
            },
            "overflow_count": self.overflow_count,
            **({"vehicle": self.vehicle.to_dict(self.matrix, self.offset_uT)} if self.vehicle is not None else {}),
        }


def fresh_seed() -> int:
    """A fresh seed (0 .. 2**63 - 1) drawn from the operating system's entropy."""
    entropy = np.random.SeedSequence().entropy
    assert isinstance(entropy, int)  # drawn afresh when no entropy is given; the stubs also allow a sequence
    return entropy % 2**63


def _outliers(n: int, fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Indices (K,) of outlier samples and their spikes (K, 3) in uT."""
    k = int(round(fraction * n))
    index = np.sort(rng.choice(n, size=k, replace=False))
    axes = rng.random((k, 3)) < 0.5
    axes[np.arange(k), rng.integers(0, 3, k)] = True  # at least one axis each
    size = rng.uniform(*OUTLIER_SPIKE_UT, (k, 3)) * rng.choice([-1.0, 1.0], (k, 3))
    return index, np.where(axes, size, 0.0)


class Simulator:
    """A running simulation of ``sensor`` in ``motion`` at ``rate_hz`` in the NED field (3,) uT.

    Each :meth:`take` returns the next block of samples: time, the hand path and every random
    stream carry on, so blocks joined end to end form one recording (for a streaming device).
    ``outliers`` is the fraction (0..0.5) of each block's samples spiked. ``seed=None`` draws a
    fresh seed, kept in :attr:`seed`. Raises ValueError for invalid arguments.
    """

    def __init__(
        self,
        sensor: Sensor,
        motion: Motion | str = "sphere",
        rate_hz: float = 100.0,
        field_ned_uT=DEFAULT_FIELD_NED_UT,
        seed: int | None = None,
        outliers: float = 0.0,
        vehicle: Vehicle | None = None,
    ):
        motion = Motion(motion) if isinstance(motion, str) else motion
        if motion.kind == "flight" and vehicle is None:
            vehicle = Vehicle()
        f_ned = np.array(field_ned_uT, dtype=float).reshape(-1)
        if f_ned.shape != (3,) or not np.all(np.isfinite(f_ned)) or not np.any(f_ned):
            raise ValueError(f"the field must be 3 finite numbers, not all zero: {field_ned_uT!r}")
        if not 0.0 <= outliers <= MAX_OUTLIER_FRACTION:
            raise ValueError(f"outlier fraction must be between 0 and {MAX_OUTLIER_FRACTION}, not {outliers}")
        if seed is None:
            seed = fresh_seed()
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, not {seed!r}")
        motion_rng, self._noise_rng, self._imu_rng, self._outlier_rng, self._vehicle_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(5)
        )
        self.vehicle = vehicle
        self.sensor, self.motion, self.field_ned_uT = sensor, motion, f_ned
        self.rate_hz, self.seed, self.outliers = float(rate_hz), int(seed), float(outliers)
        self._motion = MotionGenerator(motion, rate_hz, motion_rng)
        self._next_index = 0

    def take(self, n_samples: int) -> tuple[Recording, Truth]:
        """The next ``n_samples``: the recording (mag in uT, accel in g, gyro in deg/s, temp in
        degC, HOFL as overflow) and the ground truth of this block."""
        sensor = self.sensor
        path = self._motion.take(n_samples)
        b_body = path.field_body(self.field_ned_uT)
        vehicle, current, ekf = self.vehicle, None, None
        if vehicle is not None and path.throttle is not None:
            current = vehicle.current(path.throttle, self._vehicle_rng)
            b_sensor = vehicle.mounting.inv().apply(b_body + current[:, None] * vehicle.motor_uT_per_A)
            ekf = vehicle.ekf_error(len(b_body), self.rate_hz, self._vehicle_rng) * path.attitude
        else:
            b_sensor = b_body
        clean = sensor.mag.distort(b_sensor)
        raw = sensor.mag.add_noise(clean, self._noise_rng)
        index, spikes = _outliers(len(raw), self.outliers, self._outlier_rng)
        raw[index] += spikes
        mag, counts, hofl = sensor.adc.measure(raw)
        accel, gyro, temp = sensor.imu.measure(path.specific_force_g(), path.rate_body_dps, self._imu_rng)
        flight = {}
        if vehicle is not None and ekf is not None:  # ekf is set only with a vehicle
            flight = {
                "attitude": ekf.as_quat()[:, [3, 0, 1, 2]],
                "position": np.tile(np.asarray(vehicle.place, dtype=float), (len(raw), 1)),
                "current": current,
                "throttle": path.throttle,
            }
        rec = Recording(
            mag=mag,
            mag_units="uT",
            t=path.t,
            accel=accel,
            accel_units="g",
            gyro=gyro,
            gyro_units="dps",
            temp=temp,
            overflow=hofl,
            source=f"ironcal simulate ({sensor.name} sensor, {self.motion.kind} motion, seed {self.seed})",
            **flight,
        )
        truth = Truth(
            sensor=sensor,
            motion=self.motion,
            field_ned_uT=self.field_ned_uT,
            seed=self.seed,
            n_samples=len(raw),
            rate_hz=self.rate_hz,
            outlier_fraction=self.outliers,
            outlier_indices=index,
            overflow_count=int(hofl.sum()),
            first_sample=self._next_index,
            attitude=path.attitude,
            field_body_uT=b_body,
            raw_noise_free_uT=clean,
            counts=counts,
            vehicle=vehicle if ekf is not None else None,
            current_A=current,
            throttle=path.throttle,
            ekf_attitude=ekf,
        )
        self._next_index += len(raw)
        return rec, truth


def simulate(
    sensor: Sensor,
    motion: Motion | str = "sphere",
    n_samples: int = 7000,
    rate_hz: float = 100.0,
    field_ned_uT=DEFAULT_FIELD_NED_UT,
    seed: int | None = None,
    outliers: float = 0.0,
    vehicle: Vehicle | None = None,
) -> tuple[Recording, Truth]:
    """Simulate ``n_samples`` of ``sensor`` in ``motion`` at ``rate_hz`` in the NED field (3,) uT.

    ``motion`` is a :class:`Motion` or its kind (see :data:`MOTION_KINDS`); ``outliers`` the
    fraction (0..0.5) of samples spiked. ``seed=None`` draws a fresh seed, which the truth
    records. Returns the recording and the ground truth (see :meth:`Simulator.take`).
    """
    return Simulator(sensor, motion, rate_hz, field_ned_uT, seed, outliers, vehicle).take(n_samples)


def truth_path_for(data_path: str | os.PathLike) -> Path:
    """Where the ground truth of ``data_path`` goes: ``sim.csv`` -> ``sim.truth.json``."""
    return Path(data_path).with_suffix(".truth.json")


def write_truth(path: str | os.PathLike, truth: Truth, *, force: bool = False) -> None:
    """Write ``truth`` as indented JSON, atomically; refuse an existing file unless ``force``."""
    out = check_output_path(path, force=force)
    with atomic_write(out) as f:
        f.write(_dumps(truth.to_dict()) + "\n")


def _dumps(value, indent: str = "") -> str:
    """JSON with one key per line and each list of numbers (a vector, a matrix row) on one line."""
    inner = indent + "  "
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + f"\n{indent}}}" if items else "{}"
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        return "[\n" + ",\n".join(inner + _dumps(v, inner) for v in value) + f"\n{indent}]"
    return json.dumps(value)


def read_truth(path: str | os.PathLike) -> dict:
    """Load a ground-truth document written by :func:`write_truth` (a dict, arrays as lists).

    Raises :class:`InputError` naming the file (and line:column) when it is missing, not JSON or
    not a ground-truth document.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("ground-truth file not found", where=str(p), hint="ironcal simulate writes NAME.truth.json")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError("not a JSON file (not UTF-8 text)", where=str(p)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not a JSON file ({exc.msg})", where=f"{p}:{exc.lineno}:{exc.colno}") from None
    if not isinstance(doc, dict) or doc.get("format") != "ironcal-simulation-truth":
        raise InputError('not an ironcal ground-truth file (no "format": "ironcal-simulation-truth")', where=str(p))
    return doc
