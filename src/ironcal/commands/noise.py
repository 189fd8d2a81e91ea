"""``ironcal noise``: the noise of a sensor held still, its Allan deviation and a recommended filter."""

import argparse
import json
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import print_notes
from ironcal.errors import InputError
from ironcal.noise import DEFAULT_MOTION_BANDWIDTH_HZ


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "noise",
        help="noise of a still recording: per-axis std, Allan deviation, recommended filter",
        description="Static analysis of a recording of the sensor held still: per-axis mean and "
        "standard deviation (recording units and LSB), the Allan deviation with the "
        "white-noise density and bias instability read off it, and the low-pass filter "
        "that suits the sample rate and the noise, with its measured effect.",
    )
    O.add_input(p, help="CSV recording of the sensor held still")
    p.add_argument(
        "--rate", type=O.positive_float, metavar="HZ", help="sample rate, for a recording without a time column"
    )
    p.add_argument(
        "--step",
        type=O.positive_float,
        metavar="S",
        help="quantisation step (one LSB) in the recording's units (default: read off the data)",
    )
    p.add_argument(
        "--bandwidth",
        type=O.positive_float,
        default=DEFAULT_MOTION_BANDWIDTH_HZ,
        metavar="HZ",
        help=f"highest motion frequency the filter must keep (default {DEFAULT_MOTION_BANDWIDTH_HZ:g} Hz)",
    )
    p.add_argument(
        "--cal",
        metavar="CAL_JSON",
        help="also give the noise of the calibrated samples, in the calibration's output units (uT)",
    )
    O.add_json(p, "the analysis")
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.calibration import Calibration
    from ironcal.filtering import design_lowpass, recording_rate_hz, timing_irregularity
    from ironcal.noise import recommend_filter, static_noise

    rec = O.read_input(args)
    rate = recording_rate_hz(rec, args.rate)
    if len(rec) < 16:
        raise InputError(f"{len(rec)} samples are too few for a noise analysis (need at least 16)", where=rec.source)
    noise = static_noise(rec.mag, rate, rec.mag_units, step=args.step, where=args.input, line_numbers=rec.line_numbers)
    rec_filter = recommend_filter(noise, args.bandwidth)
    if rec_filter["cutoff_hz"] is not None:
        lp = design_lowpass(rec_filter["cutoff_hz"], rate)
        if len(rec) >= lp.min_samples:
            rec_filter["measured_std_after"] = lp.apply(rec.mag).std(axis=0).tolist()
    irregular = timing_irregularity(rec.t)
    calibrated = None
    if args.cal:
        cal = Calibration.load(args.cal)
        calibrated = static_noise(cal.apply(rec), rate, cal.output_units, where=args.input)
    if args.json:
        doc = {
            "source": rec.source,
            "noise": noise.to_dict(),
            "recommended_filter": rec_filter,
            "timing_irregularity": irregular,
        }
        if calibrated is not None:
            doc["noise_calibrated"] = calibrated.to_dict()
        json.dump(doc, out, indent=2, allow_nan=False)
        out.write("\n")
        return 0
    print_notes(rec, out)
    print_noise(noise, rec_filter, irregular, out)
    if calibrated is not None:
        u = calibrated.units
        print(
            f"calibrated ({args.cal}): std [{u}] "
            + ", ".join(f"{a.std:.4g}" for a in calibrated.axes)
            + f"; white noise [{u}/√Hz] "
            + ", ".join(f"{a.white_density:.4g}" for a in calibrated.axes),
            file=out,
        )
    return 0


def print_noise(noise, rec_filter: dict, irregular: float, out: TextIO) -> None:
    """The static analysis as a table for the terminal."""
    from ironcal.noise import not_still_message

    u = noise.units
    step = "unknown" if noise.step is None else ", ".join(f"{s:.4g}" for s in noise.step) + f" {u}"
    print(
        f"{noise.n_samples} samples, {noise.n_samples / noise.rate_hz:.4g} s at {noise.rate_hz:.4g} Hz; "
        f"quantisation step {step} ({noise.step_source})",
        file=out,
    )
    if irregular > 0.05:
        print(
            f"warning: {100 * irregular:.0f} % of the sample intervals are more than 50 % off the median; "
            "the Allan deviation and the filter assume the mean rate",
            file=out,
        )
    moving = not_still_message(noise)
    if moving:
        print(f"warning: {moving}", file=out)
    ut = noise.ut_per_unit if u != "uT" else None  # a column in uT too when the units convert
    print(
        f"axis  {'mean [' + u + ']':>14} {'std [' + u + ']':>12}"
        + (f" {'std [uT]':>10}" if ut else "")
        + f" {'std [LSB]':>10} {'white [' + u + '/√Hz]':>18} {'bias instability [' + u + ']':>30}",
        file=out,
    )
    for a in noise.axes:
        lsb = "-" if a.std_lsb is None else f"{a.std_lsb:.3g}"
        bias = f"{'' if a.bias_resolved else '<= '}{a.bias_instability:.3g} at {a.bias_tau_s:.3g} s"
        print(
            f"{a.axis:<5} {a.mean:14.6g} {a.std:12.4g}"
            + (f" {a.std * ut:10.4g}" if ut else "")
            + f" {lsb:>10} {a.white_density:18.4g} {bias:>30}",
            file=out,
        )
    print(f"|B|: mean {noise.norm['mean']:.6g} {u}, std {noise.norm['std']:.4g} {u}", file=out)
    if rec_filter["cutoff_hz"] is None:
        print(f"recommended filter: none ({rec_filter['reason']})", file=out)
        return
    print(
        f"recommended filter: zero-phase Butterworth low-pass, cutoff {rec_filter['cutoff_hz']:g} Hz "
        f"({rec_filter['reason']}): ironcal filter --cutoff {rec_filter['cutoff_hz']:g}",
        file=out,
    )
    predicted = ", ".join(f"{v:.3g}" for v in rec_filter["predicted_white_std"])
    print(f"  std after, predicted for the white noise: {predicted} {u}", file=out)
    if "measured_std_after" in rec_filter:
        measured = ", ".join(f"{v:.3g}" for v in rec_filter["measured_std_after"])
        print(f"  std after, measured on this recording:   {measured} {u}", file=out)
