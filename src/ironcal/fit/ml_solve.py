"""The iterations of the maximum-likelihood fit, over the samples in chunks.

A :class:`Problem` holds the fixed data of one fit (samples, basis, specific force, priors) and
evaluates its residuals (:func:`ironcal.fit.ml_residuals.residuals`) block by block: the normal
equations JᵀWJ (p, p) and JᵀWr (p,) are accumulated over chunks of :data:`CHUNK` samples, so memory is
a few N-vectors and never an N×p Jacobian. On it run

* :meth:`Problem.solve`, Levenberg–Marquardt with the scales and kept samples fixed;
* :meth:`Problem.rescale`, the robust flags of gross errors (beyond ``OUTLIER_Z`` robust σ) and the
  least-squares scales of what is kept;
* :meth:`Problem.gauss_newton`, plain Gauss–Newton steps to finish a fit that started near its optimum
  (one pass over all samples per step), falling back to Levenberg–Marquardt if a step goes uphill.
"""

from dataclasses import dataclass, field

import numpy as np

from ironcal.errors import CalibrationError
from ironcal.fit.ml_residuals import (
    _Layout,
    _Point,
    _State,
    dip_jacobian,
    evaluate,
    field_factors,
    field_map,
    jacobians,
    magnitude_jacobian,
    matrix_rotvec,
)
from ironcal.fit.robust import OUTLIER_Z, loss_rho, loss_weights, mad_scale

MAX_ITER = 40
#: Samples per block of the passes over the data: 16 384 × p Jacobian entries (1.2 MB for p = 9). Small
#: enough that OpenBLAS runs the block's matrix products on one thread: with 65 536 it starts its
#: thread pool, which on a busy 2-core machine costs about twice the CPU time for the same result.
CHUNK = 16384
#: Gauss–Newton stops after a step δ once what is left of the distance to the optimum, in standard errors
#: (|δ|_H = √(δᵀHδ), H the information matrix), is predicted below this: either |δ|_H itself is, or
#: ρ·|δ|_H is, with the contraction ρ = |δ|_H / |δ_previous|_H of the last two steps (near 10⁻³ for the
#: full model, 10⁻² for a model too simple for the data; ``bench/fit_scaling.py`` measures the result).
GN_REMAINING = 1e-4


@dataclass
class Scales:
    """Residual scales (σ_mag input units, σ_dip) and the samples each kind of residual keeps."""

    sig_m: float
    sig_d: float | None
    mag_ok: np.ndarray
    dip_ok: np.ndarray | None


