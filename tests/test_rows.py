"""The rows' specifications say what the rows are: checked against the rows themselves."""

from __future__ import annotations

import numpy as np
import pytest

from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.planner import plan
from avp_opt.scenario import scenario_from_flags
from avp_opt.spline_layout import CoefficientLayout

SCENARIO = scenario_from_flags(distance=3.5, incline_deg=70, lateral=0.4)


def _qp(durations: np.ndarray, fov: bool = False):
    lin = None
    if fov:
        around = plan(SCENARIO).trajectory
        lin = linearize_fov(SCENARIO, around, fov_times(float(durations.sum()), 8))
    return build_perching_qp(SCENARIO, durations, lin).data


def test_declared_orders_scale_as_time_derivatives() -> None:
    """Stretching every segment by ``lam`` divides a row of derivative order ``r`` by
    ``lam^r`` (the rows at the breaks: start, continuity, touchdown, impact velocity)."""
    d = np.array([0.9, 1.1])
    lam = 1.7
    a, b = _qp(d), _qp(lam * d)
    assert a.rows == b.rows
    A, B = a.A.toarray(), b.A.toarray()
    eq = [i for i, r in enumerate(a.rows) if r.equality]
    assert eq and all(a.rows[i].order is not None for i in eq)
    for i in eq:
        r = a.rows[i]
        np.testing.assert_allclose(B[i] * lam**r.order, A[i], rtol=1e-9, atol=1e-9, err_msg=r.label)
    # the declared equalities are the rows with l = u, and the others are not
    assert [r.equality for r in a.rows] == a.equality_mask.tolist()


def test_declared_axes_are_where_the_rows_act() -> None:
    """A row that declares an axis has its nonzeros in that axis' blocks only."""
    d = np.array([0.9, 1.1])
    data = _qp(d, fov=True)
    lay = CoefficientLayout(len(d), SCENARIO.planner.degree)
    axis_of_column = np.empty(lay.n, dtype=int)
    for i in range(lay.segments):
        for a in range(4):
            axis_of_column[lay.block(i, a)] = a
    A = data.A.toarray()
    declared = [i for i, r in enumerate(data.rows) if r.axis is not None]
    assert len(declared) > 0.9 * data.m
    for i in declared:
        cols = np.flatnonzero(A[i])
        assert cols.size and set(axis_of_column[cols]) == {data.rows[i].axis}, data.rows[i].label


@pytest.mark.parametrize("family", ["fov", "trust_region", "attitude_window"])
def test_indexed_and_sampled_groups(family: str) -> None:
    """Each FoV point's cone and trust rows carry its index; the groups count by instance."""
    d = np.array([0.9, 1.1])
    data = _qp(d, fov=True)
    specs = [r for r in data.rows if r.group == family]
    assert specs
    groups = data.groups()
    for r in specs:
        assert r.label.startswith(r.key + ":")
        assert data.group_specs[r.key].group == family
    if family == "attitude_window":
        assert set(groups) >= {"attitude_window"} and all(r.index is None for r in specs)
        assert sorted({r.sample for r in specs}) == list(range(len(specs) // 3))
    else:
        points = sorted({int(r.index) for r in specs if r.index is not None})
        assert points == list(range(8))
        assert all(f"{family}[{k}]" in groups for k in points)
        per_point = 1 if family == "fov" else 7
        assert all(groups[f"{family}[{k}]"].size == per_point for k in points)
