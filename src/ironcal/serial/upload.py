"""Sending a calibration to a board running the ironcal protocol, and checking what it stored.

:func:`device_values` converts a :class:`~ironcal.calibration.Calibration` into the 13 float32 values of
``ICSETCAL`` (offset in uT, matrix uT per uT, field_norm uT). :class:`Conversation` sends commands and
waits for their answers among the sample lines, with a timeout and retries.
"""

import time

import numpy as np
import serial

from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.serial import protocol as P
from ironcal.serial.decoder import Reading, StreamDecoder
from ironcal.units import MAG_UNITS_UT

ANSWER_TIMEOUT_S = 2.0
ATTEMPTS = 3


def device_values(cal: Calibration, where: str) -> tuple[float, ...]:
    """The calibration as the device applies it to sensitivity-adjusted uT, rounded to float32.

    With input units s_in and output units s_out (uT per unit): offset_uT = offset s_in and
    matrix_uT = matrix s_out / s_in, so that matrix_uT (v_uT - offset_uT) is the calibrated field in uT.
    """
    s_in, s_out = MAG_UNITS_UT.get(cal.input_units), MAG_UNITS_UT.get(cal.output_units)
    if s_in is None or s_out is None:
        raise InputError(
            f"the calibration maps {cal.input_units} to {cal.output_units}; the device needs "
            "physical units (it works in uT)",
            where=where,
            hint="fit a recording made by ironcal acquire (its magnetometer is in uT)",
        )
    values = np.concatenate(
        [np.asarray(cal.offset) * s_in, (np.asarray(cal.matrix) * s_out / s_in).ravel(), [cal.field_norm * s_out]]
    )
    with np.errstate(over="ignore", under="ignore"):
        single = values.astype(np.float32)
    if not np.all(np.isfinite(single)):
        raise InputError("a calibration value does not fit in a float32", where=where)
    matrix, matrix32 = values[3:12], single[3:12].astype(float)
    if not np.abs(matrix32 - matrix).max() <= FLOAT32_MATRIX_TOLERANCE * np.abs(matrix).max() or not single[12] > 0:
        raise InputError(
            "the calibration's matrix (or field_norm) underflows a float32, the board's number: its values "
            f"(largest {np.abs(matrix).max():.3g} uT/uT) would be stored as zeros or a few digits",
            where=where,
            hint="the values are far from a magnetometer's (about 1 uT/uT): check the calibration's units, or fit "
            "a recording of this board again",
        )
    return tuple(float(v) for v in single)


#: The board's float32 matrix must hold the calibration's to this fraction of its largest value (float32's
#: rounding is 6e-8 of each value; a value that underflows keeps far less).
FLOAT32_MATRIX_TOLERANCE = 1e-6


def check_applicable(hello: P.Hello, values: tuple[float, ...], where: str) -> None:
    """Refuse ``values`` (13 float32) that the board of ``hello`` cannot apply to every reading its sensor can
    give, by the board's own rule (:func:`ironcal.board_sim.device.cal_applicable`, the firmware's
    ``device_cal_applicable``): the board would answer ``ICERR,SETCAL,RANGE``."""
    from ironcal.board_sim.device import cal_applicable

    if not cal_applicable(hello, values):
        raise InputError(
            f"the board cannot apply this calibration: a reading within its {hello.sensor}'s range would come out "
            "non-finite in its float32 arithmetic (the board would refuse it: ICERR SETCAL RANGE)",
            where=where,
            hint="its values are far beyond a magnetometer's: fit a recording of this board again",
        )


class Conversation:
    """Commands and their answers on an open ironcal port.

    Samples that arrive in between go to ``on_reading`` (by default they are ignored), in the order they
    arrived relative to the answers: what follows an answer in the same read is kept for the next call
    (:meth:`leftover` hands it out). ``decoder`` continues the decoding of a stream already being read
    (its counters and sequence numbers go on); by default a new one is made.
    """

    def __init__(self, port, where: str, on_reading=None, decoder: StreamDecoder | None = None):
        self.port = port
        self.where = where
        self.decoder = decoder or StreamDecoder("ironcal")
        self.on_reading = on_reading or (lambda reading: None)
        self._pending: list = []

    def send(self, command: P.Message) -> None:
        """Write one command line (its answer is read by :meth:`poll` or :meth:`ask`)."""
        try:
            self.port.write(P.encode(command))
        except (serial.SerialException, OSError) as exc:
            raise InputError(f"cannot write to the port: {exc}", where=self.where) from None

    def _batch(self) -> list:
        if self._pending:
            batch, self._pending = self._pending, []
            return batch
        try:
            data = self.port.read(4096)
        except (serial.SerialException, OSError):
            raise InputError("the port went away while waiting for the device", where=self.where) from None
        return self.decoder.feed(data, time.monotonic())

    def leftover(self) -> list:
        """What arrived after the last answer and was not handed out yet (readings and messages, in order)."""
        items, self._pending = self._pending, []
        return items

    def poll(self) -> list:
        """Read what has arrived: readings go to ``on_reading``, the device's other messages are returned."""
        messages = []
        for item in self._batch():
            if isinstance(item, Reading):
                self.on_reading(item)
            else:
                messages.append(item)
        return messages

    def ask(self, command: P.Message, accept) -> P.Message:
        """Send ``command`` until ``accept(answer)`` holds for an answer (any message from the device but a
        sample) and return it; after :data:`ATTEMPTS` silent timeouts raise."""
        for _ in range(ATTEMPTS):
            self.send(command)
            deadline = time.monotonic() + ANSWER_TIMEOUT_S
            garbled = False
            while time.monotonic() < deadline and not garbled:
                batch = self._batch()
                for i, item in enumerate(batch):
                    if isinstance(item, Reading):
                        self.on_reading(item)
                    elif _garbled(item):
                        garbled = True  # the device could not read our line: send it again
                    elif accept(item):
                        self._pending = batch[i + 1 :]
                        return item
        word = P.type_word(command)
        raise InputError(
            f"no answer to ${word} within {ANSWER_TIMEOUT_S:g} s ({ATTEMPTS} attempts)",
            where=self.where,
            hint="is the board running the ironcal firmware, and is the baud rate ({param:baud}) right?",
        )


