"""``ironcal board-fit``: the board fits its own calibration while it is turned; the host shows the coverage."""

import argparse
from pathlib import Path
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import format_vector
from ironcal.errors import InputError
from ironcal.fit.limits import MIN_SAMPLES


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "board-fit",
        help="let a board running the ironcal firmware fit its own calibration",
        description="Start the on-board fit ($ICFITSTART): the board accumulates the paper's statistics of every "
        "raw sample it streams, in under 1 KB, while a live display shows how much of the sphere of "
        "field directions the samples cover and which way to turn. At --samples, --duration, "
        "--until-coverage or Ctrl-C the fit is ended ($ICFITEND) and the board's result printed, checked "
        "against the host's own fit of the samples that arrived, and written as a calibration file "
        "(-o). With --store it is uploaded to the board and verified, as ironcal upload does.",
        epilog="Example: ironcal board-fit --port /dev/ttyACM0 --until-coverage 90 --field 40.4 -o cal.json --store",
    )
    O.add_port(p, help="serial port of the board (or device-sim's pty)")
    O.add_output(p, required=False, metavar="CAL_JSON", help="write the calibration file here")
    O.add_field_magnitude(
        p,
        help="local field magnitude, uT unless a unit is given (40.4, 40401nT); default: the fitted ellipsoid's radius",
    )
    O.add_stop(p, retry=False)
    p.add_argument(
        "--store",
        action="store_true",
        help="store the result on the board ($ICSETCAL, read back and compared) and stream calibrated",
    )
    p.add_argument("--keep-raw", action="store_true", help="with --store: keep streaming raw values")
    p.add_argument("--record", metavar="CSV", help="also record the fit's samples here (for ironcal fit or report)")
    O.add_display(p)
    p.set_defaults(run=run)


def _limits(args: argparse.Namespace):
    if args.keep_raw and not args.store:
        raise InputError("--keep-raw goes with --store", where="--keep-raw")
    return O.limits_from(args, min_samples=MIN_SAMPLES, why=" (the fit's minimum)")


def _render(fit):
    from ironcal.serial.live import coverage_rows, panel

    p, c = fit.progress, fit.conv.decoder.counts
    elapsed = fit.clock() - p.started
    board = "-" if p.board_count is None else f"{p.board_count} samples in its fit"
    rows = [
        ("port", f"{fit.conv.where}  (firmware {fit.hello.firmware})"),
        ("board", board),
        ("received", f"{p.received} samples in {elapsed:.0f} s"),
        ("lost", f"corrupt lines {c.corrupt}, missing samples {c.missing}"),
        *coverage_rows(fit.tracker, p.coverage_pct, p.hint),
    ]
    last = fit.tracker.last
    return panel("ironcal board-fit: turn the board (Ctrl-C to end the fit)", rows, None if last is None else last[0])


def _collect(fit, out: TextIO, display: bool) -> None:
    from ironcal.serial.acquire import stop_on_signals

    with stop_on_signals(fit):
        if display:
            from rich.console import Console
            from rich.live import Live

            with Live(_render(fit), console=Console(file=out), refresh_per_second=4) as live:
                fit.run(refresh=lambda f: live.update(_render(f)))
        else:
            fit.run()


def _summary(cal, out: TextIO) -> None:
    src, check = cal.extra["source"], cal.extra["host_check"]
    print(
        f"board fit ({cal.method}): {src['n_samples_board']} samples on the board, "
        f"{src['n_samples_received']} received here",
        file=out,
    )
    print(f"offset c [uT]:        {format_vector(cal.offset)}", file=out)
    print("matrix [uT/uT]:", file=out)
    for row in cal.matrix:
        print(f"    {format_vector(row)}", file=out)
    print(f"field norm: {cal.field_norm:.6g} uT ({cal.extra['field']['source']})", file=out)
    for label in ("before", "after"):
        s = cal.residuals[label]
        print(
            f"|B| {label:6s}: mean {s['mean']:.6g} uT, std {s['std']:.4g} uT, spread {s['spread_percent']:.3f} %",
            file=out,
        )
    if check["checked"]:
        worst = max(check["offset_rel"], check["matrix_rel"], check["radius_rel"])
        print(f"host check: fit_paper of the same samples agrees to {worst:.1e} (relative)", file=out)
    else:
        print(f"host check: not made ({check['reason']})", file=out)


def run(args: argparse.Namespace, out: TextIO) -> int:
    import numpy as np

    from ironcal.atomic import check_output_path
    from ironcal.serial.acquire import CsvSink, open_port
    from ironcal.serial.board_fit import BoardFit, calibration_from_fit
    from ironcal.serial.upload import Conversation, device_values, upload

    limits = _limits(args)
    field_ut = args.field
    output = check_output_path(args.output, force=args.force) if args.output else None
    if args.record:
        CsvSink.check(args.record, force=args.force)
        if output is not None and output.resolve() == Path(args.record).resolve():
            raise InputError("-o and --record name the same file", where="--record")
    port = open_port(args.port, args.baud)
    sink = None
    try:
        if args.record:
            sink = CsvSink(args.record, force=args.force, comments=[f"ironcal board-fit from {args.port}"])
        conv = Conversation(port, args.port)
        fit = BoardFit(conv, limits, sink)
        hello = fit.start()
        _collect(fit, out, display=out.isatty() and not args.no_display)
        result = fit.finish()
        samples = np.array(fit.samples).reshape(-1, 3)
        if len(samples) == 0:
            raise InputError("no sample of the fit arrived", where=args.port, hint="check --baud and the cable")
        source = {
            "device": args.port,
            "firmware": hello.firmware,
            "asa": list(hello.asa),
            "stopped_by": fit.progress.stopped_by,
        }
        cal = calibration_from_fit(result, samples, field_ut, source)
        _summary(cal, out)
        if output is not None:
            cal.save(output, force=args.force)
            print(f"wrote {output}", file=out)
            from ironcal.export import export_hint

            print(export_hint(str(output)), file=out)
        if args.store:
            upload(conv, device_values(cal, str(output or "the board's fit")), stream_calibrated=not args.keep_raw)
            print(
                f"stored on the board and read back identical; it streams "
                f"{'raw' if args.keep_raw else 'calibrated'} values",
                file=out,
            )
    finally:
        if sink is not None:
            sink.close()
            if sink.rows:
                print(f"recorded {sink.rows} samples to {sink.path}", file=out)
        port.close()
    if sink is not None and sink.failed is not None:
        raise sink.failed
    return 0
