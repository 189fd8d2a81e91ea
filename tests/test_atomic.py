"""Outputs: written whole or not at all, never over an input, a folder, a device or a link."""

import os
import stat

import pytest

from ironcal.atomic import atomic_write, check_output_path
from ironcal.errors import InputError


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(path) as f:
            f.write("new, half")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old" and list(tmp_path.iterdir()) == [path]


def test_new_files_get_the_usual_permissions_and_replaced_ones_keep_theirs(tmp_path):
    mask = os.umask(0o022)
    try:
        with atomic_write(tmp_path / "new.txt") as f:
            f.write("x")
        assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o644
        old = tmp_path / "old.txt"
        old.write_text("x")
        old.chmod(0o600)
        with atomic_write(old) as f:
            f.write("y")
        assert stat.S_IMODE(old.stat().st_mode) == 0o600
    finally:
        os.umask(mask)


def test_a_symbolic_link_is_written_through(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    with atomic_write(check_output_path(link, force=True)) as f:
        f.write("new")
    assert link.is_symlink() and target.read_text() == "new"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.mkdir(), "is a folder"),
        (lambda p: os.mkfifo(p), "is not a regular file"),
    ],
)
def test_folders_and_special_files_are_refused_even_with_force(tmp_path, make, message):
    path = tmp_path / "thing"
    make(path)
    with pytest.raises(InputError, match=message):
        check_output_path(path, force=True)


def test_an_input_reached_through_another_name_is_refused(tmp_path):
    data = tmp_path / "data.csv"
    data.write_text("1 2 3\n")
    os.link(data, tmp_path / "hard.csv")
    with pytest.raises(InputError, match="would overwrite an input"):
        check_output_path(tmp_path / "hard.csv", force=True, inputs=(data,))


def test_an_unwritable_place_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot write|permission denied"):
        with atomic_write("/proc/ironcal-test.json") as f:
            f.write("x")
    with pytest.raises(InputError, match="the output folder does not exist"):
        check_output_path(tmp_path / "no" / "such.csv", force=False)
    with pytest.raises(InputError, match="the output file name is empty"):
        check_output_path("", force=False)


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="reads descriptors' paths from /proc")
def test_the_folder_is_synced_after_the_name_is_given(tmp_path, monkeypatch):
    import ironcal
    from ironcal.report.output import write_report
    from small_disk import synced_folders

    synced = synced_folders(monkeypatch)
    with atomic_write(tmp_path / "cal.json") as f:
        f.write("{}")
    assert synced == [str(tmp_path)]  # a power cut after the rename keeps the new name
    synced.clear()
    rec, _ = ironcal.simulate(ironcal.sim.paper_sensor(), ironcal.sim.Motion("sphere"), n_samples=500, seed=2)
    write_report(rec, ironcal.calibrate(rec, method="paper"), tmp_path / "report")
    assert synced[-1] == str(tmp_path) and os.path.basename(synced[-2]).startswith(".report.")
