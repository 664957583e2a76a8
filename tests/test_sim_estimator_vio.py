"""The VIO-like estimate error: its correlated velocity error and the position drift it
integrates have the variances of the Gauss-Markov model, checked by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from avp_opt.sim.dynamics import QuadState
from avp_opt.sim.estimator import EstimatorNoise, StateEstimator

MODEL = EstimatorNoise(velocity_walk_std=0.025, correlation_time=1.0, rate_hz=100.0)


def _errors(seed: int, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    est = StateEstimator(MODEL, np.random.default_rng(seed))
    truth = QuadState(np.zeros(3), np.zeros(3), np.eye(3))
    t = np.arange(0.0, t_end + 1e-9, 0.01)
    x = np.array([est.estimate(QuadState(truth.x, truth.v, truth.R, truth.Omega, s)).x for s in t])
    v = np.array([est.estimate(QuadState(truth.x, truth.v, truth.R, truth.Omega, s)).v for s in t])
    return x, v


def test_position_drift_and_velocity_error_have_the_model_variances() -> None:
    h = 1.5
    runs = [_errors(seed, h) for seed in range(300)]
    x_end = np.array([x[-1] for x, _ in runs])  # position error after h (zero at t = 0)
    v_all = np.concatenate([v for _, v in runs])
    n = x_end.size
    var_x = float(np.mean(x_end**2))
    # 3 x 300 samples: the sample variance is within 15 % of the truth at ~4 sigma
    assert var_x == pytest.approx(MODEL.drift_variance(h), rel=0.15)
    assert float(np.mean(v_all**2)) == pytest.approx(MODEL.velocity_walk_std**2, rel=0.15)
    assert n == 900
    # the error is smooth: successive velocity errors 10 ms apart are almost equal
    v0 = runs[0][1]
    corr = float(np.sum(v0[1:] * v0[:-1]) / np.sum(v0[:-1] ** 2))
    assert corr > 0.95


def test_drift_variance_limits() -> None:
    s, tau = MODEL.velocity_walk_std, MODEL.correlation_time
    assert MODEL.drift_variance(1e-3) == pytest.approx((s * 1e-3) ** 2, rel=1e-3)
    assert MODEL.drift_variance(100.0) == pytest.approx(2 * s**2 * tau * (100.0 - tau), rel=1e-9)


def test_times_scales_every_std() -> None:
    m = EstimatorNoise(0.1, 0.2, 0.3, 0.4, 0.5, 50.0, 0.6, 0.7, 2.0).times(2.0)
    assert (m.position_std, m.velocity_std, m.attitude_std, m.rate_std, m.drift_rate) == (
        pytest.approx(0.2),
        pytest.approx(0.4),
        pytest.approx(0.6),
        pytest.approx(0.8),
        pytest.approx(1.0),
    )
    assert (m.velocity_walk_std, m.attitude_walk_std) == (pytest.approx(1.2), pytest.approx(1.4))
    assert m.rate_hz == 50.0 and m.correlation_time == 2.0
