"""``python -m ironcal``: the command line (:mod:`ironcal.console`)."""

from ironcal.console import run

raise SystemExit(run())
