"""The vector formatter of ironcal.csv_write writes exactly what Python's ``%`` (and so ``numpy.savetxt``) writes."""

import io

import numpy as np
import pytest

from ironcal.csv_write import format_block, write_table

SPECIAL = [
    0.0, -0.0, 1.0, -1.0, 0.5, 2.5, 0.125, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 1e-5, 1e-4, 9.99999999e-5, 9.999999995e-5,
    123456789.0, 1234567890.0, 999999999.5, 999999999.4, 1e9, 1e8, 99999999.95, 12345678.25, 1234567885.0, 100.0,
    1e-6, 13.65, -2.85, 40.4, -49.2608204, 1e-14, 1e-15, 1e22, 1e30, 1e31, 5e-324, 1.7976931348623157e308,
    np.nan, np.inf, -np.inf, 359.9999995, -0.0000004, 0.0000005, 1.0000005,
]  # fmt: skip


def _python(block: np.ndarray, fmt: str) -> str:
    return "".join(",".join(fmt % v for v in row) + "\n" for row in block.tolist())


@pytest.mark.parametrize("fmt", ["%.9g", "%.6f", "%.3g", "%.1g", "%.2f", "%.0f"])
def test_special_values_are_written_as_python_writes_them(fmt):
    values = np.array(SPECIAL)
    for block in (values.reshape(-1, 1), values[: len(values) // 5 * 5].reshape(-1, 5)):
        got = format_block(block, fmt)
        assert got is None or got == _python(block, fmt)
    moderate = values[np.abs(values) < 1e8][:, None]
    assert format_block(moderate, fmt) == _python(moderate, fmt)


@pytest.mark.parametrize("seed", range(4))
def test_random_tables_are_written_as_python_writes_them(seed):
    rng = np.random.default_rng(seed)
    tables = [
        rng.normal(size=(300, 3)) * 10.0 ** rng.integers(-16, 20, size=(300, 3)),
        np.round(rng.normal(size=(300, 4)) * 100, int(rng.integers(0, 7))),
        rng.integers(-(10**9), 10**9, size=(300, 2)).astype(float),
        rng.uniform(-180, 360, size=(300, 5)),
        rng.integers(-(2**20), 2**20, size=(300, 3)) / 2.0 ** rng.integers(0, 30),
    ]
    for table in tables:
        for fmt in ("%.9g", "%.6f", "%.4g"):
            out = io.StringIO()
            write_table(out, table, fmt=fmt)
            assert out.getvalue() == _python(table, fmt), fmt


def test_a_value_too_long_for_the_vector_path_sends_the_block_to_python():
    block = np.array([[1.5e300, 2.0]])
    assert format_block(block, "%.6f") is None
    out = io.StringIO()
    write_table(out, block, fmt="%.6f")
    assert out.getvalue() == _python(block, "%.6f")


@pytest.mark.parametrize("as_columns", [False, True], ids=["table", "columns"])
def test_check_finite_names_the_first_row_that_is_not_a_number_and_allows_the_missing_ones(as_columns):
    from ironcal.csv_write import check_finite, check_finite_columns
    from ironcal.errors import CalibrationError

    def check(table, **kw):
        if as_columns:
            check_finite_columns([table[:, j] for j in range(table.shape[1])], "out.csv", "a heading", **kw)
        else:
            check_finite(table, "out.csv", "a heading", **kw)

    table = np.arange(30.0).reshape(10, 3)
    table[4, 2], table[6, 0] = np.nan, np.inf
    with pytest.raises(CalibrationError, match=r"sample 5: an overflow"):
        check(table)
    missing = np.zeros(10, dtype=bool)
    missing[4] = True  # row 5's nan is the documented "no value": the infinity of row 7 is still refused
    with pytest.raises(CalibrationError, match=r"sample 7: an overflow"):
        check(table, missing=missing)
    table[6, 0] = 1.0
    check(table, missing=missing)
    with pytest.raises(CalibrationError):
        check(table)
    check_finite(table[:, 0], "out.csv")  # one column, all finite


def test_write_columns_is_write_table_of_the_stacked_columns():
    from ironcal.csv_write import write_columns

    rng = np.random.default_rng(2)
    table = rng.normal(size=(40000, 4)) * 100
    for fmt in ("%.9g", "%.6f", "%.3e"):
        by_table, by_columns = io.StringIO(), io.StringIO()
        write_table(by_table, table, fmt=fmt)
        write_columns(by_columns, [table[:, j] for j in range(4)], fmt=fmt)
        assert by_columns.getvalue() == by_table.getvalue()
    with pytest.raises(ValueError, match="one length"):
        write_columns(io.StringIO(), [np.zeros(3), np.zeros(4)])
    out = io.StringIO()
    write_table(out, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], fmt="%.1f")  # a list is rows, as numpy reads it
    assert out.getvalue() == "1.0,2.0,3.0\n4.0,5.0,6.0\n"


def test_apply_of_a_sample_whose_calibrated_value_overflows_writes_nothing(tmp_path, run_cli):
    rec, cal, out = tmp_path / "r.csv", tmp_path / "cal.json", tmp_path / "applied.csv"
    run = run_cli("simulate", "--preset", "paper", "--samples", "400", "--seed", "3", "-o", rec)
    assert run.code == 0, run.err
    assert run_cli("fit", rec, "--method", "paper", "--field", "40.4", "-o", cal).code == 0  # µT to µT
    rows = rec.read_text().splitlines()
    header = next(i for i, line in enumerate(rows) if line.startswith("t,") or line.startswith("mx"))
    names = rows[header].split(",")
    cells = rows[header + 5].split(",")
    for axis in ("mx", "my", "mz"):
        cells[names.index(axis)] = "1.7e308"  # finite, but not once calibrated
    rows[header + 5] = ",".join(cells)
    rec.write_text("\n".join(rows) + "\n")
    r = run_cli("apply", cal, rec, "-o", out)
    assert r.code == 3 and "not a finite number" in r.err and "nothing was written" in r.err, r.err
    assert not out.exists() and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
