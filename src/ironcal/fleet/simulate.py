"""A simulated production fleet: N units of one design, a few of them with a planted defect, and the truth.

Every unit is an AK8963 in the same device, so its errors scatter around the design's nominal values
(:class:`Production`): hard iron from the board's fixed parts plus a few µT from unit to unit, scale
factors and soft iron within a few per cent, misalignment and non-orthogonality within a fraction of a
degree. The planted defects (:data:`DEFECTS`) are what an end-of-line station must catch:

* ``magnetised_part``: a magnetised screw or shield next to the sensor adds 60-150 µT of hard iron per axis;
* ``swapped_axes``: the firmware reads the x and y registers in the wrong order (mx and my swapped in the file);
* ``dead_axis``: a cracked sensor: one magnetometer axis reads 0 µT whatever the field;
* ``no_motion``: the unit was never turned (one attitude held for the whole recording).

:func:`write_fleet` writes ``unit0001.csv`` ... and ``fleet.truth.json`` (which units are defective,
how, and every unit's true offset and matrix). Nothing here fits or flags anything.
"""

import json
import os
import re
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ironcal.atomic import atomic_write
from ironcal.errors import InputError
from ironcal.recording import Recording, write_recording
from ironcal.sim.ak8963 import AK8963
from ironcal.sim.constants import AK8963_NOISE_UT, DEFAULT_FIELD_NED_UT
from ironcal.sim.error_model import (
    ErrorModel,
    misalignment_from_angles,
    non_orthogonality_from_angles,
    soft_iron_from_terms,
)
from ironcal.sim.motion import Motion
from ironcal.sim.sensor import ImuModel, Sensor
from ironcal.sim.simulation import simulate

#: The defects :func:`simulate_fleet` plants, in the order it plants them (then again from the first).
DEFECTS = ("magnetised_part", "swapped_axes", "dead_axis", "no_motion")
#: Extra hard iron of a magnetised part, µT per axis (random sign on each axis).
MAGNETISED_UT = (60.0, 150.0)
TRUTH_FILE = "fleet.truth.json"


@dataclass(frozen=True)
class Production:
    """The design's nominal errors and their unit-to-unit spread (standard deviations, normal draws).

    ``hard_iron_uT`` (3,) nominal hard iron, µT, spread ``hard_iron_spread_uT``; ``scale_spread``
    of the scale factors about 1; ``soft_iron_diagonal`` (3,) nominal soft iron (fractions), spread
    ``soft_iron_spread`` on the diagonal and off it; ``misalignment_deg``, ``non_orthogonality_deg``
    and ``bias_uT`` spreads; ASA bytes uniform in ``asa_range``; accelerometer bias spread ``accel_bias_g``.
    """

    hard_iron_uT: tuple[float, float, float] = (12.0, -25.0, 40.0)
    hard_iron_spread_uT: float = 4.0
    scale_spread: float = 0.02
    soft_iron_diagonal: tuple[float, float, float] = (0.05, -0.03, 0.02)
    soft_iron_spread: float = 0.01
    misalignment_deg: float = 0.5
    non_orthogonality_deg: float = 0.3
    bias_uT: float = 0.5
    asa_range: tuple[int, int] = (165, 185)
    accel_bias_g: float = 0.005

    def sensor(self, rng: np.random.Generator, *, noise_uT: float, bits: int, extra_hard_iron_uT=None) -> Sensor:
        """One unit drawn from the distribution (``extra_hard_iron_uT`` (3,) µT adds to its hard iron)."""
        hard = np.array(self.hard_iron_uT) + rng.normal(0.0, self.hard_iron_spread_uT, 3)
        if extra_hard_iron_uT is not None:
            hard = hard + np.asarray(extra_hard_iron_uT, dtype=float)
        mag = ErrorModel(
            non_orthogonality=non_orthogonality_from_angles(
                *np.radians(rng.normal(0.0, self.non_orthogonality_deg, 3))
            ),
            scale_factors=1.0 + rng.normal(0.0, self.scale_spread, 3),
            misalignment=misalignment_from_angles(np.radians(rng.normal(0.0, self.misalignment_deg, 3))),
            soft_iron=soft_iron_from_terms(
                np.array(self.soft_iron_diagonal) + rng.normal(0.0, self.soft_iron_spread, 3),
                rng.normal(0.0, self.soft_iron_spread, 3),
            ),
            hard_iron_uT=hard,
            bias_uT=rng.normal(0.0, self.bias_uT, 3),
            noise_uT=noise_uT,
        )
        low, high = self.asa_range
        adc = AK8963(bits=bits, asa=rng.integers(low, high + 1, 3))
        imu = ImuModel(accel_bias_g=rng.normal(0.0, self.accel_bias_g, 3), gyro_bias_dps=rng.normal(0.0, 0.5, 3))
        return Sensor(mag=mag, adc=adc, imu=imu, name="production")


@dataclass(frozen=True)
class Unit:
    """One simulated unit: ``device_id``, its ``recording``, the planted ``defect`` (None: a good unit)
    with its ``detail``, the true ``offset_uT`` (3,) and ``matrix`` (3, 3) of the raw readings as
    written, and the unit's ``seed``."""

    device_id: str
    recording: Recording
    defect: str | None
    detail: str
    offset_uT: np.ndarray
    matrix: np.ndarray
    seed: int

    def truth(self, file: str) -> dict:
        return {
            "device_id": self.device_id,
            "file": file,
            "defect": self.defect,
            "detail": self.detail,
            "offset_uT": self.offset_uT.tolist(),
            "matrix": self.matrix.tolist(),
            "seed": self.seed,
        }


