"""The options the commands share, each declared once: its flag, the parser of its value and its help.

A command calls the ``add_*`` functions for the groups it needs and the matching ``*_from`` function
to turn the parsed values into library objects (a :class:`~ironcal.recording.Recording`, a
:class:`~ironcal.pipeline.FitOptions`, a :class:`~ironcal.geomag.Place`, serial
:class:`~ironcal.serial.acquire.Limits`). Values are parsed by their argparse ``type``, so a value that
cannot be read is a usage error (exit 2) that names the option; the library checks ranges and names the
parameter, which :mod:`ironcal.cli` prints as the option (see :data:`ironcal.errors.PARAM_FLAGS`).

This module imports nothing heavy: the parser of ``ironcal --help`` is built from it.
"""

import argparse
import math

from ironcal.errors import InputError

# ---------------------------------------------------------------- value parsers (argparse types)


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def finite_float(text: str) -> float:
    """A finite number (no NaN or infinity)."""
    return _float(text)


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not positive")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} is negative")
    return value


def probability(text: str) -> float:
    """A probability, 0 to 1."""
    value = _float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} is not a probability between 0 and 1")
    return value


def percentage(text: str) -> float:
    """A percentage in (0, 100]."""
    value = _float(text)
    if not 0.0 < value <= 100.0:
        raise argparse.ArgumentTypeError(f"{text} is not a percentage in (0, 100]")
    return value


def positive_int(text: str) -> int:
    """A whole number >= 1."""
    return _whole(text, 1, "is not at least 1")


def count_int(text: str) -> int:
    """A whole number >= 0."""
    return _whole(text, 0, "is negative")


