"""``ironcal upload``: store a calibration in a board running the ironcal firmware, and verify it."""

import argparse
from typing import TextIO

from ironcal.commands import options as O
from ironcal.commands.printing import print_export


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upload",
        help="send a calibration to a board running the ironcal firmware",
        description="Send the calibration with the protocol's $ICSETCAL, read it back with $ICGETCAL and compare "
        "bit for bit (float32), then switch the board to calibrated output ($ICMODE,CAL) and show the "
        "field magnitude it now streams. The board applies calibrated = matrix (v - offset) to its "
        "sensitivity-adjusted magnetometer v in uT, so the calibration must come from a recording in "
        "physical units (ironcal acquire records uT); other physical units are converted.",
        epilog="Example: ironcal fit session.csv -o cal.json && ironcal upload cal.json --port /dev/ttyACM0",
    )
    O.add_calibration(p)
    O.add_port(p, help="serial port of the board")
    p.add_argument("--keep-raw", action="store_true", help="store the calibration but keep streaming raw values")
    p.add_argument(
        "--protocol",
        choices=("ironcal", "motioncal"),
        default="ironcal",
        help="motioncal: send MotionCal's calibration packet and check the board's Cal1:/Cal2: echo",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    if args.protocol == "motioncal":
        return _run_motioncal(args, out)
    import numpy as np

    from ironcal.calibration import Calibration
    from ironcal.serial import protocol as P
    from ironcal.serial.acquire import open_port
    from ironcal.serial.upload import (
        CHECK_SECONDS,
        MISMATCH_FRACTION,
        Conversation,
        calibrated_norms,
        device_values,
        upload,
    )

    cal = Calibration.load(args.calibration)
    values = device_values(cal, args.calibration)
    port = open_port(args.port, args.baud)
    try:
        conv = Conversation(port, args.port)
        hello = upload(conv, values, stream_calibrated=not args.keep_raw)
        print(
            f"uploaded {args.calibration} to {args.port} (firmware {hello.firmware}): offset "
            f"{values[0]:.4g} {values[1]:.4g} {values[2]:.4g} uT, field_norm {values[12]:.4g} uT; "
            f"read back identical",
            file=out,
        )
        frame = cal.extra.get("frame", "the AK8963's axes, as recorded")
        print(f"the board's calibrated output is in: {frame}", file=out)
        if cal.extra.get("horizontal_only"):
            print(
                "warning: a horizontal calibration (level turn): valid only while the board is held level as recorded",
                file=out,
            )
        if args.keep_raw:
            print("the board keeps streaming raw values (send $ICMODE,CAL or upload without --keep-raw)", file=out)
            return 0
        norms = calibrated_norms(conv)
    finally:
        port.close()
    if norms:
        mean = float(np.mean(norms))
        print(
            f"the board now streams calibrated values: |B| = {mean:.2f} +- {np.std(norms):.2f} uT over "
            f"{len(norms)} samples (field_norm {values[12]:.2f} uT)",
            file=out,
        )
        if abs(mean - values[12]) > MISMATCH_FRACTION * values[12]:
            print(
                f"warning: the calibrated |B| is {100 * (mean / values[12] - 1):+.0f} % from field_norm: is this "
                "the calibration of this board, recorded where it is now (away from iron it did not carry)?",
                file=out,
            )
    else:
        print(
            f"the board is in calibrated mode; no sample arrived within {CHECK_SECONDS:g} s (is it streaming? "
            f"send ${P.type_word(P.Command('START'))})",
            file=out,
        )
    return 0


def _run_motioncal(args: argparse.Namespace, out: TextIO) -> int:
    """Send the calibration as MotionCal's packet and confirm it from the board's Cal1:/Cal2: echo."""
    from ironcal.calibration import Calibration
    from ironcal.export import Options, export
    from ironcal.serial import motioncal as mc
    from ironcal.serial.acquire import open_port

    cal = Calibration.load(args.calibration)
    result = export(cal, "motioncal", Options(source=args.calibration))
    assert isinstance(result.content, bytes)  # the motioncal writer makes the binary packet
    values = mc.decode(result.content)
    port = open_port(args.port, args.baud)
    try:
        echoed = mc.upload(port, values, args.port)
    finally:
        port.close()
    print(
        f"uploaded {args.calibration} to {args.port} as MotionCal's packet: offset "
        f"{values.offset[0]:.4g} {values.offset[1]:.4g} {values.offset[2]:.4g} uT, field {values.field:.4g} uT; "
        f"the board echoed it (Cal1/Cal2, within their printed rounding, {echoed.attempts} packet(s) sent)",
        file=out,
    )
    print_export(result, out)
    return 0
