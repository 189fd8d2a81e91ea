"""Maximum-likelihood refinement of a calibration: robust Levenberg–Marquardt with an analytic Jacobian.

Model (see :mod:`ironcal.fit.models`): w = R S (v − c) lies on the unit sphere, v a raw sample
(input units), c the offset, S = Σ aₖ Bₖ, R a rotation. Two kinds of residual:

* field magnitude, per sample, e = |S (v − c)| − 1, expressed in input units by a factor. With the
  default noise model "field" the factor is the fitted radius R = det(S)^(−1/D): the residual
  |W(v − c)| − F with F = R, for errors of the field itself (disturbances, model error), isotropic
  after calibration. (This is the likelihood of that noise model: with relative residuals alone,
  |w| − 1, the likelihood must carry the Jacobian log-determinant Σ log(g R) of the map to the
  unit sphere, and without it a huge sphere through a partial recording would look perfect; the
  radius factor is that term to first order.)
  With "sensor" it is 1/g, g = |Sᵀ û| (û = S(v − c)/|S(v − c)|) the gradient of e with respect to
  v: the first-order distance from v to the ellipsoid (Sampson's distance), maximum likelihood for
  white noise on each raw axis. On simulated AK8963 data both reach the Cramér–Rao bound
  (docs/benchmarks.md); :func:`log_likelihood` compares them on the same samples;
* dip angle, per quasi-static sample with an accelerometer: s = ŵ · d − sin I, with d the unit "down"
  direction (−f/|f| for the specific force f, in the magnetometer's axes, corrected for a fitted
  accelerometer bias) and I the inclination, known or estimated. It ties R to the accelerometer and
  makes tilt-limited data observable.

A local field magnitude F only scales the output (F·w): the sensor's gain is itself unknown, so F
adds no information to the fit.

Each residual is divided by its scale (σ_mag in input units, σ_dip dimensionless), estimated from
the data (normalised MAD); a robust loss (Huber or Cauchy, :mod:`ironcal.fit.robust`) runs first,
then gross errors (beyond 15 σ) are flagged and left out and the fit ends as least squares on the
rest, which is efficient for Gaussian noise and keeps the heavy but genuine tails of real
recordings. Steps: c += δc, a += δa, R ← exp([δω]×) R, b += δb, sin I += δ. The rotation and the
accelerometer bias have weak priors (σ 0.2 rad, 0.05 g) so that what the data do not see stays put.

Every pass over the samples runs in chunks (:mod:`ironcal.fit.ml_solve`): the normal equations are
accumulated, never an N×p Jacobian. Beyond :data:`SUBSET_MIN` samples all of the above runs first on a
regular subset of about :data:`SUBSET_SIZE` samples (every k-th in recording order, so as spread over the
orientations as the recording), and the fit ends on all samples: the gross errors flagged again from the
residuals of all samples, then Gauss–Newton steps over all of them until a step moves the estimate by
less than 0.01 of its standard error, as often as the flags change (at most four times). The result is
the least-squares optimum of all samples without their gross errors, as without the subset; the
subset only saves the iterations (``bench/fit_scaling.py`` compares the two).
"""

from dataclasses import dataclass

import numpy as np

from ironcal.errors import CalibrationError
from ironcal.fit.choices import NOISE_MODELS
from ironcal.fit.ml_residuals import _Layout, _State, parameter_names, residuals
from ironcal.fit.ml_solve import MAX_ITER, Problem, Scales, Sums
from ironcal.fit.models import basis, initial_coefficients, shape_matrix
from ironcal.fit.robust import LOSSES, mad_scale
from ironcal.vectors import affine, median

__all__ = ["MAX_ITER", "_Layout", "_State", "parameter_names", "residuals"]  # re-exported for crb and the tests

ROTATION_PRIOR_RAD = 0.2
ACCEL_BIAS_PRIOR_G = 0.05
#: Above this many samples the iterations run on a subset first (see the module docstring).
SUBSET_MIN = 50_000
#: Size of that subset, about (every ⌊N / SUBSET_SIZE⌋-th sample).
SUBSET_SIZE = 20_000


@dataclass(frozen=True, eq=False)
class Gravity:
    """Accelerometer information for the dip residual.

    ``force`` (N, 3) specific force in the magnetometer's axes, in g (or scaled so that its median
    length is 1); ``usable`` (N,) bool, the quasi-static samples; ``sin_incl`` sin I of the known
    inclination, or None to estimate it. The down direction is d = −(f − b)/|f − b|, with the
    accelerometer bias b (g) fitted alongside (weak prior, σ 0.05 g).
    """

    force: np.ndarray
    usable: np.ndarray
    sin_incl: float | None = None


