"""The spline algebra against independent computations (quadrature, numpy polynomials)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly
from scipy.integrate import quad

from avp_opt.spline import cost_matrix, derivative_row, from_seconds, to_seconds


@pytest.mark.parametrize(
    "degree,order,duration", [(9, 4, 0.9), (9, 3, 1.7), (7, 2, 0.35), (13, 4, 2.6)]
)
def test_cost_matrix_matches_quadrature(degree: int, order: int, duration: float) -> None:
    rng = np.random.default_rng(degree * 10 + order)
    H = cost_matrix(degree, order, duration)
    for _ in range(5):
        c_tilde = rng.normal(size=degree + 1)
        c_sec = to_seconds(c_tilde, duration)
        der = npoly.polyder(c_sec, order)
        integral, _ = quad(lambda t, d=der: npoly.polyval(t, d) ** 2, 0.0, duration, limit=200)
        assert c_tilde @ H @ c_tilde == pytest.approx(integral, rel=1e-9)


def test_cost_matrix_symmetric_psd_with_polynomial_kernel() -> None:
    H = cost_matrix(9, 4, 1.3)
    assert np.allclose(H, H.T)
    eig = np.linalg.eigvalsh(H)
    assert eig.min() > -1e-9 * eig.max()
    # Polynomials of degree < j cost nothing: exactly the first j coefficients are free.
    assert np.count_nonzero(eig > 1e-9 * eig.max()) == 10 - 4


@pytest.mark.parametrize("order", range(6))
def test_derivative_row_matches_numpy(order: int) -> None:
    rng = np.random.default_rng(order)
    T = 1.37
    c_tilde = rng.normal(size=10)
    c_sec = to_seconds(c_tilde, T)
    for tau in (0.0, 0.3, 1.0):
        expected = (
            npoly.polyval(tau * T, npoly.polyder(c_sec, order))
            if order
            else npoly.polyval(tau * T, c_sec)
        )
        assert derivative_row(9, order, tau, T) @ c_tilde == pytest.approx(
            expected, rel=1e-12, abs=1e-12
        )


def test_seconds_round_trip() -> None:
    c = np.arange(1.0, 11.0)
    assert np.allclose(from_seconds(to_seconds(c, 2.5), 2.5), c)
