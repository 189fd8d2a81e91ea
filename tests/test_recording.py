"""Reading and writing CSV recordings: layouts, units, and an error for everything wrong."""

import numpy as np
import pytest

from ironcal.errors import InputError
from ironcal.recording import Recording, read_recording, write_recording


def write(tmp_path, text, name="data.csv", mode="w"):
    path = tmp_path / name
    if mode == "wb":
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def test_header_with_units_comment_and_all_columns(tmp_path):
    path = write(
        tmp_path,
        "# units: mag=nT accel=m/s2 gyro=rad/s\n"
        "t,mx,my,mz,ax,ay,az,gx,gy,gz,temp,hofl,other\n"
        "0.0,1000,2000,3000,0,0,-9.80665,0,0,3.14159265358979,25,0,7\n"
        "0.5,1,2,3,0,0,9.80665,0,0,0,25.5,1,7\n",
    )
    rec = read_recording(path)
    assert rec.mag_units == "nT" and rec.mag.tolist()[0] == [1000, 2000, 3000]
    assert rec.accel_units == "g" and np.allclose(rec.accel[:, 2], [-1, 1])
    assert rec.gyro_units == "dps" and np.isclose(rec.gyro[0, 2], 180.0)
    assert rec.t.tolist() == [0.0, 0.5] and rec.temp.tolist() == [25, 25.5]
    assert rec.overflow.tolist() == [False, True]
    assert rec.line_numbers.tolist() == [3, 4]


@pytest.mark.parametrize(
    "header, units",
    [
        ("t_s,mx_gauss,my_gauss,mz_gauss", "G"),
        ("Time (s),Magnetometer X (uT),Magnetometer Y (uT),Magnetometer Z (uT)", "uT"),
        ("mag_x,mag_y,mag_z,pitch,roll", "counts"),
        ("MX [mG]; MY [mG]; MZ [mG]", "mG"),
    ],
)
def test_column_names_with_units_in_suffix_or_brackets(tmp_path, header, units):
    sep = ";" if ";" in header else ","
    has_time = header.lower().startswith("t")
    n_extra = len(header.split(sep)) - 3 - has_time
    row = sep.join(["0.1"] * has_time + ["1", "2", "3"] + ["9"] * n_extra)
    rec = read_recording(write(tmp_path, f"{header}\n{row}\n{row}\n"))
    assert rec.mag_units == units and rec.mag.tolist() == [[1, 2, 3]] * 2


@pytest.mark.parametrize(
    "text",
    [
        "1 2 3\n4 5 6\n",
        "1,2,3\n4,5,6\n",
        "1\t2\t3\n4\t5\t6\n",
        "1, 2, 3\n4, 5, 6\n",
        "# a comment\n\n1 2 3 99\n4 5 6 99\n",
    ],
)
def test_headerless_files_take_the_first_three_columns(tmp_path, text):
    rec = read_recording(write(tmp_path, text))
    assert rec.mag.tolist() == [[1, 2, 3], [4, 5, 6]] and rec.mag_units == "counts"


def test_a_loggers_preamble_before_the_header_is_skipped(tmp_path):
    rec = read_recording(write(tmp_path, "Fs,50.00\nInitialization time,60\nmx,my,mz\n1,2,3\n"))
    assert rec.mag.tolist() == [[1, 2, 3]]


def test_columns_option_names_a_headerless_file(tmp_path):
    rec = read_recording(
        write(tmp_path, "0 0 16384 10 20 30\n"), columns=["ax", "ay", "az", "mx", "my", "mz"], accel_units="counts"
    )
    assert rec.mag.tolist() == [[10, 20, 30]] and rec.accel.tolist() == [[0, 0, 16384]]
    assert rec.accel_units == "counts"


def test_explicit_units_apply_and_conflicts_are_errors(tmp_path):
    assert read_recording(write(tmp_path, "1 2 3\n"), mag_units="uT").mag_units == "uT"
    path = write(tmp_path, "mx_uT,my_uT,mz_uT\n1,2,3\n", "b.csv")
    with pytest.raises(InputError, match="mag units given as G but the file declares uT"):
        read_recording(path, mag_units="gauss")
    with pytest.raises(InputError, match="unknown magnetometer unit 'furlongs'"):
        read_recording(path, mag_units="furlongs")


