"""The command line's allocator settings (ironcal.allocator): applied once, never over a user's own, and the
commands' results unchanged."""

import sys

import numpy as np
import pytest

from ironcal import allocator
from ironcal.cli import main
from ironcal.recording import read_recording


def test_a_users_own_allocator_setting_is_left_alone(monkeypatch):
    monkeypatch.setattr(allocator, "_done", False)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "131072")
    assert allocator.keep_freed_memory() is False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_on_linux_the_settings_take_effect_once(monkeypatch):
    monkeypatch.setattr(allocator, "_done", False)
    for name in allocator.USER_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    assert allocator.keep_freed_memory() is True
    assert allocator.keep_freed_memory() is False  # once per process


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc environment variables")
def test_a_new_process_gets_the_settings_through_its_environment_unless_the_user_has_some(monkeypatch):
    for name in allocator.USER_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    env = allocator.worker_environment()
    assert env == {"MALLOC_MMAP_THRESHOLD_": str(32 * 2**20), "MALLOC_TRIM_THRESHOLD_": str(256 * 2**20)}
    monkeypatch.setenv("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=65536")
    assert allocator.worker_environment() == {}


def test_commands_that_set_it_give_the_same_results(tmp_path, monkeypatch):
    monkeypatch.setattr(allocator, "_done", False)
    v = np.random.default_rng(1).normal(size=(500, 3))
    v = 40 * v / np.linalg.norm(v, axis=1)[:, None] + [5.0, -3.0, 2.0]  # a sphere with an offset
    rec = tmp_path / "rec.csv"
    rec.write_text("mx,my,mz\n" + "".join(f"{a:.3f},{b:.3f},{c:.3f}\n" for a, b, c in v))
    assert main(["fit", str(rec), "--method", "paper", "-o", str(tmp_path / "cal.json")]) == 0
    assert main(["apply", str(tmp_path / "cal.json"), str(rec), "-o", str(tmp_path / "out.csv")]) == 0
    np.testing.assert_allclose(np.linalg.norm(read_recording(tmp_path / "out.csv").mag, axis=1), 40.0, rtol=1e-3)
