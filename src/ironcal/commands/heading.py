"""``ironcal heading``: roll, pitch, magnetic and true heading per sample, written as CSV."""

import argparse
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import print_notes


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``ironcal heading``."""
    p = sub.add_parser(
        "heading",
        help="tilt-compensated magnetic and true heading per sample",
        description="Calibrate the magnetometer, level it with the accelerometer and write, per sample, roll, "
        "pitch, the magnetic heading and the true heading (magnetic + declination). Conventions: north-east-"
        "down; heading of the sensor's x axis, clockwise from north, 0-360 deg; ZYX Euler angles.",
    )
    O.add_calibration(p)
    O.add_input(p, help="CSV recording with mx my mz (and ax ay az unless --accel is given)")
    O.add_output(p, metavar="CSV", help="per-sample heading file to write")
    O.add_accel_file(p)
    p.add_argument(
        "--axes",
        metavar="MAP",
        help="axis map from magnetometer to accelerometer axes (mpu9250, x=+y,y=+x,z=-z), when the "
        "calibration does not already include one",
    )
    p.add_argument(
        "--declination",
        type=O.angle_deg,
        metavar="DEG",
        help="magnetic declination, degrees, east positive (instead of a place; default: the calibration file's)",
    )
    O.add_place(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    """Compute the headings and write them; print where the declination came from and the checks."""
    from ironcal.heading import headings, write_headings

    rec = O.read_input(args)
    from ironcal.calibration import Calibration

    cal = Calibration.load(args.calibration)
    result = headings(
        cal,
        rec,
        accel=O.accel_from(args, rec),
        declination_deg=args.declination,
        place=O.place_from(args),
        date=args.date,
        field_model=args.field_model,
        axes=args.axes,
    )
    write_headings(
        args.output,
        result,
        rec,
        cal_source=args.calibration,
        force=args.force,
        inputs=(args.input, args.calibration, args.accel),
    )
    print_notes(rec, out)
    print(f"wrote {args.output}: {len(rec)} samples", file=out)
    if result.declination_deg is not None:
        source = {"the calibration file": f"the calibration file ({args.calibration})", "given": "--declination"}.get(
            result.declination_source, result.declination_source
        )
        print(f"declination: {result.declination_deg:.3f} deg east ({source})", file=out)
    else:
        print("declination: not given (--declination or --lat/--lon), so no true heading", file=out)
    if result.n_overflow:
        print(
            f"left out: {result.n_overflow} samples flagged as overflowed (HOFL): their headings and dip are "
            "written as NaN",
            file=out,
        )
    if result.dip is not None:
        print(
            f"dip: {result.dip.mean_deg:.2f} deg, spread {result.dip.spread_deg:.2f} deg over "
            f"{result.dip.n_samples} quasi-static samples (a large spread means a wrong axis map or misalignment)",
            file=out,
        )
    for warning in result.warnings:
        print(f"warning: {warning}", file=out)
    return 0
