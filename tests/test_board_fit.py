"""ironcal board-fit end to end over a pty against device-sim: the board's fit is fit_paper's, stored, refused."""

import io
import json

import numpy as np
import pytest

from ironcal.board_sim.device import DeviceState
from ironcal.board_sim.virtual import Faults
from ironcal.calibration import Calibration
from ironcal.cli import main
from ironcal.fit.merayo import fit_paper, paper_u
from ironcal.recording import read_recording
from ironcal.serial import protocol as P
from ironcal.serial.acquire import Limits
from ironcal.serial.board_fit import BoardFit
from ironcal.serial.decoder import Reading
from ironcal.serial.upload import device_values
from ironcal.sim import Motion
from pty_device import DeviceThread

SPEED = 10.0  # the virtual device's clock: 1000 samples a second of test


def board_fit(dev, *args):
    out, err = io.StringIO(), io.StringIO()
    code = main(["board-fit", "--port", dev.path, "--no-display", *args], out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def test_the_board_fit_is_fit_paper_of_the_streamed_samples_and_is_stored(tmp_path):
    cal_path, rec_path = tmp_path / "cal.json", tmp_path / "fit.csv"
    with DeviceThread(seed=5, stopped=True, speed=SPEED) as dev:
        # 2500 samples: 25 s of turns with rests, enough for the paper's fit to find the offset within 0.5 uT
        code, out, err = board_fit(
            dev, "--samples", "2500", "--field", "40.4", "-o", str(cal_path), "--record", str(rec_path), "--store"
        )
        state, truth = dev.device.state, dev.source.sensor.mag
    assert code == 0, err
    cal = Calibration.load(cal_path)
    rec = read_recording(rec_path)
    assert cal.method == "paper (on board)" and cal.field_norm == 40.4 and cal.input_units == "uT"
    assert cal.n_samples == len(rec) == state.fit.n_samples >= 2500
    assert cal.extra["host_check"]["checked"] and "agrees to" in out
    # the board's answer is the host's fit of the very samples it streamed, to float32
    ref = fit_paper(rec.mag)
    assert np.abs(cal.offset - ref.centre).max() <= 1e-6 * ref.mean_radius
    assert np.abs(cal.matrix / 40.4 - paper_u(ref)).max() <= 1e-6 * np.abs(paper_u(ref)).max()
    # ... which is the simulated sensor's true offset, to within its noise
    np.testing.assert_allclose(cal.offset, truth.offset_uT, atol=0.5)
    assert cal.residuals["after"]["spread_percent"] < 2.0 < cal.residuals["before"]["spread_percent"]
    # --store: the board holds exactly what upload sends, and streams calibrated values
    assert state.calibration == device_values(cal, "cal") and state.mode == "CAL"
    assert not state.fit_running and "stored on the board" in out


def test_lines_lost_on_the_link_do_not_reach_the_boards_fit(tmp_path):
    faults = Faults(drop=0.05, corrupt=0.05, garbage=0.05, seed=4)
    with DeviceThread(faults, seed=4, stopped=True, speed=SPEED) as dev:
        code, out, err = board_fit(dev, "--samples", "1000", "-o", str(tmp_path / "c.json"))
        injected, fitted = dev.device.injected, dev.device.state.fit.n_samples
    assert code == 0, err
    doc = json.loads((tmp_path / "c.json").read_text())
    lost = doc["source"]["n_samples_board"] - doc["source"]["n_samples_received"]
    assert doc["n_samples"] == fitted and lost > 50
    # the board kept what the link lost (dropped, corrupted, or lost to its full transmit buffer)
    assert lost <= len(injected.dropped) + len(injected.corrupted) + len(injected.overflowed)
    assert not doc["host_check"]["checked"] and "did not arrive" in out


def test_without_field_the_radius_is_the_fitted_ellipsoids(tmp_path):
    with DeviceThread(seed=6, stopped=False, speed=SPEED) as dev:
        code, out, err = board_fit(dev, "--samples", "1000", "-o", str(tmp_path / "c.json"))
    assert code == 0, err
    doc = json.loads((tmp_path / "c.json").read_text())
    u = np.array(doc["details"]["paper_U"])
    assert doc["field"]["source"] == "fitted ellipsoid"
    assert doc["field_norm"] == pytest.approx(np.linalg.det(u) ** (-1 / 3), rel=1e-6)
    assert doc["residuals"]["after"]["mean"] == pytest.approx(doc["field_norm"], rel=0.02)


def test_a_level_turn_is_refused_by_the_board_with_its_reason(tmp_path):
    with DeviceThread(seed=7, stopped=False, speed=SPEED, motion=Motion("planar")) as dev:
        code, out, err = board_fit(dev, "--samples", "500", "-o", str(tmp_path / "c.json"))
    assert code == 3, err
    assert "lie in or near one plane" in err and "ICERR FITEND PLANAR" in err and "tilt" in err
    assert not (tmp_path / "c.json").exists()


class OldFirmware(DeviceState):
    """A board whose firmware predates the on-board fit."""

    def handle(self, line):
        if line.startswith(b"$ICFIT"):
            return P.encode(P.DeviceError("-", "UNKNOWN"))
        return super().handle(line)


def test_firmware_without_the_fit_is_a_clear_error():
    dev = DeviceThread(seed=8)
    dev.device.state = OldFirmware(identity=dev.source.identity)
    with dev:
        code, out, err = board_fit(dev, "--samples", "100")
    assert code == 2 and "has no on-board fit" in err and "ironcal acquire" in err


def test_bad_options_are_refused_before_the_port_is_opened(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    assert main(["board-fit", "--port", "/dev/nonexistent", "--samples", "5"], out=out, err=err) == 2
    assert "at least 10" in err.getvalue()
    existing = tmp_path / "cal.json"
    existing.write_text("{}")
    err = io.StringIO()
    assert main(["board-fit", "--port", "/dev/nonexistent", "-o", str(existing)], out=out, err=err) == 2
    assert "exists" in err.getvalue() and existing.read_text() == "{}"


def test_device_sim_streams_the_mpu9250_axes_that_axes_detect_finds(tmp_path):
    session = tmp_path / "s.csv"
    with DeviceThread(seed=9, stopped=True, speed=SPEED) as dev:  # a person's turns and rests
        assert (
            main(
                ["acquire", "--port", dev.path, "--samples", "3000", "--no-display", "-o", str(session)],
                out=io.StringIO(),
                err=io.StringIO(),
            )
            == 0
        )
    out = io.StringIO()
    assert main(["axes", "detect", str(session), "--json"], out=out, err=io.StringIO()) == 0, out.getvalue()
    assert "x=+y,y=+x,z=-z" in out.getvalue()


class Terminal(io.StringIO):
    """Output that says it is a terminal, so board-fit draws its live display."""

    def isatty(self):
        return True


def test_live_display_shows_the_boards_count_and_the_coverage_map():
    out = Terminal()
    with DeviceThread(seed=10, stopped=False, speed=SPEED) as dev:
        err = io.StringIO()
        code = main(["board-fit", "--port", dev.path, "--samples", "1500"], out=out, err=err)
    text = out.getvalue()
    assert code == 0, err.getvalue()
    assert "ironcal board-fit: turn the board" in text and "samples in its fit" in text
    assert "# covered" in text and "turn about" in text and "host check" in text


class LateAnswers:
    """A conversation on which the board's answer to a first FITSTART came after the host had sent a second one:
    the board restarted its fit there, so its samples are those after the second acknowledgement."""

    def __init__(self):
        self.on_reading = None
        self.batches = [(range(0, 5), [P.Ack("FITSTART")]), (range(5, 8), [])]

    def send(self, command):
        pass

    def poll(self):
        numbers, messages = self.batches.pop(0) if self.batches else ((), [])
        for k in numbers:
            self.on_reading(Reading(t=k, mag=(float(k), 0.0, 0.0), seq=k))
        return messages


def test_a_late_second_fitstart_answer_restarts_the_hosts_samples_as_the_board_did():
    fit = BoardFit(LateAnswers(), Limits(samples=3))
    fit._collecting = True  # as after start(): the first FITSTART acknowledgement has arrived
    fit.run()
    assert [m[0] for m in fit.samples] == [5.0, 6.0, 7.0] and fit.progress.received == 3
