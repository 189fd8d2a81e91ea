"""The compiled CSV routines (ironcal.csv_native) give exactly Python's doubles and Python's text, or refuse.

Their references are independent of them: ``float`` (CPython's own correctly rounded strtod) for the
parser, Python's ``%`` for the formatter; and the numpy paths they stand in for give the same.
"""

import io
import os
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ironcal import csv_native, csv_parse, csv_region, csv_write

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src" / "ironcal" / "csv_native.c"
HAS_COMPILER = any(shutil.which(cc) for cc in ("cc", "gcc", "clang"))

needs_library = pytest.mark.skipif(csv_native.LIBRARY is None, reason="the compiled CSV library is not built here")


def _python(block: np.ndarray, fmt: str) -> str:
    return "".join(",".join(fmt % v for v in row) + "\n" for row in block.tolist())


def _formatted(block: np.ndarray, fmt: str, delimiter: str = ",") -> bool:
    """Whether the library writes ``block`` as Python does; it may leave (None) a ``%f`` block holding a value
    beyond its fast path (|x|·10^N ≥ 2^52: up to 325 characters, past its buffer of 24 a value)."""
    got = csv_native.format_block(block, fmt[-1], int(fmt[2:-1]), delimiter)
    if got is None:
        finite = np.abs(block[np.isfinite(block)])
        return fmt.endswith("f") and bool(finite.size) and finite.max() >= 2.0**52 / 10.0 ** int(fmt[2:-1])
    return got == _python(block, fmt) if delimiter == "," else got == delimiter.join(fmt % v for v in block[0]) + "\n"


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    return got.shape == want.shape and np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


def test_the_library_is_built_and_used_where_there_is_a_compiler():
    if not HAS_COMPILER:
        pytest.skip("no C compiler here: ironcal runs its numpy paths (tested by test_csv_parse, test_csv_write)")
    assert csv_native.LIBRARY is not None, "pip install -e . should have compiled src/ironcal/_csv_native.so"


@needs_library
def test_a_library_of_another_version_or_switched_off_is_not_used(monkeypatch):
    monkeypatch.setattr(csv_native, "VERSION", csv_native.VERSION + 1)
    assert csv_native._load() is None
    monkeypatch.undo()
    monkeypatch.setenv(csv_native.PURE_PYTHON_VARIABLE, "1")
    assert csv_native._load() is None
    monkeypatch.setenv(csv_native.PURE_PYTHON_VARIABLE, "0")
    assert csv_native._load() is not None


# ------------------------------------------------------------------------------------------------ formatting

SPECIAL = [
    0.0, -0.0, 1.0, -1.0, 0.5, 1.5, 2.5, 0.125, 0.375, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 1e-5, 1e-4, 9.99999999e-5,
    9.999999995e-5, 123456789.0, 1234567890.0, 999999999.5, 999999999.4, 1e9, 1e8, 99999999.95, 12345678.25,
    1234567885.0, 100.0, 1e-6, 13.65, -2.85, 40.4, -49.2608204, 1e-14, 1e-15, 1e15, 1e16, 1e22, 1e23, 1e30,
    5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308, np.nan, -np.nan, np.inf,
    -np.inf, 359.9999995, -0.0000004, 0.0000005, 1.0000005, 4503599627370495.5, 4503599627370496.0, 0.0001,
    0.00001, 99999.95, 9.5, 0.95, 0.095,
]  # fmt: skip
FORMATS = ["%.9g", "%.6f", "%.3g", "%.1g", "%.15g", "%.2f", "%.0f", "%.15f", "%.4f"]


