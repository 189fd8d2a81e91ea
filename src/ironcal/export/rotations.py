"""The standard sensor rotations of ArduPilot and PX4, and splitting a calibration matrix into rotation and shape.

Both autopilots name a rotation by Euler angles (degrees) and build its matrix as
``R = Rz(yaw) · Ry(pitch) · Rx(roll)``, applied as ``v_body = R · v_sensor``:

* ArduPilot: ``enum Rotation`` in ``libraries/AP_Math/rotations.h``; the angles of each entry are those of
  ``libraries/AP_Math/tests/test_rotations.cpp`` (``test_euler``), which checks ``Vector3f::rotate`` against
  ``Matrix3f::from_euler``. Values 0-40, 42, 43 are the ``COMPASS_ORIENT`` choices (41, Pitch7, is not offered).
* PX4: ``rot_lookup[]`` in ``src/lib/conversion/rotation.h`` (0-47), turned into a matrix by ``get_rot_matrix``
  (``matrix::Dcmf(matrix::Eulerf(roll, pitch, yaw))``); the values of ``CAL_MAGn_ROT`` (-1 means internal:
  the board rotation applies).

A calibration ``W`` (3, 3) is split by the polar decomposition ``W = Q · S``, S symmetric positive definite
(:func:`ironcal.frames.symmetric_calibration`) and Q orthogonal; Q is then matched to the nearest entry of a
table, and what is left, ``Q · Rᵀ``, is the rotation a symmetric target cannot hold.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal.frames import format_axis_map, signed_permutations, symmetric_calibration

#: ArduPilot ``enum Rotation``: value -> (name, roll, pitch, yaw) in degrees.
ARDUPILOT: dict[int, tuple[str, float, float, float]] = {
    0: ("None", 0, 0, 0),
    1: ("Yaw45", 0, 0, 45),
    2: ("Yaw90", 0, 0, 90),
    3: ("Yaw135", 0, 0, 135),
    4: ("Yaw180", 0, 0, 180),
    5: ("Yaw225", 0, 0, 225),
    6: ("Yaw270", 0, 0, 270),
    7: ("Yaw315", 0, 0, 315),
    8: ("Roll180", 180, 0, 0),
    9: ("Yaw45Roll180", 180, 0, 45),
    10: ("Yaw90Roll180", 180, 0, 90),
    11: ("Yaw135Roll180", 180, 0, 135),
    12: ("Pitch180", 0, 180, 0),
    13: ("Yaw225Roll180", 180, 0, 225),
    14: ("Yaw270Roll180", 180, 0, 270),
    15: ("Yaw315Roll180", 180, 0, 315),
    16: ("Roll90", 90, 0, 0),
    17: ("Yaw45Roll90", 90, 0, 45),
    18: ("Yaw90Roll90", 90, 0, 90),
    19: ("Yaw135Roll90", 90, 0, 135),
    20: ("Roll270", 270, 0, 0),
    21: ("Yaw45Roll270", 270, 0, 45),
    22: ("Yaw90Roll270", 270, 0, 90),
    23: ("Yaw135Roll270", 270, 0, 135),
    24: ("Pitch90", 0, 90, 0),
    25: ("Pitch270", 0, 270, 0),
    26: ("Yaw90Pitch180", 0, 180, 90),
    27: ("Yaw270Pitch180", 0, 180, 270),
    28: ("Pitch90Roll90", 90, 90, 0),
    29: ("Pitch90Roll180", 180, 90, 0),
    30: ("Pitch90Roll270", 270, 90, 0),
    31: ("Pitch180Roll90", 90, 180, 0),
    32: ("Pitch180Roll270", 270, 180, 0),
    33: ("Pitch270Roll90", 90, 270, 0),
    34: ("Pitch270Roll180", 180, 270, 0),
    35: ("Pitch270Roll270", 270, 270, 0),
    36: ("Yaw90Pitch180Roll90", 90, 180, 90),
    37: ("Yaw270Roll90", 90, 0, 270),
    38: ("Yaw293Pitch68Roll180", 90, 68.8, 293.3),
    39: ("Pitch315", 0, 315, 0),
    40: ("Pitch315Roll90", 90, 315, 0),
    42: ("Roll45", 45, 0, 0),
    43: ("Roll315", 315, 0, 0),
}

#: PX4 ``rot_lookup[]``: value of ``CAL_MAGn_ROT`` -> (name, roll, pitch, yaw) in degrees.
PX4: dict[int, tuple[str, float, float, float]] = {
    0: ("No rotation", 0, 0, 0),
    1: ("Yaw 45", 0, 0, 45),
    2: ("Yaw 90", 0, 0, 90),
    3: ("Yaw 135", 0, 0, 135),
    4: ("Yaw 180", 0, 0, 180),
    5: ("Yaw 225", 0, 0, 225),
    6: ("Yaw 270", 0, 0, 270),
    7: ("Yaw 315", 0, 0, 315),
    8: ("Roll 180", 180, 0, 0),
    9: ("Roll 180, Yaw 45", 180, 0, 45),
    10: ("Roll 180, Yaw 90", 180, 0, 90),
    11: ("Roll 180, Yaw 135", 180, 0, 135),
    12: ("Pitch 180", 0, 180, 0),
    13: ("Roll 180, Yaw 225", 180, 0, 225),
    14: ("Roll 180, Yaw 270", 180, 0, 270),
    15: ("Roll 180, Yaw 315", 180, 0, 315),
    16: ("Roll 90", 90, 0, 0),
    17: ("Roll 90, Yaw 45", 90, 0, 45),
    18: ("Roll 90, Yaw 90", 90, 0, 90),
    19: ("Roll 90, Yaw 135", 90, 0, 135),
    20: ("Roll 270", 270, 0, 0),
    21: ("Roll 270, Yaw 45", 270, 0, 45),
    22: ("Roll 270, Yaw 90", 270, 0, 90),
    23: ("Roll 270, Yaw 135", 270, 0, 135),
    24: ("Pitch 90", 0, 90, 0),
    25: ("Pitch 270", 0, 270, 0),
    26: ("Pitch 180, Yaw 90", 0, 180, 90),
    27: ("Pitch 180, Yaw 270", 0, 180, 270),
    28: ("Roll 90, Pitch 90", 90, 90, 0),
    29: ("Roll 180, Pitch 90", 180, 90, 0),
    30: ("Roll 270, Pitch 90", 270, 90, 0),
    31: ("Roll 90, Pitch 180", 90, 180, 0),
    32: ("Roll 270, Pitch 180", 270, 180, 0),
    33: ("Roll 90, Pitch 270", 90, 270, 0),
    34: ("Roll 180, Pitch 270", 180, 270, 0),
    35: ("Roll 270, Pitch 270", 270, 270, 0),
    36: ("Roll 90, Pitch 180, Yaw 90", 90, 180, 90),
    37: ("Roll 90, Yaw 270", 90, 0, 270),
    38: ("Roll 90, Pitch 68, Yaw 293", 90, 68, 293),
    39: ("Pitch 315", 0, 315, 0),
    40: ("Roll 90, Pitch 315", 90, 315, 0),
    41: ("Roll 270, Yaw 180", 270, 0, 180),
    42: ("Roll 270, Yaw 270", 270, 0, 270),
    43: ("Pitch 90, Yaw 180", 0, 90, 180),
    44: ("Pitch 9, Yaw 180", 0, 9, 180),
    45: ("Pitch 45", 0, 45, 0),
    46: ("Roll 270, Yaw 225", 270, 0, 225),
    47: ("Roll 270, Yaw 315", 270, 0, 315),
}

#: Rotations whose distances to a matrix differ by less than this (degrees) are equally near.
TIE_DEG = 1e-9
#: Rotations a nearest match does not pick, only taken when asked for by number: the odd ones (a board-specific
#: tilt), and PX4's 42-47, which firmware older than them resets to none (42 and 43 repeat 36 and 29).
_SPECIAL = {"ardupilot": {38}, "px4": {38, 42, 43, 44, 45, 46, 47}}


def euler_matrix(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """``Rz(yaw) · Ry(pitch) · Rx(roll)`` (3, 3), the matrix both autopilots build from a rotation's angles."""
    return Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