@dataclass(frozen=True, eq=False)
class MLFit:
    """A fitted calibration w = R S (v − c) on the unit sphere, with its statistics.

    ``centre`` (D,) input units; ``shape`` S (D, D) 1/input units; ``rotation`` R (3, 3) (identity
    unless fitted with gravity); ``accel_bias`` (3,) g or None; ``sin_incl`` sin I (given or
    estimated; None without gravity); ``sigma_mag`` the magnitude residual's σ (input units);
    ``sigma_dip`` σ of the dip residual (None without gravity); ``inliers`` (N,) and ``dip_inliers``
    (N,) bool; ``fisher`` (p, p) the information matrix of ``names`` (c..., a..., rotation ω...,
    accelerometer bias..., sin I) for the normalised residuals; ``covariance`` (p, p)
    their covariance (sandwich form when samples carry prior weights); ``mean_square`` the mean
    squared magnitude residual of the inliers, input units² (for the information criterion).
    """

    model: str
    centre: np.ndarray
    coeffs: np.ndarray
    shape: np.ndarray
    rotation: np.ndarray
    accel_bias: np.ndarray | None
    sin_incl: float | None
    sigma_mag: float
    sigma_dip: float | None
    inliers: np.ndarray
    dip_inliers: np.ndarray | None
    names: list[str]
    fisher: np.ndarray
    covariance: np.ndarray
    mean_square: float
    n_iter: int
    estimates_rotation: bool = False
    estimates_incl: bool = False
    noise: str = "field"

    @property
    def matrix(self) -> np.ndarray:
        """W = R S (D, D): w = W (v − c) is on the unit sphere."""
        d = len(self.centre)
        return self.rotation[:d, :d] @ self.shape

    @property
    def radius(self) -> float:
        """Equal-volume radius of the fitted ellipsoid, input units: det(S)^(−1/D)."""
        return float(np.linalg.det(self.shape) ** (-1.0 / len(self.shape)))

    def apply(self, mag: np.ndarray) -> np.ndarray:
        """Calibrated unit-sphere vectors (N, D) for raw samples (N, D)."""
        return affine(mag, self.centre, self.matrix)


