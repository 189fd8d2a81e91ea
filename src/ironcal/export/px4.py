"""PX4: a QGroundControl parameter file (``.params``), one line ``vehicle_id component_id name value type``.

The convention (``src/lib/sensor_calibration/Magnetometer.hpp``, ``Correct``): the raw field in gauss, in the
sensor's axes, is corrected as ``R · (S · ((raw + power · COMP) − OFF))`` with S symmetric (``set_scale``,
``set_offdiagonal``: diagonal ``CAL_MAGn_XSCALE/YSCALE/ZSCALE``, ``S[0,1] = XODIAG``, ``S[0,2] = YODIAG``,
``S[1,2] = ZODIAG``) and R the rotation ``CAL_MAGn_ROT`` (``src/lib/conversion/rotation.h``; -1 for an
internal magnetometer, which follows the board rotation). Parameters: ``sensor_params_mag0.c`` ...;
compensation type ``CAL_MAG_COMP_TYP`` (1 throttle, 2 current of battery 0, COMP in G or G/kA).
QGroundControl's file: ``#`` comments, then TAB-separated lines, type 9 = float, 6 = int32 (MAVLink
``MAV_PARAM_TYPE``).

With ironcal's ``W (v − c)`` split as ``W = Δ · R · S``: ``OFF = c``, S as above, ``ROT = R``; Δ is dropped.

``Magnetometer::set_offset``, ``set_scale`` and ``set_offdiagonal`` take a triple only when it differs from the
one held by a vector longer than 0.01 (``longerThan(0.01f)``). At boot the held values are ``Reset``'s (0, 1, 0),
so a triple that close to its default is never applied: reported and priced (:func:`held_at_boot`).
"""

import numpy as np

from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.export import rotations
from ironcal.export.common import (
    Exported,
    Loss,
    Options,
    converted,
    frame_text,
    header_lines,
    motor_compensation,
    number,
    require_float32,
)
from ironcal.export.cost import heading_cost
from ironcal.export.importing import ImportOptions, imported, parse_float

NAME = "px4"
INSTANCES = (0, 1, 2, 3)
TYPE_FLOAT, TYPE_INT32 = 9, 6
#: Assumed field when importing (PX4 stores none), gauss.
NOMINAL_FIELD_G = 0.5
#: Board parameters the correction uses (``Utilities.cpp``): the rotation of an internal magnetometer, and the
#: level adjustment (degrees, roll pitch yaw) of every one.
BOARD_PARAMS = ("SENS_BOARD_ROT", "SENS_BOARD_X_OFF", "SENS_BOARD_Y_OFF", "SENS_BOARD_Z_OFF")
#: ``Magnetometer::set_*``: a parameter triple is taken only when it differs from the held one by more than this.
CHANGE_MIN = 0.01
#: The triples ``Magnetometer::Reset`` holds before the parameters are read: offset, scale, off-diagonal.
BOOT_DEFAULTS = {"OFF": 0.0, "SCALE": 1.0, "ODIAG": 0.0}


def _instance(value: int | None) -> int:
    instance = 0 if value is None else value
    if instance not in INSTANCES:
        raise InputError(
            f"PX4 has magnetometer calibrations 0 to 3, not {instance}",
            where="--instance",
            hint="the n of CAL_MAGn_*",
        )
    return instance


