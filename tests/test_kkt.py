"""KKT residuals and Farkas certificates on small hand-made QPs, checked against hand values.

The infeasible QP has equality rows, so OSQP and ProxSuite see the reduced problem and OSQP's
certificate goes through :meth:`Reduction.recover_certificate`.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from avp_opt import InfeasibleError
from avp_opt.formulations.kkt import (
    check_farkas,
    infeasibility_certificate,
    kkt_residuals,
    polish_certificate,
)
from avp_opt.formulations.problem import QPData, RowSpec
from avp_opt.formulations.reduce import eliminate_equalities
from avp_opt.solvers import SolverOptions, SolveStatus, get_backend, solve_qp

from conftest import BACKENDS

INF = np.inf


def toy(b_lower: float = 2.0) -> QPData:
    """min 1/2|x|^2 + x1 - x3 with x3 = x2 ("link:0"), x1 - x2 = 0.5 ("link:1"),
    x1 + x3 <= 1 ("a"), x1 + x2 >= b_lower ("b"), x3 <= 5 ("c").

    On the equalities, a and b read x1 + x2 <= 1 and x1 + x2 >= b_lower: infeasible for
    b_lower = 2, feasible for b_lower <= 1. Every certificate needs a and b; c never helps.
    """
    A = np.array(
        [
            [0.0, -1.0, 1.0],  # link:0  x3 - x2 = 0
            [1.0, 0.0, 1.0],  # a       x1 + x3 <= 1
            [1.0, 1.0, 0.0],  # b       x1 + x2 >= b_lower
            [0.0, 0.0, 1.0],  # c       x3 <= 5
            [1.0, -1.0, 0.0],  # link:1  x1 - x2 = 0.5
        ]
    )
    return QPData(
        P=sp.csc_matrix(np.eye(3)),
        q=np.array([1.0, 0.0, -1.0]),
        A=sp.csc_matrix(A),
        l=np.array([0.0, -INF, b_lower, -INF, 0.5]),
        u=np.array([0.0, 1.0, INF, 5.0, 0.5]),
        rows=(
            RowSpec("link", "0", True),
            RowSpec("a", "0"),
            RowSpec("b", "0"),
            RowSpec("c", "0"),
            RowSpec("link", "1", True),
        ),
    )


# By hand: y_a = 1 (upper), y_b = -1 (lower), link:0 takes -1 so that A'y = 0; the margin
# u_a - l_b = 1 - 2 = -1, normalised by |y|(1 + |bound|) summed = 1 + 2 + 3 = 6.
HAND_CERT = np.array([-1.0, 1.0, -1.0, 0.0, 0.0])


def feasible_toy() -> tuple[QPData, np.ndarray, np.ndarray]:
    """The toy with b: x1 + x2 >= 0.5 and its optimum by hand: on the equalities x = (t + 0.5,
    t, t); cost 1/2 (3t^2 + t + 1/4) + t + 1/2, so t = -1/2 unconstrained, but a: 2t + 0.5 <= 1
    holds and b: 2t + 0.5 >= 0.5 needs t >= 0. Hence t = 0, x = (0.5, 0, 0), b active."""
    return toy(0.5), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.0, 0.0])


def test_hand_certificate_is_valid_and_scale_free() -> None:
    qp = toy()
    c = check_farkas(qp, HAND_CERT)
    assert c.valid, c.message
    assert c.residual == 0.0 and c.radius == INF
    assert c.margin == pytest.approx(-1.0 / 6.0)
    assert c.groups == ("link", "a", "b")
    assert check_farkas(qp, 7.5 * HAND_CERT).margin == pytest.approx(c.margin)
    # The opposite direction pushes on the infinite bounds of a and b.
    assert not check_farkas(qp, -HAND_CERT).valid


def test_a_random_vector_is_not_a_certificate() -> None:
    qp = toy()
    rng = np.random.default_rng(1)
    for _ in range(20):
        y = rng.normal(size=qp.m)
        # Give it the signs a certificate needs, so that only A'y = 0 can reject it.
        y[1], y[2] = abs(y[1]), -abs(y[2])
        c = check_farkas(qp, y)
        assert not c.valid
        assert c.residual > 1e-3, c.message


def test_certificate_on_a_feasible_qp_fails() -> None:
    qp, _, _ = feasible_toy()
    c = check_farkas(qp, HAND_CERT)  # A'y = 0 still, but the margin is 1 - 0.5 > 0
    assert not c.valid and c.margin > 0 and c.radius == 0.0
    assert infeasibility_certificate(qp) is None


def test_independent_certificate_is_valid() -> None:
    qp = toy()
    y = infeasibility_certificate(qp)
    assert y is not None
    c = check_farkas(qp, y)
    assert c.valid, c.message
    assert {"a", "b"} <= set(c.groups) and "c" not in c.groups
    assert np.max(np.abs(y)) == pytest.approx(1.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_backend_certificate_in_full_rows(backend: str) -> None:
    qp = toy()
    for options in (None, SolverOptions()):
        sol = solve_qp(qp, backend, options)
        assert not sol.status.ok
        if backend in ("proxsuite", "daqp"):
            # ProxQP and DAQP have no certificate to give (ProxQP stops at its iteration limit).
            assert sol.certificate is None
            continue
        assert sol.status is SolveStatus.PRIMAL_INFEASIBLE, sol.native_status
        assert sol.certificate is not None and sol.certificate.shape == (qp.m,)
        c = check_farkas(qp, sol.certificate)
        assert c.valid, c.message
        assert {"a", "b"} <= set(c.groups) and "c" not in c.groups
        assert sol.extra["certificate_residual"] == pytest.approx(c.residual)
        indep = infeasibility_certificate(qp)
        assert indep is not None and {"a", "b"} <= set(check_farkas(qp, indep).groups)
        if backend == "osqp":
            assert np.all(np.isnan(sol.x)) and np.isnan(sol.objective)


def test_reduced_certificate_needs_its_equality_part() -> None:
    qp = toy()
    red = eliminate_equalities(qp)
    _, solve = get_backend("osqp")
    sol = solve(red.reduced, SolverOptions())
    assert sol.status is SolveStatus.PRIMAL_INFEASIBLE and sol.certificate is not None
    assert check_farkas(red.reduced, sol.certificate).valid
    y = red.recover_certificate(sol.certificate)
    c = check_farkas(qp, y)
    assert c.valid, c.message
    assert c.margin == pytest.approx(-1.0 / 6.0, rel=1e-4)
    dropped = y.copy()
    dropped[red.eq_rows] = 0.0  # the inequality part alone: A'y != 0
    assert not check_farkas(qp, dropped).valid


def test_polish_removes_solver_noise() -> None:
    qp = toy()
    noisy = HAND_CERT + 1e-4 * np.random.default_rng(2).normal(size=qp.m)
    noisy[3] = abs(noisy[3])  # c has no lower bound: keep that entry on its upper side
    assert not check_farkas(qp, noisy).valid
    polished = polish_certificate(qp, noisy)
    c = check_farkas(qp, polished)
    assert c.valid, c.message
    assert c.residual < 1e-12
    # It only moved the vector by the noise.
    assert np.max(np.abs(polished - HAND_CERT / np.max(np.abs(HAND_CERT)))) < 1e-3


def test_inconsistent_equalities_carry_a_certificate() -> None:
    qp = toy()
    bad = QPData(qp.P, qp.q, qp.A, np.r_[0.0, -INF, -INF, -INF, 0.5], qp.u, qp.rows)
    A = sp.vstack([bad.A, sp.csc_matrix([[1.0, -1.0, 0.0]])]).tocsc()
    d0 = RowSpec("d", "0", True)
    bad = QPData(bad.P, bad.q, A, np.r_[bad.l, 0.7], np.r_[bad.u, 0.7], bad.rows + (d0,))
    with pytest.raises(InfeasibleError) as e:
        eliminate_equalities(bad)
    cert = e.value.details["certificate"]
    assert isinstance(cert, np.ndarray)
    c = check_farkas(bad, cert)
    assert c.valid and set(c.groups) == {"link", "d"}


@pytest.mark.parametrize("backend", BACKENDS)
def test_kkt_residuals_of_feasible_toy(backend: str) -> None:
    qp, x_hand, _ = feasible_toy()
    sol = solve_qp(qp, backend)
    assert sol.status.ok, sol.native_status
    assert sol.certificate is None
    np.testing.assert_allclose(sol.x, x_hand, atol=1e-6)
    k = sol.kkt_residuals(qp)
    assert k.max() < 1e-6, k
    assert sol.y[2] < -0.1  # b is active at its lower bound
    # A wrong sign on the active multiplier breaks stationarity and dual feasibility.
    flipped = sol.y.copy()
    flipped[2] = -flipped[2]
    wrong = kkt_residuals(qp, sol.x, flipped)
    assert wrong.stationarity > 0.1 and wrong.dual > 0.1


def test_a_row_fixed_by_the_equalities() -> None:
    """link:1 fixes x1 - x2 = 0.5, so a row on 2 (x1 - x2) is constant on the equalities: its
    reduced row must be exactly zero (not round-off scaled up to a unit row with bounds of order
    1e10, which OSQP called "solved" while violating it). Outside its bounds the QP is
    infeasible with a certificate; inside (or on a bound) it is harmless."""
    base, _, _ = feasible_toy()
    row = sp.csc_matrix([[2.0, -2.0, 0.0]])  # 2 (x1 - x2) = 1 on the equalities
    for lo, hi, feasible in ((1.5, 3.0, False), (0.0, 1.0, True), (1.0, 1.0 + 1e-13, True)):
        A = sp.vstack([base.A, row]).tocsc()
        e0 = RowSpec("e", "0")
        qp = QPData(base.P, base.q, A, np.r_[base.l, lo], np.r_[base.u, hi], base.rows + (e0,))
        red = eliminate_equalities(qp)
        assert list(red.fixed_rows) == [qp.m - 1]
        assert red.reduced.A.toarray()[-1].tolist() == [0.0] * red.reduced.n
        for backend in ("osqp", "proxsuite", "daqp", "piqp"):
            sol = solve_qp(qp, backend, SolverOptions())
            if feasible:
                assert sol.status.ok, (backend, sol.native_status)
                assert sol.kkt_residuals(qp).max() < 1e-3
            else:
                assert not sol.status.ok, backend
        if not feasible:
            sol = solve_qp(qp, "osqp", SolverOptions())
            assert sol.status is SolveStatus.PRIMAL_INFEASIBLE and sol.certificate is not None
            c = check_farkas(qp, sol.certificate)
            assert c.valid and "e" in c.groups
