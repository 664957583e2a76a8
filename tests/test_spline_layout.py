"""The coefficient layout against the rows the QP builds and the trajectories it returns."""

from __future__ import annotations

import numpy as np
import pytest

from avp_opt.formulations.qp import build_perching_qp
from avp_opt.scenario import scenario_from_flags
from avp_opt.spline import derivative_row
from avp_opt.spline_layout import AXES, CoefficientLayout


@pytest.mark.parametrize(("segments", "degree"), [(1, 5), (2, 9), (3, 11)])
def test_blocks_tile_the_variables_in_order(segments: int, degree: int) -> None:
    lay = CoefficientLayout(segments, degree)
    assert lay.n == segments * 4 * (degree + 1) and lay.shape == (segments, 4, degree + 1)
    # every index once, segment-major, then axis, then basis index (counted independently)
    seen = np.concatenate(
        [np.arange(lay.n)[lay.block(i, a)] for i in range(segments) for a in range(4)]
    )
    np.testing.assert_array_equal(seen, np.arange(lay.n))
    z = np.arange(lay.n + 3, dtype=float)  # three extra variables, ignored
    b = lay.blocks(z)
    for i in range(segments):
        for a in range(4):
            np.testing.assert_array_equal(b[i, a], z[lay.block(i, a)])
            assert lay.start(i, a) == lay.block(i, a).start
    seg = np.array([segments - 1, 0, segments - 1])
    cols = lay.columns(seg, 2)
    for k, s in enumerate(seg):
        np.testing.assert_array_equal(cols[k], np.arange(lay.n)[lay.block(int(s), 2)])


def test_the_qp_rows_sit_where_the_layout_says() -> None:
    """Each start row of the built QP is the derivative row of segment 0 at tau = 0 in the
    layout's block of its axis, and zero elsewhere; and the QP's trajectory reads its
    coefficients through the same blocks (position at t = 0 from block (0, axis))."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0)
    d = [0.9, 0.9]
    pqp = build_perching_qp(sc, d)
    N = sc.planner.degree
    lay = CoefficientLayout(len(d), N)
    A = pqp.data.A.toarray()
    assert pqp.data.n == lay.n
    for order in range(3):
        for a, name in enumerate(AXES):
            row = A[pqp.data.labels.index(f"start:d{order}.{name}")]
            expected = np.zeros(lay.n)
            expected[lay.block(0, a)] = derivative_row(N, order, 0.0, d[0])
            scale = np.abs(expected).max()
            np.testing.assert_allclose(row / scale, expected / scale, atol=1e-12)
    z = np.random.default_rng(0).normal(size=lay.n)
    traj = pqp.trajectory(z)
    at0 = traj.evaluate(np.array([0.0]))[0]
    for a in range(4):
        assert at0[a] == pytest.approx(derivative_row(N, 0, 0.0, d[0]) @ z[lay.block(0, a)])