def write(cal: Calibration, opts: Options) -> Exported:
    """The ``.params`` text for ``cal`` (gauss, calibration slot ``opts.instance``, default 0)."""
    i = _instance(opts.instance)
    p = f"CAL_MAG{i}_"
    c = converted(cal, "G", "G", opts, "PX4")
    mount, split = rotations.split_mounted(c.matrix, NAME, opts.orient, "PX4", "CAL_MAGn_ROT")
    s = split.shape
    assert split.value is not None  # split_table always picks an entry of the table
    values: dict[str, float | int] = {
        p + "XOFF": c.offset[0],
        p + "YOFF": c.offset[1],
        p + "ZOFF": c.offset[2],
        p + "XSCALE": s[0, 0],
        p + "YSCALE": s[1, 1],
        p + "ZSCALE": s[2, 2],
        p + "XODIAG": s[0, 1],
        p + "YODIAG": s[0, 2],
        p + "ZODIAG": s[1, 2],
        p + "ROT": split.value,
    }
    motor = motor_compensation(cal, opts.source)
    if motor is not None:
        kind, k = motor
        # k is added after the matrix in the output axes; PX4 adds COMP before S in the sensor axes, per kA
        comp = np.linalg.solve(s, split.standard.T @ (mount @ k * c.m_out)) * (1.0 if kind == "throttle" else 1000.0)
        values.update(
            {
                p + "XCOMP": comp[0],
                p + "YCOMP": comp[1],
                p + "ZCOMP": comp[2],
                "CAL_MAG_COMP_TYP": 1 if kind == "throttle" else 2,
            }
        )
    require_float32(values, "PX4")
    if np.any(np.diag(s) <= 0):
        raise InputError(
            "a PX4 scale factor would not be positive (PX4 ignores it)",
            where="--to",
            hint="the calibration's matrix is far from a compass calibration",
        )
    exported = Exported(NAME, "", values=values)
    held, ignored = held_at_boot(values, i)
    for group, length in ignored:
        exported.lost.append(
            Loss(
                "not taken",
                f"{p}X{group}..Z{group} differ from PX4's defaults by {length:.2g} only: Magnetometer::set_* "
                f"takes a change longer than {CHANGE_MIN}, so PX4 keeps its defaults after a reboot",
            )
        )
    exported.notes.append(
        f"{p}ROT = {split.value} ({split.name}) is used for an external magnetometer; PX4 sets an internal one to -1 "
        "(it follows SENS_BOARD_ROT), and the calibration must then be in the board's axes"
    )
    exported.notes.append(f"load into the slot whose {p}ID is your magnetometer's device id (not changed here)")
    exported.notes.append(
        f"reboot after loading: {p}ROT needs it, and a running PX4 takes a triple only when it changes by more "
        f"than {CHANGE_MIN} from the one it holds"
    )
    if split.remainder_deg > 1e-6:
        exported.lost.append(
            Loss(
                "rotation",
                f"{split.remainder_deg:.3f}° of rotation dropped: PX4's scale matrix is symmetric and "
                f"its nearest standard rotation is {split.name} ({split.value})",
            )
        )
    if exported.lost:
        exported.heading = heading_cost(
            c.offset, c.matrix, lambda raw: correct(held, i, raw), cal, opts, c.field_norm, mount, c.m_in
        )
    exported.content = _text(cal, opts, values)
    return exported


def held_at_boot(values: dict, instance: int) -> tuple[dict, list[tuple[str, float]]]:
    """The parameters as PX4 holds them after a reboot, and the triples (``"OFF"``, ``"SCALE"``, ``"ODIAG"``,
    with the length of their change) it leaves at ``Reset``'s defaults because the change is not longer than
    :data:`CHANGE_MIN` (float32, as PX4 compares)."""
    p = f"CAL_MAG{instance}_"
    held, ignored = dict(values), []
    for group, default in BOOT_DEFAULTS.items():
        names = [p + a + group for a in "XYZ"]
        change = np.array([values[n] for n in names], dtype=np.float32) - np.float32(default)
        length = float(np.linalg.norm(change))
        if not length > CHANGE_MIN:
            held.update(dict.fromkeys(names, default))
            ignored.append((group, length))
    return held, ignored


def correct(values: dict, instance: int, raw_G: np.ndarray) -> np.ndarray:
    """PX4's correction of raw readings (N, 3) gauss, sensor axes, with the parameters ``values`` (power
    compensation left out): ``R · S · (raw − OFF)``."""
    p = f"CAL_MAG{instance}_"
    off = np.array([values[p + a + "OFF"] for a in "XYZ"])
    d = [values[p + a + "SCALE"] for a in "XYZ"]
    o = [values[p + a + "ODIAG"] for a in "XYZ"]
    s = np.array([[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]])
    rot = int(values.get(p + "ROT", 0))
    r = np.eye(3) if rot < 0 else rotations.rotation_matrix(NAME, rot)
    return (np.asarray(raw_G, dtype=float) - off) @ s.T @ r.T


def _text(cal: Calibration, opts: Options, values: dict) -> str:
    head = header_lines(
        cal, "PX4 (QGroundControl parameter file)", "gauss, sensor axes", "gauss, body frame", frame_text(cal), opts
    )
    head.append("correction (sensor_calibration/Magnetometer.hpp Correct): R(ROT) * S * (raw - OFF)")
    lines = [f"# {h}" for h in head] + ["#", "# Vehicle-Id Component-Id Name Value Type"]
    for name, value in values.items():
        if name.endswith("ROT") or name == "CAL_MAG_COMP_TYP":
            lines.append(f"1\t1\t{name}\t{int(value)}\t{TYPE_INT32}")
        else:
            lines.append(f"1\t1\t{name}\t{number(value)}\t{TYPE_FLOAT}")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ import