@dataclass(eq=False)
class Problem:
    """The fixed data of one fit: samples (D, N), basis, specific force (3, N), layout, weights, priors."""

    mag_t: np.ndarray
    b: np.ndarray
    force_t: np.ndarray | None
    lay: _Layout
    prior: np.ndarray  # (N,) sample weights
    prior_h: np.ndarray  # (p,) prior information of each parameter (rotation, accelerometer bias)
    rot0: np.ndarray  # (3, 3) the prior's centre for the rotation
    floor: float  # smallest σ_mag, input units (noise-free data)
    #: The last state evaluated and its point, when the samples fit in one block (see :meth:`points`).
    _last: tuple[tuple, _Point] | None = field(default=None, init=False, repr=False)
    _last_prior: tuple[tuple, np.ndarray] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        #: Every sample weighs 1 (no prior weights): Σ w·prior JJᵀ is then Σ w JJᵀ.
        self.unit_prior = bool(np.all(self.prior == 1.0))

    @property
    def n(self) -> int:
        return self.mag_t.shape[1]

    def points(self, st: _State):
        """(slice, point of :func:`ironcal.fit.ml_residuals.evaluate`) for each chunk of samples at ``st``.

        With one chunk the point of the last state evaluated is kept: the iterations evaluate each state
        several times (its cost when tried, then its normal equations, its residuals for the flags), and
        only its Jacobians are new."""
        single = self.n <= CHUNK
        if single:
            key = _state_key(st)
            if self._last is not None and self._last[0] == key:
                yield slice(0, self.n), self._last[1]
                return
        for i in range(0, self.n, CHUNK):
            sl = slice(i, min(i + CHUNK, self.n))
            force = None if self.force_t is None else self.force_t[:, sl]
            point = evaluate(self.mag_t[:, sl], self.b, st, force, self.lay)
            if single:
                self._last = (key, point)
            yield sl, point

    def take(self, index: slice) -> "Problem":
        """The same problem on the samples ``index`` selects (contiguous copies)."""
        force = None if self.force_t is None else np.ascontiguousarray(self.force_t[:, index])
        return Problem(
            np.ascontiguousarray(self.mag_t[:, index]),
            self.b,
            force,
            self.lay,
            self.prior[index],
            self.prior_h,
            self.rot0,
            self.floor,
        )

    def blocks(self, st: _State, jacobian: bool = True):
        """(slice, r_mag, J_mag, r_dip, J_dip) for each chunk of samples (see ``residuals``)."""
        for sl, pt in self.points(st):
            j_mag, j_dip = jacobians(pt, self.b, st, self.lay) if jacobian else (None, None)
            yield sl, pt.r_mag, j_mag, pt.r_dip, j_dip

    def residuals(self, st: _State) -> tuple[np.ndarray, np.ndarray | None]:
        """Magnitude residuals (N,) input units and dip residuals (N,) or None, without Jacobians."""
        rm = np.empty(self.n)
        rd = None if self.force_t is None else np.empty(self.n)
        for sl, r_m, _, r_d, _ in self.blocks(st, jacobian=False):
            rm[sl] = r_m
            if rd is not None:
                rd[sl] = r_d
        return rm, rd

    def prior_offset(self, st: _State) -> np.ndarray:
        """Parameter offsets from the priors' centres (zero where there is no prior); kept for the last
        state (its cost, then its normal equations)."""
        key = _state_key(st)
        if self._last_prior is None or self._last_prior[0] != key:
            self._last_prior = (key, self._prior_offset(st))
        return self._last_prior[1]

    def _prior_offset(self, st: _State) -> np.ndarray:
        off = np.zeros(self.lay.size)
        if self.lay.rot:
            i = self.lay.start("rot")
            off[i : i + 3] = matrix_rotvec(st.rotation @ self.rot0.T)
        if self.lay.bias:
            i = self.lay.start("bias")
            off[i : i + 3] = st.bias
        return off

    def _prior_cost(self, st: _State) -> float:
        return float(0.5 * np.sum(self.prior_h * self.prior_offset(st) ** 2))

    def cost(self, st: _State, sc: Scales, loss: str) -> float:
        """Σ weight · ρ(r/σ) over the kept samples, plus the priors."""
        total = 0.0
        for sl, rm, _, rd, _ in self.blocks(st, jacobian=False):
            total += self._kept_cost(rm, sc.mag_ok[sl], sc.sig_m, sl, loss)
            if rd is not None:
                assert sc.dip_ok is not None and sc.sig_d is not None  # dip residuals come with their scales
                total += self._kept_cost(rd, sc.dip_ok[sl], sc.sig_d, sl, loss)
        return float(total + self._prior_cost(st))

    def _kept_cost(self, r: np.ndarray, ok: np.ndarray, sig: float, sl: slice, loss: str) -> float:
        """Σ prior ρ(r/σ) over the kept samples ``ok`` of the block ``sl`` (residuals ``r``)."""
        rho = loss_rho(r[ok] / sig, loss)
        return float(np.sum(rho if self.unit_prior else self.prior[sl][ok] * rho))

    def accumulate(self, st: _State, sc: Scales, loss: str = "linear", with_cost: bool = True) -> "Sums":
        """One pass over the samples at ``st``: the sums of :class:`Sums`, with the IRLS weights of ``loss``
        (the cost only ``with_cost``, else nan).

        Field-space magnitude residuals (``lay.field``) are summed as Σ w F Fᵀ and Σ F w r over the factors
        of :func:`ironcal.fit.ml_residuals.field_factors`, mapped to JᵀWJ and JᵀWr once at the end; the
        others (and the dip residuals) through their Jacobians, the magnitude's over its non-zero rows
        (centre and shape)."""
        lay, p = self.lay, self.lay.size
        out = Sums(np.empty(self.n), None if self.force_t is None else np.empty(self.n))
        m = lay.dim + len(self.b) + 1 if lay.field else lay.dim + lay.k  # rows of the magnitude's sums
        mag = _Accumulator(m)
        dip = _Accumulator(p) if self.force_t is not None else None
        for sl, pt in self.points(st):
            out.rm[sl] = pt.r_mag
            prior = None if self.unit_prior else self.prior[sl]
            j = field_factors(pt, self.b) if lay.field else magnitude_jacobian(pt, self.b, lay)[:m]
            mag.add(j, pt.r_mag, sc.mag_ok[sl], sc.sig_m, prior, loss, with_cost)
            if dip is not None:
                assert out.rd is not None and pt.r_dip is not None and sc.dip_ok is not None and sc.sig_d is not None
                out.rd[sl] = pt.r_dip
                dip.add(dip_jacobian(pt, self.b, st, lay), pt.r_dip, sc.dip_ok[sl], sc.sig_d, prior, loss, with_cost)
        if lay.field:
            a = field_map(pt, self.b, lay)
            out.gram["mag"], out.gram2["mag"], out.jr["mag"] = a @ mag.gram @ a.T, a @ mag.gram2 @ a.T, a @ mag.jr
        else:
            out.gram["mag"], out.gram2["mag"], out.jr["mag"] = np.zeros((p, p)), np.zeros((p, p)), np.zeros(p)
            out.gram["mag"][:m, :m], out.gram2["mag"][:m, :m], out.jr["mag"][:m] = mag.gram, mag.gram2, mag.jr
        if dip is not None:
            out.gram["dip"], out.gram2["dip"], out.jr["dip"] = dip.gram, dip.gram2, dip.jr
        cost = mag.cost + (0.0 if dip is None else dip.cost)
        out.cost = cost + self._prior_cost(st) if with_cost else np.nan
        return out

    def normal_equations(self, st: _State, sc: Scales, loss: str) -> tuple[np.ndarray, np.ndarray]:
        """The IRLS Gauss–Newton matrix (p, p) and gradient (p,) at ``st``, accumulated chunk by chunk."""
        sums = self.accumulate(st, sc, loss, with_cost=False)
        return sums.information(sc, self.prior_h), sums.gradient(sc) + self.prior_h * self.prior_offset(st)

    def solve(self, st: _State, sc: Scales, loss: str) -> tuple[_State, int]:
        """Levenberg–Marquardt from ``st`` with scales and kept samples fixed; returns the state and iterations."""
        lam, current = 1e-4, self.cost(st, sc, loss)
        for iteration in range(1, MAX_ITER + 1):
            h, grad = self.normal_equations(st, sc, loss)
            diag = np.diag(h).copy()
            diag[diag <= 0] = 1.0
            while True:
                try:
                    delta = np.linalg.solve(h + lam * np.diag(diag), -grad)
                except np.linalg.LinAlgError:
                    delta = None
                if delta is not None and -grad @ delta <= 1e-12 * max(current, 1.0):
                    return st, iteration  # converged: the local model promises no further decrease
                if delta is not None and np.isfinite(delta).all():
                    trial = st.step(delta, self.lay)
                    try:
                        new = self.cost(trial, sc, loss)
                    except CalibrationError:
                        new = np.inf
                    if new <= current:
                        break
                lam *= 10.0
                if lam > 1e12:
                    return st, iteration
            decrease = current - new
            st, current, lam = trial, new, max(lam / 10.0, 1e-12)
            if decrease <= 1e-6 + 1e-10 * current:  # χ²/2 units: statistically nothing left
                return st, iteration
        return st, MAX_ITER

    def gauss_newton(self, st: _State, sc: Scales) -> tuple[_State, int, "Sums | None"]:
        """Least-squares Gauss–Newton steps from ``st`` (near the optimum) until the distance left is
        predicted below :data:`GN_REMAINING` standard errors; one pass over the samples per step.

        Returns the state, the iterations and the sums of the last pass (at the state before the last
        step, which moved the estimate by less than :data:`GN_REMAINING` standard errors' worth of
        information); a step that raises the cost, or a singular matrix, hands over to :meth:`solve` from
        the last good state, and then no sums are returned."""
        previous, current, last = st, np.inf, np.inf
        for iteration in range(1, MAX_ITER + 1):
            try:
                sums = self.accumulate(st, sc)
            except CalibrationError:
                sums = None
            if sums is None or not sums.cost <= current + 1e-9 * abs(current):
                state, k = self.solve(previous, sc, "linear")
                return state, iteration + k, None
            h = sums.information(sc, self.prior_h)
            grad = sums.gradient(sc) + self.prior_h * self.prior_offset(st)
            try:
                delta = np.linalg.solve(h, -grad)
            except np.linalg.LinAlgError:
                state, k = self.solve(st, sc, "linear")
                return state, iteration + k, None
            previous, current = st, sums.cost
            st = st.step(delta, self.lay)
            size = float(np.sqrt(max(-grad @ delta, 0.0)))
            if size <= GN_REMAINING or (last < np.inf and size * size / last <= GN_REMAINING):
                return st, iteration, sums
            last = size
        return st, MAX_ITER, None

    def rescale(self, st: _State, sc: Scales, usable: np.ndarray | None, robust: bool) -> tuple[Scales, bool]:
        """Flag gross errors with the robust scales, then least-squares scales of what is kept.

        Returns the new scales and whether the kept samples changed.
        """
        rm, rd = self.residuals(st)
        mag_ok, dip_ok = np.ones(len(rm), dtype=bool), sc.dip_ok
        if robust:
            mag_ok = np.abs(rm) < OUTLIER_Z * max(mad_scale(rm[sc.mag_ok]), self.floor)
            if rd is not None:
                dip_ok = usable & (np.abs(rd) < OUTLIER_Z * max(mad_scale(rd[sc.dip_ok]), 1e-9))
        same_dip = rd is None or (dip_ok is not None and sc.dip_ok is not None and np.array_equal(dip_ok, sc.dip_ok))
        changed = not (np.array_equal(mag_ok, sc.mag_ok) and same_dip)
        if mag_ok.sum() < self.lay.size + 1:
            raise CalibrationError(
                f"only {int(mag_ok.sum())} of {len(rm)} samples agree with the fit, fewer than "
                f"its {self.lay.size} parameters: the samples do not lie on one ellipsoid "
                f"(or ellipse)",
                hint="turn the device slowly through all orientations, away from magnets and "
                "steel (a few poses held still are not enough)",
            )
        sig_d = sc.sig_d
        if rd is not None and dip_ok is not None and dip_ok.any():
            sig_d = float(np.sqrt(np.mean(rd[dip_ok] ** 2)))
        return Scales(max(float(np.sqrt(np.mean(rm[mag_ok] ** 2))), self.floor), sig_d, mag_ok, dip_ok), changed


