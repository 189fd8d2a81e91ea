"""Exit codes and the errors that carry them.

Every failure a user can cause is an :class:`IroncalError`; the command line prints its message,
where it happened and a hint, and exits with its code. Anything else is a bug (exit code 1).
"""

import re
from collections.abc import Callable
from enum import IntEnum


class ExitCode(IntEnum):
    """Process exit codes of the ``ironcal`` command (documented in the README)."""

    OK = 0
    INTERNAL = 1  # a bug in ironcal: please report it
    BAD_INPUT = 2  # bad usage, unreadable or invalid input, refusing to overwrite
    NOT_CALIBRATABLE = 3  # the data are valid but cannot support the calibration asked for
    INTERRUPTED = 130  # Ctrl-C, SIGTERM or SIGHUP


#: A parameter named in a message or hint: ``{param:field_ut}``. The library shows it as the Python
#: parameter (``field_ut``), the command line as its option (``--field``), see :meth:`IroncalError.render`.
_PARAM = re.compile(r"\{param:([a-z_][a-z0-9_]*)\}")


#: The command-line option of each library parameter that errors, notes and warnings name. The options
#: are declared in :mod:`ironcal.commands.options`, and a test checks that each flag here is one of them.
PARAM_FLAGS = {
    "data": "INPUT",
    "mag_units": "--units",
    "accel_units": "--accel-units",
    "gyro_units": "--gyro-units",
    "columns": "--columns",
    "accel": "--accel",
    "method": "--method",
    "model": "--model",
    "solver": "--solver",
    "loss": "--loss",
    "noise_model": "--noise-model",
    "weights": "--weights",
    "use_accel": "--no-accel",
    "field_ut": "--field",
    "inclination_deg": "--inclination",
    "declination_deg": "--declination",
    "place": "--lat/--lon",
    "lat_deg": "--lat",
    "lon_deg": "--lon",
    "alt_m": "--alt",
    "date": "--date",
    "field_model": "--field-model",
    "axes": "--axes",
    "align": "--align",
    "accel_cal": "--accel-cal",
    "rate_hz": "--rate",
    "cutoff_hz": "--cutoff",
    "port": "--port",
    "baud": "--baud",
    "format": "--format",
    "force": "--force",
    "resume": "--resume",
    "motor": "--motor",
    "instance": "--instance",
    "time_from": "--window",
    "time_to": "--window",
}


def _python_name(param: str) -> str:
    return param


def flag_name(param: str) -> str:
    """The command-line option of library parameter ``param`` (the parameter itself when it has none)."""
    return PARAM_FLAGS.get(param, param)


def mention(param: str) -> str:
    """A parameter named for both readers, in text that both the library and the CLI keep as it is
    (a calibration file's warnings): ``--inclination / inclination_deg=``."""
    flag = PARAM_FLAGS.get(param)
    return f"{flag} / {param}=" if flag and flag.startswith("--") else param


class IroncalError(Exception):
    """An error with a message for a person, where it happened and what to do about it.

    ``where`` is a location such as ``"data.csv:12:3"`` (file, line, column); ``param`` the name of the
    Python parameter at fault when the error is about a value passed in (``"field_ut"``). Messages and
    hints name parameters as ``{param:NAME}``, shown as ``NAME`` by ``str()`` and as the command-line
    option by the CLI (:meth:`render`), so one error reads right in both.
    """

    exit_code = ExitCode.BAD_INPUT

    def __init__(self, message: str, *, where: str | None = None, hint: str | None = None, param: str | None = None):
        super().__init__(message)
        self.message = message
        self.where = where
        self.hint = hint
        self.param = param

    def render(self, name_of: Callable[[str], str] = _python_name) -> tuple[str, str | None]:
        """``(where: message, hint)`` with every parameter written by ``name_of`` (the CLI passes its flags)."""

        def names(text: str) -> str:
            return _PARAM.sub(lambda m: name_of(m[1]), text)

        where = self.where or (name_of(self.param) if self.param else None)
        message = names(self.message)
        return (f"{where}: {message}" if where else message), (names(self.hint) if self.hint else None)

    def __str__(self) -> str:
        return self.render()[0]


class InputError(IroncalError):
    """Bad usage or invalid input (exit code 2)."""

    exit_code = ExitCode.BAD_INPUT


class OutputError(InputError):
    """A write the system refused: a full disk, a quota, an I/O error, a read-only file system (exit code 2).
    Its message says what was kept (see :func:`ironcal.atomic.write_error`)."""


class CalibrationError(IroncalError):
    """The data cannot be calibrated as asked (exit code 3)."""

    exit_code = ExitCode.NOT_CALIBRATABLE
