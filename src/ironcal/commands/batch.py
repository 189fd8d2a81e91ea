"""``ironcal batch``: calibrate many recordings on a Dask cluster; ``ironcal batch compare A B``: drift.

This module parses, calls :mod:`ironcal.fleet` and prints; Dask, pyarrow and rich are imported only when
a batch runs.
"""

import argparse
import copy
import functools
import re
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from ironcal.commands import options as O
from ironcal.errors import InputError, flag_name

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID

#: Flagged devices listed at the end (all are in fleet.html and the results table).
MAX_LISTED = 25
_TRUE, _FALSE = {"1", "true", "yes", "y"}, {"0", "false", "no", "n"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="calibrate many recordings on a Dask cluster; `batch compare A B`: drift between two batches",
        description="Calibrate every recording named by the inputs, exactly as `ironcal fit` would with the same "
        "options, one Dask task each: on a local cluster of one single-threaded worker per core, or on the "
        "cluster at --scheduler. Writes FOLDER/cal/<device_id>.json, results.parquet, results.csv (one row per "
        "recording, a bad one with its reason) and fleet.html (distributions, out-of-family devices). "
        "`ironcal batch compare A B -o FOLDER` compares two batch folders instead (compare.csv, compare.parquet). "
        "Needs the fleet extra: pip install 'ironcal[fleet]'.",
        epilog="Inputs: quoted globs ('line7/**/*.csv'), folders (every *.csv below them), recordings, and "
        "manifests (CSV: device_id,path[,OPTION...], paths relative to the manifest; a column named like a fit "
        "option, without its dashes, overrides it for that row: field, lat, lon, alt, date, method, units, accel "
        "...). Exit codes: 0 the batch ran (refused and unreadable recordings are rows), 2 bad usage or input "
        "(a bad manifest, an input that names nothing, a non-empty FOLDER without --resume or --force), 130 "
        "interrupted (what was calibrated stays; --resume continues).",
    )
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="recordings, folders, quoted globs or manifests; or: compare BATCH_A BATCH_B",
    )
    O.add_output(p, metavar="FOLDER", help="the batch folder to write (created; see --resume and --force)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the batch in FOLDER: keep each calibration whose recording (content hash) and options "
        "are unchanged, redo the rest (new, changed, refused or failed)",
    )
    g = p.add_argument_group("the cluster")
    g.add_argument(
        "--workers",
        type=O.positive_int,
        metavar="N",
        help="local cluster: N worker processes, one thread each (default: one per core)",
    )
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786); its workers must see "
        "the recordings and FOLDER at the same paths",
    )
    p.add_argument("--reports", action="store_true", help="also write each device's report to FOLDER/report/<id>/")
    O.add_display(p)
    O.add_input_format(p)
    O.add_fit(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace, out: TextIO) -> int:
    if args.inputs[0] == "compare":
        return _compare(args, out)
    from ironcal import fleet

    fleet.require()
    _check(args)
    base = O.fit_options_from(args).validate()
    out_dir = Path(args.output)
    left_out: list[Path] = []
    jobs = fleet.plan(
        args.inputs,
        options=base,
        read=_read_options(args),
        exclude=out_dir,
        manifest_columns=tuple(_row_flags()),
        row_job=lambda row: _row_job(row, args),
        left_out=left_out,
    )
    if left_out:
        names = ", ".join(str(f) for f in left_out[:5]) + (", ..." if len(left_out) > 5 else "")
        print(f"left out {len(left_out)} earlier batch or comparison folder(s) inside the inputs: {names}", file=out)
    made = not out_dir.exists()
    out_dir = fleet.prepare_output(out_dir, force=args.force, resume=args.resume)
    display = _Display(out, len(jobs), live=not args.no_display)
    try:
        result = fleet.run_batch(
            jobs,
            out_dir,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            reports=args.reports,
            on_start=display.start,
            on_row=display.row,
        )
    except InputError:
        if made and display.done == 0:
            fleet.remove_unused_output(out_dir)  # an unreachable scheduler leaves no empty folder behind
        raise
    except KeyboardInterrupt:
        display.stop()
        print(
            f"interrupted after {display.done} of {len(jobs)}: the calibrations written stay in {out_dir / 'cal'}; "
            "rerun with --resume to finish",
            file=out,
        )
        raise
    finally:
        display.stop()
    _print_result(result, out)
    return 0


def _check(args: argparse.Namespace) -> None:
    if args.accel is not None:
        raise InputError(
            "one accelerometer file cannot go with many recordings",
            where="--accel",
            hint="give each recording's accelerometer file in a manifest column named accel",
        )
    if args.resume and args.force:
        raise InputError(
            "--resume keeps what is done, --force redoes everything: give one",
            where="--force",
            hint="--resume to continue the batch in FOLDER, --force to calibrate everything again",
        )
    if args.scheduler is not None and args.workers is not None:
        raise InputError(
            "--workers sizes the local cluster; a cluster at --scheduler has its own workers", where="--workers"
        )


