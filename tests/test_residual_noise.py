"""The noise model of averaged residuals: long-run covariance and chi-square quantiles."""

import numpy as np
import pytest

from observers.contacts.residual_noise import chi2_quantile, long_run_covariance


def test_long_run_variance_of_an_ar1_process_predicts_the_variance_of_its_means():
    """AR(1) with phi = 0.9 (a first-order filter of white noise, like a residual): the long-run
    variance is sigma^2 (1 + phi) / (1 - phi), 19 times the sample variance. The estimate from one
    series predicts the scatter of the means of 400 independent stretches."""
    rng = np.random.default_rng(1)
    phi, n = 0.9, 400
    e = rng.normal(size=(400, n + 200))
    x = np.zeros_like(e)
    for k in range(1, e.shape[1]):
        x[:, k] = phi * x[:, k - 1] + e[:, k]
    x = x[:, 200:]
    exact = 1.0 / (1 - phi ** 2) * (1 + phi) / (1 - phi)  # sigma_x^2 (1 + phi) / (1 - phi)
    estimate = long_run_covariance(x[0][:, None], bandwidth=60, shrinkage=0.0)[0, 0]
    assert estimate == pytest.approx(exact, rel=0.35)  # one 400-sample series
    means = x.mean(axis=1)
    assert np.var(means) * n == pytest.approx(exact, rel=0.2)  # the truth it stands for
    white = long_run_covariance(x[0][:, None], bandwidth=0, shrinkage=0.0)[0, 0]
    assert white < exact / 8  # ignoring the correlation understates the noise of a mean


def test_shrinkage_keeps_the_diagonal_and_shrinks_the_correlations():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(500, 3)) @ np.array([[1, 0.8, 0], [0, 0.6, 0], [0, 0, 2.0]])
    full = long_run_covariance(x, 5, 0.0)
    half = long_run_covariance(x, 5, 0.5)
    assert np.allclose(np.diag(half), np.diag(full))
    assert np.allclose(half - np.diag(np.diag(half)), 0.5 * (full - np.diag(np.diag(full))))
    assert np.all(np.linalg.eigvalsh(half) > 0)


def test_chi2_quantiles_match_the_tables():
    for p, dof, table in ((0.95, 5, 11.070), (0.999, 5, 20.515), (0.9999, 5, 25.745), (0.95, 10, 18.307),
                          (0.5, 3, 2.366)):
        assert chi2_quantile(p, dof) == pytest.approx(table, abs=1e-3), (p, dof)


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="samples must be"):
        long_run_covariance(np.zeros(5), 2)
    with pytest.raises(ValueError, match="shrinkage must be in"):
        long_run_covariance(np.zeros((5, 2)), 2, shrinkage=1.5)
    with pytest.raises(ValueError, match="probability"):
        chi2_quantile(1.0, 3)
