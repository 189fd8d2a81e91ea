"""MotionCal-compatible boards: the packet, the Cal1:/Cal2: echo, and ``upload --protocol motioncal`` against
``device-sim --protocol motioncal`` over a pseudo-terminal."""

import os
import struct
import subprocess
import sys
import threading

import numpy as np
import pytest

from export_data import truth_calibration
from ironcal.board_sim.motioncal import MotionCalBoard
from ironcal.board_sim.virtual import SimulatedSource, open_pty
from ironcal.errors import InputError
from ironcal.recording import read_recording
from ironcal.serial import motioncal as mc
from test_export_targets import crc16_a001


def values():
    w = np.array([[0.98, 0.06, 0.03], [0.06, 1.03, 0.10], [0.03, 0.10, 1.08]])
    return mc.packet_values([-45.69, 28.71, 30.77], 40.4, w)


def test_packet_layout_and_crc():
    v = values()
    packet = mc.encode(v)
    assert len(packet) == 68 and packet[:2] == b"\x75\x54"
    floats = struct.unpack("<16f", packet[2:66])
    assert floats[6:10] == pytest.approx((-45.69, 28.71, 30.77, 40.4), rel=1e-7)
    assert floats[10:16] == pytest.approx((0.98, 1.03, 1.08, 0.06, 0.03, 0.10), rel=1e-7)  # 00 11 22 01 02 12
    assert struct.unpack("<H", packet[66:])[0] == crc16_a001(packet[:66])
    assert crc16_a001(packet) == 0  # a CRC-16 over data and its own little-endian CRC leaves 0 (the sketches' test)
    assert mc.decode(packet) == v
    damaged = bytearray(packet)
    damaged[20] ^= 1
    with pytest.raises(InputError, match="CRC"):
        mc.decode(bytes(damaged))
    with pytest.raises(ValueError):
        mc.packet_values([0, 0, 0], 40, [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]])  # not symmetric


def test_echo_lines_as_the_sketches_print_them():
    v = values()
    cal1, cal2 = mc.format_echo(v)
    assert cal1 == "Cal1:0.000,0.000,0.000,0.000,0.000,0.000,-45.690,28.710,30.770,40.400"
    assert cal2.startswith("Cal2:0.9800,0.0600,0.0300,0.0600,1.0300,0.1000,")
    for line in (cal1, cal2):
        echo = mc.parse_echo(line + "\r")
        assert echo is not None and not mc.echo_differences(v, echo)
    assert mc.parse_echo("Raw:1,2,3,4,5,6,7,8,9") is None and mc.parse_echo("Cal1:1,2") is None
    wrong = mc.parse_echo(cal1.replace("-45.690", "-45.700"))
    assert mc.echo_differences(v, wrong) == ["offset x sent -45.69 echoed -45.700"]


def test_the_board_finds_the_packet_anywhere_in_the_stream():
    board = MotionCalBoard(SimulatedSource("realistic", 1, imu=True))
    packet = mc.encode(values())
    assert board.receive(b"noise\x75" + packet[:30]) == b""
    answer = board.receive(packet[30:])
    assert b"Wrote calibration" in answer and b"Cal1:" in answer and board.packets == 1
    bad = bytearray(packet)
    bad[10] ^= 0xFF
    board.receive(bytes(bad))
    assert board.rejected == 1 and board.stored == values()
    line = board.raw_line().decode()
    assert line.startswith("Raw:") and line.endswith("\r\n") and len(line.split(",")) == 9


def start_device_sim():
    """``ironcal device-sim --protocol motioncal`` in its own process; returns (process, pty path)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ironcal", "device-sim", "--pty", "--protocol", "motioncal", "--duration", "120"],
        stdout=subprocess.PIPE,
        text=True,
    )
    return proc, proc.stdout.readline().strip()


def test_upload_to_a_motioncal_board_end_to_end(tmp_path, run_cli):
    cal = truth_calibration("symmetric")
    cal.save(tmp_path / "cal.json")
    proc, path = start_device_sim()
    try:
        assert path.startswith("/dev/"), path
        r = run_cli("upload", tmp_path / "cal.json", "--port", path, "--protocol", "motioncal")
        assert r.code == 0, r.err
        assert "the board echoed it" in r.out and "exact:" in r.out
        r = run_cli("acquire", "--port", path, "--format", "motioncal", "--samples", "40", "-o", tmp_path / "raw.csv")
        assert r.code == 0, r.err
    finally:
        proc.terminate()
        summary = proc.communicate(timeout=30)[0]
    assert "1 calibration packet(s) stored, 0 rejected" in summary
    rec = read_recording(tmp_path / "raw.csv")
    assert len(rec) == 40 and rec.mag_units == "uT"


class Forgetful(MotionCalBoard):
    """A board that stores the offsets to 0.1 µT only."""

    def receive(self, data):
        answer = super().receive(data)
        if self.packets:
            v = self.stored
            self.stored = mc.packet_values(np.round(v.offset, 1), v.field, v.soft_iron)
            answer = self.echo()
        return answer


def upload_to(board, cal_path, run_cli):
    """``ironcal upload CAL --protocol motioncal`` to ``board`` running behind a pty; the result."""
    master, slave, path = open_pty()
    thread = threading.Thread(target=board.run, args=(master,), daemon=True)
    thread.start()
    try:
        return run_cli("upload", cal_path, "--port", path, "--protocol", "motioncal")
    finally:
        board.stop_requested = True
        thread.join(5)
        os.close(master)
        os.close(slave)


def test_a_board_that_stores_something_else_is_caught(tmp_path, run_cli, monkeypatch):
    monkeypatch.setattr(mc, "ECHO_TIMEOUT_S", 2.0)
    cal = truth_calibration("symmetric")
    cal.save(tmp_path / "cal.json")
    board = Forgetful(SimulatedSource("realistic", 1))
    r = upload_to(board, tmp_path / "cal.json", run_cli)
    assert r.code == 2 and "did not echo the calibration sent: offset" in r.err and "hint" in r.err


def test_a_board_that_never_echoes(tmp_path, run_cli, monkeypatch):
    monkeypatch.setattr(mc, "ECHO_TIMEOUT_S", 1.0)
    truth_calibration().save(tmp_path / "cal.json")
    board = MotionCalBoard(SimulatedSource("realistic", 1), echo_every=10**9)
    board.echo = lambda: b""  # a sketch that prints Raw: only
    r = upload_to(board, tmp_path / "cal.json", run_cli)
    assert r.code == 2 and "no Cal1:/Cal2: echo" in r.err and "Raw: lines seen" in r.err
