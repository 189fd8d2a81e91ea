"""``ironcal simulate``: write a simulated AK8963/MPU-9250 recording and its ground truth."""

import argparse
import math
from typing import TextIO

import numpy as np

from ironcal.commands import options as O
from ironcal.errors import InputError
from ironcal.sim.constants import (
    AK8963_NOISE_UT,
    DEFAULT_FIELD_NED_UT,
    IMU_AXES,
    MAX_OUTLIER_FRACTION,
    MOTION_KINDS,
    PRESETS,
)

#: Largest --samples: about 3 GB of working memory (some 300 bytes per sample).
MAX_SAMPLES = 10_000_000
#: Largest --fleet.
MAX_FLEET = 1_000_000
#: Units with a planted defect in a fleet, unless --defects says otherwise (and at most a quarter of the fleet).
FLEET_DEFECTS = 4
_MOTION_OPTIONS = {"vertical_axis": "planar", "max_rate": "hand", "hand_accel": "hand"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate a magnetometer recording and its ground truth",
        description="Simulate an AK8963 (with the MPU-9250's accelerometer and gyroscope) in a motion through "
        "a constant field. Writes the CSV recording (magnetometer in ASA-adjusted uT, accel in g, "
        "gyro in deg/s, temp in degC, HOFL flag) and the ground truth beside it (NAME.truth.json): "
        "every error term and the true inverse mapping B = matrix (raw - offset).",
        epilog="sphere, tilt and planar samples are separate still poses: the gyroscope reads its bias and noise "
        "only. --noise sets the magnetometer noise; the accelerometer (0.0025 g) and gyroscope (0.08 deg/s) "
        "noise are fixed. Example: ironcal simulate --preset paper --samples 7000 --seed 1 -o sim.csv",
    )
    O.add_output(p, metavar="CSV", help="recording to write (truth goes beside it); with --fleet, the folder to write")
    p.add_argument(
        "--fleet",
        type=O.positive_int,
        metavar="N",
        help="write N units of one production design instead (unit0001.csv ... and fleet.truth.json into the "
        "folder -o), drawn from its spread of hard iron, soft iron, scale and misalignment, with a few planted "
        "defects (a magnetised part, swapped axes, a dead axis, no motion) that the truth names",
    )
    p.add_argument(
        "--defects",
        type=O.count_int,
        metavar="K",
        help="with --fleet: how many units get a defect, the four kinds in turn (default: 4, at most N/4)",
    )
    p.add_argument(
        "--preset",
        choices=PRESETS,
        help="paper: true calibration = the paper's U and c, eqs. (17)-(18); realistic: a random "
        "AK8963 in a device (hard iron up to 50 uT, scale/soft iron 10-15 %%, a few degrees of "
        "misalignment), drawn from the seed (default: paper; not with --fleet)",
    )
    p.add_argument(
        "--samples", type=O.positive_int, default=7000, metavar="N", help="number of samples (default: 7000)"
    )
    p.add_argument("--seed", type=O.seed, metavar="N", help="random seed (default: a fresh one, printed)")
    p.add_argument(
        "--motion",
        choices=MOTION_KINDS,
        default="sphere",
        help="sphere: still poses uniform over all attitudes; tilt: any heading, roll and pitch "
        "within +-TILT; planar: one axis vertical, heading only; hand: a smooth continuous "
        "rotation path; flight: a multirotor flight (take-off, hovers, legs, turns, climb, landing; "
        "tilts within +-TILT, default 25) with a mounting rotation, a motor field, battery current, "
        "throttle and an EKF attitude with its error, written as qw,qx,qy,qz, lat,lon,alt_m, current "
        "and throttle columns; the field is the WMM's at the flight's place and date (default: sphere)",
    )
    p.add_argument(
        "--tilt",
        type=O.finite_float,
        metavar="DEG",
        help="tilt motion: largest |roll| and |pitch|, 0..90 (default: 30)",
    )
    p.add_argument(
        "--vertical-axis",
        choices=("x", "y", "z", "-x", "-y", "-z"),
        help="planar motion: the body axis pointing down (default: z; write --vertical-axis=-z for a negative axis)",
    )
    p.add_argument(
        "--max-rate",
        type=O.positive_float,
        metavar="DPS",
        help="hand motion: largest angular rate, deg/s (default: 180)",
    )
    p.add_argument(
        "--hand-accel",
        type=O.non_negative_float,
        metavar="G",
        help="hand motion: RMS linear acceleration per axis, g (default: 0)",
    )
    p.add_argument("--rate", type=O.positive_float, default=100.0, metavar="HZ", help="sample rate, Hz (default: 100)")
    p.add_argument(
        "--noise",
        type=O.non_negative_float,
        default=AK8963_NOISE_UT,
        metavar="UT",
        help=f"magnetometer white noise std per axis, uT (default: {AK8963_NOISE_UT})",
    )
    p.add_argument(
        "--bits",
        type=int,
        choices=(14, 16),
        default=16,
        help="AK8963 output: 14-bit (0.6 uT/LSB) or 16-bit (0.15 uT/LSB) (default: 16)",
    )
    p.add_argument(
        "--no-quantize",
        action="store_true",
        help="ideal output: no rounding to LSBs and no clipping (with --noise 0 for exact data)",
    )
    p.add_argument(
        "--outliers",
        type=O.finite_float,
        default=0.0,
        metavar="FRACTION",
        help=f"fraction of samples spiked by +-20..200 uT on random axes, 0..{MAX_OUTLIER_FRACTION} (default: 0)",
    )
    p.add_argument(
        "--field-ned",
        type=O.finite_float,
        nargs=3,
        metavar=("N", "E", "D"),
        default=DEFAULT_FIELD_NED_UT,
        help="local field north, east, down in uT (default: the paper's Table 1 IGRF row, 28.027 -0.493 29.094)",
    )
    p.add_argument(
        "--imu-axes",
        choices=tuple(IMU_AXES),
        default="same",
        help="axes of the accelerometer and gyroscope columns: same as the magnetometer's, or mpu9250 "
        "(the package's layout: x and y swapped, z inverted) (default: same)",
    )
    p.set_defaults(run=run)


