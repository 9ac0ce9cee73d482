"""The calibration's uncertainty with residuals correlated in time (twin.calibrate).

A straight line fitted through AR(1) noise (rho = 0.9, i.e. about 28 samples of
correlation) over 300 seeded realisations: the spread of the fitted slope is the truth the
reported sigma must match. The plain s^2 (J^T J)^-1 assumes independent residuals and
reports sqrt((1 - rho) / (1 + rho)) ~ 0.23 of it; the batch-means sandwich must be within
30 % (measured 0.85: ten blocks per channel leave it slightly low).
"""

import numpy as np
from scipy.signal import lfilter

from twin.calibrate import correlation_length, robust_covariance

N, RHO, RUNS = 3000, 0.9, 300


def _ar1(rng: np.random.Generator) -> np.ndarray:
    white = rng.standard_normal(N) * np.sqrt(1.0 - RHO ** 2)
    white[0] = rng.standard_normal()  # start in the stationary distribution
    return lfilter([1.0], [1.0, -RHO], white)


def test_sigma_matches_the_spread_of_estimates_under_correlated_noise() -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, N)
    jac = np.column_stack([np.ones(N), t])
    slopes, robust, plain = [], [], []
    for _ in range(RUNS):
        y = 1.0 + 2.0 * t + 0.1 * _ar1(rng)
        coef, *_ = np.linalg.lstsq(jac, y, rcond=None)
        r = jac @ coef - y
        slopes.append(coef[1])
        robust.append(np.sqrt(robust_covariance(jac, r, [N])[1, 1]))
        plain.append(np.sqrt(r @ r / (N - 2) * np.linalg.inv(jac.T @ jac)[1, 1]))
    spread = np.std(slopes)
    assert 0.7 < np.mean(robust) / spread < 1.3
    assert np.mean(plain) / spread < 0.4  # what the old formula reported


def test_white_residuals_give_the_classical_sigma() -> None:
    rng = np.random.default_rng(3)
    jac = np.column_stack([np.ones(N), np.linspace(0.0, 1.0, N)])
    r = rng.standard_normal(N)
    classical = r @ r / (N - 2) * np.linalg.inv(jac.T @ jac)
    assert correlation_length(r) == 1
    np.testing.assert_allclose(np.diag(robust_covariance(jac, r, [N])), np.diag(classical),
                               rtol=0.15)


def test_correlation_length_of_ar1_noise() -> None:
    r = _ar1(np.random.default_rng(11))
    # the autocorrelation rho^k falls below 0.05 at k = ln 0.05 / ln 0.9 = 28.4
    assert 20 <= correlation_length(r) <= 40


def test_channels_are_blocked_separately() -> None:
    """Two channels: the result is the sum of each channel's meat, not one long series."""
    rng = np.random.default_rng(5)
    jac = rng.standard_normal((2 * N, 2))
    r = rng.standard_normal(2 * N)
    both = robust_covariance(jac, r, [N, N])
    bread = np.linalg.pinv(jac.T @ jac)
    meats = []
    for half in (slice(0, N), slice(N, 2 * N)):
        g = jac[half] * r[half, None]
        meats.append(g.T @ g)  # white residuals: one-sample blocks
    expected = bread @ (meats[0] + meats[1]) @ bread * (2 * N) / (2 * N - 2)
    np.testing.assert_allclose(both, expected, rtol=1e-10)
