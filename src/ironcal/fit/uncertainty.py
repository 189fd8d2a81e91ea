"""From the covariance of a calibration's parameters to the errors a user sees: heading and field.

A parameter error δθ moves each calibrated unit vector by δwᵢ = Gᵢ δθ, Gᵢ = ∂wᵢ/∂θ (see
:func:`ironcal.fit.ml.calibrated_jacobian`). A common rotation of all wᵢ cannot be seen by a
magnetometer-only fit and is removed: the small rotation ω that best absorbs δwᵢ (least squares
over the samples) is projected out, Gᵢ' = Gᵢ − Aᵢ (Σⱼ AⱼᵀAⱼ)⁻¹ Σⱼ AⱼᵀGⱼ with Aᵢ = −[wᵢ]×.

Heading error: with the down direction dᵢ of each sample (accelerometer), δψᵢ = eᵢ·δwᵢ / |wᵢ,h|,
eᵢ the unit east vector d × w_h and w_h the horizontal part of wᵢ. Without it, averaging over the
unknown turn about the field direction gives E[δψ²] = ½ |P⊥ δw|² / cos²I (P⊥ removes the
component along w). In two dimensions (a level turn) δψᵢ is the angle error of the 2-D vector, and
removing the rotation is subtracting the mean angle error.

Field error: the radial part ŵᵢ·δwᵢ times the field magnitude. Both are RMS over the samples given.
"""

from dataclasses import dataclass

import numpy as np

#: Largest number of samples the figures are averaged over (a regular subset beyond it).
MAX_SAMPLES = 4000


