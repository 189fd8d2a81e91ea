"""The live fit: ``ironcal fit``'s fit of the session's samples, refitted in another process as they arrive.

The fit is :func:`ironcal.pipeline.calibrate` with the options of the command line, run in a worker
process (:class:`Worker`: one, spawned, with single-threaded linear algebra) so that it never takes the event loop or the serial
thread's time: a fit of thousands of samples takes seconds. It is given at most
:data:`MAX_FIT_SAMPLES` samples, evenly spaced over the session (:func:`ironcal.live.samples.thin`), and
refitted when the session has grown by :data:`REFIT_GROWTH` and the previous fit is
:data:`REFIT_COST_FACTOR` of its own duration old, so that the worker is busy a bounded fraction of the
time however long the session runs. "Fit now" fits at once.

A fit that fails (the data cannot support it yet) is a result too: its reason is shown and the stream
goes on; the previous successful fit stays on the page until Clear.
"""

import asyncio
import multiprocessing
import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ironcal.calibration import Calibration

#: Samples given to a fit at most (evenly spaced over the session): a few seconds of one core.
MAX_FIT_SAMPLES = 4000
#: Fewest samples before the first automatic fit (2 s at 100 Hz; a fit of fewer is rarely possible).
MIN_FIT_SAMPLES = 200
#: Automatic refit once the session has grown by this factor since the last fit ...
REFIT_GROWTH = 1.25
#: ... and by at least this many samples ...
REFIT_MIN_NEW = 200
#: ... and once the last fit ended at least this long ago (s) and this many times its own duration ago.
REFIT_MIN_INTERVAL_S = 2.0
REFIT_COST_FACTOR = 4.0
#: A fit taking longer than this (s) is abandoned (the worker is restarted) and said so.
FIT_TIMEOUT_S = 300.0


def _init_worker() -> None:
    """In the worker, before numpy loads: one thread of linear algebra (the other core stays free)."""
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"
    import ironcal.pipeline  # noqa: F401  (imported once, not at the first fit)


def run_fit(rec, options) -> tuple:
    """In the worker: ``("ok", Calibration, cpu_s)`` or ``("error", message, hint, cpu_s)`` when the data
    cannot be calibrated as asked (any other exception is a bug and is raised); ``cpu_s`` the fit's CPU time."""
    from ironcal.errors import IroncalError, flag_name
    from ironcal.pipeline import calibrate

    started = time.process_time()
    try:
        cal = calibrate(rec, options=options)
    except IroncalError as exc:
        message, hint = exc.render(flag_name)
        return ("error", message, hint, time.process_time() - started)
    return ("ok", cal, time.process_time() - started)


@dataclass
class FitResult:
    """One fit of the session: the ``calibration`` or the ``error`` (with its ``hint``); ``n_session`` the
    session's samples when it started, ``n_used`` those given to the fit; ``generation`` the session's Clear
    count; ``duration_s`` wall time (waiting for the worker included), ``cpu_s`` the fit's own CPU time;
    ``id`` counts the fits of this server; ``finished`` Unix time."""

    id: int
    generation: int
    n_session: int
    n_used: int
    duration_s: float
    cpu_s: float
    finished: float
    calibration: "Calibration | None" = None
    error: str | None = None
    hint: str | None = None


class Worker:
    """One fit process (spawned, so that it shares nothing with the server's threads) and its pipe."""

    def __init__(self):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve_fits, args=(child,), name="ironcal-fit", daemon=True)
        self._process.start()
        child.close()

    def run(self, rec, options) -> tuple:
        """Fit in the worker and wait for the answer (blocking: called from a thread). EOFError or OSError
        when the worker is gone."""
        self._conn.send((rec, options))
        return self._conn.recv()

    def close(self) -> None:
        """End the worker at once, a fit under way included."""
        self._process.terminate()
        self._process.join(5)
        self._conn.close()


