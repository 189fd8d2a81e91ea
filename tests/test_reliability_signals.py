"""Signals (issue 16): SIGINT, SIGTERM and SIGHUP at start-up, mid-write and mid-recording, and SIGKILL.

Each case runs ironcal in a subprocess and sends the signal at a chosen moment, reached deterministically:
during the imports (an import hook sends it when numpy is first imported), mid-write (after the first block
of rows), mid-recording (once the file holds rows). The rule (README, docs/reliability.md): a signal exits
130 with one line and leaves no file, no temporary; during a recording it stops the recording, which keeps
its file and prints its summary (exit 0); SIGKILL, which no program sees, leaves at most a hidden temporary
that blocks nothing.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ironcal.board_sim.virtual import open_pty
from ironcal.recording import read_recording
from pty_device import DeviceThread

SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP}


def _default_signals() -> None:
    """Each process under test starts with the default action for these signals, whatever the test runner
    inherited (under ``nohup`` SIGHUP is ignored, and ironcal then rightly keeps ignoring it)."""
    for signum in SIGNALS.values():
        signal.signal(signum, signal.SIG_DFL)


#: Runs ironcal's command line with a trigger: ``when`` is "import" (the first import of numpy),
#: "import-cli" (the import of ironcal.cli, before its main can catch anything) or "write" (after the first
#: block of rows written), ``signum`` the signal sent to the process itself then. ``entry``: "main"
#: (ironcal.cli.main), "-m" (python -m ironcal) or "script" (what the installed ``ironcal`` script runs).
_RUNNER = """
import os, sys
when, signum, entry, argv = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]

def fire():
    os.kill(os.getpid(), signum)

if when in ("import", "import-cli"):
    module = "numpy" if when == "import" else "ironcal.cli"
    class Trigger:
        fired = False
        def find_spec(self, name, path=None, target=None):
            if name == module and not Trigger.fired:
                Trigger.fired = True
                fire()
            return None
    sys.meta_path.insert(0, Trigger())
elif when == "write":
    import ironcal.csv_write as W
    real = W.write_table
    def write_table(f, table, *a, **k):
        real(f, table[: W.BLOCK_ROWS], *a, **k)
        f.flush()
        fire()
        real(f, table[W.BLOCK_ROWS :], *a, **k)
    W.write_table = write_table
if entry == "-m":
    import runpy
    sys.argv = ["ironcal", *argv]
    runpy.run_module("ironcal", run_name="__main__")
elif entry == "script":
    from ironcal.console import run
    sys.argv = ["ironcal", *argv]
    raise SystemExit(run())
else:
    from ironcal.cli import main
    raise SystemExit(main(argv))
"""


def run(when: str, signum: int, *argv, entry: str = "main", cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", _RUNNER, when, str(int(signum)), entry, *map(str, argv)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
        preexec_fn=_default_signals,
    )


def interrupted(p: subprocess.CompletedProcess) -> None:
    assert p.returncode == 130, p.stderr
    assert p.stderr == "ironcal: interrupted\n", p.stderr  # one line, no traceback


@pytest.mark.parametrize("name", SIGNALS)
def test_a_signal_during_start_up_exits_130_with_one_line(tmp_path, name):
    p = run("import", SIGNALS[name], "simulate", "--samples", "100", "--seed", "1", "-o", tmp_path / "s.csv")
    interrupted(p)
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_while_python_m_ironcal_imports_its_command_line_exits_130(tmp_path):
    p = run("import", signal.SIGINT, "--version", entry="-m")
    interrupted(p)


@pytest.mark.parametrize("name", SIGNALS)
@pytest.mark.parametrize("entry", ["script", "-m"])
def test_a_signal_while_the_program_imports_its_command_line_exits_130(tmp_path, name, entry):
    p = run("import-cli", SIGNALS[name], "--version", entry=entry)
    interrupted(p)


def test_the_installed_script_starts_where_the_signals_are_handled():
    from importlib.metadata import entry_points

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "ironcal"]
    assert script.value == "ironcal.console:run"


@pytest.mark.parametrize("name", SIGNALS)
def test_a_signal_mid_write_leaves_neither_output_nor_temporary(tmp_path, name):
    # issue 16: SIGTERM while simulate wrote left hidden .tmp files behind (113 MB); SIGHUP was not handled
    p = run("write", SIGNALS[name], "simulate", "--samples", "20000", "--seed", "1", "-o", tmp_path / "s.csv")
    interrupted(p)
    assert list(tmp_path.iterdir()) == []


def test_sigkill_mid_write_leaves_no_output_and_the_rerun_works(tmp_path):
    out = tmp_path / "s.csv"
    p = run("write", signal.SIGKILL, "simulate", "--samples", "20000", "--seed", "1", "-o", out)
    assert p.returncode == -signal.SIGKILL
    assert not out.exists()  # never half-written: at most a hidden temporary, which no one reads
    assert all(f.name.startswith(".s.csv.") for f in tmp_path.iterdir())
    again = run("none", 0, "simulate", "--samples", "20000", "--seed", "1", "-o", out)
    assert again.returncode == 0, again.stderr
    assert len(read_recording(out)) == 20000


# ---------------------------------------------------------------- mid-recording


def start_acquire(port: str, out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ironcal", "acquire", "--port", port, "--no-display", "-o", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )


def wait_for(condition, proc: subprocess.Popen, what: str, timeout: float = 60.0) -> None:
    """Poll until ``condition()`` holds (the process still running); the timeout only ends a hung test."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"ended before {what}: {proc.communicate()}"
        assert time.monotonic() < deadline, f"{what} did not happen"
        time.sleep(0.05)


