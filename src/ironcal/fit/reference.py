"""Reference-vector calibration: the field every sample should read is known from the attitude and the place.

With the vehicle's attitude R_i (body to NED, from its EKF) and the local field F (NED, µT, from the WMM at
the log's place and date), the body-frame field at sample i is h_i = R_iᵀ F. The model maps a raw sample
v_i (sensor axes, input units) and the motor channels x_i (current in A, or throttle 0–1) to it::

    b_i = W (v_i − c) + k x_i  ≈  h_i = R_iᵀ F                                  (issue 12)

W (3×3, µT per input unit) is a full matrix: scale, soft iron, non-orthogonality **and the mounting
rotation** (W = R S, the polar decomposition, R the rotation from the sensor's axes to the body's);
c (3,) the offset (input units); k (3×m) the per-axis motor compensation (µT per A, or µT per unit
throttle), added to the corrected field as ArduPilot's COMPASS_MOT does. With d = −W c the model is
linear in θ = (W, d, k): per body axis j, b_ij = z_iᵀ θ_j with the regressors z_i = [v_i, 1, x_i].

It is fitted in its inverse form, v_i = A h_i + e + K x_i (A = W⁻¹, e = c, K = −A k), linear too: the
magnetometer's noise is on v, and regressing h on noisy v would shrink the poorly excited columns of W
(errors in variables: with tilts of ±25° the vertical component varies by only ~10 µT, and 0.4 µT of
noise biases its column by ~0.5 %); the attitude's error, on the regressor h here, is along directions
in which h varies a lot, so its attenuation is ~10⁻⁴.

Noise. The residual (mapped to the body by W, r_i = W (v_i − A h_i − e − K x_i)) has two sources: the magnetometer's own noise (isotropic, µT) and the
attitude's error, which rotates h_i. Seen in NED, a small attitude error δθ gives F × δθ whatever the
attitude, so the NED residual R_i r_i has one constant 3×3 covariance Σ (σ²I plus the heading and tilt
error terms); it is estimated from the residuals, and each sample weighs Ω_i = R_iᵀ Σ⁻¹ R_i
(generalised least squares, Ω_i = (R_i W)ᵀ Σ⁻¹ (R_i W) on the sensor-axis residual, W from the previous
iteration: the heading noise of the EKF, along the horizontal perpendicular to F, is
allowed for instead of being fitted). Robustness: Huber weights on the Mahalanobis length of each
residual first, then samples beyond 15 σ are left out and the fit ends as least squares. Optional
orientation-bin weights (:func:`ironcal.fit.robust.density_weights` on the directions of h_i) stop a
long hover from counting as many poses.

Uncertainty: the Fisher information N = Σ_i Ω_i ⊗ z_i z_iᵀ. An EKF's attitude error is correlated in
time (it wanders for seconds), so the samples are not independent: the covariance is the sandwich
N⁻¹ M N⁻¹ with M summed over time blocks of the score (a block bootstrap in closed form), which reduces
to N⁻¹ when the errors are white. Model choice: the motor terms (none, current, throttle) by Schwarz's
criterion in its Wald form, −kᵀC_k⁻¹k + p log n_eff, with that covariance and n_eff the samples divided by
the variance inflation (the likelihood form, n log det Σ̂ + p log n, picks spurious terms when the
residuals are correlated in time).

Arrays in, values out: no files, no printing.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal.errors import CalibrationError
from ironcal.fit.robust import OUTLIER_Z, density_weights

#: Huber constant on the Mahalanobis length of a 3-D residual (√χ²₃(0.9) ≈ 2.5: about 10 % of Gaussian
#: residuals are down-weighted, the 3-D analogue of k = 1.345 in one dimension).
HUBER_K_3D = 2.5
#: Time blocks of the sandwich covariance: at least this long (s), and at most this many blocks fewer
#: than MIN_BLOCKS make the variance itself too noisy.
BLOCK_MIN_S = 10.0
MIN_BLOCKS = 30
#: Fewest samples per parameter.
MIN_SAMPLES_PER_PARAM = 10
ROBUST_ROUNDS = 8


@dataclass
class ReferenceFit:
    """What :func:`fit_reference` found.

    ``matrix`` W (3, 3) µT per input unit; ``offset`` c (3,) input units; ``motor`` k (3, m) µT per motor
    unit (``motor_names``: "current" A, "throttle" 0–1); ``covariance`` (3p, 3p) of θ in ``names`` order
    (θ_j = [W_j, d_j, k_j] per body axis j, d = −W c, µT units); ``sigma_ned`` Σ (3, 3) µT² the residual
    covariance in NED; ``inliers`` (N,) bool; ``bic`` the criterion of each motor model tried;
    ``inflation`` the ratio of the sandwich to the white-noise variance of the heading (≥ 1 when the
    attitude errors are correlated in time).
    """

    matrix: np.ndarray
    offset: np.ndarray
    motor: np.ndarray
    motor_names: tuple[str, ...]
    theta: np.ndarray
    covariance: np.ndarray
    names: list[str]
    sigma_ned: np.ndarray
    inliers: np.ndarray
    weights: np.ndarray
    bic: dict = field(default_factory=dict)
    inflation: float = 1.0
    n_blocks: int = 0

    def apply(self, mag: np.ndarray, motor: np.ndarray | None = None) -> np.ndarray:
        """Body-frame field (N, 3) µT of raw samples ``mag`` (N, 3) with motor channels ``motor`` (N, m)."""
        b = (np.asarray(mag, dtype=float) - self.offset) @ self.matrix.T
        if self.motor.shape[1] and motor is not None:
            b = b + np.asarray(motor, dtype=float).reshape(len(b), -1) @ self.motor.T
        return b

    @property
    def mounting(self) -> np.ndarray:
        """The rotation R (3, 3) of the polar decomposition W = R S: sensor axes to body axes."""
        return polar(self.matrix)[0]


def polar(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polar decomposition W = R S (R orthogonal, det ±1; S symmetric positive semi-definite)."""
    u, s, vt = np.linalg.svd(w)
    return u @ vt, (vt.T * s) @ vt


