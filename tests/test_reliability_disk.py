"""Full disks, quotas, I/O errors and read-only targets (issue 16): every writer exits 2 saying what was kept,
leaves no temporary and no empty or partial output; acquisition on a full disk stops with its summary and a
file whose every row is whole, which ``ironcal fit`` reads.

The disk is a real 64 KB tmpfs when the test may mount one (CI runs as root), else a folder whose writes fail
beyond 64 KB (:mod:`small_disk`).
"""

import errno
import json
import os

import numpy as np
import pytest

from ironcal.atomic import atomic_write, write_error
from ironcal.errors import ExitCode, OutputError
from ironcal.recording import read_recording
from ironcal.serial.acquire import CsvSink
from ironcal.serial.decoder import Reading
from pty_device import DeviceThread
from small_disk import small_disk as _small_disk
from small_disk import synced_folders


@pytest.fixture
def disk(tmp_path, monkeypatch):
    yield from _small_disk(tmp_path, monkeypatch)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A recording of 400 samples (46 KB) and its calibration, outside the small disk."""
    import io

    from ironcal.cli import main

    folder = tmp_path_factory.mktemp("inputs")
    rec, cal = folder / "rec.csv", folder / "cal.json"
    out = io.StringIO()
    assert main(["simulate", "--samples", "400", "--seed", "3", "-o", str(rec)], out=out, err=out) == 0, out.getvalue()
    assert main(["fit", str(rec), "--method", "paper", "--field", "40.4", "-o", str(cal)], out=out, err=out) == 0
    return rec, cal


def refused(r, *words):
    """Exit 2, one error line and its hint, no traceback."""
    lines = r.err.strip().splitlines()
    assert r.code == ExitCode.BAD_INPUT, r.out + r.err
    assert lines[0].startswith("ironcal: error: ") and "Traceback" not in r.err and len(lines) <= 2, r.err
    for w in words:
        assert w in r.err, r.err


# ---------------------------------------------------------------- every writer


@pytest.mark.parametrize(
    "name, argv, leave",
    [
        ("sim.csv", lambda rec, cal, out: ["simulate", "--samples", "2000", "--seed", "1", "-o", out], 0),
        ("applied.csv", lambda rec, cal, out: ["apply", cal, rec, "-o", out], 8192),
        ("filtered.csv", lambda rec, cal, out: ["filter", rec, "--cutoff", "5", "--rate", "100", "-o", out], 8192),
        ("cal.json", lambda rec, cal, out: ["fit", rec, "--method", "paper", "-o", out], 0),
        ("h.csv", lambda rec, cal, out: ["heading", cal, rec, "--declination", "1", "-o", out], 4096),
        ("report", lambda rec, cal, out: ["report", cal, rec, "-o", out], 0),
        ("x.h", lambda rec, cal, out: ["export", cal, "--to", "c", "-o", out], 0),
        ("theirs.json", None, 0),  # import: below
    ],
)
def test_every_writer_on_a_full_disk_exits_2_and_leaves_nothing(disk, inputs, run_cli, name, argv, leave):
    rec, cal = inputs
    out = disk.path / name
    if argv is None:  # import: a PX4 parameter file read from elsewhere
        params = disk.path.parent / "mag.params"
        r = run_cli("export", cal, "--to", "px4", "-o", params)
        assert r.code == 0, r.err
        argv = lambda rec, cal, out: ["import", params, "--from", "px4", "-o", out]  # noqa: E731
    disk.fill(leave)
    r = run_cli(*argv(rec, cal, out))
    refused(r, "the disk is full", "nothing was written", "free some space")
    assert disk.leftovers() == []  # no output, no temporary


def test_a_writer_keeps_the_old_file_when_the_new_one_does_not_fit(disk, inputs, run_cli):
    rec, cal = inputs
    out = disk.path / "cal.json"
    out.write_text("old")
    disk.fill(0)
    r = run_cli("fit", rec, "--method", "paper", "-o", out, "--force")
    refused(r, "the disk is full", "an existing cal.json is unchanged")
    assert out.read_text() == "old" and disk.leftovers() == ["cal.json"]


def test_a_read_only_target_is_exit_2(disk, inputs, run_cli):
    rec, cal = inputs
    disk.read_only()
    refused(run_cli("fit", rec, "-o", disk.path / "cal.json"), "read-only", "write to another folder")
    refused(run_cli("report", cal, rec, "-o", disk.path / "rep"), "read-only")
    refused(run_cli("simulate", "--samples", "50", "--seed", "1", "-o", disk.path / "s.csv"), "read-only")


def test_the_device_sim_report_on_a_full_disk_is_exit_2(disk, run_cli):
    disk.fill(0)
    r = run_cli("device-sim", "--pty", "--duration", "3", "--report", disk.path / "faults.json")
    refused(r, "the disk is full")
    assert disk.leftovers() == []


@pytest.mark.parametrize(
    "code, words",
    [
        (errno.ENOSPC, "the disk is full"),
        (errno.EDQUOT, "the disk quota is exceeded"),
        (errno.EIO, "input/output error"),
        (errno.EROFS, "read-only"),
        (errno.EACCES, "permission denied"),
    ],
)
def test_each_refusal_is_worded_with_what_was_kept(tmp_path, code, words):
    error = write_error(OSError(code, os.strerror(code)), tmp_path / "x", "nothing was written")
    assert isinstance(error, OutputError) and error.exit_code == ExitCode.BAD_INPUT
    assert words in error.message and "nothing was written" in error.message and error.hint


@pytest.mark.parametrize("code", [errno.EDQUOT, errno.EIO])
def test_a_quota_or_an_io_error_while_writing_leaves_the_old_file(tmp_path, monkeypatch, code):
    out = tmp_path / "cal.json"
    out.write_text("old")
    real = os.fsync

    def failing(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "fsync", failing)
    with pytest.raises(OutputError, match="unchanged"):
        with atomic_write(out) as f:
            f.write("new")
    monkeypatch.setattr(os, "fsync", real)
    assert out.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["cal.json"]


# ---------------------------------------------------------------- acquisition


def test_acquire_on_a_disk_that_fills_stops_with_its_summary_and_a_whole_file(disk, tmp_path, run_cli):
    disk.fill(16 * 1024)  # about 150 rows
    out = disk.path / "session.csv"
    with DeviceThread(seed=5, stopped=True, speed=10.0) as dev:
        r = run_cli("acquire", "--port", dev.path, "--no-display", "--samples", "100000", "-o", out)
    refused(r, "the disk is full", "samples before are saved in", "every row whole")
    assert "saved " in r.out and "stopped: the recording could not be written" in r.out  # the summary
    rec = read_recording(out)  # every row whole: ironcal's own reader takes it
    saved = int(r.out.split("saved ")[1].split(" samples")[0])
    assert len(rec) == saved > 50
    rows = [line for line in out.read_text().splitlines() if not line.startswith("#")][1:]
    seq = np.array([int(line.rsplit(",", 1)[1]) for line in rows])
    assert np.array_equal(np.diff(seq), np.ones(len(seq) - 1))  # contiguous: no row lost before the end
    fitted = run_cli("fit", out, "--method", "paper", "-o", tmp_path / "cal.json")
    assert fitted.code in (0, 3), fitted.err  # read (whether 1.5 s of turning defines an ellipsoid is another matter)
    assert disk.leftovers() == ["session.csv"]


def test_board_fit_record_on_a_full_disk_keeps_the_fit_and_a_whole_recording(disk, tmp_path, run_cli):
    disk.fill(24 * 1024)  # about 190 rows: the board's fit goes on without the recording
    record, cal = disk.path / "fit.csv", tmp_path / "cal.json"
    with DeviceThread(seed=5, stopped=True, speed=10.0) as dev:
        r = run_cli("board-fit", "--port", dev.path, "--no-display", "--samples", "3000", "-o", cal, "--record", record)
    refused(r, "the disk is full", "every row whole")
    assert "board fit (paper (on board))" in r.out and json.loads(cal.read_text())["method"] == "paper (on board)"
    assert len(read_recording(record)) > 50 and disk.leftovers() == ["fit.csv"]


def reading(k: int) -> Reading:
    return Reading(t=0.01 * k, mag=(10.0 + k, -5.0, 20.0), seq=k)


def test_a_refused_row_is_cut_back_whole_and_later_writes_stay_refused(tmp_path, monkeypatch):
    sink = CsvSink(tmp_path / "r.csv", force=False, comments=["test"])
    for k in range(5):
        sink.write(reading(k), "uT", [])
    real = os.write

    def half_then_eio(fd, data):  # the disk takes half a row, then fails
        if fd == sink._fd:
            real(fd, bytes(data)[: len(data) // 2])
            raise OSError(errno.EIO, "Input/output error")
        return real(fd, data)

    monkeypatch.setattr(os, "write", half_then_eio)
    with pytest.raises(OutputError, match="the 5 samples before are saved"):
        sink.write(reading(5), "uT", [])
    with pytest.raises(OutputError):
        sink.write(reading(6), "uT", [])
    monkeypatch.setattr(os, "write", real)
    sink.close()
    rec = read_recording(tmp_path / "r.csv")
    assert len(rec) == 5 and rec.mag[:, 0].tolist() == [10.0, 11.0, 12.0, 13.0, 14.0]


def test_an_output_never_exists_empty(tmp_path):
    sink = CsvSink(tmp_path / "e.csv", force=False, comments=[])
    assert not (tmp_path / "e.csv").exists()  # until the first sample: a hidden temporary
    sink.write(reading(0), "uT", [])
    assert len(read_recording(tmp_path / "e.csv")) == 1
    sink.close()
    assert [p.name for p in tmp_path.iterdir()] == ["e.csv"]


def test_a_recording_s_name_is_synced_to_its_folder_when_it_appears(tmp_path, monkeypatch):
    synced = synced_folders(monkeypatch)
    sink = CsvSink(tmp_path / "s.csv", force=False, comments=[])
    sink.write(reading(0), "uT", [])  # the first sample publishes the file
    assert (tmp_path / "s.csv").exists() and synced == [str(tmp_path)]
    sink.close()


def test_the_demo_on_a_full_disk_is_exit_2_and_leaves_no_temporary(disk, run_cli):
    disk.fill(0)
    refused(run_cli("demo", "--output-dir", disk.path / "demo"), "sim.csv: the disk is full", "nothing was written")
    assert disk.leftovers() == ["demo"] and list((disk.path / "demo").iterdir()) == []  # the folder it was given


def test_a_live_recording_on_a_disk_that_fills_ends_whole_and_the_stream_goes_on(disk):
    pytest.importorskip("aiohttp", reason="the live extra is not installed: pip install -e '.[live]'")
    import time

    from ironcal.live.link import SerialLink
    from ironcal.live.samples import Samples
    from ironcal.serial.acquire import open_port

    disk.fill(4 * 4096)  # room for a few hundred rows
    with DeviceThread(seed=5, stopped=False, speed=5.0) as dev:
        samples = Samples()
        link = SerialLink(dev.path, 115200, "auto", None, samples, disk.path, port=open_port(dev.path, 115200))
        link.start()
        try:
            deadline = time.monotonic() + 60  # a bound on a hung test, not a measurement
            while link.recorder is None and time.monotonic() < deadline:
                time.sleep(0.05)
            started = link.call(link.record_start).result(timeout=30)
            while link.recording_error is None and time.monotonic() < deadline:
                time.sleep(0.05)
            at_failure = len(samples)
            while len(samples) < at_failure + 200 and time.monotonic() < deadline:
                time.sleep(0.05)
            info = link.call(link.recording_info).result(timeout=30)
            streaming = link.status()
        finally:
            link.stop()
    assert started["active"] and not info["active"] and streaming == "streaming"
    assert "the disk is full" in info["error"] and "every row whole" in info["error"]
    assert len(samples) >= at_failure + 200  # the page's stream went on
    rec = read_recording(started["path"])
    assert len(rec) >= 50 and f"the {len(rec)} samples before are saved" in info["error"]
    assert disk.leftovers() == [os.path.basename(started["path"])]  # no temporary
    assert any("recording stopped: " in e for e in link.events)


def test_board_fit_output_on_a_full_disk_is_exit_2_with_the_fit_shown_and_the_recording_kept(disk, tmp_path, run_cli):
    disk.fill(0)
    cal, record = disk.path / "cal.json", tmp_path / "fit.csv"
    with DeviceThread(seed=5, stopped=True, speed=10.0) as dev:
        r = run_cli("board-fit", "--port", dev.path, "--no-display", "--samples", "3000", "-o", cal, "--record", record)
    refused(r, "the disk is full", "nothing was written")
    assert "board fit (paper (on board))" in r.out  # the result is shown even though it could not be saved
    assert len(read_recording(record)) > 1000 and disk.leftovers() == []
