"""Autopilot conventions: the standard sensor rotations and the calibration each autopilot applies.

Rotations (both autopilots and MAVLink's MAV_SENSOR_ORIENTATION share 0–40): each is R = Rz(yaw) Ry(pitch)
Rx(roll) (roll applied first), taking a vector in the sensor's axes into the board's (ArduPilot
``libraries/AP_Math/rotations.h`` and ``vector3.cpp`` rotate(); PX4 ``src/lib/conversion/rotation.h``
``rot_lookup`` and ``get_rot_matrix``, Euler 3-2-1). ArduPilot 38 is the exact quaternion of its
``ROTATION_ROLL_90_PITCH_68_YAW_293`` (``quaternion.cpp``); PX4 approximates it with whole degrees.
Above 40 the two lists differ: ArduPilot 41 is PITCH_7, PX4 41–47 are its own.

Corrections (raw sample v in the sensor's axes, corrected field b in the vehicle's):

* PX4 (``src/lib/sensor_calibration/Magnetometer.hpp`` Correct()): b = R (S ((v + P·COMP) − OFF)),
  S symmetric with CAL_MAGn_{X,Y,Z}SCALE on the diagonal and {X,Y,Z}ODIAG at (0,1), (0,2), (1,2);
  R = R_level · R(CAL_MAGn_ROT) for an external compass, R_level · R(SENS_BOARD_ROT) for an internal
  one (ROT = −1), R_level from SENS_BOARD_{X,Y,Z}_OFF (deg, roll-pitch-yaw); P is the battery
  current in kA (CAL_MAG_COMP_TYP 2) or the throttle (1); gauss.
* ArduPilot (``libraries/AP_Compass/AP_Compass_Backend.cpp``): the raw field is first rotated
  (rotate_field: COMPASS_ORIENTn for an external compass, AHRS_ORIENT for an internal one), then
  correct_field: m += OFS; m *= SCALE (when 1/1.5 ≤ SCALE ≤ 1.5); m = M m with
  M = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]]; m += MOT·(throttle or
  current). Before 4.0 the motor term came before the matrix (m += OFS; m += MOT·x; m = M m) and
  there was no SCALE. mGauss.

Both become one :class:`AppliedCalibration` b = W (v − c) + k x in the units of v.
"""

from dataclasses import dataclass, field

import numpy as np

#: (roll, pitch, yaw) degrees of the rotations shared by ArduPilot, PX4 and MAVLink (0–40).
_COMMON = [
    (0, 0, 0), (0, 0, 45), (0, 0, 90), (0, 0, 135), (0, 0, 180), (0, 0, 225), (0, 0, 270), (0, 0, 315),
    (180, 0, 0), (180, 0, 45), (180, 0, 90), (180, 0, 135), (0, 180, 0), (180, 0, 225), (180, 0, 270),
    (180, 0, 315), (90, 0, 0), (90, 0, 45), (90, 0, 90), (90, 0, 135), (270, 0, 0), (270, 0, 45),
    (270, 0, 90), (270, 0, 135), (0, 90, 0), (0, 270, 0), (0, 180, 90), (0, 180, 270), (90, 90, 0),
    (180, 90, 0), (270, 90, 0), (90, 180, 0), (270, 180, 0), (90, 270, 0), (180, 270, 0), (270, 270, 0),
    (90, 180, 90), (90, 0, 270), (90, 68, 293), (0, 315, 0), (90, 315, 0),
]  # fmt: skip
_NAMES = [
    "NONE", "YAW_45", "YAW_90", "YAW_135", "YAW_180", "YAW_225", "YAW_270", "YAW_315", "ROLL_180",
    "ROLL_180_YAW_45", "ROLL_180_YAW_90", "ROLL_180_YAW_135", "PITCH_180", "ROLL_180_YAW_225",
    "ROLL_180_YAW_270", "ROLL_180_YAW_315", "ROLL_90", "ROLL_90_YAW_45", "ROLL_90_YAW_90", "ROLL_90_YAW_135",
    "ROLL_270", "ROLL_270_YAW_45", "ROLL_270_YAW_90", "ROLL_270_YAW_135", "PITCH_90", "PITCH_270",
    "PITCH_180_YAW_90", "PITCH_180_YAW_270", "ROLL_90_PITCH_90", "ROLL_180_PITCH_90", "ROLL_270_PITCH_90",
    "ROLL_90_PITCH_180", "ROLL_270_PITCH_180", "ROLL_90_PITCH_270", "ROLL_180_PITCH_270", "ROLL_270_PITCH_270",
    "ROLL_90_PITCH_180_YAW_90", "ROLL_90_YAW_270", "ROLL_90_PITCH_68_YAW_293", "PITCH_315", "ROLL_90_PITCH_315",
]  # fmt: skip
_PX4_EXTRA = {
    41: ("ROLL_270_YAW_180", (270, 0, 180)),
    42: ("ROLL_270_YAW_270", (270, 0, 270)),
    43: ("PITCH_90_YAW_180", (0, 90, 180)),
    44: ("PITCH_9_YAW_180", (0, 9, 180)),
    45: ("PITCH_45", (0, 45, 0)),
    46: ("ROLL_270_YAW_225", (270, 0, 225)),
    47: ("ROLL_270_YAW_315", (270, 0, 315)),
}
#: ArduPilot's exact ROTATION_ROLL_90_PITCH_68_YAW_293 (quaternion.cpp from_rotation), scalar first.
_AP_38_QUAT = (0.26774500501681575, 0.7069880468895242, 0.012957683254962660, -0.6544559666536361)


