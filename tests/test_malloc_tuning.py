"""The allocator tuning of the command line for large recordings (ironcal.malloc_tuning): only for large
inputs, once, and the command's results unchanged."""

import sys

import numpy as np
import pytest

from ironcal import malloc_tuning
from ironcal.cli import main
from ironcal.recording import read_recording


def test_small_or_missing_inputs_are_left_alone(tmp_path, monkeypatch):
    monkeypatch.setattr(malloc_tuning, "_done", False)
    small = tmp_path / "small.csv"
    small.write_text("mx,my,mz\n1,2,3\n")
    assert not malloc_tuning.tune_for(small)
    assert not malloc_tuning.tune_for(tmp_path / "missing.csv")
    assert not malloc_tuning._done


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_large_input_tunes_once(tmp_path, monkeypatch):
    monkeypatch.setattr(malloc_tuning, "_done", False)
    monkeypatch.setattr(malloc_tuning, "LARGE_BYTES", 10)
    big = tmp_path / "big.csv"
    big.write_text("mx,my,mz\n1,2,3\n")
    assert malloc_tuning.tune_for(big)
    assert not malloc_tuning.tune()  # once per process


def test_a_command_reads_a_large_recording_the_same(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(malloc_tuning, "_done", False)
    monkeypatch.setattr(malloc_tuning, "LARGE_BYTES", 10)
    v = np.random.default_rng(1).normal(size=(500, 3))
    v = 40 * v / np.linalg.norm(v, axis=1)[:, None] + [5.0, -3.0, 2.0]  # a sphere with an offset
    rec = tmp_path / "rec.csv"
    rec.write_text("mx,my,mz\n" + "".join(f"{a:.3f},{b:.3f},{c:.3f}\n" for a, b, c in v))
    assert main(["fit", str(rec), "--method", "paper", "-o", str(tmp_path / "cal.json")]) == 0
    assert main(["apply", str(tmp_path / "cal.json"), str(rec), "-o", str(tmp_path / "out.csv")]) == 0
    assert malloc_tuning._done == sys.platform.startswith("linux")
    np.testing.assert_allclose(np.linalg.norm(read_recording(tmp_path / "out.csv").mag, axis=1), 40.0, rtol=1e-3)
