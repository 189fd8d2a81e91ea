"""The serial port of a live session: one thread reads it with the recorder of ``ironcal acquire``.

:class:`SerialLink` runs a :class:`~ironcal.serial.acquire.Recorder` (the same decoder, coverage tracker,
CSV writer and reconnection as ``acquire``, retrying a lost port until it is back) in a thread of its
own. Every raw sample goes to the session's :class:`~ironcal.live.samples.Samples`. What the page asks
for that touches the port or the recording (start and stop recording, clear, send to the board) is
queued with :meth:`SerialLink.call` and run by that thread between two reads, so that nothing else ever
reads or writes the port. A port that does not exist yet is waited for.
"""

import concurrent.futures
import math
import queue
import threading
import time
from collections import deque
from datetime import datetime
from pathlib import Path

import serial

from ironcal.errors import InputError, IroncalError, OutputError, flag_name
from ironcal.live.samples import Samples
from ironcal.serial import protocol as P
from ironcal.serial.acquire import CoverageTracker, CsvSink, Limits, Recorder, open_port
from ironcal.serial.decoder import Reading, StreamDecoder
from ironcal.serial.formats import PlainSpec
from ironcal.serial.upload import Conversation, device_values, upload

#: How often a missing port is tried again, s (the recorder's own reconnection waits as long).
WAIT_S = 0.5
#: Events kept for the page (the terminal gets every one).
MAX_EVENTS = 50
#: Directions the recorder's running coverage estimate uses per update (shown only until a fit exists).
COVERAGE_POINTS = 5000


class LinkError(Exception):
    """What the page asked cannot be done now (no port yet, not an ironcal board...): the reason in words."""


def new_recording(folder: Path, comments: list[str], stamp: str | None = None) -> CsvSink:
    """A new CSV sink ``recording-YYYYmmdd-HHMMSS[-k].csv`` in ``folder``: the name is the server's, never
    the browser's, and an existing file is never replaced (the next free suffix is taken)."""
    stamp = stamp or datetime.now().strftime("%Y%m%d-%H%M%S")
    for k in range(1, 1000):
        path = folder / (f"recording-{stamp}.csv" if k == 1 else f"recording-{stamp}-{k}.csv")
        if not path.exists():
            try:
                return CsvSink(path, force=False, comments=comments)
            except InputError:
                continue  # taken in between
    raise InputError("no free recording name", where=str(folder))