def body_to_ned(quat: np.ndarray) -> Rotation:
    """Rotations of body-to-NED quaternions (N, 4), Hamilton, scalar first [qw, qx, qy, qz]."""
    q = np.asarray(quat, dtype=float)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def expected_field(quat: np.ndarray, field_ned: np.ndarray) -> np.ndarray:
    """h_i = R_iᵀ F (N, 3): the field F (3,) NED seen in the body frame at each attitude (N, 4)."""
    return body_to_ned(quat).inv().apply(np.asarray(field_ned, dtype=float))


def parameter_names(motor_names: tuple[str, ...]) -> list[str]:
    """Names of θ in order: per body axis j (x, y, z): W_jx, W_jy, W_jz, d_j, k_j,<motor>..."""
    names = []
    for j in "xyz":
        names += [f"W_{j}{i}" for i in "xyz"] + [f"d_{j}"] + [f"k_{j}_{m}" for m in motor_names]
    return names


def _design(mag: np.ndarray, motor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standardised regressors Z (N, p) = [(v − v̄)/s, 1, (x − x̄)/s_x] and the map T (p, p) with z = T z̃."""
    parts = [mag, np.ones((len(mag), 1)), motor]
    raw = np.hstack(parts)
    mean = raw.mean(axis=0)
    scale = raw.std(axis=0)
    mean[3], scale[3] = 0.0, 1.0
    scale[scale == 0] = 1.0
    z = (raw - mean) / scale
    # θ̃·z̃ equals θ·z when θ = T θ̃: T = diag(1/scale) with the means folded into the constant's row.
    t = np.diag(1.0 / scale)
    t[3, :] -= mean / scale
    t[3, 3] = 1.0
    return z, raw, t


def _normal(z: np.ndarray, omega: np.ndarray, wts: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N (3p, 3p) = Σ w Ω ⊗ z zᵀ and its right-hand side Σ w (Ω h) ⊗ z, in (axis, regressor) order."""
    p = z.shape[1]
    n_mat = np.zeros((3, p, 3, p))
    for j in range(3):
        for k in range(j, 3):
            zw = z * (wts * omega[:, j, k])[:, None]
            n_mat[j, :, k, :] = zw.T @ z
            n_mat[k, :, j, :] = n_mat[j, :, k, :].T
    oh = _apply(omega, h) * wts[:, None]
    rhs = (oh[:, :, None] * z[:, None, :]).sum(axis=0)
    return n_mat.reshape(3 * p, 3 * p), rhs.reshape(-1)


def _residual_ned(z, theta, h, rot: np.ndarray) -> np.ndarray:
    """R_i (b_i − h_i) (N, 3) for the attitude matrices ``rot`` (N, 3, 3)."""
    return _apply(rot, z @ theta.reshape(3, -1).T - h)


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m_i v_i (N, 3) for matrices (N, 3, 3) and vectors (N, 3) (element-wise: faster than stacked matmul)."""
    return np.einsum("nij,nj->ni", m, v, optimize=True) if len(v) < 64 else (m * v[:, None, :]).sum(axis=2)


def _omega(rot: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Ω_i = R_iᵀ Σ⁻¹ R_i (N, 3, 3) for the attitude matrices ``rot`` (N, 3, 3)."""
    t = np.tensordot(np.linalg.inv(sigma), rot, axes=([1], [1]))  # (3, N, 3): Σ⁻¹ R_i
    return sum(rot[:, a, :, None] * t[a][:, None, :] for a in range(3))


def _mahalanobis(res_ned: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ni,ij,nj->n", res_ned, np.linalg.inv(sigma), res_ned))


def _robust_sigma(res_ned: np.ndarray) -> np.ndarray:
    """A start for Σ: the normalised MAD of each NED component on the diagonal (µT²)."""
    mad = 1.482602218505602 * np.median(np.abs(res_ned - np.median(res_ned, axis=0)), axis=0)
    return np.diag(np.maximum(mad, 1e-9) ** 2)


def _weighted_cov(res_ned: np.ndarray, w: np.ndarray) -> np.ndarray:
    cov = (res_ned * w[:, None]).T @ res_ned / w.sum()
    return cov + 1e-12 * np.trace(cov) * np.eye(3)


def _mapping(theta_s: np.ndarray, t: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """M_i = R_i W (N, 3, 3): sensor-axis residuals of the inverse model to NED, W = A⁻¹ from θ̃."""
    p = len(t)
    a = (np.kron(np.eye(3), t) @ theta_s).reshape(3, p)[:, :3]
    return rot @ np.linalg.inv(a)


def _solve(z, v, rot, t, prior, loss_on: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Iteratively reweighted generalised least squares of the inverse model v = A h + e + K x (see
    :func:`fit_reference`); returns θ̃, Σ (NED), the inliers and the final weights."""
    theta = np.linalg.lstsq(z, v, rcond=None)[0].T.reshape(-1)  # ordinary least squares per sensor axis
    m = _mapping(theta, t, rot)
    res = _residual_ned(z, theta, v, m)
    sigma = _robust_sigma(res)
    keep = np.ones(len(z), dtype=bool)
    for _ in range(ROBUST_ROUNDS if loss_on else 0):
        d = _mahalanobis(res, sigma)
        w = prior * np.minimum(1.0, HUBER_K_3D / np.maximum(d, 1e-300))
        n_mat, rhs = _normal(z, _omega(m, sigma), w, v)
        previous, theta = theta, np.linalg.solve(n_mat, rhs)
        m = _mapping(theta, t, rot)
        res = _residual_ned(z, theta, v, m)
        sigma = _weighted_cov(res, w) / _HUBER_CONSISTENCY
        if np.max(np.abs(theta - previous)) < 1e-5 * np.max(np.abs(theta)):
            break
    for _ in range(4):  # gross errors out, then least squares on the rest until the flags settle
        d = _mahalanobis(res, sigma)
        new = d < OUTLIER_Z
        w = prior * new
        for _ in range(3):  # W in the weights follows the fit
            n_mat, rhs = _normal(z, _omega(m, sigma), w, v)
            theta = np.linalg.solve(n_mat, rhs)
            m = _mapping(theta, t, rot)
            res = _residual_ned(z, theta, v, m)
            sigma = _weighted_cov(res[new], prior[new])
        if np.array_equal(new, keep):
            break
        keep = new
    return theta, sigma, keep, prior * keep


def _forward(theta_i: np.ndarray, p: int) -> np.ndarray:
    """θ of the forward model (W_j, d_j, k_j per body axis) from the inverse model's (A_j, e_j, K_j per
    sensor axis): W = A⁻¹, c = e (d = −W e), k = −W K."""
    rows = theta_i.reshape(3, p)
    w = np.linalg.inv(rows[:, :3])
    return np.hstack([w, (-w @ rows[:, 3])[:, None], -w @ rows[:, 4:]]).reshape(-1)


def _forward_jacobian(theta_i: np.ndarray, p: int) -> np.ndarray:
    """∂θ_forward/∂θ_inverse (3p, 3p) by central differences."""
    jac = np.zeros((len(theta_i), len(theta_i)))
    for i in range(len(theta_i)):
        step = 1e-6 * max(abs(theta_i[i]), 1e-3 * np.max(np.abs(theta_i)))
        d = np.zeros_like(theta_i)
        d[i] = step
        jac[:, i] = (_forward(theta_i + d, p) - _forward(theta_i - d, p)) / (2 * step)
    return jac


def _huber_consistency(k: float = HUBER_K_3D) -> float:
    """E[w(d) d²] / 3 for d the length of a standard 3-D Gaussian vector (w = min(1, k/d)): the factor
    that makes the Huber-weighted covariance consistent."""
    d = np.sqrt(np.random.default_rng(0).chisquare(3, 200_000))
    return float(np.mean(np.minimum(1.0, k / d) * d**2) / 3.0)


_HUBER_CONSISTENCY = _huber_consistency()


def _blocks(n: int, times: np.ndarray | None) -> np.ndarray:
    """Block index (N,) of each sample for the sandwich covariance (see the module docstring)."""
    if times is None or len(times) != n:
        return (np.arange(n) * MIN_BLOCKS // max(n, 1)).astype(int)
    span = float(times[-1] - times[0]) if n > 1 else 0.0
    length = max(BLOCK_MIN_S, span / MIN_BLOCKS) if span > 0 else 1.0
    return np.floor((times - times[0]) / length).astype(int)


def _sandwich(z, res_body, omega, w, blocks, n_mat) -> tuple[np.ndarray, int]:
    """N⁻¹ M N⁻¹ with M the sum over blocks of the outer products of the block scores."""
    g = _apply(omega, res_body) * w[:, None]
    score = (g[:, :, None] * z[:, None, :]).reshape(len(z), -1)
    ids, inverse = np.unique(blocks[w > 0], return_inverse=True)
    sums = np.zeros((len(ids), score.shape[1]))
    np.add.at(sums, inverse, score[w > 0])
    meat = sums.T @ sums * len(ids) / max(len(ids) - 1, 1)
    inv = np.linalg.inv(n_mat)
    return inv @ meat @ inv, len(ids)


def fit_reference(
    mag: np.ndarray,
    quat: np.ndarray,
    field_ned_ut: np.ndarray,
    motor: np.ndarray | None = None,
    motor_names: tuple[str, ...] = (),
    *,
    loss: str = "huber",
    density: bool = False,
    times: np.ndarray | None = None,
) -> ReferenceFit:
    """Fit W, c and k to raw samples ``mag`` (N, 3, any units) at attitudes ``quat`` (N, 4, body to NED,
    scalar first) in the field ``field_ned_ut`` (3,) µT NED, with motor channels ``motor`` (N, m) named
    ``motor_names``. ``times`` (N,) s group the samples into blocks for the covariance. Raises
    :class:`CalibrationError` when there are too few samples or the regressors are degenerate."""
    mag = np.asarray(mag, dtype=float)
    motor = np.zeros((len(mag), 0)) if motor is None else np.asarray(motor, dtype=float).reshape(len(mag), -1)
    p = 4 + motor.shape[1]
    if len(mag) < MIN_SAMPLES_PER_PARAM * 3 * p:
        raise CalibrationError(
            f"{len(mag)} samples are too few for the reference fit's {3 * p} parameters "
            f"(at least {MIN_SAMPLES_PER_PARAM * 3 * p})",
            hint="use a longer stretch of the log ({param:time_from}), or the whole flight",
        )
    rotation = body_to_ned(quat)
    h = rotation.inv().apply(np.asarray(field_ned_ut, dtype=float))
    rot = rotation.as_matrix()
    prior = density_weights(h) if density else np.ones(len(mag))
    z, _, t = _design(h, motor)
    if np.linalg.matrix_rank(z) < p:
        raise CalibrationError(
            "the regressors are degenerate: the attitude does not vary or a motor channel is constant",
            hint="use a stretch of the log where the vehicle turns; --motor none when the current or throttle is constant",
        )
    theta_s, sigma, keep, w = _solve(z, mag, rot, t, prior, loss != "linear")
    if keep.sum() < MIN_SAMPLES_PER_PARAM * 3 * p:
        raise CalibrationError(
            f"only {int(keep.sum())} of {len(mag)} samples agree with the reference fit",
            hint="the attitude, the place or the magnetometer stream do not belong together (wrong instance?)",
        )
    omega = _omega(_mapping(theta_s, t, rot), sigma)
    n_mat, _ = _normal(z, omega, w, mag)
    res_sensor = z @ theta_s.reshape(3, -1).T - mag
    cov_s, n_blocks = _sandwich(z, res_sensor, omega, w, _blocks(len(z), times), n_mat)
    # Back to the original regressors (θ_j = T θ̃_j per sensor axis), then to the forward model.
    big_t = np.kron(np.eye(3), t)
    theta_i = big_t @ theta_s
    if abs(np.linalg.det(theta_i.reshape(3, p)[:, :3])) < 1e-12 * np.linalg.norm(theta_i.reshape(3, p)[:, :3]) ** 3:
        raise CalibrationError(
            "the log does not determine the calibration: the fitted matrix is singular (the attitude barely changed, "
            "or the magnetometer does not follow it)",
            hint="use a stretch of the log with turns through every heading and some tilt",
        )
    jac = _forward_jacobian(theta_i, p) @ big_t
    theta = _forward(theta_i, p)
    cov = jac @ cov_s @ jac.T
    fisher_cov = jac @ np.linalg.inv(n_mat) @ jac.T
    rows = theta.reshape(3, p)
    wmat, d, k = rows[:, :3], rows[:, 3], rows[:, 4:]
    offset = -np.linalg.solve(wmat, d)
    raw = regressors(mag, motor)
    fit = ReferenceFit(
        matrix=wmat,
        offset=offset,
        motor=k,
        motor_names=tuple(motor_names),
        theta=theta,
        covariance=cov,
        names=parameter_names(tuple(motor_names)),
        sigma_ned=sigma,
        inliers=keep,
        weights=w,
        n_blocks=n_blocks,
    )
    fit.inflation = float(
        np.sqrt(
            heading_variance(fit, raw, rotation, field_ned_ut, cov).mean()
            / max(heading_variance(fit, raw, rotation, field_ned_ut, fisher_cov).mean(), 1e-300)
        )
    )
    fit.bic["n"] = int(keep.sum())
    return fit


def heading_rows(raw: np.ndarray, rot: Rotation, field_ned_ut) -> np.ndarray:
    """Rows g_i (N, 3p) with δψ_i = g_i·δθ (rad): the heading error that a parameter error δθ causes at
    each sample, ``raw`` (N, p) = [v, 1, x], with the true tilt (the heading of the horizontal part of
    the calibrated field, rotated to NED)."""
    f = np.asarray(field_ned_ut, dtype=float)
    horizontal = np.hypot(f[0], f[1])
    east_of_field = np.array([-f[1], f[0], 0.0]) / horizontal**2
    e_body = rot.inv().apply(east_of_field)
    return (e_body[:, :, None] * raw[:, None, :]).reshape(len(raw), -1)


def heading_variance(fit: ReferenceFit, raw, rot: Rotation, field_ned_ut, cov: np.ndarray) -> np.ndarray:
    """Predicted variance (N,) rad² of the heading at each sample from the parameter covariance ``cov``."""
    sub = slice(None, None, max(1, len(raw) // 4000))
    g = heading_rows(raw[sub], rot[sub], field_ned_ut)
    return np.einsum("np,pq,nq->n", g, cov, g)


def heading_error_deg(b_body: np.ndarray, quat: np.ndarray, field_ned_ut) -> np.ndarray:
    """Heading error (N,) deg of a body-frame field estimate against the reference: the angle from the
    horizontal part of F to that of R_i b_i (NED), positive clockwise seen from above."""
    b_ned = body_to_ned(quat).apply(b_body)
    f = np.asarray(field_ned_ut, dtype=float)
    ang = np.arctan2(b_ned[:, 1], b_ned[:, 0]) - np.arctan2(f[1], f[0])
    return np.degrees((ang + np.pi) % (2 * np.pi) - np.pi)


def regressors(mag: np.ndarray, motor: np.ndarray | None) -> np.ndarray:
    """[v, 1, x] (N, p) in original units."""
    motor = np.zeros((len(mag), 0)) if motor is None else np.asarray(motor, dtype=float).reshape(len(mag), -1)
    return np.hstack([np.asarray(mag, dtype=float), np.ones((len(mag), 1)), motor])


def bic(fit: ReferenceFit) -> float:
    """Schwarz's criterion n log det Σ̂ + p log n of a fit (p = 3·(4 + m) parameters), with n the number of
    independent samples: the inliers divided by the variance inflation of the time-correlated errors
    (``fit.inflation``²), since correlated residuals would otherwise make any extra term look significant."""
    n = int(fit.inliers.sum()) / max(fit.inflation**2, 1.0)
    return float(n * np.log(np.linalg.det(fit.sigma_ned)) + len(fit.theta) * np.log(n))


def motor_significance(fit: ReferenceFit) -> float:
    """Wald statistic kᵀ C_k⁻¹ k of the motor coefficients (with the sandwich covariance C_k)."""
    idx = [i for i, n in enumerate(fit.names) if n.startswith("k_")]
    if not idx:
        return 0.0
    k = fit.theta[idx]
    return float(k @ np.linalg.solve(fit.covariance[np.ix_(idx, idx)], k))


def choose_motor(
    mag, quat, field_ned_ut, channels: dict[str, np.ndarray], *, loss="huber", density=False, times=None
) -> tuple[ReferenceFit, dict[str, float]]:
    """Fit without motor terms and with each channel in ``channels`` (name → (N,) values) and keep the best
    by Schwarz's criterion in its Wald form, −kᵀC_k⁻¹k + p log n (0 for no motor term; n the independent
    samples, as in :func:`bic`): with the sandwich covariance it stays honest when the attitude's errors are
    correlated in time, where the likelihood form picks terms that only fit the correlated noise. Returns
    the chosen fit and the criterion of each candidate ("none", names...)."""
    candidates = {"none": None, **{name: np.asarray(v, dtype=float)[:, None] for name, v in channels.items()}}
    fits, scores = {}, {}
    for name, x in candidates.items():
        try:
            f = fit_reference(
                mag, quat, field_ned_ut, x, () if x is None else (name,), loss=loss, density=density, times=times
            )
        except CalibrationError:
            if name == "none":
                raise
            continue
        n = int(f.inliers.sum()) / max(f.inflation**2, 1.0)
        fits[name] = f
        scores[name] = 0.0 if x is None else float(-motor_significance(f) + 3 * np.log(n))
    best = min(scores, key=lambda name: scores[name])
    fits[best].bic = {**scores, "n": fits[best].bic.get("n")}
    return fits[best], scores
