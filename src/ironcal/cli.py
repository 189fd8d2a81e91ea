"""The ``ironcal`` command line: one parser, one error funnel.

Each subcommand lives in ``ironcal.commands.<name>`` and provides ``add_parser(subparsers)``, which
registers its options and sets ``run(args, out) -> int`` as the parser default. Errors a user can
cause are :class:`~ironcal.errors.IroncalError` and are printed as
``ironcal: error: <where>: <what>`` plus a hint; tracebacks appear only with ``--debug``.
"""

import argparse
import contextlib
import importlib
import re
import signal
import sys
import traceback
import warnings
from typing import TextIO

from ironcal import __version__, blas_threads
from ironcal.commands import COMMANDS
from ironcal.errors import ExitCode, IroncalError, flag_name


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors read like every other error (``ironcal: error: <where>: <what>``
    and a hint) and exit with :data:`ExitCode.BAD_INPUT`."""

    def error(self, message: str):
        match = re.fullmatch(r"argument ([^:]+): (.*)", message, re.S)
        text = f"{match[1]}: {match[2]}" if match else message
        self.exit(ExitCode.BAD_INPUT, f"ironcal: error: {text}\n  hint: `{self.prog} --help` lists the options\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Return the ``ironcal`` parser with every subcommand registered, or just the one named ``only``."""
    parser = _Parser(
        prog="ironcal",
        description="Calibrate magnetometers: simulate, fit, apply, report.",
        epilog="Exit codes: 0 success, 1 internal error (a bug), 2 bad usage or input, "
        "3 the data cannot be calibrated, 130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"ironcal {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in [only] if only else COMMANDS:
        importlib.import_module(f"ironcal.commands.{name}").add_parser(sub)
    return parser


def _command_module(argv: list[str]) -> str | None:
    """The module of the subcommand named in ``argv``, so that only it is imported (None: all).

    The top-level options take no values, so the first word that is not an option is the command.
    """
    name = next((a for a in argv if not a.startswith("-")), "").replace("-", "_")
    return name if name in COMMANDS else None


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def _signals_interrupt():
    """SIGTERM and SIGHUP raise KeyboardInterrupt, as Ctrl-C does, while the block runs (in the main thread;
    a signal ignored before, as under ``nohup``, stays ignored): every ``finally`` runs and the temporary
    files go. The previous handlers come back afterwards, so an in-process caller keeps its own."""
    previous = {}
    try:
        for sig in (signal.SIGTERM, signal.SIGHUP):
            if signal.getsignal(sig) is signal.SIG_DFL:
                previous[sig] = signal.signal(sig, _interrupt)
    except ValueError:  # not the main thread: signals are the main thread's business
        pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(argv: list[str] | None = None, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """Run ``ironcal`` with ``argv``; return the exit code. Streams are injectable for tests.

    Before any command imports numpy, BLAS is limited to one thread unless the user chose otherwise
    (:mod:`ironcal.blas_threads`). Ctrl-C, SIGTERM and SIGHUP at any moment (importing a command's modules
    too) exit with :data:`ExitCode.INTERRUPTED` and one line; the recording commands treat them as a stop
    instead (:func:`ironcal.serial.acquire.stop_on_signals`).
    """
    blas_threads.limit()
    err = err or sys.stderr
    try:
        with _signals_interrupt():
            return _main(sys.argv[1:] if argv is None else argv, out or sys.stdout, err)
    except KeyboardInterrupt:
        print("ironcal: interrupted", file=err)
        return ExitCode.INTERRUPTED


def _main(argv: list[str], out: TextIO, err: TextIO) -> int:
    parser = build_parser(only=_command_module(argv))
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    if not getattr(args, "run", None):
        parser.print_help(out)
        return ExitCode.BAD_INPUT
    try:
        with warnings.catch_warnings():
            if not args.debug:  # numpy's "overflow encountered in ...": every result is checked before it is written
                warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.run(args, out))
    except IroncalError as exc:
        if args.debug:
            traceback.print_exc(file=err)
        message, hint = exc.render(flag_name)
        print(f"ironcal: error: {message}", file=err)
        if hint:
            print(f"  hint: {hint}", file=err)
        return exc.exit_code
    except BrokenPipeError:  # the reader went away (`ironcal fit x.csv --json | head`): not an error
        return ExitCode.OK
    except Exception:  # a bug: say so plainly, keep the details for --debug
        if args.debug:
            traceback.print_exc(file=err)
        else:
            print(
                "ironcal: internal error: this is a bug in ironcal; rerun with --debug and report the output",
                file=err,
            )
        return ExitCode.INTERNAL
