"""Calibrating on the board: the host side of the on-board fit (``ICFITSTART`` ... ``ICFITEND``).

:class:`BoardFit` starts the fit on a board (or ``device-sim``), keeps the raw samples the board streams
while its fit runs (those are the samples the board adds: it sends each one after handling the command, and
the host reads them in order), tracks their coverage, asks the board for its count once a second, and ends
the fit at a limit. :func:`calibration_from_fit` turns the board's ``ICFIT`` into a calibration file's
contents, with the |B| statistics of the samples received.
"""

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from ironcal.calibration import Calibration, norm_stats
from ironcal.errors import CalibrationError, InputError, OutputError
from ironcal.fit.merayo import fit_paper, paper_u
from ironcal.serial import protocol as P
from ironcal.serial.acquire import CoverageTracker, CsvSink, Limits, device_comments, hint_text
from ironcal.serial.decoder import Reading
from ironcal.serial.upload import Conversation, answers, hello_of

STATUS_INTERVAL_S = 1.0
COVERAGE_INTERVAL_S = 0.5
METHOD = "paper (on board)"


@dataclass
class Progress:
    """What the display shows: samples received for the fit, the board's own count, coverage."""

    started: float
    received: int = 0
    board_count: int | None = None
    coverage_pct: float | None = None
    hint: str | None = None
    stopped_by: str | None = None


class BoardFit:
    """One on-board fit over ``conv``; ``sink`` (optional) records the fit's samples as a CSV."""

    def __init__(self, conv: Conversation, limits: Limits, sink: CsvSink | None = None, clock=time.monotonic):
        self.conv = conv
        self.limits = limits
        self.sink = sink
        self.clock = clock
        self.tracker = CoverageTracker()
        self.progress = Progress(started=clock())
        self.hello: P.Hello | None = None
        self.samples: list[tuple[float, float, float]] = []  # uT, AK8963 axes: the raw samples the board added
        self.stop_requested = False
        self._collecting = False
        conv.on_reading = self._reading

    def _reading(self, r: Reading) -> None:
        if not self._collecting or r.calibrated or r.hofl:
            return  # before FITSTART's answer, after FITEND's, or not added by the board
        self.samples.append(r.mag)
        self.tracker.add(r.mag)
        self.progress.received = len(self.samples)
        if self.sink is not None and self.hello is not None and self.sink.failed is None:
            try:
                self.sink.write(r, "uT", device_comments(self.hello))
            except OutputError:
                pass  # a full disk: the recording stops, whole (sink.failed, reported at the end); the fit goes on

    def start(self) -> P.Hello:
        """Hello, raw mode, FITSTART, streaming; from the FITSTART acknowledgement on, samples are the fit's."""
        self.hello = hello = hello_of(self.conv)
        if hello.mode == "CAL":
            self.conv.ask(P.Command("MODE", "RAW"), answers("MODE"))
        answer = self.conv.ask(
            P.Command("FITSTART"),
            lambda m: answers("FITSTART")(m) or (isinstance(m, P.DeviceError) and m.code == "UNKNOWN"),
        )
        if isinstance(answer, P.DeviceError):
            raise InputError(
                f"the device does not know $ICFITSTART (ICERR {answer.context} {answer.code}): its "
                f"firmware {hello.firmware} has no on-board fit",
                where=self.conv.where,
                hint="update the firmware, or record with ironcal acquire and fit with ironcal fit",
            )
        self._collecting = True
        self.progress.started = self.clock()
        if not hello.streaming:
            self.conv.ask(P.Command("START"), answers("START"))
        return hello

    def _restarted(self) -> None:
        """A late answer to a FITSTART sent again (the first answer took longer than the host waits): the board
        began its fit anew there, so the samples it holds are those that follow."""
        self.samples.clear()
        self.progress.received = 0

    def _limit_reached(self, now: float) -> str | None:
        lim, p = self.limits, self.progress
        if self.stop_requested:
            return "interrupted (a signal)"
        if lim.samples is not None and p.received >= lim.samples:
            return f"{lim.samples} samples received"
        if lim.duration_s is not None and now - p.started >= lim.duration_s:
            return f"{lim.duration_s:g} s elapsed"
        if lim.coverage_pct is not None and (p.coverage_pct or 0) >= lim.coverage_pct:
            return f"coverage reached {p.coverage_pct:.0f} %"
        return None

    def run(self, refresh=None) -> None:
        """Collect until a limit; ``refresh(self)`` about four times a second for a display."""
        next_status = next_coverage = next_refresh = self.clock()
        while True:
            now = self.clock()
            reason = self._limit_reached(now)
            if reason:
                self.progress.stopped_by = reason
                return
            if now >= next_status:
                self.conv.send(P.Command("FITSTAT"))
                next_status = now + STATUS_INTERVAL_S
            for msg in self.conv.poll():
                if isinstance(msg, P.FitStatus):
                    self.progress.board_count = msg.n_samples
                elif isinstance(msg, P.Ack) and msg.command == "FITSTART":
                    self._restarted()
            if now >= next_coverage:
                self._coverage()
                next_coverage = now + COVERAGE_INTERVAL_S
            if self.sink is not None:
                with contextlib.suppress(OutputError):  # a failed sync stops the recording (sink.failed)
                    self.sink.sync_if_due()
            if refresh is not None and now >= next_refresh:
                refresh(self)
                next_refresh = now + 0.25

    def _coverage(self) -> None:
        result = self.tracker.update()
        if result is not None:
            cov, hint = result
            self.progress.coverage_pct = 100 * cov.fraction
            self.progress.hint = hint_text(hint, self.hello)

    def finish(self) -> P.FitResult:
        """End the fit and return its result; a refusal raises :class:`CalibrationError` with the reason."""
        answer = self.conv.ask(
            P.Command("FITEND"),
            lambda m: isinstance(m, P.FitResult) or (isinstance(m, P.DeviceError) and m.context == "FITEND"),
        )
        self._collecting = False
        self._coverage()
        if isinstance(answer, P.DeviceError):
            message, hint = P.FIT_ERRORS.get(answer.code, (f"the board refused the fit ({answer.code})", None))
            raise CalibrationError(
                f"the board's fit of {self.progress.board_count or len(self.samples)} samples "
                f"failed: {message} (ICERR FITEND {answer.code})",
                where=self.conv.where,
                hint=hint,
            )
        assert isinstance(answer, P.FitResult)
        self.progress.board_count = answer.n_samples
        return answer