def defect_plan(n_units: int, n_defects: int, seed: int) -> dict[int, str]:
    """Which units (0-based) get which defect: ``n_defects`` distinct units drawn from ``seed``, the
    kinds of :data:`DEFECTS` in turn."""
    if not 0 <= n_defects <= n_units // 4:
        raise InputError(
            f"{n_defects} defects in a fleet of {n_units}: at most a quarter of the fleet ({n_units // 4}) "
            "can be defective, so that the good units are the family",
            param="n_defects",
        )
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xDEFEC7]))
    picked = rng.choice(n_units, size=n_defects, replace=False)
    return {int(i): DEFECTS[k % len(DEFECTS)] for k, i in enumerate(picked)}


def simulate_fleet(
    n_units: int,
    *,
    seed: int,
    n_samples: int = 3000,
    n_defects: int = 4,
    motion: Motion | str = "sphere",
    rate_hz: float = 100.0,
    field_ned_uT=DEFAULT_FIELD_NED_UT,
    noise_uT: float = AK8963_NOISE_UT,
    bits: int = 16,
    outliers: float = 0.0,
    production: Production | None = None,
) -> Iterator[Unit]:
    """The fleet's units one by one, each from its own seed stream of ``seed`` (so a good unit k is the
    same whatever ``n_units``); see the module docstring for the defects."""
    production = production or Production()
    motion = Motion(motion) if isinstance(motion, str) else motion
    plan = defect_plan(n_units, n_defects, seed)
    width = _id_width(n_units)
    for k in range(n_units):
        unit_seed = int(np.random.SeedSequence([seed, k]).generate_state(1, np.uint64)[0] >> 1)
        rng = np.random.default_rng(unit_seed)
        defect = plan.get(k)
        extra = None
        if defect == "magnetised_part":
            extra = rng.choice([-1.0, 1.0], 3) * rng.uniform(*MAGNETISED_UT, 3)
        sensor = production.sensor(rng, noise_uT=noise_uT, bits=bits, extra_hard_iron_uT=extra)
        unit_motion = Motion("static") if defect == "no_motion" else motion
        rec, truth = simulate(sensor, unit_motion, n_samples, rate_hz, field_ned_uT, seed=unit_seed, outliers=outliers)
        offset, matrix = truth.offset_uT, truth.matrix
        detail = ""
        if defect == "magnetised_part":
            assert extra is not None  # drawn above for this defect
            detail = f"extra hard iron {np.round(extra, 1).tolist()} uT"
        elif defect == "swapped_axes":
            swap = [1, 0, 2]
            rec = replace(rec, mag=rec.mag[:, swap])
            offset, matrix = offset[swap], matrix[:, swap]
            detail = "mx and my swapped in the recording"
        elif defect == "dead_axis":
            axis = int(rng.integers(0, 3))
            mag = rec.mag.copy()
            mag[:, axis] = 0.0
            rec = replace(rec, mag=mag)
            detail = f"m{'xyz'[axis]} reads 0 uT"
        elif defect == "no_motion":
            detail = "one attitude held for the whole recording"
        device_id = f"unit{k + 1:0{width}d}"
        rec = replace(rec, source=f"ironcal simulate --fleet (unit {device_id}, seed {unit_seed})")
        yield Unit(device_id, rec, defect, detail, offset, matrix, unit_seed)


def _id_width(n_units: int) -> int:
    """Digits of the units' numbers in their device ids (unit0001 ...)."""
    return max(4, len(str(n_units)))


def write_fleet(folder: str | os.PathLike, n_units: int, *, force: bool = False, **kwargs) -> dict:
    """Write the fleet of :func:`simulate_fleet` (same keywords) into ``folder`` (created; an existing
    non-empty folder only with ``force``): ``unitNNNN.csv`` and :data:`TRUTH_FILE`. Returns the truth."""
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", where=str(out), hint="with --fleet, -o names a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError("the folder is not empty", where=str(out), hint="pass --force to write into it anyway")
    if not out.parent.is_dir():
        raise InputError("the output folder's parent does not exist", where=str(out.parent))
    if out.is_dir():
        width = _id_width(n_units)
        written = {f"unit{k + 1:0{width}d}.csv" for k in range(n_units)}
        stale = sorted(
            f.name for f in out.glob("unit*.csv") if re.fullmatch(r"unit\d+\.csv", f.name) and f.name not in written
        )
        if stale:
            raise InputError(
                f"the folder holds {len(stale)} unit recording(s) that a fleet of {n_units} would not replace "
                f"({', '.join(stale[:3])}{', ...' if len(stale) > 3 else ''}), and its {TRUTH_FILE} would not "
                "describe them",
                where=str(out),
                hint="write the fleet into an empty folder, or remove those files first",
            )
    out.mkdir(exist_ok=True)
    production = kwargs.get("production") or Production()
    units = []
    for unit in simulate_fleet(n_units, **{**kwargs, "production": production}):
        name = f"{unit.device_id}.csv"
        write_recording(out / name, unit.recording, force=force)
        units.append(unit.truth(name))
    motion = kwargs.get("motion", "sphere")
    truth = {
        "format": "ironcal-fleet-truth",
        "version": 1,
        "seed": kwargs["seed"],
        "n_units": n_units,
        "n_samples": kwargs.get("n_samples", 3000),
        "motion": (Motion(motion) if isinstance(motion, str) else motion).to_dict(),
        "field_ned_uT": list(kwargs.get("field_ned_uT", DEFAULT_FIELD_NED_UT)),
        "production": asdict(production),
        "defects": {d: [u["device_id"] for u in units if u["defect"] == d] for d in DEFECTS},
        "equation": "B_body_uT = matrix @ (raw_uT - offset_uT), raw as written in the file",
        "units": units,
    }
    with atomic_write(out / TRUTH_FILE) as f:
        json.dump(truth, f, indent=1)
        f.write("\n")
    return truth