def euler_matrix(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (3, 3)."""
    from scipy.spatial.transform import Rotation  # here, not at import: every recording read imports this module

    return Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


@dataclass(frozen=True)
class StandardRotation:
    """One entry of an autopilot's rotation list: ``code`` (the parameter value), ``name``, ``matrix``."""

    autopilot: str
    code: int
    name: str
    matrix: np.ndarray = field(repr=False)

    @property
    def parameter(self) -> str:
        return f"ROTATION_{self.name}" if self.autopilot == "ArduPilot" else f"CAL_MAG_ROT {self.code}"


def rotations(autopilot: str) -> list[StandardRotation]:
    """The standard rotations of ``autopilot`` ("ArduPilot" or "PX4")."""
    from scipy.spatial.transform import Rotation

    out = []
    for code, (name, rpy) in enumerate(zip(_NAMES, _COMMON)):
        if autopilot == "ArduPilot" and code == 38:
            q = _AP_38_QUAT
            matrix = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        else:
            matrix = euler_matrix(*rpy)
        out.append(StandardRotation(autopilot, code, name, matrix))
    if autopilot == "ArduPilot":
        out.append(StandardRotation(autopilot, 41, "PITCH_7", euler_matrix(0, 7, 0)))
    else:
        out += [StandardRotation(autopilot, c, n, euler_matrix(*rpy)) for c, (n, rpy) in _PX4_EXTRA.items()]
    return out


def rotation_matrix(autopilot: str, code: int) -> np.ndarray:
    """The matrix of rotation ``code`` of ``autopilot``; raises KeyError for an unknown code."""
    for r in rotations(autopilot):
        if r.code == int(code):
            return r.matrix
    raise KeyError(f"{autopilot} has no rotation {code}")


def nearest_rotation(matrix: np.ndarray, autopilot: str) -> tuple[StandardRotation, float, np.ndarray]:
    """The standard rotation nearest to ``matrix`` (3, 3), the angle between them (deg) and the
    remainder Q (3, 3) with matrix = Q · standard (a small rotation in the body's axes)."""
    from scipy.spatial.transform import Rotation

    best, best_angle = None, np.inf
    for r in rotations(autopilot):
        angle = np.degrees(Rotation.from_matrix(matrix @ r.matrix.T).magnitude())
        if angle < best_angle - 1e-9:
            best, best_angle = r, angle
    assert best is not None  # rotations() is never empty and every angle is below inf
    return best, float(best_angle), matrix @ best.matrix.T


@dataclass
class AppliedCalibration:
    """The calibration an autopilot applied: b = ``matrix`` (v − ``offset``) + ``motor`` x, with v the raw
    sample in the units and axes the reader gives, b in the same units, body axes; ``channel`` says
    what x is ("current" in A, "throttle" 0–1, or None); ``parameters`` the values it came from."""

    autopilot: str
    matrix: np.ndarray
    offset: np.ndarray
    motor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channel: str | None = None
    parameters: dict = field(default_factory=dict)
    rotation_code: int | None = None
    note: str = ""

    def apply(self, raw: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        b = (np.asarray(raw, dtype=float) - self.offset) @ self.matrix.T
        if self.channel is not None and x is not None:
            b = b + np.asarray(x, dtype=float)[:, None] * self.motor
        return b

    def invert(self, b: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        """Raw samples (N, 3) from corrected ones (N, 3): v = W⁻¹ (b − k x) + c."""
        b = np.asarray(b, dtype=float)
        if self.channel is not None and x is not None:
            b = b - np.asarray(x, dtype=float)[:, None] * self.motor
        return np.linalg.solve(self.matrix, b.T).T + self.offset

    def to_dict(self) -> dict:
        return {
            "autopilot": self.autopilot,
            "equation": "body = matrix (raw - offset) + motor * x",
            "matrix": self.matrix.tolist(),
            "offset": self.offset.tolist(),
            "motor": self.motor.tolist(),
            "motor_channel": self.channel,
            "rotation_code": self.rotation_code,
            "parameters": self.parameters,
            "note": self.note,
        }


def _get(params: dict, name: str, default: float) -> float:
    value = params.get(name)
    return float(value) if value is not None else default


def px4_calibration(params: dict, index: int, external: bool | None = None) -> AppliedCalibration:
    """PX4's CAL_MAG<index>_* as an :class:`AppliedCalibration` on gauss (see the module docstring)."""
    pre = f"CAL_MAG{index}_"
    offset = np.array([_get(params, pre + a + "OFF", 0.0) for a in "XYZ"])
    s = np.diag([_get(params, pre + a + "SCALE", 1.0) for a in "XYZ"])
    s[0, 1] = s[1, 0] = _get(params, pre + "XODIAG", 0.0)
    s[0, 2] = s[2, 0] = _get(params, pre + "YODIAG", 0.0)
    s[1, 2] = s[2, 1] = _get(params, pre + "ZODIAG", 0.0)
    rot = int(_get(params, pre + "ROT", -1))
    is_external = rot >= 0 if external is None else external
    code = rot if is_external else int(_get(params, "SENS_BOARD_ROT", 0))
    rotation_code: int | None = code
    try:
        r_mount = rotation_matrix("PX4", max(code, 0))
    except KeyError:
        r_mount, rotation_code = np.eye(3), None
    level = euler_matrix(*(_get(params, f"SENS_BOARD_{a}_OFF", 0.0) for a in "XYZ"))
    matrix = level @ r_mount @ s
    comp_type = int(_get(params, "CAL_MAG_COMP_TYP", 0))
    comp = np.array([_get(params, pre + a + "COMP", 0.0) for a in "XYZ"])
    channel, motor = None, np.zeros(3)
    if comp_type == 1:
        channel, motor = "throttle", matrix @ comp
    elif comp_type == 2:
        channel, motor = "current", matrix @ comp / 1000.0  # CAL_MAGn_xCOMP is in G/kA
    used = {
        k: v for k, v in params.items() if k.startswith(pre) or k.startswith("SENS_BOARD_") or k == "CAL_MAG_COMP_TYP"
    }
    return AppliedCalibration("PX4", matrix, offset, motor, channel, used, rotation_code, f"CAL_MAG{index}")


def ardupilot_calibration(params: dict, instance: int, new_order: bool = True) -> AppliedCalibration:
    """ArduPilot's COMPASS_* of compass ``instance`` (0-based) as an :class:`AppliedCalibration` on the
    raw field in the sensor's axes, mGauss; ``new_order`` (4.0 and later) puts the motor term after
    the matrix (see the module docstring)."""
    n = "" if instance == 0 else str(instance + 1)
    ofs = np.array([_get(params, f"COMPASS_OFS{n}_{a}", 0.0) for a in "XYZ"])
    dia = [_get(params, f"COMPASS_DIA{n}_{a}", 1.0) for a in "XYZ"]
    if all(d == 0.0 for d in dia):
        dia = [1.0, 1.0, 1.0]  # correct_field() treats all-zero diagonals as unset
    odi = [_get(params, f"COMPASS_ODI{n}_{a}", 0.0) for a in "XYZ"]
    m = np.array([[dia[0], odi[0], odi[1]], [odi[0], dia[1], odi[2]], [odi[1], odi[2], dia[2]]])
    scale = _get(params, f"COMPASS_SCALE{n}", 0.0)
    if new_order and 1 / 1.5 <= scale <= 1.5:
        m = m * scale
    external = _get(params, "COMPASS_EXTERNAL" if instance == 0 else f"COMPASS_EXTERN{instance + 1}", 0.0) > 0
    code = int(_get(params, f"COMPASS_ORIENT{n}", 0.0)) if external else int(_get(params, "AHRS_ORIENTATION", 0.0))
    rotation_code: int | None = code
    try:
        r_orient = rotation_matrix("ArduPilot", code)
    except KeyError:
        r_orient, rotation_code = np.eye(3), None
    mot = np.array([_get(params, f"COMPASS_MOT{n}_{a}", 0.0) for a in "XYZ"])
    motct = int(_get(params, "COMPASS_MOTCT", 0.0))
    channel = {1: "throttle", 2: "current"}.get(motct)
    motor = (mot if new_order else m @ mot) if channel else np.zeros(3)
    # b = M (R v + OFS) + k x = M R (v + Rᵀ OFS) + k x
    used = {k: v for k, v in params.items() if k.startswith("COMPASS_") or k == "AHRS_ORIENTATION"}
    return AppliedCalibration(
        "ArduPilot",
        m @ r_orient,
        -r_orient.T @ ofs,
        motor,
        channel,
        used,
        rotation_code,
        f"compass {instance + 1}" + ("" if new_order else " (motor compensation before the matrix, before 4.0)"),
    )
