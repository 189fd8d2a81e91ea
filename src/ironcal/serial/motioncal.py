"""MotionCal's calibration packet and the ``Cal1:``/``Cal2:`` echo of MotionCal-compatible sketches.

The packet (PJRC MotionCal, ``rawdata.c`` ``send_calibration``): 68 bytes, the signature 117, 84, then 16
little-endian IEEE-754 float32 values, then a CRC-16 of the first 66 bytes, low byte first. The values:
accelerometer offsets (3, g) and gyroscope offsets (3, deg/s), both sent as 0 by MotionCal; the hard-iron
offset V (3, µT); the field magnitude B (µT); the inverse soft-iron matrix, symmetric, as its elements 00,
11, 22, 01, 02, 12. The CRC (``crc16``): reflected polynomial 0xA001, initial value 0xFFFF, no final XOR.
A board applies ``calibrated = invW · (raw_µT − V)`` (``visualize.c`` ``apply_calibration``).

The echo (Adafruit_AHRS and NXPMotionSense calibration sketches, parsed by MotionCal's ``serialdata.c``):
``Cal1:`` then 10 comma-separated decimals (accelerometer, gyroscope and magnetic offsets, then B, printed
with 3 decimals) and ``Cal2:`` then the 9 elements of the soft-iron matrix, row by row (4 decimals).
"""

import math
import re
import struct
import time
from dataclasses import dataclass

import numpy as np
import serial

from ironcal.errors import InputError

PACKET_BYTES = 68
SIGNATURE = bytes([117, 84])
#: Order of the six soft-iron elements in the packet.
SOFT_IRON_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
CAL1_DECIMALS, CAL2_DECIMALS = 3, 4
_ECHO = re.compile(r"^(Cal[12]):\s*(-?\d+(?:\.\d*)?(?:\s*,\s*-?\d+(?:\.\d*)?)*)\s*$")


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16 with the reflected polynomial 0xA001 (MotionCal's ``crc16``, avr-libc's ``_crc16_update``)."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


@dataclass(frozen=True)
class PacketValues:
    """The values of a MotionCal packet: ``accel`` (3,) g, ``gyro`` (3,) deg/s, ``offset`` (3,) µT, ``field``
    µT, ``soft_iron`` (3, 3) symmetric, all as float32 reads them back."""

    accel: tuple[float, float, float]
    gyro: tuple[float, float, float]
    offset: tuple[float, float, float]
    field: float
    soft_iron: tuple[tuple[float, float, float], ...]

    def floats(self) -> list[float]:
        """The 16 values in packet order."""
        w = self.soft_iron
        return [*self.accel, *self.gyro, *self.offset, self.field, *(w[i][j] for i, j in SOFT_IRON_ORDER)]

    def cal1(self) -> list[float]:
        """What ``Cal1:`` echoes: accelerometer, gyroscope and magnetic offsets, field."""
        return [*self.accel, *self.gyro, *self.offset, self.field]

    def cal2(self) -> list[float]:
        """What ``Cal2:`` echoes: the soft-iron matrix row by row."""
        return [v for row in self.soft_iron for v in row]


def packet_values(offset_uT, field_uT: float, soft_iron, accel=(0.0, 0.0, 0.0), gyro=(0.0, 0.0, 0.0)) -> PacketValues:
    """Values rounded to float32 as a packet carries them; ``soft_iron`` (3, 3) must be symmetric."""
    w = np.asarray(soft_iron, dtype=float)
    if w.shape != (3, 3) or not np.allclose(w, w.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(w).max()))):
        raise ValueError("MotionCal's soft-iron matrix is symmetric")

    def f32(x):
        return float(np.float32(x))

    sym = tuple(tuple(f32(w[min(i, j), max(i, j)]) for j in range(3)) for i in range(3))
    return PacketValues(
        tuple(f32(v) for v in accel), tuple(f32(v) for v in gyro), tuple(f32(v) for v in offset_uT), f32(field_uT), sym
    )


def encode(values: PacketValues) -> bytes:
    """The 68-byte packet."""
    body = SIGNATURE + struct.pack("<16f", *values.floats())
    return body + struct.pack("<H", crc16(body))


def decode(packet: bytes, where: str = "<packet>") -> PacketValues:
    """The values of a 68-byte packet; :class:`InputError` on a wrong size, signature or CRC."""
    if len(packet) != PACKET_BYTES:
        raise InputError(
            f"a MotionCal packet has {PACKET_BYTES} bytes, not {len(packet)}",
            where=where,
            hint="give the file ironcal export --to motioncal wrote, or a packet MotionCal sent",
        )
    if packet[:2] != SIGNATURE:
        raise InputError(
            "not a MotionCal packet (it does not start with the bytes 117, 84)",
            where=where,
            hint="give the 68-byte calibration packet",
        )
    if crc16(packet[:66]) != struct.unpack("<H", packet[66:])[0]:
        raise InputError(
            "the MotionCal packet's CRC does not match its contents", where=where, hint="the packet is damaged"
        )
    v = struct.unpack("<16f", packet[2:66])
    if not all(math.isfinite(x) for x in v):
        raise InputError(
            "the MotionCal packet holds a value that is not finite", where=where, hint="the packet is damaged"
        )
    w = np.zeros((3, 3))
    for (i, j), x in zip(SOFT_IRON_ORDER, v[10:16]):
        w[i, j] = w[j, i] = x
    return PacketValues(v[0:3], v[3:6], v[6:9], v[9], tuple((float(r[0]), float(r[1]), float(r[2])) for r in w))


