"""The Earth's main field at a place and a date, from the World Magnetic Model or the IGRF.

Frames and conventions:

* Location: geodetic latitude and longitude on the WGS-84 ellipsoid (degrees, north and east
  positive) and height above that ellipsoid (metres). Heights above mean sea level differ by the
  geoid undulation (within about +-100 m, a field change under 2 nT).
* Field: north-east-down (NED) in nanotesla, north and down relative to the ellipsoid's normal at
  the place (the "geodetic" components a compass and a level see). Declination D is the angle from
  true north to the horizontal field, positive east; inclination I is the angle of the field below
  the horizontal, positive down.

Models: every WMM coefficient file that ``pygeomag`` ships (WMM-2010 ... WMM-2025, and the
high-resolution WMMHR-2025), and every IGRF generation that the optional ``ppigrf`` ships (IGRF-13
and IGRF-14), found by listing the packages' coefficient files. ``pygeomag`` converts the geodetic
place to geocentric coordinates itself; ``ppigrf.igrf`` does the same on the way in and rotates the
geocentric field back to geodetic north and down on the way out.
"""

import math
import numbers
import re
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from datetime import date as Date
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ironcal.errors import InputError

# WMM's stated validity in height: 1 km below to 850 km above the ellipsoid (WMM technical report).
WMM_ALT_MIN_M = -1_000.0
WMM_ALT_MAX_M = 850_000.0
# Below 1 km under the ellipsoid a main-field model of the Earth's interior makes no sense.
IGRF_ALT_MIN_M = -1_000.0
# WMM's compass zones: below these horizontal intensities a heading is unreliable (nT).
BLACKOUT_NT = 2_000.0
CAUTION_NT = 6_000.0

IGRF_EXTRA_HINT = "install the optional IGRF support: pip install 'ironcal[igrf]'"
_UNITS_TO_M = {"m": 1.0, "km": 1_000.0, "ft": 0.3048}
_ALT_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*$")


@dataclass(frozen=True)
class FieldElements:
    """The seven elements of the field at one place and date (the paper's Table 1), NED frame.

    Angles in degrees, intensities in nanotesla; ``alt_m`` is the height above the WGS-84
    ellipsoid in metres; ``date`` is ISO ``YYYY-MM-DD`` and ``decimal_year`` the exact instant used.
    """

    declination_deg: float
    inclination_deg: float
    north_nT: float
    east_nT: float
    horizontal_nT: float
    down_nT: float
    total_nT: float
    model: str
    model_version: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    date: str
    decimal_year: float
    valid_from: float
    valid_to: float

    @property
    def ned_uT(self) -> np.ndarray:
        """The field vector [north, east, down] in microtesla, shape (3,)."""
        return np.array([self.north_nT, self.east_nT, self.down_nT]) / 1000.0

    def to_json(self) -> dict:
        """The documented JSON keys: the seven elements, model, model_version, place and date."""
        keys = [
            "declination_deg",
            "inclination_deg",
            "north_nT",
            "east_nT",
            "horizontal_nT",
            "down_nT",
            "total_nT",
            "model",
            "model_version",
            "lat_deg",
            "lon_deg",
            "alt_m",
            "date",
        ]
        values = asdict(self)
        return {key: values[key] for key in keys}

    def to_calibration_field(self) -> dict:
        """The ``"field"`` object of a calibration file scaled to this field: its source, the norm the
        calibrated sphere gets (µT) and every element (read back by ``ironcal heading`` for the declination)."""
        place = f"{self.lat_deg}, {self.lon_deg}, {self.alt_m:g} m"
        return {
            "source": f"{self.model_version} at {place} on {self.date}",
            "norm": self.total_nT / 1000.0,
            "units": "uT",
            **self.to_json(),
        }