def table(name: str) -> dict[int, tuple[str, float, float, float]]:
    """The rotation table of ``"ardupilot"`` or ``"px4"``."""
    return {"ardupilot": ARDUPILOT, "px4": PX4}[name]


def rotation_matrix(name: str, value: int) -> np.ndarray:
    """The matrix (3, 3) of rotation ``value`` of table ``name`` (v_body = R · v_sensor)."""
    _, roll, pitch, yaw = table(name)[value]
    return euler_matrix(roll, pitch, yaw)


def angle_deg(rotation: np.ndarray) -> float:
    """The angle (degrees, 0-180) of a rotation matrix, from both its cosine (the trace) and its sine (the
    skew part), so that a rotation of a few ulps is not read as 1e-6° (``arccos`` near 1)."""
    r = np.asarray(rotation, dtype=float)
    sine = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    cosine = 0.5 * (np.trace(r) - 1.0)
    return float(np.degrees(np.arctan2(sine, cosine)))


@dataclass(frozen=True)
class Split:
    """``W = remainder · standard · shape``: ``shape`` symmetric positive definite (3, 3), ``standard`` the
    nearest rotation of a table (its ``value`` and ``name``, or a signed permutation written ``x=+y,...``),
    ``remainder`` the rotation left over and its ``remainder_deg``. ``mirror`` when W reverses handedness."""

    shape: np.ndarray
    standard: np.ndarray
    value: int | None
    name: str
    remainder: np.ndarray
    remainder_deg: float
    mirror: bool


