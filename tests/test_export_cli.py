"""``ironcal export`` on the command line: output to a file or the terminal, and every bad input a one-line
error with exit code 2, a hint, and nothing written."""

import json

import numpy as np
import pytest

from export_data import make_cal, truth_calibration


@pytest.fixture
def cal_file(tmp_path):
    path = tmp_path / "cal.json"
    truth_calibration("symmetric").save(path)
    return path


def assert_refused(r, *words):
    assert r.code == 2, r.out + r.err
    lines = r.err.strip().splitlines()
    assert lines[0].startswith("ironcal: error: ") and "Traceback" not in r.err
    assert len(lines) == 2 and lines[1].startswith("  hint: "), r.err
    for w in words:
        assert w in r.err, r.err


def test_text_to_the_terminal_with_the_report_as_comments(cal_file, run_cli):
    r = run_cli("export", cal_file, "--to", "betaflight", "--counts-per-uT", 1 / 0.15)
    assert r.code == 0
    lines = r.out.splitlines()
    assert any(line.startswith("set mag_calibration = ") for line in lines) and "save" in lines
    assert all(line.startswith(("#", "set ", "save")) for line in lines)  # the whole output can be pasted
    assert "# lost (soft iron)" in r.out and "# heading error this costs:" in r.out


def test_file_written_atomically_and_never_over_an_input(cal_file, run_cli):
    out = cal_file.parent / "compass.param"
    assert run_cli("export", cal_file, "--to", "ardupilot", "-o", out).code == 0
    assert out.read_text().startswith("# ironcal")
    assert_refused(run_cli("export", cal_file, "--to", "ardupilot", "-o", out), "already exists")
    assert run_cli("export", cal_file, "--to", "ardupilot", "-o", out, "--force").code == 0
    assert_refused(run_cli("export", cal_file, "--to", "json", "-o", cal_file, "--force"), "overwrite an input")


def test_unknown_format(cal_file, run_cli):
    r = run_cli("export", cal_file, "--to", "dji", "-o", cal_file.parent / "x")
    assert_refused(r, "unknown export format 'dji'", "ardupilot")
    assert not (cal_file.parent / "x").exists()


def test_units_that_cannot_be_mapped(tmp_path, run_cli):
    counts = tmp_path / "counts.json"
    make_cal([100, -50, 30], np.eye(3) * 0.15, 40.0, units=("counts", "uT")).save(counts)
    out = tmp_path / "x.param"
    assert_refused(run_cli("export", counts, "--to", "ardupilot", "-o", out), "in counts", "--counts-per-uT")
    assert not out.exists()
    assert run_cli("export", counts, "--to", "ardupilot", "-o", out, "--counts-per-uT", 1 / 0.15).code == 0
    physical = tmp_path / "ut.json"
    truth_calibration().save(physical)
    assert_refused(run_cli("export", physical, "--to", "inav"), "needs counts")
    assert_refused(run_cli("export", physical, "--to", "px4", "--raw-units", "mG"), "contradicts")
    assert_refused(run_cli("export", physical, "--to", "inav", "--counts-per-uT", -3), "positive")


def test_values_outside_the_targets_range(tmp_path, run_cli):
    big = tmp_path / "big.json"
    make_cal([250.0, 0, 0], np.eye(3) * 6.0, 40.0).save(big)  # offset 2500 mG, DIA 6: outside ArduPilot's checks
    out = tmp_path / "x.param"
    r = run_cli("export", big, "--to", "ardupilot", "-o", out)
    assert_refused(r, "COMPASS_OFFS_MAX", "COMPASS_DIA_X = 6", "--ignore-ranges")
    assert not out.exists()
    r = run_cli("export", big, "--to", "ardupilot", "-o", out, "--ignore-ranges")
    assert r.code == 0 and "lost (range)" in r.out and "COMPASS_DIA_X,6\n" in out.read_text()  # never clipped
    assert_refused(run_cli("export", big, "--to", "betaflight", "--counts-per-uT", 200.0), "does not fit")
    centred = tmp_path / "centred.json"
    make_cal([0.0, 0, 0], np.eye(3), 40.0).save(centred)  # Compass::configured: zero offsets are "not calibrated"
    assert_refused(run_cli("export", centred, "--to", "ardupilot", "-o", out, "--force"), "OFS = 0", "configured")


def test_non_finite_numbers(tmp_path, run_cli):
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps(make_cal([1e308, 0, 0], np.eye(3), 40.0).to_dict()))  # save() refuses it
    # refused when read: |B| of a reading within the sensor's range would not be finite (issue 16)
    r = run_cli("export", huge, "--to", "ardupilot", "-o", tmp_path / "x.param")
    assert_refused(r, "non-finite field")
    assert_refused(run_cli("export", huge, "--to", "motioncal", "-o", tmp_path / "x.bin"), "non-finite field")
    beyond_float32 = tmp_path / "f32.json"
    make_cal([1e39, 0, 0], np.eye(3), 40.0).save(beyond_float32)  # a float64 holds it, a float32 does not
    assert_refused(run_cli("export", beyond_float32, "--to", "motioncal", "-o", tmp_path / "x.bin"), "float32")
    assert not list(tmp_path.glob("x.*"))


def test_binary_needs_a_file_and_mirrors_have_no_rotation(cal_file, tmp_path, run_cli):
    assert_refused(run_cli("export", cal_file, "--to", "motioncal"), "binary", "-o FILE")
    mirror = tmp_path / "mirror.json"
    make_cal([1, 2, 3], np.diag([-1.0, 1.0, 1.0]), 40.0).save(mirror)
    assert_refused(run_cli("export", mirror, "--to", "ardupilot"), "mirrors an axis")
    assert_refused(run_cli("export", cal_file, "--to", "ardupilot", "--instance", 4), "instances 1, 2 and 3")
    assert_refused(run_cli("export", cal_file, "--to", "px4", "--orient", 99), "not a PX4 rotation")


def test_fit_names_export_after_writing(tmp_path, run_cli):
    from export_data import sensor_data
    from ironcal.recording import write_recording

    write_recording(tmp_path / "rec.csv", sensor_data()[0])
    r = run_cli("fit", tmp_path / "rec.csv", "--method", "paper", "-o", tmp_path / "cal.json")
    assert r.code == 0, r.err
    assert f"ironcal export {tmp_path / 'cal.json'} --to ardupilot|px4|" in r.out


@pytest.mark.parametrize("fmt,option", [("adafruit", "--orient"), ("c", "--orient"), ("motioncal", "--instance")])
def test_an_option_the_target_does_not_take_is_refused(cal_file, run_cli, fmt, option):
    # a rotation asked for and silently not applied would be written as "exact"
    out = cal_file.parent / "x.out"
    r = run_cli("export", cal_file, "--to", fmt, option, "2", "-o", out)
    assert_refused(r, option, "ardupilot", "px4")
    assert not out.exists()


def test_data_without_an_accelerometer_is_refused(cal_file, run_cli):
    data = cal_file.parent / "mag.csv"
    data.write_text("mx,my,mz\n" + "".join(f"{30 + i % 7},{-20 + i % 5},{40 - i % 3}\n" for i in range(50)))
    out = cal_file.parent / "x.param"
    r = run_cli("export", cal_file, "--to", "ardupilot", "-o", out, "--data", data)
    assert_refused(r, "no accelerometer")
    assert not out.exists()
