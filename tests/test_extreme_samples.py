"""Extreme samples (ironcal.fit.extreme, issue 16 part 3): the rule itself, and what each command does with
a recording that holds one (left out and named, or refused where every sample is needed)."""

import json

import numpy as np
import pytest

from ironcal.errors import InputError
from ironcal.fit.extreme import FAR_FACTOR, SENSOR_REACH_UT, extreme_samples, refuse_extreme


def _sphere(n: int, seed: int = 1, radius: float = 40.0, centre=(30.0, -20.0, 10.0)) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(centre) + radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_a_sphere_has_no_extreme_sample_and_a_spike_far_beyond_it_is_one():
    mag = _sphere(2000)
    assert extreme_samples(mag, "uT").count == 0
    mag[7] = [1e50, 0.0, 0.0]
    mag[9] = [0.0, 3e6, 0.0]  # within float range, beyond any sensor: the reach rule (µT)
    found = extreme_samples(mag, "uT")
    assert found.count == 2 and found.mask[7] and found.mask[9]


def test_a_magnet_passing_by_is_left_to_the_robust_fit():
    # a few samples at 3 R from the centre: a disturbance, not a corrupted line
    mag = _sphere(2000)
    mag[:20] = mag[:20] + 3 * 40.0
    assert extreme_samples(mag, "uT").count == 0


def test_a_level_turn_that_rests_for_most_of_its_samples_keeps_its_turn():
    # 70 % of the samples at one point (the sensor at rest before and after), then one level turn in counts:
    # the median distance is the noise, the 90th percentile the turn (real bugplus data do this)
    rng = np.random.default_rng(2)
    rest = np.array([-192.0, -64.0, -132.0]) + rng.normal(0, 1.0, (1600, 3))
    angle = np.linspace(0, 2 * np.pi, 700)
    turn = np.array([-150.0, 0.0, -120.0]) + np.column_stack([60 * np.cos(angle), 60 * np.sin(angle), 0 * angle])
    found = extreme_samples(np.vstack([rest, turn]), "counts")
    assert found.count == 0


def test_the_reach_is_the_widest_sensor_in_physical_units_only():
    mag = _sphere(500, radius=5000.0, centre=(0, 0, 0))  # counts of a 16-bit sensor: no reach in counts
    assert extreme_samples(mag, "counts").count == 0
    mag_ut = _sphere(500)
    mag_ut[3] = [SENSOR_REACH_UT * 1.01, 0, 0]
    found = extreme_samples(mag_ut, "uT")
    assert found.mask[3] and found.limit < SENSOR_REACH_UT * 1.01 / FAR_FACTOR * 10


@pytest.mark.parametrize("scale", [1e200, 1e-40])
def test_values_spread_beyond_what_a_fit_can_compute_with_are_refused(scale):
    with pytest.raises(InputError, match="beyond what a fit can compute with"):
        extreme_samples(_sphere(300) * scale, "counts", where="x.csv")


def test_refuse_extreme_names_the_lines():
    mag = _sphere(300)
    mag[4] = 1e300
    with pytest.raises(InputError, match=r"1 magnetometer sample lies far outside the others \(line 15\)"):
        refuse_extreme(mag, "uT", "a filter needs them all", "x.csv", np.arange(11, 311))


# ---------------------------------------------------------------- the commands on one extreme sample


@pytest.fixture(scope="module")
def spiked(tmp_path_factory):
    """A simulated recording with one magnetometer value of 1e308 (line 14), and a calibration of the clean one."""
    from ironcal.cli import main

    folder = tmp_path_factory.mktemp("spiked")
    clean, cal = folder / "clean.csv", folder / "cal.json"
    assert main(["simulate", "--samples", "600", "--seed", "3", "-o", str(clean)]) == 0
    assert main(["fit", str(clean), "-o", str(cal)]) == 0
    lines = clean.read_text().split("\n")
    cells = lines[13].split(",")
    cells[1] = "1e308"
    lines[13] = ",".join(cells)
    (folder / "x.csv").write_text("\n".join(lines))
    return folder


def test_report_leaves_the_sample_out_of_every_figure_and_says_which(spiked, run_cli, tmp_path):
    r = run_cli("report", spiked / "cal.json", spiked / "x.csv", "-o", tmp_path / "rep")
    assert r.code == 0, r.err
    notes = json.loads((tmp_path / "rep" / "summary.json").read_text())["notes"]
    assert any("left out of every figure and number (line 14)" in n for n in notes)


def test_check_leaves_it_out_with_a_warning(spiked, run_cli):
    r = run_cli("check", spiked / "cal.json", spiked / "x.csv", "--no-reference")
    assert "left out of the check (line 14)" in r.out and "nan" not in r.out


def test_heading_gives_it_no_heading_and_says_so(spiked, run_cli, tmp_path):
    r = run_cli("heading", spiked / "cal.json", spiked / "x.csv", "-o", tmp_path / "h.csv")
    assert r.code == 0, r.err
    assert "left out of the headings" in r.out
    rows = [line for line in (tmp_path / "h.csv").read_text().splitlines() if not line.startswith("#")][1:]
    assert "nan" in rows[10] and all("nan" not in row for k, row in enumerate(rows) if k != 10)


@pytest.mark.parametrize("command", [["noise"], ["filter", "--cutoff", "5", "--rate", "100", "-o", "f.csv"]])
def test_filter_and_noise_refuse_it_naming_the_line(spiked, run_cli, tmp_path, command):
    argv = [part if part != "f.csv" else tmp_path / "f.csv" for part in command]
    r = run_cli(argv[0], spiked / "x.csv", *argv[1:])
    assert r.code == 2 and "(line 14)" in r.err, r.err
    assert not (tmp_path / "f.csv").exists()
