"""ArduPilot (AP_Compass): a ``.param`` file ``NAME,VALUE`` for Mission Planner or MAVProxy ``param load``.

The convention (``libraries/AP_Compass/AP_Compass_Backend.cpp``): the driver's field, in mGauss, is rotated
into the body frame (``rotate_field``: ``COMPASS_ORIENTn`` for an external compass), then ``correct_field``
does ``m += OFS; m *= SCALE (when 1/1.5 <= SCALE <= 1.5); m = M · m`` with
``M = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]]``, then adds ``MOT · x``
(throttle 0..1 or current in A, ``COMPASS_MOTCT`` 1 or 2). Parameter names are those of
``libraries/AP_Compass/AP_Compass.cpp`` (``var_info``): instance 1 ``COMPASS_OFS_X``, 2 ``COMPASS_OFS2_X``,
3 ``COMPASS_OFS3_X``, likewise ``DIA``, ``ODI``, ``MOT``, ``SCALE``, ``ORIENT``.

With ironcal's ``W (v − c)`` split as ``W = Δ · R · S`` (R the nearest ArduPilot rotation, S symmetric):
``COMPASS_ORIENT = R``, ``OFS = −R · c``, ``M = R · S · Rᵀ``, ``SCALE = 1``; Δ is dropped and reported.
"""

import re

import numpy as np

from ironcal.calibration import Calibration
from ironcal.errors import InputError
from ironcal.export import rotations
from ironcal.export.common import (
    Exported,
    Loss,
    Options,
    check_ranges,
    converted,
    frame_text,
    header_lines,
    motor_compensation,
    number,
    require_float32,
)
from ironcal.export.cost import heading_cost
from ironcal.export.importing import ImportOptions, imported, parse_float

NAME = "ardupilot"
INSTANCES = (1, 2, 3)
#: ``COMPASS_OFFS_MAX`` default (``AP_COMPASS_OFFSETS_MAX_DEFAULT``): the arming check refuses a longer OFS.
OFFSETS_MAX_MG = 1800.0
#: ``Compass::configured``: offsets shorter than this (``is_zero``, FLT_EPSILON) mean "not calibrated", mGauss.
ZERO_OFFSETS_MG = float(np.finfo(np.float32).eps)
#: ``CompassCalibrator::fit_acceptable``: the ranges ArduPilot's own calibration accepts.
DIAG_RANGE = (0.2, 5.0)
OFFDIAG_MAX = 1.0
#: ``AP_ARMING_COMPASS_MAGFIELD_MIN/MAX`` (AP_Arming.cpp): the field length arming accepts, mGauss.
FIELD_RANGE_MG = (185.0, 875.0)
#: ``COMPASS_MOT_X`` ``@Range`` (mGauss/A or mGauss at full throttle).
MOT_MAX = 1000.0
#: ``COMPASS_MAX_SCALE_FACTOR``: a SCALE outside [1/1.5, 1.5] is ignored (``Compass::have_scale_factor``).
SCALE_MAX = 1.5
#: The board's rotation, which an internal compass follows instead of COMPASS_ORIENTn (``rotate_field``).
BOARD_ORIENT = "AHRS_ORIENTATION"
#: ArduPilot's nominal field, mGauss (``AP_ARMING_COMPASS_MAGFIELD_EXPECTED``), used when importing.
NOMINAL_FIELD_MG = 530.0


def names(instance: int) -> dict[str, str]:
    """Parameter name prefixes of compass ``instance`` (1-3)."""
    s = "" if instance == 1 else str(instance)
    return {
        "OFS": f"COMPASS_OFS{s}",
        "DIA": f"COMPASS_DIA{s}",
        "ODI": f"COMPASS_ODI{s}",
        "MOT": f"COMPASS_MOT{s}",
        "SCALE": f"COMPASS_SCALE{s}",
        "ORIENT": f"COMPASS_ORIENT{s}",
    }


def _instance(value: int | None) -> int:
    instance = 1 if value is None else value
    if instance not in INSTANCES:
        raise InputError(
            f"ArduPilot has compass instances 1, 2 and 3, not {instance}",
            where="--instance",
            hint="1 is COMPASS_OFS_*, 2 COMPASS_OFS2_*, 3 COMPASS_OFS3_*",
        )
    return instance