def calibration_from_fit(fit: P.FitResult, samples: np.ndarray, field_ut: float | None, source: dict) -> Calibration:
    """The calibration file for the board's ``fit`` (13 float32: offset uT, matrix R U, radius R uT).

    With ``field_ut`` the sphere's radius is the local field; otherwise the fitted ellipsoid's
    equal-volume radius R, as ``ironcal fit`` does. ``samples`` (M, 3) uT are those received, for the |B|
    statistics and for the host check: ``fit_paper`` of the same samples, when none was lost on the link.
    """
    values = np.array(fit.values)
    offset, radius = values[:3], values[12]
    u = values[3:12].reshape(3, 3) / radius
    field_norm, field_source = (radius, "fitted ellipsoid") if field_ut is None else (field_ut, "given")
    cal = Calibration(
        offset=offset,
        matrix=field_norm * u,
        field_norm=float(field_norm),
        input_units="uT",
        output_units="uT",
        method=METHOD,
        n_samples=fit.n_samples,
        residuals={},
        extra={
            "details": {
                "solver": "cyclic Jacobi on the streamed 10x10 scatter matrix, on the board",
                "paper_U": u.tolist(),
                "paper_U_units": "1/uT",
                "board_result": fit.fields(),
            },
            "field": {"source": field_source, "norm": float(field_norm), "units": "uT"},
            "frame": "the AK8963's axes, in the paper's Cholesky frame (eq. 9): calibrated x along raw x, y in the "
            "raw x-y plane, a rotation away from the sensor's axes (ERRATA item 7)",
            "source": {**source, "n_samples_board": fit.n_samples, "n_samples_received": len(samples)},
            "host_check": host_check(fit, samples),
        },
    )
    cal.residuals = {"before": norm_stats(samples, "uT"), "after": norm_stats(cal.apply(samples), "uT")}
    return cal


def host_check(fit: P.FitResult, samples: np.ndarray) -> dict:
    """How far the board's result is from ``fit_paper`` of the received samples (relative to the radius)."""
    if len(samples) != fit.n_samples:
        return {"checked": False, "reason": f"{fit.n_samples - len(samples)} of the board's samples did not arrive"}
    try:
        ref = fit_paper(samples)
    except CalibrationError as exc:
        return {"checked": False, "reason": f"fit_paper refuses the samples: {exc.message}"}
    values = np.array(fit.values)
    radius = ref.mean_radius
    matrix = radius * paper_u(ref)
    return {
        "checked": True,
        "offset_rel": float(np.abs(values[:3] - ref.centre).max() / radius),
        "matrix_rel": float(np.abs(values[3:12] - matrix.ravel()).max() / np.abs(matrix).max()),
        "radius_rel": float(abs(values[12] - radius) / radius),
    }