def _garbled(m) -> bool:
    return isinstance(m, P.DeviceError) and m.context == "-" and m.code in ("CRC", "SYNTAX")


def hello_of(conv: Conversation) -> P.Hello:
    """Ask the device for its hello."""
    answer = conv.ask(P.Command("HELLO"), lambda m: isinstance(m, P.Hello))
    assert isinstance(answer, P.Hello)
    return answer


def answers(context: str):
    """An ``accept`` for :meth:`Conversation.ask`: the acknowledgement of, or an error about, ``context``."""
    return lambda m: (
        (isinstance(m, P.Ack) and m.command == context) or (isinstance(m, P.DeviceError) and m.context == context)
    )


def upload(conv: Conversation, values: tuple[float, ...], stream_calibrated: bool) -> P.Hello:
    """Store ``values`` (13 float32) on the device, verify the read-back bit for bit, optionally switch it
    to calibrated output; returns the device's hello. Raises :class:`InputError` on any disagreement, and
    before anything is stored for a calibration the board cannot apply (:func:`check_applicable`)."""
    hello = hello_of(conv)
    check_applicable(hello, values, conv.where)
    answer = conv.ask(P.Calibration13(values), answers("SETCAL"))
    if isinstance(answer, P.DeviceError):
        raise InputError(
            f"the device refused the calibration: ICERR {answer.context} {answer.code}",
            where=conv.where,
            hint={
                "ARG": "a value was not finite or field_norm not positive",
                "RANGE": "some reading of its sensor would come out non-finite: the values are far beyond a "
                "magnetometer's",
                "FLASH": "the board could not write its flash; it keeps the previous calibration",
            }.get(answer.code),
        )
    back = conv.ask(
        P.Command("GETCAL"),
        lambda m: (
            isinstance(m, P.Calibration13) and m.readback or isinstance(m, P.DeviceError) and m.context == "GETCAL"
        ),
    )
    if isinstance(back, P.DeviceError):
        raise InputError(
            f"the device did not return the calibration: ICERR {back.context} {back.code}", where=conv.where
        )
    sent, got = P.Calibration13(values).fields(), back.fields()
    if sent != got:
        names = [f"offset[{i}]" for i in range(3)] + [f"matrix[{i // 3}][{i % 3}]" for i in range(9)] + ["field_norm"]
        diffs = ", ".join(f"{n} sent {a} got {b}" for n, a, b in zip(names, sent, got) if a != b)
        raise InputError(
            f"the device stored a different calibration: {diffs}",
            where=conv.where,
            hint="upload again; if it persists the board's flash or firmware is at fault",
        )
    if stream_calibrated:
        answer = conv.ask(P.Command("MODE", "CAL"), answers("MODE"))
        if isinstance(answer, P.DeviceError):
            raise InputError(
                f"the device would not stream calibrated values: ICERR MODE {answer.code}", where=conv.where
            )
    return hello


#: After an upload, |B| is checked over this many calibrated samples or seconds, whichever comes first.
CHECK_SAMPLES, CHECK_SECONDS = 50, 3.0
#: |B| after upload further than this from field_norm (relative) is pointed out: a calibrated sensor is within a
#: few percent; another board's calibration, or one made near iron that is gone, is off by tens of percent.
MISMATCH_FRACTION = 0.10


def calibrated_norms(conv: Conversation) -> list[float]:
    """|B| in uT of the next calibrated samples the board sends (up to CHECK_SAMPLES or CHECK_SECONDS)."""
    import time

    norms: list[float] = []
    deadline = time.monotonic() + CHECK_SECONDS
    conv.on_reading = lambda r: norms.append(float(np.linalg.norm(r.mag))) if r.calibrated else None
    while time.monotonic() < deadline and len(norms) < CHECK_SAMPLES:
        conv.poll()
    return norms[:CHECK_SAMPLES]
