"""The Cramér–Rao bound of a calibration, for simulated data whose truth is known.

For white Gaussian sensor noise of σ per axis, each sample's orthogonal distance to the true
ellipsoid carries the information about the calibration; to first order that distance is the
Sampson residual of :mod:`ironcal.fit.ml` (the unknown field direction of each sample is a nuisance
that this residual already eliminates). With an accelerometer, each quasi-static sample adds the
dip residual, whose variance follows from the magnetometer noise and the accelerometer noise σₐ (g)
through its gradients: var sᵢ = σ² |∂s/∂v|² + σₐ² |∂s/∂f|². The Fisher information is
Σᵢ Jᵢ Jᵢᵀ / varᵢ at the true parameters (plus the fit's weak priors on rotation and accelerometer
bias), and its inverse bounds the covariance of any unbiased estimator with the same model.
(The small correlation between the two residuals through the magnetometer noise is neglected.)
"""

import numpy as np

from ironcal.fit.ml import (
    ACCEL_BIAS_PRIOR_G,
    ROTATION_PRIOR_RAD,
    MLFit,
    _Layout,
    _State,
    information_inverse,
    parameter_names,
    residuals,
)
from ironcal.fit.models import basis, project, shape_matrix


def polar(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W = R S (D, D): the rotation R and the symmetric positive definite S."""
    u, sv, vt = np.linalg.svd(w)
    r = u @ vt
    if np.linalg.det(r) < 0:
        raise ValueError("the calibration matrix is a reflection")
    return r, (vt.T * sv) @ vt


def crb(
    raw_clean: np.ndarray,
    centre: np.ndarray,
    unit_matrix: np.ndarray,
    sigma: float,
    *,
    model: str = "full",
    force_clean: np.ndarray | None = None,
    accel_sigma_g: float = 0.0,
    sin_incl: float | None = None,
    fit_incl: bool = False,
) -> MLFit:
    """The bound as an :class:`MLFit` at the truth whose ``covariance`` is the Cramér–Rao bound.

    ``raw_clean`` (N, D) noise-free raw samples; ``centre`` (D,) and ``unit_matrix`` W (D, D) the true
    calibration onto the unit sphere (w = W (v − c)); ``sigma`` the magnetometer noise per axis (same
    units as the samples). With ``force_clean`` (N, 3) the noise-free specific force in g (in the
    magnetometer's axes), the dip residual is included with accelerometer noise ``accel_sigma_g``
    and true inclination ``sin_incl``; ``fit_incl`` makes sin I a parameter.
    """
    raw = np.asarray(raw_clean, dtype=float)
    n, d = raw.shape
    rot, s = polar(np.asarray(unit_matrix, dtype=float))
    b = basis(model, d)
    grav = force_clean is not None
    lay = _Layout(d, len(b), rot=grav, bias=grav, incl=grav and fit_incl)
    state = _State(
        np.asarray(centre, dtype=float),
        project(s, b),
        rot if grav else np.eye(3),
        np.zeros(3),
        0.0 if sin_incl is None else float(sin_incl),
    )
    mag_t = np.ascontiguousarray(raw.T)
    force_t = None if force_clean is None else np.ascontiguousarray(np.asarray(force_clean, dtype=float).T)
    _, jm, _, jd = residuals(mag_t, b, state, force_t, lay)
    fisher = (jm / sigma**2) @ jm.T
    prior = np.zeros(lay.size)
    if grav:
        assert force_t is not None
        sm = shape_matrix(state.coeffs, b)
        y = mag_t - state.centre[:, None]
        u = sm @ y
        nu = np.linalg.norm(u, axis=0)
        uh = u / nu
        x = force_t
        xn = np.linalg.norm(x, axis=0)
        down = -x / xn
        rd = state.rotation.T @ down
        q = (rd - uh * np.sum(uh * rd, axis=0)) / nu
        wh = state.rotation @ uh
        ds_df = (wh - down * np.sum(wh * down, axis=0)) / xn
        var = sigma**2 * np.sum((sm.T @ q) ** 2, axis=0) + accel_sigma_g**2 * np.sum(ds_df**2, axis=0)
        fisher += (jd / var) @ jd.T
        prior[lay.start("rot") : lay.start("rot") + 3] = 1 / ROTATION_PRIOR_RAD**2
        prior[lay.start("bias") : lay.start("bias") + 3] = 1 / ACCEL_BIAS_PRIOR_G**2
    fisher += np.diag(prior)
    cov = information_inverse(fisher)
    return MLFit(
        model=model,
        centre=state.centre,
        coeffs=state.coeffs,
        shape=s,
        rotation=state.rotation,
        accel_bias=np.zeros(3) if grav else None,
        sin_incl=sin_incl if grav else None,
        sigma_mag=sigma,
        sigma_dip=None,
        inliers=np.ones(n, dtype=bool),
        dip_inliers=None,
        names=parameter_names(model, d, lay.rot, lay.bias, lay.incl),
        fisher=fisher,
        covariance=cov,
        mean_square=sigma**2,
        n_iter=0,
        estimates_rotation=lay.rot,
        estimates_incl=lay.incl,
    )
