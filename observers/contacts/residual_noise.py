"""The noise of averaged momentum residuals, measured on contact-free data.

Isolation (``observers.contacts.isolation``) compares the residuals averaged
over a settled contact window with what a force at a candidate point would
produce, in units of the noise of that average. The residuals are
autocorrelated (the observer is a first-order filter of the sensor noise,
eqs. 6 and 21), so the variance of a mean of ``N`` samples is not
``Sigma_1 / N`` with ``Sigma_1`` the sample covariance: it is
``Sigma_inf / N`` with ``Sigma_inf`` the long-run covariance, the sum of
all autocovariances. ``long_run_covariance`` estimates it from a
contact-free window with a Bartlett lag window (Newey-West), and shrinks
the estimate towards its diagonal: a 10 x 10 covariance from ~1.5 s of
correlated samples has noisy small eigenvalues, and whitening by them
overstates the evidence. Measured on the paper's set-up (``paper_fig5.yaml``,
16 seeds: Table-2 noise, Kalman velocity, MEKF, centroid-joints observer at
20 1/s, calibration 0.5-2.0 s), the chi-square of the settled-window mean's
error (residual minus the filtered true generalized force, whitened by the
calibration estimate over the samples averaged) has a mean of 12.8 for 10
rows with a bandwidth of 3 time constants and shrinkage 0.5, where an exact
noise model gives 10; 11.3 with the diagonal only, 32.5 with the full
estimate, 60.3 with a white-noise model (bandwidth 0).
"""

from __future__ import annotations

import functools
import math

import numpy as np


def long_run_covariance(samples: np.ndarray, bandwidth: int, shrinkage: float = 0.5) -> np.ndarray:
    """Long-run covariance of a stationary vector series, per sample.

    ``samples``: (N, m), one row per sample. ``bandwidth``: the number of
    lags kept, each weighted by the Bartlett window ``1 - l / (bandwidth + 1)``
    (positive semi-definite by construction). ``shrinkage``: the fraction
    ``lam`` of the result ``(1 - lam) S + lam diag(S)``. The variance of the
    mean of ``N`` later samples of the same process is the result over ``N``.
    """
    x = np.asarray(samples, float)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"samples must be (N >= 2, m), got shape {x.shape}")
    if not 0.0 <= shrinkage <= 1.0:
        raise ValueError(f"shrinkage must be in [0, 1], got {shrinkage}")
    x = x - x.mean(axis=0)
    count = len(x)
    S = x.T @ x / count
    for lag in range(1, min(int(bandwidth), count - 1) + 1):
        G = x[lag:].T @ x[:-lag] / count
        S += (1.0 - lag / (bandwidth + 1.0)) * (G + G.T)
    return (1.0 - shrinkage) * S + shrinkage * np.diag(np.diag(S))


def chi2_cdf(x: float, dof: int) -> float:
    """The chi-square distribution function: the regularized lower incomplete gamma ``P(dof/2, x/2)``."""
    if x <= 0:
        return 0.0
    a, y = dof / 2.0, x / 2.0
    # P(a, y) = exp(-y) y^a sum_n y^n / Gamma(a + n + 1): every term positive, no cancellation.
    term = math.exp(-y + a * math.log(y) - math.lgamma(a + 1.0))
    total, n = term, 0
    while term > 1e-17 * total:
        n += 1
        term *= y / (a + n)
        total += term
    return min(total, 1.0)


@functools.lru_cache(maxsize=None)
def chi2_quantile(probability: float, dof: int) -> float:
    """Quantile of the chi-square distribution with ``dof`` degrees of freedom (bisection of ``chi2_cdf``)."""
    if not 0.0 < probability < 1.0 or dof < 1:
        raise ValueError(f"need 0 < probability < 1 and dof >= 1, got {probability}, {dof}")
    lo, hi = 0.0, dof + 10.0
    while chi2_cdf(hi, dof) < probability:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2_cdf(mid, dof) < probability else (lo, mid)
        if hi - lo < 1e-12 * hi:
            break
    return 0.5 * (lo + hi)
