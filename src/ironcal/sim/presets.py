"""Ready-made sensors: the seed paper's AK8963 and a random generator of realistic ones.

The local field default is the paper's Table 1 IGRF row for Rabat, north-east-down in uT
(F = 40.401 uT; ERRATA item 5: at 75 km altitude).
"""

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from ironcal.sim.ak8963 import AK8963
from ironcal.sim.constants import AK8963_NOISE_UT, DEFAULT_FIELD_NED_UT, IMU_AXES, PRESETS
from ironcal.sim.error_model import (
    ErrorModel,
    misalignment_from_angles,
    non_orthogonality_from_angles,
    soft_iron_from_terms,
)
from ironcal.sim.sensor import ImuModel, Sensor

#: Eq. (17): the paper's fitted U (upper triangular, 1/uT), w = U (v - c) on the unit sphere.
PAPER_U_PER_UT = ((0.0285, 0.0004, -0.0020), (0.0, 0.0325, -0.0031), (0.0, 0.0, 0.0304))
#: Eq. (18): the paper's fitted centre c, uT.
PAPER_C_UT = (-1.4028, 27.9710, -28.1013)


@dataclass(frozen=True)
class PaperComparison:
    """A calibration of the paper's simulated sensor beside the paper's eqs. (17)–(18) and the simulator's truth."""

    u_max_diff_per_uT: float  # max |U − U_paper|, 1/uT
    c_max_diff_uT: float  # max |c − c_paper|, uT
    field_rms_error_uT: float  # RMS |w − R F| on the noise-free readings, after the best rotation R, uT


def compare_with_paper(cal, truth) -> PaperComparison:
    """How calibration ``cal`` (the paper's method, with its ``paper_U``) of the paper's simulated sensor compares
    with the paper's U and c and with the simulator's ``truth`` (:class:`ironcal.sim.Truth`)."""
    from ironcal.frames import best_rotation

    u = np.array(cal.extra["details"]["paper_U"])
    calibrated = cal.apply(truth.raw_noise_free_uT)
    rotation = best_rotation(calibrated, truth.field_body_uT)
    error = np.linalg.norm(calibrated - truth.field_body_uT @ rotation.T, axis=1)
    return PaperComparison(
        u_max_diff_per_uT=float(np.max(np.abs(u - np.array(PAPER_U_PER_UT)))),
        c_max_diff_uT=float(np.max(np.abs(cal.offset - np.array(PAPER_C_UT)))),
        field_rms_error_uT=float(np.sqrt(np.mean(error**2))),
    )


def paper_sensor(
    field_norm_uT: float | None = None,
    *,
    noise_uT: float = AK8963_NOISE_UT,
    bits: int = 16,
    quantize: bool = True,
    imu_axes: str = "same",
) -> Sensor:
    """The AK8963 whose true calibration is the paper's U and c, eqs. (17)-(18).

    ERRATA item 6: raw = U^-1 w + c for unit vectors w, so for a field of magnitude F (uT; default
    the Table 1 IGRF F) the distortion is M = U^-1 / F and the offset h = c. U^-1 is upper
    triangular, so M splits exactly into a unit upper-triangular non-orthogonality N and diagonal
    scale factors D (M = N D); misalignment and soft iron are the identity, c is all hard iron
    (hi = (N D)^-1 c), the bias is zero. The paper gives no ASA values: 128 (factor 1) is used.
    ``imu_axes``: 'same' (IMU in the magnetometer's axes) or 'mpu9250' (the package's layout).
    """
    f = float(np.linalg.norm(DEFAULT_FIELD_NED_UT)) if field_norm_uT is None else float(field_norm_uT)
    if not (np.isfinite(f) and f > 0):
        raise ValueError(f"field magnitude must be positive, not {field_norm_uT}")
    m = solve_triangular(np.array(PAPER_U_PER_UT), np.eye(3), lower=False) / f
    scale = np.diag(m).copy()
    non_orthogonality = np.triu(m / scale)
    np.fill_diagonal(non_orthogonality, 1.0)
    hard_iron = np.linalg.solve(non_orthogonality * scale, np.array(PAPER_C_UT))
    mag = ErrorModel(
        non_orthogonality=non_orthogonality, scale_factors=scale, hard_iron_uT=hard_iron, noise_uT=noise_uT
    )
    reference = {
        "source": "El fatimi et al. 2023, eqs. (17)-(18); ERRATA item 6",
        "U_per_uT": [list(r) for r in PAPER_U_PER_UT],
        "c_uT": list(PAPER_C_UT),
        "design_field_norm_uT": f,
    }
    return Sensor(
        mag=mag,
        adc=AK8963(bits=bits, quantize=quantize),
        imu=ImuModel(axes=_axes(imu_axes)),
        name="paper",
        reference=reference,
    )


