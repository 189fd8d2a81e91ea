"""``ironcal batch`` on real Dask clusters (2 single-threaded worker processes, loopback only).

A simulated production fleet of 100 units of 300 samples (4 planted defects) and three bad files:
every recording is a row; the calibrations are those of ``ironcal.calibrate`` on each file; the planted
defects and the bad files are flagged and nothing else; ``--resume`` redoes nothing done; a worker
killed mid-batch leaves a complete batch; manifests override options per row. Nothing here asserts a time.
"""

import contextlib
import csv
import json
import os
import shutil
import signal
import threading
import time

import numpy as np
import pytest

pytest.importorskip("distributed", reason="the fleet extra is not installed: pip install -e '.[fleet]'")

from ironcal import FitOptions, calibrate, read_recording
from ironcal.allocator import worker_environment
from ironcal.fleet import plan, prepare_output, read_results, run_batch, write_fleet
from ironcal.fleet.engine import connect
from ironcal.fleet.family import LIMIT
from ironcal.fleet.results import NAMES, matrix_of, offset_of
from ironcal.fleet.task import cal_path

N_UNITS, N_SAMPLES, SEED = 100, 300, 15
BAD_FILES = {
    "garbage.csv": "mx,my,mz\n1,2,3\n4,five,6\n",
    "empty.csv": "",
    "header_only.csv": "mx,my,mz\n",
}


