"""Recording from a serial port: the CSV written as samples arrive, live coverage, stop conditions,
and surviving a pulled cable.

:class:`CsvSink` writes the header and then one row per sample, flushed at once and synced to disk at
least every second, so that an interrupted run leaves a valid file. :class:`CoverageTracker` keeps the
sphere coverage of the field directions up to date. :class:`Recorder` owns the port: it reads, decodes
(:class:`~ironcal.serial.decoder.StreamDecoder`), talks to an ironcal board (hello, start, raw mode),
writes, and stops at the limits asked for.
"""

import contextlib
import errno
import math
import os
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import serial

from ironcal.atomic import (
    check_output_path,
    new_file_mode,
    release,
    remove,
    signals_deferred,
    sync_folder,
    temporary_file,
    write_error,
)
from ironcal.coverage import Coverage, TurnHint, coverage, sphere_cells, turn_hint
from ironcal.errors import InputError, OutputError
from ironcal.frames import parse_axis_map
from ironcal.recording import Recording, csv_header
from ironcal.serial import protocol as P
from ironcal.serial import sensors
from ironcal.serial.decoder import Reading, StreamDecoder

FSYNC_INTERVAL_S = 1.0
HELLO_RETRY_S = 1.5
HELLO_ATTEMPTS = 4
COVERAGE_INTERVAL_S = 0.5
#: Directions used for coverage at most (the samples are thinned evenly beyond this): about 7 ms of CPU per
#: update, so that a long run stays well under 5 % of a core; a pass through a cell at hand speed keeps a point.
COVERAGE_MAX_POINTS = 20_000


#: The signals that stop a recording (Ctrl-C, a terminal closed, a service stopped): each one is a stop request.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def stop_on_signals(target) -> Iterator[None]:
    """While the block runs, SIGINT, SIGTERM and SIGHUP set ``target.stop_requested`` instead of interrupting:
    the recording ends at its next pass like at a limit, with its file whole and its summary. The previous
    handlers come back afterwards (and a signal ignored before, as under ``nohup``, stays ignored)."""

    def stop(signum, frame):
        target.stop_requested = True

    previous = {}
    try:
        for sig in STOP_SIGNALS:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, stop)
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def open_port(path: str, baud: int) -> serial.Serial:
    """Open ``path`` at ``baud`` 8N1 with a short read timeout; a clear error when it cannot be opened."""
    try:
        return serial.Serial(path, baud, timeout=0.05, write_timeout=1.0, exclusive=True)
    except serial.SerialException as exc:
        code = getattr(exc, "errno", None)
        if code == errno.ENOENT:
            raise InputError(
                "no such serial port",
                where=path,
                hint="is the board plugged in? List ports with: python -m serial.tools.list_ports",
            ) from None
        if code == errno.EACCES:
            raise InputError(
                "permission denied opening the serial port",
                where=path,
                hint="add yourself to the port's group (often 'dialout') and log in again",
            ) from None
        if code == errno.ENOTTY or "Inappropriate ioctl" in str(exc):
            raise InputError(
                "is not a serial port",
                where=path,
                hint="give the board's port, e.g. /dev/ttyACM0 (python -m serial.tools.list_ports "
                "lists them) or the /dev/pts/N that ironcal device-sim prints",
            ) from None
        if "lock" in str(exc):
            raise InputError(
                "the serial port is in use by another program",
                where=path,
                hint="close the other program (a serial monitor, MotionCal, another acquire)",
            ) from None
        raise InputError(f"cannot open the serial port: {exc}", where=path) from None
    except ValueError as exc:
        raise InputError(f"cannot use these serial settings: {exc}", where=path) from None


def device_comments(hello: P.Hello) -> list[str]:
    """The comment lines a recording from an ironcal board carries: its identity, sensor, and the axes of the columns."""
    return sensors.comment_lines(hello)


def hint_text(hint: TurnHint | None, hello: P.Hello | None) -> str:
    """The turn hint in the axes the user sees: an MPU-9250's accelerometer axes (the ones its breakout
    boards usually print) when the device says it is one, else the magnetometer's own axes."""
    if hint is None:
        return "every cell is covered"
    pkg = None if hello is None else sensors.package(hello)
    if pkg is not None:
        mapped = TurnHint(parse_axis_map(pkg[1]) @ hint.axis, hint.angle_deg, hint.target, hint.current)
        return f"{mapped.describe()} (accelerometer axes)"
    return f"{hint.describe()} (magnetometer axes)"