def parse_params(text: str, where: str) -> dict[str, str]:
    """A QGroundControl ``.params`` file (TAB or space separated, ``#`` comments) into name -> value text."""
    params = {}
    for i, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        fields = body.split()
        if len(fields) != 5:
            raise InputError(
                f"not a 'vehicle component name value type' line: {line.strip()[:60]!r}",
                where=f"{where}:{i}",
                hint="give a .params file saved by QGroundControl",
            )
        params[fields[2]] = fields[3]
    return params


def read(data: bytes, opts: ImportOptions) -> Calibration:
    """An ironcal calibration from the CAL_MAGn_* parameters (gauss): offset ``OFF``, matrix ``L · R · S``, as PX4
    holds them after a reboot (a triple too close to its default is not taken: :func:`held_at_boot`); R is
    ``CAL_MAGn_ROT``, or ``SENS_BOARD_ROT`` for an internal magnetometer (ROT -1), L the level adjustment
    ``SENS_BOARD_X/Y/Z_OFF`` (each when the file has it)."""
    i = _instance(opts.instance)
    p = f"CAL_MAG{i}_"
    params = parse_params(data.decode("utf-8", "replace"), opts.source)
    missing = [p + a + "OFF" for a in "XYZ" if p + a + "OFF" not in params]
    if missing:
        raise InputError(f"no {', '.join(missing)} in the file", where=opts.source, hint="is --instance right (0-3)?")
    values = {
        k: parse_float(v, k, opts.source) for k, v in params.items() if k.startswith("CAL_MAG") or k in BOARD_PARAMS
    }
    for a in "XYZ":
        values.setdefault(p + a + "SCALE", 1.0)
        values.setdefault(p + a + "ODIAG", 0.0)
    rot = int(values.get(p + "ROT", -1))
    # ParametersUpdate: an internal magnetometer (ROT -1) follows SENS_BOARD_ROT; both take the level adjustment
    by, used = (p + "ROT", rot) if rot >= 0 else ("SENS_BOARD_ROT", int(values.get("SENS_BOARD_ROT", -1)))
    if used >= 0 and used not in rotations.PX4:
        raise InputError(
            f"{by} = {used} is not a rotation ironcal knows",
            where=opts.source,
            hint=f"valid values: -1 to {max(rotations.PX4)}",
        )
    values[p + "ROT"] = used
    held, ignored = held_at_boot(values, i)
    zero = correct(held, i, np.zeros((1, 3)))[0]
    level = rotations.euler_matrix(*(values.get(f"SENS_BOARD_{a}_OFF", 0.0) for a in "XYZ"))
    matrix = level @ (correct(held, i, np.eye(3)) - zero).T
    offset = -np.linalg.solve(matrix, level @ zero)
    if rot >= 0:
        frame = f"PX4 body frame (after {p}ROT = {rot})"
    elif used >= 0:
        frame = f"PX4 body frame (internal magnetometer: SENS_BOARD_ROT = {used})"
    else:
        frame = "the board's axes (internal magnetometer, CAL_MAGn_ROT = -1; no SENS_BOARD_ROT in the file)"
    extra = {"instance": i, **({"not_taken": [f"{p}X{g}..Z{g}" for g, _ in ignored]} if ignored else {})}
    motor = _motor_compensation(values, p, matrix)
    if motor is not None:
        extra["motor_compensation"] = motor
    return imported(
        NAME,
        offset,
        matrix,
        "G",
        NOMINAL_FIELD_G,
        "assumed: PX4 stores no field magnitude",
        opts,
        frame,
        extra,
    )


def _motor_compensation(values: dict, p: str, matrix: np.ndarray) -> dict | None:
    """``CAL_MAGn_COMP`` as ironcal's ``k`` (added after the matrix): ``R · S · COMP``, per A for current (PX4's
    power is the current in kA), or None when ``CAL_MAG_COMP_TYP`` is 0 or absent or COMP is zero."""
    kind = {1: "throttle", 2: "current", 3: "current"}.get(int(values.get("CAL_MAG_COMP_TYP", 0)))
    comp = np.array([values.get(p + a + "COMP", 0.0) for a in "XYZ"])
    if kind is None or not np.any(comp):
        return None
    k = matrix @ comp * (1.0 if kind == "throttle" else 1e-3)
    return {"type": kind, "coefficients": [float(v) for v in k]}
