"""``avp-opt compare``: the QP-versus-SQP report, its numbers recomputed independently."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from avp_opt.cli import main
from avp_opt.compare import touchdown_ok, window_violation
from avp_opt.formulations.nlp import FEAS_TOL
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, scenario_from_flags
from avp_opt.solvers import BACKENDS, DEFAULT_SOLVER, SolveStatus

STATUSES = {s.value for s in SolveStatus}


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("compare")
    assert main(["compare", "--distance", "3.5", "--quick", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def rows(report_dir: Path) -> list[dict[str, str]]:
    with (report_dir / "compare.csv").open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _find(rows: list[dict[str, str]], formulation: str, solver: str) -> dict[str, str]:
    hits = [r for r in rows if r["formulation"] == formulation and r["solver"] == solver]
    assert len(hits) == 1, (formulation, solver)
    return hits[0]


def test_report_files_and_rows(report_dir: Path, rows: list[dict[str, str]]) -> None:
    assert (report_dir / "compare_paths.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (report_dir / "compare.md").read_text(encoding="utf-8")
    assert '## The paper\'s table "solving time"' in md and "## FoV points" in md
    forms = {r["formulation"] for r in rows}
    assert {"qp", "planner", "coef-nlp", "coef-nlp-strict", "coef-nlp-free-time"} <= forms
    assert {"discrete-nlp-50ms", "discrete-nlp-strict-50ms"} <= forms
    for r in rows:
        assert r["status"] in STATUSES
        assert float(r["p90_ms"]) >= float(r["median_ms"]) > 0.0
    assert len(md.splitlines()) > len(rows)


def test_qp_rows_agree_with_the_planner(rows: list[dict[str, str]]) -> None:
    # the plan compare re-solves: the paper's passes (the default SCP is its own row)
    sc = scenario_from_flags(
        distance=3.5, incline_deg=90.0, planner=PlannerSettings(fov_method="passes")
    )
    res = plan(sc, DEFAULT_SOLVER)
    margin = res.fov.exact_margin
    for backend in BACKENDS:  # every registered backend has its qp and planner rows
        assert _find(rows, "planner", backend)["status"] == "solved"
        r = _find(rows, "qp", backend)
        # CVXPY's Clarabel stops "inaccurate" at the reference's 1e-9 on this QP, 1e-7 away
        ok = ("solved", "solved_inaccurate") if backend == "cvxpy" else ("solved",)
        assert r["status"] in ok, backend
        assert float(r["cost"]) == pytest.approx(res.solution.objective, rel=1e-5)
        assert float(r["cone_violation_m"]) == pytest.approx(
            max(0.0, -float(margin.min())), abs=1e-5
        )
        # an answer 1e-9 to 1e-7 away (the backends' tolerances, the round-off of another
        # machine) may move one 0.5 ms sample of the visibility grid across the cone
        assert float(r["visibility"]) == pytest.approx(res.metrics.visibility_time, abs=1e-3)
        assert r["thrust_exact_ok"] == "True" and r["touchdown_ok"] == "True"


def test_exact_nlp_meets_the_qp_rows_exactly(rows: list[dict[str, str]]) -> None:
    qp = _find(rows, "qp", "proxsuite")
    for solver in ("sqp-osqp", "ipopt"):
        r = _find(rows, "coef-nlp", solver)
        assert r["status"] == "solved"
        assert float(r["qp_target_shortfall_m"]) <= 1e-6
        assert float(r["cost"]) <= float(qp["cost"]) * (1 + 1e-9)
        assert float(r["kkt_max"]) < 1e-5
    d = _find(rows, "discrete-nlp-50ms", "sqp-qrqp")
    assert d["status"] == "solved"
    assert d["touchdown_ok"] == "True" and d["thrust_exact_ok"] == "True"


def test_every_row_reports_every_violation(rows: list[dict[str, str]]) -> None:
    """A solved row meets every constraint of its program and the touchdown (the thrust rows of
    the NLPs are sampled, so the exact check between samples is reported, not implied); an
    unsolved one (a local solver's failure proves nothing about feasibility) shows why:
    a violated group, with its size, or a KKT residual beyond tolerance. The dense touchdown
    check agrees with the program's own touchdown rows."""
    for r in rows:
        violated = dict(kv.split("=") for kv in r["violated"].split(";") if kv)
        assert all(float(v) > FEAS_TOL for v in violated.values())
        if r["status"] == "solved":
            assert float(r["violation_max"]) <= FEAS_TOL and not violated, r
            assert r["touchdown_ok"] == "True", r
        elif r["status"] == "max_iter_reached" and not violated and r["kkt_max"] != "nan":
            # a solver at its iteration limit may stop on a point that our recomputed residuals
            # accept (measured: ipopt on the elastic NLP with OpenBLAS's AVX-512 kernels, KKT
            # 1.7e-7): the row reports both, and neither contradicts the other
            assert float(r["violation_max"]) <= FEAS_TOL, r
        elif r["status"] != "solved_inaccurate":
            assert violated or float(r["kkt_max"]) > 1e-6 or r["violation_max"] == "nan", r
        if r["touchdown_ok"] == "False" and r["violation_max"] != "nan":
            assert "touchdown" in violated or "impact_velocity" in violated, r


def test_solved_strict_rows_meet_the_cone_everywhere(rows: list[dict[str, str]]) -> None:
    """Where a solver reports the exact cone at every point solved, the cone holds at those
    points on the returned plan (recomputed from the exact margin, eq. "fov nonlinear"; the
    discretised NLP's nodes are not the QP's points, so it is not asked there)."""
    for form in ("coef-nlp-strict", "coef-nlp-strict-free-time"):
        r = _find(rows, form, "ipopt")
        if r["status"] == "solved":
            assert float(r["cone_violation_m"]) <= 1e-6, r


def test_compare_bad_flags_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for flags in (["--repeats", "0"], ["--step", "-1"], ["--distance", "nan"]):
        code = main(["compare", "--quick", "--out", str(tmp_path), *flags])
        err = capsys.readouterr().err.strip()
        assert code == 2
        assert len(err.splitlines()) == 1 and err.startswith("avp-opt: error:")


def test_touchdown_and_window_checks_detect_violations() -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0)
    traj = plan(sc, "proxsuite").trajectory
    assert touchdown_ok(traj, sc)
    assert window_violation(traj, sc) < 1e-3
    faster = sc.replace(perch=dataclasses.replace(sc.perch, v_in=0.5))
    assert not touchdown_ok(traj, faster)
    harder = sc.replace(perch=dataclasses.replace(sc.perch, alpha=6.0))
    assert window_violation(traj, harder) > 1.0


