"""The optional keys of a calibration file that ironcal reads, each checked once, when the file is read.

:meth:`ironcal.calibration.Calibration.from_dict` checks the required keys and then calls
:func:`check_optional`, so that a command never meets a value of the wrong type, shape or range
later (``"field": {"declination_deg": "abc"}``, an integer of thousands of digits, NaN in an
accelerometer offset): each is refused with the key's dotted path. Keys ironcal does not read are
kept as they are, unchecked, so that files of later versions still load.
"""

import math
from collections.abc import Callable
from typing import Any

from ironcal.errors import InputError

#: Whole numbers in a calibration file (sample counts, row indices) are below this: a float64 holds them.
MAX_COUNT = 2**53

Check = Callable[[Any, str], None]


class _Invalid(Exception):
    """A value that breaks its rule: ``path`` and what it must be."""

    def __init__(self, path: str, rule: str, value):
        text = repr(value) if not isinstance(value, int) or abs(value) < 10**20 else "a whole number that large"
        super().__init__(f'"{path}" must be {rule}, not {text[:60]}')


def _real(value) -> float | None:
    """``value`` as a finite float, or None when it is not a finite JSON number (booleans are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def number(lo: float = -math.inf, hi: float = math.inf, *, positive: bool = False, none: bool = False) -> Check:
    """A finite number in [lo, hi] (> 0 with ``positive``); null allowed with ``none``."""
    rule = "a finite number" + (" > 0" if positive else "") + (f" in [{lo:g}, {hi:g}]" if lo > -math.inf else "")

    def check(value, path: str) -> None:
        if value is None and none:
            return
        x = _real(value)
        if x is None or not lo <= x <= hi or (positive and not x > 0):
            raise _Invalid(path, rule + (" or null" if none else ""), value)

    return check


def count(value, path: str) -> None:
    """A whole number from 0 to :data:`MAX_COUNT`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < MAX_COUNT:
        raise _Invalid(path, "a whole number >= 0", value)


def text(value, path: str) -> None:
    if not isinstance(value, str):
        raise _Invalid(path, "a text", value)


def flag(value, path: str) -> None:
    if not isinstance(value, bool):
        raise _Invalid(path, "true or false", value)


def anything(value, path: str) -> None:
    """No rule: a value ironcal does not interpret."""


def array(*shape: int) -> Check:
    """A list (of lists) of finite numbers of ``shape``."""
    rule = f"{'x'.join(map(str, shape))} finite numbers"

    def check(value, path: str) -> None:
        def walk(v, dims) -> bool:
            if not dims:
                return _real(v) is not None
            return isinstance(v, list) and len(v) == dims[0] and all(walk(x, dims[1:]) for x in v)

        if not walk(value, shape):
            raise _Invalid(path, rule, value)

    return check


def list_of(item: Check) -> Check:
    def check(value, path: str) -> None:
        if not isinstance(value, list):
            raise _Invalid(path, "a list", value)
        for i, v in enumerate(value):
            item(v, f"{path}[{i}]")

    return check


def obj(keys: dict[str, Check], *, required: tuple[str, ...] = ()) -> Check:
    """An object whose ``keys`` each follow their rule when present (others are kept unchecked)."""

    def check(value, path: str) -> None:
        if not isinstance(value, dict):
            raise _Invalid(path, "an object", value)
        for key in required:
            if key not in value:
                raise _Invalid(f"{path}.{key}", "present", None)
        for key, rule in keys.items():
            if key in value:
                rule(value[key], f"{path}.{key}")

    return check


def axis_map(value, path: str) -> None:
    """An axis map such as ``x=+y,y=+x,z=-z`` (or a name, ``mpu9250``)."""
    from ironcal.frames import parse_axis_map

    text(value, path)
    try:
        parse_axis_map(value, where=None)
    except InputError:
        raise _Invalid(path, "an axis map such as x=+y,y=+x,z=-z", value) from None


def _quality(value, path: str) -> None:
    obj({"check": text, "unit": text, "passed": flag})(value, path)
    for key in ("value", "threshold"):
        v = value.get(key)
        if v is not None and not isinstance(v, str):
            number()(v, f"{path}.{key}")


_STATS = obj({"units": text, **{k: number(none=True) for k in ("mean", "std", "min", "max", "spread_percent")}})

#: The rule of each optional key ironcal reads (by the commands named).
OPTIONAL: dict[str, Check] = {
    "residuals": obj({"before": _STATS, "after": _STATS}),  # fit's and board-fit's summaries
    "model": text,
    "frame": text,
    "axes": axis_map,  # heading, report, frames
    "horizontal_only": flag,
    "created": text,
    "ironcal_version": text,
    "warnings": list_of(text),
    "quality": list_of(_quality),
    "n_rejected": obj({"overflow": count, "outliers": count, "extreme": count}),
    "outliers": obj({"indices": list_of(count)}),  # report
    "source": obj({"n_rows": count}),  # report: which rows the outliers refer to
    "field": obj(  # heading (the declination, the inclination), export (the heading cost), report
        {
            "source": text,
            "units": text,
            "model": text,
            "model_version": text,
            "date": text,
            "norm": number(positive=True),
            "declination_deg": number(-180.0, 180.0),
            "inclination_deg": number(-90.0, 90.0),
            "lat_deg": number(-90.0, 90.0),
            "lon_deg": number(-180.0, 360.0),
            "alt_m": number(),
            **{k: number() for k in ("north_nT", "east_nT", "down_nT", "horizontal_nT", "total_nT")},
            "used": obj(  # what the fit used: the model's field, or (the reference fit) its vector, said in "as"
                {
                    "field_uT": number(positive=True, none=True),
                    "inclination_deg": number(-90, 90, none=True),
                    "as": text,
                }
            ),
        }
    ),
    "details": obj(
        {
            "inclination_deg": number(-90.0, 90.0),
            "dip_deg": number(-90.0, 90.0),
            "paper_U": array(3, 3),
            "radii": array(3),
        }
    ),
    "uncertainty": obj(
        {
            **{
                k: number(0.0, none=True)
                for k in ("heading_deg_rms", "direction_deg_rms", "field_rms", "alignment_deg_rms", "noise_sigma")
            },
            **{k: anything for k in ("heading_condition", "basis")},
        }
    ),
    "alignment": obj(
        {
            "rotation": array(3, 3),
            "angle_deg": number(0.0, 180.0),
            "dip_deg": number(-90.0, 90.0),
            "dip_spread_before_deg": number(0.0),
            "dip_spread_after_deg": number(0.0),
            "n_samples": count,
        }
    ),
    "accelerometer_calibration": obj(  # heading, report: f_g = matrix @ (accel - offset)
        {"model": text, "offset": array(3), "matrix": array(3, 3)}, required=("offset", "matrix")
    ),
    "motor_compensation": obj({"type": text, "coefficients": array(3)}, required=("type", "coefficients")),
}


def check_optional(doc: dict, where: str) -> None:
    """Raise :class:`InputError` (at ``where``) naming the first optional key of ``doc`` that breaks its rule."""
    for key, rule in OPTIONAL.items():
        if key in doc:
            try:
                rule(doc[key], key)
            except _Invalid as exc:
                raise InputError(
                    f"invalid calibration file: {exc}",
                    where=where,
                    hint="repair or remove the key (ironcal writes it), or fit the recording again",
                ) from None