def _axes(name: str):
    if name not in IMU_AXES:
        raise ValueError(f"IMU axes must be one of {', '.join(IMU_AXES)}, not {name!r}")
    return IMU_AXES[name]


def random_sensor(
    rng: np.random.Generator,
    *,
    hard_iron_uT: float = 50.0,
    scale: float = 0.10,
    soft_iron_diagonal: float = 0.15,
    soft_iron_off_diagonal: float = 0.10,
    misalignment_deg: float = 3.0,
    non_orthogonality_deg: float = 2.0,
    bias_uT: float = 2.0,
    noise_uT: float = AK8963_NOISE_UT,
    bits: int = 16,
    quantize: bool = True,
    imu_axes: str = "same",
) -> Sensor:
    """A realistic AK8963 in a device, every term drawn uniformly within +- the given bound.

    Hard iron +-``hard_iron_uT`` per axis; scale factors 1 +- ``scale``; soft iron I + E with
    |E_ii| <= ``soft_iron_diagonal`` and |E_ij| <= ``soft_iron_off_diagonal`` (positive definite
    when diagonal + 2 off-diagonal < 1, which is required); misalignment a rotation vector of
    +-``misalignment_deg`` per axis; non-orthogonality angles +-``non_orthogonality_deg``; bias
    +-``bias_uT``; ASA bytes 150..190 (typical of MPU-9250 parts); gyroscope bias +-2 deg/s,
    accelerometer bias +-0.02 g; IMU axes as in :func:`paper_sensor`.
    """
    if soft_iron_diagonal + 2 * soft_iron_off_diagonal >= 1:
        raise ValueError("soft-iron bounds too large: diagonal + 2 * off-diagonal must stay below 1")
    if not 0 <= scale < 1:
        raise ValueError("scale bound must be in [0, 1)")

    def u(bound: float) -> np.ndarray:
        return rng.uniform(-bound, bound, 3)

    mag = ErrorModel(
        non_orthogonality=non_orthogonality_from_angles(*np.radians(u(non_orthogonality_deg))),
        scale_factors=1.0 + u(scale),
        misalignment=misalignment_from_angles(np.radians(u(misalignment_deg))),
        soft_iron=soft_iron_from_terms(u(soft_iron_diagonal), u(soft_iron_off_diagonal)),
        hard_iron_uT=u(hard_iron_uT),
        bias_uT=u(bias_uT),
        noise_uT=noise_uT,
    )
    adc = AK8963(bits=bits, asa=rng.integers(150, 191, 3), quantize=quantize)
    imu = ImuModel(accel_bias_g=u(0.02), gyro_bias_dps=u(2.0), axes=_axes(imu_axes))
    return Sensor(mag=mag, adc=adc, imu=imu, name="realistic")


def preset_sensor(
    name: str,
    seed: int = 0,
    *,
    field_norm_uT: float | None = None,
    noise_uT: float = AK8963_NOISE_UT,
    bits: int = 16,
    quantize: bool = True,
    imu_axes: str = "same",
) -> Sensor:
    """The sensor of preset ``name``: 'paper', or 'realistic' drawn by :func:`random_sensor` from
    ``seed`` (the stream SeedSequence([seed, 1]), apart from those :func:`simulate` uses)."""
    if name == "paper":
        return paper_sensor(field_norm_uT, noise_uT=noise_uT, bits=bits, quantize=quantize, imu_axes=imu_axes)
    if name == "realistic":
        rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        return random_sensor(rng, noise_uT=noise_uT, bits=bits, quantize=quantize, imu_axes=imu_axes)
    raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