def test_scp_row_keeps_the_tag_in_view_longer(rows: list[dict[str, str]]) -> None:
    """The SCvx row meets every perching row, the touchdown and the exact thrust check, and sees
    the tag longer than the linearised QP on the 3.5 m wall (measured +15 pp; asserted +7 pp)."""
    r = _find(rows, "scp", "scvx")
    qp = _find(rows, "qp", "daqp")
    assert r["status"] == "solved", r
    assert float(r["violation_max"]) <= 1e-6 and not r["violated"]
    assert r["touchdown_ok"] == "True" and r["thrust_exact_ok"] == "True"
    assert float(r["visibility"]) >= float(qp["visibility"]) + 0.07


def test_elastic_nlp_row_solves_the_scps_problem_as_one_nlp(rows: list[dict[str, str]]) -> None:
    """ipopt on the elastic coefficient NLP (from the QP's answer) meets every perching row and
    keeps the tag in view longer than the paper's QP (a local minimum of the SCP's problem)."""
    r = _find(rows, "coef-nlp-elastic", "ipopt")
    qp = _find(rows, "qp", "daqp")
    # a KKT point of the NLP: ipopt's own word, or our recomputed residuals where ipopt ran
    # to its iteration limit next to it (which it does, or not, with the round-off of the
    # BLAS kernels: AVX-512 against AVX2)
    kkt_point = not r["violated"] and float(r["kkt_max"]) <= 1e-6
    assert r["status"] == "solved" or (r["status"] == "max_iter_reached" and kkt_point), r
    assert float(r["violation_max"]) <= FEAS_TOL, r
    assert r["touchdown_ok"] == "True" and r["thrust_exact_ok"] == "True"
    assert float(r["visibility"]) >= float(qp["visibility"]) + 0.07