class CsvSink:
    """A recording CSV written incrementally: comments and header at the first sample, then rows.

    Until the first sample the rows go to a hidden temporary beside the output; the output appears only
    then, holding the header and that sample, so a run that records nothing (or is killed before the first
    sample, even by SIGKILL) leaves no file to block the rerun, and with ``force`` an existing file is
    replaced only then. Every row is handed to the OS whole, in one write, and fsync'ed at least every
    second; a write the system refuses (a full disk, an I/O error) takes the file back to its last whole
    row and raises :class:`~ironcal.errors.OutputError`, after which the sink is :attr:`failed` and the file,
    every row complete, is what was kept.
    """

    @staticmethod
    def check(path: str | os.PathLike, *, force: bool) -> Path:
        """Refuse a folder, a missing folder, or an existing file without ``force`` (before opening a port)."""
        if Path(path).is_dir():
            raise InputError("is a folder, not a file", where=str(path))
        return check_output_path(path, force=force)

    def __init__(self, path: str | os.PathLike, *, force: bool, comments: list[str]):
        self.path = self.check(path, force=force)
        self._force = force
        dest = Path(os.path.realpath(self.path))
        try:
            fd, tmp = temporary_file(dest, ".partial")
        except OSError as exc:
            raise write_error(exc, self.path, "nothing was written") from None
        self._fd = fd
        self._tmp: Path | None = tmp  # None once published
        os.fchmod(self._fd, new_file_mode(dest))
        self._dest = dest
        self._comments = comments
        self._layout: tuple | None = None
        self._size = 0  # bytes of whole rows in the file
        self.rows = 0
        self.skipped = 0  # readings whose sensors differ from the header's
        self.failed: OutputError | None = None
        self._synced = time.monotonic()
        self._dirty = False
        self._closed = False

    def _header(self, r: Reading, mag_units: str, with_seq: bool, extra: list[str]) -> bytes:
        empty3, empty = np.zeros((0, 3)), np.zeros(0)
        template = Recording(
            mag=empty3,
            mag_units=mag_units,
            t=empty,
            accel=None if r.accel is None else empty3,
            gyro=None if r.gyro is None else empty3,
            temp=None if r.temp is None else empty,
            overflow=np.zeros(0, bool),
        )
        names, units = csv_header(template)
        self._layout = (r.accel is not None, r.gyro is not None, r.temp is not None, with_seq)
        lines = [f"# {c}" for c in self._comments + extra] + [units, ",".join(names + (["seq"] if with_seq else []))]
        return ("\n".join(lines) + "\n").encode("utf-8")

    def _kept(self) -> str:
        if self.rows == 0:
            return "nothing was written" + (f"; {self.path} is unchanged" if self.path.exists() else "")
        return f"the {self.rows} samples before are saved in {self.path}, every row whole"

    def _append(self, data: bytes) -> None:
        """Write ``data`` (whole rows) or, if the system refuses, none of it: the file is cut back to its last row."""
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(self._fd, view) :]
        except BaseException as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._size)
            if isinstance(exc, OSError):
                self.failed = write_error(exc, self.path, self._kept())
                raise self.failed from None
            raise
        self._size += len(data)

    def _publish(self) -> None:
        """Give the temporary (now holding the header and the first sample) the output's name."""
        tmp = self._tmp
        assert tmp is not None  # called only before the first publication
        with signals_deferred():
            try:
                if self._force:
                    os.replace(tmp, self._dest)
                else:  # a link fails if the name was taken meanwhile: nothing is overwritten
                    os.link(tmp, self._dest)
                    os.unlink(tmp)
            except FileExistsError:
                self.failed = OutputError(
                    "output file already exists (created while recording started); nothing was written",
                    where=str(self.path),
                    hint="pass --force to replace it, or choose another name",
                )
                raise self.failed from None
            except OSError as exc:
                self.failed = write_error(exc, self.path, self._kept())
                raise self.failed from None
            release(tmp)
            self._tmp = None
        sync_folder(self._dest.parent)  # the name too survives a power cut, as the samples fsynced since do

    def write(self, r: Reading, mag_units: str, extra_comments: list[str]) -> None:
        """Append one sample (``mag`` in ``mag_units``, accel g, gyro deg/s, temp degC); raises
        :class:`~ironcal.errors.OutputError` when the system refuses the write (and on every call after)."""
        if self.failed is not None:
            raise self.failed
        with_seq = r.seq is not None
        header = self._header(r, mag_units, with_seq, extra_comments) if self._layout is None else b""
        if self._layout != (r.accel is not None, r.gyro is not None, r.temp is not None, with_seq):
            self.skipped += 1
            return
        values = [r.t, *r.mag, *(r.accel or ()), *(r.gyro or ()), *(() if r.temp is None else (r.temp,))]
        row = ",".join(f"{v:.9g}" for v in values) + f",{int(r.hofl)}" + (f",{r.seq}" if with_seq else "")
        try:
            self._append(header + (row + "\n").encode("ascii"))
        except BaseException:
            if header:
                self._layout = None
            raise
        self.rows += 1
        if self._tmp is not None:
            self._publish()
        self._dirty = True
        self.sync_if_due()

    def sync_if_due(self) -> None:
        """fsync when rows were written and the last sync is FSYNC_INTERVAL_S old (called on every pass)."""
        if self._dirty and time.monotonic() - self._synced >= FSYNC_INTERVAL_S:
            self.sync()

    def sync(self) -> None:
        """Hand the rows to the disk (fsync); a refusal is an OutputError, as a refused write is."""
        if self.failed is not None or self._closed:
            return
        try:
            os.fsync(self._fd)
        except OSError as exc:
            self.failed = write_error(exc, self.path, self._kept())
            raise self.failed from None
        self._synced = time.monotonic()
        self._dirty = False

    def close(self) -> None:
        """Sync and close (again: nothing); a recording that never got a sample leaves no file. A failed
        sync here is :attr:`failed` (the caller reports it), not raised."""
        if self._closed:
            return
        with contextlib.suppress(OutputError):
            self.sync()
        self._closed = True
        os.close(self._fd)
        if self._tmp is not None:
            remove(self._tmp)


