"""The vector parser of plain CSV blocks (ironcal.csv_parse) gives exactly the doubles of ``float``, or refuses."""

import io
import random

import numpy as np
import pytest

from ironcal import csv_region
from ironcal.csv_parse import parse_block
from ironcal.recording import read_recording


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    return got.shape == want.shape and np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.parametrize(
    "field",
    [
        "0", "-0", "+0", "0.0", "-0.0", ".5", "-.5", "5.", "-5.", "007", "123456789012345", "-123456789012345",
        "1.23456789012345", "9007199254740.99", "900719925474099.", "-9007199254740.9", "0.00000000000001",
        "1e5", "1E5", "1.e5", "+.5e-3", "-6.08825086e-05", "+1.5E+07", "-0e0", "1e22", "1e-18", "1e23", "99e-08",
        "123456789e-13", "1.5e000", "-49.2608204", "13.65", "1e26", "1e-400", "2.5e100", "1e+100", "-1.23456789e-300",
    ],
)  # fmt: skip
def test_a_field_parses_to_the_double_float_gives(field):
    got = parse_block(f"{field}\n".encode(), 1, ",")
    assert got is not None and _same(got, np.array([[float(field)]]))


@pytest.mark.parametrize(
    "field",
    [
        "", ".", "-", "+", "-.", "e5", "-e5", ".e5", "1e", "1e-", "1e+", "1e5.5", "1e5e5", "1ee5", "1e--5", "1-e5",
        "1..2", "--1", "1-2", "1+", "nan", "inf", "-inf", " 1", "1 ", "1_0", "0x1", "12345678901234567",
        "9007199254740993", "1e400", "١",
    ],
)  # fmt: skip
def test_anything_else_is_refused(field):
    assert parse_block(f"{field}\n".encode(), 1, ",") is None


def test_rows_must_have_the_columns_and_end_with_a_newline():
    assert _same(parse_block(b"1,2\n3,4\n", 2, ","), np.array([[1.0, 2], [3, 4]]))
    assert _same(parse_block(b"1\t2\n3\t4\n", 2, "\t"), np.array([[1.0, 2], [3, 4]]))
    for bad in (b"1,2\n3\n", b"1,2\n3,4", b"1,2,\n3,4,\n", b"1;2\n3,4\n", b"1,2\n\n3,4\n", b"1,2\r\n3,4\r\n", b""):
        assert parse_block(bad, 2, ",") is None, bad


def _field(rng: random.Random) -> str:
    sign = rng.choice(["-", "+", "", "", ""])
    kind = rng.random()
    if kind < 0.25:
        return sign + "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 14)))
    if kind < 0.5:
        whole = rng.randint(0, 13)
        places = rng.randint(0 if whole else 1, 14 - whole)
        digits = "".join(rng.choice("0123456789") for _ in range(whole + places))
        return f"{sign}{digits[:whole]}.{digits[whole:]}"
    if kind < 0.75:
        return f"{rng.uniform(-1e4, 1e4):.9g}"
    if kind < 0.9:
        return f"{rng.uniform(-1, 1) * 10.0 ** rng.randint(-30, 30):.{rng.randint(0, 8)}{rng.choice('eEg')}}"
    return f"{rng.uniform(-1e5, 1e5):.{rng.randint(0, 8)}f}"


def test_random_blocks_parse_exactly_or_are_refused_whole():
    rng = random.Random(3)
    parsed = 0
    for _ in range(3000):
        ncols = rng.randint(1, 12)
        text = "".join(",".join(_field(rng) for _ in range(ncols)) + "\n" for _ in range(rng.randint(1, 8)))
        want = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2)
        got = parse_block(text.encode(), ncols, ",")
        if got is not None:
            parsed += 1
            assert _same(got, want), text
    assert parsed > 1000  # the rest hold a field past the fast path (long, or many exponents)


def test_a_recording_read_in_many_blocks_is_what_loadtxt_reads(tmp_path, monkeypatch):
    monkeypatch.setattr(csv_region, "PARSE_BYTES", 100)
    rng = np.random.default_rng(4)
    values = rng.normal(size=(500, 6)) * 10.0 ** rng.integers(-7, 7, size=(500, 6))
    values[7, 2] = np.round(values[7, 2], 2)
    path = tmp_path / "r.csv"
    text = "mx,my,mz,ax,ay,az\n" + "".join(",".join(f"{v:.17g}" for v in row) + "\n" for row in values)
    path.write_text(text)
    rec = read_recording(path)
    assert _same(rec.mag, values[:, :3]) and _same(rec.accel, values[:, 3:])
    path.write_text(text.rstrip("\n"))  # no newline after the last row
    assert _same(read_recording(path).mag, values[:, :3])