def subset(n: int) -> slice:
    """The regular subset of n samples the figures are averaged over (at most about MAX_SAMPLES); taking
    it before :func:`ironcal.fit.ml.calibrated_jacobian` gives the same figures for less work."""
    return slice(None, None, max(1, n // MAX_SAMPLES))


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """What the predicted errors of a 3-D fit are averaged over: the calibrated vectors ``w`` (N, 3) of the
    regular :func:`subset` of its samples, their Jacobian ``g`` (N, 3, p), the same with the best common
    rotation removed, ``g_free`` (:func:`remove_rotation`), and the field direction's predicted error
    ``direction_deg`` (RMS, degrees, :func:`direction_rms_deg` of ``g_free``) from the fit's covariance."""

    w: np.ndarray
    g: np.ndarray
    g_free: np.ndarray
    direction_deg: float

    @classmethod
    def of(cls, w: np.ndarray, g: np.ndarray, cov: np.ndarray) -> "Sensitivity":
        """From calibrated vectors (N, 3) and their Jacobian (N, 3, p), with covariance ``cov`` (p, p)."""
        g_free = remove_rotation(w, g)
        return cls(w, g, g_free, direction_rms_deg(w, g_free, cov, rotation_free=False))


def remove_rotation(w: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Gᵢ' (N, 3, p): the Jacobians with the best common rotation projected out (3-D)."""
    a = np.zeros((len(w), 3, 3))
    a[:, 0, 1], a[:, 0, 2], a[:, 1, 2] = w[:, 2], -w[:, 1], w[:, 0]
    a[:, 1, 0], a[:, 2, 0], a[:, 2, 1] = -w[:, 2], w[:, 1], -w[:, 0]
    rows = a.reshape(-1, 3)  # the (sample, component) rows of all Aᵢ: Σⱼ AⱼᵀAⱼ and Σⱼ AⱼᵀGⱼ as products
    g_rows = g.reshape(len(rows), -1)
    return g - (rows @ np.linalg.solve(rows.T @ rows, rows.T @ g_rows)).reshape(g.shape)


def heading_sensitivity(
    w: np.ndarray,
    g: np.ndarray,
    down: np.ndarray | None = None,
    cos_incl: float | None = None,
    rotation_free: bool = True,
) -> np.ndarray:
    """Rows vᵢ (N, p) with δψᵢ = vᵢ·δθ (radians), or (N, 2·p) stacked for the averaged form without ``down``.

    ``w`` (N, D) calibrated vectors, ``g`` (N, D, p) their Jacobian; ``down`` (N, 3) unit down
    directions (3-D with accelerometer) or ``cos_incl`` (3-D without); neither in 2-D.
    """
    w = np.asarray(w, dtype=float)
    if w.shape[1] == 2:
        r2 = np.sum(w * w, axis=1)
        t = np.column_stack([-w[:, 1], w[:, 0]]) / r2[:, None]
        v = np.einsum("ni,nip->np", t, g)
        return v - v.mean(axis=0) if rotation_free else v
    if rotation_free:
        g = remove_rotation(w, g)
    if down is not None:
        wh = w - down * np.sum(w * down, axis=1)[:, None]
        east = np.cross(down, wh)
        east /= np.sum(east * east, axis=1)[:, None] ** 0.5 * np.linalg.norm(wh, axis=1)[:, None]
        return np.einsum("ni,nip->np", east, g)
    if cos_incl is None:
        raise ValueError("3-D heading sensitivity needs the down directions or the inclination")
    # ½|P⊥ G δθ|²: two orthonormal directions perpendicular to w, each weighted by 1/√2.
    wh = w / np.linalg.norm(w, axis=1)[:, None]
    helper = np.where(np.abs(wh[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0.0, 1, 0]])
    p1 = np.cross(wh, helper)
    p1 /= np.linalg.norm(p1, axis=1)[:, None]
    p2 = np.cross(wh, p1)
    scale = 1.0 / (np.sqrt(2.0) * cos_incl * np.linalg.norm(w, axis=1))[:, None]
    return np.hstack([np.einsum("ni,nip->np", p1, g) * scale, np.einsum("ni,nip->np", p2, g) * scale])


def rms_from_rows(v: np.ndarray, cov: np.ndarray) -> float:
    """sqrt(mean over rows of the variance vᵢᵀ Σ vᵢ) for rows (N, p) or stacked (N, k·p)."""
    rows = v.reshape(-1, len(cov))
    return float(np.sqrt(np.sum((rows @ cov) * rows) / len(v)))


def heading_rms_deg(w, g, cov, *, down=None, cos_incl=None, rotation_free=True) -> float:
    """Expected RMS heading error in degrees over the samples (see the module docstring)."""
    sub = subset(len(w))
    v = heading_sensitivity(w[sub], g[sub], None if down is None else down[sub], cos_incl, rotation_free)
    return float(np.degrees(rms_from_rows(v, cov)))


def field_rms(w, g, cov, field_norm: float) -> float:
    """Expected RMS error of the calibrated field magnitude, in the units of ``field_norm``."""
    sub = subset(len(w))
    wh = w[sub] / np.linalg.norm(w[sub], axis=1)[:, None]
    return float(field_norm * rms_from_rows(np.einsum("ni,nip->np", wh, g[sub]), cov))


def direction_rms_deg(w, g, cov, rotation_free=True) -> float:
    """Expected RMS angle error of the calibrated field direction, degrees (3-D)."""
    sub = subset(len(w))
    ws, gs = w[sub], g[sub]
    if rotation_free:
        gs = remove_rotation(ws, gs)
    wh = ws / np.linalg.norm(ws, axis=1)[:, None]
    # Σᵢ tr(Gᵢᵀ Pᵢ Gᵢ Σ) with the projector Pᵢ = I − ŵᵢŵᵢᵀ: all of Gᵢ less its component along ŵᵢ, each
    # from one p×p sum of products (no (N, 3, p) perpendicular part formed)
    rows = gs.reshape(-1, len(cov))
    along = np.einsum("ni,nip->np", wh, gs)
    total = float(np.sum(cov * (rows.T @ rows)) - np.sum(cov * (along.T @ along)))
    return float(np.degrees(np.sqrt(max(total, 0.0) / len(ws))))
