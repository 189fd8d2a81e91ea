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
