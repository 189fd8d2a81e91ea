"""The device side of the protocol: the command state machine of a board running ironcal firmware.

:class:`DeviceState` holds what the firmware holds (rate, mode, streaming, the stored calibration)
and answers each host line exactly as ``docs/protocol.md`` says, including the on-board fit
(:mod:`ironcal.board_sim.device_fit`, fed every streamed raw sample between ``ICFITSTART`` and ``ICFITEND``); :meth:`DeviceState.sample_line`
turns one sensor reading into the ``ICS``/``ICC`` line the board would send. No I/O, no clock:
the virtual device (:mod:`ironcal.board_sim.virtual`) drives it.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ironcal.ak8963 import asa_factor
from ironcal.board_sim.device_fit import FitRefused, StreamedFit
from ironcal.fit.merayo import paper_u
from ironcal.serial import protocol as P

#: float32's largest value / 4: below it every float32 step of the board's w = matrix (v - offset) x 1000 is finite.
APPLY_LIMIT = 3.4028234663852886e38 / 4.0
COUNT_LIMIT = 32768.0  # |counts| of an int16 register


@dataclass(frozen=True)
class Identity:
    """What a board reports about itself in its hello (register values, ASA bytes, full scales, the sensor's
    name, the board's status and last reset)."""

    firmware: str = "0.1.0"
    imu_id: int = 0x71
    mag_id: int = 0x48
    asa: tuple[int, int, int] = (176, 177, 165)
    mag_lsb_nT: float = 150
    accel_fs_g: int = 2
    gyro_fs_dps: int = 250
    sensor: str = "AK8963"
    mag_fs_uT: int = 4912
    bridge_offset: tuple[int, int, int] | None = None
    status: tuple[str, ...] = ()
    reset: str = "POR"


def cal_applicable(identity: "Identity | P.Hello", values) -> bool:
    """True when the board can apply the calibration ``values`` (13 floats) for every reading its sensor can give
    (``identity`` a board's, or its hello: the ASA bytes and the LSB are what counts; the host checks an upload
    with it, :func:`ironcal.serial.upload.check_applicable`):
    every int16 count of each axis gives a finite float32 w = matrix (v - offset) in nT. The firmware's
    ``device_cal_applicable``, in the same float64 arithmetic; ``ICSETCAL`` is refused with RANGE otherwise."""
    lsb_pT = round(identity.mag_lsb_nT * 1000)
    reach = []
    for j, factor in enumerate(asa_factor(identity.asa)):
        r = COUNT_LIMIT * lsb_pT / 1e6 * float(factor) + abs(values[j])
        if not r < APPLY_LIMIT:
            return False
        reach.append(r)
    for i in range(3):
        bound = sum(abs(values[3 + 3 * i + j]) * reach[j] for j in range(3))
        if not bound * 1000.0 < APPLY_LIMIT:
            return False
    return True


@dataclass
class DeviceState:
    """Power-up state: streaming RAW at 100 Hz, no calibration (it would survive a reset on a board)."""

    identity: Identity = field(default_factory=Identity)
    rate_hz: int = 100
    mode: str = "RAW"
    streaming: bool = True
    calibration: tuple[float, ...] | None = None  # 13 float32 values: offset (3) uT, matrix (9), field_norm uT
    fit: StreamedFit = field(default_factory=StreamedFit)  # the on-board fit's statistics (ICFITSTART resets)
    fit_running: bool = False

    def hello(self) -> P.Hello:
        i = self.identity
        return P.Hello(
            i.firmware,
            i.imu_id,
            i.mag_id,
            i.asa,
            i.mag_lsb_nT,
            self.rate_hz,
            i.accel_fs_g,
            i.gyro_fs_dps,
            self.mode,
            self.streaming,
            self.calibration is not None,
            sensor=i.sensor,
            mag_fs_uT=i.mag_fs_uT,
            bridge_offset=i.bridge_offset,
            status=i.status,
            reset=i.reset,
        )

    def handle(self, line: bytes) -> bytes | None:
        """The answer (a complete line) to one line from the host, terminator removed; None for an empty line."""
        if not line.strip(b"\r"):
            return None
        try:
            msg = P.decode_line(line.rstrip(b"\r"))
        except P.Rejected as exc:
            return P.encode(_refusal(exc))
        if not isinstance(msg, P.Command) and not (isinstance(msg, P.Calibration13) and not msg.readback):
            return P.encode(P.DeviceError("-", "UNKNOWN"))
        return P.encode(self._execute(msg))

    def _execute(self, msg) -> P.Message:
        if isinstance(msg, P.Calibration13):
            offset_matrix, norm = msg.values[:12], msg.values[12]
            if not norm > 0 or not all(math.isfinite(v) for v in offset_matrix):
                return P.DeviceError("SETCAL", "ARG")
            if not cal_applicable(self.identity, msg.values):
                return P.DeviceError("SETCAL", "RANGE")
            self.calibration = msg.values
            return P.Ack("SETCAL")
        name = msg.name
        if name == "HELLO":
            return self.hello()
        if name in ("START", "STOP"):
            self.streaming = name == "START"
            return P.Ack(name)
        if name == "RATE":
            if int(msg.arg) not in P.RATES_HZ:
                return P.DeviceError("RATE", "ARG")
            self.rate_hz = int(msg.arg)
            return P.Ack("RATE", msg.arg)
        if name == "MODE":
            if msg.arg == "CAL" and self.calibration is None:
                return P.DeviceError("MODE", "NOCAL")
            self.mode = msg.arg
            return P.Ack("MODE", msg.arg)
        if name == "GETCAL":
            if self.calibration is None:
                return P.DeviceError("GETCAL", "NOCAL")
            return P.Calibration13(self.calibration, readback=True)
        if name == "FITSTART":
            self.fit, self.fit_running = StreamedFit(), True
            return P.Ack("FITSTART")
        if name == "FITSTAT":
            return P.FitStatus(self.fit_running, self.fit.n_samples)
        if name == "FITEND":
            self.fit_running = False
            return self._fit_result()
        # CLRCAL
        self.calibration = None
        self.mode = "RAW"
        return P.Ack("CLRCAL")

    def sample_line(self, seq: int, t_us: int, mag_counts, hofl: bool, accel=None, gyro=None, temp=None) -> bytes:
        """The sample line for one reading (counts as the registers hold them) in the current mode.

        In CAL mode the field is ``matrix @ (v - offset)`` in float32 with ``v`` the sensitivity-adjusted
        magnetometer in uT, sent in nT rounded half away from zero, as the firmware does.
        """
        mag = P.int3(mag_counts)
        if self.fit_running and not hofl:
            self.fit.add(self._microtesla(mag))
        calibrated = self.mode == "CAL"
        if calibrated:
            mag = self._calibrate(mag)
        return P.encode(
            P.Sample(
                seq % 2**32,
                t_us % 2**32,
                mag,
                bool(hofl),
                None if accel is None else P.int3(accel),
                None if gyro is None else P.int3(gyro),
                None if temp is None else int(temp),
                calibrated,
            )
        )

    def _microtesla(self, counts) -> np.ndarray:
        """Sensitivity-adjusted uT (3,) in float32, as the firmware converts counts."""
        return np.asarray(counts, dtype=np.float32) * np.asarray(P.mag_scale_uT(self.hello()), dtype=np.float32)

    def _fit_result(self) -> P.Message:
        """ICFIT: offset c, matrix R U and field_norm R, with R the ellipsoid's equal-volume radius (uT)."""
        try:
            ellipsoid = self.fit.solve()
        except FitRefused as exc:
            return P.DeviceError("FITEND", exc.code)
        radius = ellipsoid.mean_radius
        values = np.concatenate([ellipsoid.centre, (radius * paper_u(ellipsoid)).ravel(), [radius]])
        return P.FitResult(self.fit.n_samples, tuple(float(v) for v in values.astype(np.float32)))

    def _calibrate(self, counts: tuple[int, int, int]) -> tuple[int, int, int]:
        c = np.asarray(self.calibration, dtype=np.float32)
        v = self._microtesla(counts)
        with np.errstate(over="ignore", invalid="ignore"):  # cannot happen for a calibration SETCAL accepted
            w_nT = (c[3:12].reshape(3, 3) @ (v - c[:3])) * np.float32(1000.0)
            rounded = np.sign(w_nT) * np.floor(np.abs(w_nT.astype(np.float64)) + 0.5)
        rounded = np.where(np.isnan(rounded), -(2.0**31), rounded)  # as the firmware: NaN is sent as INT32_MIN
        return P.int3(np.clip(rounded, -(2**31), 2**31 - 1))


def _refusal(exc: P.Rejected) -> P.DeviceError:
    """The error a device answers to a host line it could not accept."""
    if exc.reason == "CRC":
        return P.DeviceError("-", "CRC")
    if exc.reason == "TYPE":
        return P.DeviceError("-", "UNKNOWN")
    word = (exc.msg_type or "")[2:]
    if exc.reason in ("FIELDS", "FIELD") and word in P.COMMAND_WORDS:
        return P.DeviceError(word, "ARG")
    if exc.reason in ("FIELDS", "FIELD", "VERSION"):
        return P.DeviceError("-", "UNKNOWN")  # a valid-looking device message sent to the device
    return P.DeviceError("-", "SYNTAX")
