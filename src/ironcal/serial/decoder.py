"""Decoding a byte stream into samples: line splitting, resynchronisation, counters, gaps, time.

:class:`StreamDecoder` is fed bytes as they arrive (with the host's clock reading) and returns what they
completed: :class:`Reading` samples in units and, for the ironcal protocol, the device's other messages
(hello, acknowledgements, errors, calibration read-back). A damaged line is counted in :class:`Counts`
and never becomes a sample. No I/O here: the recorder and ``upload`` own the port.
"""

from dataclasses import dataclass

from ironcal.errors import InputError
from ironcal.serial import formats as F
from ironcal.serial import protocol as P

#: Samples kept while the ironcal hello (needed for the units) has not arrived yet.
MAX_PENDING = 2000
#: Lines inspected before ``auto`` gives up recognising the format.
MAX_GUESS_LINES = 60


@dataclass
class Counts:
    """What the decoder saw. ``missing``: samples the device numbered but that never arrived intact."""

    lines: int = 0  # complete lines (non-empty)
    samples: int = 0  # samples decoded (returned as readings or still pending)
    corrupt: int = 0  # lines meant as data or protocol that were rejected
    garbage_bytes: int = 0  # bytes outside any line (noise before a $, text without one)
    text: int = 0  # lines that are not data (banners), ignored
    missing: int = 0  # gaps in the sequence numbers
    duplicates: int = 0  # samples whose sequence number was just seen (dropped)
    restarts: int = 0  # the device's counter went backwards (it restarted)
    calibrated: int = 0  # ICC lines (the device streams calibrated values; not raw)


@dataclass(frozen=True)
class Reading:
    """One sample: ``mag`` (3,) in ``Decoder.mag_units`` in the sensor's own axes, ``accel`` (3,) g,
    ``gyro`` (3,) deg/s, ``temp`` degC (None when absent), ``hofl`` the overflow flag, ``t`` seconds
    since the first sample (device clock for ironcal, else the line's own time or the host's clock),
    ``seq`` the device's unwrapped sequence number (ironcal only), ``calibrated`` for ICC lines
    (``mag`` then holds the device's calibrated field in uT)."""

    t: float
    mag: tuple[float, float, float]
    accel: tuple[float, float, float] | None = None
    gyro: tuple[float, float, float] | None = None
    temp: float | None = None
    hofl: bool = False
    seq: int | None = None
    calibrated: bool = False


