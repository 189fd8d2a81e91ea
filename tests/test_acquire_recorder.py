"""The recorder without a real port: reconnecting after a lost port, the CSV layout, coverage tracking."""

import os
import stat

import numpy as np
import pytest
import serial

from ironcal.errors import InputError
from ironcal.recording import read_recording
from ironcal.serial import protocol as P
from ironcal.serial.acquire import CoverageTracker, CsvSink, Limits, Recorder
from ironcal.serial.decoder import StreamDecoder

HELLO = P.Hello("0.1.0", 0x71, 0x48, (128, 128, 128), 150, 100, 0, 0, "RAW", True, False)


class FakePort:
    """Hands out ``chunks`` one per read (an exception instance is raised instead); records what is written."""

    def __init__(self, chunks):
        self.chunks = list(chunks)
        self.written = b""

    def read(self, n):
        if not self.chunks:
            return b""
        chunk = self.chunks.pop(0)
        if isinstance(chunk, Exception):
            raise chunk
        return chunk

    def write(self, data):
        self.written += data

    def close(self):
        pass


def lines(seqs):
    return b"".join(P.encode(P.Sample(k, 10_000 * k, (100 + k, -50, 200), k == 3)) for k in seqs)


def test_lost_port_is_reopened_and_recording_continues(tmp_path):
    first = FakePort([P.encode(HELLO), lines(range(0, 5)), serial.SerialException("device disconnected")])
    second = FakePort([P.encode(HELLO), lines(range(8, 12))])
    reopened = []

    def reopen(path):
        reopened.append(path)
        if len(reopened) == 1:
            raise InputError("no such serial port", where=path)  # not back yet
        return second

    sink = CsvSink(tmp_path / "r.csv", force=False, comments=["test"])
    recorder = Recorder(first, "/dev/fake", StreamDecoder("ironcal"), sink, Limits(samples=9, retry_s=5), reopen=reopen)
    status = recorder.run()
    assert status.reconnects == 1 and not status.port_lost and status.stopped_by == "9 samples recorded"
    assert reopened == ["/dev/fake", "/dev/fake"]
    assert b"$ICHELLO" in first.written and b"$ICHELLO" in second.written  # asks each connection who is there
    assert recorder.decoder.counts.missing == 3  # 5, 6 and 7 never arrived: 8 follows 4
    rec = read_recording(tmp_path / "r.csv")
    assert len(rec) == 9 and rec.mag_units == "uT"
    assert rec.mag[:, 0] == pytest.approx([15.0 + 0.15 * k for k in (0, 1, 2, 3, 4, 8, 9, 10, 11)])
    assert rec.overflow.tolist() == [k == 3 for k in (0, 1, 2, 3, 4, 8, 9, 10, 11)]
    assert any("port is back" in e for e in status.events)


def test_port_that_never_returns_keeps_the_file(tmp_path):
    port = FakePort([P.encode(HELLO), lines(range(3)), OSError(5, "Input/output error")])
    sink = CsvSink(tmp_path / "k.csv", force=False, comments=[])
    status = Recorder(port, "/dev/fake", StreamDecoder("auto"), sink, Limits(retry_s=0)).run()
    assert status.port_lost and status.stopped_by == "the port was lost"
    assert len(read_recording(tmp_path / "k.csv")) == 3


def test_no_sample_leaves_no_file_and_an_existing_file_is_refused(tmp_path):
    sink = CsvSink(tmp_path / "e.csv", force=False, comments=[])
    status = Recorder(FakePort([]), "/dev/fake", StreamDecoder("ironcal"), sink, Limits(duration_s=0.2)).run()
    assert status.recorded == 0 and not (tmp_path / "e.csv").exists()
    (tmp_path / "x.csv").write_text("data\n")
    with pytest.raises(InputError, match="already exists"):
        CsvSink(tmp_path / "x.csv", force=False, comments=[])


def test_silent_hello_is_a_clear_error(tmp_path, monkeypatch):
    import ironcal.serial.acquire as A

    monkeypatch.setattr(A, "HELLO_RETRY_S", 0.01)
    port = FakePort([lines([k]) for k in range(400)])
    sink = CsvSink(tmp_path / "h.csv", force=False, comments=[])
    with pytest.raises(InputError, match="does not answer"):
        Recorder(port, "/dev/fake", StreamDecoder("ironcal"), sink, Limits()).run()
    assert port.written.count(b"$ICHELLO") == A.HELLO_ATTEMPTS and not (tmp_path / "h.csv").exists()