@pytest.fixture(scope="module")
def cluster():
    """A client of a 2-worker local cluster, as ``ironcal batch`` starts it, shared by the tests of this module
    (per xdist worker)."""
    with connect(workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """The simulated fleet's folder (with the bad files) and its truth."""
    folder = tmp_path_factory.mktemp("fleet") / "line7"
    truth = write_fleet(folder, N_UNITS, seed=SEED, n_samples=N_SAMPLES, n_defects=4)
    for name, text in BAD_FILES.items():
        (folder / name).write_text(text)
    (folder / "binary.csv").write_bytes(bytes(range(256)) * 4)
    return folder, truth


def _reference(path: str):
    """What ``ironcal fit`` computes for one file: (offset, matrix), or the error's class."""
    try:
        cal = calibrate(read_recording(path))
    except Exception as exc:
        return type(exc).__name__
    return cal.offset, cal.matrix


def test_a_batch_of_a_simulated_fleet(fleet, cluster, run_cli, tmp_path):
    folder, truth = fleet
    out = tmp_path / "batch"
    result = run_cli("batch", folder, "-o", out, "--workers", 2)
    assert result.code == 0, result.err
    assert "on the local cluster at tcp://127.0.0.1:" in result.out and "2 workers" in result.out
    assert "dashboard http://127.0.0.1:" in result.out
    rows = read_results(out)
    names = {f"unit{k:04d}" for k in range(1, N_UNITS + 1)} | {"garbage", "empty", "header_only", "binary"}
    assert {r["device_id"] for r in rows} == names  # every file is a row

    # the calibrations are ironcal.calibrate's, file by file (computed on another cluster)
    paths = sorted(r["path"] for r in rows)
    references = dict(zip(paths, cluster.gather(cluster.map(_reference, paths, pure=False))))
    for r in rows:
        ref = references[r["path"]]
        if r["status"] == "ok":
            np.testing.assert_allclose(offset_of(r), ref[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(matrix_of(r), ref[1], rtol=0, atol=1e-12)
            saved = json.loads(cal_path(out, r["device_id"]).read_text())
            assert np.array_equal(saved["offset"], offset_of(r)) and np.array_equal(saved["matrix"], matrix_of(r))
        else:
            assert isinstance(ref, str) and not cal_path(out, r["device_id"]).exists()
            assert ref == ("CalibrationError" if r["status"] == "refused" else "InputError")

    # the planted defects and the bad files are flagged, and nothing else
    planted = {u["device_id"]: u["defect"] for u in truth["units"] if u["defect"]}
    assert sorted(planted.values()) == sorted(["magnetised_part", "swapped_axes", "dead_axis", "no_motion"])
    flagged = {r["device_id"]: r for r in rows if r["flagged"]}
    assert set(flagged) == set(planted) | {"garbage", "empty", "header_only", "binary"}
    for device, defect in planted.items():
        row = flagged[device]
        if defect in ("dead_axis", "no_motion"):
            assert row["status"] == "refused" and "do not trace" in row["reason"]
        elif defect == "magnetised_part":
            assert row["status"] == "ok" and "offset" in row["flag_reason"] and "robust sigma" in row["flag_reason"]
        else:
            assert row["status"] == "ok" and "axis map applied" in row["flag_reason"]
    # a bad file is a row with its reason
    assert flagged["garbage"]["status"] == "error" and "garbage.csv:3" in flagged["garbage"]["reason"]
    assert flagged["empty"]["status"] == "error" and "no numeric rows" in flagged["empty"]["reason"]
    assert flagged["binary"]["status"] == "error" and "UTF-8" in flagged["binary"]["reason"]
    assert all(r["reason"] for r in rows if r["status"] != "ok")
    assert f"flagged: {len(flagged)}" in result.out

    # the two tables hold the same rows, in the documented columns
    with (out / "results.csv").open(newline="") as f:
        text_rows = list(csv.DictReader(f))
    assert tuple(text_rows[0]) == NAMES and len(text_rows) == len(rows)
    for r, t in zip(rows, text_rows):
        assert t["device_id"] == r["device_id"] and t["status"] == r["status"]
        if r["status"] == "ok":
            assert float(t["offset_x"]) == r["offset_x"] and float(t["matrix_23"]) == r["matrix_23"]
            assert r["samples"] == N_SAMPLES and r["heading_error_deg"] > 0 and r["duration_s"] > 0
            assert r["content_sha256"] and len(r["content_sha256"]) == 64

    # fleet.html: self-contained, the rule stated, the flagged devices named
    page = (out / "fleet.html").read_text()
    assert "median absolute deviation (MAD)" in page and f"more than {LIMIT:g} robust sigma" in page
    assert all(f"<b>{device}</b>" in page for device in flagged)
    assert "<link" not in page and 'src="http' not in page and "data:image/png;base64," in page
    assert 'class="sortable"' in page and "<th>offset unit</th>" in page
    assert "(refused): refused" not in page  # the reason says it

    # --resume: nothing done is done again (refused and unreadable files are tried again)
    stamps = {r["device_id"]: cal_path(out, r["device_id"]).stat().st_mtime_ns for r in rows if r["status"] == "ok"}
    again = run_cli("batch", folder, "-o", out, "--resume", "--no-display", "--scheduler", cluster.scheduler.address)
    assert again.code == 0, again.err
    assert f"({len(stamps)} kept from the earlier run)" in again.out
    resumed = read_results(out)
    assert {r["device_id"] for r in resumed if r["resumed"]} == set(stamps)
    assert {r["device_id"]: cal_path(out, r["device_id"]).stat().st_mtime_ns for r in resumed if r["resumed"]} == stamps
    assert [(r["device_id"], r["status"], r["flagged"]) for r in resumed] == [
        (r["device_id"], r["status"], r["flagged"]) for r in rows
    ]
    for a, b in zip(rows, resumed):
        assert a["offset_x"] == b["offset_x"] and a["duration_s"] == b["duration_s"] or a["status"] != "ok"

    # an existing batch folder is kept unless --resume or --force
    refused = run_cli("batch", folder, "-o", out, "--workers", 2)
    assert refused.code == 2 and "the output folder is not empty" in refused.err and "--resume" in refused.err


@contextlib.contextmanager
def a_busy_worker_killed(client, out):
    """While the block runs, SIGKILL one worker busy with a task once 3 calibrations are in ``out``; yields what
    was killed (worker, calibrations done then, its tasks)."""
    killed: dict = {}
    stop = threading.Event()
    client.wait_for_workers(2, timeout=60)
    pids = client.run(os.getpid)

    def kill_a_busy_worker():
        deadline = time.monotonic() + 120
        while not stop.is_set() and time.monotonic() < deadline:
            done = len(list((out / "cal").glob("*.json"))) if (out / "cal").is_dir() else 0
            busy = [w for w, keys in client.processing().items() if keys and w in pids]
            if done >= 3 and busy:
                killed.update(worker=busy[0], pid=pids[busy[0]], done=done, tasks=client.processing()[busy[0]])
                os.kill(pids[busy[0]], signal.SIGKILL)
                return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_a_busy_worker)
    killer.start()
    try:
        yield killed
    finally:
        stop.set()
        killer.join()


def test_a_worker_killed_mid_batch_and_the_batch_completes(fleet, cluster, run_cli, tmp_path):
    folder, truth = fleet
    pattern = str(folder / "unit00[1-3]?.csv")  # 30 units
    out = tmp_path / "killed"
    with a_busy_worker_killed(cluster, out) as killed:
        result = run_cli("batch", pattern, "-o", out, "--scheduler", cluster.scheduler.address, "--no-display")
    assert killed, "no worker was killed"
    cluster.wait_for_workers(2, timeout=60)  # the nanny started a new worker in its place
    assert killed["pid"] not in cluster.run(os.getpid).values()
    expected = worker_environment()  # the new worker starts with the allocator settings too
    assert all(e == expected for e in cluster.run(lambda: {k: os.environ.get(k) for k in expected}).values())
    assert result.code == 0, result.err
    assert killed["done"] < 30 and killed["tasks"]  # mid-batch, while it ran a task
    rows = read_results(out)
    assert len(rows) == 30
    planted = {
        u["device_id"] for u in truth["units"] if u["defect"] and u["device_id"] in {r["device_id"] for r in rows}
    }
    assert {r["device_id"] for r in rows if r["status"] != "ok"} <= planted  # nothing lost to the kill
    assert not any("died" in (r["reason"] or "") for r in rows)
    assert all(cal_path(out, r["device_id"]).is_file() for r in rows if r["status"] == "ok")


def test_an_interrupted_batch_resumes_without_redoing_anything(fleet, cluster, run_cli, tmp_path):
    folder, _ = fleet
    pattern = str(folder / "unit004?.csv")  # 10 units
    jobs = plan([pattern], options=FitOptions())
    out = prepare_output(tmp_path / "out", force=False, resume=False)
    seen: list[dict] = []

    def interrupt_after_three(row: dict) -> None:
        seen.append(row)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(jobs, out, client=cluster, on_row=interrupt_after_three)
    assert not (out / "results.csv").exists()
    done = {r["device_id"]: cal_path(out, r["device_id"]).stat().st_mtime_ns for r in seen if r["status"] == "ok"}
    assert done
    resumed = run_cli("batch", pattern, "-o", out, "--resume", "--scheduler", cluster.scheduler.address)
    assert resumed.code == 0, resumed.err
    rows = read_results(out)
    assert len(rows) == 10
    for device, stamp in done.items():
        row = next(r for r in rows if r["device_id"] == device)
        assert row["resumed"] and cal_path(out, device).stat().st_mtime_ns == stamp

    # a changed recording, or changed options, are calibrated again
    changed = folder.parent / "changed"
    shutil.copytree(folder, changed, ignore=shutil.ignore_patterns("*.json", "[!u]*"))
    first = next(iter(done))
    (changed / f"{first}.csv").write_text((changed / f"{first}.csv").read_text() + "\n# edited\n")
    again = run_cli(
        "batch", str(changed / "unit004?.csv"), "-o", out, "--resume", "--scheduler", cluster.scheduler.address
    )
    assert again.code == 0, again.err
    rows = {r["device_id"]: r for r in read_results(out)}
    assert not rows[first]["resumed"] and all(r["resumed"] for d, r in rows.items() if d != first)
    paper = run_cli(
        "batch", pattern, "-o", out, "--resume", "--method", "paper", "--scheduler", cluster.scheduler.address
    )
    assert paper.code == 0 and not any(r["resumed"] for r in read_results(out))
    assert {r["method"] for r in read_results(out) if r["status"] == "ok"} == {"paper"}


def test_a_manifest_overrides_options_per_row(fleet, cluster, run_cli, tmp_path):
    folder, _ = fleet
    manifest = tmp_path / "manifest.csv"
    rel = os.path.relpath(folder, tmp_path)
    manifest.write_text(
        "# device_id,path[,options]\n"
        "device_id,path,field,method,lat,lon,alt,date\n"
        f"A-1,{rel}/unit0002.csv,40.4,paper,,,,\n"
        f"A-2,{rel}/unit0003.csv,,paper,33.97,-6.89,75m,2026-12-12\n"
        f"A-3,{rel}/unit0004.csv,,,,,,\n"
        f"A-4,{rel}/missing.csv,,,,,,\n"
    )
    out = tmp_path / "out"
    result = run_cli("batch", manifest, "-o", out, "--method", "ml", "--scheduler", cluster.scheduler.address)
    assert result.code == 0, result.err
    rows = {r["device_id"]: r for r in read_results(out)}
    assert (
        rows["A-1"]["method"] == "paper" and rows["A-1"]["field_norm"] == 40.4 and rows["A-1"]["output_units"] == "uT"
    )
    field = json.loads(cal_path(out, "A-2").read_text())["field"]
    assert field["lat_deg"] == 33.97 and field["date"].startswith("2026-12-12") and rows["A-2"]["method"] == "paper"
    assert rows["A-3"]["method"] == "ml" and rows["A-3"]["output_units"] == "uT"  # the file is in uT, no field
    assert rows["A-4"]["status"] == "error" and "missing.csv: file not found" in rows["A-4"]["reason"]
    reference = calibrate(read_recording(folder / "unit0003.csv"), options=FitOptions(method="paper"), **_place())
    np.testing.assert_allclose(offset_of(rows["A-2"]), reference.offset, rtol=0, atol=1e-12)
    np.testing.assert_allclose(matrix_of(rows["A-2"]), reference.matrix, rtol=0, atol=1e-12)


def _place() -> dict:
    from ironcal import Place

    return {"place": Place(33.97, -6.89, 75.0), "date": "2026-12-12"}


def test_batch_compare_finds_the_device_that_drifted(fleet, cluster, run_cli, tmp_path):
    folder, _ = fleet
    pattern = str(folder / "unit001?.csv")
    a, b = tmp_path / "nov", tmp_path / "dec"
    assert run_cli("batch", pattern, "-o", a, "--scheduler", cluster.scheduler.address).code == 0
    # December: unit0012 picked up 3 uT of hard iron along x
    moved = tmp_path / "moved"
    moved.mkdir()
    for p in sorted(folder.glob("unit001?.csv")):
        rec = read_recording(p)
        text = p.read_text()
        if p.stem == "unit0012":
            from dataclasses import replace

            from ironcal.recording import write_recording

            write_recording(moved / p.name, replace(rec, mag=rec.mag + [3.0, 0.0, 0.0]))
        else:
            (moved / p.name).write_text(text)
    assert run_cli("batch", moved, "-o", b, "--scheduler", cluster.scheduler.address).code == 0
    result = run_cli("batch", "compare", a, b, "-o", tmp_path / "drift")
    assert result.code == 0, result.err
    with (tmp_path / "drift" / "compare.csv").open(newline="") as f:
        rows = {r["device_id"]: r for r in csv.DictReader(f)}
    assert rows["unit0012"]["drift"] == "true" and "unit0012: heading" in result.out
    assert abs(float(rows["unit0012"]["d_offset_x"]) - 3.0) < 0.5
    assert {d for d, r in rows.items() if r["drift"] == "true"} == {"unit0012"}
    assert all(r["status"] in ("compared", "drift", "not compared") for r in rows.values())


def test_a_batch_on_a_full_disk_keeps_whole_calibrations_and_resume_finishes_them(fleet, cluster, run_cli, tmp_path):
    from ironcal.calibration import Calibration
    from small_disk import small_disk

    with pytest.MonkeyPatch.context() as mp:
        disks = small_disk(tmp_path, mp)
        disk = next(disks)
        try:
            if not disk.real:
                pytest.skip(
                    "needs a real 64 KB tmpfs (root): the workers are other processes, beyond the injected disk"
                )
            folder, _ = fleet
            pattern, out = str(folder / "unit000[1-4].csv"), disk.path / "batch"
            disk.fill(2 * 4096)  # room for one calibration (5 KB in two 4 KB pages)
            first = run_cli("batch", pattern, "-o", out, "--scheduler", cluster.scheduler.address, "--no-display")
            assert first.code == 2 and "Traceback" not in first.err, first.err
            assert "the disk is full" in first.err and "--resume then fits only what is missing" in first.err
            written = sorted(p.name for p in (out / "cal").iterdir())
            assert written and not any(name.startswith(".") for name in written)  # no temporary left
            for name in written:  # each one whole
                Calibration.load(out / "cal" / name)
            (disk.path / "filler").unlink()
            again = run_cli("batch", pattern, "-o", out, "--resume", "--scheduler", cluster.scheduler.address)
            # the tables fit on this disk (5 KB per calibration, 16 KB of tables), the 150 KB fleet page does not
            assert again.code == 2 and "fleet.html: the disk is full" in again.err, again.err
            rows = read_results(out)
            assert len(rows) == 4 and not any("disk" in (r["reason"] or "") for r in rows)
            assert {r["device_id"] for r in rows if r["resumed"]} == {name.removesuffix(".json") for name in written}
            assert all(cal_path(out, r["device_id"]).is_file() for r in rows if r["status"] == "ok")
        finally:
            disks.close()


def test_each_calibration_is_fsynced_by_its_task_and_their_folder_once_by_the_batch(
    fleet, cluster, tmp_path, monkeypatch
):
    from ironcal.fleet.task import run_job
    from small_disk import synced_folders

    folder, _ = fleet
    jobs = plan([str(folder / "unit000[1-4].csv")], options=FitOptions())
    out = prepare_output(tmp_path / "out", force=False, resume=False)
    synced = synced_folders(monkeypatch)
    run_job(jobs[0], str(out))  # in this process: the file fsynced, not its folder
    assert synced == [] and cal_path(out, jobs[0].device_id).is_file()
    run_batch(jobs, out, client=cluster, page=False)  # the tasks run on the workers; the folder synced here
    assert synced == [str(out / "cal"), str(out), str(out)]  # cal/ once, then results.parquet's and .csv's


def test_batch_compare_on_a_full_disk_is_exit_2_and_leaves_no_temporary(fleet, cluster, run_cli, tmp_path):
    from small_disk import small_disk

    folder, _ = fleet
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        run_batch(
            plan([str(folder / "unit000[1-3].csv")], options=FitOptions()),
            prepare_output(out, force=False, resume=False),
            client=cluster,
            page=False,
        )
    with pytest.MonkeyPatch.context() as mp:
        disks = small_disk(tmp_path, mp)
        disk = next(disks)
        try:
            disk.fill(0)
            r = run_cli("batch", "compare", a, b, "-o", disk.path / "drift")
            assert r.code == 2 and "the disk is full" in r.err and "Traceback" not in r.err, r.err
            left = [p.name for p in (disk.path / "drift").iterdir()] if (disk.path / "drift").is_dir() else []
            assert not any(name.startswith(".") for name in left), left  # no temporary
        finally:
            disks.close()


def test_recordings_whose_task_killed_its_workers_are_run_again_one_per_task(fleet, tmp_path):
    import dask

    folder, _ = fleet
    jobs = plan([str(folder / "unit00[1-3]?.csv")], options=FitOptions())  # 30 units, tasks of 4
    out = prepare_output(tmp_path / "out", force=False, resume=False)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), connect(workers=2) as client:
        with a_busy_worker_killed(client, out) as killed:  # its task of several recordings: a KilledWorker at once
            rows = run_batch(jobs, out, client=client, page=False).rows
    assert killed and len(killed["tasks"]) >= 1
    assert sorted(r["device_id"] for r in rows) == sorted(j.device_id for j in jobs)  # each once
    assert not any("died" in (r["reason"] or "") for r in rows)  # run again alone, all calibrated


def test_small_recordings_are_grouped_into_tasks_and_large_ones_run_alone(tmp_path):
    from ironcal.fleet.engine import TASK_BYTES, TASK_JOBS, group_jobs
    from ironcal.fleet.inputs import Job

    small, large = tmp_path / "small.csv", tmp_path / "large.csv"
    small.write_bytes(b"x" * 1000)
    large.write_bytes(b"x" * (TASK_BYTES + 1))
    jobs = [Job(f"s{k}", str(small)) for k in range(200)]
    groups = group_jobs(jobs, workers=1)
    assert [len(g) for g in groups] == [TASK_JOBS] * 12 + [8] and sum(groups, []) == jobs  # in order, each once
    assert [len(g) for g in group_jobs(jobs[:100], workers=2)] == [13] * 7 + [9]  # at least 4 tasks per worker
    mixed = [jobs[0], Job("L", str(large)), *jobs[1:37], Job("gone", str(tmp_path / "gone.csv"))]
    groups = group_jobs(mixed, workers=1)  # 39 jobs: at most 10 a task
    assert [[j.device_id for j in g] for g in groups[:2]] == [["s0"], ["L"]]  # the large one alone
    assert [len(g) for g in groups[2:]] == [10, 10, 10, 7] and groups[-1][-1].device_id == "gone"