@pytest.mark.parametrize(
    "text, message, where",
    [
        ("", "no numeric rows", ""),
        ("# only comments\n\n", "no numeric rows", ""),
        ("mx,my,mz\n", "no numeric rows", ""),
        ("1 2 3\n4 5\n", r"line has 2 values where the first data line has 3 \(ragged rows\)", ":2"),
        ("1 2 3\n4 x 6\n", "'x' is not a number", ":2:3"),
        ("1,2,3\n4,5,nan\n", "'nan' is not a finite number", ":2:5"),
        ("1 2 3\ninf 5 6\n", "'inf' is not a finite number", ":2:1"),
        ("1 2\n3 4\n", r"only 2 column\(s\)", ":1"),
        ("mx,my,temp\n1,2,3\n", "no magnetometer column mz", ":1"),
        ("mx,my,mz,mag_x\n1,2,3,4\n", "column 'mag_x' appears twice", ":1"),
        ("mx,my,mz,ax,ay\n1,2,3,4,5\n", "accel needs three columns", ":1"),
        ("mx,my,mz,ax,ay,az\n1,2,3\n", "the header names 6 columns but the data rows have 3", ":1"),
        ("# units: mag uT\n1 2 3\n", "cannot read units declaration", ":1"),
        ("1,,3\n", r"empty field \(two separators in a row\)", ":1:3"),
        ('mx,my,mz\n"1.0","2.0","3.0"\n', "'\"1.0\"' is not a number", ":2:1"),
        ("mx (uT),my (nT),mz (uT)\n1,2,3\n", "the mag columns are in different units", ":1"),
        ("# units: mag=G\nmx_uT,my_uT,mz_uT\n1,2,3\n", "the header says the mag columns are in uT", ":2"),
        ("1,2,3\n4,5,6,7\n", "ragged rows", ":2"),
    ],
)
def test_errors_name_the_file_and_line(tmp_path, text, message, where):
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=message) as info:
        read_recording(path)
    assert info.value.where == f"{path}{where}"


def test_missing_file_folder_and_binary_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_recording(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a folder"):
        read_recording(tmp_path)
    with pytest.raises(InputError, match="not a UTF-8 text file"):
        read_recording(write(tmp_path, b"\xff\xfe\x00\x01", "bin.csv", mode="wb"))


def test_write_then_read_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    n = 50
    rec = Recording(
        mag=rng.normal(size=(n, 3)) * 40,
        mag_units="uT",
        t=np.arange(n) / 100,
        accel=rng.normal(size=(n, 3)),
        gyro=rng.normal(size=(n, 3)),
        temp=np.full(n, 21.5),
        overflow=rng.random(n) < 0.1,
    )
    path = tmp_path / "out.csv"
    write_recording(path, rec)
    back = read_recording(path)
    for name in ("mag", "t", "accel", "gyro", "temp"):
        assert np.allclose(getattr(back, name), getattr(rec, name), rtol=1e-8)
    assert back.overflow.tolist() == rec.overflow.tolist() and back.mag_units == "uT"
    with pytest.raises(InputError, match="already exists"):
        write_recording(path, rec)
    write_recording(path, rec, force=True)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize(
    "text",
    [
        "1,2,3,\n4,5,6,\n",
        "x,y,z\n1,2,3\n4,5,6\n",
        "Sensor log v2\n1 2 3\n4 5 6\n",
        "mx,my,mz,my_notes\n1,2,3,7\n4,5,6,8\n",
    ],
)
def test_common_logger_layouts(tmp_path, text):
    rec = read_recording(write(tmp_path, text))
    assert rec.mag.tolist() == [[1, 2, 3], [4, 5, 6]]


def test_an_accelerometer_file_with_a_header_and_no_magnetometer_is_read(tmp_path):
    """``--accel`` (and a manifest's accel column) took such a file for a recording without a magnetometer
    and refused it; a header naming mx my mz but no ax ay az was read as the accelerometer."""
    from ironcal.recording import read_accelerometer

    force = np.array([[0.0, 0.0, -9.80665], [0.0, 9.80665, 0.0], [9.80665, 0.0, 0.0]])
    path = write(
        tmp_path,
        "# units: accel=m/s2\nt,ax,ay,az\n" + "".join(f"{i},{x},{y},{z}\n" for i, (x, y, z) in enumerate(force)),
    )
    np.testing.assert_allclose(read_accelerometer(path, 3), force / 9.80665, rtol=1e-15)
    np.testing.assert_allclose(read_accelerometer(path, 3, accel_units="m/s2"), force / 9.80665, rtol=1e-15)
    with pytest.raises(InputError, match="accel units given as g but the file declares m/s2"):
        read_accelerometer(path, 3, accel_units="g")
    with pytest.raises(InputError, match="3 accelerometer rows but 4 magnetometer rows"):
        read_accelerometer(path, 4)
    mag_only = write(tmp_path, "mx,my,mz\n1,2,3\n4,5,6\n", name="mag.csv")
    with pytest.raises(InputError, match="mag.csv: no accelerometer columns ax ay az"):
        read_accelerometer(mag_only, 2)
    wide = write(tmp_path, "t,ax,ay,az\n0,0,0\n1,0,9\n", name="wide.csv")
    with pytest.raises(InputError, match="wide.csv:1: the header names 4 columns but the data rows have 3"):
        read_accelerometer(wide, 2)
    conflict = write(tmp_path, "# units: accel=m/s2\nt,ax_g,ay_g,az_g\n0,0,0,1\n1,0,1,0\n", name="conflict.csv")
    with pytest.raises(
        InputError, match="the header says the accel columns are in g but the '# units:' line says m/s2"
    ):
        read_accelerometer(conflict, 2)
    headerless = write(tmp_path, "0,0,-1\n0,1,0\n", name="plain.csv")
    np.testing.assert_array_equal(read_accelerometer(headerless, 2), [[0, 0, -1], [0, 1, 0]])
