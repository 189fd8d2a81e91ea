"""One batch task: calibrate one recording exactly as ``ironcal fit`` does, write ``cal/<device_id>.json``.

:func:`run_job` runs on a Dask worker (or anywhere: it is a plain function of its arguments). It never
raises for a bad recording: the result is always a row (:mod:`ironcal.fleet.results`), ``ok`` with the
calibration's figures, ``refused`` with the fit's reason, or ``error`` for a file that cannot be read
(or a bug, said as such). It is idempotent: the same job writes the same file, atomically, so a task
that Dask runs again after its worker died leaves the folder as one run would.
"""

import hashlib
import json
import os
import time
from pathlib import Path

from ironcal.calibration import Calibration
from ironcal.errors import CalibrationError, InputError, IroncalError, mention
from ironcal.fleet.inputs import Job
from ironcal.fleet.results import empty_row, failed_row, row_from_calibration

CAL_FOLDER = "cal"
REPORT_FOLDER = "report"
_CHUNK = 1 << 20


def cal_path(out_dir: str | os.PathLike, device_id: str) -> Path:
    """Where the calibration of ``device_id`` goes: ``<out_dir>/cal/<device_id>.json``."""
    return Path(out_dir) / CAL_FOLDER / f"{device_id}.json"


def content_hash(job: Job) -> str:
    """SHA-256 (hex) of the recording's bytes, followed by the accelerometer file's when there is one."""
    digest = hashlib.sha256()
    for path in (job.path, job.accel_path):
        if path is None:
            continue
        with open(path, "rb") as f:
            while chunk := f.read(_CHUNK):
                digest.update(chunk)
    return digest.hexdigest()


def reason_of(exc: IroncalError) -> str:
    """The error's message (where: what, and the hint), parameters named for both the CLI and Python."""
    message, hint = exc.render(mention)
    return f"{message} (hint: {hint})" if hint else message


def run_job(job: Job, out_dir: str, *, resume: bool = False, reports: bool = False) -> dict:
    """Calibrate ``job`` and write its calibration file in ``out_dir``; returns its row.

    With ``resume``, a calibration file already there with the same content hash and options key is
    kept and its row returned (``resumed`` true) without fitting. With ``reports`` the report of
    ``ironcal report`` is written to ``<out_dir>/report/<device_id>/`` too.
    """
    start = time.perf_counter()
    target = cal_path(out_dir, job.device_id)
    try:
        digest = content_hash(job)
    except OSError as exc:
        target.unlink(missing_ok=True)
        what = "file not found" if isinstance(exc, FileNotFoundError) else f"cannot read the file: {exc.strerror}"
        return failed_row(job.device_id, job.path, "error", f"{exc.filename}: {what}", options_key=job.options_key)
    keys = {"content_sha256": digest, "options_key": job.options_key}
    if resume:
        done = _done_row(job, target, digest)
        if done is not None:
            return done
    try:
        row = _calibrate(job, target, digest, out_dir, reports)
    except CalibrationError as exc:
        row = failed_row(job.device_id, job.path, "refused", reason_of(exc), **keys)
    except InputError as exc:
        row = failed_row(job.device_id, job.path, "error", reason_of(exc), **keys)
    except Exception as exc:  # a bug in ironcal: the batch goes on, the row says so
        row = failed_row(
            job.device_id, job.path, "error", f"internal error (a bug in ironcal): {type(exc).__name__}: {exc}", **keys
        )
    if row["status"] != "ok":
        target.unlink(missing_ok=True)  # a calibration from an earlier run would contradict the row
        row["duration_s"] = time.perf_counter() - start
    return row


def run_jobs(jobs: list[Job], out_dir: str, *, resume: bool = False, reports: bool = False) -> list[dict]:
    """:func:`run_job` of each job in turn, their rows in that order: one Dask task for several small
    recordings (see :func:`ironcal.fleet.engine.group_jobs`)."""
    return [run_job(job, out_dir, resume=resume, reports=reports) for job in jobs]


def _calibrate(job: Job, target: Path, digest: str, out_dir: str, reports: bool) -> dict:
    """Read, fit (:func:`ironcal.calibrate`), write; the ok row."""
    from ironcal.pipeline import calibrate
    from ironcal.recording import read_accelerometer, read_recording

    start = time.perf_counter()
    read = job.read
    rec = read_recording(
        job.path,
        mag_units=read.mag_units,
        accel_units=read.accel_units,
        columns=list(read.columns) if read.columns else None,
    )
    accel = read_accelerometer(job.accel_path, len(rec), accel_units=read.accel_units) if job.accel_path else None
    cal = calibrate(rec, accel=accel, options=job.options)
    duration = time.perf_counter() - start
    cal.extra["batch"] = {
        "device_id": job.device_id,
        "path": job.path,
        "content_sha256": digest,
        "options_key": job.options_key,
        "samples": len(rec),
        "duration_s": duration,
    }
    target.parent.mkdir(parents=True, exist_ok=True)
    cal.save(target, force=True, inputs=(job.path, job.accel_path), sync_name=False)  # run_batch syncs cal/ once
    if reports:
        from ironcal.report import write_report

        folder = Path(out_dir) / REPORT_FOLDER
        folder.mkdir(exist_ok=True)
        write_report(rec, cal, folder / job.device_id, force=True, inputs=(job.path,))
    row = empty_row(job.device_id, job.path, content_sha256=digest, options_key=job.options_key, samples=len(rec))
    row.update(row_from_calibration(cal), duration_s=duration)
    return row


def _done_row(job: Job, target: Path, digest: str) -> dict | None:
    """The row of the calibration already at ``target`` when it is of this content and these options."""
    try:
        doc = json.loads(target.read_text(encoding="utf-8"))
        batch = doc.get("batch", {})
        if batch.get("content_sha256") != digest or batch.get("options_key") != job.options_key:
            return None
        cal = Calibration.from_dict(doc, where=str(target))
    except (OSError, ValueError, AttributeError, InputError):
        return None  # absent, unreadable or not ours: fit again
    row = empty_row(
        job.device_id,
        job.path,
        content_sha256=digest,
        options_key=job.options_key,
        samples=batch.get("samples"),
        resumed=True,
    )
    row.update(row_from_calibration(cal))
    row["duration_s"] = batch.get("duration_s")
    return row
