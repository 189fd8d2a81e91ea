"""``ironcal demo``: the paper's experiment on built-in data, end to end.

Simulates the paper's AK8963 (true calibration = eqs. 17-18) turned through every direction and held
still, fits it with the paper's method, applies the calibration, prints the result beside the paper's
U and c, and writes the report of the run.
"""

import argparse
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import format_vector, print_summary
from ironcal.errors import InputError

OUTPUTS = ("sim.csv", "sim.truth.json", "still.csv", "cal.json", "calibrated.csv", "report")
#: Length of the still recording: 30 s at the AK8963's 100 Hz.
STILL_SAMPLES = 3000


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run the paper's calibration on simulated data",
        description="Simulate the paper's AK8963 (7000 samples over the whole sphere, 16-bit, "
        "0.4 uT noise), fit it with the paper's method, apply the calibration and "
        "compare with the paper's U and c (eqs. 17-18).",
    )
    O.add_output_dir(p, default="ironcal-demo", help="folder for the demo's files (default: ironcal-demo)")
    p.add_argument(
        "--samples", type=O.positive_int, default=7000, metavar="N", help="number of samples (default: 7000)"
    )
    p.add_argument("--seed", type=O.seed, default=1, metavar="N", help="random seed (default: 1)")
    O.add_force(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.fit.limits import MIN_SAMPLES
    from ironcal.pipeline import calibrate
    from ironcal.recording import write_recording
    from ironcal.report import write_report
    from ironcal.sim import Motion, paper_sensor, simulate, write_truth
    from ironcal.sim.presets import PAPER_C_UT, compare_with_paper

    if not MIN_SAMPLES <= args.samples <= 10_000_000:
        raise InputError(f"the number of samples must be between {MIN_SAMPLES} and 10,000,000", where="--samples")
    folder = Path(args.output_dir)
    if folder.exists() and not folder.is_dir():
        raise InputError("is a file, not a folder", where=str(folder))
    existing = [name for name in OUTPUTS if (folder / name).exists()]
    if existing and not args.force:
        raise InputError(
            f"the folder already holds {', '.join(existing)}",
            where=str(folder),
            hint="pass --force to replace them, or choose another --output-dir",
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot make the folder: {exc.strerror}", where=str(folder)) from None

    rec, truth = simulate(paper_sensor(), Motion("sphere"), n_samples=args.samples, seed=args.seed)
    write_recording(folder / "sim.csv", rec, force=True)
    write_truth(folder / "sim.truth.json", truth, force=True)
    still, _ = simulate(paper_sensor(), Motion("static"), n_samples=STILL_SAMPLES, seed=args.seed + 1)
    write_recording(folder / "still.csv", still, force=True)
    print(f"simulated {len(rec)} samples of the paper's AK8963 (seed {args.seed}) -> {folder / 'sim.csv'}", file=out)
    print(f"and {len(still)} samples held still -> {folder / 'still.csv'}", file=out)

    cal = calibrate(replace(rec, source=str(folder / "sim.csv")), method="paper", field_ut=truth.field_norm_uT)
    cal.save(folder / "cal.json", force=True)
    write_recording(folder / "calibrated.csv", replace(rec, mag=cal.apply(rec), mag_units="uT"), force=True)
    print(f"\nironcal fit {folder / 'sim.csv'} --method paper --field {truth.field_norm_uT:.3f}", file=out)
    print_summary(cal, out)

    paper = compare_with_paper(cal, truth)
    print("\ncompared with the paper (eqs. 17-18):", file=out)
    print(f"  max |U - U_paper| = {paper.u_max_diff_per_uT:.2e} 1/uT", file=out)
    print(f"  max |c - c_paper| = {paper.c_max_diff_uT:.3f} uT", file=out)
    print(f"  c fitted [uT]:  {format_vector(cal.offset, '{:9.4f}')}", file=out)
    print(f"  c paper  [uT]:  {format_vector(PAPER_C_UT, '{:9.4f}')}", file=out)
    print(
        f"  field error on the noise-free readings: RMS {paper.field_rms_error_uT:.3f} uT "
        "(after the best rotation: a magnetometer-only fit cannot see it)",
        file=out,
    )
    page = write_report(rec, cal, folder / "report", static=still, truth=truth, force=True)
    print(f"\nwrote {', '.join(str(folder / name) for name in OUTPUTS[:-1])}", file=out)
    print(f"report: {page}", file=out)
    return 0
