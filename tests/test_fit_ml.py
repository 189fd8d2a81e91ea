"""Maximum-likelihood fit: analytic Jacobian, accuracy against the simulator's truth, the dip residual."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ellipsoid_data import ellipsoid_samples, random_distortion
from ironcal.fit.crb import crb, polar
from ironcal.fit.evaluation import heading_errors_deg, rms
from ironcal.fit.li_griffiths import fit_li_griffiths
from ironcal.fit.ml import Gravity, _Layout, _State, calibrated_jacobian, fit_ml, residuals
from ironcal.fit.models import basis
from ironcal.fit.uncertainty import heading_rms_deg
from ironcal.sim import Motion, random_sensor, simulate


def _sim(seed, motion="sphere", n=2000, **kw):
    rng = np.random.default_rng(seed)
    return simulate(random_sensor(rng), motion, n, seed=seed, **kw)


def _truth(tr):
    return tr.offset_uT, tr.matrix / tr.field_norm_uT


@pytest.mark.parametrize("with_gravity", [False, True])
def test_analytic_jacobian_matches_finite_differences(with_gravity):
    rng = np.random.default_rng(5)
    rec, _ = _sim(5, n=50)
    b = basis("full")
    lay = _Layout(3, 6, rot=with_gravity, bias=with_gravity, incl=with_gravity)
    st = _State(
        rng.normal(0, 5, 3),
        np.array([0.02, 0.025, 0.03, 0.001, -0.002, 0.003]),
        np.eye(3),
        np.array([0.01, -0.02, 0.01]),
        0.6,
    )
    force = rec.accel.T.copy() if with_gravity else None
    mag = rec.mag.T.copy()
    rm, jm, rd, jd = residuals(mag, b, st, force, lay)
    # The Sampson factor g is held fixed in the Jacobian, so differentiate e = r * g with g frozen.
    g = (np.linalg.norm((np.tensordot(st.coeffs, b, 1) @ (mag - st.centre[:, None])), axis=0) - 1) / rm
    for i in range(lay.size):
        step = np.zeros(lay.size)
        step[i] = 1e-7
        plus, minus = st.step(step, lay), st.step(-step, lay)
        rp, _, dp, _ = residuals(mag, b, plus, force, lay, jacobian=False)
        rn, _, dn, _ = residuals(mag, b, minus, force, lay, jacobian=False)
        gp = np.linalg.norm(np.tensordot(plus.coeffs, b, 1) @ (mag - plus.centre[:, None]), axis=0) - 1
        gn = np.linalg.norm(np.tensordot(minus.coeffs, b, 1) @ (mag - minus.centre[:, None]), axis=0) - 1
        assert np.allclose((gp - gn) / 2e-7 / g, jm[i], rtol=1e-4, atol=1e-6 * np.abs(jm[i]).max() + 1e-12)
        if with_gravity:
            assert np.allclose((dp - dn) / 2e-7, jd[i], rtol=1e-4, atol=1e-6 * np.abs(jd).max())


def test_full_sphere_fit_is_within_its_uncertainty_of_the_truth():
    rec, tr = _sim(11, n=3000)
    start = fit_li_griffiths(rec.mag)
    fit = fit_ml(rec.mag, "full", start.centre, start.shape)
    c, w = _truth(tr)
    z = (fit.centre - c) / np.sqrt(np.diag(fit.covariance)[:3])
    assert np.all(np.abs(z) < 5)
    # Up to a rotation the calibration is the truth: compare WᵀW.
    a_true = w.T @ w
    assert np.max(np.abs(fit.shape.T @ fit.shape - a_true)) < 5e-3 * np.max(np.abs(a_true))
    assert fit.sigma_mag == pytest.approx(0.4, rel=0.1)  # the simulated AK8963 noise, uT


def test_noise_free_data_give_back_the_calibration_exactly():
    rng = np.random.default_rng(2)
    sensor = random_sensor(rng, noise_uT=0.0, quantize=False)
    rec, tr = simulate(sensor, "sphere", 500, seed=2)
    start = fit_li_griffiths(rec.mag)
    fit = fit_ml(rec.mag, "full", start.centre, start.shape, loss="linear")
    c, w = _truth(tr)
    assert np.allclose(fit.centre, c, atol=1e-8)
    assert np.allclose(fit.shape, polar(w)[1], atol=1e-10)


def test_dip_residual_finds_the_rotation_and_the_inclination():
    rec, tr = _sim(3, n=3000)
    start = fit_li_griffiths(rec.mag)
    fit = fit_ml(
        rec.mag, "full", start.centre, start.shape, gravity=Gravity(rec.accel, np.ones(len(rec), dtype=bool), None)
    )
    c, w = _truth(tr)
    assert np.max(np.abs(fit.matrix - w)) < 2e-3 * np.max(np.abs(w))  # the rotation too, not only WᵀW
    sin_i = tr.field_ned_uT[2] / tr.field_norm_uT
    assert fit.sin_incl == pytest.approx(sin_i, abs=1e-3)
    assert np.allclose(fit.accel_bias, tr.sensor.imu.accel_bias_g, atol=5e-3)


def test_tilt_limited_with_accelerometer_reaches_the_bound():
    # ±10° of tilt: magnetometer-only fits cannot see the vertical; the dip residual can.
    actual, bounds, predicted = [], [], []
    for seed in range(6):
        rec, tr = _sim(20 + seed, Motion("tilt", tilt_deg=10), n=400)
        sin_i = tr.field_ned_uT[2] / tr.field_norm_uT
        start = fit_li_griffiths(rec.mag)
        fit = fit_ml(
            rec.mag, "full", start.centre, start.shape, gravity=Gravity(rec.accel, np.ones(len(rec), dtype=bool), sin_i)
        )
        c, w = _truth(tr)
        force = tr.attitude.inv().apply([0.0, 0.0, -1.0])
        bound = crb(tr.raw_noise_free_uT, c, w, 0.4, force_clean=force, accel_sigma_g=0.0025, sin_incl=sin_i)
        wb, gb = calibrated_jacobian(bound, tr.raw_noise_free_uT)
        bounds.append(heading_rms_deg(wb, gb, bound.covariance, down=-force))
        wf, gf = calibrated_jacobian(fit, tr.raw_noise_free_uT)
        predicted.append(heading_rms_deg(wf, gf, fit.covariance, down=-force))
        actual.append(rms(heading_errors_deg(wf, tr.field_body_uT, tr.attitude, tr.field_ned_uT)))
    bound, act, pred = (rms(np.array(x)) for x in (bounds, actual, predicted))
    assert bound < 0.3  # degrees
    assert act < 1.5 * bound
    assert 0.5 < pred / act < 2.0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), shift=st.floats(-1e4, 1e4), scale=st.floats(1e-3, 1e3))
def test_result_moves_with_the_input_units_and_origin(seed, shift, scale):
    rng = np.random.default_rng(seed)
    raw = ellipsoid_samples(random_distortion(rng), rng.uniform(-50, 50, 3), 300, rng, noise=0.4)
    start = fit_li_griffiths(raw)
    base = fit_ml(raw, "full", start.centre, start.shape)
    moved_raw = raw * scale + shift
    moved_start = fit_li_griffiths(moved_raw)
    moved = fit_ml(moved_raw, "full", moved_start.centre, moved_start.shape)
    assert np.allclose(moved.centre, base.centre * scale + shift, rtol=0, atol=1e-6 * scale * 50 + 1e-9 * abs(shift))
    assert np.allclose(moved.shape * scale, base.shape, rtol=1e-6, atol=1e-9 * np.abs(base.shape).max())


def test_converges_from_a_crude_start():
    rec, tr = _sim(9, n=1000)
    crude_centre = rec.mag.mean(axis=0)
    crude_a = np.eye(3) / np.mean(np.sum((rec.mag - crude_centre) ** 2, axis=1))
    fit = fit_ml(rec.mag, "full", crude_centre, crude_a)
    start = fit_li_griffiths(rec.mag)
    good = fit_ml(rec.mag, "full", start.centre, start.shape)
    assert np.allclose(fit.centre, good.centre, atol=1e-6) and np.allclose(fit.shape, good.shape, rtol=1e-6)


def test_field_residual_jacobian_is_exact():
    rec, _ = _sim(6, n=40)
    b = basis("full")
    lay = _Layout(3, 6, rot=False, bias=False, incl=False, field=True)
    st = _State(
        np.array([3.0, -2.0, 1.0]), np.array([0.021, 0.026, 0.03, 0.001, -0.002, 0.003]), np.eye(3), np.zeros(3), 0.0
    )
    mag = rec.mag.T.copy()
    _, jm, _, _ = residuals(mag, b, st, None, lay)
    for i in range(lay.size):
        step = np.zeros(lay.size)
        step[i] = 1e-7
        rp = residuals(mag, b, st.step(step, lay), None, lay, jacobian=False)[0]
        rn = residuals(mag, b, st.step(-step, lay), None, lay, jacobian=False)[0]
        assert np.allclose((rp - rn) / 2e-7, jm[i], rtol=1e-5, atol=1e-6 * np.abs(jm[i]).max())


def test_fewer_samples_than_parameters_are_refused_as_too_few():
    from ironcal.errors import CalibrationError

    rec, _ = _sim(8, n=12)
    start = fit_li_griffiths(rec.mag)
    gravity = Gravity(force=rec.accel, usable=np.ones(12, dtype=bool))
    with pytest.raises(CalibrationError, match="12 samples are too few for the 16 parameters"):
        fit_ml(rec.mag, "full", start.centre, start.shape, gravity=gravity)
    assert fit_ml(rec.mag, "full", start.centre, start.shape).inliers.all()  # 9 parameters: enough


def test_an_inclination_estimated_from_limited_tilts_is_a_warning_and_a_given_one_is_not_needed_for_it():
    # +-30 deg tilts: with the inclination estimated, noise biases it (about 1 deg) and the heading with it.
    from ironcal.fit.auto import fit_auto

    rec, tr = _sim(1000, Motion("tilt", tilt_deg=30), n=1000)
    estimated = fit_auto(rec.mag, accel=rec.accel)
    assert any("inclination was estimated" in w and "--inclination" in w for w in estimated.warnings)
    given = fit_auto(rec.mag, accel=rec.accel, sin_incl=tr.field_ned_uT[2] / tr.field_norm_uT)
    assert not any("inclination was estimated" in w for w in given.warnings)
    full_turn, _ = _sim(1000, Motion("sphere"), n=1000)
    assert not any("inclination" in w for w in fit_auto(full_turn.mag, accel=full_turn.accel).warnings)


@pytest.mark.parametrize("with_gravity", [False, True])
def test_accumulated_normal_equations_are_those_of_the_jacobian(with_gravity):
    """The passes over the samples (field factors for the magnitude, the point of a state kept between its
    cost and its normal equations) sum exactly what the explicit Jacobians give."""
    from ironcal.fit.ml import _setup
    from ironcal.fit.ml_solve import Scales
    from ironcal.fit.robust import loss_weights

    rec, _ = _sim(7, n=400)
    start = fit_li_griffiths(rec.mag)
    gravity = Gravity(force=rec.accel, usable=np.ones(len(rec.mag), dtype=bool)) if with_gravity else None
    problem, state = _setup(rec.mag, "full", start.centre, start.shape, gravity, None, None, "field")
    ok = np.ones(problem.n, dtype=bool)
    ok[::7] = False
    sc = Scales(0.3, 0.01 if with_gravity else None, ok, ok.copy() if with_gravity else None)
    cost = problem.cost(state, sc, "huber")  # evaluates the state: the pass below reuses its point
    sums = problem.accumulate(state, sc, "huber")
    rm, jm, rd, jd = residuals(problem.mag_t, problem.b, state, problem.force_t, problem.lay)
    z = rm / sc.sig_m
    w = ok * loss_weights(z, "huber")
    h = (jm * w) @ jm.T / sc.sig_m**2
    grad = jm @ (w * rm) / sc.sig_m**2
    if with_gravity:
        zd = rd / sc.sig_d
        wd = ok * loss_weights(zd, "huber")
        h += (jd * wd) @ jd.T / sc.sig_d**2
        grad += jd @ (wd * rd) / sc.sig_d**2
    scale = np.abs(h).max()
    assert np.allclose(sums.information(sc, np.zeros(problem.lay.size)), h, rtol=1e-10, atol=1e-12 * scale)
    assert np.allclose(sums.gradient(sc), grad, rtol=1e-10, atol=1e-12 * np.abs(grad).max())
    assert sums.cost == pytest.approx(cost, rel=1e-12)
    assert np.array_equal(sums.rm, rm)


def test_small_matrix_helpers_agree_with_numpy():
    from ironcal.fit.ml_residuals import _inverse_small, det_small, matrix_rotvec, rotvec_matrix

    rng = np.random.default_rng(3)
    for _ in range(50):
        a = rng.normal(size=(3, 3))
        assert det_small(a) == pytest.approx(np.linalg.det(a), rel=1e-12, abs=1e-14)
        assert det_small(a[:2, :2]) == pytest.approx(np.linalg.det(a[:2, :2]), rel=1e-12, abs=1e-14)
        s = a @ a.T + np.eye(3)
        assert np.allclose(_inverse_small(s), np.linalg.inv(s), rtol=1e-12, atol=1e-14)
        v = rng.normal(size=3) * rng.choice([1e-8, 0.1, 1.0])
        r = rotvec_matrix(v)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.allclose(matrix_rotvec(r), v, rtol=1e-10, atol=1e-15)
    with pytest.raises(np.linalg.LinAlgError):
        _inverse_small(np.zeros((3, 3)))
