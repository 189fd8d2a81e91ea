"""Calibration models: which shape matrices S the fit may use, and the choice among them.

A calibration maps a raw sample v (input units) to w = R S (v − c) on the unit sphere, with c the
offset (input units), S symmetric positive definite (1/input units) and R a rotation (identity for a
magnetometer-only fit, whose rotation cannot be seen). S is linear in its coefficients a:
S = Σₖ aₖ Bₖ with the basis matrices Bₖ of the model:

``offset``    S = a·I                        1 coefficient  (hard iron only)
``diagonal``  S = diag(a₁, a₂, a₃)           3 coefficients (hard iron and per-axis scale)
``full``      S symmetric                    6 coefficients (hard and soft iron, non-orthogonality)

The polar decomposition W = R S of any invertible calibration matrix makes the symmetric S the
natural gauge: near-identity distortions give a near-identity R. In two dimensions (a level turn)
the same names give 1, 2 and 3 coefficients.

The choice among models is Schwarz's Bayesian information criterion on the same samples,
BIC = n log(σ̂²) + p log n with σ̂² the mean squared normalised residual and p the number of
parameters: it picks the true model with probability tending to one as n grows.
"""

import numpy as np

from ironcal.fit.choices import FIT_MODELS

MODELS = FIT_MODELS


def basis(model: str, dim: int = 3) -> np.ndarray:
    """Basis matrices (k, dim, dim) of ``model`` (see the module docstring)."""
    if model == "offset":
        return np.eye(dim)[None]
    eye = np.eye(dim)
    diag = [np.outer(eye[i], eye[i]) for i in range(dim)]
    if model == "diagonal":
        return np.array(diag)
    if model == "full":
        off = [np.outer(eye[i], eye[j]) + np.outer(eye[j], eye[i]) for i in range(dim) for j in range(i + 1, dim)]
        return np.array(diag + off)
    raise ValueError(f"model must be one of {MODELS}, not {model!r}")


def coefficient_names(model: str, axes: str = "xyz") -> list[str]:
    """Names of the coefficients of ``model``: 's' for offset, 's_x'.., 's_xy'.. for the others."""
    if model == "offset":
        return ["s"]
    names = [f"s_{a}" for a in axes]
    if model == "full":
        names += [f"s_{axes[i]}{axes[j]}" for i in range(len(axes)) for j in range(i + 1, len(axes))]
    return names


def shape_matrix(coeffs: np.ndarray, b: np.ndarray) -> np.ndarray:
    """S = Σₖ aₖ Bₖ (dim, dim) for coefficients (k,) and basis (k, dim, dim)."""
    return (coeffs @ b.reshape(len(b), -1)).reshape(b.shape[1:])


def project(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Coefficients (k,) of the model matrix nearest to S (dim, dim) in the Frobenius norm."""
    flat = b.reshape(len(b), -1)
    return np.linalg.lstsq(flat.T, s.ravel(), rcond=None)[0]


def sqrtm_spd(a: np.ndarray) -> np.ndarray:
    """The symmetric positive definite square root of a symmetric positive definite matrix."""
    vals, vecs = np.linalg.eigh(a)
    return (vecs * np.sqrt(vals)) @ vecs.T


def initial_coefficients(model: str, shape_a: np.ndarray) -> np.ndarray:
    """Starting coefficients of ``model`` from an ellipsoid's A (dim, dim), 1/input units².

    The symmetric square root S = A^½ maps the ellipsoid onto the unit sphere; the offset model
    takes the equal-volume radius, the diagonal model the diagonal of S.
    """
    s = sqrtm_spd(shape_a)
    if model == "offset":
        return np.array([np.linalg.det(s) ** (1.0 / len(s))])
    return project(s, basis(model, len(s))) if model == "full" else np.diag(s).copy()


def bic(mean_square: float, n: int, n_params: int) -> float:
    """Schwarz's criterion n·log(σ̂²) + p·log(n) for mean squared normalised residual σ̂² over n residuals."""
    return float(n * np.log(mean_square) + n_params * np.log(n))
