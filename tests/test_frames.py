"""Axis maps, their detection from the dip invariance, and the magnetometer-accelerometer alignment."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ironcal import frames
from ironcal.errors import CalibrationError, InputError, flag_name
from nine_axis_data import FIELD_NED, INCLINATION, nine_axis, symmetric_calibrated

# ---------------------------------------------------------------- axis maps


def test_mpu9250_is_the_datasheet_map():
    p = frames.parse_axis_map("mpu9250")
    np.testing.assert_array_equal(p, [[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    np.testing.assert_array_equal(p @ [1.0, 2.0, 3.0], [2.0, 1.0, -3.0])  # accel x = mag y, accel z = -mag z
    assert np.linalg.det(p) == pytest.approx(1.0)  # a rotation (180 deg about x = y), not a mirror
    assert frames.map_name(p) == "mpu9250"
    np.testing.assert_array_equal(frames.parse_axis_map("MPU9255"), p)


@pytest.mark.parametrize("text", ["x=+y,y=+x,z=-z", " x = y , y=+x,z=-Z", "y=+x,x=+y,z=-z"])
def test_generic_form(text):
    np.testing.assert_array_equal(frames.parse_axis_map(text), frames.parse_axis_map("mpu9250"))


@pytest.mark.parametrize(
    "text",
    [
        "x=+y,y=+y,z=-z",
        "x=+y,y=+x",
        "x=+y,x=+x,z=-z",
        "a=+b,y=+x,z=-z",
        "x=+y,y=+x,z=-z,",
        "bmx160",
        "x=*y,y=+x,z=-z",
        "",
    ],
)
def test_bad_maps_are_refused(text):
    with pytest.raises(InputError, match="cannot read the axis map") as info:
        frames.parse_axis_map(text)
    assert "x=+y,y=+x,z=-z" in info.value.hint and "mpu9250" in info.value.hint and info.value.param == "axes"


def test_the_48_signed_permutations():
    mats = frames.signed_permutations()
    assert mats.shape == (48, 3, 3) and len({m.tobytes() for m in mats}) == 48
    dets = np.linalg.det(mats)
    np.testing.assert_allclose(dets[:24], 1.0)
    np.testing.assert_allclose(dets[24:], -1.0)


@given(st.integers(0, 47))
def test_format_and_parse_round_trip(index):
    m = frames.signed_permutations()[index]
    np.testing.assert_array_equal(frames.parse_axis_map(frames.format_axis_map(m)), m)


def test_dip_of_a_level_sensor_is_the_inclination():
    dip = frames.dip_angles_deg(FIELD_NED[None, :], np.array([[0.0, 0.0, -1.0]]))  # NED body, at rest
    assert dip[0] == pytest.approx(INCLINATION)
    assert frames.dip_angles_deg(FIELD_NED[None, :], np.array([[0.0, 0.0, 1.0]]))[0] == pytest.approx(-INCLINATION)


def test_quasi_static_uses_the_accelerometer_norm_and_the_gyroscope():
    accel = np.array([[0, 0, 1.0], [0, 0, 1.2], [0, 0, 0.98], [0.6, 0, 0.8]]) * 16384  # counts work too
    np.testing.assert_array_equal(frames.quasi_static(accel), [True, False, True, True])
    gyro = np.array([[0, 0, 1.0], [0, 0, 1.0], [30.0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(frames.quasi_static(accel, gyro), [True, False, False, True])


def test_no_specific_force_is_never_quasi_static():
    np.testing.assert_array_equal(frames.quasi_static(np.zeros((4, 3))), [False] * 4)


def test_symmetric_calibration_removes_the_rotation():
    s = np.array([[1.2, 0.1, 0.0], [0.1, 0.9, 0.05], [0.0, 0.05, 1.1]])
    r = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    np.testing.assert_allclose(frames.symmetric_calibration(r @ s), s, atol=1e-12)


# ---------------------------------------------------------------- detection


@pytest.mark.parametrize("index", range(48))
def test_detection_finds_every_signed_permutation(index):
    truth = frames.signed_permutations()[index]
    raw, force, *_ = nine_axis(n=300, seed=index, axis_map=truth, misalignment_deg=(1.0, -2.0, 1.5))
    found = frames.detect_axis_map(symmetric_calibrated(raw), force, inclination_deg=INCLINATION)
    np.testing.assert_array_equal(found.matrix, truth)
    assert found.mirror == (np.linalg.det(truth) < 0)
    assert found.ratio > 5 and found.dip_deg == pytest.approx(INCLINATION, abs=1.0)


def test_without_an_inclination_the_rotation_of_the_pair_is_assumed():
    mirror = np.diag([-1.0, 1.0, 1.0])
    raw, force, *_ = nine_axis(axis_map=mirror)
    found = frames.detect_axis_map(symmetric_calibrated(raw), force)
    np.testing.assert_array_equal(found.matrix, -mirror)
    assert found.assumed and not found.mirror and found.dip_deg == pytest.approx(-INCLINATION, abs=1.0)


def test_a_level_turn_cannot_tell_the_maps_apart():
    raw, force, *_ = nine_axis(planar=True)
    mag = raw - raw.mean(axis=0)
    with pytest.raises(CalibrationError, match="two axis maps explain the data almost equally well") as info:
        frames.detect_axis_map(mag, force)
    assert "turn the sensor through all directions" in info.value.hint


def _exhaustive(mag, force):
    """Every figure of the detection from all 24 maps on all samples (what the subset ranking shortens)."""
    maps = frames.signed_permutations()[:24]
    dips = np.stack([frames.dip_angles_deg(mag @ m.T, force) for m in maps])
    order = np.argsort(dips.std(axis=1))
    return maps[order[0]], maps[order[1]], dips[order[0]].std(), dips[order[1]].std()


@pytest.mark.parametrize("index", [0, 7, 30, 45])
def test_a_long_recording_is_ranked_on_a_subset_and_measured_on_all(index):
    """Beyond RANK_SUBSET samples the maps are ranked on a subset; the winner, the runner-up and their
    spreads are still those of every map on every sample (blocks of the dip product included)."""
    truth = frames.signed_permutations()[index]
    raw, force, *_ = nine_axis(
        n=3 * frames._DIP_BLOCK + 11, seed=index, axis_map=truth, misalignment_deg=(3.0, -2.0, 1.5)
    )
    mag = symmetric_calibrated(raw)
    use = np.ones(len(mag), dtype=bool)
    assert use.sum() > frames.RANK_SUBSET
    found = frames.detect_axis_map(mag, force, inclination_deg=INCLINATION, use=use)
    best, second, spread, runner_up = _exhaustive(mag, force)
    np.testing.assert_array_equal(found.matrix, truth)
    np.testing.assert_array_equal(np.abs(found.matrix), np.abs(best))
    np.testing.assert_array_equal(found.runner_up, second)
    assert found.spread_deg == pytest.approx(spread, rel=1e-12)
    assert found.runner_up_spread_deg == pytest.approx(runner_up, rel=1e-12)
    assert found.n_samples == len(mag)


def test_detection_needs_quasi_static_samples():
    raw, force, *_ = nine_axis(n=100)
    with pytest.raises(CalibrationError, match="only 5 quasi-static samples"):
        frames.detect_axis_map(raw, force, use=np.arange(100) < 5)


# ---------------------------------------------------------------- alignment


def test_alignment_recovers_a_mounting_rotation():
    mount = (2.0, -3.5, 2.5)
    raw, force, *_ = nine_axis(misalignment_deg=mount)
    mag = symmetric_calibrated(raw)
    result = frames.estimate_alignment(mag, force)
    truth = Rotation.from_rotvec(np.radians(mount)).as_matrix().T  # v_accel = truth @ v_mag
    error = Rotation.from_matrix(result.rotation @ truth.T).magnitude()
    assert np.degrees(error) < 0.1
    assert result.dip_deg == pytest.approx(INCLINATION, abs=0.05)
    assert result.spread_before_deg > 2.0 > 0.2 > result.spread_after_deg
    assert result.angle_deg == pytest.approx(np.linalg.norm(mount), abs=0.2)


def test_alignment_with_a_known_inclination():
    raw, force, *_ = nine_axis(misalignment_deg=(0.0, 4.0, 0.0), seed=7)
    result = frames.estimate_alignment(symmetric_calibrated(raw), force, inclination_deg=INCLINATION)
    truth = Rotation.from_rotvec(np.radians([0.0, -4.0, 0.0])).as_matrix()
    assert np.degrees(Rotation.from_matrix(result.rotation @ truth.T).magnitude()) < 0.1
    assert result.dip_deg == INCLINATION


def test_alignment_refuses_a_missing_axis_map():
    raw, force, *_ = nine_axis(axis_map=frames.parse_axis_map("mpu9250"))
    with pytest.raises(CalibrationError, match="differ by 180 deg, more than a mounting error") as info:
        frames.estimate_alignment(symmetric_calibrated(raw), force)
    assert "--axes" in info.value.render(flag_name)[1]  # the CLI names the option


# ---------------------------------------------------------------- folding into a calibration


def test_axis_map_and_alignment_fold_into_the_calibration():
    from ironcal import calibrate
    from ironcal.recording import Recording

    p = frames.parse_axis_map("mpu9250")
    raw, force, *_ = nine_axis(axis_map=p, misalignment_deg=(1.0, 2.0, -2.5))
    cal = calibrate(Recording(mag=raw, mag_units="uT"), method="paper", field_ut=50.0)
    mapped = frames.with_axis_map(cal, p)
    assert mapped.extra["axes"] == "x=+y,y=+x,z=-z" and "accelerometer axes" in mapped.extra["frame"]
    np.testing.assert_allclose(mapped.apply(raw), cal.apply(raw) @ p.T)
    alignment = frames.estimate_alignment(mapped.apply(raw), force)
    aligned = frames.with_alignment(mapped, alignment)
    dips = frames.dip_angles_deg(aligned.apply(raw), force)
    assert dips.std() == pytest.approx(alignment.spread_after_deg, rel=1e-6) and dips.std() < 0.3
    doc = aligned.to_dict()
    assert doc["alignment"]["dip_spread_before_deg"] > 1.0 and len(doc["alignment"]["rotation"]) == 3
    np.testing.assert_allclose(doc["offset"], cal.offset)  # the offset stays in raw magnetometer axes
    with pytest.raises(InputError, match="already maps the axes"):
        frames.with_axis_map(mapped, p)


@pytest.mark.parametrize("model", ["six", "ellipsoid"])
def test_accelerometer_calibration(model):
    rng = np.random.default_rng(2)
    force = Rotation.random(400, random_state=4).inv().apply([0.0, 0.0, -1.0])
    gain, bias = np.diag([16100.0, 16600.0, 16300.0]), np.array([700.0, -400.0, 900.0])
    counts = force @ gain.T + bias + rng.normal(0, 20, force.shape)
    offset, matrix = frames.calibrate_accelerometer(counts, model=model, use=np.ones(400, bool))
    np.testing.assert_allclose(offset, bias, atol=10)
    np.testing.assert_allclose((counts - offset) @ matrix.T, force, atol=0.005)


def test_accelerometer_calibration_refusals():
    with pytest.raises(InputError, match="unknown accelerometer model 'nine'"):
        frames.calibrate_accelerometer(np.eye(3), model="nine")
    flat = np.column_stack([np.cos(np.linspace(0, 6, 50)), np.sin(np.linspace(0, 6, 50)), np.zeros(50)])
    with pytest.raises(CalibrationError, match="axis-aligned ellipsoid"):
        frames.calibrate_accelerometer(flat, use=np.ones(50, bool))


def test_the_accelerometer_calibration_is_recorded_and_applied():
    from ironcal import calibrate
    from ironcal.recording import Recording

    raw, force, *_ = nine_axis()
    counts = force * [16000.0, 16500.0, 16200.0] + [500.0, -300.0, 800.0]
    cal = calibrate(Recording(mag=raw, mag_units="uT"), method="paper", field_ut=50.0)
    mapped = calibrate(Recording(mag=raw, mag_units="uT", accel=counts), method="paper", field_ut=50.0, accel_cal="six")
    assert "alignment" not in mapped.extra and mapped.extra["accelerometer_calibration"]["model"] == "six"
    np.testing.assert_allclose(frames.calibrated_accel(mapped, counts), force, atol=0.01)
    np.testing.assert_array_equal(frames.calibrated_accel(cal, counts), counts)  # none recorded: unchanged
    broken = dataclasses.replace(cal, extra={"accelerometer_calibration": {"offset": [1, 2]}})
    with pytest.raises(InputError, match='"accelerometer_calibration" needs "offset"') as info:
        frames.calibrated_accel(broken, counts, where="cal.json")
    assert info.value.where == "cal.json"


REAL = __import__("pathlib").Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"


@pytest.mark.skipif(
    not (REAL / "ak8963_mpu9250_jremington_mag.txt").exists(), reason="real recordings not found in ../shared/data/real"
)
def test_real_mpu9250_alignment_lowers_the_dip_spread_held_out():
    """Estimated on the even quasi-static samples, the rotation lowers the dip spread of the odd ones."""
    from ironcal import calibrate
    from ironcal.recording import read_recording

    rec = read_recording(REAL / "ak8963_mpu9250_jremington_mag.txt")
    accel = read_recording(REAL / "ak8963_mpu9250_jremington_acc.txt").mag  # headerless: its three columns
    cal = frames.with_axis_map(calibrate(rec, method="paper"), frames.parse_axis_map("mpu9250"))
    mag, use = cal.apply(rec.mag), frames.quasi_static(accel)
    even, odd = use.copy(), use.copy()
    even[1::2], odd[0::2] = False, False
    rotation = frames.estimate_alignment(mag, accel, use=even).rotation
    before = frames.dip_angles_deg(mag[odd], accel[odd]).std()
    after = frames.dip_angles_deg(mag[odd] @ rotation.T, accel[odd]).std()
    assert after < before - 0.3, (before, after)  # 5.25 -> 4.71 deg (docs/benchmarks.md)


def test_candidate_dips_are_the_dips_of_each_map():
    rng = np.random.default_rng(8)
    mag, accel = rng.normal(size=(300, 3)) * 40, rng.normal(size=(300, 3))
    maps = frames.signed_permutations()[:24]
    expected = np.array([frames.dip_angles_deg(mag @ p.T, accel) for p in maps])
    assert np.allclose(frames._candidate_dips_deg(mag, accel, maps), expected, rtol=0, atol=1e-9)


def test_best_rotation_recovers_a_rotation_and_is_never_a_reflection():
    from ironcal.fit.ml_residuals import rotvec_matrix
    from ironcal.frames import best_rotation

    rng = np.random.default_rng(4)
    b = rng.normal(size=(200, 3))
    r = rotvec_matrix(np.array([0.3, -1.2, 2.0]))
    np.testing.assert_allclose(best_rotation(b @ r.T, b), r, atol=1e-12)
    mirrored = best_rotation(b * [1.0, 1.0, -1.0], b)  # the best orthogonal map is a reflection: not returned
    assert np.isclose(np.linalg.det(mirrored), 1.0)
