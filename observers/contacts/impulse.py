"""The generalized impulse of a contact, recovered exactly from a momentum observer's residuals.

A momentum observer's residual is a first-order filter of the external generalized force,
``r' = K (tau_ext - r)`` (eqs. 6 and 21, ``K`` the per-row gains), so over any interval
``integral tau_ext dt = integral r dt + (r(b) - r(a)) / K``, whatever the observer's
bandwidth. Sampled (``observers.momentum.momentum_observer``: the residual held over each sample
of period ``h``, ``r_(k+1) = (1 - K h) r_k + K (p_(k+1) - p_k - beta_k h)``), the generalized
impulse of one sample is exactly ``(r_k - (1 - K h) r_(k-1)) / K``, and the **running impulse**
``I_k = h sum_(j<k) r_j + r_k / K`` sums them. It is the integral of the external
generalized force (``J^T`` times the force's integral, in the observer's coordinates). An
impact is a step of ``I`` and a bounce onto another link a second step; between and after them
``I`` is flat. The residuals' own integral, by contrast, misses the part of the impulse still
in the residual when a window ends (``r(b) / K``) and the part before the detection, and their
time profile (the observer's decay) is signal, not noise.

``increment_covariances`` gives the covariance of an increment of ``I`` over ``s`` blocks of
samples, from contact-free residuals: the increment is a weighted sum of residual samples,
whose variance follows from the residuals' autocovariances (up to the bandwidth of
``residual_noise.long_run_covariance``).
"""

from __future__ import annotations

import numpy as np


def sample_increment(residuals: np.ndarray, previous: np.ndarray, sample_period: float,
                     gains: np.ndarray) -> np.ndarray:
    """The running impulse's increment over one sample: ``(r_k - (1 - K h) r_(k-1)) / K``."""
    gains = np.asarray(gains, float)
    return (residuals - (1.0 - gains * sample_period) * previous) / gains


def increment_weights(samples: int, sample_period: float, gains: np.ndarray) -> np.ndarray:
    """(samples + 1, m): the weight of each residual sample in ``I(b) - I(a)``, ``b - a = samples``
    (the sum of ``sample_increment`` over them: ``-(1 - K h) / K`` on the first, ``h`` inside,
    ``1 / K`` on the last)."""
    gains = np.asarray(gains, float)
    w = np.full((samples + 1, len(gains)), sample_period)
    w[0] = -(1.0 - gains * sample_period) / gains
    w[-1] = 1.0 / gains
    return w


def increment_covariances(samples: np.ndarray, bandwidth: int, shrinkage: float, block: int,
                          sample_period: float, gains: np.ndarray, max_blocks: int) -> np.ndarray:
    """(max_blocks, m, m): the covariance of an increment of ``I`` over ``s = 1 .. max_blocks``
    blocks of ``block`` samples, from contact-free residual ``samples`` (N, m).

    ``bandwidth``: lags kept; ``shrinkage``: towards the diagonal, as
    ``residual_noise.long_run_covariance``; ``gains``: the observer's per-row gains (1/s)."""
    x = np.asarray(samples, float)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"samples must be (N >= 2, m), got shape {x.shape}")
    x = x - x.mean(axis=0)
    count = len(x)
    lags = min(int(bandwidth), count - 1)
    # Autocovariances G(h) = E[x_t x_{t+h}^T], h = 0..lags, untapered: the increment's weights end
    # the sum, and a taper would bias the short lags that carry most of it (8 % low at lag-one
    # correlation 0.5); the result is made positive semi-definite instead.
    gamma = np.array([(x[:count - h].T @ x[h:]) / count for h in range(lags + 1)])
    return np.array([_weighted_sum(gamma, increment_weights(s * block, sample_period, gains), shrinkage)
                     for s in range(1, max_blocks + 1)])


def _weighted_sum(gamma: np.ndarray, w: np.ndarray, shrinkage: float) -> np.ndarray:
    """Cov(sum_i diag(w_i) x_i) = sum_h G(h) o sum_i w_i w_{i+h}^T, over both signs of h."""
    C = gamma[0] * (w.T @ w)
    for h in range(1, min(len(gamma), len(w))):
        P = gamma[h] * (w[:-h].T @ w[h:])  # G(h) o sum_i w_i w_{i+h}^T
        C += P + P.T
    C = 0.5 * (C + C.T)
    C = (1.0 - shrinkage) * C + shrinkage * np.diag(np.diag(C))
    values, vectors = np.linalg.eigh(C)
    return (vectors * np.maximum(values, 0.0)) @ vectors.T


def span_covariance(table: np.ndarray, blocks: int) -> np.ndarray:
    """The covariance of an increment over ``blocks`` blocks, from ``increment_covariances``'
    ``table``; beyond it, extended by its last step (the end terms stay, the integral's part
    grows linearly with the span)."""
    if blocks < 1:
        raise ValueError(f"blocks must be at least 1, got {blocks}")
    if blocks <= len(table):
        return table[blocks - 1]
    step = table[-1] - table[-2] if len(table) >= 2 else table[-1]
    return table[-1] + (blocks - len(table)) * step