def polar(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``W = Q · S``: Q orthogonal (det ±1), S symmetric positive definite."""
    shape = symmetric_calibration(matrix)
    return np.asarray(matrix) @ np.linalg.inv(shape), shape


def split_table(matrix: np.ndarray, name: str, value: int | None = None) -> Split:
    """Split ``matrix`` with the rotation of table ``name`` nearest to its rotation part (or ``value``).

    A mirror (det W < 0) cannot be a rotation: ``mirror`` is True and the caller refuses.
    """
    q, shape = polar(matrix)
    mirror = bool(np.linalg.det(q) < 0)
    candidates = [value] if value is not None else [v for v in table(name) if v not in _SPECIAL[name]]
    angles = {v: angle_deg(q @ rotation_matrix(name, v).T) for v in candidates}
    # the lowest value among the nearest: some entries are the same matrix (ArduPilot's 10 and 27)
    best = next(v for v in candidates if angles[v] <= min(angles.values()) + TIE_DEG)
    standard = rotation_matrix(name, best)
    remainder = q @ standard.T
    return Split(shape, standard, best, table(name)[best][0], remainder, angle_deg(remainder), mirror)


def split_mounted(
    matrix: np.ndarray, name: str, orient: int | None, target: str, parameter: str
) -> tuple[np.ndarray, Split]:
    """The mounting matrix (3, 3) of the board's rotation ``orient`` (a value of table ``name``; None: the
    identity), as an autopilot (``target``, e.g. "PX4") applies it, and :func:`split_table` of ``matrix``
    after it. Raises :class:`InputError` for a value not in the table (named by its ``parameter``) and for a
    mirrored matrix, which no rotation is."""
    from ironcal.errors import InputError

    if orient is not None and orient not in table(name):
        raise InputError(
            f"{orient} is not a {target} rotation ({parameter})",
            where="--orient",
            hint=f"use one of {', '.join(map(str, table(name)))}",
        )
    mount = np.eye(3) if orient is None else rotation_matrix(name, orient)
    split = split_table(mount @ matrix, name)
    if split.mirror:
        raise InputError(
            f"the calibration mirrors an axis (its matrix has a negative determinant): no {target} rotation can",
            where="--to",
            hint="export a calibration fitted without a mirrored --axes map; fix the sign where the sensor is read",
        )
    return mount, split


def split_axes(matrix: np.ndarray) -> Split:
    """Split ``matrix`` with the signed permutation (an axis map, mirrors included) nearest to its rotation
    part: what a target that applies its own axis alignment, or none, leaves to the board."""
    q, shape = polar(matrix)
    perms = signed_permutations()
    best = perms[int(np.argmax([np.trace(q @ p.T) for p in perms]))]
    remainder = q @ best.T
    return Split(shape, best, None, format_axis_map(best), remainder, angle_deg(remainder), bool(np.linalg.det(q) < 0))
