"""``ironcal fit``: fit a calibration to a recording and write the calibration file."""

import argparse
import json
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import print_notes, print_reference, print_summary


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit",
        help="fit a calibration to a recording",
        description="Fit a magnetometer calibration to the samples of a CSV recording. "
        "Exit code 3 (with the reason and what to do) when the data cannot "
        "support the calibration.",
    )
    O.add_input(p)
    O.add_output(p, required=False, metavar="CAL_JSON", help="write the calibration file here")
    O.add_fit(p)
    O.add_json(p, "the calibration file instead of the summary")
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.pipeline import calibrate

    rec = O.read_input(args)
    cal = calibrate(rec, accel=O.accel_from(args, rec), options=O.fit_options_from(args))
    if args.output:
        cal.save(args.output, force=args.force, inputs=(args.input, args.accel))
    if args.json:
        json.dump(cal.to_dict(), out, indent=2)
        out.write("\n")
        return 0
    print_notes(rec, out)
    print_summary(cal, out)
    print_reference(cal, out)
    if args.output:
        from ironcal.export import export_hint

        print(f"wrote {args.output}", file=out)
        print(export_hint(args.output), file=out)
    return 0