def rows(path: Path) -> int:
    try:
        return sum(1 for line in path.read_text().splitlines() if line[:1].isdigit())
    except (FileNotFoundError, UnicodeDecodeError):
        return 0


@pytest.mark.parametrize("name", SIGNALS)
def test_a_signal_mid_recording_stops_it_with_its_summary_and_a_valid_file(tmp_path, name):
    out = tmp_path / "session.csv"
    with DeviceThread(seed=2, stopped=True, speed=10.0) as dev:
        proc = start_acquire(dev.path, out)
        wait_for(lambda: rows(out) >= 50, proc, "50 rows")
        proc.send_signal(SIGNALS[name])
        stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "saved " in stdout and "stopped: interrupted (a signal)" in stdout and stderr == ""
    rec = read_recording(out)
    assert len(rec) >= 50
    seq = [int(line.rsplit(",", 1)[1]) for line in out.read_text().splitlines() if line[:1].isdigit()]
    assert np.array_equal(np.diff(seq), np.ones(len(seq) - 1))
    assert [p.name for p in tmp_path.iterdir()] == ["session.csv"]


def test_sigkill_mid_recording_leaves_whole_rows(tmp_path):
    out = tmp_path / "session.csv"
    with DeviceThread(seed=2, stopped=True, speed=10.0) as dev:
        proc = start_acquire(dev.path, out)
        wait_for(lambda: rows(out) >= 50, proc, "50 rows")
        proc.kill()
        proc.communicate(timeout=60)
    assert len(read_recording(out)) >= 50  # every row the OS was handed is whole


def test_sigkill_before_the_first_sample_leaves_no_file_that_blocks_the_rerun(tmp_path):
    # issue 16: the output was created at once, so a kill before the first sample left a 0-byte file
    out = tmp_path / "session.csv"
    master, slave, silent = open_pty()  # a port on which nothing ever arrives
    try:
        proc = start_acquire(silent, out)
        wait_for(lambda: any(p.name.startswith(".session.csv.") for p in tmp_path.iterdir()), proc, "the temporary")
        proc.kill()
        proc.communicate(timeout=60)
    finally:
        os.close(master)
        os.close(slave)
    assert not out.exists()
    with DeviceThread(seed=2, stopped=True, speed=10.0) as dev:
        again = start_acquire(dev.path, out, "--samples", "20")
        stdout, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stderr
    assert len(read_recording(out)) == 20


@pytest.mark.parametrize("name", SIGNALS)
def test_a_signal_while_the_live_page_records_stops_it_with_a_whole_recording(tmp_path, name):
    pytest.importorskip("aiohttp", reason="the live extra is not installed: pip install -e '.[live]'")
    import re
    import urllib.request

    argv = ["live", "--sim", "--no-browser", "--output-dir", tmp_path, "--http-port", "0"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ironcal", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )
    try:
        url = None
        while url is None:  # the page's address is printed once it listens
            line = proc.stdout.readline()
            assert line, f"ended before serving: {proc.communicate()}"
            url = next(iter(re.findall(r"open (http://\S+/\?token=\S+)", line)), None)
        base, token = url.split("/?token=")
        start = urllib.request.Request(f"{base}/api/record/start", data=b"{}", headers={"X-Ironcal-Token": token})
        urllib.request.urlopen(start, timeout=30).read()
        recordings = lambda: sorted(tmp_path.glob("recording-*.csv"))  # noqa: E731
        wait_for(lambda: recordings() and rows(recordings()[0]) >= 50, proc, "50 recorded rows")
        proc.send_signal(SIGNALS[name])
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and stderr == "", stderr
    assert "stopped after" in stdout and "last recording: " in stdout
    (path,) = recordings()
    assert len(read_recording(path)) >= 50
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


@pytest.mark.parametrize("name", SIGNALS)
def test_a_signal_during_board_fit_ends_the_fit_with_its_result_and_files(tmp_path, name):
    cal, rec = tmp_path / "cal.json", tmp_path / "fit.csv"
    with DeviceThread(seed=5, stopped=True, speed=10.0) as dev:
        proc = subprocess.Popen(
            [sys.executable, "-m", "ironcal", "board-fit", "--port", dev.path, "--no-display", "--field", "40.4"]
            + ["-o", str(cal), "--record", str(rec)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_default_signals,
        )
        wait_for(lambda: rows(rec) >= 1500, proc, "1500 recorded samples")  # enough turns for the paper's fit
        proc.send_signal(SIGNALS[name])
        stdout, stderr = proc.communicate(timeout=60)
        fitting = dev.device.state.fit_running
    assert proc.returncode == 0, stderr
    assert "board fit (paper (on board))" in stdout and "host check: fit_paper of the same samples agrees" in stdout
    assert not fitting  # the fit was ended on the board ($ICFITEND)
    from ironcal.calibration import Calibration

    assert Calibration.load(cal).n_samples == len(read_recording(rec)) >= 1500
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json", "fit.csv"]
