"""Taking a calibration into the user's system: exact exports to autopilots, boards and robots, and imports.

Each format is a module; :data:`FORMATS` lists them. :func:`export` returns an
:class:`~ironcal.export.common.Exported` (the file's text or bytes, what the target could not represent,
and the heading error that costs); :func:`import_calibration` turns another tool's file into a
:class:`~ironcal.calibration.Calibration`. The conventions and their sources are in ``docs/export.md``.
"""

from importlib import import_module
from typing import TYPE_CHECKING

from ironcal.errors import InputError
from ironcal.export.formats import FORMATS, IMPORTERS, Format, export_hint

if TYPE_CHECKING:  # loaded on first use, so that the format names and export_hint import nothing heavy
    from ironcal.calibration import Calibration
    from ironcal.export.common import Exported, HeadingCost, Loss, Options, Samples
    from ironcal.export.importing import ImportOptions

#: Names defined in :mod:`ironcal.export.common` (numpy, the heading code), loaded when first used
#: (and ``ImportOptions``, of :mod:`ironcal.export.importing`).
_COMMON = ("Exported", "HeadingCost", "Loss", "Options", "Samples")

__all__ = [
    "FORMATS",
    "IMPORTERS",
    "Exported",
    "Format",
    "HeadingCost",
    "ImportOptions",
    "Loss",
    "Options",
    "Samples",
    "export",
    "export_hint",
    "import_calibration",
]


def __getattr__(name: str):
    if name in _COMMON:
        return getattr(import_module("ironcal.export.common"), name)
    if name == "ImportOptions":
        return import_module("ironcal.export.importing").ImportOptions
    raise AttributeError(f"module 'ironcal.export' has no attribute {name!r}")


def _function(spec: str):
    module, name = spec.split(":")
    return getattr(import_module(f"ironcal.export.{module}"), name)


def _known(name: str, table: dict, what: str, param: str) -> None:
    if name not in table:
        raise InputError(f"unknown {what} {name!r}", param=param, hint=f"use one of: {', '.join(table)}")


def export(cal: "Calibration", fmt: str, opts: "Options | None" = None) -> "Exported":
    """``cal`` written for target ``fmt`` (a key of :data:`FORMATS`)."""
    from ironcal.export.common import Options

    _known(fmt, FORMATS, "export format", "format")
    opts = opts or Options()
    for choice in ("instance", "orient"):
        if getattr(opts, choice) is not None and choice not in FORMATS[fmt].takes:
            takers = [f.name for f in FORMATS.values() if choice in f.takes]
            raise InputError(
                f"{fmt} has no {choice} setting: --{choice} would not be applied",
                where=f"--{choice}",
                hint=f"--{choice} is for {' and '.join(takers)}; drop it ({fmt} keeps the calibration's axes)",
            )
    return _function(FORMATS[fmt].writer)(cal, opts)


def import_calibration(data: bytes, fmt: str, opts: "ImportOptions | None" = None) -> "Calibration":
    """The calibration another tool wrote in ``data`` (the file's bytes), ``fmt`` a key of :data:`IMPORTERS`."""
    from ironcal.export.importing import ImportOptions

    _known(fmt, IMPORTERS, "import format", "format")
    return _function(IMPORTERS[fmt])(data, opts or ImportOptions())
