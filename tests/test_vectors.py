"""Blocked affine maps and lengths give bit for bit the numbers of the one-shot numpy expressions."""

import numpy as np

from ironcal.calibration import norm_stats
from ironcal.vectors import BLOCK, affine, length_stats, lengths, median, percentile, row_norms


def test_blocked_forms_equal_the_one_shot_expressions_exactly():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(2 * BLOCK + 17, 3)) * 40
    offset, matrix = rng.normal(size=3), rng.normal(size=(3, 3))
    mapped = (v - offset) @ matrix.T
    assert np.array_equal(affine(v, offset, matrix), mapped)
    assert np.array_equal(lengths(v), np.linalg.norm(v, axis=1))
    assert np.array_equal(lengths(v, offset, matrix), np.linalg.norm(mapped, axis=1))
    assert length_stats(v, "uT") == norm_stats(v, "uT")
    assert length_stats(v, "uT", offset, matrix) == norm_stats(mapped, "uT")


def test_empty_and_two_dimensional_samples():
    assert affine(np.zeros((0, 2)), np.zeros(2), np.eye(2)).shape == (0, 2)
    assert lengths(np.array([[3.0, 4.0]])).tolist() == [5.0]


def test_median_percentile_and_row_norms_give_numpys_numbers():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 10, 101, 4096):
        a = rng.normal(size=n) * 10.0 ** rng.integers(-5, 5)
        assert median(a) == np.median(a)
        for q in (0, 1, 25, 50, 90, 99.5, 100):
            assert percentile(a, q) == np.percentile(a, q)
        v = rng.normal(size=(n, 3))
        assert np.array_equal(row_norms(v), np.linalg.norm(v, axis=1))
    with_nan = np.array([1.0, np.nan, 3.0])
    assert np.isnan(median(with_nan)) and np.isnan(percentile(with_nan, 90))