@dataclass(frozen=True)
class Echo:
    """One ``Cal1:`` or ``Cal2:`` line: ``kind``, its ``values`` and the decimals each was printed with."""

    kind: str
    values: tuple[float, ...]
    decimals: tuple[int, ...]


def parse_echo(line: str) -> Echo | None:
    """A ``Cal1:`` (10 values) or ``Cal2:`` (9 values) line, or None for any other line."""
    match = _ECHO.match(line.strip())
    if not match:
        return None
    tokens = [t.strip() for t in match[2].split(",")]
    if len(tokens) != (10 if match[1] == "Cal1" else 9):
        return None
    decimals = tuple(len(t.split(".")[1]) if "." in t else 0 for t in tokens)
    return Echo(match[1], tuple(float(t) for t in tokens), decimals)


def format_echo(values: PacketValues) -> tuple[str, str]:
    """The two lines a sketch prints for what it stored (``Serial.print(x, 3)`` and ``(x, 4)``)."""
    cal1 = ",".join(f"{x:.{CAL1_DECIMALS}f}" for x in values.cal1())
    cal2 = ",".join(f"{x:.{CAL2_DECIMALS}f}" for x in values.cal2())
    return f"Cal1:{cal1}", f"Cal2:{cal2}"


def echo_differences(values: PacketValues, echo: Echo) -> list[str]:
    """The echoed values that differ from what was sent by more than their printed rounding."""
    sent = values.cal1() if echo.kind == "Cal1" else values.cal2()
    names = (
        ["accel x", "accel y", "accel z", "gyro x", "gyro y", "gyro z", "offset x", "offset y", "offset z", "field"]
        if echo.kind == "Cal1"
        else [f"soft iron [{i}][{j}]" for i in range(3) for j in range(3)]
    )
    out = []
    for name, a, b, d in zip(names, sent, echo.values, echo.decimals):
        if abs(a - b) > 0.5 * 10.0**-d + 1e-6 * abs(a) + 1e-9:
            out.append(f"{name} sent {a:.6g} echoed {b:.{d}f}")
    return out


# ------------------------------------------------------------------------------------------------ upload

ECHO_TIMEOUT_S = 6.0
ATTEMPTS = 2


@dataclass(frozen=True)
class UploadResult:
    """What the board echoed after the packet: the ``cal1`` and ``cal2`` lines that matched, how many ``Raw:``
    lines it streamed meanwhile, and the ``attempts`` (packets sent)."""

    cal1: Echo
    cal2: Echo
    raw_lines: int
    attempts: int


def upload(port, values: PacketValues, where: str, timeout_s: float | None = None, clock=None) -> UploadResult:
    """Send the packet of ``values`` on an open serial ``port`` and wait for ``Cal1:`` and ``Cal2:`` lines that
    echo it (within their printed rounding). The packet is sent again once when no matching echo came within
    half the time (``timeout_s``, default :data:`ECHO_TIMEOUT_S`). Raises :class:`InputError` with the
    differences, or when nothing was echoed."""
    timeout_s = ECHO_TIMEOUT_S if timeout_s is None else timeout_s
    clock = clock or time.monotonic
    data = encode(values)
    buffer, raw_lines, attempts = b"", 0, 0
    latest: dict[str, Echo] = {}
    good: dict[str, Echo] = {}
    deadline = clock()
    for attempts in range(1, ATTEMPTS + 1):
        _write(port, data, where)
        latest.clear()
        deadline = clock() + timeout_s / ATTEMPTS
        while clock() < deadline:
            chunk = _read(port, where)
            *lines, buffer = (buffer + chunk).split(b"\n")
            buffer = buffer[-4096:]
            for raw in lines:
                text = raw.decode("ascii", "replace").strip()
                if text.startswith("Raw:"):
                    raw_lines += 1
                echo = parse_echo(text)
                if echo is None:
                    continue
                latest[echo.kind] = echo
                if not echo_differences(values, echo):
                    good[echo.kind] = echo
            if len(good) == 2:
                return UploadResult(good["Cal1"], good["Cal2"], raw_lines, attempts)
    if not latest and not good:
        raise InputError(
            f"no Cal1:/Cal2: echo within {timeout_s:g} s ({raw_lines} Raw: lines seen)",
            where=where,
            hint="is the board running a MotionCal-compatible sketch that echoes its calibration "
            "(Adafruit_AHRS calibration, NXPMotionSense CalibrateSensors), and is --baud right?",
        )
    diffs = [d for e in latest.values() for d in echo_differences(values, e)]
    missing = [k for k in ("Cal1", "Cal2") if k not in good and k not in latest]
    detail = "; ".join(diffs) if diffs else f"no {' or '.join(missing)} line after the packet"
    raise InputError(
        f"the board did not echo the calibration sent: {detail}",
        where=where,
        hint="upload again; a sketch that prints its calibration only at start-up cannot confirm it",
    )


def _write(port, data: bytes, where: str) -> None:
    try:
        port.write(data)
    except (serial.SerialException, OSError) as exc:
        raise InputError(
            f"cannot write to the port: {exc}", where=where, hint="is the board still connected (--port)?"
        ) from None


def _read(port, where: str) -> bytes:
    try:
        return port.read(4096)
    except (serial.SerialException, OSError):
        raise InputError(
            "the port went away while waiting for the board", where=where, hint="reconnect the board and upload again"
        ) from None