def write(cal: Calibration, opts: Options) -> Exported:
    """The ``.param`` text for ``cal``; refuses a mirrored frame and (without ``ignore_ranges``) values outside
    ArduPilot's accepted ranges."""
    instance = _instance(opts.instance)
    n = names(instance)
    c = converted(cal, "mG", "mG", opts, "ArduPilot")
    mount, split = rotations.split_mounted(c.matrix, NAME, opts.orient, "ArduPilot", "COMPASS_ORIENT")
    r = split.standard
    m = r @ split.shape @ r.T
    ofs = -r @ c.offset
    values = {
        f"{n['OFS']}_X": ofs[0],
        f"{n['OFS']}_Y": ofs[1],
        f"{n['OFS']}_Z": ofs[2],
        f"{n['DIA']}_X": m[0, 0],
        f"{n['DIA']}_Y": m[1, 1],
        f"{n['DIA']}_Z": m[2, 2],
        f"{n['ODI']}_X": m[0, 1],
        f"{n['ODI']}_Y": m[0, 2],
        f"{n['ODI']}_Z": m[1, 2],
        n["SCALE"]: 1.0,
        n["ORIENT"]: split.value,
    }
    motor = motor_compensation(cal, opts.source)
    if motor is not None:
        kind, k = motor
        mot = mount @ k * c.m_out
        values.update(
            {
                "COMPASS_MOTCT": 1 if kind == "throttle" else 2,
                f"{n['MOT']}_X": mot[0],
                f"{n['MOT']}_Y": mot[1],
                f"{n['MOT']}_Z": mot[2],
            }
        )
    require_float32(values, "ArduPilot")
    exported = Exported(NAME, "", values=values)
    check_ranges(_range_problems(values, n, c.field_norm), "ArduPilot", opts, exported)
    exported.notes.append(
        f"{n['ORIENT']} = {split.value} ({split.name}) applies to an external compass ({_extern(instance)} = 1); "
        "an internal one follows AHRS_ORIENTATION, and the calibration must then be in the board's axes"
    )
    exported.notes.append(
        f"load into the instance whose {_dev_id(instance)} is your compass's device id (ArduPilot orders its "
        "instances by COMPASS_PRIOn_ID at boot and keeps each calibration with its device id)"
    )
    if opts.orient is None and split.value == 0:
        exported.notes.append("give --orient N when the compass is mounted rotated relative to the calibration's axes")
    if split.remainder_deg > 1e-6:
        exported.lost.append(
            Loss(
                "rotation",
                f"{split.remainder_deg:.3f}° of rotation dropped: ArduPilot's matrix is symmetric and "
                f"its nearest standard rotation is {split.name} ({split.value})",
            )
        )
        exported.heading = heading_cost(
            c.offset, c.matrix, lambda raw: correct(values, instance, raw), cal, opts, c.field_norm, mount, c.m_in
        )
    exported.content = _text(cal, opts, values, instance)
    return exported


def _dev_id(instance: int) -> str:
    return "COMPASS_DEV_ID" if instance == 1 else f"COMPASS_DEV_ID{instance}"


def _extern(instance: int) -> str:
    return "COMPASS_EXTERNAL" if instance == 1 else f"COMPASS_EXTERN{instance}"


def _range_problems(values: dict, n: dict, norm: float) -> list[str]:
    problems = []
    ofs = np.array([values[f"{n['OFS']}_{a}"] for a in "XYZ"])
    if not np.linalg.norm(ofs) >= ZERO_OFFSETS_MG:
        problems.append("OFS = 0: ArduPilot takes a compass with zero offsets as not calibrated (Compass::configured)")
    if np.linalg.norm(ofs) > OFFSETS_MAX_MG:
        problems.append(f"|OFS| = {np.linalg.norm(ofs):.0f} mGauss > COMPASS_OFFS_MAX default {OFFSETS_MAX_MG:.0f}")
    for a in "XYZ":
        d, o = values[f"{n['DIA']}_{a}"], values[f"{n['ODI']}_{a}"]
        if not DIAG_RANGE[0] < d < DIAG_RANGE[1]:
            problems.append(f"{n['DIA']}_{a} = {d:.4g} outside {DIAG_RANGE[0]}..{DIAG_RANGE[1]}")
        if abs(o) >= OFFDIAG_MAX:
            problems.append(f"{n['ODI']}_{a} = {o:.4g} outside ±{OFFDIAG_MAX}")
        mot = values.get(f"{n['MOT']}_{a}")
        if mot is not None and abs(mot) > MOT_MAX:
            problems.append(f"{n['MOT']}_{a} = {mot:.4g} outside ±{MOT_MAX:.0f}")
    if not FIELD_RANGE_MG[0] <= norm <= FIELD_RANGE_MG[1]:
        problems.append(
            f"calibrated field {norm:.0f} mGauss outside the arming check's {FIELD_RANGE_MG[0]:.0f}..{FIELD_RANGE_MG[1]:.0f}"
        )
    return problems


def correct(values: dict, instance: int, raw_mG: np.ndarray) -> np.ndarray:
    """ArduPilot's correction of raw compass readings (N, 3) mGauss with the parameters ``values`` (motor
    compensation left out): rotate by ORIENT, add OFS, scale by SCALE when valid, multiply by M."""
    n = names(instance)
    r = rotations.rotation_matrix(NAME, int(values.get(n["ORIENT"], 0)))
    ofs = np.array([values[f"{n['OFS']}_{a}"] for a in "XYZ"])
    d = [values[f"{n['DIA']}_{a}"] for a in "XYZ"]
    o = [values[f"{n['ODI']}_{a}"] for a in "XYZ"]
    if not any(d):
        d = [1.0, 1.0, 1.0]
    m = np.array([[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]])
    scale = float(values.get(n["SCALE"], 0.0))
    scale = scale if 1 / SCALE_MAX <= scale <= SCALE_MAX else 1.0
    return (np.asarray(raw_mG, dtype=float) @ r.T + ofs) * scale @ m.T


