"""Elastic relaxation: which groups conflict, on hand-made QPs and on the real perching QP.

The perching QP is made infeasible by adding rows in groups named like the FoV step's
(``fov[k]``, ``trust_region[k]``) that contradict the equalities or each other. (Tightening the
attitude window alone does not do it: the window is sampled, and a degree-9 spline can leave
and re-enter a box between samples 10 ms apart.)
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest
import scipy.sparse as sp
from test_kkt import toy  # the same QP (x3 = x2, x1 - x2 = 0.5, a and b conflict for b > 1)

from avp_opt.formulations.elastic import conflicting_groups
from avp_opt.formulations.kkt import check_farkas, infeasibility_certificate
from avp_opt.formulations.problem import QPData, RowSpec
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.scenario import scenario_from_flags
from avp_opt.solvers import SolverOptions, SolveStatus, solve_qp
from avp_opt.spline import derivative_row
from avp_opt.spline_layout import CoefficientLayout

INF = np.inf


def subset(qp: QPData, groups: set[str]) -> QPData:
    """The QP restricted to the rows of ``groups``."""
    return qp.select(np.flatnonzero([r.key in groups for r in qp.rows]))


def with_rows(qp: QPData, rows: np.ndarray, lo, hi, specs) -> QPData:
    A = sp.vstack([qp.A, sp.csc_matrix(np.atleast_2d(rows))]).tocsc()
    return QPData(qp.P, qp.q, A, np.r_[qp.l, lo], np.r_[qp.u, hi], qp.rows + tuple(specs))


def assert_irreducible(qp: QPData, conflict: set[str], hard: set[str]) -> None:
    """Independently of the elastic LPs: hard + conflict has a Farkas certificate, and
    without any one conflicting group there is none."""
    assert infeasibility_certificate(subset(qp, hard | conflict)) is not None
    for g in conflict:
        assert infeasibility_certificate(subset(qp, hard | conflict - {g})) is None, g


# ---------------------------------------------------------------- hand-made


def test_toy_names_exactly_the_two_conflicting_groups() -> None:
    qp = toy()
    r = conflicting_groups(qp, hard=("link",))
    assert not r.feasible and r.hard_feasible and r.irreducible
    assert set(r.conflict) == {"a", "b"}
    assert "c" not in r.slack_by_group and "link" not in r.slack_by_group
    assert r.total == pytest.approx(1.0, abs=1e-7)  # on the equalities: x1+x2 <= 1 and >= 2
    assert r.conflict == pytest.approx({"a": 1.0, "b": 1.0}, abs=1e-7)
    line = r.describe()
    assert re.fullmatch(r"\w \(1\), \w \(1\) conflict with the hard constraints \(link\)", line)
    assert "c" not in line.split("conflict")[0]
    assert_irreducible(qp, set(r.conflict), {"link"})


def test_toy_without_hard_groups_needs_the_link() -> None:
    r = conflicting_groups(toy(), hard=())
    assert set(r.conflict) == {"link", "a", "b"}
    assert r.describe().endswith("conflict with each other")
    assert_irreducible(toy(), set(r.conflict), set())


def test_toy_feasible() -> None:
    qp = toy(0.5)
    r = conflicting_groups(qp, hard=("link",))
    assert r.feasible and not r.slack_by_group and not r.conflict and r.total < 1e-7
    Az = qp.A @ r.z
    assert np.all(Az >= qp.l - 1e-9) and np.all(Az <= qp.u + 1e-9)
    assert r.describe().startswith("feasible")


def test_weights_choose_which_group_gives() -> None:
    qp = toy()
    assert set(conflicting_groups(qp, ("link",), {"a": 10.0}).slack_by_group) == {"b"}
    assert set(conflicting_groups(qp, ("link",), {"b": 10.0}).slack_by_group) == {"a"}
    # The irreducible conflict does not depend on the weights.
    assert set(conflicting_groups(qp, ("link",), {"b": 10.0}).conflict) == {"a", "b"}
    with pytest.raises(ValueError, match="positive"):
        conflicting_groups(qp, ("link",), {"a": 0.0})


def test_hard_groups_that_conflict_by_themselves() -> None:
    r = conflicting_groups(toy(), hard=["link", "a", "b"])
    assert not r.hard_feasible and not r.feasible
    assert r.describe() == "the hard constraints (link, a, b) cannot all hold by themselves"
    r = conflicting_groups(toy(), hard=["link", "a"])
    assert set(r.conflict) == {"b"}
    assert r.describe().startswith("b (1) conflicts with the hard constraints (link, a)")


def test_a_row_with_crossed_bounds() -> None:
    qp = with_rows(toy(0.5), np.array([0.0, 0.0, 1.0]), 3.0, 2.0, [RowSpec("d", "0")])
    r = conflicting_groups(qp, hard=("link",))
    assert r.conflict == pytest.approx({"d": 1.0})


def test_hard_families_match_indexed_groups() -> None:
    qp = toy()
    indexed = {"a": ("fov", 0), "b": ("fov", 1), "c": ("trust_region", 0)}
    specs = tuple(
        RowSpec(indexed[r.group][0], r.detail, index=indexed[r.group][1])
        if r.group in indexed
        else r
        for r in qp.rows
    )
    qp = QPData(qp.P, qp.q, qp.A, qp.l, qp.u, specs)
    r = conflicting_groups(qp, hard=("link", "fov"))
    assert not r.hard_feasible  # fov[0] and fov[1] are both hard and conflict
    r = conflicting_groups(qp, hard=("link",), weights={"fov": 2.0, "fov[1]": 5.0})
    assert set(r.slack_by_group) == {"fov[0]"}  # the family weight 2 < the exact weight 5


# ---------------------------------------------------------------- the perching QP


@functools.cache
def perching() -> QPData:
    s = scenario_from_flags(distance=3.5, incline_deg=90.0)
    return build_perching_qp(s, [0.9, 0.9]).data


def _row(seg: int, axis: int, order: int, tau: float) -> np.ndarray:
    r = np.zeros(perching().n)
    r[CoefficientLayout(2, 9).block(seg, axis)] = derivative_row(9, order, tau, 0.9)
    return r


def touchdown_trust() -> QPData:
    """trust_region[0] keeps x(t_f) 0.5 to 1 m beyond the pad (a row the equalities fix)."""
    qp = perching()
    A = qp.A.toarray()
    i = qp.labels.index("touchdown:position.x")
    box = RowSpec("trust_region", "x", index=0, order=0, axis=0, sample=0)
    return with_rows(qp, A[i], qp.l[i] + 0.5, qp.l[i] + 1.0, [box])


def across_the_break() -> QPData:
    """fov[1]: x >= 2 m at the end of segment 0; trust_region[1]: x <= 1.5 m at the start of
    segment 1. Only continuity makes them conflict."""
    rows = np.vstack([_row(0, 0, 0, 1.0), _row(1, 0, 0, 0.0)])
    return with_rows(
        perching(),
        rows,
        [2.0, -INF],
        [INF, 1.5],
        [RowSpec("fov", "cone", index=1), RowSpec("trust_region", "x", index=1)],
    )


def against_impact_velocity() -> QPData:
    """fov[2]: v_x + v_z >= 0 at touchdown, against v_in = 0.3 (v_x) and v_slope = -2 (v_z)."""
    qp = perching()
    A = qp.A.toarray()
    j, k = qp.labels.index("impact_velocity:v_in"), qp.labels.index("impact_velocity:v_slope")
    return with_rows(qp, A[j] + A[k], 0.0, INF, [RowSpec("fov", "cone", index=2)])


CASES = {
    "touchdown_trust": (touchdown_trust, {"touchdown", "trust_region[0]"}, 0.5),
    "across_the_break": (across_the_break, {"fov[1]", "trust_region[1]"}, 0.5),
    "against_impact_velocity": (against_impact_velocity, {"impact_velocity", "fov[2]"}, 1.7),
}


def test_perching_qp_is_feasible() -> None:
    qp = perching()
    r = conflicting_groups(qp)
    assert r.feasible and r.hard == ("continuity",) and r.lp_solves == 1
    Az = qp.A @ r.z
    scale = 1.0 + np.abs(qp.l)
    assert np.all((qp.l - Az) / scale < 1e-6) and np.all((Az - qp.u) / scale < 1e-6)
    assert infeasibility_certificate(qp) is None


@pytest.mark.parametrize("case", sorted(CASES))
def test_perching_conflict_is_named(case: str) -> None:
    make, expected, total = CASES[case]
    qp = make()
    r = conflicting_groups(qp)
    assert not r.feasible and r.irreducible
    assert set(r.conflict) == expected, r.describe()
    assert "attitude_window" not in r.slack_by_group and "start" not in r.slack_by_group
    assert r.total == pytest.approx(total, rel=1e-6)
    assert r.lp_solves <= 1 + 2 * len(expected) + 2  # the duals' support is used
    for g in expected:
        assert f"{g} (" in r.describe()
    assert_irreducible(qp, set(r.conflict), {"continuity"})


def test_perching_conflict_with_every_base_group_hard() -> None:
    """How the FoV step calls it: everything but the FoV rows is hard."""
    qp = across_the_break()
    hard = [g for g in qp.groups() if not g.startswith(("fov[", "trust_region["))]
    r = conflicting_groups(qp, hard=hard)
    assert set(r.conflict) == {"fov[1]", "trust_region[1]"}
    assert set(r.slack_by_group) <= {"fov[1]", "trust_region[1]"}
    assert r.describe().endswith(
        "conflict with the hard constraints "
        "(start, continuity, touchdown, impact_velocity, attitude_window)"
    )


@pytest.mark.parametrize("backend", ["osqp", "proxsuite", "daqp", "piqp"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_perching_backends_on_the_infeasible_qp(backend: str, case: str) -> None:
    """At the planner's options and, for OSQP, at its own defaults (where it once answered
    "solved" for rows the equalities fix, see ``test_kkt``). ProxQP at its own defaults (10000
    outer iterations of up to 1500 inner ones) takes 40 s to give up on across_the_break with
    proxsuite 0.6.5 (0.8.0 detects the infeasibility in 649 iterations)."""
    make, expected, _ = CASES[case]
    qp = make()
    for options in (None, SolverOptions()) if backend == "osqp" else (None,):
        sol = solve_qp(qp, backend, options)
        assert not sol.status.ok, sol.native_status
        if backend in ("proxsuite", "daqp"):  # no certificate to give
            assert sol.certificate is None
            continue
        assert sol.status is SolveStatus.PRIMAL_INFEASIBLE
        assert sol.certificate is not None
        c = check_farkas(qp, sol.certificate)
        assert c.valid, c.message
        assert c.radius > 1e6  # no coefficient vector within 1e6 of the origin is feasible
        # The certificate combines the conflicting groups and, at most, the hard ones.
        assert expected <= set(c.groups) <= expected | {"continuity"}
    indep = infeasibility_certificate(qp)
    assert indep is not None
    assert expected <= set(check_farkas(qp, indep).groups) <= expected | {"continuity"}


def test_clarabel_finds_the_same_conflict(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without HiGHS (cvxpy < 1.6 does not bundle it) the LPs go to Clarabel, an interior-point
    method: not vertex solutions, so the duals' support may be larger; same answer."""
    import avp_opt.formulations.elastic as elastic

    monkeypatch.setattr(elastic, "lp_solver", lambda: "CLARABEL")
    for case in sorted(CASES):
        make, expected, total = CASES[case]
        r = conflicting_groups(make())
        assert r.solver == "CLARABEL"
        assert set(r.conflict) == expected, (case, r.describe())
        assert r.total == pytest.approx(total, rel=1e-5)


def test_falls_back_to_clarabel_when_highs_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    import avp_opt.formulations.elastic as elastic

    real = elastic.solve_lp

    def flaky(problem, solver=None):
        if solver == "HIGHS":
            raise ValueError("Cannot unpack invalid solution: Solution(status=UNKNOWN, ...)")
        return real(problem, solver)

    monkeypatch.setattr(elastic, "lp_solver", lambda: "HIGHS")
    monkeypatch.setattr(elastic, "solve_lp", flaky)
    r = conflicting_groups(toy(), hard=("link",))
    assert r.solver == "CLARABEL" and set(r.conflict) == {"a", "b"}


def test_without_the_filters_the_conflict_is_the_relaxation(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import avp_opt.formulations.elastic as elastic
    from avp_opt.errors import SolverError

    qp = toy()
    r = conflicting_groups(qp, hard=("link",), minimal=False)
    assert r.lp_solves == 1 and not r.irreducible and r.conflict == r.slack_by_group

    def broken(*args, **kwargs):
        raise SolverError("an LP of the filters failed")

    monkeypatch.setattr(elastic, "_irreducible", broken)
    r = conflicting_groups(qp, hard=("link",))
    assert not r.irreducible and r.conflict == r.slack_by_group and not r.feasible
