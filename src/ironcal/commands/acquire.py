"""``ironcal acquire``: record a magnetometer from a serial port into a CSV, with live coverage feedback."""

import argparse
import contextlib
from typing import TextIO

from ironcal.commands import options as O
from ironcal.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "acquire",
        help="record from a serial port, with a live coverage display",
        description="Read samples from a serial port and write them to a CSV recording as they arrive (raw values "
        "with a units header; synced to disk every second, so an interrupted run leaves a valid file). "
        "While recording, a live display shows the rate, lost and corrupt lines, how much of the sphere "
        "of field directions is covered, a map of the empty cells and which way to turn next. Stops at "
        "--samples, --duration, --until-coverage or Ctrl-C. A lost port is retried for --retry seconds.",
        epilog="Formats: ironcal (docs/protocol.md: the ironcal firmware or device-sim), motioncal "
        "(Raw:ax,ay,az,gx,gy,gz,mx,my,mz with 0.1 uT magnetometer counts), plain (3, 6 or 9 numbers a line; "
        "3 are mx,my,mz, otherwise name them with --columns; give --units). "
        "Example: ironcal acquire --port /dev/ttyACM0 --until-coverage 90 -o session.csv",
    )
    O.add_port(p)
    O.add_output(p, metavar="CSV", help="recording to write")
    O.add_line_format(p)
    O.add_stop(p)
    O.add_display(p)
    p.set_defaults(run=run)


def _summary(recorder, out: TextIO) -> None:
    s, c, sink = recorder.status, recorder.decoder.counts, recorder.sink
    elapsed = recorder.clock() - s.started
    if sink.rows:
        print(
            f"saved {sink.rows} samples to {sink.path} ({recorder.decoder.format} format, "
            f"{elapsed:.1f} s; stopped: {s.stopped_by})",
            file=out,
        )
    else:
        print(f"no samples arrived in {elapsed:.1f} s: nothing saved (stopped: {s.stopped_by})", file=out)
    print(
        f"  lines read {c.lines}, corrupt lines {c.corrupt}, missing samples {c.missing} (sequence gaps), garbage bytes "
        f"{c.garbage_bytes}, duplicates {c.duplicates}, device restarts {c.restarts}, text lines {c.text}",
        file=out,
    )
    if c.calibrated:
        print(f"  {c.calibrated} calibrated (ICC) lines were not recorded: recordings hold raw values", file=out)
    if sink.skipped:
        print(f"  {sink.skipped} samples skipped: their sensors differ from the file's columns", file=out)
    if s.coverage_pct is not None:
        print(f"  coverage {s.coverage_pct:.0f} % of {recorder.tracker.cells.n_cells} equal-area cells", file=out)
    if sink.rows:
        print(
            f"next: ironcal fit {sink.path} -o cal.json, then ironcal upload cal.json --port ... for an ironcal board, "
            "or ironcal export cal.json --to FORMAT for an autopilot, a board or a robot (docs/export.md)",
            file=out,
        )


def run(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal.serial.acquire import CsvSink, Recorder, open_port, stop_on_signals
    from ironcal.serial.decoder import StreamDecoder

    limits = O.limits_from(args)
    plain = O.plain_spec_from(args)
    CsvSink.check(args.output, force=args.force)
    port = open_port(args.port, args.baud)
    try:
        sink = CsvSink(
            args.output, force=args.force, comments=[f"ironcal acquire from {args.port} at {args.baud} baud"]
        )
    except BaseException:
        port.close()
        raise
    live = None

    def on_event(text: str) -> None:
        if live is None:
            print(text, file=out, flush=True)

    recorder = Recorder(
        port,
        args.port,
        StreamDecoder(args.format, plain),
        sink,
        limits,
        reopen=lambda path: open_port(path, args.baud),
        on_event=on_event,
    )
    try:
        with stop_on_signals(recorder):
            if out.isatty() and not args.no_display:
                from rich.console import Console
                from rich.live import Live

                from ironcal.serial.live import render

                with Live(render(recorder), console=Console(file=out), refresh_per_second=4, transient=False) as live:
                    recorder.run(refresh=lambda status: live.update(render(recorder)))
                live = None
            else:
                recorder.run()
    finally:  # an interrupt before the run started: the sink (and its temporary) goes too
        sink.close()
        with contextlib.suppress(OSError):
            recorder.port.close()
    _summary(recorder, out)
    if sink.failed is not None:
        raise sink.failed
    if recorder.status.port_lost and not recorder.stop_requested:
        raise InputError(
            f"the port was lost and did not come back within {args.retry:g} s; "
            f"the {sink.rows} samples received are saved in {sink.path}",
            where=args.port,
            hint="check the cable; record the rest into another file and combine them",
        )
    if sink.rows == 0:
        raise InputError(
            "no samples arrived", where=args.port, hint="check --baud and --format, and that the device is sending"
        )
    return 0