class SerialLink:
    """Reads ``port`` (opened already, or None to wait for ``path``) into ``samples`` from a thread;
    ``opener(path, baud)`` opens the port when it appears or comes back (default :func:`open_port`)."""

    def __init__(
        self,
        path: str,
        baud: int,
        fmt: str,
        plain: PlainSpec | None,
        samples: Samples,
        output_dir: Path,
        port=None,
        on_event=None,
        comment: str = "ironcal live",
        opener=open_port,
    ):
        self.path, self.baud, self.fmt, self.plain = path, baud, fmt, plain
        self.samples = samples
        self.output_dir = output_dir
        self.comment = comment
        self.recorder: Recorder | None = None
        self.events: deque[str] = deque(maxlen=MAX_EVENTS)
        self.error: str | None = None
        self.waiting: str | None = None  # why the port is not open yet
        self.recording_path: Path | None = None  # the current or last recording
        self.recording_error: str | None = None  # why the last recording ended early (a full disk)
        self.stop_requested = False
        self._port = port
        self._opener = opener  # (path, baud) -> an open port, or InputError
        self._on_event = on_event or (lambda text: None)
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="ironcal-serial", daemon=True)

    # ------------------------------------------------------------------ used from other threads

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop reading: the recording is closed (synced), the port released."""
        self.stop_requested = True
        if self.recorder is not None:
            self.recorder.stop_requested = True
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def call(self, fn) -> concurrent.futures.Future:
        """Run ``fn(recorder)`` in the port's thread between two reads; its result or exception in the future."""
        future: concurrent.futures.Future = concurrent.futures.Future()
        if not self._thread.is_alive() and self._thread.ident is not None:
            future.set_exception(LinkError(f"the port is no longer read ({self.error or 'stopped'})"))
        else:
            self._commands.put((fn, future))
        return future

    def status(self) -> str:
        """``waiting`` (not open yet), ``streaming``, ``lost`` (reconnecting) or ``stopped``."""
        if self.recorder is None:
            return "stopped" if self.error or self.stop_requested else "waiting"
        if not self._thread.is_alive():
            return "stopped"
        return "lost" if self.recorder.status.port_lost else "streaming"

    # ------------------------------------------------------------------ the actions (run in the thread)

    def record_start(self, rec: Recorder) -> dict:
        if rec.sink is None:
            self.recording_error = None
            sink = new_recording(self.output_dir, [f"{self.comment} from {self.path} at {self.baud} baud"])
            rec.set_sink(sink)
            self.recording_path = sink.path
            self.event(f"recording to {sink.path}")
        return self.recording_info(rec)

    def record_stop(self, rec: Recorder) -> dict:
        sink = rec.set_sink(None)
        if sink is not None:
            self.event(f"recording stopped: {sink.rows} samples in {sink.path}")
            if sink.rows == 0:
                self.recording_path = None  # an empty recording leaves no file
        return self.recording_info(rec)

    def _recording_failed(self, rec: Recorder, exc: OutputError) -> None:
        """The system refused a write to the recording (a full disk): it ends, whole; the stream goes on."""
        sink = rec.set_sink(None)
        message, hint = exc.render(flag_name)
        self.recording_error = message + (f" (hint: {hint})" if hint else "")
        self.event(f"recording stopped: {self.recording_error}")
        if sink is not None and sink.rows == 0:
            self.recording_path = None  # an empty recording leaves no file

    def recording_info(self, rec: Recorder | None) -> dict:
        sink = rec.sink if rec is not None else None
        path = self.recording_path
        return {
            "active": sink is not None,
            "path": None if path is None else str(path),
            "rows": sink.rows if sink is not None else None,
            "error": self.recording_error,
        }

    def clear(self, rec: Recorder) -> None:
        """Forget the samples (the cloud, the coverage); a recording goes on."""
        self.samples.clear()
        rec.tracker = CoverageTracker(max_points=COVERAGE_POINTS)
        rec.status.coverage_pct, rec.status.hint = None, None

    def send(self, rec: Recorder, cal) -> dict:
        """Store calibration ``cal`` on the board in its own protocol and confirm it: an ironcal board gets the
        13 float32 of ``ICSETCAL`` and its read-back is compared bit for bit (samples that arrive meanwhile
        are recorded as usual; it keeps streaming raw values); a MotionCal-compatible board gets MotionCal's
        68-byte packet and its ``Cal1:``/``Cal2:`` echo is compared. Returns what was sent and confirmed."""
        if rec.status.port_lost:
            raise LinkError("the port is lost; wait until it is back")
        if rec.decoder.format == "motioncal":
            return self._send_motioncal(rec, cal)
        if rec.decoder.format != "ironcal" or rec.decoder.hello is None:
            raise LinkError(
                "Send speaks the ironcal protocol or MotionCal's; this device sends "
                f"{rec.decoder.format or 'unrecognised'} lines"
            )
        values = device_values(cal, "the live fit")
        hello = self._send_ironcal(rec, values)
        return {"protocol": "ironcal", "sent": list(values), "read_back": "identical", "firmware": hello.firmware}

    def _send_motioncal(self, rec: Recorder, cal) -> dict:
        """MotionCal's packet (``ironcal export --to motioncal``) and the board's echo of it."""
        from ironcal.export import export
        from ironcal.serial import motioncal as mc

        if rec.sink is not None:
            raise LinkError(
                "stop the recording before sending to a MotionCal board: the lines it streams while it echoes "
                "the calibration would not be recorded"
            )
        packet = export(cal, "motioncal").content
        assert isinstance(packet, bytes)  # the motioncal writer makes the binary packet
        values = mc.decode(packet)
        result = mc.upload(rec.port, values, self.path)
        self.event(f"calibration sent as MotionCal's packet; the board echoed it ({result.attempts} packet(s))")
        sent = {
            "offset_uT": list(values.offset),
            "field_uT": values.field,
            "soft_iron": [list(r) for r in values.soft_iron],
        }
        return {"protocol": "motioncal", "sent": sent, "read_back": "echoed", "attempts": result.attempts}

    def _send_ironcal(self, rec: Recorder, values: tuple[float, ...]) -> P.Hello:
        conv = Conversation(rec.port, self.path, on_reading=lambda r: rec.record(r, rec.clock()), decoder=rec.decoder)
        try:
            hello = upload(conv, values, stream_calibrated=False)
        finally:
            rec.take(conv.leftover(), rec.clock())
        self.event(f"calibration stored on the board (firmware {hello.firmware}) and read back identical")
        return hello

    # ------------------------------------------------------------------ the thread

    def event(self, text: str) -> None:
        self.events.append(text)
        self._on_event(text)

    def _on_reading(self, r: Reading, now: float) -> None:
        self.samples.append(r, time.time())

    def _run_commands(self, rec: Recorder | None) -> None:
        while True:
            try:
                fn, future = self._commands.get_nowait()
            except queue.Empty:
                return
            if not future.set_running_or_notify_cancel():
                continue
            try:
                if rec is None:
                    raise LinkError(f"the port is not open yet ({self.waiting or 'waiting'})")
                future.set_result(fn(rec))
            except (IroncalError, LinkError) as exc:
                future.set_exception(exc)
            except Exception as exc:  # a bug: the port's thread goes on, the caller reports it
                future.set_exception(exc)

    def _open(self):
        """The port, opened when it appears (None when stopped first)."""
        while not self.stop_requested:
            try:
                return self._opener(self.path, self.baud)
            except InputError as exc:
                message, hint = exc.render(flag_name)
                text = message + (f" ({hint})" if hint else "")
                if text != self.waiting:
                    self.waiting = text
                    self.event(f"waiting for the port: {text}")
            self._run_commands(None)
            time.sleep(WAIT_S)
        return None

    def _run(self) -> None:
        rec = None
        try:
            port = self._port or self._open()
            if port is None:
                return
            self.waiting = None
            rec = Recorder(
                port,
                self.path,
                StreamDecoder(self.fmt, self.plain),
                None,
                Limits(retry_s=math.inf),
                reopen=lambda path: self._opener(path, self.baud),
                on_event=self.event,
                on_reading=self._on_reading,
                on_pass=lambda r: self._run_commands(r),
                on_sink_failed=self._recording_failed,
            )
            rec.tracker = CoverageTracker(max_points=COVERAGE_POINTS)
            rec.stop_requested = self.stop_requested
            self.recorder = rec
            rec.run()
        except IroncalError as exc:
            message, hint = exc.render(flag_name)
            self.error = message + (f" (hint: {hint})" if hint else "")
            self.event(f"stopped reading the port: {self.error}")
        except (serial.SerialException, OSError) as exc:
            self.error = f"the port failed: {exc}"
            self.event(self.error)
        finally:
            if rec is not None:
                rec.sink = None  # closed by the recorder as it stopped
            if self.recording_path is not None and not self.recording_path.exists():
                self.recording_path = None  # an empty recording leaves no file
            self._fail_pending()

    def _fail_pending(self) -> None:
        while True:
            try:
                _, future = self._commands.get_nowait()
            except queue.Empty:
                return
            if future.set_running_or_notify_cancel():
                future.set_exception(LinkError(f"the port is no longer read ({self.error or 'stopped'})"))