def _read_options(ns: argparse.Namespace):
    from ironcal.fleet.inputs import ReadOptions

    return ReadOptions(ns.units, ns.accel_units, tuple(ns.columns) if ns.columns else None).validate()


# ---------------------------------------------------------------- manifest rows: the fit options per row


class _RowParser(argparse.ArgumentParser):
    """Parses a manifest row's cells with the options' own definitions; errors raise instead of exiting."""

    def error(self, message: str):
        raise InputError(message)


@functools.cache
def _row_parser() -> _RowParser:
    """One parser for every row (parsing into a namespace leaves the parser as it was)."""
    p = _RowParser(prog="manifest", add_help=False, exit_on_error=False)
    O.add_input_format(p)
    O.add_fit(p)
    return p


@functools.cache
def _row_flags() -> dict[str, argparse.Action]:
    """The manifest's override columns: each long option of the fit and of reading, without its dashes."""
    return {s[2:]: action for action in _row_parser()._actions for s in action.option_strings if s.startswith("--")}


def _row_job(row, args: argparse.Namespace):
    """The job of a manifest row: the batch's options with the row's cells applied."""
    from ironcal.fleet.inputs import Job

    parser, flags, ns, argv = _row_parser(), _row_flags(), copy.copy(args), []
    for name, text in row.values.items():
        action = flags[name]
        if action.nargs == 0:  # a switch such as no-accel: yes/no
            if text.lower() not in _TRUE | _FALSE:
                raise InputError(f"column {name}: {text!r} is not yes or no", where=row.cell(name))
            setattr(ns, action.dest, text.lower() in _TRUE)
        else:
            argv += [f"--{name}", text]
    try:
        parser.parse_args(argv, namespace=ns)
        options = O.fit_options_from(ns).validate()
        read = _read_options(ns)
    except (argparse.ArgumentError, InputError) as exc:
        text = exc.render(flag_name)[0] if isinstance(exc, InputError) else str(exc)
        hint = exc.render(flag_name)[1] if isinstance(exc, InputError) else None
        text = _as_columns(text)
        named = re.match(r"column ([a-z0-9-]+)", text)
        where = row.cell(named[1]) if named else row.where
        raise InputError(text, where=where, hint=hint and _as_columns(hint)) from None
    accel = None
    if ns.accel is not None:
        accel = str(
            (Path(ns.accel) if Path(ns.accel).is_absolute() else Path(row.manifest).parent / ns.accel).absolute()
        )
    return Job(row.device_id, row.path, options, read, accel)


def _as_columns(text: str) -> str:
    """A message about options (``--lon: a place needs both --lat and --lon``) as one about a manifest's
    columns (``column lon: a place needs both lat and lon``)."""
    text = re.sub(r" / [a-z_]+=", "", text)  # (the library's name of the parameter, beside the option's)
    text = re.sub(r"^(?:argument )?--([a-z][a-z0-9-]*)(?=[: ])", r"column \1", text)
    return re.sub(r"(?<![\w-])--([a-z][a-z0-9-]*)", r"\1", text)


# ---------------------------------------------------------------- compare


def _compare(args: argparse.Namespace, out: TextIO) -> int:
    from ironcal import fleet
    from ironcal.fleet.compare import DRIFT_SIGMA

    if len(args.inputs) != 3:
        raise InputError(
            f"compare takes two batch folders, not {len(args.inputs) - 1}",
            where="compare",
            hint="ironcal batch compare BATCH_A BATCH_B -o FOLDER",
        )
    defaults = vars(_row_parser().parse_args([]))
    given = [k for k, v in defaults.items() if getattr(args, k) != v]
    given += [k for k in ("resume", "reports", "workers", "scheduler") if getattr(args, k)]
    if given:
        flag = "--" + given[0].replace("_", "-")
        raise InputError("does not apply to batch compare", where=flag, hint="compare takes only -o and --force")
    fleet.require()
    a, b = (Path(x) for x in args.inputs[1:])
    out_dir = Path(args.output)
    if out_dir.exists() and any(out_dir.resolve() == x.resolve() for x in (a, b)):
        raise InputError("is a batch being compared", where=str(out_dir), hint="write the comparison elsewhere")
    rows = fleet.compare_batches(a, b)
    out_dir = fleet.prepare_output(out_dir, force=args.force, resume=False, cal=False)
    files = fleet.write_comparison(rows, out_dir)
    compared = [r for r in rows if r["status"] in ("compared", "drift")]
    drifted = [r for r in rows if r["status"] == "drift"]
    print(
        f"compared {len(compared)} devices ({len(rows) - len(compared)} not: missing from one batch or not "
        f"calibrated in both); drift beyond {DRIFT_SIGMA:g} x their own uncertainty: {len(drifted)}",
        file=out,
    )
    for r in drifted[:MAX_LISTED]:
        print(
            f"  {r['device_id']}: heading {r['heading_diff_rms_deg']:.3g} deg RMS (largest "
            f"{r['heading_diff_max_deg']:.3g}), uncertainty {r['uncertainty_deg']:.3g} deg; offset moved "
            f"{r['d_offset_norm']:.3g} {r['input_units']}, matrix {r['matrix_change_percent']:.3g} %",
            file=out,
        )
    if len(drifted) > MAX_LISTED:
        print(f"  ... and {len(drifted) - MAX_LISTED} more (see {files[-1]})", file=out)
    print(f"wrote {', '.join(str(f) for f in files)}", file=out)
    return 0