def fit_ml(
    mag: np.ndarray,
    model: str,
    init_centre: np.ndarray,
    init_shape_a: np.ndarray,
    *,
    gravity: Gravity | None = None,
    loss: str = "huber",
    weights: np.ndarray | None = None,
    rotation: np.ndarray | None = None,
    noise: str = "field",
    warm: bool = False,
) -> MLFit:
    """Fit ``model`` to samples ``mag`` (N, D), any units, starting from an ellipsoid (centre, A).

    ``gravity`` adds the dip residual (3-D only) and fits the rotation R (from ``rotation``,
    default identity), the accelerometer bias and, when not given, sin I. ``weights`` (N,) are prior
    sample weights (e.g. density weights). ``noise`` is the noise model of the magnitude residual:
    "field" (errors of the field itself, isotropic after calibration: (|w| − 1) times the fitted
    radius, the residual |W(v − c)| − F) or "sensor" (white noise on each raw axis: Sampson's
    distance). ``warm``: the start is this model's least-squares fit of nearly the same samples (the
    inliers of another fit), so beyond :data:`SUBSET_MIN` samples the subset stage is skipped and the fit
    goes straight to flagging gross errors on all samples and Gauss–Newton. Raises
    :class:`CalibrationError` if the iteration leaves the space of valid calibrations.
    """
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}")
    if noise not in NOISE_MODELS:
        raise ValueError(f"noise must be one of {NOISE_MODELS}")
    mag = np.asarray(mag, dtype=float)
    problem, state = _setup(mag, model, init_centre, init_shape_a, gravity, weights, rotation, noise)
    if len(mag) <= problem.lay.size:
        raise CalibrationError(
            f"{len(mag)} samples are too few for the {problem.lay.size} parameters of the "
            f"{model} model" + (" with the accelerometer" if gravity is not None else ""),
            hint="record a few hundred samples while turning the device through all orientations",
        )
    usable = None if gravity is None else gravity.usable
    if len(mag) <= SUBSET_MIN:
        state, sc, iterations = _converge(problem, state, usable, loss)
    else:
        sub = slice(None, None, len(mag) // SUBSET_SIZE)
        if warm:
            sig_d, iterations = (
                None if usable is None else _start_scales(problem.take(sub), state, usable[sub]).sig_d,
                0,
            )
        else:
            state, sc, iterations = _converge(problem.take(sub), state, None if usable is None else usable[sub], loss)
            sig_d = sc.sig_d
        state, sc, k, sums = _finish_on_all(problem, state, sig_d, usable, loss)
        iterations += k
        return _finish(problem, state, sc, model, noise, iterations, sums)
    return _finish(problem, state, sc, model, noise, iterations)


def _start_scales(problem: Problem, state: _State, usable: np.ndarray | None) -> Scales:
    """Robust scales (MAD) of the residuals at ``state``, every sample kept."""
    rm, rd = problem.residuals(state)
    return Scales(
        max(mad_scale(rm), problem.floor),
        None if rd is None else max(mad_scale(rd[usable]), 1e-9),
        np.ones(problem.n, dtype=bool),
        None if usable is None else usable.copy(),
    )


def _converge(problem: Problem, state: _State, usable: np.ndarray | None, loss: str) -> tuple[_State, Scales, int]:
    """The robust loss, then gross errors flagged and least squares on the rest, until the flags settle."""
    sc = _start_scales(problem, state, usable)
    iterations = 0
    if loss != "linear":
        state, k = problem.solve(state, sc, loss)
        iterations += k
    for _ in range(4):  # flag gross errors, then least squares on the rest, until the flags settle
        sc, changed = problem.rescale(state, sc, usable, robust=loss != "linear")
        state, k = problem.solve(state, sc, "linear")
        iterations += k
        if not changed:
            break
    return state, sc, iterations


def _finish_on_all(
    problem: Problem, state: _State, sig_d: float | None, usable: np.ndarray | None, loss: str
) -> tuple[_State, Scales, int, Sums | None]:
    """From a subset's optimum (and its dip σ ``sig_d``, kept if no dip sample is): flag gross errors on
    all samples, then Gauss–Newton on all, until the flags settle."""
    sc = Scales(np.nan, sig_d, np.ones(problem.n, dtype=bool), None if usable is None else usable.copy())
    iterations = 0
    for _ in range(4):
        sc, changed = problem.rescale(state, sc, usable, robust=loss != "linear")
        state, k, sums = problem.gauss_newton(state, sc)
        iterations += k
        if not changed:
            break
    return state, sc, iterations, sums


def _setup(mag, model, init_centre, init_shape_a, gravity, weights, rotation, noise) -> tuple[Problem, _State]:
    """The problem's fixed data and the starting state (sin I from the median dip when not given)."""
    n, d = mag.shape
    b = basis(model, d)
    grav = gravity is not None
    lay = _Layout(d, len(b), rot=grav, bias=grav, incl=grav and gravity.sin_incl is None, field=noise == "field")
    prior_h = np.zeros(lay.size)
    if lay.rot:
        prior_h[lay.start("rot") : lay.start("rot") + 3] = 1 / ROTATION_PRIOR_RAD**2
    if lay.bias:
        prior_h[lay.start("bias") : lay.start("bias") + 3] = 1 / ACCEL_BIAS_PRIOR_G**2
    state = _State(
        np.asarray(init_centre, dtype=float).copy(),
        initial_coefficients(model, init_shape_a),
        np.eye(3) if rotation is None else np.asarray(rotation, dtype=float),
        np.zeros(3),
        0.0,
    )
    problem = Problem(
        mag_t=np.ascontiguousarray(mag.T),
        b=b,
        force_t=np.ascontiguousarray(gravity.force.T) if grav else None,
        lay=lay,
        prior=np.ones(n) if weights is None else np.asarray(weights, dtype=float),
        prior_h=prior_h,
        rot0=state.rotation.copy(),
        floor=1e-9 * float(np.linalg.det(init_shape_a) ** (-0.5 / d)),
    )
    if grav:
        if gravity.sin_incl is not None:
            state.sin_incl = float(gravity.sin_incl)
        else:
            dip_residuals = problem.residuals(state)[1]
            assert dip_residuals is not None  # a fit with gravity has dip residuals
            state.sin_incl = float(median(dip_residuals[gravity.usable]))
    return problem, state


def _finish(
    problem: Problem, state: _State, sc: Scales, model: str, noise: str, iterations: int, sums: Sums | None = None
) -> MLFit:
    """Final scales, the information matrix and the (sandwich) covariance, and the result.

    ``sums`` of the last Gauss–Newton pass over all samples, when it ended the fit (its state within
    :data:`ironcal.fit.ml_solve.GN_REMAINING` standard errors of ``state``); otherwise one more pass."""
    prior, lay = problem.prior, problem.lay
    if sums is None:
        sums = problem.accumulate(state, sc, with_cost=False)
    rm, rd, ok = sums.rm, sums.rd, sc.mag_ok
    dof = max(ok.sum() - lay.size, 1)
    sig_m = max(float(np.sqrt(np.sum(prior[ok] * rm[ok] ** 2) / np.sum(prior[ok]) * ok.sum() / dof)), problem.floor)
    sig_d = sc.sig_d
    if rd is not None and sc.dip_ok is not None:
        sig_d = float(np.sqrt(np.mean(rd[sc.dip_ok] ** 2))) if sc.dip_ok.any() else sig_d
    final = Scales(sig_m, sig_d, sc.mag_ok, sc.dip_ok)
    fisher = sums.information(final, problem.prior_h)
    meat = sums.information(final, problem.prior_h, sandwich=True)
    inv = information_inverse(fisher)
    s = shape_matrix(state.coeffs, problem.b)
    if np.linalg.eigvalsh(s)[0] <= 0:
        raise CalibrationError(
            "the fit converged to a shape that is not an ellipsoid",
            hint="the samples do not cover enough directions; record again turning the sensor through all orientations",
        )
    grav = rd is not None
    return MLFit(
        model=model,
        centre=state.centre,
        coeffs=state.coeffs,
        shape=s,
        rotation=state.rotation,
        accel_bias=state.bias if grav else None,
        sin_incl=state.sin_incl if grav else None,
        sigma_mag=sig_m,
        sigma_dip=sig_d if grav else None,
        inliers=ok,
        dip_inliers=sc.dip_ok,
        names=parameter_names(model, lay.dim, lay.rot, lay.bias, lay.incl),
        fisher=fisher,
        covariance=inv @ meat @ inv,
        mean_square=float(np.mean(rm[ok] ** 2)),
        n_iter=iterations,
        estimates_rotation=lay.rot,
        estimates_incl=lay.incl,
        noise=noise,
    )


def information_inverse(fisher: np.ndarray) -> np.ndarray:
    """The inverse of an information matrix (p, p), honest about what the data do not determine.

    The parameters have very different scales, so the matrix is first scaled to unit diagonal; a
    ridge of 1e-14 there keeps an exactly unobservable combination finite but enormous (a
    pseudo-inverse would instead drop it and report it as perfectly known).
    """
    d = np.sqrt(np.maximum(np.diag(fisher), 1e-300))
    scaled = fisher / np.outer(d, d)
    return np.linalg.inv(scaled + 1e-14 * np.eye(len(d))) / np.outer(d, d)


def calibrated_jacobian(fit: MLFit, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Calibrated unit vectors w (N, D) of ``mag`` and their Jacobian ∂w/∂θ (N, D, p) in ``fit.names`` order."""
    mag = np.asarray(mag, dtype=float)
    n, d = mag.shape
    b = basis(fit.model, d)
    r = fit.rotation[:d, :d]
    y = mag - fit.centre
    w = y @ fit.matrix.T
    rb = np.einsum("ij,kjl->kil", r, b)  # R Bₖ (k, D, D); then (R Bₖ y)ᵢ for every sample as one product
    shape_cols = (y @ rb.reshape(-1, d).T).reshape(n, len(b), d).transpose(0, 2, 1)
    cols = [np.broadcast_to(-(r @ fit.shape), (n, d, d)), shape_cols]
    if fit.estimates_rotation:
        wx = np.zeros((n, 3, 3))
        wx[:, 0, 1], wx[:, 0, 2], wx[:, 1, 2] = w[:, 2], -w[:, 1], w[:, 0]
        wx[:, 1, 0], wx[:, 2, 0], wx[:, 2, 1] = -w[:, 2], w[:, 1], -w[:, 0]
        cols.append(wx)  # δw = δω × w = −[w]× δω, and −[w]× has these entries
    if fit.accel_bias is not None:
        cols.append(np.zeros((n, d, 3)))
    if fit.estimates_incl:
        cols.append(np.zeros((n, d, 1)))
    return w, np.concatenate(cols, axis=2)


def log_likelihood(fit: MLFit, mag: np.ndarray) -> float:
    """Gaussian log-likelihood (constants dropped) of the radial displacements of ``mag`` (N, D) under
    ``fit``'s noise model, both models written as densities of the raw distance d = e / g, so that
    fits with different noise models can be compared on the same samples."""
    y = np.asarray(mag, dtype=float) - fit.centre
    u = y @ fit.shape.T
    n = np.linalg.norm(u, axis=1)
    g = np.linalg.norm((u / n[:, None]) @ fit.shape, axis=1)
    dist = (n - 1.0) / g
    if fit.noise == "sensor":
        return float(-len(dist) * np.log(np.sqrt(np.mean(dist**2))) - len(dist) / 2)
    field_res = (n - 1.0) * fit.radius
    return float(-len(dist) * np.log(np.sqrt(np.mean(field_res**2))) + np.sum(np.log(g * fit.radius)) - len(dist) / 2)
