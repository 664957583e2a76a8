"""The spline algebra against independent computations (quadrature, numpy polynomials)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly
from scipy.integrate import quad

from avp_opt.spline import (
    basis_derivative,
    bernstein_to_monomial,
    cost_matrix,
    derivative_row,
    derivative_rows,
    from_monomial,
    from_seconds,
    to_monomial,
    to_seconds,
)


def _bernstein_value(b: np.ndarray, tau: float) -> float:
    """The Bernstein polynomial by de Casteljau's algorithm (independent of the basis code)."""
    c = np.array(b, float)
    while c.size > 1:
        c = (1.0 - tau) * c[:-1] + tau * c[1:]
    return float(c[0])


@pytest.mark.parametrize(
    "degree,order,duration", [(9, 4, 0.9), (9, 3, 1.7), (7, 2, 0.35), (13, 4, 2.6)]
)
def test_cost_matrix_matches_quadrature(degree: int, order: int, duration: float) -> None:
    rng = np.random.default_rng(degree * 10 + order)
    H = cost_matrix(degree, order, duration)
    for _ in range(5):
        b = rng.normal(size=degree + 1)
        c_sec = to_seconds(to_monomial(b), duration)
        der = npoly.polyder(c_sec, order)
        integral, _ = quad(lambda t, d=der: npoly.polyval(t, d) ** 2, 0.0, duration, limit=200)
        assert b @ H @ b == pytest.approx(integral, rel=1e-8)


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
    b = rng.normal(size=10)
    c_sec = to_seconds(to_monomial(b), T)
    for tau in (0.0, 0.3, 1.0):
        expected = (
            npoly.polyval(tau * T, npoly.polyder(c_sec, order))
            if order
            else npoly.polyval(tau * T, c_sec)
        )
        assert derivative_row(9, order, tau, T) @ b == pytest.approx(expected, rel=1e-11, abs=1e-11)


@pytest.mark.parametrize("degree", [5, 9, 15])
def test_position_row_is_de_casteljau(degree: int) -> None:
    rng = np.random.default_rng(degree)
    b = rng.normal(size=degree + 1)
    for tau in (0.0, 0.17, 0.5, 0.93, 1.0):
        assert derivative_row(degree, 0, tau, 2.0) @ b == pytest.approx(
            _bernstein_value(b, tau), rel=1e-13, abs=1e-13
        )
    # the end values are the end coefficients, the end slopes N times their differences
    assert derivative_row(degree, 0, 0.0, 1.0) @ b == b[0]
    assert derivative_row(degree, 0, 1.0, 1.0) @ b == b[-1]
    assert derivative_row(degree, 1, 1.0, 0.5) @ b == pytest.approx(2 * degree * (b[-1] - b[-2]))


def test_basis_derivative_is_the_row_for_floats_and_casadi() -> None:
    import casadi as ca

    tau = ca.SX.sym("tau")
    for degree, order in ((9, 0), (9, 2), (13, 4), (4, 6)):
        f = ca.Function("f", [tau], [ca.vertcat(*basis_derivative(degree, order, tau))])
        for t in (0.0, 0.41, 1.0):
            want = derivative_rows(degree, order, np.array([t]), 1.0)[0]
            assert np.allclose(basis_derivative(degree, order, t), want, rtol=1e-13, atol=1e-9)
            assert np.allclose(np.asarray(f(t)).ravel(), want, rtol=1e-13, atol=1e-9)


def test_monomial_conversion_is_exact_on_integers() -> None:
    """``M`` maps Bernstein to monomial coefficients: B_{k,N} expanded by the binomial theorem."""
    N = 7
    M = bernstein_to_monomial(N)
    for k in range(N + 1):
        b = np.zeros(N + 1)
        b[k] = 1.0
        # C(N,k) tau^k (1 - tau)^(N-k), expanded by numpy
        want = npoly.polymul(np.eye(N + 1)[k] * math.comb(N, k), npoly.polypow([1.0, -1.0], N - k))
        assert np.array_equal(M @ b, np.pad(want, (0, N + 1 - want.size)))
    rng = np.random.default_rng(3)
    c = rng.normal(size=(2, 4, 12))
    assert np.allclose(to_monomial(from_monomial(c)), c, rtol=1e-10, atol=1e-10)


def test_seconds_round_trip() -> None:
    c = np.arange(1.0, 11.0)
    assert np.allclose(from_seconds(to_seconds(c, 2.5), 2.5), c)