def _text(cal: Calibration, opts: Options, values: dict, instance: int) -> str:
    head = header_lines(
        cal,
        f"ArduPilot (AP_Compass), compass instance {instance}",
        "mGauss, compass axes before COMPASS_ORIENT",
        "mGauss, vehicle body frame",
        frame_text(cal),
        opts,
    )
    head.append("correction (AP_Compass_Backend::correct_field): m = M * SCALE * (rotate(m_raw, ORIENT) + OFS)")
    lines = [f"# {h}" for h in head]
    for name, value in values.items():
        text = str(int(value)) if name.endswith(("ORIENT", "ORIENT2", "ORIENT3", "MOTCT")) else number(value)
        lines.append(f"{name},{text}")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ import

_LINE = re.compile(r"^\s*([A-Z][A-Z0-9_]*)\s*[,\s]\s*(\S+)\s*$")


def parse_params(text: str, where: str) -> dict[str, str]:
    """``NAME,VALUE`` or ``NAME VALUE`` lines (``#`` comments) into a dict; refuses other lines."""
    params = {}
    for i, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        match = _LINE.match(body)
        if not match:
            raise InputError(
                f"not a NAME,VALUE line: {line.strip()[:60]!r}",
                where=f"{where}:{i}",
                hint="give a .param file saved by Mission Planner or MAVProxy",
            )
        params[match[1]] = match[2]
    return params


def read(data: bytes, opts: ImportOptions) -> Calibration:
    """An ironcal calibration from a ``.param`` file's COMPASS_* parameters of ``opts.instance``.

    ``calibrated = SCALE · M · R · (raw + Rᵀ · OFS)``: offset ``−Rᵀ · OFS``, matrix ``SCALE · M · R``, mGauss,
    in the body frame after R: ``COMPASS_ORIENTn``, or ``AHRS_ORIENTATION`` when ``COMPASS_EXTERNAL``/``EXTERNn``
    says the compass is internal (0); a missing rotation is 0.
    """
    instance = _instance(opts.instance)
    n = names(instance)
    params = parse_params(data.decode("utf-8", "replace"), opts.source)
    needed = [f"{n['OFS']}_{a}" for a in "XYZ"]
    missing = [k for k in needed if k not in params]
    if missing:
        raise InputError(
            f"no {', '.join(missing)} in the file", where=opts.source, hint="is --instance right (1, 2 or 3)?"
        )
    values = {
        k: parse_float(v, k, opts.source) for k, v in params.items() if k.startswith("COMPASS_") or k == BOARD_ORIENT
    }
    # rotate_field: an external compass is turned by COMPASS_ORIENTn, an internal one by AHRS_ORIENTATION
    internal = int(values.get(_extern(instance), 1)) == 0
    by = BOARD_ORIENT if internal else n["ORIENT"]
    orient = int(values.get(by, 0))
    if orient not in rotations.ARDUPILOT:
        raise InputError(
            f"{by} = {orient} is not a standard rotation ironcal knows",
            where=opts.source,
            hint=f"custom rotations (100-102) are not imported: set a standard {by}",
        )
    values[n["ORIENT"]] = orient
    for key in ("DIA", "ODI"):
        for a in "XYZ":
            values.setdefault(f"{n[key]}_{a}", 1.0 if key == "DIA" else 0.0)
    # the correction is affine in raw: read its offset and matrix off it
    zero = correct(values, instance, np.zeros((1, 3)))[0]
    w = correct(values, instance, np.eye(3)) - zero
    matrix = w.T
    offset = -np.linalg.solve(matrix, zero)
    extra: dict[str, object] = {"instance": instance}
    mot = [values.get(f"{n['MOT']}_{a}") for a in "XYZ"]
    motct = int(values.get("COMPASS_MOTCT", 0))
    if motct in (1, 2) and all(v is not None for v in mot) and any(mot):
        extra["motor_compensation"] = {"type": "throttle" if motct == 1 else "current", "coefficients": mot}
    return imported(
        NAME,
        offset,
        matrix,
        "mG",
        NOMINAL_FIELD_MG,
        "assumed: ArduPilot stores no field magnitude; 530 mGauss is its nominal (AP_ARMING_COMPASS_MAGFIELD_EXPECTED)",
        opts,
        f"ArduPilot body frame (after {by} = {orient}"
        + (f", {_extern(instance)} = 0: an internal compass, {n['ORIENT']} unused)" if internal else ")"),
        extra,
    )
