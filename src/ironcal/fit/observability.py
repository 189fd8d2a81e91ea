"""What the data determine: the eigen-structure of the Fisher information, in words a person can act on.

The covariance C of a fit's parameters (the inverse of its Fisher information) is expressed in
relative terms — offsets as a fraction of the size of the recorded cloud (RMS distance of the
samples from their centroid: the field radius for a full rotation, about the horizontal field for
a level turn, so that a wrong solution with a huge radius cannot look well determined), scale and
coupling coefficients as a fraction of the mean scale — and its eigenvectors restricted to the
calibration (offset and shape; rotation, accelerometer bias and inclination are marginalised out)
are the parameter combinations the data determine best and worst. A combination whose standard deviation exceeds
:data:`WEAK_RELATIVE` is *barely constrained*: it can move the calibrated field by that fraction,
i.e. tilt it by up to that many radians, without the data objecting. Each is named by its largest
components and paired with the motion that would determine it: an axis's scale and offset need
that axis to point along the field and against it.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ironcal.fit.ml import MLFit

#: Relative standard deviation (fraction of the field) above which a combination is barely constrained:
#: 2 % of the field turns the calibrated vector by about 1.1°.
WEAK_RELATIVE = 0.02
#: Components of a unit eigenvector at least this large name it.
DOMINANT = 0.4
_AXIS_ADVICE = {
    "x": "point the x axis along the field and against it (turn the device end over end about its y or z axis)",
    "y": "point the y axis along the field and against it (roll the device onto each side and beyond)",
    "z": "point the z axis along the field and against it (tip a flat device nose-down and nose-up "
    "through vertical, and roll it onto each side)",
    "u": "turn through a full circle",
    "v": "turn through a full circle",
}


@dataclass(frozen=True)
class Weakness:
    """A barely constrained combination: ``names`` its dominant parameters, ``relative_std`` its σ
    (fraction of the field), ``axes`` the sensor axes involved, ``message`` what to do."""

    names: tuple[str, ...]
    relative_std: float
    axes: tuple[str, ...]
    message: str


def _describe(name: str) -> str:
    kind, _, axes = name.partition("_")
    if kind == "c":
        return f"the {axes} offset"
    if name == "s":
        return "the overall scale"
    return f"the {axes}-axis scale" if len(axes) == 1 else f"the {axes[0]}-{axes[1]} coupling"


def relative_covariance(fit: MLFit, data_scale: float) -> tuple[list[str], np.ndarray]:
    """Names and covariance of the calibration parameters (offset, shape) in relative units;
    ``data_scale`` the RMS distance of the samples from their centroid, input units."""
    d = len(fit.centre)
    k = len(fit.coeffs)
    scale = np.concatenate([np.full(d, 1.0 / data_scale), np.full(k, fit.radius)])
    cov = fit.covariance[: d + k, : d + k] * np.outer(scale, scale)
    return fit.names[: d + k], cov


def weaknesses(
    fit: MLFit,
    directions: np.ndarray | Callable[[], np.ndarray],
    data_scale: float,
    threshold: float = WEAK_RELATIVE,
) -> list[Weakness]:
    """Barely constrained combinations of ``fit``, worst first; ``directions`` (N, D) calibrated unit
    vectors, or a function giving them (called only when a combination is barely constrained);
    ``data_scale`` as in :func:`relative_covariance`."""
    names, cov = relative_covariance(fit, data_scale)
    vals, vecs = np.linalg.eigh(cov)
    axes_names = "xyz" if len(fit.centre) == 3 else "uv"
    out = []
    for j in np.argsort(vals)[::-1]:
        std = float(np.sqrt(max(vals[j], 0.0)))
        if std <= threshold:
            break
        v = vecs[:, j]
        big = [i for i in np.argsort(-np.abs(v)) if abs(v[i]) >= DOMINANT] or [int(np.argmax(np.abs(v)))]
        parts = tuple(names[i] for i in big)
        axes = tuple(sorted({a for n in parts for a in n.partition("_")[2] if a in axes_names})) or tuple(axes_names)
        what = " and ".join(_describe(n) for n in parts)
        if callable(directions):
            directions = directions()
        reach = []
        for a in axes:
            comp = directions[:, axes_names.index(a)] / np.linalg.norm(directions, axis=1)
            reach.append(
                f"the {a} axis came no closer than {np.degrees(np.arccos(np.clip(comp.max(), -1, 1))):.0f}° "
                f"to the field and {np.degrees(np.arccos(np.clip(-comp.min(), -1, 1))):.0f}° to its opposite"
            )
        advice = "; ".join(_AXIS_ADVICE[a] for a in axes)
        message = (
            f"{what} {'is' if len(parts) == 1 else 'are'} barely constrained (±{100 * std:.1f} % of the field): "
            f"{'; '.join(reach)}. To fix it, {advice}"
        )
        out.append(Weakness(parts, std, axes, message))
    return out


def condition(fit: MLFit, data_scale: float) -> float:
    """Ratio of the largest to the smallest relative standard deviation of the calibration's combinations."""
    vals = np.linalg.eigvalsh(relative_covariance(fit, data_scale)[1])
    return float(np.sqrt(vals[-1] / max(vals[0], 1e-300)))
