"""The maximum-likelihood fit's model: its parameters, residuals and their analytic Jacobians.

See :mod:`ironcal.fit.ml` for the model (w = R S (v − c) on the unit sphere), the two kinds of residual
(field magnitude, dip angle) and the noise models. :func:`residuals` evaluates them for any block of
samples, so that the fit can run over a recording in chunks and keep no N×p Jacobian. Rotations are
3×3 matrices; :func:`rotvec_matrix` and :func:`matrix_rotvec` convert to and from rotation vectors
(radians) with numpy alone.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from ironcal.errors import CalibrationError
from ironcal.fit.models import coefficient_names, shape_matrix


def rotvec_matrix(rotvec: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a rotation vector (3,), radians (Rodrigues' formula
    I + (sin θ/θ) K + ((1 − cos θ)/θ²) K², K = [v]×, K² = v vᵀ − θ² I), in Python floats."""
    x, y, z = np.asarray(rotvec, dtype=float).tolist()
    square = x * x + y * y + z * z
    if not math.isfinite(square):  # (as numpy's sine of infinity: no rotation at all)
        return np.full((3, 3), np.nan)
    angle = math.sqrt(square)
    if angle < 1e-6:  # series: sin θ/θ and (1 − cos θ)/θ² to O(θ⁴), below rounding here
        a, b = 1.0 - square / 6.0, 0.5 - square / 24.0
    else:
        a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
    bx, by = b * x, b * y
    return np.array(
        [
            [1.0 - b * (y * y + z * z), bx * y - a * z, bx * z + a * y],
            [bx * y + a * z, 1.0 - b * (x * x + z * z), by * z - a * x],
            [bx * z - a * y, by * z + a * x, 1.0 - b * (x * x + y * y)],
        ]
    )