# ---------------------------------------------------------------- printing


class _Display:
    """The progress bar (rich: done of total, rate, elapsed, ETA) and the cluster's dashboard URL."""

    def __init__(self, out: TextIO, total: int, live: bool):
        self.out, self.total, self.live = out, total, live
        self.done, self.kept, self.counts = 0, 0, {"ok": 0, "refused": 0, "error": 0}
        self.progress: Progress | None = None  # with its task, once start() made the bar
        self.task: TaskID | None = None

    def start(self, started) -> None:
        where = "local cluster" if started.local else "cluster"
        print(
            f"{started.total} recordings on the {where} at {started.scheduler}: {started.workers} workers; "
            f"dashboard {started.dashboard or '(none)'}",
            file=self.out,
        )
        if not self.live:
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        rate, eta = _rate_columns()
        self.progress = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            rate,
            TimeElapsedColumn(),
            "eta",
            eta,
            console=Console(file=self.out),
            transient=False,
        )
        self.task = self.progress.add_task(self._describe(), total=self.total)
        self.progress.start()

    def _describe(self) -> str:
        c = self.counts
        return f"ok {c['ok']} refused {c['refused']} error {c['error']}"

    def row(self, row: dict) -> None:
        self.done += 1
        self.kept += bool(row.get("resumed"))
        self.counts[row["status"]] = self.counts.get(row["status"], 0) + 1
        if self.progress is not None and self.task is not None:
            self.progress.update(self.task, advance=1, description=self._describe(), kept=self.kept)

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


def _rate_columns():
    """The rate (recordings per second) and the time left, both from every row so far over the time since
    the start: rows arrive in bursts (a task runs several recordings), which rich's own estimate, from its
    last few updates, takes for bursts of speed. Rows ``--resume`` kept (the task's ``kept`` field: a hash
    each) are not work, and do not count."""
    import datetime

    from rich.progress import ProgressColumn
    from rich.text import Text

    def rate(task) -> float | None:
        elapsed = task.finished_time if task.finished else task.elapsed
        done = task.completed - task.fields.get("kept", 0)
        return done / elapsed if done > 0 and elapsed else None

    class Rate(ProgressColumn):
        def render(self, task) -> Text:
            speed = rate(task)
            return Text(f"{speed:.3g} rec/s" if speed else "– rec/s", style="progress.data.speed")

    class Eta(ProgressColumn):
        def render(self, task) -> Text:
            speed = rate(task)
            if task.finished or not speed or task.total is None:
                return Text("-:--:--" if not task.finished else "0:00:00", style="progress.remaining")
            left = datetime.timedelta(seconds=round((task.total - task.completed) / speed))
            return Text(str(left), style="progress.remaining")

    return Rate(), Eta()


def _print_result(result, out: TextIO) -> None:
    rows = result.rows
    flagged = [r for r in rows if r.get("flagged")]
    print(
        f"{len(rows)} recordings: ok {result.count('ok')}, refused {result.count('refused')}, error "
        f"{result.count('error')}" + (f" ({result.resumed} kept from the earlier run)" if result.resumed else ""),
        file=out,
    )
    if not result.scales and result.count("ok"):
        print("too few calibrated devices for an out-of-family rule", file=out)
    print(f"flagged: {len(flagged)}", file=out)
    for r in flagged[:MAX_LISTED]:
        print(f"  {r['device_id']}: {r['flag_reason']}", file=out)
    if len(flagged) > MAX_LISTED:
        print(f"  ... and {len(flagged) - MAX_LISTED} more (see fleet.html)", file=out)
    names = ", ".join(str(f) for f in result.files)
    print(f"wrote {names} and {result.out_dir / 'cal'}/ ({result.count('ok')} calibrations)", file=out)