def _state_key(st: _State) -> tuple:
    """What a state's residuals depend on, as a hashable value (a state may be changed in place)."""
    return (st.centre.tobytes(), st.coeffs.tobytes(), st.rotation.tobytes(), st.bias.tobytes(), st.sin_incl)


@dataclass
class Sums:
    """What one pass over the samples accumulates, per kind of residual ("mag", "dip"), over the kept
    samples with weights w (prior weight × IRLS weight), unscaled by the residual scales: ``gram`` Σ w JJᵀ
    and ``gram2`` Σ w·prior JJᵀ (p, p) (the sandwich's middle), ``jr`` Σ w J r (p,); ``cost`` Σ prior ρ(r/σ)
    plus the priors (nan when :meth:`Problem.accumulate` was not asked for it); ``rm``, ``rd`` the residuals
    (N,) of every sample."""

    rm: np.ndarray
    rd: np.ndarray | None
    gram: dict = field(default_factory=dict)
    gram2: dict = field(default_factory=dict)
    jr: dict = field(default_factory=dict)
    cost: float = 0.0

    def _scaled(self, table: dict, sc: Scales, power: int):
        total = table["mag"] / sc.sig_m**power
        if "dip" in table:
            assert sc.sig_d is not None  # "dip" sums need σ_dip
            total = total + table["dip"] / sc.sig_d**power
        return total

    def information(self, sc: Scales, prior_h: np.ndarray, sandwich: bool = False) -> np.ndarray:
        """Σ over kinds of Σ w JJᵀ / σ² (``sandwich``: the w·prior sums) plus the priors' information (p, p)."""
        return self._scaled(self.gram2 if sandwich else self.gram, sc, 2) + np.diag(prior_h)

    def gradient(self, sc: Scales) -> np.ndarray:
        """Σ over kinds of Σ w J r / σ² (p,), without the priors."""
        return self._scaled(self.jr, sc, 2)


