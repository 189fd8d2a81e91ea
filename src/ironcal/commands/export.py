"""``ironcal export``: write a calibration for an autopilot, a board, a robot or a program, and say what it loses."""

import argparse
import io
import sys
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import print_export
from ironcal.errors import InputError
from ironcal.export.formats import FORMATS


def add_parser(sub: argparse._SubParsersAction) -> None:
    formats = "; ".join(f"{f.name}: {f.summary}" for f in FORMATS.values())
    p = sub.add_parser(
        "export",
        help="write a calibration for ArduPilot, PX4, Betaflight, INAV, Adafruit, MotionCal, C, ROS, JSON, CSV",
        description="Write the calibration in a target's own convention (docs/export.md gives each one's source). "
        "What the target cannot represent is listed with the heading error it costs. Units must map to the "
        f"target's. Formats: {formats}.",
        epilog="Example: ironcal export cal.json --to ardupilot -o compass.param",
    )
    O.add_calibration(p)
    p.add_argument("--to", required=True, metavar="FORMAT", help=f"target: {', '.join(FORMATS)}")
    O.add_output(p, required=False, metavar="FILE", help="write here (default: print text formats)")
    O.add_compass_slot(p)
    p.add_argument(
        "--orient",
        type=int,
        metavar="N",
        help="ArduPilot COMPASS_ORIENT / PX4 CAL_MAGn_ROT value of the compass relative to the calibration's axes",
    )
    p.add_argument("--raw-units", metavar="UNIT", help="what a calibration in counts is really in: uT, nT, mG, G")
    p.add_argument(
        "--counts-per-uT", type=float, metavar="K", help="the sensor's counts per µT (Betaflight, INAV, or counts)"
    )
    p.add_argument("--ignore-ranges", action="store_true", help="write values outside the target's ranges anyway")
    p.add_argument("--frame-id", default="imu", metavar="ID", help="ROS frame_id of the field (default: imu)")
    p.add_argument(
        "--data", metavar="CSV", help="compute the heading cost on this recording (in the calibration's units)"
    )
    O.add_input_format(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.atomic import atomic_write, check_output_path
    from ironcal.calibration import Calibration
    from ironcal.export import Options, export
    from ironcal.export.cost import samples_from

    if args.to not in FORMATS:
        raise InputError(f"unknown export format {args.to!r}", where="--to", hint=f"use one of: {', '.join(FORMATS)}")
    cal = Calibration.load(args.calibration)
    target = (
        check_output_path(args.output, force=args.force, inputs=(args.calibration, args.data)) if args.output else None
    )
    opts = Options(
        raw_units=args.raw_units,
        counts_per_uT=args.counts_per_uT,
        instance=args.instance,
        orient=args.orient,
        ignore_ranges=args.ignore_ranges,
        frame_id=args.frame_id,
        samples=None if args.data is None else samples_from(cal, O.read_input(args, args.data)),
        source=args.calibration,
    )
    result = export(cal, args.to, opts)
    if target is None:
        if isinstance(result.content, bytes):  # result.binary, spelled so that the type narrows
            raise InputError(f"{args.to} is a binary file", where="--to", hint="give -o FILE")
        out.write(result.content)
        marker = FORMATS[args.to].comment
        if marker is None:
            print_export(result, sys.stderr)
        else:  # the report as comment lines of the format, so that the whole output can be pasted
            text = io.StringIO()
            print_export(result, text)
            out.write("".join(f"{marker} {line}\n" for line in text.getvalue().splitlines()))
        return 0
    with atomic_write(target, "wb" if result.binary else "w") as f:
        f.write(result.content)
    print(f"wrote {target}: {FORMATS[args.to].summary}", file=out)
    print_export(result, out)
    return 0
