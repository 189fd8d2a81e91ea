"""Running a batch on Dask ``distributed``: a task per recording (or per few small ones), the results table and
the fleet page.

By default a :class:`distributed.LocalCluster` on this machine: one worker process per core, one thread
each, BLAS pinned to one thread (:data:`WORKER_ENV`), listening on the loopback address only. Given a
scheduler address, the batch runs on that cluster instead; its workers must have ironcal installed and
see the recordings and the output folder at the same paths (a shared file system).

A worker that dies while it runs a task is survived: the nanny restarts it and the scheduler gives the
task to a worker again (:func:`ironcal.fleet.task.run_job` is idempotent; a task holds a few small
recordings, :func:`group_jobs`, and when its workers die each is run again alone). A recording whose workers
die ``distributed.scheduler.allowed-failures`` times (3) becomes a row with status ``error``. Dask and pyarrow
are imported only when a batch runs (:func:`require` says how to install them).
"""

import contextlib
import logging
import os
import signal
import threading
import uuid
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ironcal.atomic import sync_folder
from ironcal.errors import InputError, OutputError
from ironcal.fleet.family import Scale, flag
from ironcal.fleet.inputs import Job
from ironcal.fleet.results import failed_row, write_results
from ironcal.fleet.task import CAL_FOLDER, run_jobs

INSTALL = "pip install 'ironcal[fleet]'"
#: The environment of each local worker process: numpy's BLAS and OpenMP on one thread, since the
#: parallelism is one task per core.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}
#: Where the local cluster's dashboard listens (another free port when this one is taken).
DASHBOARD = "127.0.0.1:8787"
#: How long to wait for a scheduler given by address, s.
CONNECT_TIMEOUT_S = 10
PAGE = "fleet.html"


def require() -> None:
    """Raise :class:`InputError` with the install command when Dask distributed or pyarrow is missing."""
    missing = []
    for module in ("distributed", "pyarrow"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise InputError(
            f"batches need {' and '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} not installed",
            hint=f"install the fleet extra: {INSTALL}",
        )


@dataclass(frozen=True)
class Started:
    """What a batch runs on: ``total`` tasks, ``workers``, the scheduler's address, the dashboard URL and
    whether the cluster is the batch's own ``local`` one."""

    total: int
    workers: int
    scheduler: str
    dashboard: str | None
    local: bool


@dataclass
class BatchResult:
    """A finished batch: its ``rows`` (sorted by device id, flags set), the files written, the family
    statistics (``scales``, ``common``) and how many rows were ``resumed``."""

    rows: list[dict]
    out_dir: Path
    files: list[Path]
    scales: list[Scale] = field(default_factory=list)
    common: dict = field(default_factory=dict)
    started: Started | None = None

    @property
    def resumed(self) -> int:
        return sum(bool(r.get("resumed")) for r in self.rows)

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def prepare_output(out_dir: str | os.PathLike, *, force: bool, resume: bool, cal: bool = True) -> Path:
    """The batch folder, created (with ``cal/`` unless not ``cal``); an existing non-empty folder needs
    ``force`` or ``resume``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", where=str(out), hint="-o names the batch's folder")
    if out.is_dir() and _holds_files(out) and not (force or resume):
        raise InputError(
            "the output folder is not empty",
            where=str(out),
            hint="--resume continues the batch there (skips what is done), --force calibrates everything again",
        )
    if not out.exists():
        if not out.parent.is_dir():
            raise InputError("the output folder's parent does not exist", where=str(out.parent))
        out.mkdir()
    if cal:
        (out / CAL_FOLDER).mkdir(exist_ok=True)
    return out


def remove_unused_output(out_dir: str | os.PathLike) -> None:
    """Remove a batch folder that :func:`prepare_output` made and nothing was written to (it and its empty
    ``cal/``); anything else is left as it is."""
    out = Path(out_dir)
    if out.is_dir() and not _holds_files(out):
        with contextlib.suppress(OSError):
            (out / CAL_FOLDER).rmdir()
            out.rmdir()


def _holds_files(folder: Path) -> bool:
    """Anything in ``folder`` but an empty ``cal/`` (what a batch that never started leaves)."""
    return any(p.name != CAL_FOLDER or not p.is_dir() or any(p.iterdir()) for p in folder.iterdir())


@contextlib.contextmanager
def connect(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A :class:`distributed.Client` of the cluster at ``scheduler``, or of a new local cluster of
    ``workers`` single-threaded processes (default: one per core), closed at the end."""
    require()
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"cannot reach the Dask scheduler: {exc}",
                where="--scheduler",
                hint="give the address the scheduler prints (tcp://HOST:8786), or leave --scheduler out for a "
                "local cluster",
            ) from None
        with client:
            yield client
        return
    import dask

    from ironcal.allocator import worker_environment
    from ironcal.fleet._worker import IgnoreInterrupts

    # Read by each nanny when it is made, and set before it starts (or restarts) its worker process: the
    # nanny's ``env`` is applied after the start, too late for malloc.
    spawn_env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **worker_environment()}
    with (
        dask.config.set({"distributed.nanny.pre-spawn-environ": spawn_env}),
        warnings.catch_warnings(),
        _interrupts_ignored(),
    ):  # the workers start ignoring Ctrl-C (see _worker)
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=DASHBOARD,
            env=WORKER_ENV,
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        client.register_plugin(IgnoreInterrupts())
        yield client


