"""ironcal upload against the virtual device: stored, read back, streamed calibrated; clear errors."""

import io
import os

import numpy as np
import pytest

from ironcal.board_sim.device import DeviceState
from ironcal.board_sim.virtual import open_pty
from ironcal.calibration import Calibration
from ironcal.cli import main
from ironcal.serial import upload as U
from pty_device import DeviceThread


def save_cal(path, offset, matrix, norm, units=("uT", "uT")):
    Calibration(
        offset=np.asarray(offset, float),
        matrix=np.asarray(matrix, float),
        field_norm=float(norm),
        input_units=units[0],
        output_units=units[1],
        method="paper",
        n_samples=1000,
        residuals={},
    ).save(path)
    return str(path)


def test_upload_true_calibration_then_the_device_streams_the_field(tmp_path):
    with DeviceThread(seed=7, stopped=False) as dev:
        mag = dev.source.sensor.mag
        norm = 40.4
        cal = save_cal(tmp_path / "cal.json", mag.offset_uT, mag.inverse_matrix, norm)
        out, err = io.StringIO(), io.StringIO()
        code = main(["upload", cal, "--port", dev.path], out=out, err=err)
        state = dev.device.state
    assert code == 0, err.getvalue()
    stored = np.array(state.calibration)
    assert stored[:3] == pytest.approx(mag.offset_uT, rel=1e-6)
    assert stored[3:12].reshape(3, 3) == pytest.approx(mag.inverse_matrix, rel=1e-6)
    assert state.mode == "CAL"
    text = out.getvalue()
    assert "read back identical" in text
    mean = float(text.split("|B| = ")[1].split(" ")[0])
    # the simulator's field is the paper's Table 1 F (about 40.4 uT); noise 0.4 uT, quantisation 0.15 uT
    assert mean == pytest.approx(norm, abs=1.0) and "warning" not in text


def test_a_calibration_of_another_board_is_pointed_out(tmp_path):
    with DeviceThread(seed=7, stopped=False) as dev:
        cal = save_cal(tmp_path / "other.json", [0, 0, 0], np.eye(3), 40.4)  # not this board's offset
        out = io.StringIO()
        assert main(["upload", cal, "--port", dev.path], out=out, err=io.StringIO()) == 0
    assert "warning: the calibrated |B| is" in out.getvalue() and "this board" in out.getvalue()
    assert "calibrated output is in: the AK8963's axes" in out.getvalue()


def test_units_are_converted_to_the_devices_microtesla(tmp_path):
    cal = save_cal(tmp_path / "g.json", [0.1, -0.2, 0.3], np.eye(3) * 2, 0.8, units=("G", "G"))
    values = U.device_values(Calibration.load(cal), cal)
    assert values[:3] == pytest.approx([10, -20, 30]) and values[3] == pytest.approx(2.0)
    assert values[12] == pytest.approx(80.0)
    counts = save_cal(tmp_path / "c.json", [1, 2, 3], np.eye(3), 1.0, units=("counts", "counts"))
    err = io.StringIO()
    assert main(["upload", counts, "--port", "/dev/null"], out=io.StringIO(), err=err) == 2
    assert "physical units" in err.getvalue()


def test_a_silent_device_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(U, "ANSWER_TIMEOUT_S", 0.3)
    cal = save_cal(tmp_path / "cal.json", [1, 2, 3], np.eye(3), 40.0)
    master, slave, path = open_pty()
    try:
        err = io.StringIO()
        assert main(["upload", cal, "--port", path], out=io.StringIO(), err=err) == 2
    finally:
        os.close(master)
        os.close(slave)
    assert "no answer to $ICHELLO" in err.getvalue() and "ironcal firmware" in err.getvalue()


class ForgetfulState(DeviceState):
    """A board whose flash keeps the offset only to 0.01 uT."""

    def _execute(self, msg):
        answer = super()._execute(msg)
        if self.calibration is not None:
            v = list(self.calibration)
            v[0] = float(np.float32(round(v[0], 2)))
            self.calibration = tuple(v)
        return answer


def test_a_device_that_stores_something_else_is_caught(tmp_path):
    cal = save_cal(tmp_path / "cal.json", [1.23456, 2, 3], np.eye(3), 40.0)
    dev = DeviceThread(seed=8)
    dev.device.state = ForgetfulState(identity=dev.source.identity)
    with dev:
        err = io.StringIO()
        assert main(["upload", cal, "--port", dev.path], out=io.StringIO(), err=err) == 2
    assert "stored a different calibration: offset[0] sent" in err.getvalue()


def test_a_calibration_the_board_cannot_apply_is_refused_before_it_is_sent(tmp_path):
    # issue 16: finite float32 rows of 3e38 overflow in the board's products; the host refused nothing, the
    # firmware converted NaN to an integer and device-sim died. Now the host applies the board's own rule first.
    with DeviceThread(seed=7, stopped=False) as dev:
        cal = save_cal(tmp_path / "huge.json", [0, 0, 0], [[3e38, 1e38, 0], [0, 3e38, 2e38], [1e38, 0, 3e38]], 40.4)
        out, err = io.StringIO(), io.StringIO()
        code = main(["upload", cal, "--port", dev.path], out=out, err=err)
        state = dev.device.state
    lines = err.getvalue().splitlines()
    assert code == 2 and len(lines) == 2 and "cannot apply this calibration" in lines[0] and "RANGE" in lines[0]
    assert state.calibration is None and state.mode == "RAW"


def test_a_matrix_that_float32_rounds_to_zero_is_refused_not_warned(tmp_path):
    cal = save_cal(tmp_path / "tiny.json", [0, 0, 0], np.eye(3) * 1e-50, 40.4)
    err = io.StringIO()
    assert main(["upload", cal, "--port", "/dev/nonexistent"], out=io.StringIO(), err=err) == 2
    assert "underflows a float32" in err.getvalue() and "Traceback" not in err.getvalue()
