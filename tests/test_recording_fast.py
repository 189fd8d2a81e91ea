"""The plain-region reader (ironcal.csv_region) gives what the line-by-line reader gives, errors included."""

import numpy as np
import pytest

from ironcal import csv_region
from ironcal.errors import InputError
from ironcal.recording import Recording, read_recording, write_recording

LAYOUTS = [
    "1 2 3\n4 5 6\n",
    "1,2,3\n4,5,6",
    "1;2;3\n4;5;6\n",
    "1, 2, 3\n4, 5, 6\n",
    "1,2,3,\n4,5,6,\n",
    "1,2,3, \n4,5,6,\n",
    "1,2,3,\n4,5,6\n",
    "1,2,3,\n4,5,6,7,\n",
    "1,2,3,\n4,5,\n",
    "\ufeffmx,my,mz\n1,2,3\n",
    "Fs,50\n# units: mag=uT\nmx,my,mz\n1,2,3\n4,5,6\n",
    "mx,my,mz\r\n1,2,3\r\n4,5,6\r\n",
    "1 2 3\n# a comment\n4 5 6\n",
    "1 2 3\n\n4 5 6\n",
    "1 2 3\n4 5 6\n   ",
    "1 2 3\n4 5 6\n\n",
    "1 2 3\n4 x 6\n",
    "1,2,3\n4,5,nan\n",
    "1 2 3\n4 5\n",
    "1 2 3\n4 5 6 7\n",
    "mx (µT),my (µT),mz (µT)\n1,2,3\n",
    "1,2,3\n4,5,6 µ\n",
    "1e-5,2.5E+3,-.5\n+1,5.,0x1\n",
    "1,,3\n",
]


def read_both(path):
    """read_recording with the plain-region reader, and with it switched off."""
    out = []
    for fast in (True, False):
        with pytest.MonkeyPatch.context() as mp:
            if not fast:
                mp.setattr(csv_region, "scan", lambda *a, **k: None)
            try:
                out.append(read_recording(path))
            except InputError as exc:
                out.append((str(exc), exc.where))
    return out


@pytest.mark.parametrize("text", LAYOUTS)
def test_plain_region_reader_agrees_with_the_line_reader(tmp_path, text):
    path = tmp_path / "r.csv"
    path.write_bytes(text.encode())
    fast, slow = read_both(path)
    if isinstance(slow, tuple):
        assert fast == slow
    else:
        assert np.array_equal(fast.mag, slow.mag) and fast.mag_units == slow.mag_units
        assert fast.line_numbers.tolist() == slow.line_numbers.tolist()


def test_a_bad_value_deep_in_a_large_file_is_named_by_line_and_column(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / "big.csv"
    write_recording(path, Recording(mag=rng.normal(size=(100_000, 3)), mag_units="uT", source="test"))
    lines = path.read_text().splitlines()
    lines[80_003] = lines[80_003].rsplit(",", 1)[0] + ",abc"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="'abc' is not a number") as info:
        read_recording(path)
    column = len(lines[80_003]) - 2
    assert info.value.where == f"{path}:80004:{column}"


def test_region_scan_counts_rows_across_blocks(tmp_path, monkeypatch):
    monkeypatch.setattr(csv_region, "BLOCK_BYTES", 7)
    path = tmp_path / "r.csv"
    path.write_text("mx,my,mz\n" + "".join(f"{i},{i + 1},{i + 2},\n" for i in range(50)))
    rec = read_recording(path)
    assert rec.mag[-1].tolist() == [49, 50, 51] and rec.line_numbers[-1] == 51


@pytest.mark.parametrize("fmt", ["%.9g", "%.6f"])
def test_write_table_writes_what_savetxt_writes(fmt):
    import io

    from ironcal.csv_write import BLOCK_ROWS, write_table

    rng = np.random.default_rng(2)
    table = rng.normal(size=(BLOCK_ROWS + 5, 4)) * 10.0 ** rng.integers(-8, 8, size=(BLOCK_ROWS + 5, 4))
    table[0, 0], table[1, 1] = np.nan, -0.0
    ours, theirs = io.StringIO(), io.StringIO()
    write_table(ours, table, fmt=fmt)
    np.savetxt(theirs, table, fmt=fmt, delimiter=",")
    assert ours.getvalue() == theirs.getvalue()


def test_time_series_envelope_keeps_every_extreme_and_few_points():
    from ironcal.report.figures import envelope

    x = np.arange(1_000_003, dtype=float)
    y = np.sin(x / 5000.0) + (x == 123_457) * 9.0
    xs, ys = envelope(x, y, 20_000)
    assert len(xs) <= 20_010 and ys.max() == y.max() and ys.min() == y.min()
    assert xs[0] == 0 and xs[-1] == x[-1] and np.all(np.diff(xs) >= 0)
    short = np.arange(10.0)
    assert envelope(short, short, 20_000)[1] is short