@needs_library
@pytest.mark.parametrize("fmt", FORMATS)
def test_special_values_are_written_as_python_writes_them(fmt):
    values = np.array(SPECIAL)
    kind, digits = fmt[-1], int(fmt[2:-1])
    for block in (values.reshape(-1, 1), values[: len(values) // 4 * 4].reshape(-1, 4)):
        assert _formatted(block, fmt)
    moderate = values[~(np.abs(values) >= 1e8)][:, None]  # nan kept
    assert csv_native.format_block(moderate, kind, digits, ",") == _python(moderate, fmt)


@needs_library
@pytest.mark.parametrize("seed", range(4))
def test_random_tables_are_written_as_python_writes_them(seed):
    rng = np.random.default_rng(seed)
    tables = [
        rng.normal(size=(2000, 3)) * 10.0 ** rng.integers(-30, 30, size=(2000, 3)),
        np.round(rng.normal(size=(2000, 4)) * 100, int(rng.integers(0, 7))),
        rng.integers(-(10**15), 10**15, size=(500, 2)).astype(float),
        rng.uniform(-180, 360, size=(2000, 5)),
        rng.integers(-(2**20), 2**20, size=(2000, 3)) / 2.0 ** rng.integers(0, 30),  # exact binary ties
        (rng.integers(-(10**6), 10**6, size=(2000, 3)) + 0.5) / 10.0 ** rng.integers(0, 8),  # decimal near-ties
    ]
    for table in tables:
        for fmt in FORMATS:
            assert _formatted(table, fmt), fmt


@needs_library
@settings(max_examples=400, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=12),
    st.sampled_from(FORMATS),
    st.sampled_from([",", ";", "\t", " "]),
)
def test_any_doubles_are_written_as_python_writes_them(values, fmt, delimiter):
    assert _formatted(np.array(values).reshape(1, -1), fmt, delimiter)


@needs_library
def test_formats_beyond_the_library_are_refused():
    block = np.ones((2, 2))
    assert csv_native.format_block(block, "g", 2**32 + 9, ",") is None  # not wrapped to 9 by C's int
    out = io.StringIO()
    with pytest.raises((ValueError, OverflowError)):  # Python's own refusal, as before the library
        csv_write.write_table(out, block, fmt="%.4294967305g")
    assert csv_native.format_block(block, "g", 16, ",") is None
    assert csv_native.format_block(block, "g", 0, ",") is None
    assert csv_native.format_block(block, "f", 16, ",") is None
    assert csv_native.format_block(block, "e", 6, ",") is None
    assert csv_native.format_block(block, "g", 9, ";;") is None


@needs_library
def test_a_long_value_that_does_not_fit_the_buffer_is_left_to_python():
    block = np.full((3, 2), 1.5e300)
    assert csv_native.format_block(block, "f", 6, ",") is None
    out = io.StringIO()
    csv_write.write_table(out, block, fmt="%.6f")
    assert out.getvalue() == _python(block, "%.6f")


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_write_table_is_savetxt_with_either_implementation(native, monkeypatch):
    if native and csv_native.LIBRARY is None:
        pytest.skip("the compiled CSV library is not built here")
    if not native:
        monkeypatch.setattr(csv_native, "LIBRARY", None)
    rng = np.random.default_rng(7)
    table = rng.normal(size=(40000, 3)) * 50  # several blocks
    table[5, 1] = np.nan
    for fmt in ("%.9g", "%.6f", "%.3e"):
        out, want = io.StringIO(), io.StringIO()
        csv_write.write_table(out, table, fmt=fmt)
        np.savetxt(want, table, fmt=fmt, delimiter=",")
        assert out.getvalue() == want.getvalue(), fmt


# ------------------------------------------------------------------------------------------------ parsing

PLAIN = [
    "0", "-0", "+0", "0.0", "-0.0", ".5", "-.5", "5.", "-5.", "007", "123456789012345", "-123456789012345",
    "1.23456789012345", "9007199254740.99", "900719925474099.", "-9007199254740.9", "0.00000000000001",
    "1e5", "1E5", "1.e5", "+.5e-3", "-6.08825086e-05", "+1.5E+07", "-0e0", "1e22", "1e-18", "1e23", "99e-08",
    "123456789e-13", "1.5e000", "-49.2608204", "13.65", "1e26", "1e-400", "2.5e100", "1e+100", "-1.23456789e-300",
    # beyond numpy's fast path, strtod's: 17 digits, 2^53 + 1, repr of a double, a subnormal, 10^-22 exactly
    "12345678901234567", "9007199254740993", "17.279209603239302", "4.9406564584124654e-324", "1e-22",
    "0.1000000000000000055511151231257827", "123456789012345678901234567890", "0" * 70,
]  # fmt: skip
REFUSED = [
    "", ".", "-", "+", "-.", "e5", "-e5", ".e5", "1e", "1e-", "1e+", "1e5.5", "1e5e5", "1ee5", "1e--5", "1-e5",
    "1..2", "--1", "1-2", "1+", "nan", "inf", "-inf", " 1", "1 ", "1_0", "0x1", "1e400", "-1e309", "١", "1,5",
    "1" * 70,  # beyond the longest field handed to strtod
]  # fmt: skip


@needs_library
@pytest.mark.parametrize("field", PLAIN)
def test_a_field_parses_to_the_double_float_gives(field):
    got = csv_native.parse_block(f"{field}\n".encode(), 1, ",")
    assert got is not None and _same(got, np.array([[float(field)]]))


@needs_library
@pytest.mark.parametrize("field", REFUSED)
def test_anything_else_is_refused(field):
    assert csv_native.parse_block(f"{field}\n".encode(), 1, ",") is None


@needs_library
def test_an_exponent_too_long_to_count_is_not_cancelled_by_the_places():
    field = "0." + "0" * 99_999 + "1e1000000"  # float: inf, the places cancel the exponent's first digits only
    assert float(field) == float("inf") and csv_native.parse_block(f"{field}\n".encode(), 1, ",") is None
    exact = "0." + "0" * 99_998 + "1e99999"  # 10^-99999 · 10^99999, counted exactly
    assert _same(csv_native.parse_block(f"{exact}\n".encode(), 1, ","), np.array([[float(exact)]]))
    assert csv_native.parse_block(b"1e-1000000\n", 1, ",")[0, 0] == 0.0  # strtod's (a short field)


def _comma_locale(tmp_path, monkeypatch) -> bool:
    """Switch LC_NUMERIC to a locale whose decimal point is a comma: an installed one, else one compiled
    into ``tmp_path`` by glibc's localedef (from Debian's ``locales`` sources); False when neither can be."""
    import locale

    for name in ("de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8", "fr_FR.utf8"):
        try:
            locale.setlocale(locale.LC_NUMERIC, name)
            return True
        except locale.Error:
            continue
    if shutil.which("localedef") and Path("/usr/share/i18n/locales/de_DE").exists():
        subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8", str(tmp_path / "de_DE.UTF-8")], capture_output=True)
        if (tmp_path / "de_DE.UTF-8").is_dir():
            monkeypatch.setenv("LOCPATH", str(tmp_path))  # read by glibc's setlocale at the call
            try:
                locale.setlocale(locale.LC_NUMERIC, "de_DE.UTF-8")
                return True
            except locale.Error:
                pass
    return False


@needs_library
def test_a_locale_with_a_comma_for_a_point_leaves_formatting_to_python(tmp_path, monkeypatch):
    import locale

    previous = locale.setlocale(locale.LC_NUMERIC)
    if not _comma_locale(tmp_path, monkeypatch):
        pytest.skip("no locale with a decimal comma here, and none can be made (Debian: the locales package)")
    try:
        assert locale.localeconv()["decimal_point"] == ","
        block = np.array([[1e-310, 0.125, 1e17]])  # values the library gives to snprintf, which would write ','
        assert csv_native.format_block(block, "f", 2, ",") is None
        out = io.StringIO()
        csv_write.write_table(out, block, fmt="%.2f")
        assert out.getvalue() == _python(block, "%.2f")
        assert csv_native.parse_block(b"17.279209603239302\n", 1, ",") is None  # strtod would read a comma
    finally:
        locale.setlocale(locale.LC_NUMERIC, previous)


@needs_library
def test_rows_must_have_the_columns_and_end_with_a_newline():
    assert _same(csv_native.parse_block(b"1,2\n3,4\n", 2, ","), np.array([[1.0, 2], [3, 4]]))
    assert _same(csv_native.parse_block(b"1\t2\n3\t4\n", 2, "\t"), np.array([[1.0, 2], [3, 4]]))
    for bad in (b"1,2\n3\n", b"1,2\n3,4", b"1,2,\n3,4,\n", b"1;2\n3,4\n", b"1,2\n\n3,4\n", b"1,2\r\n3,4\r\n", b""):
        assert csv_native.parse_block(bad, 2, ",") is None, bad
    assert csv_native.parse_block(b"1.2.3\n", 1, ".") is None  # a delimiter that is part of a number


@needs_library
def test_random_blocks_parse_as_loadtxt_and_every_block_numpy_takes_is_taken():
    from test_csv_parse import _field  # the numpy parser's generator of fields

    rng = random.Random(5)
    for _ in range(3000):
        ncols = rng.randint(1, 12)
        text = "".join(",".join(_field(rng) for _ in range(ncols)) + "\n" for _ in range(rng.randint(1, 8)))
        want = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2)
        got = csv_native.parse_block(text.encode(), ncols, ",")
        assert got is not None and _same(got, want), text
        by_numpy = csv_parse.parse_block(text.encode(), ncols, ",")
        assert by_numpy is None or _same(by_numpy, got)