def test_coverage_tracker_centres_an_offset_sphere():
    rng = np.random.default_rng(2)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    tracker = CoverageTracker()
    centre = np.array([15000.0, -8000.0, 9000.0])  # far outside the data, as on jremington's mag3 file
    for v in centre + 3000 * d:
        tracker.add(v)
    assert tracker.centre() == pytest.approx(centre, abs=1e-6)
    cov, hint = tracker.update()
    assert cov.fraction == 1.0 and hint is None


def test_wrong_format_is_pointed_out(tmp_path):
    port = FakePort([P.encode(HELLO)] + [lines([k]) for k in range(60)])
    sink = CsvSink(tmp_path / "w.csv", force=False, comments=[])
    status = Recorder(port, "/dev/fake", StreamDecoder("motioncal"), sink, Limits(duration_s=0.3)).run()
    assert status.recorded == 0
    assert any("no motioncal sample yet: is --format right?" in e for e in status.events)


def test_rows_reach_the_disk_within_a_second(tmp_path, monkeypatch):
    import ironcal.serial.acquire as A

    now = [0.0]

    class SlowPort(FakePort):
        def read(self, n):  # each read takes 0.1 s of the fake clock
            now[0] += 0.1
            return super().read(n)

    synced = []
    monkeypatch.setattr(A.time, "monotonic", lambda: now[0])
    folder_synced = lambda fd: stat.S_ISDIR(os.fstat(fd).st_mode)  # noqa: E731 (once, when the file is named)
    monkeypatch.setattr(A.os, "fsync", lambda fd: None if folder_synced(fd) else synced.append(now[0]))
    port = SlowPort([P.encode(HELLO), lines(range(3))])  # then silence
    sink = CsvSink(tmp_path / "f.csv", force=False, comments=[])
    Recorder(port, "/dev/fake", StreamDecoder("ironcal"), sink, Limits(duration_s=3.0), clock=lambda: now[0]).run()
    # the rows came at 0.2 s: synced within a second although nothing more arrives, then at the end
    assert len(synced) == 2 and 1.0 <= synced[0] <= 1.2 + 1e-9 and synced[1] == pytest.approx(3.0)


def test_coverage_is_computed_from_at_most_the_thinned_directions(monkeypatch):
    import ironcal.serial.acquire as A

    sizes, real_coverage = [], A.coverage
    monkeypatch.setattr(A, "COVERAGE_MAX_POINTS", 100)
    monkeypatch.setattr(A, "coverage", lambda d, cells: sizes.append(len(d)) or real_coverage(d, cells))
    tracker = CoverageTracker()
    d = np.random.default_rng(3).normal(size=(199, 3))
    for v in 40 * d / np.linalg.norm(d, axis=1, keepdims=True):
        tracker.add(v)
    cov, _ = tracker.update()
    assert sizes == [100] and cov.fraction > 0.5  # every other sample, evenly over the run


def test_force_replaces_an_old_recording_only_when_a_sample_arrives(tmp_path):
    old = tmp_path / "old.csv"
    old.write_text("the previous session\n")
    sink = CsvSink(old, force=True, comments=[])
    Recorder(FakePort([]), "/dev/fake", StreamDecoder("ironcal"), sink, Limits(duration_s=0.2)).run()
    assert old.read_text() == "the previous session\n" and sorted(tmp_path.iterdir()) == [old]
    sink = CsvSink(old, force=True, comments=[])
    Recorder(
        FakePort([P.encode(HELLO), lines(range(4))]), "/dev/fake", StreamDecoder("ironcal"), sink, Limits(samples=4)
    ).run()
    assert len(read_recording(old)) == 4 and sorted(tmp_path.iterdir()) == [old]


def test_the_turn_hint_names_the_axes_printed_on_an_mpu9250_board():
    from dataclasses import replace

    from ironcal.coverage import turn_hint
    from ironcal.serial.acquire import hint_text

    hint = turn_hint(np.array([0.0, 1.0, 0.0]), np.array([[0.0, 0.0, 1.0]]))  # field from mag y to mag z: about mag -x
    assert hint.describe() == "turn about -x by about 90 deg"
    assert hint_text(hint, replace(HELLO, imu_id=0x00)) == "turn about -x by about 90 deg (magnetometer axes)"
    # the MPU-9250's accelerometer y is the AK8963's x
    assert hint_text(hint, replace(HELLO, imu_id=0x71)) == "turn about -y by about 90 deg (accelerometer axes)"
    assert hint_text(None, HELLO) == "every cell is covered"