def _serve_fits(conn) -> None:
    """The worker's loop: a (recording, options) in, :func:`run_fit`'s answer out, until the pipe closes."""
    _init_worker()
    while True:
        try:
            rec, options = conn.recv()
        except (EOFError, OSError):
            return
        try:
            answer = run_fit(rec, options)
        except Exception as exc:  # a bug in the fit: reported to the server, the worker goes on
            answer = ("bug", f"{type(exc).__name__}: {exc}")
        conn.send(answer)


class Fitter:
    """Schedules fits in a worker process and keeps the last one and the last successful one."""

    def __init__(self, options, max_samples: int = MAX_FIT_SAMPLES):
        self.options = options
        self.max_samples = max_samples
        self.running = False
        self.last: FitResult | None = None  # the latest attempt, successful or not
        self.shown: FitResult | None = None  # the latest successful fit of this generation
        self._worker: Worker | None = None
        self._count = 0
        self._ended = 0.0  # monotonic time the last fit ended
        self._generation = 0
        self._idle = asyncio.Event()
        self._idle.set()

    def start(self) -> None:
        """Start the worker (it imports the fit while the page loads)."""
        if self._worker is None:
            self._worker = Worker()

    def close(self) -> None:
        """Stop the worker at once (a fit under way is abandoned)."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def reset(self, generation: int) -> None:
        """Forget the fits (Clear): results of fits already under way are dropped when they come."""
        self._generation = generation
        self.last = self.shown = None
        self._ended = 0.0

    def due(self, n: int, now: float | None = None) -> bool:
        """Whether an automatic fit should start for a session of ``n`` samples (``now`` monotonic s)."""
        if self.running or n < MIN_FIT_SAMPLES:
            return False
        last = self.last
        if last is None:
            return True
        now = time.monotonic() if now is None else now
        grown = n >= REFIT_GROWTH * last.n_session and n - last.n_session >= REFIT_MIN_NEW
        rested = now - self._ended >= max(REFIT_MIN_INTERVAL_S, REFIT_COST_FACTOR * last.cpu_s)
        return grown and rested

    async def fit(self, rows, mag_units: str, generation: int, n_session: int) -> FitResult:
        """Fit ``rows`` (a :class:`~ironcal.live.samples.Rows`, already thinned) in the worker; waits for a
        fit under way to end first."""
        while self.running:
            await self._idle.wait()
        self.running = True
        self._idle.clear()
        self._count += 1
        started = time.monotonic()
        try:
            rec = rows.recording(mag_units, f"ironcal live ({len(rows.index)} of {n_session} samples, evenly spaced)")
            outcome = await asyncio.wait_for(self._submit(rec), FIT_TIMEOUT_S)
            error, hint, cal = None, None, None
            if outcome[0] == "ok":
                cal, cpu_s = outcome[1], outcome[2]
            else:
                error, hint, cpu_s = outcome[1], outcome[2], outcome[3]
        except TimeoutError:
            self.close()
            self.start()
            cal, error, hint = None, f"the fit did not finish within {FIT_TIMEOUT_S:g} s and was abandoned", None
            cpu_s = FIT_TIMEOUT_S
        except Exception as exc:  # a bug in the fit, or its worker died: say so, keep streaming
            cal, error, hint = None, f"internal error in the fit: {exc}", "please report it (ironcal --debug)"
            cpu_s = time.monotonic() - started
        finally:
            self.running = False
            self._idle.set()
            self._ended = time.monotonic()
        result = FitResult(
            id=self._count,
            generation=generation,
            n_session=n_session,
            n_used=len(rows.index),
            duration_s=self._ended - started,
            cpu_s=cpu_s,
            finished=time.time(),
            calibration=cal,
            error=error,
            hint=hint,
        )
        if generation == self._generation:
            self.last = result
            if cal is not None:
                self.shown = result
        return result

    async def _submit(self, rec) -> tuple:
        self.start()
        worker = self._worker
        assert worker is not None  # start() made one
        try:
            outcome = await asyncio.get_running_loop().run_in_executor(None, worker.run, rec, self.options)
        except (EOFError, OSError):
            self._worker = None  # it died (killed, out of memory): the next fit starts another
            raise RuntimeError("the fit's worker process ended") from None
        if outcome[0] == "bug":
            raise RuntimeError(outcome[1])
        return outcome