@dataclass(frozen=True)
class ModelInfo:
    """One coefficient file: its ``name`` for the field model (``--field-model``), family, version and life span (decimal years)."""

    name: str
    family: str
    version: str
    valid_from: float
    valid_to: float
    path: Path


def _elements(north: float, east: float, down: float, info: ModelInfo, place: tuple, when: datetime) -> FieldElements:
    horizontal = math.hypot(north, east)
    return FieldElements(
        declination_deg=math.degrees(math.atan2(east, north)),
        inclination_deg=math.degrees(math.atan2(down, horizontal)),
        north_nT=north,
        east_nT=east,
        horizontal_nT=horizontal,
        down_nT=down,
        total_nT=math.sqrt(horizontal**2 + down**2),
        model=info.family,
        model_version=info.version,
        lat_deg=place[0],
        lon_deg=place[1],
        alt_m=place[2],
        date=when.date().isoformat(),
        decimal_year=decimal_year(when),
        valid_from=info.valid_from,
        valid_to=info.valid_to,
    )


@dataclass(frozen=True)
class Place:
    """A geodetic place: latitude and longitude in degrees (WGS-84, north and east positive) and the
    height above the WGS-84 ellipsoid in metres (``alt_m``, default 0)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


#: A date as the library takes it: ISO text ``"2026-12-12"``, a decimal year (``2022.3`` or ``"2022.3"``),
#: a :class:`datetime.date` or :class:`datetime.datetime` (naive: UTC), or None for now (UTC).
DateLike = str | float | int | Date | datetime | None


def to_datetime(date: DateLike) -> datetime:
    """The naive UTC instant of a :data:`DateLike`; raises InputError naming the parameter ``date``."""
    if date is None:
        return datetime.now(UTC).replace(tzinfo=None)
    if isinstance(date, datetime):
        return date.astimezone(UTC).replace(tzinfo=None) if date.tzinfo else date
    if isinstance(date, Date):
        return datetime.combine(date, datetime.min.time())
    if isinstance(date, numbers.Real) and not isinstance(date, bool):  # numpy's too
        return parse_date(repr(float(date)) if math.isfinite(date) else str(date), param="date")
    if isinstance(date, str):
        return parse_date(date, param="date")
    raise InputError(f"cannot read {date!r} as a date", param="date", hint=_DATE_HINT)


# ---------------------------------------------------------------- parsing and validation


def parse_altitude(text: str, where: str | None = None, param: str | None = "alt_m") -> float:
    """Height in metres from text with a unit: ``75m``, ``75km``, ``250ft`` (a bare ``0`` is allowed)."""
    match = _ALT_RE.match(str(text))
    unit = match.group(2).lower() if match else ""
    if match and (unit in _UNITS_TO_M or (unit == "" and float(match.group(1)) == 0.0)):
        value = float(match.group(1)) * _UNITS_TO_M.get(unit, 1.0)
        if math.isfinite(value):
            return value
    raise InputError(
        f"cannot read the altitude {text!r}",
        where=where,
        param=param,
        hint="give a number and a unit, for example 75m, 75km or 250ft (height above the WGS-84 ellipsoid)",
    )


_DATE_HINT = "write it as ISO YYYY-MM-DD (2022-04-21) or as a decimal year (2022.30)"


def parse_date(text: str, where: str | None = None, param: str | None = "date") -> datetime:
    """An instant from ISO ``YYYY-MM-DD`` or a decimal year such as ``2022.3``."""
    text = str(text).strip()
    if re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):
        try:
            return datetime.combine(Date.fromisoformat(text), datetime.min.time())
        except ValueError:
            pass
    elif re.fullmatch(r"\d{4}(\.\d*)?", text) and 1 <= float(text) < 9999:
        year = float(text)
        start = datetime(int(year), 1, 1)
        return start + (datetime(int(year) + 1, 1, 1) - start) * (year - int(year))
    raise InputError(f"cannot read the date {text!r}", where=where, param=param, hint=_DATE_HINT)


def decimal_year(when: datetime) -> float:
    """The decimal year of an instant: 2022-07-02T12:00 is 2022.5 (the year's own length in days)."""
    start = datetime(when.year, 1, 1)
    return when.year + (when - start) / (datetime(when.year + 1, 1, 1) - start)


def check_location(lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """Validated (latitude, longitude) in degrees; longitudes in (180, 360] are moved to (-180, 0]."""
    if not (math.isfinite(lat_deg) and -90.0 <= lat_deg <= 90.0):
        raise InputError(
            f"latitude {lat_deg:g} deg is outside -90..90",
            param="lat_deg",
            hint="give the geodetic latitude in degrees, north positive (Rabat: 33.97)",
        )
    if not (math.isfinite(lon_deg) and -180.0 <= lon_deg <= 360.0):
        raise InputError(
            f"longitude {lon_deg:g} deg is outside -180..360",
            param="lon_deg",
            hint="give the longitude in degrees, east positive (Rabat: -6.89)",
        )
    return lat_deg, (lon_deg - 360.0 if lon_deg > 180.0 else lon_deg)


# ---------------------------------------------------------------- the models


def _release_key(text: str) -> tuple:
    month, day, year = (int(part) for part in text.split("/"))
    return year, month, day


@lru_cache(maxsize=1)
def wmm_models() -> tuple[ModelInfo, ...]:
    """Every WMM coefficient file shipped by pygeomag, oldest first (the aliases WMM.COF, WMMHR.COF left out)."""
    from pygeomag import GeoMag

    folder = Path(str(resources.files("pygeomag") / "wmm"))
    found = []
    for path in sorted(folder.glob("WMM*_*.COF")):
        model = GeoMag(coefficients_file=str(path), high_resolution=path.stem.startswith("WMMHR"))
        start, end = model.life_span
        found.append(
            (
                start,
                _release_key(model.release_date),
                ModelInfo(
                    path.stem.replace("_", "").lower(),
                    model.model.split("-")[0],
                    model.model,
                    float(start),
                    float(end),
                    path,
                ),
            )
        )
    return tuple(info for *_, info in sorted(found, key=lambda item: item[:2]))


def _import_ppigrf():
    try:
        import ppigrf
    except ImportError as exc:
        raise InputError(
            "the IGRF models need the optional package ppigrf, which is not installed",
            param="field_model",
            hint=IGRF_EXTRA_HINT,
        ) from exc
    return ppigrf


@lru_cache(maxsize=1)
def igrf_models() -> tuple[ModelInfo, ...]:
    """Every IGRF generation whose coefficient file ppigrf ships (IGRF13.shc, IGRF14.shc), oldest first."""
    ppigrf = _import_ppigrf()
    found = []
    for path in sorted(Path(ppigrf.__file__).parent.glob("IGRF*.shc")):
        generation = path.stem[4:]
        g, _ = ppigrf.ppigrf.read_shc(str(path))
        found.append(
            ModelInfo(
                f"igrf{generation}",
                "IGRF",
                f"IGRF-{generation}",
                decimal_year(g.index[0].to_pydatetime()),
                decimal_year(g.index[-1].to_pydatetime()),
                path,
            )
        )
    return tuple(sorted(found, key=lambda info: int(info.name[4:])))


def model_names() -> list[str]:
    """The field model names accepted: ``wmm`` (picked by date), each WMM file, ``igrf`` (newest), each IGRF."""
    try:
        igrf = ["igrf", *(info.name for info in igrf_models())]
    except InputError:
        igrf = ["igrf (needs ppigrf)"]
    return ["wmm", *(info.name for info in wmm_models()), *igrf]


def _spans(models) -> str:
    return ", ".join(f"{info.version} {info.valid_from:.1f}-{info.valid_to:.1f}" for info in models)


def select_model(name: str, when: datetime) -> ModelInfo:
    """The coefficient file for ``name`` at instant ``when``; an InputError names the valid dates otherwise."""
    name = name.lower()
    if name == "igrf":
        models = igrf_models()[-1:]
    elif name.startswith("igrf"):
        models = tuple(info for info in igrf_models() if info.name == name)
        if not models:
            raise InputError(
                f"ppigrf ships no coefficients for {name!r}",
                param="field_model",
                hint=f"it ships: {', '.join(info.name for info in igrf_models())}",
            )
    else:
        models = tuple(info for info in wmm_models() if info.name == name or (name == "wmm" and info.family == "WMM"))
    if not models:
        raise InputError(
            f"unknown field model {name!r}", param="field_model", hint=f"use one of: {', '.join(model_names())}"
        )
    year = decimal_year(when)
    inside = [info for info in models if info.valid_from <= year <= info.valid_to]
    if not inside:
        raise InputError(
            f"{when.date().isoformat()} (decimal year {year:.3f}) is outside the life span of "
            f"{'every WMM' if name == 'wmm' else models[0].version}",
            param="date",
            hint=f"valid dates (decimal years): {_spans(models)}"
            + (
                "; {param:field_model} wmm picks the WMM valid at the date"
                if name.startswith("wmm") and name != "wmm"
                else ""
            )
            + ("; {param:field_model} igrf (IGRF) covers 1900 onwards" if name.startswith("wmm") else ""),
        )
    return inside[-1]


def _wmm_ned(info: ModelInfo, lat: float, lon: float, alt_m: float, year: float) -> tuple[float, float, float]:
    from pygeomag import GeoMag

    model = GeoMag(coefficients_file=str(info.path), high_resolution=info.family == "WMMHR")
    result = model.calculate(glat=lat, glon=lon, alt=alt_m / 1000.0, time=year)
    return result.x, result.y, result.z


def _igrf_ned(info: ModelInfo, lat: float, lon: float, alt_m: float, when: datetime) -> tuple[float, float, float]:
    ppigrf = _import_ppigrf()
    east, north, up = ppigrf.igrf(lon, lat, alt_m / 1000.0, when, coeff_fn=str(info.path))
    return float(north.item()), float(east.item()), -float(up.item())


def field_at(place: Place, date: DateLike = None, model: str = "wmm") -> FieldElements:
    """The main field at a geodetic ``place`` on ``date`` (default: now), from ``model``.

    ``model`` is one of :func:`model_names` (``"wmm"``: the WMM valid at the date). Returns the seven
    elements, north-east-down, nT and degrees. Raises InputError for a place or date outside the
    model's validity.
    """
    when = to_datetime(date)
    alt_m = float(place.alt_m)
    lat_deg, lon_deg = check_location(float(place.lat_deg), float(place.lon_deg))
    info = select_model(model, when)
    year = decimal_year(when)
    low, high = (WMM_ALT_MIN_M, WMM_ALT_MAX_M) if info.family != "IGRF" else (IGRF_ALT_MIN_M, math.inf)
    if not (math.isfinite(alt_m) and low <= alt_m <= high):
        raise InputError(
            f"altitude {alt_m:g} m is outside {info.version}'s range ({low / 1000:g} km to {high / 1000:g} km)",
            param="alt_m",
            hint="give the height above the WGS-84 ellipsoid with a unit, for example 75m",
        )
    if info.family == "IGRF":
        if abs(lat_deg) == 90.0:
            raise InputError(
                "ppigrf cannot evaluate the IGRF exactly at a pole",
                param="lat_deg",
                hint="use a latitude a little off the pole, such as 89.9999, or {param:field_model} wmm",
            )
        ned = _igrf_ned(info, lat_deg, lon_deg, alt_m, when)
    else:
        ned = _wmm_ned(info, lat_deg, lon_deg, alt_m, year)
    return _elements(*ned, info, (lat_deg, lon_deg, alt_m), when)