@contextlib.contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored while the worker processes are spawned: they inherit it, and Python keeps it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_batch(
    jobs: list[Job],
    out_dir: str | os.PathLike,
    *,
    client=None,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    reports: bool = False,
    on_start: Callable[[Started], None] | None = None,
    on_row: Callable[[dict], None] | None = None,
    page: bool = True,
) -> BatchResult:
    """Calibrate every job on Dask and write the batch folder ``out_dir`` (prepared by
    :func:`prepare_output`): ``cal/<device_id>.json``, ``results.parquet``, ``results.csv`` and ``fleet.html``.

    ``client`` an existing :class:`distributed.Client` (else one of :func:`connect`); ``on_start``
    is called once the cluster is up, ``on_row`` with each row as it arrives (in completion order).
    Interrupted (Ctrl-C), it cancels what is left and lets the interrupt through: the calibrations
    already written stay, and ``resume`` later skips them.
    """
    require()
    out = Path(out_dir).absolute()
    with contextlib.nullcontext(client) if client is not None else connect(scheduler, workers) as c:
        info = c.scheduler_info()
        local = client is None and scheduler is None
        started = Started(len(jobs), len(info.get("workers", {})), c.scheduler.address, c.dashboard_link, local)
        if on_start:
            on_start(started)
        try:
            rows = _run(c, jobs, out, started.workers, resume=resume, reports=reports, on_row=on_row)
        finally:  # the names of the calibrations written, durable once (each file is fsynced by its task)
            sync_folder(out / CAL_FOLDER)
    rows.sort(key=lambda r: r["device_id"])
    scales, common = flag(rows)
    try:
        files = list(write_results(rows, out))
        if page:
            from ironcal.fleet.page import write_page

            files.append(write_page(rows, scales, common, out / PAGE))
    except OutputError as exc:  # a full disk at the end: say what stays and how to finish
        done = sum(r["status"] == "ok" for r in rows)
        raise OutputError(
            exc.message,
            where=exc.where,
            hint=f"{exc.hint}; the {done} calibrations written stay in {out / CAL_FOLDER}, and "
            "{param:resume} then fits only what is missing and writes the tables",
        ) from None
    return BatchResult(rows, out, files, scales, common, started)


#: A task's recordings: consecutive jobs up to this many bytes of input (one job at least) and :data:`TASK_JOBS`
#: jobs. Each task costs a worker about 10 ms of Dask's own besides its work: one task per 3 000-sample recording
#: ran 35 recordings/s with `--method paper` on one worker, eight per task 55.
TASK_BYTES = 4 * 2**20
TASK_JOBS = 16
#: Tasks per worker at least, so that the last tasks do not leave workers idle for long.
TASKS_PER_WORKER = 4


def group_jobs(jobs: list[Job], workers: int) -> list[list[Job]]:
    """``jobs`` in consecutive groups of at most :data:`TASK_BYTES` of recordings and :data:`TASK_JOBS` jobs, and
    at least :data:`TASKS_PER_WORKER` groups per worker when there are enough jobs; a large recording alone."""
    most = max(1, min(TASK_JOBS, -(-len(jobs) // (TASKS_PER_WORKER * max(workers, 1)))))
    groups: list[list[Job]] = []
    size = 0
    for job in jobs:
        n = sum(_size(p) for p in (job.path, job.accel_path) if p is not None)
        if not groups or len(groups[-1]) >= most or size + n > TASK_BYTES:
            groups.append([])
            size = 0
        groups[-1].append(job)
        size += n
    return groups


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0  # a row with the reason, soon


def _run(client, jobs: list[Job], out: Path, workers: int, *, resume: bool, reports: bool, on_row) -> list[dict]:
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    options = {"out_dir": str(out), "resume": resume, "reports": reports}

    def submit(group: list[Job]):
        key = f"ironcal-fit-{group[0].device_id}-{len(group)}-{token}"
        return client.submit(run_jobs, group, key=key, pure=False, **options), group

    pending = dict(submit(g) for g in group_jobs(jobs, workers))
    rows = []
    running = as_completed(list(pending))
    try:
        for future in running:
            group = pending.pop(future)
            done = _rows_of(future, group)
            future.release()
            if done is None:  # its workers died: each recording again on its own, so one cannot take the others
                for single in group:
                    again, job = submit([single])
                    pending[again] = job
                    running.add(again)
                continue
            rows.extend(done)
            if on_row:
                for row in done:
                    on_row(row)
    except BaseException:
        client.cancel(list(pending))
        raise
    return rows


def _rows_of(future, group: list[Job]) -> list[dict] | None:
    """The task's rows; None when the workers running a task of several recordings died (to be run one by one);
    error rows when Dask could not run it."""
    from distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker:
        if len(group) > 1:
            return None
        reason = (
            "the workers running it died (killed, out of memory or crashed) as many times as Dask allows "
            "(distributed.scheduler.allowed-failures); it was not calibrated"
        )
    except Exception as exc:  # the task itself catches everything; this is Dask failing to run it
        reason = f"the task could not run on its worker: {type(exc).__name__}: {exc}"
    return [failed_row(job.device_id, job.path, "error", reason, options_key=job.options_key) for job in group]