def _whole(text: str, least: int, below: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{text} {below}")
    return value


def seed(text: str) -> int:
    """A random seed: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, not {text}")
    return value


def angle_deg(text: str) -> float:
    """An angle in degrees: ``46.06``, ``46.06deg`` or ``46.06°``."""
    stripped = text.strip().removesuffix("deg").removesuffix("°").strip()
    try:
        return _float(stripped)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"cannot read {text!r} as an angle in degrees (e.g. 46.06)") from None


def field_magnitude(text: str) -> float:
    """A field magnitude in µT: ``40.4``, ``40.4uT``, ``40401nT``, ``0.404G``."""
    from ironcal.units import parse_field_ut

    try:
        return parse_field_ut(text, where=None)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


#: The speeds a UART is set to: 300 baud to 12 Mbaud.
BAUD_RANGE = (300, 12_000_000)


def baud_rate(text: str) -> int:
    """A serial speed in bits per second (:data:`BAUD_RANGE`)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of bits per second") from None
    if not BAUD_RANGE[0] <= value <= BAUD_RANGE[1]:
        raise argparse.ArgumentTypeError(f"{value} is not a serial speed ({BAUD_RANGE[0]} to {BAUD_RANGE[1]:,})")
    return value


def time_window(text: str) -> tuple[str | None, str | None]:
    """``FROM:TO`` in seconds (either may be empty), or ``armed`` / ``flying``."""
    word = text.strip().lower()
    if word in ("armed", "flying"):
        return word, word
    start, sep, end = word.partition(":")
    if not sep or not (start or end):
        raise argparse.ArgumentTypeError(f"{text!r} is not FROM:TO in seconds (120:300, 120:, :300), armed or flying")
    for part in (start, end):
        if part:
            _float(part)
    return start or None, end or None


def port_number(text: str) -> int:
    """A TCP port: 0 (any free port) to 65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a TCP port (0 to 65535)")
    return value


def column_names(text: str) -> list[str]:
    """Comma-separated column names: ``ax,ay,az,mx,my,mz``."""
    names = [c.strip() for c in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"{text!r} has an empty column name")
    return names


# ---------------------------------------------------------------- recordings in


def add_input(
    p: argparse.ArgumentParser, help: str = "CSV recording (see the README for the columns) or flight log"
) -> None:
    """The recording to read (positional ``input``) and how to read it."""
    p.add_argument("input", help=help)
    add_input_format(p)
    add_log_window(p)


def add_input_format(p: argparse.ArgumentParser) -> None:
    """--units, --accel-units, --columns: how to read a recording (or plain serial lines)."""
    g = p.add_argument_group("reading the recording")
    g.add_argument(
        "--units",
        metavar="UNIT",
        help="units of the magnetometer columns: uT, nT, G, mG or counts (default: what the file declares, else counts)",
    )
    g.add_argument(
        "--accel-units", metavar="UNIT", help="units of the accelerometer columns: g, m/s2, mg or counts (default: g)"
    )
    g.add_argument(
        "--columns",
        type=column_names,
        metavar="NAMES",
        help="comma-separated names of the columns of a file without a header, e.g. ax,ay,az,mx,my,mz "
        "(by default they are decided from the data, and said)",
    )


def add_log_window(p: argparse.ArgumentParser) -> None:
    """--instance, --from, --to: which magnetometer of a flight log, and which part of the recording."""
    g = p.add_argument_group(
        "flight logs",
        "PX4 ULog, ArduPilot DataFlash (.bin/.log) and MAVLink .tlog files are recognised by their first bytes "
        "(pip install 'ironcal[logs]'); docs/logs.md",
    )
    add_instance(g, help="magnetometer instance of a flight log (default: the autopilot's primary)")
    g.add_argument(
        "--window",
        type=time_window,
        metavar="FROM:TO",
        help="the samples to use: seconds from the start (120:300, 120:, :300; a CSV's t column), or armed or "
        "flying (from the start of the first such period of the log to the end of the last)",
    )


def add_instance(p, help: str) -> None:
    """--instance N: which compass of an autopilot (a log's magnetometer instance, an export's slot)."""
    p.add_argument("--instance", type=int, metavar="N", help=help)


def read_input(args: argparse.Namespace, path: str | None = None):
    """Read ``path`` (default: the positional ``input``) with the options of :func:`add_input_format` and,
    for the positional input, :func:`add_log_window`."""
    from ironcal.allocator import keep_freed_memory
    from ironcal.recording import read_recording

    keep_freed_memory()  # before the arrays of the reading and the work: reused, not faulted in again
    window = {}
    if path is None and hasattr(args, "window"):
        time_from, time_to = args.window or (None, None)
        window = {"instance": args.instance, "time_from": time_from, "time_to": time_to}
    return read_recording(
        path or args.input, mag_units=args.units, accel_units=args.accel_units, columns=args.columns, **window
    )


def add_accel_file(p: argparse._ActionsContainer) -> None:
    """--accel FILE (on a parser or an argument group): the accelerometer of the same run in a second file."""
    p.add_argument(
        "--accel",
        metavar="FILE",
        help="the accelerometer samples of the same run in a second file, one row per magnetometer row "
        "(ax ay az columns, or its first three columns when it has no header)",
    )


def accel_from(args: argparse.Namespace, rec):
    """The specific force (N, 3) of --accel, or None when it is not given."""
    from ironcal.recording import read_accelerometer

    return None if args.accel is None else read_accelerometer(args.accel, len(rec), accel_units=args.accel_units)


# ---------------------------------------------------------------- calibration files and outputs


def add_calibration(p: argparse.ArgumentParser) -> None:
    """The calibration file: the first positional argument of every command that needs one."""
    p.add_argument("calibration", metavar="CAL", help="calibration file (JSON) written by `ironcal fit`")


def add_output(
    p: argparse.ArgumentParser, *, required: bool = True, metavar: str = "CSV", help: str = "file to write"
) -> None:
    """-o/--output and --force (an existing output is replaced only with --force; an input never is)."""
    p.add_argument("-o", "--output", required=required, metavar=metavar, help=help)
    add_force(p)


def add_output_dir(p: argparse.ArgumentParser, *, default: str, help: str) -> None:
    """--output-dir DIR: the folder a command writes its files into (the command chooses their names)."""
    p.add_argument("--output-dir", default=default, metavar="DIR", help=help)


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="replace existing output files")


def add_json(p: argparse.ArgumentParser, what: str = "the result") -> None:
    p.add_argument("--json", action="store_true", help=f"print {what} as JSON")


def add_compass_slot(p: argparse.ArgumentParser) -> None:
    """--instance for export and import: an autopilot's compass slot (the log readers' --instance names the
    same thing, the autopilot's compass number)."""
    add_instance(p, help="compass slot: ArduPilot 1-3 (default 1), PX4 0-3 (0)")


# ---------------------------------------------------------------- the local field


def add_place(p: argparse.ArgumentParser, *, required: bool = False) -> None:
    """--lat, --lon, --alt, --date, --field-model: a place and date for the field model."""
    g = p.add_argument_group(
        "the local field from a model",
        "F, I and D from the World Magnetic Model (or IGRF) at a place and date (north-east-down)",
    )
    g.add_argument(
        "--lat", type=finite_float, required=required, metavar="DEG", help="geodetic latitude, degrees, north positive"
    )
    g.add_argument(
        "--lon",
        type=finite_float,
        required=required,
        metavar="DEG",
        help="longitude, degrees, east positive (-180..180; 180..360 is also accepted)",
    )
    g.add_argument(
        "--alt",
        default="0m",
        metavar="HEIGHT",
        help="height above the WGS-84 ellipsoid with a unit: 75m, 75km, 250ft (default 0m; "
        "below the ellipsoid write --alt=-20m)",
    )
    g.add_argument(
        "--date", metavar="DATE", help="ISO YYYY-MM-DD or decimal year such as 2022.30 (default: today, UTC)"
    )
    g.add_argument(
        "--field-model",
        default="wmm",
        metavar="MODEL",
        help="wmm (the WMM valid at the date), wmm2010 ... wmm2025, wmmhr2025, "
        "igrf (newest IGRF), igrf13, igrf14 (IGRF needs: pip install 'ironcal[igrf]')",
    )


def place_from(args: argparse.Namespace):
    """The :class:`~ironcal.geomag.Place` of --lat/--lon/--alt (None when neither is given)."""
    if args.lat is None and args.lon is None:
        return None
    if args.lat is None or args.lon is None:
        raise InputError(
            "a place needs both --lat and --lon",
            where="--lon" if args.lon is None else "--lat",
            hint="give both, for example --lat 33.97 --lon -6.89",
        )
    from ironcal.geomag import Place, parse_altitude

    return Place(args.lat, args.lon, parse_altitude(args.alt, where="--alt"))


def add_inclination(p: argparse.ArgumentParser, help: str | None = None) -> None:
    p.add_argument(
        "--inclination",
        type=angle_deg,
        metavar="DEG",
        help=help or "local field inclination, degrees, positive down (e.g. 46.06); wins over the field model's",
    )


def add_field_magnitude(p: argparse.ArgumentParser, help: str | None = None) -> None:
    p.add_argument(
        "--field",
        type=field_magnitude,
        metavar="F",
        help=help
        or "local field magnitude, µT unless a unit is given (40.4, 40401nT); the calibrated output is then in µT",
    )


# ---------------------------------------------------------------- fitting


def add_fit(p: argparse.ArgumentParser, *, accel_file: bool = True) -> None:
    """Every option of :class:`~ironcal.pipeline.FitOptions` (``ironcal fit``, ``ironcal batch``, ``ironcal
    live``); ``accel_file`` False leaves out --accel FILE (a live stream has no second file)."""
    from ironcal.fit.choices import (
        ACCEL_MODELS,
        ALIGNMENTS,
        METHODS,
        MODELS,
        MOTOR_MODELS,
        NOISE_MODELS,
        ROBUST_LOSSES,
        SOLVERS,
        WEIGHTS,
    )

    p.add_argument(
        "--method",
        choices=METHODS,
        default="auto",
        help="auto (default): robust maximum likelihood with the model the data support, the "
        "accelerometer when present, a horizontal calibration for a level turn; ml: the same for "
        "the model given; li-griffiths: the ellipsoid-specific algebraic fit; paper: the seed "
        "paper's algebraic ellipsoid fit (Merayo), eqs. (8)-(16); reference: against the field the attitude and "
        "place say each sample should read (flight logs, or CSV with qw,qx,qy,qz and lat,lon,alt_m; auto "
        "chooses it when both are there)",
    )
    p.add_argument(
        "--model",
        choices=MODELS,
        default="auto",
        help="offset (hard iron only), diagonal (+ per-axis scale), full (+ soft iron); auto: chosen by "
        "the Bayesian information criterion among those the data determine",
    )
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default="svd",
        help="for --method paper: svd, null vector of D* (eq. 13); normal, normal equations (eq. 12)",
    )
    add_field_magnitude(p)
    add_inclination(p)
    p.add_argument(
        "--loss",
        choices=ROBUST_LOSSES,
        default="huber",
        help="robust loss of the first stage of the fit (default huber)",
    )
    p.add_argument(
        "--noise-model",
        choices=NOISE_MODELS,
        default="field",
        help="field (errors of the field, the residual |W(v-c)|-F; default) or sensor (white noise on each raw axis)",
    )
    p.add_argument(
        "--weights",
        choices=WEIGHTS,
        default="none",
        help="density: weight samples by the inverse density of their orientation, so that poses held "
        "for long count as one",
    )
    p.add_argument("--no-accel", action="store_true", help="ignore the accelerometer columns")
    p.add_argument(
        "--motor",
        choices=MOTOR_MODELS,
        default="auto",
        help="motor compensation of the reference fit (flight logs): current (A), throttle (0-1), none, or auto "
        "(chosen by BIC among those the recording has)",
    )
    add_place(p)
    g = p.add_argument_group("frames", "put the calibrated field in the accelerometer's axes")
    g.add_argument(
        "--axes",
        metavar="MAP",
        help="axis map from the magnetometer to the accelerometer: a name (mpu9250: the AK8963 in an "
        "MPU-9250/9255) or a form like x=+y,y=+x,z=-z; `ironcal axes detect` finds it, and --method auto "
        "applies the map it detects when that is unambiguous",
    )
    g.add_argument(
        "--align",
        choices=ALIGNMENTS,
        help="accel: estimate the small rotation between the calibrated magnetometer and the "
        "accelerometer from the dip angle and fold it into the matrix",
    )
    if accel_file:
        add_accel_file(g)
    g.add_argument(
        "--accel-cal",
        choices=ACCEL_MODELS,
        help="calibrate the accelerometer first: six (offset and scale per axis) or ellipsoid",
    )