@needs_library
@settings(max_examples=400, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=8))
def test_any_double_written_by_repr_or_g_parses_back(values):
    for text in (",".join(repr(v) for v in values), ",".join(f"{v:.9g}" for v in values)):
        got = csv_native.parse_block((text + "\n").encode(), len(values), ",")
        assert got is not None and _same(got[0], np.array([float(t) for t in text.split(",")])), text


_GRAMMAR = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


@needs_library
@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="0123456789.-+eE,", min_size=1, max_size=40))
def test_arbitrary_text_parses_as_float_would_or_is_refused(text):
    fields = text.split(",")
    got = csv_native.parse_block((text + "\n").encode(), len(fields), ",")
    plain = all(_GRAMMAR.fullmatch(f) and np.isfinite(float(f)) for f in fields)
    if plain:
        assert got is not None and _same(got[0], np.array([float(f) for f in fields])), text
    else:
        assert got is None, text


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_a_recording_reads_the_same_with_either_implementation(native, tmp_path, monkeypatch):
    if native and csv_native.LIBRARY is None:
        pytest.skip("the compiled CSV library is not built here")
    if not native:
        monkeypatch.setattr(csv_native, "LIBRARY", None)
    monkeypatch.setattr(csv_region, "PARSE_BYTES", 1000)
    from ironcal.recording import read_recording

    rng = np.random.default_rng(4)
    values = rng.normal(size=(800, 6)) * 10.0 ** rng.integers(-7, 7, size=(800, 6))
    path = tmp_path / "r.csv"
    path.write_text("mx,my,mz,ax,ay,az\n" + "".join(",".join(repr(v) for v in row) + "\n" for row in values.tolist()))
    rec = read_recording(path)
    assert _same(rec.mag, values[:, :3]) and _same(rec.accel, values[:, 3:])