def matrix_rotvec(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector (3,), radians, angle in [0, π], of a rotation matrix (3, 3).

    Through the unit quaternion (Shepperd's choice of the largest component, stable at every angle),
    in Python floats (numpy's calls cost more than the arithmetic on nine numbers).
    """
    r = np.asarray(rotation, dtype=float).tolist()
    trace = r[0][0] + r[1][1] + r[2][2]
    if not math.isfinite(trace):
        return np.full(3, np.nan)
    candidates = [trace, r[0][0], r[1][1], r[2][2]]
    i = candidates.index(max(candidates))
    if i == 0:
        w = 0.5 * math.sqrt(1.0 + trace)
        q = [(r[2][1] - r[1][2]) / (4.0 * w), (r[0][2] - r[2][0]) / (4.0 * w), (r[1][0] - r[0][1]) / (4.0 * w)]
    else:
        a, b, c = i - 1, i % 3, (i + 1) % 3
        q = [0.0, 0.0, 0.0]
        q[a] = 0.5 * math.sqrt(1.0 + 2.0 * r[a][a] - trace)
        q[b] = (r[b][a] + r[a][b]) / (4.0 * q[a])
        q[c] = (r[c][a] + r[a][c]) / (4.0 * q[a])
        w = (r[c][b] - r[b][c]) / (4.0 * q[a])
    if w < 0:
        w, q = -w, [-x for x in q]
    s = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    return np.array(q) * (2.0 * math.atan2(s, w) / s) if s > 0 else 2.0 * np.array(q) / w


def minimal_rotation(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) turning the unit vector ``start`` (3,) onto the unit vector ``end`` (3,)
    (about their common normal; identity when they coincide, undefined when they are opposite)."""
    axis = np.cross(start, end)
    s = float(np.sqrt(axis @ axis))
    if s == 0:
        return np.eye(3)
    return rotvec_matrix(axis * (np.arctan2(s, float(start @ end)) / s))


@dataclass
class _Layout:
    """Which parameter groups are fitted, and where their columns are."""

    dim: int
    k: int
    rot: bool
    bias: bool
    incl: bool
    field: bool = False  # field-space magnitude residuals (see fit_ml's ``noise``)

    @property
    def size(self) -> int:
        return self.dim + self.k + 3 * self.rot + 3 * self.bias + self.incl

    def start(self, group: str) -> int:
        """The first column of ``group`` ("c", "a", "rot", "bias", "incl")."""
        return self._starts[group]

    @functools.cached_property
    def _starts(self) -> dict[str, int]:
        order = [("c", self.dim), ("a", self.k), ("rot", 3 * self.rot), ("bias", 3 * self.bias), ("incl", self.incl)]
        starts, i = {}, 0
        for name, size in order:
            starts[name] = i
            i += size
        return starts


@dataclass
class _State:
    centre: np.ndarray
    coeffs: np.ndarray
    rotation: np.ndarray
    bias: np.ndarray
    sin_incl: float

    def step(self, delta: np.ndarray, lay: _Layout) -> "_State":
        rotation, bias, sin_incl = self.rotation, self.bias, self.sin_incl
        if lay.rot:
            i = lay.start("rot")
            rotation = rotvec_matrix(delta[i : i + 3]) @ rotation
        if lay.bias:
            i = lay.start("bias")
            bias = bias + delta[i : i + 3]
        if lay.incl:
            sin_incl = sin_incl + delta[lay.start("incl")]
        return _State(
            self.centre + delta[: lay.dim], self.coeffs + delta[lay.dim : lay.dim + lay.k], rotation, bias, sin_incl
        )


def parameter_names(model: str, dim: int, rot: bool = False, bias: bool = False, incl: bool = False) -> list[str]:
    """Names of the parameters in the order of the Jacobian's columns."""
    axes = "xyz"[:dim] if dim == 3 else "uv"
    names = [f"c_{a}" for a in axes] + coefficient_names(model, axes)
    names += ["rot_x", "rot_y", "rot_z"] if rot else []
    names += ["acc_bias_x", "acc_bias_y", "acc_bias_z"] if bias else []
    return names + (["sin_I"] if incl else [])


@dataclass
class _Point:
    """The residuals of one block of samples at one state, with what their Jacobians need (see
    :func:`evaluate`): ``y`` = v − c and ``uh`` = û (D, N), ``n`` = |S y| and ``e`` = n − 1 (N,), ``s`` S
    (D, D), ``g`` the factor of the magnitude residual (a number with ``lay.field``, else (N,)) and
    ``grad`` Sᵀ û (D, N) or None; with a force, ``down`` d and ``rd`` Rᵀ d (3, N), ``xn`` |f − b|,
    ``cos_ud`` û · Rᵀ d (N,); ``r_mag`` (N,) input units and ``r_dip`` (N,) or None the residuals."""

    y: np.ndarray
    s: np.ndarray
    uh: np.ndarray
    n: np.ndarray
    e: np.ndarray
    g: float | np.ndarray
    grad: np.ndarray | None
    r_mag: np.ndarray
    down: np.ndarray | None = None
    rd: np.ndarray | None = None
    xn: np.ndarray | None = None
    cos_ud: np.ndarray | None = None
    r_dip: np.ndarray | None = None


def det_small(s: np.ndarray) -> np.float64:
    """det S of a (D, D) matrix, D ≤ 3 written out (numpy's LU costs more than the sum on 3×3); a numpy
    number, so that dividing by a zero determinant gives infinity as numpy's did, not ZeroDivisionError."""
    if s.shape == (3, 3):
        (a, b, c), (d, e, f), (g, h, i) = s.tolist()
        return np.float64(a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g))
    if s.shape == (2, 2):
        (a, b), (c, d) = s.tolist()
        return np.float64(a * d - b * c)
    return np.float64(np.linalg.det(s))


def _radius_trace(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """tr(S⁻¹Bₖ) (k,) for a shape S (D, D) and basis ``b`` (k, D, D): Σᵢⱼ (S⁻¹)ⱼᵢ (Bₖ)ᵢⱼ."""
    return b.reshape(len(b), -1) @ _inverse_small(s).T.ravel()


def _inverse_small(s: np.ndarray) -> np.ndarray:
    """S⁻¹ (D, D), 3×3 by its cofactors in Python floats (numpy's LU costs more than the arithmetic)."""
    if s.shape != (3, 3):
        return np.linalg.inv(s)
    (a, b, c), (d, e, f), (g, h, i) = s.tolist()
    co = [e * i - f * h, c * h - b * i, b * f - c * e, f * g - d * i, a * i - c * g, c * d - a * f]
    co += [d * h - e * g, b * g - a * h, a * e - b * d]
    det = a * co[0] + b * co[3] + c * co[6]
    if det == 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return np.array(co).reshape(3, 3) / det


def evaluate(mag_t, b, st: _State, force_t, lay: _Layout) -> _Point:
    """The residuals of samples ``mag_t`` (D, N) and specific force ``force_t`` (3, N) or None at ``st``,
    with what :func:`jacobians` needs (see :func:`residuals`)."""
    d = mag_t.shape[0]
    y = mag_t - st.centre[:, None]
    s = shape_matrix(st.coeffs, b)
    u = s @ y
    n = np.sqrt(np.einsum("in,in->n", u, u))
    if not n.min() > 0:
        raise CalibrationError("a sample sits exactly at the fitted centre", hint="check the data for zeros")
    uh = np.divide(u, n, out=u)
    grad = None
    g: float | np.ndarray
    if lay.field:
        g = abs(det_small(s)) ** (1.0 / d)  # one factor for every sample (and no gradient per sample)
    else:
        grad = s.T @ uh  # de/dv = Sᵀ û, (D, N)
        g = np.sqrt(np.einsum("in,in->n", grad, grad))
    e = n - 1.0
    point = _Point(y, s, uh, n, e, g, grad, e / g)
    if force_t is not None:
        x = force_t - st.bias[:, None]
        point.xn = np.sqrt(np.einsum("in,in->n", x, x))
        point.down = np.divide(x, -point.xn, out=x)
        point.rd = st.rotation.T @ point.down  # Rᵀ d, (3, N)
        point.cos_ud = np.einsum("in,in->n", uh, point.rd)
        point.r_dip = point.cos_ud - st.sin_incl
    return point


def jacobians(pt: _Point, b, st: _State, lay: _Layout) -> tuple[np.ndarray, np.ndarray | None]:
    """The Jacobians (p, N) of the magnitude and dip residuals (None without a force) at the point
    :func:`evaluate` gave for ``st`` (see :func:`residuals`)."""
    return magnitude_jacobian(pt, b, lay), None if pt.r_dip is None else dip_jacobian(pt, b, st, lay)


def magnitude_jacobian(pt: _Point, b, lay: _Layout) -> np.ndarray:
    """The Jacobian (p, N) of the magnitude residuals at a point of :func:`evaluate` (zero beyond the
    centre and shape rows)."""
    d, n_s = pt.y.shape
    y, s, uh, g = pt.y, pt.s, pt.uh, pt.g
    j_mag = np.empty((lay.size, n_s))
    j_mag[d + lay.k :] = 0.0
    if lay.field:  # one factor g: folded into the small matrices
        assert isinstance(g, float)  # (one radius for every sample)
        np.matmul(s.T / -g, uh, out=j_mag[:d])
        # the radius 1/g = det(S)^(-1/D) moves with S: ∂R/∂aₖ = −(R/D) tr(S⁻¹Bₖ)
        _shape_columns(b, uh, y, j_mag[d : d + lay.k], 1.0 / g, pt.e, _radius_trace(s, b) / (d * g))
    else:
        assert pt.grad is not None
        np.negative(pt.grad, out=j_mag[:d])
        _shape_columns(b, uh, y, j_mag[d : d + lay.k])
        j_mag[: d + lay.k] /= g
    return j_mag


def dip_jacobian(pt: _Point, b, st: _State, lay: _Layout) -> np.ndarray:
    """The Jacobian (p, N) of the dip residuals at a point of :func:`evaluate` with a force."""
    assert pt.rd is not None and pt.cos_ud is not None and pt.down is not None and pt.xn is not None
    assert pt.r_dip is not None
    d, n_s = pt.y.shape
    y, s, uh, down = pt.y, pt.s, pt.uh, pt.down
    q = (pt.rd - uh * pt.cos_ud) / pt.n
    j_dip = np.empty((lay.size, n_s))  # every row is written below: one per fitted parameter
    np.matmul(-s.T, q, out=j_dip[:d])
    _shape_columns(b, q, y, j_dip[d : d + lay.k])
    wh = st.rotation @ uh
    if lay.rot:
        i = lay.start("rot")
        _cross(wh, down, j_dip[i : i + 3])
    if lay.bias:
        i = lay.start("bias")
        rows = j_dip[i : i + 3]  # (ŵ − d (ŵ·d))/|f − b|, with ŵ·d = r_dip + sin I
        np.multiply(down, pt.r_dip, out=rows)
        np.subtract(wh, rows, out=rows)
        rows -= down * st.sin_incl
        rows /= pt.xn
    if lay.incl:
        j_dip[lay.start("incl")] = -1.0
    return j_dip


def residuals(mag_t, b, st: _State, force_t, lay: _Layout, jacobian: bool = True):
    """Magnitude residuals (N,) input units and dip residuals (N,) (or None), with Jacobians (p, N).

    ``mag_t`` (D, N) raw samples, ``force_t`` (3, N) specific force or None: column-major layouts,
    several times faster than (N, 3) for these element-wise sums. The Sampson factor g is held fixed
    in the magnitude Jacobian (its derivative multiplies the residual, which vanishes without noise);
    with ``lay.field`` it is 1/radius, radius = det(S)^(−1/D) (field-space residuals in input units),
    and the Jacobian is exact. The shape columns are ∂|S y|/∂aₖ = ûᵀ Bₖ y = vec(Bₖ) · vec(û yᵀ).
    """
    pt = evaluate(mag_t, b, st, force_t, lay)
    j_mag, j_dip = jacobians(pt, b, st, lay) if jacobian else (None, None)
    return pt.r_mag, j_mag, pt.r_dip, j_dip


def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a × b for columns a, b (3, N) (numpy's cross product, without its moves of the axis)."""
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(a[i], b[j], out=out[k])
        out[k] -= a[j] * b[i]


def field_factors(pt: _Point, b) -> np.ndarray:
    """For field-space magnitude residuals (``lay.field``): the factors
    F (D + k + 1, N) at the point :func:`evaluate` gave, whose map :func:`field_map` gives the Jacobian,
    J = A F.

    F stacks û (D rows), ûᵀ Bₖ y for each basis matrix (k rows) and e = |S y| − 1, so that
    JᵀWJ = A (Σ w F Fᵀ) Aᵀ and JᵀWr = A (Σ F w r): the normal equations without the Jacobian's scalings
    per sample (:meth:`ironcal.fit.ml_solve.Problem.accumulate`). The same numbers as :func:`jacobians`
    to rounding.
    """
    d, n_s = pt.y.shape
    f = np.empty((d + len(b) + 1, n_s))
    f[:d] = pt.uh
    _shape_columns(b, pt.uh, pt.y, f[d:-1])
    f[-1] = pt.e
    return f


def field_map(pt: _Point, b, lay: _Layout) -> np.ndarray:
    """The map A (p, D + k + 1) from the factors of :func:`field_factors` to the Jacobian of the residuals,
    at the same point of :func:`evaluate`.

    Rows: the centre, −Sᵀ/g on û; each shape coefficient aₖ, 1/g on ûᵀ Bₖ y and −(R/D) tr(S⁻¹Bₖ)·R on e
    (the radius R = 1/g moves with S, see :func:`residuals`); the other parameters' rows are zero.
    """
    d, k = lay.dim, len(b)
    s, g = pt.s, pt.g
    assert isinstance(g, float)  # field-space residuals: one radius
    a = np.zeros((lay.size, d + k + 1))
    a[:d, :d] = -s.T / g
    a[range(d, d + k), range(d, d + k)] = 1.0 / g
    a[d : d + k, -1] = -_radius_trace(s, b) / (d * g)
    return a


def _shape_columns(b, v, y, out, scale: float = 1.0, e=None, correction=None) -> None:
    """out[k] = scale · vᵀ Bₖ y − correction[k] · e for the basis ``b`` (k, D, D) and columns v, y (D, N).

    From the D² products vᵢ yⱼ (scaled first), each row the sum of those at the non-zero entries of Bₖ
    (one or two in ironcal's bases, three for the offset model's identity; all of them 1): a few
    element-wise sums instead of a matrix product per row.
    """
    d = len(v)
    products = (v[:, None, :] * y[None, :, :]).reshape(d * d, -1)  # vᵢ yⱼ at row D·i + j
    if scale != 1.0:
        products *= scale
    for k, entries in enumerate(_basis_entries(b.tobytes(), b.shape)):
        row = out[k]
        if not entries:
            row[:] = 0.0
        elif len(entries) == 1:
            row[:] = products[entries[0]]
        else:
            np.add(products[entries[0]], products[entries[1]], out=row)
            for i in entries[2:]:
                row += products[i]
    if correction is not None:
        out -= correction[:, None] * e


@functools.lru_cache(maxsize=16)
def _basis_entries(data: bytes, shape: tuple[int, ...]) -> tuple[tuple[int, ...], ...]:
    """The flat indices (D·i + j) of each basis matrix's non-zero entries, for a basis (k, D, D) given by
    its bytes and shape; every entry must be 1 (as in :func:`ironcal.fit.models.basis`)."""
    flat = np.frombuffer(data).reshape(shape[0], -1)
    if not np.all((flat == 0) | (flat == 1)):
        raise ValueError("the basis matrices' entries must be 0 or 1")
    return tuple(tuple(int(i) for i in np.flatnonzero(row)) for row in flat)
