"""The command line against hostile files (issue 16): valid recordings and calibration files mutated (types,
shapes, magnitudes, encodings, truncations), every subcommand that reads them run in-process.

Whatever the input: the exit code is 0, 2 or 3; no traceback and no internal error; a failure is one line
``ironcal: error: ...`` (and its hint) and leaves no file behind; a success writes no NaN or infinity, in its
files or on the terminal. The examples are drawn from a fixed budget (``max_examples``), the same ones every
run under CI (``tests/conftest.py`` derandomises hypothesis there).
"""

import io
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ironcal.cli import main

#: A non-finite number as Python and numpy print one (prose says "NaN", as in "written as NaN").
NON_FINITE = re.compile(r"(?<![A-Za-z])-?(nan|inf)(?![A-Za-z])")
#: The budget of examples is fixed; IRONCAL_FUZZ_SCALE=20 explores twenty times as many (a deep run by hand).
SCALE = float(os.environ.get("IRONCAL_FUZZ_SCALE", "1"))
FUZZ = settings(max_examples=int(40 * SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> dict:
    """A valid recording (300 samples, every column) and a calibration of it with most optional keys."""
    folder = tmp_path_factory.mktemp("base")
    rec, cal = folder / "rec.csv", folder / "cal.json"
    quiet = io.StringIO()
    assert main(["simulate", "--samples", "300", "--seed", "4", "-o", str(rec)], out=quiet, err=quiet) == 0
    fit = ["fit", str(rec), "--lat", "33.97", "--lon", "-6.89", "--date", "2024-01-01", "--accel-cal", "six"]
    assert main([*fit, "-o", str(cal)], out=quiet, err=quiet) == 0, quiet.getvalue()
    return {"recording": rec.read_bytes(), "calibration": json.loads(cal.read_text())}


# ---------------------------------------------------------------- mutations

#: Values a number in a file is replaced by: magnitudes, non-numbers, the wrong types.
CELLS = ["1e308", "-1e308", "1e50", "1e-300", "0", "nan", "inf", "-inf", "abc", "", "9" * 400, "0x10", "1,5", "½"]
JSON_VALUES = [
    "abc",
    None,
    True,
    -1,
    0,
    1e308,
    -1e308,
    1e-320,
    10**400,
    [],
    [1, 2],
    [[1, 2, 3]] * 3,
    {},
    {"a": 1},
    [float("nan")] * 3,
    float("nan"),
    float("inf"),
]


@st.composite
def recordings(draw, original: bytes) -> bytes:
    """A mutated recording: cells replaced, rows cut or doubled, a header changed, the text truncated or
    re-encoded, the magnetometer scaled to extremes."""
    lines = original.decode().split("\n")
    data = [i for i, line in enumerate(lines) if line[:1].isdigit() or line[:1] == "-"]
    kind = draw(
        st.sampled_from(["cell", "cells", "ragged", "rows", "scale", "still", "header", "units", "bytes", "truncate"])
    )
    if kind in ("cell", "cells"):
        for _ in range(1 if kind == "cell" else draw(st.integers(2, 20))):
            i = draw(st.sampled_from(data))
            cells = lines[i].split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(st.sampled_from(CELLS))
            lines[i] = ",".join(cells)
    elif kind == "ragged":
        i = draw(st.sampled_from(data))
        lines[i] = lines[i] + ",1" if draw(st.booleans()) else lines[i].rsplit(",", 1)[0]
    elif kind == "rows":
        keep = draw(st.integers(0, 15))
        lines = lines[: data[0]] + lines[data[0] : data[0] + keep] + [""]
    elif kind == "scale":
        factor = draw(st.sampled_from([1e100, 1e-100, 1e200, -1e30, 1e-12, 0.0]))
        for i in data:
            cells = lines[i].split(",")
            cells[1:4] = [repr(float(c) * factor) for c in cells[1:4]]
            lines[i] = ",".join(cells)
    elif kind == "still":
        lines = lines[: data[0]] + [lines[data[0]]] * 200 + [""]
    elif kind == "header":
        h = data[0] - 1
        lines[h] = draw(st.sampled_from(["", "mx,my", "a,b,c,d", lines[h].replace("mx", "ax"), lines[h] + ",mx"]))
    elif kind == "units":
        lines[1] = draw(st.sampled_from(["# units: mag=xyz", "# units: mag=counts", "# units: mag", "# units: t=h"]))
    text = "\n".join(lines).encode()
    if kind == "bytes":
        at = draw(st.integers(0, len(text) - 1))
        junk = draw(st.sampled_from([b"\xff\xfe", b"\x00", b"\r", b"\xef\xbb\xbf", b"\xc3", "é".encode("utf-16")]))
        text = text[:at] + junk + text[at:]
    elif kind == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    return text


def _paths(doc, prefix=()):
    """Every path to a value in a JSON document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _set(doc, path, value, delete=False):
    for key in path[:-1]:
        doc = doc[key]
    if delete and isinstance(doc, dict):
        del doc[path[-1]]
    else:
        doc[path[-1]] = value


@st.composite
def calibrations(draw, original: dict) -> bytes:
    """A mutated calibration file: a value anywhere replaced (types, shapes, magnitudes, NaN, huge integers)
    or deleted, or the text truncated or re-encoded."""
    doc = json.loads(json.dumps(original))
    paths = [p for p in _paths(doc) if p]
    kind = draw(st.sampled_from(["value", "value", "value", "delete", "truncate", "bytes", "digits"]))
    if kind in ("value", "delete"):
        path = draw(st.sampled_from(paths))
        _set(doc, path, draw(st.sampled_from(JSON_VALUES)), delete=kind == "delete")
    text = json.dumps(doc, indent=1).encode()
    if kind == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif kind == "bytes":
        at = draw(st.integers(0, len(text) - 1))
        text = text[:at] + draw(st.sampled_from([b"\xff", b"\x00", b"{", b"]", b"\xef\xbb\xbf"])) + text[at:]
    elif kind == "digits":  # a number of thousands of digits anywhere a number is
        numbers = list(re.finditer(rb"-?\d+\.?\d*(e[-+]?\d+)?", text))
        m = draw(st.sampled_from(numbers))
        text = text[: m.start()] + b"9" * draw(st.sampled_from([400, 5000])) + text[m.end() :]
    return text


# ---------------------------------------------------------------- the checks


def run_checked(argv: list[str], folder: Path, inputs: set[str], missing=None):
    """Run ``ironcal argv`` in-process and check the promises; returns the exit code."""
    out, err = io.StringIO(), io.StringIO()
    code = main(argv, out=out, err=err)
    text, errors = out.getvalue(), err.getvalue()
    assert code in (0, 2, 3), f"{argv}: exit {code}\n{errors}"
    assert "Traceback" not in errors and "internal error" not in errors, errors
    written = sorted(p.name for p in folder.iterdir() if p.name not in inputs)
    if code != 0:
        lines = errors.strip().splitlines()
        assert lines and lines[0].startswith("ironcal: error: "), errors
        assert len(lines) == 1 or (len(lines) == 2 and lines[1].startswith("  hint: ")), errors
        assert written == [], f"{argv}: left {written} after exit {code}"
        return code
    assert not NON_FINITE.search(text), f"{argv}: non-finite number printed:\n{text}"
    for name in written:
        _no_non_finite(folder / name, missing)
    return code


def _no_non_finite(path: Path, missing) -> None:
    if path.is_dir():
        for child in path.iterdir():
            if child.suffix in (".json", ".html"):
                _no_non_finite(child, missing)
        return
    if path.suffix == ".json":
        json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{path}: {c} written"))
        return
    if path.suffix in (".bin",):
        return
    rows = [line for line in path.read_text(errors="replace").splitlines() if not line.startswith(("#", "//"))]
    if path.suffix == ".html":
        rows = [re.sub(r"<[^>]+>|data:image[^\"']+", " ", line) for line in rows]
    for k, line in enumerate(rows):
        if NON_FINITE.search(line):
            allowed = missing is not None and path.suffix == ".csv" and 0 < k <= len(missing) and missing[k - 1]
            assert allowed, f"{path}: non-finite number written: {line[:200]}"


def _folder(files: dict[str, bytes]) -> Path:
    folder = Path(tempfile.mkdtemp(prefix="ironcal-fuzz-"))
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return folder


def _overflow_of(path: Path):
    """The samples whose heading is the documented nan (overflowed, or no magnetometer's reading: see
    ironcal.fit.extreme) of a recording ironcal reads (None when it cannot)."""
    from ironcal.errors import IroncalError
    from ironcal.fit.extreme import extreme_samples
    from ironcal.recording import read_recording

    try:
        rec = read_recording(path)
        overflow = np.zeros(len(rec), bool) if rec.overflow is None else rec.overflow
        return overflow | extreme_samples(rec.mag, rec.mag_units, overflow).mask
    except IroncalError:
        return None


# ---------------------------------------------------------------- the fuzz tests

RECORDING_COMMANDS = [
    ["fit", "{rec}", "-o", "{out}.json"],
    ["fit", "{rec}", "--method", "paper", "-o", "{out}.json"],
    ["fit", "{rec}", "--method", "li-griffiths", "--json"],
    ["apply", "{cal}", "{rec}", "-o", "{out}.csv"],
    ["heading", "{cal}", "{rec}", "-o", "{out}.csv"],
    ["noise", "{rec}", "--json"],
    ["filter", "{rec}", "--cutoff", "5", "--rate", "100", "-o", "{out}.csv"],
    ["check", "{cal}", "{rec}", "--no-reference"],
    ["axes", "detect", "{rec}"],
    ["export", "{cal}", "--to", "px4", "--data", "{rec}", "-o", "{out}.params"],
]

CALIBRATION_COMMANDS = [
    ["apply", "{cal}", "{rec}", "-o", "{out}.csv"],
    ["heading", "{cal}", "{rec}", "-o", "{out}.csv"],
    ["noise", "{rec}", "--cal", "{cal}"],
    ["check", "{cal}", "{rec}", "--no-reference"],
    ["upload", "{cal}", "--port", "/dev/nonexistent"],
    *(
        ["export", "{cal}", "--to", target, "-o", "{out}." + ext]
        for target, ext in (
            ("ardupilot", "param"),
            ("px4", "params"),
            ("adafruit", "json"),
            ("motioncal", "bin"),
            ("c", "h"),
            ("ros", "yaml"),
            ("json", "json"),
            ("csv", "csv"),
        )
    ),
    ["export", "{cal}", "--to", "betaflight", "--counts-per-uT", "6.667"],
]


def _run_case(files: dict[str, bytes], template: list[str]) -> int:
    folder = _folder(files)
    try:
        names = {"rec": str(folder / "rec.csv"), "cal": str(folder / "cal.json"), "out": str(folder / "out")}
        argv = [part.format(**names) for part in template]
        missing = _overflow_of(folder / "rec.csv") if template[0] == "heading" else None
        try:
            return run_checked(argv, folder, set(files), missing)
        except AssertionError as exc:  # keep the case: its files and the command
            kept = Path(tempfile.gettempdir()) / "ironcal-fuzz-failure"
            shutil.rmtree(kept, ignore_errors=True)
            shutil.copytree(folder, kept)
            (kept / "argv.txt").write_text(" ".join(argv) + "\n")
            raise AssertionError(f"{exc}\n(the case is kept in {kept})") from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@FUZZ
@given(data=st.data())
def test_every_command_on_a_mutated_recording_keeps_its_promises(base, data):
    recording = data.draw(recordings(base["recording"]))
    command = data.draw(st.sampled_from(RECORDING_COMMANDS))
    calibration = json.dumps(base["calibration"]).encode()
    _run_case({"rec.csv": recording, "cal.json": calibration}, command)


@settings(FUZZ, max_examples=int(80 * SCALE))
@given(data=st.data())
def test_every_command_on_a_mutated_calibration_keeps_its_promises(base, data):
    calibration = data.draw(calibrations(base["calibration"]))
    command = data.draw(st.sampled_from(CALIBRATION_COMMANDS))
    _run_case({"rec.csv": base["recording"], "cal.json": calibration}, command)


@settings(FUZZ, max_examples=int(4 * SCALE))
@given(data=st.data())
def test_the_report_on_mutated_files_keeps_its_promises(base, data):
    if data.draw(st.booleans()):
        files = {"rec.csv": data.draw(recordings(base["recording"])), "cal.json": json.dumps(base["calibration"])}
    else:
        files = {"rec.csv": base["recording"], "cal.json": data.draw(calibrations(base["calibration"]))}
    files = {k: v.encode() if isinstance(v, str) else v for k, v in files.items()}
    _run_case(files, ["report", "{cal}", "{rec}", "-o", "{out}"])


# ---------------------------------------------------------------- the examples of issue 16, each a regression test


def _cal_with(base, path, value) -> bytes:
    doc = json.loads(json.dumps(base["calibration"]))
    _set(doc, path, value)
    return json.dumps(doc).encode()


@pytest.mark.parametrize("command", ["heading", "report", "noise", "apply", "check"])
@pytest.mark.parametrize(
    "path, value",
    [
        (("field", "declination_deg"), "abc"),
        (("accelerometer_calibration", "offset"), [float("nan"), 0.0, 0.0]),
        (("n_samples",), 10**1000),
        (("field_norm",), 10**1000),
    ],
)
def test_hostile_calibration_files_are_refused_when_read(base, command, path, value):
    template = {
        "heading": ["heading", "{cal}", "{rec}", "-o", "{out}.csv"],
        "report": ["report", "{cal}", "{rec}", "-o", "{out}"],
        "noise": ["noise", "{rec}", "--cal", "{cal}"],
        "apply": ["apply", "{cal}", "{rec}", "-o", "{out}.csv"],
        "check": ["check", "{cal}", "{rec}", "--no-reference"],
    }[command]
    assert _run_case({"rec.csv": base["recording"], "cal.json": _cal_with(base, path, value)}, template) == 2


def test_an_integer_of_thousands_of_digits_is_refused(base):
    text = json.dumps(base["calibration"]).replace('"n_samples": 300', '"n_samples": ' + "9" * 5000).encode()
    assert _run_case({"rec.csv": base["recording"], "cal.json": text}, ["heading", "{cal}", "{rec}", "-o", "x"]) == 2


@pytest.mark.parametrize("value", ["1e308", "1e50", "-1e200"])
@pytest.mark.parametrize("method", ["auto", "paper", "li-griffiths", "ml"])
def test_one_extreme_sample_is_left_out_counted_and_warned_about(base, tmp_path, run_cli, value, method):
    lines = base["recording"].decode().split("\n")
    cells = lines[10].split(",")
    cells[2] = value
    lines[10] = ",".join(cells)
    rec = tmp_path / "rec.csv"
    rec.write_text("\n".join(lines))
    r = run_cli("fit", rec, "--method", method, "-o", tmp_path / "cal.json")
    assert r.code == 0, r.err
    doc = json.loads((tmp_path / "cal.json").read_text())
    assert doc["n_rejected"]["extreme"] == 1 and 7 in doc["outliers"]["indices"]  # line 11 is row 7
    assert any("far outside the others" in w and "line 11" in w for w in doc["warnings"])
    assert math.isfinite(doc["residuals"]["after"]["std"])


def test_numerical_failures_are_calibration_errors_with_a_reason():
    from ironcal.errors import CalibrationError, IroncalError
    from ironcal.fit.auto import fit_auto
    from ironcal.fit.failures import numerical_failures
    from ironcal.fit.merayo import fit_paper

    @numerical_failures
    def singular():
        return np.linalg.inv(np.zeros((3, 3)))

    with pytest.raises(CalibrationError, match="the fit failed numerically .*Singular matrix"):
        singular()
    rng = np.random.default_rng(1)
    points = rng.normal(size=(200, 3))
    points[0] = 1e308  # straight to the fits, past the pre-filter: an error with its reason, not LinAlgError
    for fit in (fit_paper, fit_auto):
        with pytest.raises(IroncalError):
            fit(points)


def test_the_option_parsers_refuse_absurd_values(run_cli):
    r = run_cli("acquire", "--port", "/dev/nonexistent", "--baud", "1000000000000", "-o", "x.csv")
    assert r.code == 2 and "--baud" in r.err and "not a serial speed" in r.err
    r = run_cli("device-sim", "--pty", "--duration", "nan")
    assert r.code == 2 and "--duration" in r.err and "not a finite number" in r.err
