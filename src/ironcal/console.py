"""The ``ironcal`` program: the installed script and ``python -m ironcal`` start here.

SIGTERM and SIGHUP are made to interrupt like Ctrl-C before the command line is even imported, so that a
signal at any moment of start-up exits with :data:`~ironcal.errors.ExitCode.INTERRUPTED` (130) and one
line, as it does later (:func:`ironcal.cli.main`); a signal ignored before (``nohup``) stays ignored.
"""

import signal
import sys


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run() -> int:
    """Run the command line on ``sys.argv``; return its exit code."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, _interrupt)
    try:
        from ironcal.cli import main
    except KeyboardInterrupt:  # before the command line could catch it itself
        from ironcal.errors import ExitCode

        print("ironcal: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    return main()