def fit_options_from(args: argparse.Namespace):
    """The :class:`~ironcal.pipeline.FitOptions` of the options of :func:`add_fit`."""
    from ironcal.pipeline import FitOptions

    return FitOptions(
        method=args.method,
        model=args.model,
        solver=args.solver,
        loss=args.loss,
        noise_model=args.noise_model,
        weights=args.weights,
        use_accel=not args.no_accel,
        field_ut=args.field,
        inclination_deg=args.inclination,
        place=place_from(args),
        date=args.date,
        field_model=args.field_model,
        axes=args.axes,
        align=args.align,
        accel_cal=args.accel_cal,
        motor=args.motor,
    )


# ---------------------------------------------------------------- serial ports


def add_port(
    p: argparse.ArgumentParser,
    help: str = "serial port, e.g. /dev/ttyACM0, or the /dev/pts/N that device-sim prints",
    *,
    required: bool = True,
) -> None:
    """--port and --baud."""
    p.add_argument("--port", required=required, metavar="DEV", help=help)
    add_baud(p)


def add_baud(p: argparse.ArgumentParser, help: str = "baud rate (default: 115200)") -> None:
    p.add_argument("--baud", type=baud_rate, default=115200, metavar="BAUD", help=help)


def add_line_format(p: argparse.ArgumentParser) -> None:
    """--format and the plain-line options (--columns, --units, --accel-units, --gyro-units)."""
    p.add_argument(
        "--format",
        choices=("auto", "ironcal", "motioncal", "plain"),
        default="auto",
        help="line format (default: auto, recognised from the first lines)",
    )
    add_input_format(p)
    p.add_argument("--gyro-units", metavar="UNIT", help="plain format: gyroscope units, dps or rad/s (default: dps)")


