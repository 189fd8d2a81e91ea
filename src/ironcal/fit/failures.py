"""Numerical failures of a fit, said as what they are: :class:`~ironcal.errors.CalibrationError` with a reason.

A linear-algebra routine that fails (an SVD that does not converge, a singular system, NaN reaching
LAPACK) means that the samples cannot be fitted, not that ironcal has a bug: :func:`numerical_failures`
wraps each entry point of the fits (:func:`~ironcal.fit.merayo.fit_paper`, :func:`~ironcal.fit.auto.fit_auto`,
:func:`ironcal.calibrate`, axis detection) so that none reaches the caller as ``LinAlgError``.
"""

import functools
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from ironcal.errors import CalibrationError

F = TypeVar("F", bound=Callable)

#: What LAPACK's wrappers say when NaN or infinity reaches them (scipy raises ValueError).
_NON_FINITE = ("infs or NaNs", "must not contain inf", "non-finite")


def numerical_failures(fn: F) -> F:
    """``fn`` with its numerical failures raised as :class:`CalibrationError` naming them."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except np.linalg.LinAlgError as exc:
            raise _failure(str(exc)) from None
        except ValueError as exc:
            if not any(text in str(exc) for text in _NON_FINITE):
                raise
            raise _failure("a value became infinite or NaN") from None

    return wrapper  # type: ignore[return-value]


def _failure(reason: str) -> CalibrationError:
    return CalibrationError(
        f"the fit failed numerically ({reason}): the samples do not define a calibration",
        hint="check the recording for values far outside a magnetometer's range, and record turning the sensor "
        "through all directions",
    )
