"""The auto fit on 10⁶ samples: the subset-then-all-samples fit against the full-data optimum.

    .venv/bin/python bench/fit_scaling.py [--n 1000000]

For each scenario the same samples are fitted three ways, by ``ironcal.fit.auto.fit_auto``:

- "subset": as ironcal runs (beyond ``SUBSET_MIN`` samples the iterations run on a regular subset, then
  gross errors are flagged again and Gauss–Newton steps are taken over all samples);
- "full-data": the same code with ``SUBSET_MIN`` raised above N, i.e. every Levenberg–Marquardt
  iteration on every sample, as before issue 14;
- "optimum": the full-data fit's least-squares problem (its kept samples and residual scales) solved
  to the end: Gauss–Newton on all samples until a step is below 10⁻⁹ standard errors.

Printed per scenario: CPU time (one BLAS thread) and peak traced memory (tracemalloc) of the first two,
the largest |estimate − optimum| / standard error over the parameters (standard errors from the fit's
covariance), whether the two runs keep exactly the same samples, and the model chosen. Target (issue
14): the subset run within 10⁻³ standard errors of the optimum, outlier rejection unchanged.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
import tracemalloc
from unittest import mock

import numpy as np

from ironcal.fit import ml, ml_solve
from ironcal.fit.auto import fit_auto
from ironcal.fit.ml_residuals import _State
from ironcal.sim import Motion, paper_sensor, random_sensor, simulate
from ironcal.sim.constants import DEFAULT_FIELD_NED_UT


def scenarios(n: int):
    """(name, mag (N, 3), accel (N, 3) or None, sin I or None)."""
    rec, _ = simulate(paper_sensor(), "sphere", n, seed=1)
    yield "paper AK8963, full sphere, magnetometer only", rec.mag, None, None
    rec, _ = simulate(random_sensor(np.random.default_rng(7)), Motion("hand"), n, seed=2, outliers=0.02)
    field = np.asarray(DEFAULT_FIELD_NED_UT)
    sin_i = float(field[2] / np.linalg.norm(field))  # the inclination given, as in bench/accuracy.py
    yield "random AK8963, hand motion, 2 % outliers, accelerometer", rec.mag, rec.accel, sin_i


def timed(fn):
    tracemalloc.start()
    start = time.process_time()
    value = fn()
    cpu = time.process_time() - start
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return value, cpu, peak


def fit_both(mag, accel, sin_i):
    """The ml fits behind fit_auto's result, by both paths: {path: (result, the chosen MLFit, problem)}."""
    out = {}
    for path, subset_min in (("subset", ml.SUBSET_MIN), ("full-data", 10**12)):
        captured = []
        real_finish = ml._finish

        def spy(problem, state, sc, *args, **kwargs):
            fit = real_finish(problem, state, sc, *args, **kwargs)
            captured.append((fit, problem, sc))
            return fit

        with mock.patch.object(ml, "SUBSET_MIN", subset_min), mock.patch.object(ml, "_finish", spy):
            result, cpu, peak = timed(lambda: fit_auto(mag, accel=accel, sin_incl=sin_i))
        chosen = next(c for c in captured[::-1] if np.allclose(c[0].centre, result.offset, rtol=0, atol=0))
        out[path] = (result, chosen, cpu, peak)
    return out


def optimum(fit: ml.MLFit, problem: ml_solve.Problem, sc: ml_solve.Scales) -> _State:
    """The least-squares optimum of ``problem`` with the kept samples and scales ``sc``, from ``fit``."""
    state = _State(
        fit.centre.copy(),
        fit.coeffs.copy(),
        fit.rotation.copy(),
        np.zeros(3) if fit.accel_bias is None else fit.accel_bias.copy(),
        0.0 if fit.sin_incl is None else float(fit.sin_incl),
    )
    with mock.patch.object(ml_solve, "GN_REMAINING", 1e-9):
        state, _, _ = problem.gauss_newton(state, sc)
    return state


def deviation(fit: ml.MLFit, best: _State) -> float:
    """max over parameters of |fit − best| / standard error (rotation by its small-angle vector)."""
    from ironcal.fit.ml_residuals import matrix_rotvec

    diff = np.concatenate([fit.centre - best.centre, fit.coeffs - best.coeffs])
    if fit.estimates_rotation:
        diff = np.concatenate([diff, matrix_rotvec(fit.rotation @ best.rotation.T), fit.accel_bias - best.bias])
    if fit.estimates_incl:
        diff = np.append(diff, fit.sin_incl - best.sin_incl)
    se = np.sqrt(np.diag(fit.covariance))[: len(diff)]
    return float(np.max(np.abs(diff) / se))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    args = parser.parse_args()
    print("| scenario | path | CPU (s) | peak traced memory (MB) | model | samples kept | max dev. from optimum (σ) |")
    print("|---|---|---:|---:|---|---:|---:|")
    for name, mag, accel, sin_i in scenarios(args.n):
        runs = fit_both(mag, accel, sin_i)
        _, ref_fit, _, _ = runs["full-data"]
        ref_problem_fit, ref_problem, ref_sc = ref_fit
        best = optimum(ref_problem_fit, ref_problem, ref_sc)
        for path, (result, (fit, _, _), cpu, peak) in runs.items():
            print(
                f"| {name} | {path} | {cpu:.2f} | {peak:.0f} | {result.model} | {result.n_used:,} "
                f"| {deviation(fit, best):.1e} |"
            )
        same = np.array_equal(runs["subset"][0].outliers, runs["full-data"][0].outliers)
        dips = [r[1][0].dip_inliers for r in runs.values()]
        same_dip = dips[0] is None or np.array_equal(dips[0], dips[1])
        print(f"| {name} | same samples left out by both paths: {same and same_dip} | | | | | |")


if __name__ == "__main__":
    main()
