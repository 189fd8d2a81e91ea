"""ironcal.fleet without a cluster: planning and manifests, the task, the tables, the family rule, compare,
``simulate --fleet``, and the command's refusals (each an exit code 2 with a message, before any work)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ironcal import FitOptions, calibrate, read_recording
from ironcal.fleet import compare, family
from ironcal.fleet.inputs import Job, device_ids, plan, read_manifest
from ironcal.fleet.results import NAMES, _read_csv, failed_row, offset_of, to_csv
from ironcal.fleet.simulate import DEFECTS, write_fleet
from ironcal.fleet.task import cal_path, run_job


@pytest.fixture(scope="module")
def small_fleet(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small") / "fleet"
    truth = write_fleet(folder, 12, seed=4, n_samples=200, n_defects=3)
    return folder, truth


# ---------------------------------------------------------------- simulate --fleet


def test_simulate_fleet_writes_the_units_and_the_truth(run_cli, tmp_path):
    out = tmp_path / "line"
    result = run_cli("simulate", "--fleet", 8, "--samples", 100, "--seed", 3, "-o", out)
    assert result.code == 0, result.err
    truth = json.loads((out / "fleet.truth.json").read_text())
    assert sorted(p.name for p in out.glob("*.csv")) == [f"unit{k:04d}.csv" for k in range(1, 9)]
    planted = [u for u in truth["units"] if u["defect"]]
    assert [u["defect"] for u in sorted(planted, key=lambda u: DEFECTS.index(u["defect"]))] == list(DEFECTS[:2])
    assert all(f"planted {u['defect'].replace('_', ' ')}: {u['device_id']}" in result.out for u in planted)
    swapped = next(u for u in truth["units"] if u["defect"] == "swapped_axes")
    rec = read_recording(out / swapped["file"])
    assert len(rec) == 100 and rec.accel is not None
    # the truth describes the file as written: B = matrix (raw - offset) has the field's length
    good = next(u for u in truth["units"] if not u["defect"])
    rec = read_recording(out / good["file"])
    b = (rec.mag - good["offset_uT"]) @ np.array(good["matrix"]).T
    assert abs(np.linalg.norm(b, axis=1).mean() - np.linalg.norm(truth["field_ned_uT"])) < 0.2
    again = tmp_path / "again"
    assert run_cli("simulate", "--fleet", 8, "--samples", 100, "--seed", 3, "-o", again).code == 0
    assert (again / "unit0005.csv").read_text() == (out / "unit0005.csv").read_text()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--fleet", 8, "--defects", 3], "--defects: 3 defects in a fleet of 8"),
        (["--fleet", 8, "--preset", "paper"], "--preset: a fleet has its own production distribution"),
        (["--defects", 1], "--defects: applies only with --fleet"),
        (["--fleet", 0], "--fleet: 0 is not at least 1"),
        (["--fleet", 8, "--defects", -1], "--defects: -1 is negative"),
    ],
)
def test_simulate_fleet_refusals(run_cli, tmp_path, argv, message):
    result = run_cli("simulate", *argv, "--samples", 50, "-o", tmp_path / "x")
    assert result.code == 2 and message in result.err, result.err


def test_simulate_fleet_refuses_a_folder_in_use(run_cli, tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep.txt").write_text("mine")
    result = run_cli("simulate", "--fleet", 4, "--samples", 50, "-o", tmp_path / "x")
    assert result.code == 2 and "not empty" in result.err


def test_simulate_fleet_with_force_refuses_to_leave_units_its_truth_does_not_describe(run_cli, tmp_path):
    assert run_cli("simulate", "--fleet", 6, "--samples", 50, "-o", tmp_path / "x").code == 0
    result = run_cli("simulate", "--fleet", 4, "--samples", 50, "--force", "-o", tmp_path / "x")
    assert result.code == 2 and "holds 2 unit recording(s) that a fleet of 4 would not replace" in result.err
    assert "unit0005.csv, unit0006.csv" in result.err, result.err
    truth = json.loads((tmp_path / "x" / "fleet.truth.json").read_text())
    assert truth["n_units"] == 6  # untouched
    assert run_cli("simulate", "--fleet", 6, "--samples", 50, "--seed", 3, "--force", "-o", tmp_path / "x").code == 0


# ---------------------------------------------------------------- planning


def test_globs_and_folders_name_recordings_and_leave_the_output_out(tmp_path):
    for sub in ("2026-12-01", "2026-12-02"):
        (tmp_path / "line" / sub).mkdir(parents=True)
        for name in ("a.csv", f"only{sub[-1]}.csv"):
            (tmp_path / "line" / sub / name).write_text("1,2,3\n")
    (tmp_path / "line" / "out").mkdir()
    (tmp_path / "line" / "out" / "results.csv").write_text("x\n")
    (tmp_path / "line" / ".hidden").mkdir()
    (tmp_path / "line" / ".hidden" / "h.csv").write_text("1,2,3\n")
    jobs = plan([str(tmp_path / "line")], options=FitOptions(), exclude=tmp_path / "line" / "out")
    assert sorted(j.device_id for j in jobs) == ["2026-12-01__a", "2026-12-02__a", "only1", "only2"]
    same = plan(
        [str(tmp_path / "line" / "**" / "*.csv"), str(tmp_path / "line" / "2026-12-01" / "a.csv")],
        options=FitOptions(),
        exclude=tmp_path / "line" / "out",
    )
    assert sorted(j.device_id for j in same) == sorted(j.device_id for j in jobs)  # a file named twice is one job
    assert all(j.path.startswith("/") for j in same)
    assert device_ids([tmp_path / "x y+z.csv"]) == ["x_y_z"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("device_id,path,colour\nA,a.csv,red\n", "unknown manifest column(s) colour"),
        ("device_id,path\nA,a.csv\nA,b.csv\n", "device id 'A' is also on line 2"),
        ("device_id,path\n../etc,a.csv\n", "device id '../etc' cannot be a file name"),
        ("device_id,path\nA,\n", "the path is empty"),
        ("device_id,path\nA,a.csv,extra\n", "3 cells but the header names 2 columns"),
        ("device_id,path\n", "a header but no rows"),
        ("device_id,file\nA,a.csv\n", "m.csv:1: unknown manifest column(s) file"),
        ("path\na.csv\n", "m.csv:1: the header names no device_id column"),
        ("device_id,field\nA,40\n", "m.csv:1: the header names no path column"),
        ("device_id;path\nA;a.csv\n", "m.csv:1: the header's columns are separated by ';'"),
        ("device_id,path,field,Field\nA,a.csv,40,41\n", "m.csv:1: column field appears twice in the header"),
        ('# a "comment\n  # indented\ndevice_id,path,field\nA,a.csv,"4\n0"\nC,b.csv,1,x\n', "m.csv:6: 4 cells"),
        ("", "the manifest is empty"),
    ],
)
def test_bad_manifests_are_refused_naming_the_line(tmp_path, text, message):
    from ironcal.errors import InputError

    manifest = tmp_path / "m.csv"
    manifest.write_text(text)
    with pytest.raises(InputError, match=None) as caught:
        read_manifest(manifest, columns=("field",))
    assert message in str(caught.value) and str(manifest) in str(caught.value)


def test_manifest_rows_are_relative_to_the_manifest(tmp_path):
    (tmp_path / "sub").mkdir()
    manifest = tmp_path / "sub" / "m.csv"
    manifest.write_text("# line 7\nDevice_ID,Path,Field\nU1,data/u1.csv,40.4\nU2,/abs/u2.csv,\n")
    rows = read_manifest(manifest, columns=("field",))
    assert [r.path for r in rows] == [str(tmp_path / "sub" / "data" / "u1.csv"), "/abs/u2.csv"]
    assert rows[0].values == {"field": "40.4"} and rows[1].values == {} and rows[0].where == f"{manifest}:3"


@pytest.mark.parametrize(
    "cells, message",
    [
        ("field\n40.4abc", "m.csv:2:3: column field: unknown magnetometer unit 'abc'"),
        ("method\nmagic", "m.csv:2:3: column method: invalid choice: 'magic'"),
        ("lat\n33", "m.csv:2: column lon: a place needs both lat and lon"),
        ("date\n2026-13-45", "m.csv:2:3: column date: cannot read the date '2026-13-45'"),
        ("units\nfurlongs", "m.csv:2:3: column units: unknown magnetometer unit 'furlongs'"),
        ("accel-units\nparsecs", "m.csv:2:3: column accel-units: unknown accelerometer unit 'parsecs'"),
        ("columns\nfoo", "m.csv:2:3: column columns: no magnetometer column mx, my, mz among ['foo']"),
        ("no-accel\nmaybe", "m.csv:2:3: column no-accel: 'maybe' is not yes or no"),
        ("inclination\n95", "m.csv:2:3: column inclination: the inclination must be between -90 and 90"),
    ],
)
def test_a_bad_manifest_cell_is_exit_2_before_any_work(run_cli, tmp_path, cells, message):
    head, value = cells.split("\n")
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"device_id,path,{head}\nA,a.csv,{value}\n")
    result = run_cli("batch", manifest, "-o", tmp_path / "out")
    assert result.code == 2 and message in result.err, result.err
    assert not (tmp_path / "out").exists() and "Traceback" not in result.err


def test_a_manifest_that_is_not_utf8_is_named_with_the_byte_and_where(tmp_path):
    from ironcal.errors import InputError

    manifest = tmp_path / "m.csv"
    manifest.write_bytes(b"device_id,path\nu\xe9,a.csv\n")  # Latin-1, as a spreadsheet on Windows saves it
    with pytest.raises(InputError) as caught:
        read_manifest(manifest, columns=())
    assert str(caught.value) == f"{manifest}:2:2: the manifest is not UTF-8 text (byte 0xe9)"


@pytest.mark.parametrize(
    "text",
    ["device_id,file\nA,a.csv\n", "path\na.csv\n", "device_id;path\nA;a.csv\n", b"device_id,path\nu\xe9,a.csv\n"],
)
def test_a_file_whose_header_names_a_manifest_column_is_read_as_a_manifest(run_cli, tmp_path, text):
    """A wrong manifest is exit 2 naming its mistake, not a recording that fails to parse (a row, exit 0)."""
    manifest = tmp_path / "m.csv"
    manifest.write_bytes(text if isinstance(text, bytes) else text.encode())
    result = run_cli("batch", manifest, "-o", tmp_path / "out")
    assert result.code == 2 and f"{manifest}:" in result.err and "Traceback" not in result.err, result.err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "option, message",
    [
        (["--date", "2026-13-45"], "--date: cannot read the date '2026-13-45'"),
        (["--units", "furlongs"], "--units: unknown magnetometer unit 'furlongs'"),
        (["--accel-units", "parsecs"], "--accel-units: unknown accelerometer unit 'parsecs'"),
        (["--columns", "foo,bar"], "--columns: no magnetometer column mx, my, mz among ['foo', 'bar']"),
    ],
)
def test_a_bad_read_option_or_date_is_exit_2_before_any_work(run_cli, tmp_path, option, message):
    """Each was one error row per recording and exit 0: the worker found it, file after file."""
    (tmp_path / "a.csv").write_text("1,2,3\n")
    result = run_cli("batch", tmp_path / "a.csv", "--lat", "33", "--lon", "-6", *option, "-o", tmp_path / "out")
    assert result.code == 2 and message in result.err, result.err
    assert not (tmp_path / "out").exists()


def test_a_folder_leaves_out_the_batches_and_comparisons_inside_it(tmp_path):
    from ironcal.fleet.compare import COLUMNS as COMPARE_COLUMNS
    from ironcal.fleet.results import NAMES

    line = tmp_path / "line"
    for folder in ("", "batch-nov/cal", "batch-nov/report/u1", "drift", "interrupted/cal", "cal", "site/cal"):
        (line / folder).mkdir(parents=True, exist_ok=True)
    (line / "site" / "report").mkdir()
    for name in ("u1.csv", "batch-nov/report/u1/table.csv", "site/cal/e.csv", "site/results.csv"):
        (line / name).write_text("1,2,3\n")
    (line / "batch-nov" / "results.csv").write_text(",".join(NAMES) + "\n")
    (line / "drift" / "compare.csv").write_text(",".join(COMPARE_COLUMNS) + "\n")
    (line / "interrupted" / "u9.csv").write_text("1,2,3\n")  # cal/ alone: not yet a batch's, still read
    (line / "cal" / "u8.csv").write_text("1,2,3\n")  # a user's own folder named cal
    left_out: list[Path] = []
    jobs = plan([str(line)], options=FitOptions(), left_out=left_out)
    names = sorted(str(Path(j.path).relative_to(line)) for j in jobs)
    assert names == ["cal/u8.csv", "interrupted/u9.csv", "site/cal/e.csv", "site/results.csv", "u1.csv"]
    assert sorted(left_out) == [line / "batch-nov", line / "drift"]
    assert plan([str(line / "batch-nov")], options=FitOptions())  # named itself, a batch folder is read


def test_a_stray_quote_in_a_plain_cell_is_a_character_and_an_unclosed_quote_is_named(tmp_path):
    from ironcal.errors import InputError

    manifest = tmp_path / "m.csv"
    manifest.write_text('device_id,path\nu1,a"b.csv\n# a comment\n\nu2,x.csv\n')
    rows = read_manifest(manifest, columns=())
    assert [(r.device_id, Path(r.path).name, r.line) for r in rows] == [("u1", 'a"b.csv', 2), ("u2", "x.csv", 5)]
    manifest.write_text('device_id,path\nu1,"a.csv\nu2,b.csv\nu3,c.csv\n')
    with pytest.raises(InputError) as caught:
        read_manifest(manifest, columns=())
    assert str(caught.value) == f"{manifest}:2: a quoted cell opens here and is never closed"
    manifest.write_text('device_id,path\nu1,"a.csv\n' + "u2,b.csv\n" * 20_000)  # beyond csv's cell size limit
    with pytest.raises(InputError, match="m.csv:2: a quoted cell opens here and is never closed"):
        read_manifest(manifest, columns=())


def test_a_recording_with_a_device_id_column_is_a_recording_not_a_manifest(tmp_path):
    from ironcal.fleet.inputs import is_manifest

    recording = tmp_path / "r.csv"
    recording.write_text("device_id,t,mx,my,mz\n7,0,1,2,3\n7,1,2,3,4\n")
    assert not is_manifest(recording)
    recording.write_text("device_id,path,mx_uT,my_uT,mz_uT\n7,x,1,2,3\n")
    assert not is_manifest(recording)
    recording.write_text("Device_ID,Path,lat,lon\nA,a.csv,33,-6\n")
    assert is_manifest(recording)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["{dir}/nothing-*.csv"], "nothing-*.csv: matches no file"),
        (["{dir}/missing.csv"], "missing.csv: no such file or folder"),
        (["{dir}/a.csv", "--accel", "{dir}/a.csv"], "--accel: one accelerometer file cannot go with many recordings"),
        (["{dir}/a.csv", "--workers", 2, "--scheduler", "tcp://127.0.0.1:1"], "--workers: --workers sizes the local"),
        (["{dir}/a.csv", "--field", "-3"], "--field: "),
        (["{dir}/a.csv", "--resume", "--force"], "--force: --resume keeps what is done, --force redoes everything"),
        (["compare", "{dir}/nope", "{dir}"], "nope: no such folder"),
        (["compare", "{dir}"], "compare: compare takes two batch folders, not 1"),
        (["compare", "{dir}", "{dir}", "--method", "paper"], "--method: does not apply to batch compare"),
        (["compare", "{dir}", "{dir}"], "not a batch folder (no results.parquet or results.csv)"),
    ],
)
def test_batch_usage_errors(run_cli, tmp_path, argv, message):
    (tmp_path / "a.csv").write_text("1,2,3\n")
    result = run_cli("batch", *[str(a).replace("{dir}", str(tmp_path)) for a in argv], "-o", tmp_path / "out")
    assert result.code == 2 and message in result.err, result.err
    assert "Traceback" not in result.err


def test_an_output_folder_holding_every_input_is_named_as_such(run_cli, tmp_path):
    (tmp_path / "line").mkdir()
    (tmp_path / "line" / "a.csv").write_text("1,2,3\n")
    for given in (tmp_path / "line", tmp_path / "line" / "a.csv"):
        result = run_cli("batch", given, "-o", tmp_path / "line", "--force")
        assert result.code == 2 and f"{given}: names only files inside the output folder" in result.err, result.err


def test_batch_without_the_fleet_extra_says_how_to_install(run_cli, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    (tmp_path / "a.csv").write_text("1,2,3\n")
    result = run_cli("batch", tmp_path / "a.csv", "-o", tmp_path / "out")
    assert result.code == 2
    assert "batches need distributed, which is not installed" in result.err
    assert "pip install 'ironcal[fleet]'" in result.err


def test_help_imports_neither_dask_nor_pyarrow():
    code = (
        "import sys\nfrom ironcal.cli import main\n"
        "for argv in (['--help'], ['batch', '--help']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print(sorted(m for m in ('dask', 'distributed', 'pyarrow', 'matplotlib', 'scipy', 'rich') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"
    assert "--scheduler ADDRESS" in done.stdout and "--resume" in done.stdout


# ---------------------------------------------------------------- the task


def test_run_job_is_ironcal_calibrate_and_resumes(small_fleet, tmp_path):
    folder, truth = small_fleet
    good = next(u for u in truth["units"] if not u["defect"])
    job = Job(good["device_id"], str(folder / good["file"]), FitOptions(field_ut=40.4))
    row = run_job(job, str(tmp_path))
    cal = calibrate(read_recording(job.path), field_ut=40.4)
    assert row["status"] == "ok" and not row["resumed"] and set(row) == set(NAMES)
    assert np.array_equal(offset_of(row), cal.offset) and row["field_norm"] == 40.4
    saved = json.loads(cal_path(tmp_path, job.device_id).read_text())
    assert (
        saved["batch"]["content_sha256"] == row["content_sha256"] and saved["batch"]["options_key"] == job.options_key
    )
    stamp = cal_path(tmp_path, job.device_id).stat().st_mtime_ns
    again = run_job(job, str(tmp_path), resume=True)
    assert again["resumed"] and cal_path(tmp_path, job.device_id).stat().st_mtime_ns == stamp
    assert {k: v for k, v in again.items() if k != "resumed"} == {k: v for k, v in row.items() if k != "resumed"}
    other = Job(job.device_id, job.path, FitOptions(field_ut=40.0))
    assert other.options_key != job.options_key and not run_job(other, str(tmp_path), resume=True)["resumed"]


def test_run_job_rows_for_bad_recordings(small_fleet, tmp_path):
    folder, truth = small_fleet
    still = next(u for u in truth["units"] if u["defect"] == "dead_axis")
    cal_path(tmp_path, still["device_id"]).parent.mkdir()
    cal_path(tmp_path, still["device_id"]).write_text("{}")  # an earlier run's file
    refused = run_job(Job(still["device_id"], str(folder / still["file"])), str(tmp_path))
    assert refused["status"] == "refused" and "do not trace an ellipse" in refused["reason"]
    assert not cal_path(tmp_path, still["device_id"]).exists()  # it would contradict the row
    missing = run_job(Job("gone", str(tmp_path / "gone.csv")), str(tmp_path))
    assert missing["status"] == "error" and missing["reason"] == f"{tmp_path / 'gone.csv'}: file not found"
    (tmp_path / "text.csv").write_text("mx,my,mz\n1,2,x\n")
    bad = run_job(Job("text", str(tmp_path / "text.csv")), str(tmp_path))
    assert bad["status"] == "error" and "text.csv:2" in bad["reason"] and bad["content_sha256"]
    good = next(u for u in truth["units"] if not u["defect"])
    negative = run_job(Job("n", str(folder / good["file"]), FitOptions(field_ut=-1.0)), str(tmp_path))
    assert negative["status"] == "error" and negative["reason"].startswith("--field / field_ut=: ")


# ---------------------------------------------------------------- the tables


def test_csv_round_trip_keeps_every_digit():
    row = failed_row("u1", "/x/u1.csv", "refused", "too few samples")
    ok = dict(row, status="ok", reason=None, offset_x=1 / 3, matrix_11=np.pi, samples=7, warnings=["a", "b, c"])
    ok["flagged"] = True
    back = _read_csv_text(to_csv([row, ok]))
    assert back[1]["offset_x"] == 1 / 3 and back[1]["matrix_11"] == np.pi and back[1]["samples"] == 7
    assert back[1]["warnings"] == ["a", "b, c"] and back[1]["flagged"] is True and back[0]["warnings"] == []
    assert back[0]["offset_x"] is None and back[0]["reason"] == "too few samples"


def _read_csv_text(text: str) -> list[dict]:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "results.csv"
        p.write_text(text)
        return _read_csv(p)


# ---------------------------------------------------------------- the family rule


def _fleet_rows(n: int, rng) -> list[dict]:
    rows = []
    for k in range(n):
        r = failed_row(f"u{k:03d}", f"/u{k}.csv", "ok", None)
        r.update(
            input_units="uT",
            field_norm=40.0,
            **{f"matrix_{i}{j}": float(i == j) for i in (1, 2, 3) for j in (1, 2, 3)},
            **dict(zip(("offset_x", "offset_y", "offset_z"), rng.normal([10, -20, 30], 4.0))),
            anisotropy_percent=float(rng.normal(8, 2)),
            spread_after_percent=float(rng.normal(1.0, 0.05)),
            dip_spread_deg=float(rng.normal(0.6, 0.05)),
            heading_error_deg=float(rng.normal(0.1, 0.005)),
            axes=None,
            horizontal_only=False,
        )
        rows.append(r)
    return rows


def test_a_normal_fleet_has_no_one_out_of_family():
    rows = _fleet_rows(500, np.random.default_rng(1))
    scales, common = family.flag(rows)
    assert not any(r["flagged"] for r in rows)
    assert {s.feature.column for s in scales} == {f.column for f in family.FEATURES}
    offset = next(s for s in scales if s.feature.column == "offset_x")
    assert abs(offset.sigma - 4.0) < 0.5 and offset.scale == offset.sigma  # the MAD finds the spread
    heading = next(s for s in scales if s.feature.column == "heading_error_deg")
    assert heading.scale == 0.05 > heading.sigma  # its floor
    assert common == {"axes": None, "horizontal_only": False}


def test_out_of_family_devices_and_their_reasons():
    rows = _fleet_rows(60, np.random.default_rng(2))
    rows[3]["offset_y"] = 60.0
    rows[5]["heading_error_deg"] = 0.5
    rows[7]["heading_error_deg"] = 0.01  # better than the fleet is not a defect
    rows[9]["axes"] = "x=-y,y=-x,z=-z"
    rows[11] = failed_row("u011", "/u11.csv", "refused", "the samples do not trace an ellipsoid")
    family.flag(rows)
    flagged = {r["device_id"]: r["flag_reason"] for r in rows if r["flagged"]}
    assert set(flagged) == {"u003", "u005", "u009", "u011"}
    assert "offset y 60 uT is +" in flagged["u003"] and "robust sigma from the fleet median" in flagged["u003"]
    assert "predicted heading error 0.5 deg" in flagged["u005"] and "(limit +5)" in flagged["u005"]
    assert flagged["u009"] == "axis map applied: x=-y,y=-x,z=-z, where most of the fleet has none"
    assert flagged["u011"] == "refused: the samples do not trace an ellipsoid"
    assert "1.4826" in family.rule_text() and "median absolute deviation" in family.rule_text()


def test_too_small_a_fleet_has_no_family():
    rows = _fleet_rows(family.MIN_FAMILY - 1, np.random.default_rng(3))
    rows[0]["offset_x"] = 500.0
    scales, common = family.flag(rows)
    assert scales == [] and common == {} and not any(r["flagged"] for r in rows)


# ---------------------------------------------------------------- compare


def test_heading_difference_of_a_rotated_calibration():
    offset, matrix = np.array([5.0, -3.0, 2.0]), np.diag([1.1, 0.9, 1.0])
    assert np.abs(compare.heading_differences(offset, matrix, offset, matrix, 40.0, 60.0)).max() < 1e-9
    turned = Rotation.from_euler("z", 2.0, degrees=True).as_matrix() @ matrix
    level = compare.attitude_grid(step_deg=10.0, max_tilt_deg=0.0)
    diff = compare.heading_differences(offset, matrix, offset, turned, 40.0, 60.0, level)
    np.testing.assert_allclose(diff, 2.0, atol=1e-9)  # B turns the field by 2 deg about z: its heading is 2 deg off
    shifted = compare.heading_differences(offset, matrix, offset + [0, 1.0, 0], matrix, 40.0, 0.0, level)
    # an offset error of 1 raw unit along y is 0.9 uT of a 40 uT horizontal field: atan(0.9 / 40) at most
    assert np.abs(shifted).max() == pytest.approx(np.degrees(np.arctan(0.9 / 40.0)), rel=0.02)


def test_compare_rows_flags_only_drift_beyond_the_uncertainty():
    a = _fleet_rows(3, np.random.default_rng(4))
    for r in a:
        r.update(field_norm=40.0, **{f"matrix_{i}{i}": 1.0 for i in (1, 2, 3)}, inclination_deg=50.0)
    b = [dict(r) for r in a]
    b[1] = dict(b[1], offset_x=b[1]["offset_x"] + 2.0)  # 2 units across a field of radius 40
    b[2] = dict(b[2], heading_error_deg=None)
    b.append(failed_row("new", "/new.csv", "ok", None))
    rows = {r["device_id"]: r for r in compare.compare_rows(a, b)}
    assert rows["u000"]["status"] == "compared" and rows["u000"]["heading_diff_rms_deg"] < 1e-9
    assert rows["u001"]["status"] == "drift" and rows["u001"]["drift"] is True
    assert abs(rows["u001"]["d_offset_x"] - 2.0) < 1e-12 and rows["u001"]["d_offset_norm"] == pytest.approx(2.0)
    assert rows["u002"]["drift"] is None and "drift not decided" in rows["u002"]["reason"]
    assert rows["new"]["status"] == "missing" and rows["new"]["reason"] == "only in B"


def test_the_docs_list_every_column_and_the_rule():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "fleet.md").read_text(encoding="utf-8")
    for name in NAMES:
        shown = "`offset_x`, `offset_y`, `offset_z`" if name.startswith("offset_") else f"`{name}`"
        shown = "`matrix_11` … `matrix_33`" if name.startswith("matrix_") else shown
        assert shown in doc, name
    assert f"|z| > {family.LIMIT:g}" in doc and f"{family.MAD_TO_SIGMA} · MAD" in doc
    for f in family.FEATURES:
        assert f"`{f.column}`" in doc or f.column.startswith("offset_")


def test_a_manifest_accel_path_is_absolute_and_relative_to_the_manifest(tmp_path, monkeypatch):
    """Made from the current folder, it was relative: a worker started elsewhere would not find it."""
    from ironcal.cli import build_parser
    from ironcal.commands.batch import _row_flags, _row_job

    (tmp_path / "site").mkdir()
    manifest = tmp_path / "site" / "m.csv"
    manifest.write_text("device_id,path,accel\nU1,rec/u1.csv,rec/u1_acc.csv\n")
    monkeypatch.chdir(tmp_path)
    args = build_parser("batch").parse_args(["batch", "site/m.csv", "-o", "out"])  # relative, as typed
    (row,) = read_manifest("site/m.csv", columns=tuple(_row_flags()))
    job = _row_job(row, args)
    assert job.accel_path == str(tmp_path / "site" / "rec" / "u1_acc.csv")
    assert job.path == str(tmp_path / "site" / "rec" / "u1.csv")


def test_the_progress_rate_and_eta_count_every_row_since_the_start():
    """Rows come in bursts of a task's recordings; rich's own speed (from its last updates) showed
    1 260 rec/s and an ETA of 1 s two seconds into a batch running 11 a second."""
    pytest.importorskip("rich")
    from rich.progress import Progress

    from ironcal.commands.batch import _rate_columns

    clock = [0.0]
    progress = Progress(get_time=lambda: clock[0])
    task_id = progress.add_task("", total=200)
    rate, eta = _rate_columns()
    task = progress.tasks[0]
    assert rate.render(task).plain == "– rec/s" and eta.render(task).plain == "-:--:--"
    clock[0] = 2.0
    progress.update(task_id, advance=16)  # one burst, two seconds in
    clock[0] = 2.001
    progress.update(task_id, advance=6)
    assert rate.render(task).plain == "11 rec/s"
    assert eta.render(task).plain == "0:00:16"  # 178 left at 11 a second
    resumed = progress.add_task("", total=200)  # --resume: 100 rows kept at once, then 10 fitted in a second
    progress.update(resumed, advance=100, kept=100)
    clock[0] = 3.001
    progress.update(resumed, advance=10, kept=100)
    task = progress.tasks[1]
    assert rate.render(task).plain == "10 rec/s" and eta.render(task).plain == "0:00:09"


def test_an_unreachable_scheduler_leaves_no_folder_behind(run_cli, tmp_path):
    pytest.importorskip("distributed", reason="the fleet extra is not installed: pip install -e '.[fleet]'")
    (tmp_path / "a.csv").write_text("1,2,3\n")
    result = run_cli("batch", tmp_path / "a.csv", "--scheduler", "tcp://127.0.0.1:1", "-o", tmp_path / "out")
    assert result.code == 2 and "--scheduler: cannot reach the Dask scheduler" in result.err, result.err
    assert not (tmp_path / "out").exists()
    (tmp_path / "mine").mkdir()  # a folder that was there before stays
    result = run_cli("batch", tmp_path / "a.csv", "--scheduler", "tcp://127.0.0.1:1", "-o", tmp_path / "mine")
    assert result.code == 2 and (tmp_path / "mine").is_dir()


def test_numpy_numbers_are_dates():
    from ironcal.geomag import to_datetime

    assert FitOptions(date=np.int64(2024)).validate() and to_datetime(np.float32(2024.5)).month == 7