def _check(args: argparse.Namespace) -> None:
    """Refuse options that are out of range or do not apply, naming the option."""
    if args.fleet is None and args.defects is not None:
        raise InputError("applies only with --fleet", where="--defects", hint="add --fleet N, or drop --defects")
    if args.fleet is not None and args.preset is not None:
        raise InputError(
            "a fleet has its own production distribution, not a preset",
            where="--preset",
            hint="drop --preset (ironcal.fleet.Production describes the fleet's sensors)",
        )
    if args.fleet is not None and args.fleet > MAX_FLEET:
        raise InputError(f"at most {MAX_FLEET:,} units, not {args.fleet:,}", where="--fleet")
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise InputError(
            f"the number of samples must be between 1 and {MAX_SAMPLES:,}, not {args.samples}", where="--samples"
        )
    if args.seed is not None and args.seed < 0:
        raise InputError(f"the seed must be a non-negative integer, not {args.seed}", where="--seed")
    if args.tilt is not None and args.motion not in ("tilt", "flight"):
        raise InputError(
            f"--tilt applies only to --motion tilt or flight (the motion is {args.motion})",
            where="--tilt",
            hint="drop --tilt, or add --motion tilt",
        )
    for option, kind in _MOTION_OPTIONS.items():
        if getattr(args, option) is not None and args.motion != kind:
            flag = "--" + option.replace("_", "-")
            raise InputError(
                f"{flag} applies only to --motion {kind} (the motion is {args.motion})",
                where=flag,
                hint=f"drop {flag}, or add --motion {kind}",
            )
    checks = [
        ("--tilt", args.tilt, lambda v: 0 <= v <= 90, "between 0 and 90 degrees"),
        ("--max-rate", args.max_rate, lambda v: v > 0, "a positive rate in deg/s"),
        ("--hand-accel", args.hand_accel, lambda v: v >= 0, "an acceleration >= 0 in g"),
        ("--rate", args.rate, lambda v: v > 0, "a positive rate in Hz"),
        ("--noise", args.noise, lambda v: v >= 0, "a standard deviation >= 0 in uT"),
        (
            "--outliers",
            args.outliers,
            lambda v: 0 <= v <= MAX_OUTLIER_FRACTION,
            f"a fraction between 0 and {MAX_OUTLIER_FRACTION}",
        ),
    ]
    for flag, value, ok, what in checks:
        if value is not None and not (math.isfinite(value) and ok(value)):
            raise InputError(f"must be {what}, not {value:g}", where=flag)
    from ironcal.sim import Motion

    if args.motion == "hand" and args.rate <= 2 * Motion().bandwidth_hz:
        raise InputError(
            f"hand motion needs a sample rate above {2 * Motion().bandwidth_hz:g} Hz, not {args.rate:g}", where="--rate"
        )
    field = np.array(args.field_ned)
    if not np.all(np.isfinite(field)) or not np.any(field):
        raise InputError(f"the field must be three finite numbers, not all zero: {args.field_ned}", where="--field-ned")