class CoverageTracker:
    """Sphere coverage of the field directions seen so far, about a running centre estimate.

    The centre is the least-squares sphere through the samples (accumulated 4x4 normal equations of
    |v|^2 = 2 c.v + k, relative to the first sample for conditioning); directions are v - c.
    """

    def __init__(self, n_cells: int = 100, max_points: int | None = None):
        self.cells = sphere_cells(n_cells)
        self.max_points = max_points or COVERAGE_MAX_POINTS  # directions used per update at most (thinned beyond)
        self._points = np.empty((1024, 3))
        self._n = 0
        self._origin: np.ndarray | None = None
        self._ata = np.zeros((4, 4))
        self._atb = np.zeros(4)
        self.last: tuple[Coverage, TurnHint | None] | None = None

    def add(self, mag) -> None:
        v = np.asarray(mag, dtype=float)
        if self._origin is None:
            self._origin = v.copy()
        if self._n == len(self._points):
            self._points = np.resize(self._points, (2 * self._n, 3))
        self._points[self._n] = v
        self._n += 1
        d = v - self._origin
        a = np.array([2 * d[0], 2 * d[1], 2 * d[2], 1.0])
        self._ata += np.outer(a, a)
        self._atb += a * (d @ d)

    def centre(self) -> np.ndarray | None:
        if self._n < 10:
            return None
        try:
            solution = np.linalg.solve(self._ata, self._atb)
        except np.linalg.LinAlgError:
            solution = None
        if solution is None or not np.all(np.isfinite(solution)) or np.linalg.cond(self._ata) > 1e12:
            pts = self._points[: self._n]
            return (pts.min(axis=0) + pts.max(axis=0)) / 2
        assert self._origin is not None  # set by the first add(), and there were at least 10
        return self._origin + solution[:3]

    def update(self) -> tuple[Coverage, TurnHint | None] | None:
        """Recompute coverage and the turn hint; None until there are enough samples."""
        c = self.centre()
        if c is None:
            return None
        step = -(-self._n // self.max_points)  # ceil: at most max_points directions
        d = self._points[: self._n : step] - c
        d = d[np.linalg.norm(d, axis=1) > 0]
        cov = coverage(d, self.cells)
        last = self._points[self._n - 1] - c
        self.last = (cov, turn_hint(last, cov.empty_centres) if np.any(last) else None)
        return self.last


@dataclass
class Limits:
    """When to stop: ``samples`` recorded, ``duration_s`` host time, ``coverage_pct`` reached; None: no limit."""

    samples: int | None = None
    duration_s: float | None = None
    coverage_pct: float | None = None
    retry_s: float = 10.0  # how long to try to reopen a lost port (math.inf: until it is back)


@dataclass
class Status:
    """What the recorder knows, for the display and the final report."""

    port: str
    started: float
    recorded: int = 0
    rate_hz: float = 0.0
    coverage_pct: float | None = None
    hint: str | None = None
    message: str = ""
    stopped_by: str | None = None
    port_lost: bool = False
    reconnects: int = 0
    events: list[str] = field(default_factory=list)


class Recorder:
    """Reads ``port`` into ``sink`` until a limit; ``reopen`` (path -> port) is used after a lost cable.

    ``sink`` may be None (samples are decoded and counted but not written) and replaced while running
    (:meth:`set_sink`, from ``on_pass``). ``on_reading(reading, now)`` is called for every raw sample
    recorded, ``on_pass(recorder)`` once per pass of the read loop (and while waiting for a lost port):
    there the caller may use the port between reads (``ironcal live`` sends commands from it).
    ``on_sink_failed(recorder, error)``, when given, is called instead of stopping when the system refuses a
    write to the sink (a full disk): the caller ends that recording (``set_sink(None)``) and the run goes on.
    """

    def __init__(
        self,
        port,
        path: str,
        decoder: StreamDecoder,
        sink: CsvSink | None,
        limits: Limits,
        reopen=None,
        clock=time.monotonic,
        on_event=None,
        on_reading=None,
        on_pass=None,
        on_sink_failed=None,
    ):
        self.port = port
        self.decoder = decoder
        self.sink = sink
        self.limits = limits
        self.reopen = reopen
        self.clock = clock
        self.tracker = CoverageTracker()
        self.status = Status(port=path, started=clock())
        self.on_event = on_event or (lambda text: None)
        self.on_reading = on_reading
        self.on_pass = on_pass
        self.on_sink_failed = on_sink_failed
        self.received = 0  # raw samples decoded (written to the sink or not)
        self.stop_requested = False
        self._recent: list[float] = []
        self._hello_sent = 0
        self._hello_at = -1e9
        self._device_comments: list[str] = []
        self._asked: set[P.Command] = set()
        self._format_warned = False

    def event(self, text: str) -> None:
        self.status.events.append(text)
        self.status.message = text
        self.on_event(text)

    def _send(self, msg: P.Message) -> None:
        try:
            self.port.write(P.encode(msg))
        except (serial.SerialException, OSError):
            pass  # a lost port is noticed by the next read

    def _protocol(self, msg, now: float) -> None:
        if isinstance(msg, P.Hello):
            self._device_comments = device_comments(msg)
            if msg.protocol == 1 and msg.mag_id != 0x48:
                self.event(f"warning: the magnetometer's WIA is 0x{msg.mag_id:02X}, not the AK8963's 0x48")
            for warning in sensors.hello_warnings(msg):
                self.event(warning)
            for needed, command, note in (
                (
                    msg.mode == "CAL",
                    P.Command("MODE", "RAW"),
                    "the device streams calibrated values: switching it to raw (recordings hold raw data)",
                ),
                (not msg.streaming, P.Command("START"), None),
            ):
                if needed and command not in self._asked:  # once per connection (a boot hello may come too)
                    self._asked.add(command)
                    if note:
                        self.event(note)
                    self._send(command)
        elif isinstance(msg, P.DeviceError):
            meaning = P.DEVICE_ERRORS.get(msg.code) if msg.context in ("SENSOR", "BOARD") else None
            self.event(f"the device reports an error: {msg.context} {msg.code}" + (f" ({meaning})" if meaning else ""))

    def _handshake(self, now: float) -> None:
        """Ask an ironcal board for its hello (the units depend on it) until it answers."""
        if self.decoder.hello is not None or self.decoder.format not in (None, "ironcal"):
            return
        if now - self._hello_at < HELLO_RETRY_S:
            return
        if self._hello_sent >= HELLO_ATTEMPTS and self.decoder.format == "ironcal":
            raise InputError(
                "the device sends ironcal lines but does not answer $ICHELLO with its hello",
                where=self.status.port,
                hint="check the firmware version; the hello carries the units",
            )
        if self._hello_sent < HELLO_ATTEMPTS:
            self._send(P.Command("HELLO"))
            self._hello_sent += 1
            self._hello_at = now

    def _rows(self) -> int:
        return self.sink.rows if self.sink is not None else self.received

    def set_sink(self, sink: CsvSink | None) -> CsvSink | None:
        """Write the samples from now on to ``sink`` (None: to no file); the previous sink is closed and returned."""
        previous, self.sink = self.sink, sink
        if previous is not None:
            previous.close()
        self.status.recorded = self._rows()
        return previous

    def record(self, r: Reading, now: float) -> None:
        """Take one decoded reading received at ``now``: written, counted, added to the coverage."""
        if r.calibrated:
            return  # counted by the decoder; a recording holds raw values only
        if self.sink is not None:
            try:
                self.sink.write(r, self.decoder.mag_units, self._device_comments)
            except OutputError:
                return  # the sink has failed (a full disk): the run stops at the next pass, the file kept whole
        self.received += 1
        self.tracker.add(r.mag)
        self.status.recorded = self._rows()
        self._recent.append(now)
        if self.on_reading is not None:
            self.on_reading(r, now)

    def take(self, items: list, now: float) -> None:
        """Handle what the decoder returned: readings are recorded, the device's messages answered."""
        for item in items:
            if isinstance(item, Reading):
                self.record(item, now)
                if self.limits.samples is not None and self._rows() >= self.limits.samples:
                    break
            else:
                self._protocol(item, now)

    def _reconnect(self) -> bool:
        self.status.port_lost = True
        saved = " (saved)" if self.sink is not None else ""
        retry = "until it is back" if math.isinf(self.limits.retry_s) else f"for {self.limits.retry_s:g} s"
        self.event(f"the port went away after {self._rows()} samples{saved}; retrying {retry}")
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()
        deadline = self.clock() + self.limits.retry_s
        while self.reopen is not None and self.clock() < deadline and not self.stop_requested:
            time.sleep(0.5)
            if self.on_pass is not None:
                self.on_pass(self)
            try:
                self.port = self.reopen(self.status.port)
            except InputError:
                continue
            self.status.reconnects += 1
            self.status.port_lost = False
            self._hello_sent, self._hello_at, self._asked = 0, -1e9, set()
            self.decoder.hello = None if self.decoder.format == "ironcal" else self.decoder.hello
            self.event("the port is back; recording continues")
            return True
        return False

    def _check_format(self) -> None:
        """Say so once when many lines arrive and none of them is a sample of the chosen format."""
        c = self.decoder.counts
        if not self._format_warned and c.samples == 0 and c.text + c.corrupt >= 50:
            self._format_warned = True
            self.event(f"{c.text + c.corrupt} lines and no {self.decoder.format} sample yet: is --format right?")

    def _limit_reached(self, now: float) -> str | None:
        lim = self.limits
        if self.sink is not None and self.sink.failed is not None:
            if self.on_sink_failed is None:
                return "the recording could not be written"
            self.on_sink_failed(self, self.sink.failed)
        if self.stop_requested:
            return "interrupted (a signal)"
        if lim.samples is not None and self._rows() >= lim.samples:
            return f"{lim.samples} samples recorded"
        if lim.duration_s is not None and now - self.status.started >= lim.duration_s:
            return f"{lim.duration_s:g} s elapsed"
        if lim.coverage_pct is not None and (self.status.coverage_pct or 0) >= lim.coverage_pct:
            return f"coverage reached {self.status.coverage_pct:.0f} %"
        return None

    def run(self, refresh=None) -> Status:
        """Record until a limit, Ctrl-C (set ``stop_requested``) or a port lost for good; ``refresh(status)``
        is called about four times a second for a display."""
        next_coverage = next_refresh = self.clock()
        try:
            while True:
                now = self.clock()
                reason = self._limit_reached(now)
                if reason:
                    self.status.stopped_by = reason
                    break
                self._handshake(now)
                if self.on_pass is not None:
                    self.on_pass(self)
                try:
                    data = self.port.read(4096)
                except (serial.SerialException, OSError):
                    if self._reconnect():
                        continue
                    # stopped while waiting for the port: the user's stop, not the port's loss, ends the run
                    self.status.stopped_by = "interrupted (a signal)" if self.stop_requested else "the port was lost"
                    break
                now = self.clock()
                if self.sink is not None:
                    with contextlib.suppress(OutputError):  # a failed sync stops the run at the next pass
                        self.sink.sync_if_due()
                self._check_format()
                self.take(self.decoder.feed(data, now), now)
                if now >= next_coverage:
                    self._coverage(now)
                    next_coverage = now + COVERAGE_INTERVAL_S
                if refresh is not None and now >= next_refresh:
                    refresh(self.status)
                    next_refresh = now + 0.25
            for item in self.decoder.finish(self.clock()):  # a last line the stream did not end
                if isinstance(item, Reading) and (self.limits.samples is None or self._rows() < self.limits.samples):
                    self.record(item, self.clock())
        finally:
            self._coverage(self.clock())
            if self.sink is not None:
                self.sink.close()
            with contextlib.suppress(serial.SerialException, OSError):
                self.port.close()
        return self.status

    def _coverage(self, now: float) -> None:
        self._recent = [t for t in self._recent if t > now - 2.0]
        span = min(2.0, now - self.status.started)
        self.status.rate_hz = len(self._recent) / span if span > 0.2 else 0.0
        result = self.tracker.update()
        if result is not None:
            cov, hint = result
            self.status.coverage_pct = 100 * cov.fraction
            self.status.hint = hint_text(hint, self.decoder.hello)