class _Accumulator:
    """The sums of one kind of residual over the blocks: Σ w JJᵀ, Σ w·prior JJᵀ (m, m), Σ w J r (m,) and
    Σ prior ρ(r/σ), for rows J (m, N) (a Jacobian's or factors')."""

    def __init__(self, m: int):
        self.gram, self.gram2, self.jr, self.cost = np.zeros((m, m)), np.zeros((m, m)), np.zeros(m), 0.0

    def add(self, j, r, ok, sig: float, prior: np.ndarray | None, loss: str, with_cost: bool) -> None:
        """One block: rows ``j`` (m, N), residuals ``r`` (N,), kept samples ``ok`` (N,) bool, scale ``sig``,
        prior weights (N,) or None when every sample weighs 1."""
        z = r / sig
        kept = ok * 1.0 if prior is None else prior * ok
        w = _irls_weights(kept, z, loss)
        gram = _weighted_gram(j, w)
        self.gram += gram
        self.gram2 += gram if prior is None else _weighted_gram(j, w * prior)
        self.jr += j @ (w * r)
        if with_cost:
            self.cost += float(np.sum(kept * loss_rho(z, loss)))


def _irls_weights(kept: np.ndarray, z: np.ndarray, loss: str) -> np.ndarray:
    """The weights (N,) of the kept samples (``kept`` their prior weights, 0 where left out) for
    normalised residuals ``z`` (N,): ``kept`` itself for least squares (its IRLS weights are 1)."""
    return kept if loss == "linear" else kept * loss_weights(z, loss)


def _weighted_gram(j: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Σₙ wₙ jₙ jₙᵀ (p, p) for columns j (p, N) and weights w (N,); one matrix product when w is uniform."""
    if len(w) and w.min() == w.max():
        return (j @ j.T) * w[0]
    return (j * w) @ j.T