def flight_vehicle(seed: int):
    """The vehicle of a simulated flight drawn from ``seed`` and the WMM field (3,) µT NED at its place and date."""
    from ironcal.geomag import Place, field_at
    from ironcal.sim.vehicle import random_vehicle

    vehicle = random_vehicle(np.random.default_rng(np.random.SeedSequence([seed, 2])))
    return vehicle, field_at(Place(*vehicle.place), vehicle.date).ned_uT


def _motion(args: argparse.Namespace):
    from ironcal.sim import Motion

    return Motion(
        args.motion,
        **{
            k: v
            for k, v in (
                ("tilt_deg", args.tilt),
                ("vertical_axis", args.vertical_axis),
                ("max_rate_dps", args.max_rate),
                ("linear_accel_g", args.hand_accel),
            )
            if v is not None
        },
    )


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.atomic import check_output_path
    from ironcal.recording import write_recording
    from ironcal.sim import Motion, preset_sensor, simulate, truth_path_for, write_truth
    from ironcal.sim.simulation import fresh_seed

    _check(args)
    if args.fleet is not None:
        return _fleet(args, out)
    csv_path = check_output_path(args.output, force=args.force)
    truth_path = check_output_path(truth_path_for(csv_path), force=args.force)
    motion = _motion(args)
    seed = args.seed if args.seed is not None else fresh_seed()
    field = np.array(args.field_ned, dtype=float)
    vehicle = None
    if args.motion == "flight":
        vehicle, field = flight_vehicle(seed)
        if args.tilt is None:
            motion = Motion("flight", tilt_deg=25.0)
    sensor = preset_sensor(
        args.preset or "paper",
        seed,
        field_norm_uT=float(np.linalg.norm(field)),
        noise_uT=args.noise,
        bits=args.bits,
        quantize=not args.no_quantize,
        imu_axes=args.imu_axes,
    )
    rec, truth = simulate(
        sensor, motion, args.samples, args.rate, field, seed=seed, outliers=args.outliers, vehicle=vehicle
    )
    write_recording(csv_path, rec, force=args.force)
    write_truth(truth_path, truth, force=args.force)

    output = "ideal (not quantised)" if args.no_quantize else f"{args.bits}-bit"
    print(
        f"wrote {csv_path}: {len(rec)} samples at {args.rate:g} Hz, {args.preset or 'paper'} sensor "
        f"(AK8963 {output}, noise {args.noise:g} uT), {motion.kind} motion, seed {seed}",
        file=out,
    )
    print(f"field NED: {field[0]:g} {field[1]:g} {field[2]:g} uT, |F| = {truth.field_norm_uT:.6g} uT", file=out)
    print(f"outliers: {len(truth.outlier_indices)}; overflow (HOFL) samples: {truth.overflow_count}", file=out)
    print(f"wrote {truth_path}: ground truth (error terms, true offset and matrix)", file=out)
    if vehicle is not None:
        print(
            f"flight: mounting {np.degrees(np.linalg.norm(vehicle.mounting_rotvec_rad)):.2f} deg, motor field "
            f"{' '.join(f'{v:.4g}' for v in vehicle.motor_uT_per_A)} uT/A, EKF heading error "
            f"{vehicle.ekf_heading_deg:g} deg; place {vehicle.place[0]}, {vehicle.place[1]}, {vehicle.place[2]:g} m on "
            f"{vehicle.date}: fit with `ironcal fit {csv_path} --date {vehicle.date}`",
            file=out,
        )
    return 0


def _fleet(args: argparse.Namespace, out: TextIO) -> int:
    """--fleet N: the production fleet of :mod:`ironcal.fleet.simulate` and its truth."""
    from ironcal.fleet.simulate import TRUTH_FILE, write_fleet
    from ironcal.sim.simulation import fresh_seed

    seed = args.seed if args.seed is not None else fresh_seed()
    defects = min(FLEET_DEFECTS, args.fleet // 4) if args.defects is None else args.defects
    motion = _motion(args)
    try:
        truth = write_fleet(
            args.output,
            args.fleet,
            force=args.force,
            seed=seed,
            n_samples=args.samples,
            n_defects=defects,
            motion=motion,
            rate_hz=args.rate,
            field_ned_uT=tuple(args.field_ned),
            noise_uT=args.noise,
            bits=args.bits,
            outliers=args.outliers,
        )
    except InputError as exc:
        if exc.param == "n_defects":
            exc.param, exc.where = None, "--defects"
        raise
    print(
        f"wrote {args.fleet} units of {args.samples} samples ({motion.kind} motion, seed {seed}) into {args.output}",
        file=out,
    )
    for kind, units in truth["defects"].items():
        if units:
            print(f"planted {kind.replace('_', ' ')}: {', '.join(units)}", file=out)
    print(f"wrote {args.output}/{TRUTH_FILE}: which units are defective, every unit's true offset and matrix", file=out)
    return 0