def plain_spec_from(args: argparse.Namespace):
    """The plain-line description of the options of :func:`add_line_format`."""
    from ironcal.serial.formats import PlainSpec

    if args.format not in ("auto", "plain") and (args.columns or args.units):
        raise InputError(
            "--columns and --units describe plain lines", where="--format", hint="use them with --format plain or auto"
        )
    return PlainSpec.from_options(
        ",".join(args.columns) if args.columns else None, args.units, args.accel_units, args.gyro_units
    )


def add_stop(p: argparse.ArgumentParser, *, retry: bool = True) -> None:
    """--samples, --duration, --until-coverage (and --retry): when a recording stops."""
    g = p.add_argument_group("when to stop (Ctrl-C stops too)")
    g.add_argument("--samples", type=positive_int, metavar="N", help="stop after N samples")
    g.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    g.add_argument(
        "--until-coverage",
        type=percentage,
        metavar="PCT",
        help="stop when PCT %% of the sphere of directions is covered",
    )
    if retry:
        g.add_argument(
            "--retry",
            type=non_negative_float,
            default=10.0,
            metavar="S",
            help="after a lost port, try to reopen it for S seconds (default: 10; 0: do not)",
        )


def limits_from(args: argparse.Namespace, *, min_samples: int = 1, why: str = ""):
    """The :class:`~ironcal.serial.acquire.Limits` of the options of :func:`add_stop`."""
    from ironcal.serial.acquire import Limits

    if args.samples is not None and args.samples < min_samples:
        raise InputError(f"--samples must be at least {min_samples}{why}", where="--samples")
    return Limits(args.samples, args.duration, args.until_coverage, retry_s=getattr(args, "retry", 10.0))


def add_display(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-display", action="store_true", help="no live display, only the summary at the end")