class StreamDecoder:
    """Turns bytes into readings for one format (``auto`` recognises it from the first lines)."""

    def __init__(self, fmt: str = "auto", plain: F.PlainSpec | None = None):
        if fmt not in ("auto", *F.FORMATS):
            raise ValueError(f"unknown format {fmt!r}")
        self.format = None if fmt == "auto" else fmt
        self.plain = plain or F.PlainSpec()
        self.counts = Counts()
        self.hello: P.Hello | None = None
        self._buffer = b""
        self._guess: list[tuple[bytes, float]] = []
        self._pending: list[tuple[P.Sample, int, int]] = []  # (sample, t_us, seq) awaiting the hello
        self._last_seq: int | None = None  # as sent (wrapping)
        self._last_t_us = 0  # as sent (wrapping)
        self._seq = 0  # unwrapped sequence number of the last sample
        self._t_us = 0  # device time of the last sample since the first one, us (unwrapped)
        self._t0: float | None = None  # first host time (other formats)
        self._line_t0: float | None = None  # first time a plain line gives

    @property
    def mag_units(self) -> str:
        """Units of ``Reading.mag``: uT for ironcal and motioncal, the declared units for plain."""
        return self.plain.mag_units if self.format == "plain" else "uT"

    def feed(self, data: bytes, now: float) -> list:
        """Decode ``data`` received at host time ``now`` (s); return readings and protocol messages."""
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        if len(self._buffer) > P.MAX_LINE_BYTES * 4:  # a line that never ends: drop it, keep the tail
            self._discard(self._buffer[: -P.MAX_LINE_BYTES])
            self._buffer = self._buffer[-P.MAX_LINE_BYTES :]
        out: list = []
        for line in lines:
            self._line(line.rstrip(b"\r"), now, out)
        return out

    def finish(self, now: float) -> list:
        """Decode what is left at the end of the stream (a last line without its newline)."""
        rest, self._buffer = self._buffer, b""
        out: list = []
        if rest.strip():
            self._line(rest.rstrip(b"\r"), now, out)
        if self.format is None:  # too few lines to tell what they are
            self.counts.text += len(self._guess)
            self._guess = []
        return out

    def _discard(self, junk: bytes) -> None:
        if b"$" in junk and self.format in (None, "ironcal"):
            self.counts.corrupt += 1
        else:
            self.counts.garbage_bytes += len(junk)

    def _line(self, line: bytes, now: float, out: list) -> None:
        if not line.strip():
            return
        self.counts.lines += 1
        if self.format is None:
            self._guess.append((line, now))
            fmt = F.guess_format([g for g, _ in self._guess], self.plain)
            if fmt is None:
                if len(self._guess) >= MAX_GUESS_LINES:
                    raise InputError(
                        f"cannot recognise the format of the first {len(self._guess)} lines "
                        f"(the first one is {self._guess[0][0][:60]!r})",
                        hint="pass --format ironcal, motioncal or plain (with --columns and --units)",
                    )
                return
            self._choose(fmt)
            queued, self._guess = self._guess, []
            self.counts.lines -= len(queued)
            for queued_line, t in queued:
                self._line(queued_line, t, out)
            return
        if self.format == "ironcal":
            self._ironcal(line, now, out)
        else:
            self._text(line, now, out)

    def _choose(self, fmt: str) -> None:
        if fmt == "plain" and self.plain.columns is None:
            widths = {
                len([t for t in F._SPLIT.split(g.decode("ascii", "replace").strip()) if t]) for g, _ in self._guess[-3:]
            }
            if widths != {3}:
                raise InputError(
                    f"the device prints plain lines of {widths.pop()} numbers; which column is which?",
                    hint="declare them, e.g. --format plain --columns ax,ay,az,mx,my,mz --units uT",
                )
        self.format = fmt

    # --- the ironcal protocol --------------------------------------------------------------

    def _ironcal(self, line: bytes, now: float, out: list) -> None:
        start = line.rfind(b"$")
        if start < 0:
            self.counts.garbage_bytes += len(line)
            return
        head = line[:start]
        self.counts.corrupt += head.count(b"$")  # lines cut short and run into this one
        self.counts.garbage_bytes += len(head.split(b"$", 1)[0])
        try:
            msg = P.decode_line(line[start:])
        except P.Rejected as exc:
            if exc.reason == "VERSION":
                raise InputError(
                    f"the device speaks another protocol: {exc.detail}",
                    hint="update ironcal or the firmware so that both speak the same version",
                ) from None
            self.counts.corrupt += 1
            return
        if isinstance(msg, P.Sample):
            self._sample(msg, now, out)
            return
        if isinstance(msg, P.Hello):
            self.hello = msg
            out.append(msg)
            pending, self._pending = self._pending, []
            out.extend(self._reading(*p) for p in pending)
            return
        out.append(msg)

    def _sample(self, s: P.Sample, now: float, out: list) -> None:
        if self._last_seq is None:
            self._seq = s.seq
        else:
            step = (s.seq - self._last_seq) % 2**32
            if step == 0:
                self.counts.duplicates += 1
                return
            if step >= 2**31:  # went backwards: the device restarted; continue the time line one period on
                self.counts.restarts += 1
                self._seq += 1
                self._t_us += 10**6 // (self.hello.rate_hz if self.hello else 100)
            else:
                self.counts.missing += step - 1
                self._seq += step
                self._t_us += (s.t_us - self._last_t_us) % 2**32
        self._last_seq, self._last_t_us = s.seq, s.t_us
        self.counts.samples += 1
        self.counts.calibrated += s.calibrated
        if self.hello is None:
            self._pending.append((s, self._t_us, self._seq))
            if len(self._pending) > MAX_PENDING:
                self._pending.pop(0)
            return
        out.append(self._reading(s, self._t_us, self._seq))

    def _reading(self, s: P.Sample, t_us: int, seq: int) -> Reading:
        assert self.hello is not None  # samples before the HELLO wait in _pending
        units = P.physical(s, self.hello)
        return Reading(
            t=t_us / 1e6,
            mag=units["mag"],
            accel=units["accel"],
            gyro=units["gyro"],
            temp=units["temp"],
            hofl=s.hofl,
            seq=seq,
            calibrated=s.calibrated,
        )

    # --- text formats ----------------------------------------------------------------------

    def _text(self, line: bytes, now: float, out: list) -> None:
        text = line.decode("ascii", "replace")
        try:
            values = F.parse_motioncal(text) if self.format == "motioncal" else F.parse_plain(text, self.plain)
        except F.BadLine:
            self.counts.corrupt += 1
            return
        if values is None:
            self.counts.text += 1
            return
        if values.t is not None:  # the line carries its own time
            self._line_t0 = values.t if self._line_t0 is None else self._line_t0
            t = values.t - self._line_t0
        else:
            self._t0 = now if self._t0 is None else self._t0
            t = now - self._t0
        self.counts.samples += 1
        out.append(
            Reading(t=t, mag=values.mag, accel=values.accel, gyro=values.gyro, temp=values.temp, hofl=values.hofl)
        )