# ------------------------------------------------------------------------------------------------ the C source


def test_the_source_compiles_without_a_warning_under_gcc_and_clang(tmp_path):
    compilers = [cc for cc in ("gcc", "clang") if shutil.which(cc)]
    if not compilers:
        pytest.skip("neither gcc nor clang is installed")
    for cc in compilers:
        flags = ["-O2", "-std=c11", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow"]
        result = subprocess.run(
            [cc, *flags, "-Werror", "-ffp-contract=off", "-o", str(tmp_path / f"{cc}.so"), str(SOURCE), "-lm"],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 0, result.stderr


def test_the_source_passes_cppcheck():
    if not shutil.which("cppcheck"):
        pytest.skip("cppcheck is not installed")
    result = subprocess.run(
        ["cppcheck", "--quiet", "--error-exitcode=1", "--std=c11", "--enable=warning,style,performance,portability"]
        + ["--suppress=missingIncludeSystem", str(SOURCE)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr


@needs_library
def test_apply_and_heading_write_the_same_bytes_with_either_implementation(tmp_path):
    rec = tmp_path / "rec.csv"
    cal = tmp_path / "cal.json"
    ironcal = [sys.executable, "-m", "ironcal"]
    subprocess.run(
        [*ironcal, "simulate", "--preset", "paper", "--samples", "3000", "--seed", "2", "-o", str(rec)],
        check=True,
        capture_output=True,
    )
    subprocess.run([*ironcal, "fit", str(rec), "--method", "paper", "-o", str(cal)], check=True, capture_output=True)
    outputs = {}
    for mode in ("0", "1"):
        env = {**os.environ, csv_native.PURE_PYTHON_VARIABLE: mode}
        applied, heading = tmp_path / f"applied{mode}.csv", tmp_path / f"heading{mode}.csv"
        subprocess.run(
            [*ironcal, "apply", str(cal), str(rec), "-o", str(applied)], check=True, env=env, capture_output=True
        )
        subprocess.run(
            [*ironcal, "heading", str(cal), str(rec), "--declination", "3", "-o", str(heading)],
            check=True,
            env=env,
            capture_output=True,
        )
        outputs[mode] = (applied.read_bytes(), heading.read_bytes())
    assert outputs["0"] == outputs["1"]


def test_a_fuzzer_finds_no_difference_from_strtod_and_snprintf(tmp_path):
    """libFuzzer with AddressSanitizer and UndefinedBehaviorSanitizer over tests/fuzz_csv_native.c: the parser
    against strtod, the formatter against glibc's snprintf, for 15 s (``IRONCAL_FUZZ_SECONDS`` to change)."""
    if not shutil.which("clang"):
        pytest.skip("clang is not installed (Debian: clang and libclang-rt-N-dev give libFuzzer)")
    harness = ROOT / "tests" / "fuzz_csv_native.c"
    exe = tmp_path / "fuzz_csv_native"
    flags = ["-std=c11", "-g", "-O1", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all"]
    build = subprocess.run(
        [
            "clang",
            *flags,
            "-Wall",
            "-Wextra",
            "-Werror",
            "-ffp-contract=off",
            str(harness),
            str(SOURCE),
            "-lm",
            "-o",
            str(exe),
        ],
        capture_output=True,
        text=True,
    )
    if build.returncode != 0 and "fuzzer" in build.stderr and not exe.exists():
        pytest.skip(f"clang cannot link libFuzzer here: {build.stderr.strip()[-200:]}")
    assert build.returncode == 0, build.stderr
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    seeds = [b"\x00" + b"13.65,-2.85,40.4\n", b"\x01" + b"-0.444808994\t1e-05\n", b"\x02" + b"1e22,.5,-0\n"]
    seeds.append(np.array([0.1, -1e-300, 123456789.5, 2.5, 1e16, 5e-324]).tobytes())
    for i, seed in enumerate(seeds):
        (corpus / f"seed{i}").write_bytes(seed)
    seconds = os.environ.get("IRONCAL_FUZZ_SECONDS", "15")
    run = subprocess.run(
        [str(exe), f"-max_total_time={seconds}", "-max_len=512", "-timeout=5", "-rss_limit_mb=1024", str(corpus)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    done = re.search(r"Done (\d+) runs", run.stderr)
    assert done and int(done[1]) > 1000, run.stderr[-1000:]
